"""Sweep specs: TOML parsing, grid order, content keys, validation, and the shipped specs."""

from __future__ import annotations

from pathlib import Path

import pytest

from rheoframe.sweep import Sweep, material_registry, resolve_material
from rheoframe.sweep.spec import canonical_protocol

SPECS = Path(__file__).resolve().parents[1] / "docs" / "specs"

STARTUP = {"name": "Startup", "rate": 1.0, "strain": 2.0, "n": 11}

TOML = """
[material]
model = "VertexModel"
n_cells = 16

[grid]
p0 = [3.7, 3.8, 3.9]
seed = [0, 1]

[protocol]
name = "Startup"
rate = 1e-3
strain = 10.0
n = 21
"""


def test_toml_spec_builds_tasks_in_c_order(tmp_path):
    path = tmp_path / "spec.toml"
    path.write_text(TOML)
    sweep = Sweep.from_file(path)
    assert sweep.axes == ("p0", "seed") and sweep.shape == (3, 2)
    tasks = sweep.tasks()
    assert [t.point for t in tasks] == [{"p0": p, "seed": s} for p in (3.7, 3.8, 3.9)
                                        for s in (0, 1)]
    assert [t.index for t in tasks] == [(i, j) for i in range(3) for j in range(2)]
    assert tasks[3].parameters == {"n_cells": 16, "p0": 3.8, "seed": 1}
    assert tasks[0].model == "rheoframe.models.vertex.model:VertexModel"
    assert tasks[0].build_material().parameters["n_cells"] == 16
    assert Sweep.from_dict(sweep.to_dict()) == sweep


def test_keys_are_content_hashes():
    a = Sweep("Maxwell", grid={"relaxation_time": [0.5, 1.0]}, protocol=STARTUP).tasks()
    b = Sweep("rheoframe.models:Maxwell", grid={"relaxation_time": [1.0, 0.5]},
              protocol=STARTUP).tasks()
    assert len({t.key for t in a}) == 2
    # the same task under another name and grid position has the same key
    assert {t.key for t in a} == {t.key for t in b}
    c = Sweep("Maxwell", grid={"relaxation_time": [0.5]},
              protocol=dict(STARTUP, strain=3.0)).tasks()
    d = Sweep("Maxwell", grid={"relaxation_time": [0.5]}, protocol=STARTUP,
              settings={"modulus": 2.0}).tasks()
    assert len({a[0].key, c[0].key, d[0].key}) == 3


def test_protocol_axes_set_protocol_settings():
    spec = {"material": {"model": "Maxwell"}, "grid": {"protocol": {"rate": [0.1, 1.0]}},
            "protocol": STARTUP}
    sweep = Sweep.from_dict(spec)
    assert sweep.axes == ("protocol.rate",)
    tasks = sweep.tasks()
    assert [t.protocol["rate"] for t in tasks] == [0.1, 1.0]
    assert tasks[0].parameters == {}
    assert tasks[0].build_protocol().rate == 0.1
    assert Sweep.from_dict(sweep.to_dict()) == sweep


def test_empty_grid_is_one_task():
    tasks = Sweep("Maxwell", protocol=STARTUP).tasks()
    assert len(tasks) == 1 and tasks[0].point == {} and tasks[0].index == ()


def test_protocol_instance_is_accepted():
    import rheoframe as rf

    sweep = Sweep("Maxwell", protocol=rf.protocols.FlowCurve(rates=[0.1, 1.0]))
    assert sweep.tasks()[0].build_protocol().rates.tolist() == [0.1, 1.0]


def test_short_names_resolve():
    import rheoframe as rf
    from rheoframe.models.vertex import VertexModel

    assert resolve_material("TissueModel") is rf.models.TissueModel
    assert resolve_material("VertexModel") is VertexModel
    assert set(material_registry()) >= {"VertexModel", "TissueModel", "Maxwell", "FluidityMaxwell"}


@pytest.mark.parametrize("spec, match", [
    ({"material": {"model": "Nope"}, "protocol": STARTUP}, "must be one of"),
    ({"material": {"model": "os.path:nothing"}, "protocol": STARTUP}, "cannot import"),
    ({"material": {"model": "os.path:sep"}, "protocol": STARTUP}, "not a class"),
    ({"material": {}, "protocol": STARTUP}, r"\[material\] needs model"),
    ({"material": {"model": "Maxwell"}}, r"needs a \[protocol\]"),
    ({"material": {"model": "Maxwell"}, "protocol": {"rate": 1.0}}, "needs a 'name'"),
    ({"material": {"model": "Maxwell"}, "protocol": STARTUP, "run": {}}, "unknown spec tables"),
    ({"material": {"model": "Maxwell"}, "protocol": STARTUP, "grid": {"modulus": []}},
     "non-empty list"),
    ({"material": {"model": "Maxwell"}, "protocol": STARTUP, "grid": {"modulus": [1, 1]}},
     "repeated"),
    ({"material": {"model": "Maxwell", "modulus": 1.0}, "protocol": STARTUP,
      "grid": {"modulus": [1.0, 2.0]}}, "both a fixed"),
    ({"material": {"model": "Maxwell"}, "protocol": STARTUP,
      "grid": {"modulus": [[1.0], [2.0]]}}, "numbers, strings"),
])
def test_bad_specs_are_refused(spec, match):
    with pytest.raises(ValueError, match=match):
        Sweep.from_dict(spec)


def test_bad_values_are_refused_before_running():
    with pytest.raises(ValueError, match="unknown protocol 'Nope'"):
        Sweep("Maxwell", protocol={"name": "Nope"}).tasks()
    with pytest.raises(ValueError, match="rate"):
        Sweep("Maxwell", protocol=dict(STARTUP, rate=-1.0)).tasks()
    bad = Sweep("VertexModel", grid={"n_cells": [16, 4]}, protocol=STARTUP,
                settings={"p0": 3.8})
    with pytest.raises(ValueError, match=r"grid point \{'n_cells': 4\}.*n_cells"):
        bad.validate()


def test_invalid_toml_names_the_file(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text("[material\nmodel = 1")
    with pytest.raises(ValueError, match="broken.toml"):
        Sweep.from_file(path)


def test_difference_allows_only_extensions():
    base = Sweep("Maxwell", grid={"relaxation_time": [0.5, 1.0]}, protocol=STARTUP)
    assert base.difference(Sweep("Maxwell", grid={"relaxation_time": [0.5, 1.0, 2.0]},
                                 protocol=STARTUP)) is None
    assert "drops" in base.difference(Sweep("Maxwell", grid={"relaxation_time": [1.0]},
                                            protocol=STARTUP))
    assert "protocol" in base.difference(Sweep("Maxwell", grid={"relaxation_time": [0.5, 1.0]},
                                               protocol=dict(STARTUP, n=12)))
    assert "settings" in base.difference(Sweep("Maxwell", grid={"relaxation_time": [0.5, 1.0]},
                                               protocol=STARTUP, settings={"modulus": 2.0}))
    assert "axes" in base.difference(Sweep("Maxwell", grid={"relaxation_time": [0.5, 1.0],
                                                            "modulus": [1.0]},
                                           protocol=STARTUP))
    assert "material" in base.difference(Sweep("FluidityMaxwell",
                                               grid={"relaxation_time": [0.5, 1.0]},
                                               protocol=STARTUP))


def test_canonical_protocol_fills_defaults():
    full = canonical_protocol({"name": "Startup", "rate": 1.0, "strain": 2.0})
    assert full["name"] == "Startup" and full["rate"] == 1.0 and full["n"] == 2001
    assert full == canonical_protocol(dict(full))
    # the same task, with or without a setting at its default: one key
    a = Sweep("Maxwell", protocol={"name": "Startup", "rate": 1.0, "strain": 2.0}).tasks()
    b = Sweep("Maxwell", protocol=full).tasks()
    assert a[0].key == b[0].key


SHIPPED = sorted(SPECS.glob("*.toml"))


def test_specs_are_shipped():
    assert {p.name for p in SHIPPED} >= {"fig2_startup.toml", "fig3_flow_curves.toml"}


@pytest.mark.parametrize("path", SHIPPED, ids=[p.stem for p in SHIPPED])
def test_shipped_specs_parse_and_build(path):
    sweep = Sweep.from_file(path)
    tasks = sweep.validate()
    assert len(tasks) == len({t.key for t in tasks}) > 1
    assert all(t.parameters["n_cells"] == 4096 for t in tasks)
    assert sweep.grid["p0"] == pytest.approx([3.5 + 0.05 * i for i in range(11)])
    assert len(sweep.grid["seed"]) >= 2


def test_the_documented_spec_parses():
    import re

    text = (SPECS.parent / "sweeps.md").read_text()
    blocks = [b for b in re.findall(r"```toml\n(.*?)```", text, flags=re.DOTALL)
              if "[material]" in b]
    assert blocks
    import tomllib

    for block in blocks:
        sweep = Sweep.from_dict(tomllib.loads(block))
        assert len(sweep.validate()) == 18 and sweep.axes == ("p0", "seed")


# --- issue 16 item 13: settings that can only fail later are refused by the protocol ---------

def test_a_protocol_setting_that_would_fail_later_is_refused_naming_the_grid_point():
    step = {"name": "StepStrain", "amplitude": 0.1, "duration": 10.0}
    with pytest.raises(ValueError, match=r"^grid point \{\}: decades = 400.0 is too many"):
        Sweep("Maxwell", protocol={**step, "decades": 400}).validate()
    sweep = Sweep("Maxwell", grid={"protocol.decades": [6.0, 400.0]}, protocol=step)
    with pytest.raises(ValueError, match=r"^grid point \{'protocol.decades': 400.0\}: "
                                         r"decades = 400.0 is too many"):
        sweep.validate()


def test_vertex_settings_are_checked_for_every_grid_point_before_anything_runs():
    sweep = Sweep("VertexModel", grid={"seed": [0, True]},
                  settings={"n_cells": 16, "p0": 3.8}, protocol=STARTUP)
    with pytest.raises(TypeError, match=r"^grid point \{'seed': True\}: seed must be an "
                                        r"integer"):
        sweep.validate()
    with pytest.raises(ValueError, match=r"grid point \{\}: n_cells = 10000000 needs an "
                                         r"estimated"):
        Sweep("VertexModel", settings={"n_cells": 10**7, "p0": 3.8},
              protocol=STARTUP).validate()
