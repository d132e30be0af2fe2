"""Issue 16 items 12, 14, 16 and 21 (library side): a vertex run that stops carries what it
reached, settings are checked at construction (memory and the shared number rules), the
progress bar redraws a few times per second at most."""

import time

import numpy as np
import pytest

import rheoframe as rf
from rheoframe.analysis.response import Response
from rheoframe.flow import Flow
from rheoframe.models.vertex import (
    NonFiniteStateError,
    QuasistaticShear,
    StepStallError,
    VertexModel,
    VertexRunError,
    resources,
)
from rheoframe.models.vertex import quasistatic as quasistatic_module
from rheoframe.models.vertex import run as run_module

FLOW = Flow.simple_shear(0.2)
TIMES = np.linspace(0.0, 2.0, 11)


def stall_after(monkeypatch, calls: int) -> None:
    """Make the ``calls``-th call of the integrator raise a ``StepStallError``."""
    advance = run_module.advance
    seen = {"n": 0}

    def stalling(system, time, *args):
        seen["n"] += 1
        if seen["n"] == calls:
            raise StepStallError(f"injected stall at t = {time:.6g}")
        return advance(system, time, *args)

    monkeypatch.setattr(run_module, "advance", stalling)


# --- item 12: the partial response ----------------------------------------------------------

def test_a_stalled_run_carries_the_outputs_it_reached(monkeypatch):
    model = VertexModel(3.9, n_cells=16, seed=0)
    full = model.respond(FLOW, TIMES)
    stall_after(monkeypatch, 5)                          # one call per output here
    with pytest.raises(StepStallError, match="injected stall") as err:
        model.respond(FLOW, TIMES)
    partial = err.value.partial
    assert isinstance(partial, Response) and partial.time.size == 5
    assert partial.info["partial"] is True
    assert partial.info["error"].startswith("StepStallError: injected stall")
    np.testing.assert_array_equal(partial.stress, full.stress[:5])   # exactly the full run's
    np.testing.assert_array_equal(partial.time, full.time[:5])
    for name in full.fields:
        np.testing.assert_array_equal(partial[name], full[name][:5])


def test_the_reported_stall_keeps_its_outputs():
    """The issue's case: 16 cells, p0 = 3.5, strain 8 at rate 1 stalls near strain 6.2."""
    times = np.linspace(0.0, 8.0, 101)
    with pytest.raises(StepStallError) as err:
        VertexModel(3.5, n_cells=16, seed=0).respond(Flow.simple_shear(1.0), times)
    partial = err.value.partial
    assert 2 <= partial.time.size < times.size
    np.testing.assert_array_equal(partial.time, times[:partial.time.size])


def test_no_output_reached_means_no_partial(monkeypatch):
    stall_after(monkeypatch, 1)
    with pytest.raises(VertexRunError) as err:
        VertexModel(3.9, n_cells=16).respond(FLOW, TIMES[1:])       # no output at t = 0
    assert err.value.partial is None


def test_a_non_finite_state_carries_the_outputs_it_reached(monkeypatch):
    advance = run_module.advance

    def poisoned(system, time, t_end, *args):
        out = advance(system, time, t_end, *args)
        if t_end >= TIMES[3]:
            system.tissue.positions[0, 1] = np.inf
        return out

    monkeypatch.setattr(run_module, "advance", poisoned)
    with pytest.raises(NonFiniteStateError) as err:
        VertexModel(3.9, n_cells=16).respond(FLOW, TIMES)
    assert err.value.partial.time.size == 3 and np.all(np.isfinite(err.value.partial.stress))


def test_protocols_keep_the_partial_response(monkeypatch):
    stall_after(monkeypatch, 4)
    with pytest.raises(StepStallError, match=r"^Startup\(rate=0.2") as err:
        rf.protocols.Startup(rate=0.2, strain=0.4, n=11).run(VertexModel(3.9, n_cells=16))
    assert err.value.partial.time.size == 4


def test_quasistatic_shear_keeps_the_steps_done(monkeypatch):
    minimize = quasistatic_module.minimize
    seen = {"n": 0}

    def failing(*args):
        seen["n"] += 1
        if seen["n"] == 3:
            raise NonFiniteStateError("injected")
        return minimize(*args)

    monkeypatch.setattr(quasistatic_module, "minimize", failing)
    with pytest.raises(NonFiniteStateError) as err:
        QuasistaticShear(0.1, 0.02).run(VertexModel(3.6, n_cells=16))
    partial = err.value.partial
    assert partial.strain.size == 2 and partial.info["partial"] is True
    np.testing.assert_allclose(partial.strain, [0.0, 0.02])


# --- item 14: memory --------------------------------------------------------------------------

def test_a_tissue_too_large_for_memory_is_refused_at_once():
    start = time.perf_counter()
    need = resources.estimate_memory(10**7)
    with pytest.raises(ValueError, match=rf"^n_cells = 10000000 needs an estimated "
                                         rf"{need / 1e9:.3g} GB of memory"):
        VertexModel(p0=3.8, n_cells=10**7)
    assert time.perf_counter() - start < 5.0


def test_the_memory_limit_is_the_bound(monkeypatch):
    monkeypatch.setattr(resources, "memory_limit", lambda: 100 * resources.MEMORY_PER_CELL)
    VertexModel(3.8, n_cells=100)
    with pytest.raises(ValueError, match=r"n_cells = 101 .* n_cells must be <= 100 here"):
        VertexModel(3.8, n_cells=101)


# --- item 16: the shared rules ------------------------------------------------------------------

@pytest.mark.parametrize("kwargs, name", [
    ({"seed": "a"}, "seed"), ({"seed": True}, "seed"), ({"seed": None}, "seed"),
    ({"n_cells": True}, "n_cells"), ({"n_cells": "256"}, "n_cells"),
    ({"relax_ftol": "1e-8"}, "relax_ftol"), ({"relax_max_steps": False}, "relax_max_steps"),
    ({"orientation": 1}, "orientation"), ({"p0": True}, "p0"), ({"p0": "3.8"}, "p0"),
    ({"k_area": True}, "k_area"), ({"dt": "0.01"}, "dt"), ({"scheme": 1}, "scheme"),
    ({"l_force": True}, "l_force"), ({"move_fraction": "0.5"}, "move_fraction"),
])
def test_wrong_types_are_type_errors_naming_the_parameter(kwargs, name):
    kwargs = {"p0": 3.8, **kwargs}
    with pytest.raises(TypeError, match=rf"^{name} must be"):
        VertexModel(**kwargs)


@pytest.mark.parametrize("kwargs, name", [
    ({"seed": -1}, "seed"), ({"seed": 0.5}, "seed"), ({"n_cells": 15}, "n_cells"),
    ({"relax_ftol": np.nan}, "relax_ftol"), ({"move_fraction": 0.6}, "move_fraction"),
    ({"l_force": 0.02}, "l_force"),
])
def test_out_of_range_values_are_value_errors_naming_the_parameter(kwargs, name):
    with pytest.raises(ValueError, match=rf"^{name} = "):
        VertexModel(**{"p0": 3.8, **kwargs})


def test_an_unknown_setting_is_named():
    with pytest.raises(TypeError, match=r"VertexModel has no setting\(s\) \['n_cell'\]"):
        VertexModel(3.8, n_cell=16)


def test_numpy_integers_are_accepted():
    model = VertexModel(np.float64(3.8), n_cells=np.int64(16), seed=np.int64(3))
    assert type(model.seed) is int and model.seed == 3 and model.n_cells == 16


# --- item 21: the progress bar ----------------------------------------------------------------

def test_the_progress_bar_redraws_a_few_times_per_second_at_most(capsys):
    model = VertexModel(3.9, n_cells=16)
    model.rest_state()
    times = np.linspace(0.0, 4.0, 801)                   # 800 outputs in about a second
    start = time.perf_counter()
    model.respond(FLOW, times, progress=True)
    wall = time.perf_counter() - start
    redraws = capsys.readouterr().err.count("\r")
    assert redraws <= 4 * wall + 3, (redraws, wall)      # the first and last draws, 4/s
