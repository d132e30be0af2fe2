"""The protocol/result contract (issue 7 items 1-2): every exported protocol on Maxwell.

Independent checks: the dataframe columns against the result's own arrays and the closed
forms of Maxwell (``G(t) = G exp(-t/lambda)``, ``J(t) = 1/G + t/(G lambda)``,
``eta = G lambda``); save/load bit for bit; to_dict/from_dict round trips.
"""

import json
import subprocess
import sys

import numpy as np
import pytest

import rheoframe as rf
from rheoframe.models import Maxwell
from rheoframe.protocols import Protocol

P = rf.protocols
G, LAM = 2.0, 0.5
MAXWELL = Maxwell(modulus=G, relaxation_time=LAM)

CASES = {
    "Startup": P.Startup(rate=1.0, strain=2.0, n=11),
    "FlowCurve": P.FlowCurve(rates=[0.1, 1.0]),
    "Oscillatory": P.Oscillatory(amplitude=0.01, frequency=1.0, points_per_cycle=32),
    "FrequencySweep": P.FrequencySweep([1.0, 2.0], points_per_cycle=32),
    "AmplitudeSweep": P.AmplitudeSweep([0.01, 0.1], points_per_cycle=32),
    "StepStrain": P.StepStrain(amplitude=0.1, duration=1.0, n=11),
    "Cessation": P.Cessation(rate=0.1, strain_before=1.0, duration=1.0, n=11),
    "Creep": P.Creep(stress=0.5, duration=1.0, n=11),
    "PlanarExtension": P.PlanarExtension(rate=0.1, strain=1.0, n=11),
    "ExtensionalFlowCurve": P.ExtensionalFlowCurve(rates=[0.1, 0.2]),
}
AXES = {"Startup": "time", "FlowCurve": "rate", "Oscillatory": "time",
        "FrequencySweep": "frequency", "AmplitudeSweep": "amplitude", "StepStrain": "time",
        "Cessation": "time", "Creep": "time", "PlanarExtension": "time",
        "ExtensionalFlowCurve": "rate"}


@pytest.fixture(scope="module")
def results():
    return {name: protocol.run(MAXWELL) for name, protocol in CASES.items()}


def test_every_exported_protocol_is_registered_and_covered():
    exported = {n for n in P.__all__ if isinstance(getattr(P, n), type)
                and issubclass(getattr(P, n), Protocol) and getattr(P, n) is not Protocol}
    assert exported == set(P.registry()) == set(CASES)
    for name, cls in P.registry().items():
        assert P.get(name) is cls and issubclass(cls, Protocol)
    with pytest.raises(ValueError, match="unknown protocol 'Nope'.*Startup"):
        P.get("Nope")


@pytest.mark.parametrize("name", sorted(CASES))
def test_to_dict_is_plain_data_and_round_trips(name):
    protocol = CASES[name]
    d = protocol.to_dict()
    assert d["name"] == name
    assert json.loads(json.dumps(d)) == d                       # JSON types only
    again = Protocol.from_dict(d)
    assert type(again) is type(protocol) and again.to_dict() == d
    assert type(protocol).from_dict({k: v for k, v in d.items() if k != "name"}).to_dict() == d


def test_from_dict_errors_name_what_is_wrong():
    with pytest.raises(TypeError, match=r"Startup has no setting\(s\) \['speed'\]"):
        Protocol.from_dict({"name": "Startup", "rate": 1.0, "strain": 1.0, "speed": 2})
    with pytest.raises(ValueError, match="needs a 'name'"):
        Protocol.from_dict({"rate": 1.0})
    with pytest.raises(ValueError, match="^rate = -1"):
        Protocol.from_dict({"name": "Startup", "rate": -1.0, "strain": 1.0})
    with pytest.raises(ValueError, match="description of Creep"):
        P.Startup.from_dict({"name": "Creep", "stress": 1.0, "duration": 1.0})


@pytest.mark.parametrize("name", sorted(CASES))
def test_result_contract(name, results, tmp_path):
    r = results[name]
    assert isinstance(r, rf.Result)
    assert r.axis == AXES[name]
    assert r.protocol == CASES[name].to_dict()
    assert r.model == "Maxwell" and r.parameters == MAXWELL.parameters
    assert isinstance(r.info, dict)
    cols = r.columns()
    assert r.axis in cols and list(cols)[0] in (r.axis, "strain")
    np.testing.assert_array_equal(r[r.axis], getattr(r, r.axis))
    frame = r.to_dataframe()
    assert list(frame.columns) == list(cols)
    for key, values in cols.items():
        assert values.ndim == 1 and len(values) == len(frame)
        np.testing.assert_array_equal(frame[key].to_numpy(), values)
    if hasattr(r, "stress"):
        np.testing.assert_array_equal(cols["shear_stress"], r.stress[:, 0, 1])
        np.testing.assert_array_equal(cols["first_normal_stress_difference"],
                                      r.stress[:, 0, 0] - r.stress[:, 1, 1])
    back = rf.load(r.save(tmp_path / f"{name}.npz"))
    assert type(back) is type(r) and back.protocol == r.protocol and back.axis == r.axis
    assert back.parameters == r.parameters and back.info == r.info
    again = back.columns()
    assert list(again) == list(cols)
    for key, values in cols.items():
        assert again[key].dtype == values.dtype
        assert again[key].tobytes() == values.tobytes(), key       # bit for bit


def test_protocol_outputs_are_columns_and_match_closed_forms(results):
    step = results["StepStrain"]
    np.testing.assert_allclose(step["relaxation_modulus"], G * np.exp(-step.time / LAM),
                               rtol=1e-6)
    assert step.relaxation_modulus is step.outputs["relaxation_modulus"]
    creep = results["Creep"]
    np.testing.assert_allclose(creep["compliance"], 1 / G + creep.time / (G * LAM), rtol=1e-8)
    np.testing.assert_allclose(creep["rate"], 0.5 / (G * LAM), rtol=1e-8)
    flow = results["FlowCurve"]
    np.testing.assert_allclose(flow["viscosity"], G * LAM, rtol=1e-12)
    ext = results["ExtensionalFlowCurve"]
    e = ext.rate
    # UCM planar extension: eta_P = 4 G lam / ((1 - 2 e lam)(1 + 2 e lam))
    np.testing.assert_allclose(ext["extensional_viscosity"],
                               4 * G * LAM / ((1 - 2 * e * LAM) * (1 + 2 * e * LAM)),
                               rtol=1e-12)
    sweep = results["FrequencySweep"]
    w = sweep.frequency
    np.testing.assert_allclose(sweep["storage_modulus"], G * (w * LAM) ** 2
                               / (1 + (w * LAM) ** 2), rtol=1e-5)
    osc = results["Oscillatory"]
    assert np.all(osc["loss_modulus"] == osc.loss_modulus)


def test_results_are_not_mutated_after_the_fact():
    protocol = P.Startup(rate=1.0, strain=1.0, n=3)
    r = protocol.run(MAXWELL)
    raw = MAXWELL.respond(protocol.flow, protocol.times())
    assert "protocol" not in raw.info and raw.protocol is None
    assert r.info["protocol"]["name"] == "Startup"


def test_every_run_takes_options_through_to_the_material():
    solver = rf.Rosenbrock(rtol=1e-9)
    for name in ("Startup", "StepStrain", "Cessation", "PlanarExtension", "Oscillatory"):
        r = CASES[name].run(MAXWELL, solver=solver)
        info = r.info
        assert info["solver"]["rtol"] == 1e-9, name
    fc = P.FlowCurve([0.5]).run(MAXWELL, method="integrate")
    assert fc.info["method"] == "integration"


def test_plot_uses_columns(results):
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    results["Creep"].plot("compliance", ax=ax)
    results["FrequencySweep"].plot("storage_modulus", ax=ax)
    assert ax.get_xlabel() == "frequency" and len(ax.lines) == 2
    plt.close(fig)


def test_import_loads_no_heavy_module_nor_plugin():
    code = ("import sys, rheoframe as rf\n"
            "heavy = ['matplotlib', 'sympy', 'numba', 'pandas', 'scipy.interpolate',\n"
            "         'rheoframe.models', 'rheoframe.protocols']\n"
            "print([m for m in heavy if m in sys.modules])\n"
            "m = rf.models.TissueModel(p0=3.7)\n"
            "print(type(rf.protocols.Startup(1e-3, 1.0)).__name__, 'rheoframe.models' in "
            "sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, timeout=120).stdout.split("\n")
    assert out[0] == "[]"
    assert out[1] == "Startup True"
