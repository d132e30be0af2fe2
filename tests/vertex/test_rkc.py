"""The Runge-Kutta-Chebyshev scheme (``scheme="rkc"``): spectral radius, order, stability,
agreement with the paper's scheme, bit-for-bit resume."""

import numpy as np
import pytest

from rheoframe.flow import Flow
from rheoframe.models.vertex import VertexModel
from rheoframe.models.vertex import run as run_module
from rheoframe.models.vertex.checkpoint import load_checkpoint
from rheoframe.models.vertex.dynamics import advance
from rheoframe.models.vertex.rkc import _rkc_step, _spectral_radius
from rheoframe.models.vertex.system import System


def _velocity_jacobian(system, gd, eps=1e-6):
    """Dense Jacobian of ``v = F / zeta + gd y x_hat`` by central differences, (2N_v, 2N_v)."""
    pos = system.tissue.positions
    x = pos.copy()
    n = x.size
    jac = np.empty((n, n))
    for k in range(n):
        cols = []
        for sign in (1.0, -1.0):
            pos[:] = x
            pos.flat[k] += sign * eps
            system.compute()
            v = system.force.copy() / system.parameters.zeta
            v[:, 0] += gd * pos[:, 1]
            cols.append(v.ravel())
        jac[:, k] = (cols[0] - cols[1]) / (2 * eps)
    pos[:] = x
    system.compute()
    return jac


def _velocity_at(system, gd):
    system.compute()
    v = system.force / system.parameters.zeta
    v[:, 0] += gd * system.tissue.positions[:, 1]
    return v


@pytest.mark.parametrize("p0", [3.6, 3.9])
def test_spectral_radius_matches_the_dense_jacobian(p0):
    """The power-iteration estimate (without its 1.2 safety factor) against the largest
    |eigenvalue| of the finite-difference Jacobian, on a 16-cell solid and a liquid."""
    gd = 0.1
    system = VertexModel(p0, n_cells=16, seed=3, scheme="rkc").system()
    exact = np.max(np.abs(np.linalg.eigvals(_velocity_jacobian(system, gd))))
    t = system.tissue
    x0 = t.positions.copy()
    v0 = _velocity_at(system, gd)
    scratch = system.scratch()
    rho = _spectral_radius(
        system.mesh, t.lattice, t.strain, gd, system.targets, system.work,
        1.0 / system.parameters.zeta, x0, v0, scratch[6], scratch[5], scratch[4],
    )  # fmt: skip
    assert rho / 1.2 == pytest.approx(exact, rel=0.03)
    np.testing.assert_array_equal(t.positions, x0)  # positions restored


def test_rkc_step_is_second_order():
    """One RKC2 step of size h from a sheared solid: the error against a tight Heun
    reference falls as h^3 (the local error of a second-order method), for several stage
    counts (the Chebyshev coefficients and stage times)."""
    gd = 0.2
    model = VertexModel(3.6, n_cells=16, seed=0, scheme="rkc")
    base = model.system()
    advance(base, 0.0, 2.0, gd)  # away from the rest state: a curved trajectory
    strain0 = base.tissue.strain
    lattice = base.tissue.lattice

    def fresh():
        system = System(base.tissue.copy(), model.physics)
        return system, system.tissue.positions

    def step(h, s):
        system, pos = fresh()
        x0 = pos.copy()
        v0 = _velocity_at(system, gd).copy()
        sc = system.scratch()
        ok = _rkc_step(
            system.mesh, lattice, system.targets, system.work, 1.0 / model.physics.zeta,
            strain0, 2.0, h, gd, 0.0, s, x0, v0, sc[2], sc[4],
        )  # fmt: skip
        assert ok
        return pos.copy()

    def heun(h, n=400):  # positions kept unwrapped, the box strain advanced exactly
        system, pos = fresh()
        for k in range(n):
            x = pos.copy()
            system.tissue.strain = strain0 + gd * h * k / n
            v = _velocity_at(system, gd).copy()
            pos[:] = x + (h / n) * v
            system.tissue.strain = strain0 + gd * h * (k + 1) / n
            pos[:] = x + (h / (2 * n)) * (v + _velocity_at(system, gd))
        return pos.copy()

    # h rho <= 0.5: the classical regime (for h rho >> 1 the stiff components' local error
    # is of lower order, the known order reduction of RKC methods)
    for s in (2, 4, 12):
        errors = [np.max(np.abs(step(h, s) - heun(h))) for h in (0.04, 0.02)]
        assert 6.0 < errors[0] / errors[1] < 10.0, (s, errors)


def test_stable_far_beyond_the_euler_bound_and_agrees_with_the_paper():
    """A slow startup of a solid without T1s: rkc takes steps many times Euler's stability
    bound 2 / rho and ends where the paper's scheme ends."""
    flow, times = Flow.simple_shear(1e-3), np.linspace(0, 0.2, 5) / 1e-3
    kw = dict(p0=3.6, n_cells=32, seed=0)
    paper = VertexModel(**kw, scheme="paper").respond(flow, times)
    model = VertexModel(**kw, scheme="rkc")
    rkc = model.respond(flow, times)
    assert rkc["t1_count"][-1] == 0 == paper["t1_count"][-1]
    system = model.system()
    advance(system, 0.0, times[-1], 1e-3)
    euler_steps = times[-1] * (system.rho / 1.2) / 2
    assert rkc.info["steps"] < 0.1 * euler_steps
    scale = np.max(np.abs(paper.shear_stress))
    assert np.max(np.abs(rkc.stress - paper.stress)) < 1e-3 * scale
    np.testing.assert_allclose(rkc.strain, flow.strain(times), rtol=1e-12, atol=1e-15)


def test_rkc_agrees_with_paper_within_run_to_run_noise():
    """A startup with T1s (p0 = 3.9, 32 cells, three seeds): the seed-averaged shear stress
    of the two schemes differs by less than its standard error at every output."""
    flow, times = Flow.simple_shear(0.05), np.linspace(0, 1.0, 11) / 0.05
    curves = {"paper": [], "rkc": []}
    t1 = 0
    for seed in range(3):
        for scheme in curves:
            r = VertexModel(3.9, n_cells=32, seed=seed, scheme=scheme).respond(flow, times)
            curves[scheme].append(r.shear_stress)
            t1 += r["t1_count"][-1]
    assert t1 > 0
    paper, rkc = np.array(curves["paper"]), np.array(curves["rkc"])
    se = paper.std(axis=0, ddof=1) / np.sqrt(3)
    diff = np.abs(rkc.mean(axis=0) - paper.mean(axis=0))
    assert np.all(diff[1:] < se[1:]), (diff, se)


@pytest.mark.parametrize("scheme", ["rkc", "multirate"])
def test_rkc_resume_is_bit_for_bit_from_a_mid_chunk_checkpoint(tmp_path, monkeypatch, scheme):
    """A checkpoint taken between outputs, mid-way between two spectral-radius estimates,
    resumes to the uninterrupted run (the step, rho and its age are part of the state), for
    rkc and for multirate (whose state is rkc's)."""
    flow, times = Flow.simple_shear(0.02), np.linspace(0, 40, 9)
    model = VertexModel(3.9, n_cells=16, seed=2, scheme=scheme)
    full = model.respond(flow, times)
    path, copy = tmp_path / "mid.npz", tmp_path / "copy.npz"
    save = run_module.save_checkpoint

    def save_and_keep_one(target, tissue, time, records, header):
        out = save(target, tissue, time, records, header)
        if times[5] < time < times[6] and 0 < header["rho"][1] and not copy.exists():
            copy.write_bytes(target.read_bytes())
        return out

    monkeypatch.setattr(run_module, "save_checkpoint", save_and_keep_one)
    monkeypatch.setattr(run_module.run_shear, "__kwdefaults__",
                        dict(run_module.run_shear.__kwdefaults__, chunk_steps=1))  # fmt: skip
    chunked = model.respond(flow, times, checkpoint=path, checkpoint_interval=0.0)
    np.testing.assert_array_equal(chunked.stress, full.stress)  # chunking changes nothing
    _, time, _, header = load_checkpoint(copy)
    assert times[5] < time < times[6] and 0 < header["rho"][1] < 25
    resumed = VertexModel(3.9, n_cells=16, seed=2, scheme=scheme).respond(
        flow, times, checkpoint=copy, resume=True
    )
    assert resumed.info["resumed_from"] == 6
    for name in full.fields:
        np.testing.assert_array_equal(resumed[name], full[name])


def _first_t1_time(model, rate, t_end):
    """Start time of the step whose T1 pass makes the first T1, and the steps taken."""
    system, time, steps = model.system(), 0.0, 0
    while time < t_end:
        start = time
        time, _, n_t1 = advance(system, time, t_end, rate, max_steps=1)
        steps += 1
        if n_t1:
            return start, steps
    pytest.fail("no T1")


def test_t1_comes_when_the_edge_crosses_l_c_despite_long_steps():
    """Slow shear of a 32-cell solid (gd = 1e-3): the first T1 comes at the paper scheme's
    time to within 0.05, although rkc's steps average several time units: the step is capped
    to land a shrinking edge just below l_c (without the cap it comes 0.25 late)."""
    kw = dict(p0=3.8, n_cells=32, seed=1)
    paper, _ = _first_t1_time(VertexModel(**kw, scheme="paper"), 1e-3, 200.0)
    rkc, steps = _first_t1_time(VertexModel(**kw, scheme="rkc"), 1e-3, 200.0)
    assert paper / steps > 2.0  # long steps
    assert abs(rkc - paper) < 0.05, (rkc, paper)


def test_force_evaluations_are_counted_per_scheme():
    """``info`` counts every force evaluation: one per step attempt of the one-evaluation
    schemes (``paper``, ``adaptive``) plus one at the start of each output interval; for
    ``rkc`` at least two per attempt (its stages) plus its power iterations, each of 2-50
    evaluations and renewed at least every 25 accepted steps."""
    flow, times = Flow.simple_shear(1e-3), np.linspace(0, 0.2, 5) / 1e-3
    intervals = times.size - 1
    info = {scheme: VertexModel(p0=3.6, n_cells=32, seed=0, scheme=scheme)
            .respond(flow, times).info for scheme in ("paper", "adaptive", "rkc")}
    for scheme in ("paper", "adaptive"):
        i = info[scheme]
        assert i["force_evaluations"] == i["steps"] + i["rejected_steps"] + intervals
        assert i["spectral_estimates"] == 0 == i["spectral_evaluations"]
    i = info["rkc"]
    attempts = i["steps"] + i["rejected_steps"]
    assert i["spectral_estimates"] >= i["steps"] / 25
    assert (2 * i["spectral_estimates"] <= i["spectral_evaluations"]
            <= 50 * i["spectral_estimates"])
    assert i["force_evaluations"] >= 2 * attempts + i["spectral_evaluations"] + intervals
