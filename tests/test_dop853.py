"""The compiled DOP853 (explicit, order 8) solver: order, dense output, events, kinks, the
stiffness test and :class:`~rheoframe.solvers.Auto`'s switch to RODAS5.

The kernel tests integrate a linear problem with a closed form by
:func:`rheoframe.solvers.dop853.integrate` at fixed steps (``first_step = max_step = h``,
an error scale no step fails); orders are slopes of ``log(error)`` against ``log(h)``.
The solver tests go through the public API against closed forms (Maxwell), against
scipy's own DOP853 and against the compiled implicit methods at tight tolerances.
"""

import numpy as np
import pytest
from numba import njit

import rheoframe as rf
from rheoframe.models import Maxwell, TissueModel
from rheoframe.solvers import DOP853, STATISTICS, SolverError, StiffnessError, dop853
from rheoframe.solvers.rosenbrock import Controller, Tolerances


@njit
def _linear_rhs(y, c, out):
    """``x' = -x + 2 v``, ``v' = -2 x - v``: ``x = exp(-t) cos 2t``, ``v = -exp(-t) sin 2t``."""
    out[0] = -y[0] + 2.0 * y[1]
    out[1] = -2.0 * y[0] - y[1]


@njit
def _no_event(y, c):
    return y[0]


@njit
def _run(tolerances, controller, y0, c, s_out, Y, stats, result):
    return dop853.integrate(_linear_rhs, _no_event, Tolerances(*tolerances),
                            Controller(*controller), y0, c, s_out, np.full(2, -np.inf),
                            np.zeros(0), 0, 0.0, Y, stats, result, y0.size)


def _fixed(h, s_out):
    """States at ``s_out`` with fixed steps ``h`` (every step accepted) and the counts."""
    Y = np.empty((s_out.size, 2))
    stats = np.zeros(4, dtype=np.int64)
    tolerances = tuple(Tolerances(0.5, np.full(2, 1e3), 0.0))
    controller = tuple(Controller(h, h, 10**6, 0.9, 0.333, 6.0, 0.25))
    assert _run(tolerances, controller, np.array([1.0, 0.0]), np.zeros(1), s_out, Y, stats,
                np.zeros(2)) == 0
    return Y, stats


def _exact(t):
    return np.stack([np.exp(-t) * np.cos(2 * t), -np.exp(-t) * np.sin(2 * t)], axis=-1)


def _orders(hs, errors):
    return np.diff(np.log(errors)) / np.diff(np.log(hs))


def test_eighth_order_at_the_steps_and_seventh_in_between():
    """At the step ends the error falls like ``h**8`` (a wrong coefficient drops it to 1-4);
    the dense output between them at least like ``h**7``; twelve new right-hand sides per
    step, three more on each step with outputs."""
    hs = np.array([0.4, 0.2, 0.1])
    at_steps, between = [], []
    for h in hs:
        ends = np.arange(0.0, 4.0 + h / 2, h)
        Y, stats = _fixed(h, ends)
        assert stats[0] == ends.size - 1 and stats[1] == 0
        dense = stats[2] - 1 - 12 * stats[0]          # f(y0), then 12 a step and 3 a dense
        assert dense % 3 == 0 and 0 < dense <= 3 * stats[0]
        at_steps.append(np.abs(Y - _exact(ends)).max())
        mids = np.concatenate([[0.0], ends[:-1] + 0.37 * h])
        Y, _ = _fixed(h, mids)
        between.append(np.abs(Y - _exact(mids)).max())
    assert np.all((7.5 < _orders(hs, at_steps)) & (_orders(hs, at_steps) < 8.6))
    assert np.all(_orders(hs, between) > 6.8)


G, LAM, RATE = 2.0, 0.5, 3.0
MAXWELL = Maxwell(modulus=G, relaxation_time=LAM)


def test_maxwell_startup_against_its_closed_form_and_the_contract():
    """``S_xy = G lam gd (1 - exp(-t/lam))``; the :data:`STATISTICS` keys (no Jacobian, no
    LU); the error falls with ``rtol``."""
    times = np.linspace(0.0, 3.0, 31)
    exact = G * LAM * RATE * (1 - np.exp(-times / LAM))
    errors = []
    for rtol in (1e-4, 1e-6, 1e-8, 1e-10):
        r = MAXWELL.respond(rf.Flow.simple_shear(RATE), times, solver=DOP853(rtol=rtol))
        errors.append(np.abs(r.shear_stress - exact).max() / exact.max())
        assert errors[-1] < 20 * rtol
    assert np.all(np.diff(np.log10(errors)) < -1.0), errors
    stats = r.info["stats"]
    assert tuple(stats) == STATISTICS and all(isinstance(v, int) for v in stats.values())
    assert stats["jacobian_evaluations"] == stats["lu_decompositions"] == 0
    assert r.info["solver"] == {"name": "DOP853", "rtol": 1e-10, "atol": 0.0,
                                "scale_floor": 1e-7}


def test_events_in_the_kernel_and_by_root_finding():
    """The upward shear-stress crossing (located in the kernel on the dense output) and a
    general, terminal one (root finding) against the closed form's crossing time."""
    level = 0.5 * G * LAM * RATE
    exact = -LAM * np.log(1 - level / (G * LAM * RATE))
    times = np.linspace(0.0, 3.0, 7)
    native = MAXWELL.respond(rf.Flow.simple_shear(RATE), times, solver=DOP853(rtol=1e-10),
                             events={"shear_stress": level})
    assert native.info["events"]["shear_stress"]["time"] == pytest.approx(exact, rel=1e-9)
    stop = MAXWELL.respond(rf.Flow.simple_shear(RATE), times, solver=DOP853(rtol=1e-10),
                           events={"shear_stress": level}, stop_at_event=True)
    assert np.all(np.isnan(stop.shear_stress[times > exact]))
    general = MAXWELL.respond(rf.Flow.simple_shear(RATE), times, solver=DOP853(rtol=1e-10),
                              events=[rf.Crossing(lambda s, S: S[0, 1], level, terminal=True,
                                                  name="stop")])
    assert general.info["events"]["stop"]["time"] == pytest.approx(exact, rel=1e-8)
    assert np.all(np.isfinite(general.shear_stress[times <= exact]))


OSCILLATION = rf.Flow.oscillatory_shear(1.0, 1.0)
TIMES = np.linspace(0.0, 4 * np.pi, 401)


def test_lands_on_the_kinks_of_an_oscillation_and_agrees_with_the_implicit_methods():
    """Large-amplitude oscillation from rest (kinks of ``|gd|`` at the zeros of ``cos t``),
    401 outputs, mostly between steps: DOP853 at rtol = 1e-10 agrees with RODAS5P and with
    Radau IIA to 1e-8 of the amplitude; at rtol = 1e-6 it stays within 1e-5 of them."""
    model = TissueModel(p0=3.7)
    ref = model.respond(OSCILLATION, TIMES,
                        solver=rf.Rosenbrock("RODAS5P", rtol=1e-11, atol=1e-14)).shear_stress
    scale = np.abs(ref).max()
    for rtol, bound in ((1e-10, 1e-8), (1e-6, 1e-5)):
        r = model.respond(OSCILLATION, TIMES, solver=DOP853(rtol=rtol, atol=1e-14))
        assert np.abs(r.shear_stress - ref).max() < bound * scale
    radau = model.respond(OSCILLATION, TIMES, solver=rf.Radau(rtol=1e-11, atol=1e-14))
    assert np.abs(radau.shear_stress - ref).max() < 1e-8 * scale


def test_agrees_with_scipys_dop853_and_takes_as_many_steps():
    """The same method as ``solve_ivp(method="DOP853")`` (the same coefficients, error
    estimate and controller constants), but landing on the kinks: on one half period
    without kinks inside, the two agree to their tolerance and take about the same steps."""
    model = TissueModel(p0=3.7)
    times = np.linspace(0.0, 0.5 * np.pi, 51)          # up to the first kink
    ours = model.respond(OSCILLATION, times, solver=DOP853(rtol=1e-9, atol=1e-14))
    theirs = model.respond(OSCILLATION, times, solver=rf.Scipy("DOP853", rtol=1e-9, atol=1e-14))
    scale = np.abs(theirs.shear_stress).max()
    assert np.abs(ours.shear_stress - theirs.shear_stress).max() < 1e-8 * scale
    n_ours = ours.info["stats"]["rhs_evaluations"]
    n_theirs = theirs.info["stats"]["rhs_evaluations"]
    assert 0.5 < n_ours / n_theirs < 2.0


def test_the_stiffness_test_stops_it_and_auto_switches_to_rodas5():
    """On the stiff startup (strain clock, ``tau_p`` 1e4 times shorter than a unit of strain)
    DOP853 stops with :class:`StiffnessError` (what it cost attached); :class:`Auto` on a
    stiff oscillation (``tau_p = 1e-4``) gives exactly RODAS5's answer, its statistics
    those of RODAS5 plus the stopped attempt."""
    model = TissueModel(p0=3.7)
    with pytest.raises(StiffnessError, match="stiff") as caught:
        rf.protocols.Startup(1e-3, 10.0, n=11).run(model, solver=DOP853())
    assert isinstance(caught.value, SolverError)
    stiff = TissueModel(p0=3.7, tau_p=1e-4)
    auto = stiff.respond(OSCILLATION, TIMES[:101])
    rodas = stiff.respond(OSCILLATION, TIMES[:101], solver=rf.Rosenbrock())
    np.testing.assert_array_equal(auto.stress, rodas.stress)
    with pytest.raises(StiffnessError) as attempt:
        stiff.respond(OSCILLATION, TIMES[:101], solver=DOP853())
    assert attempt.value.stats["steps"] > 0
    from rheoframe.solving.bind import bind

    bound = bind(stiff, OSCILLATION)
    explicit = rf.solvers.Auto().choose(OSCILLATION.kinks(0.0, TIMES[100]))
    assert explicit == DOP853(rtol=rf.solvers.DOP853_RTOL * 1e-7)
    with pytest.raises(StiffnessError) as raw:
        explicit.solve(bound.system, bound.y0, bound.constants, TIMES[:101],
                       jumps=OSCILLATION.kinks(0.0, TIMES[100]))
    for key in STATISTICS:
        assert auto.info["stats"][key] == rodas.info["stats"][key] + raw.value.stats[key]


def test_bad_settings_name_the_parameter():
    with pytest.raises(ValueError, match="rtol"):
        DOP853(rtol=2.0)
    with pytest.raises(ValueError, match="atol"):
        DOP853(atol=-1.0)
    with pytest.raises(ValueError, match="scale_floor"):
        DOP853(scale_floor=1.5)
    with pytest.raises(ValueError, match="max_steps"):
        DOP853(max_steps=0)
    with pytest.raises(ValueError, match="max_step"):
        DOP853(max_step=0.0)
    with pytest.raises(SolverError, match="maximum number of steps"):
        MAXWELL.respond(rf.Flow.simple_shear(RATE), [0.0, 3.0],
                        solver=DOP853(rtol=1e-10, max_steps=3))
