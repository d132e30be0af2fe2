"""The symbolic derivation against the paper's component equations and textbook UCM."""

import subprocess
import sys

import numpy as np
import pytest
import sympy as sp

import rheoframe as rf
from rheoframe.constitutive.codegen import compiled_system
from rheoframe.constitutive.derive import RATE, SIGNED_RATE, derive
from rheoframe.models import FluidityMaxwell, Maxwell, TissueModel

SHEAR = rf.Flow.simple_shear(1.0)


def _raw(model_cls, shape=SHEAR.shape):
    """Time-clock equations of the raw fields, at a positive rate (``|gd| = gd``)."""
    system = derive(model_cls, shape, clock="time", transform=False)
    return {str(y): f.subs(SIGNED_RATE, RATE)
            for y, f in zip(system.y, system.rhs, strict=True)}, system


def test_tissue_simple_shear_equals_paper_supplement():
    rhs, system = _raw(TissueModel)
    p, sxx, sxy, syy, a = sp.symbols(
        "perimeter orientation_xx orientation_xy orientation_yy fluidity", real=True)
    C, tau0, p0, p0s, alpha, beta, tau_p = system.c[:-1]
    assert system.c[-1] == SIGNED_RATE
    gd = RATE
    P = p0s + alpha * (sxx**2 + 2 * sxy**2 + syy**2)       # sigma_ij sigma_ij, trace included
    f = beta * gd / (1 + tau0 * gd / 2)
    paper = {
        "perimeter": gd + (p0 - P) * (p - P) / tau_p - (p - P) ** 2 / tau_p,
        "orientation_xy": gd * (1 + syy) - a * sxy,
        "orientation_xx": 2 * gd * sxy - a * sxx,
        "orientation_yy": -a * syy,
        "fluidity": gd * (-a + f),
    }
    assert set(rhs) == set(paper)
    for name, expr in paper.items():
        assert sp.simplify(rhs[name] - expr) == 0, name
    # the stress: C (p - p0) times the deviator; its xy component is the supplement's
    assert sp.simplify(system.stress[0, 1] - C * (p - p0) * sxy) == 0


def test_negative_rate_drives_perimeter_and_fluidity_by_its_magnitude():
    system = derive(TissueModel, SHEAR.shape, clock="time", transform=False)
    rhs = dict(zip(map(str, system.y), system.rhs, strict=True))
    neg = sp.Symbol("r", positive=True)
    flipped = {k: v.subs(SIGNED_RATE, -neg) for k, v in rhs.items()}
    same = {k: v.subs(SIGNED_RATE, neg) for k, v in rhs.items()}
    assert sp.simplify(flipped["perimeter"] - same["perimeter"]) == 0
    assert sp.simplify(flipped["fluidity"] - same["fluidity"]) == 0
    assert sp.simplify(flipped["orientation_xy"] - same["orientation_xy"]) != 0


def test_literal_main_text_convention_swaps_x_and_y():
    """``K_ij = gd delta_iy delta_jx`` read with ``K_ij = d_j v_i`` is shear along y: the
    supplement's equations with x and y exchanged (docs/conventions.md)."""
    rhs, _ = _raw(TissueModel, shape=((0, 0), (1, 0)))
    sxx, sxy, syy, a = sp.symbols("orientation_xx orientation_xy orientation_yy fluidity",
                                  real=True)
    assert sp.simplify(rhs["orientation_xy"] - (RATE * (1 + sxx) - a * sxy)) == 0
    assert sp.simplify(rhs["orientation_yy"] - (2 * RATE * sxy - a * syy)) == 0
    assert sp.simplify(rhs["orientation_xx"] - (-a * sxx)) == 0


def test_ucm_equals_textbook():
    rhs, system = _raw(Maxwell)
    sxx, sxy, syy = sp.symbols("orientation_xx orientation_xy orientation_yy", real=True)
    G, lam = system.c[:-1]
    gd = RATE
    textbook = {  # upper-convected Maxwell for c = sigma + I in simple shear
        "orientation_xx": 2 * gd * sxy - sxx / lam,
        "orientation_xy": gd * syy + gd - sxy / lam,
        "orientation_yy": -syy / lam,
    }
    for name, expr in textbook.items():
        assert sp.simplify(rhs[name] - expr) == 0, name
    assert system.stress == G * sp.Matrix([[sxx, sxy], [sxy, syy]])


def test_planar_extension_ucm():
    rhs, system = _raw(Maxwell, shape=rf.Flow.planar_extension(1.0).shape)
    sxx, sxy, syy = sp.symbols("orientation_xx orientation_xy orientation_yy", real=True)
    lam = system.c[1]
    assert sp.simplify(rhs["orientation_xx"] - (2 * RATE * sxx + 2 * RATE - sxx / lam)) == 0
    assert sp.simplify(rhs["orientation_yy"] - (-2 * RATE * syy - 2 * RATE - syy / lam)) == 0
    assert sp.simplify(rhs["orientation_xy"] - (-sxy / lam)) == 0


ALL_ZERO = frozenset({"orientation_xx", "orientation_xy", "orientation_yy"})


def test_pruning_simple_shear_from_rest():
    system = derive(TissueModel, SHEAR.shape, zero=ALL_ZERO)
    assert [v.label for v in system.pruned] == ["orientation_yy"]
    assert [v.label for v in system.variables] == ["perimeter", "orientation_xx",
                                                   "orientation_xy", "fluidity"]


def test_pruning_planar_extension_and_nonzero_start():
    ext = derive(Maxwell, rf.Flow.planar_extension(1.0).shape, zero=ALL_ZERO)
    assert [v.label for v in ext.pruned] == ["orientation_xy"]
    # with syy != 0 initially nothing may be pruned except what stays zero
    shear = derive(Maxwell, SHEAR.shape, zero=frozenset({"orientation_xx"}))
    assert shear.pruned == ()


def test_strain_clock_and_rescaled_fluidity():
    system = derive(FluidityMaxwell, SHEAR.shape, zero=ALL_ZERO)
    rhs = {v.label: f for v, f in zip(system.variables, system.rhs, strict=True)}
    a_hat = sp.Symbol("fluidity", real=True)
    par = dict(zip(system.parameters, system.c, strict=True))
    beta, tau0 = par["beta"], par["tau0"]
    # d(a/gd)/dgamma = b - a/gd with b = beta / (1 + tau0 gd / 2): rate enters only via b
    assert sp.simplify(rhs["fluidity"] - (beta / (1 + tau0 * RATE / 2) - a_hat)) == 0


@pytest.mark.parametrize("model", [TissueModel(p0=3.9), Maxwell(), FluidityMaxwell()])
def test_jacobian_matches_finite_differences(model):
    flow = rf.Flow.simple_shear(0.05)
    system = compiled_system(type(model), flow, zero=ALL_ZERO)
    rng = np.random.default_rng(1)
    y = rng.uniform(0.1, 1.0, system.size)
    c = np.array([model.parameters[k] for k in system.parameters[:-1]] + [flow.rate])
    J = np.empty((system.size, system.size))
    system.jacobian(y, c, J)
    fd = np.empty_like(J)
    fp, fm = np.empty(system.size), np.empty(system.size)
    for j in range(system.size):
        h = 1e-6 * max(1.0, abs(y[j]))
        yp, ym = y.copy(), y.copy()
        yp[j] += h
        ym[j] -= h
        system.rhs(yp, c, fp)
        system.rhs(ym, c, fm)
        fd[:, j] = (fp - fm) / (2 * h)
    np.testing.assert_allclose(J, fd, rtol=1e-6, atol=1e-6 * np.abs(J).max())


def test_warm_start_does_no_sympy_work(tmp_path):
    code = ("import sys, numpy as np, rheoframe as rf\n"
            "rf.protocols.Startup(1e-3, 1.0, n=5).run(rf.models.TissueModel(p0=3.9))\n"
            "print('sympy' in sys.modules)\n")
    env = {"RHEOFRAME_CACHE_DIR": str(tmp_path), "PATH": "/usr/bin:/bin"}
    cold = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=env, check=True)
    warm = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=env, check=True)
    assert cold.stdout.strip() == "True"
    assert warm.stdout.strip() == "False"
    assert list(tmp_path.glob("rf_tissuemodel_*.py"))
