"""FitResult.plot(): the figure rheoframe fit writes, with units, at the paper's 300 dpi."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.figure import Figure
from PIL import Image

import rheoframe.fit as rff
from rheoframe.fit.output import DEFAULT_DPI, write_outputs

FIGURE_SIZE = (4.6, 4.4)     # inches per observed column, the paper panels' width


@pytest.fixture(scope="module")
def maxwell_fit():
    """A Maxwell startup with 2 % noise and its errors, and its fit."""
    rng = np.random.default_rng(0)
    x = np.linspace(0.0, 3.0, 16)
    y = 2.0 * 0.5 * 3.0 * (1 - np.exp(-x / 1.5))
    startup = rff.Dataset("Startup", "strain", x, {"shear_stress": y + 0.02 * rng.normal(size=16)},
                          {"shear_stress": np.full(16, 0.02)}, {"rate": 0.5}, label="startup")
    problem = rff.FitProblem("Maxwell", [startup], ["modulus", "relaxation_time"])
    return problem, rff.fit(problem)


def test_plot_draws_data_fit_and_residuals_with_units(maxwell_fit):
    problem, result = maxwell_fit
    fig = result.plot()
    assert isinstance(fig, Figure)
    top, bottom = fig.axes
    assert tuple(fig.get_size_inches()) == pytest.approx(FIGURE_SIZE)
    d = problem.datasets[0]
    bars = top.containers[0]                      # the data with their error bars
    np.testing.assert_array_equal(bars.lines[0].get_ydata(), d.observed["shear_stress"])
    fit_line = top.get_lines()[-1]
    xs = fit_line.get_xdata()
    assert xs.size > 10 * d.x.size           # the fitted curve on a fine grid
    expected = problem.predict(result.values, d, xs)["shear_stress"]
    np.testing.assert_allclose(fit_line.get_ydata(), expected, rtol=1e-12)
    np.testing.assert_allclose(bottom.get_lines()[-1].get_ydata(),
                               result.residuals[0]["shear_stress"], rtol=1e-12)
    assert top.get_ylabel() == r"shear stress $\Sigma_{xy}$ (stress units)"
    assert bottom.get_xlabel() == r"strain $\gamma$ (dimensionless)"
    assert bottom.get_ylabel() == "residual / error\n(dimensionless)"
    assert result.plot("startup").axes[0].get_ylabel() == top.get_ylabel()   # by label
    with pytest.raises(ValueError, match="no data set labelled 'nope'"):
        result.plot("nope")
    with pytest.raises(ValueError, match="must be a label or an index"):
        result.plot(1)


def test_written_figure_is_the_plot_at_300_dpi(maxwell_fit, tmp_path):
    problem, result = maxwell_fit
    assert DEFAULT_DPI == 300
    png = write_outputs(problem, result, tmp_path)["figures"][0]
    with Image.open(png) as image:
        assert image.size == tuple(round(s * 300) for s in FIGURE_SIZE)
        assert image.info["dpi"] == pytest.approx((300, 300), abs=0.01)


def test_axis_labels_carry_units():
    from rheoframe.fit.output import axis_label

    assert axis_label("rate", "FlowCurve") == (r"shear rate $\dot\gamma$", "1/time")
    assert axis_label("rate", "ExtensionalFlowCurve")[0] == r"extension rate $\dot\epsilon$"
    assert axis_label("compliance", "Creep")[1] == "1/stress"
    assert axis_label("time", "Creep")[1] == "time units"
    assert axis_label("fluidity") == ("fluidity", "units of the data")


def test_plot_needs_the_problem():
    """A FitResult rebuilt without its problem cannot redraw the curve: a clear error."""
    names = ["a"]
    result = rff.FitResult.from_jacobian(names, np.array([1.0]), np.ones((3, 1)), np.zeros(3),
                                         weighted=True, split=lambda r: [], at_bounds=[],
                                         fixed=[], success=True, message="", nfev=1)
    with pytest.raises(ValueError, match="holds no FitProblem"):
        result.plot()
