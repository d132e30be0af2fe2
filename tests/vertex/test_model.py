"""The material interface: validation, Response contents, steady state, checkpoints, AQS."""

import os
import signal

import numpy as np
import pytest

from rheoframe.analysis.response import Response
from rheoframe.flow import Flow
from rheoframe.material import Material, NotSupported, SteadyState
from rheoframe.models.vertex import QuasistaticShear, VertexModel


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"p0": 0.0}, "p0"),
        ({"p0": -1.0}, "p0"),
        ({"p0": 3.8, "n_cells": 15}, "n_cells"),
        ({"p0": 3.8, "seed": -1}, "seed"),
        ({"p0": 3.8, "l_c": -0.01}, "l_c"),
        ({"p0": 3.8, "l_new": 0.005}, "l_new"),
        ({"p0": 3.8, "small_area": -1.0}, "small_area"),
        ({"p0": 3.8, "dt": 0.0}, "dt"),
        ({"p0": float("nan")}, "p0"),
        ({"p0": 3.8, "orientation": "unit"}, "orientation"),
        ({"p0": 3.8, "t1_rule": "never"}, "t1_rule"),
    ],
)
def test_bad_parameters_raise(kwargs, name):
    with pytest.raises(ValueError, match=name):
        VertexModel(**kwargs)


def test_only_simple_shear_or_planar_extension_and_valid_times():
    model = VertexModel(3.8, n_cells=16)
    with pytest.raises(NotSupported, match=r"VertexModel\(p0=3.8, n_cells=16, seed=0\) "
                                           r"supports only simple shear and planar extension"):
        model.respond(Flow.simple_shear(0.1).rotated(0.5), [0.0, 1.0])
    with pytest.raises(ValueError, match="increasing"):
        model.respond(Flow.simple_shear(0.1), [1.0, 0.5])
    with pytest.raises(ValueError, match="events"):
        model.respond(Flow.simple_shear(0.1), [0.0, 1.0], events={"shear_stress": 1e-5})


def test_oscillatory_shear_follows_the_imposed_strain():
    model = VertexModel(3.7, n_cells=16, seed=0)
    flow = Flow.oscillatory_shear(0.05, 0.5)
    times = np.linspace(0, 2 * np.pi / 0.5, 9)
    r = model.respond(flow, times)
    # midpoint rule in time: error ~ (w dt_max)^2 / 24 relative to the amplitude
    np.testing.assert_allclose(r.strain, flow.strain(times), atol=1e-4 * 0.05)
    with pytest.raises(ValueError, match="steady"):
        model.steady_state(flow)


def test_response_contents():
    model = VertexModel(3.7, n_cells=32, seed=1)
    assert isinstance(model, Material)
    times = np.linspace(0, 5, 6)
    r = model.respond(Flow.simple_shear(0.1), times)
    assert isinstance(r, Response) and r.model == "VertexModel"
    assert r.stress.shape == (6, 2, 2) and r["orientation"].shape == (6, 2, 2)
    for name in ("perimeter", "t1_count", "energy", "steps"):
        assert r[name].shape == (6,)
    np.testing.assert_array_equal(r.time, times)
    np.testing.assert_allclose(r.strain, 0.1 * times, rtol=1e-12, atol=1e-15)
    n_v = 2 * 32
    area = 1.2 * 32
    np.testing.assert_allclose(r["paper_stress"], -(area / n_v) * r.stress, atol=1e-12)
    assert r.parameters["p0"] == 3.7 and r.flow == Flow.simple_shear(0.1).to_dict()
    assert r.to_dataframe().shape[0] == 6


def test_checkpoint_resume_is_bit_for_bit(tmp_path):
    model = VertexModel(3.9, n_cells=32, seed=2)
    flow = Flow.simple_shear(0.2)
    times = np.linspace(0, 10, 11)
    full = model.respond(flow, times)
    path = tmp_path / "run.npz"
    model.respond(flow, times[:5], checkpoint=path)  # a run cut short ...
    resumed = model.respond(flow, times, checkpoint=path, resume=True)  # ... then continued
    assert resumed.info["resumed_from"] == 5
    for a, b in ((full.stress, resumed.stress), (full.strain, resumed.strain)):
        np.testing.assert_array_equal(a, b)
    for name in full.fields:
        np.testing.assert_array_equal(full[name], resumed[name])
    other = VertexModel(3.8, n_cells=32, seed=2)
    with pytest.raises(ValueError, match="different run"):
        other.respond(flow, times, checkpoint=path, resume=True)


def test_ctrl_c_leaves_a_valid_checkpoint(tmp_path):
    model = VertexModel(3.9, n_cells=32, seed=2)
    flow = Flow.simple_shear(0.2)
    times = np.linspace(0, 10, 11)
    full = model.respond(flow, times)
    path = tmp_path / "run.npz"

    def interrupt(index, record):
        if index == 3:
            os.kill(os.getpid(), signal.SIGINT)

    with pytest.raises(KeyboardInterrupt):
        model.respond(flow, times, checkpoint=path, callback=interrupt)
    resumed = model.respond(flow, times, checkpoint=path, resume=True)
    assert resumed.info["resumed_from"] == 4
    np.testing.assert_array_equal(full.stress, resumed.stress)
    np.testing.assert_array_equal(full["t1_count"], resumed["t1_count"])


def test_steady_state_with_error():
    model = VertexModel(4.0, n_cells=32, seed=0)
    state = model.steady_state(Flow.simple_shear(0.2), strain=4.0, n=41)
    assert isinstance(state, SteadyState) and state.method == "simulation"
    assert state.stress.shape == (2, 2) and state.stress_error.shape == (2, 2)
    assert state.stress[0, 1] > 0 and 0 < state.stress_error[0, 1] < state.stress[0, 1]
    assert state.fields["t1_rate"] > 0
    assert state.fields["orientation"].shape == (2, 2)
    assert 0 < state.fields["transient_strain"] <= 0.75 * 4.0


def test_quasistatic_shear():
    with pytest.raises(ValueError, match="step"):
        QuasistaticShear(0.1, 0.2)
    r = QuasistaticShear(0.1, 0.02).run(VertexModel(3.6, n_cells=32, seed=0))
    np.testing.assert_allclose(r.strain, np.linspace(0, 0.1, 6))
    assert np.all(r["converged"] == 1.0)
    assert np.all(np.isnan(r.time))
    # a solid: the shear stress grows with strain
    assert r.shear_stress[-1] > r.shear_stress[0]


def test_repr_names_the_settings():
    assert repr(VertexModel(3.9, n_cells=16, seed=2)) == "VertexModel(p0=3.9, n_cells=16, seed=2)"
    text = repr(VertexModel(3.9, n_cells=16, orientation="edge_sum", scheme="rkc", l_c=0.005))
    assert text == ("VertexModel(p0=3.9, n_cells=16, seed=0, scheme='rkc', l_c=0.005, "
                    "orientation='edge_sum')")
