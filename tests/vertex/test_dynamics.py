"""Overdamped shear dynamics: energy balance, adaptive step, liquid startup with T1s."""

import numpy as np
import pytest

from rheoframe.flow import Flow
from rheoframe.models.vertex import CellInversionError, VertexModel
from rheoframe.models.vertex.dynamics import advance
from rheoframe.models.vertex.observables import stress
from rheoframe.models.vertex.tiling import check_topology


def test_energy_balance_along_trajectory():
    """dE/dt = gd A_box Sigma_xy - sum |F|^2 / zeta, by central differences in time."""
    dt, gd = 1e-3, 0.5
    system = VertexModel(3.7, n_cells=64, seed=0, dt=dt, zeta=2.0).system()
    area = system.tissue.box_area
    energy, rhs, time = [], [], 0.0
    for _ in range(60):
        energy.append(system.energy())
        rhs.append(gd * area * stress(system)[0, 1] - np.sum(system.force**2) / 2.0)
        time, steps, n_t1 = advance(system, time, time + dt, gd)
        assert steps == 1 and n_t1 == 0
    energy, rhs = np.array(energy), np.array(rhs)
    dEdt = (energy[2:] - energy[:-2]) / (2 * dt)
    assert np.max(np.abs(dEdt - rhs[1:-1])) < 1e-3 * np.max(np.abs(rhs))


def test_paper_step_rule():
    model = VertexModel(3.8, n_cells=32, seed=2, scheme="paper")
    system = model.system()
    lmin, fmax, _ = system.compute()
    time, steps, _ = advance(system, 0.0, 1e6, 0.1, max_steps=1)
    assert steps == 1
    assert time == pytest.approx(min(0.01 * lmin / fmax, model.physics.dt_max), rel=1e-12)
    assert system.tissue.strain == pytest.approx(0.1 * time, rel=1e-12)


def test_liquid_startup_rearranges_and_saturates():
    model = VertexModel(4.0, n_cells=64, seed=1)
    response = model.respond(Flow.simple_shear(0.1), np.linspace(0, 4, 41) / 0.1)
    gamma, sxy, t1 = response.strain, response.shear_stress, response["t1_count"]
    assert np.all(np.diff(t1) >= 0) and t1[-1] > 50
    assert abs(sxy[0]) < 1e-4  # liquid rest state: no stress
    late = sxy[gamma >= 2]
    assert late.mean() > 0.05
    assert late.std() < 0.35 * late.mean()
    # T1s continue at a steady rate in the flowing state
    assert t1[-1] - t1[gamma.searchsorted(3)] > 0.2 * (t1[-1] - t1[gamma.searchsorted(2)])


def test_invariants_hold_throughout_a_startup():
    system = VertexModel(3.9, n_cells=32, seed=4).system()
    time, total = 0.0, 0
    for k in range(1, 21):
        time, _, n_t1 = advance(system, time, 0.5 * k, 0.4)
        total += n_t1
        check_topology(system.tissue)
        system.compute()
        assert np.all(system.area > 0)
        assert system.area.sum() == pytest.approx(system.tissue.box_area, rel=1e-12)
    assert total > 0 and system.tissue.strain == pytest.approx(4.0)


def test_too_large_fixed_step_is_caught():
    system = VertexModel(3.7, n_cells=32, seed=0, dt=20.0).system()
    with pytest.raises(CellInversionError):
        advance(system, 0.0, 400.0, 0.5)


def test_adaptive_scheme_converges_to_the_paper_trajectory():
    """A solid without T1s (smooth trajectory): the paper's Euler scheme and the adaptive
    error-controlled Euler scheme approach a tight reference (adaptive, tol 1e-9); the error
    falls with the tolerance."""
    flow, times = Flow.simple_shear(0.05), np.linspace(0, 0.3, 7) / 0.05

    def run(**kw):
        r = VertexModel(3.6, n_cells=32, seed=0, **kw).respond(flow, times)
        assert r["t1_count"][-1] == 0
        return r

    ref = run(position_tol=1e-9)
    scale = np.max(np.abs(ref.shear_stress))

    def error(r):
        return np.max(np.abs(r.stress - ref.stress)) / scale

    paper, loose, tight = run(scheme="paper"), run(), run(position_tol=1e-6)
    assert error(paper) < 2e-3 and error(loose) < 2e-3
    # measured: paper 4.9e-4 in 144 steps, adaptive 1.1e-3 in 44, tol 1e-6: 1.1e-4 in 311 (one
    # force evaluation per step in both); first order: the error falls ~ like the step
    assert error(tight) < 0.2 * error(loose) and loose.info["steps"] < 0.5 * paper.info["steps"]
    np.testing.assert_allclose(loose.strain, flow.strain(times), rtol=1e-12, atol=1e-15)


def test_scheme_validated():
    with pytest.raises(ValueError, match="scheme"):
        VertexModel(3.8, n_cells=16, scheme="rk4")
    with pytest.raises(ValueError, match="position_tol"):
        VertexModel(3.8, n_cells=16, position_tol=0.0)


def test_minimum_image_closure_flags_a_cell_across_half_the_box():
    """``unclosed_cells``: none in a rest tiling or a sheared copy; a vertex moved by half the
    box width breaks the closure of some of its three cells (those for which one of its two
    edges changes image), and of no other."""
    from rheoframe.models.vertex.geometry import unclosed_cells

    tissue = VertexModel(3.7, n_cells=16, seed=1).rest_state()[0]
    assert unclosed_cells(tissue).size == 0
    tissue.strain = 0.37                       # positions stay valid images under any offset
    assert unclosed_cells(tissue).size == 0
    tissue.positions[0, 0] += 0.5 * tissue.box[0]
    broken = set(unclosed_cells(tissue).tolist())
    assert broken and broken <= set(tissue.vertex_cells[0].tolist())


@pytest.mark.parametrize("scheme", ["rkc", "adaptive", "paper"])
def test_small_tissue_stretched_across_the_box_stops_with_a_clear_error(scheme):
    """A fuzz case that hung (the error-controlled schemes' steps shrank without end, the
    paper's inverted a cell): a 16-cell solid sheared at gd = 1 to strain 4 elongates its
    cells across half the box, where the minimum image, hence every area and force, is
    wrong.  It stops at the first output where that happens, naming it."""
    from rheoframe.models.vertex import BoxTooSmallError

    model = VertexModel(3.7, n_cells=16, seed=1, scheme=scheme)
    with pytest.raises(BoxTooSmallError, match=r"stretched across half the periodic box "
                                               r"\(side 4.382\) by t = 3.7 \(strain 3.7\)"):
        model.respond(Flow.simple_shear(1.0), np.linspace(0.0, 4.0, 41))
    r = model.respond(Flow.simple_shear(1.0), np.linspace(0.0, 3.6, 37))   # still sound
    assert np.all(np.isfinite(r.stress))
