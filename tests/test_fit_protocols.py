"""A protocol declares what a fit needs (``axes``, ``axis_setting``, ``for_data``): one
defined only here is fittable without an edit of ``rheoframe.fit``."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

import rheoframe as rf
import rheoframe.fit as rff
from rheoframe.fit import grid
from rheoframe.protocols import base
from rheoframe.validation import Real, RealArray

G, LAM, RATE = 2.0, 3.0, 0.5


def _growth(t, G=G, lam=LAM):
    """UCM shear startup, exact: eta+(t) = Sigma_xy / rate = G lam (1 - exp(-t / lam))."""
    return G * lam * (1 - np.exp(-t / lam))


@pytest.fixture
def protocols(monkeypatch):
    """Two protocols defined here, registered only for the test (the registry is a copy)."""
    monkeypatch.setattr(base, "_REGISTRY", dict(base._REGISTRY))

    @dataclass(frozen=True)
    class ViscosityGrowth(base.Protocol):
        """Shear startup at ``rate`` reporting ``eta+(t) = S_xy(t) / rate`` at ``at``."""

        rate: float
        at: np.ndarray

        rules = {"rate": Real(0.0), "at": RealArray(0.0)}
        axes = ("time",)
        axis_setting = "at"

        def run(self, material, **options):
            base.check_material(self, material)
            with self.failures(material):
                r = material.respond(rf.Flow.simple_shear(self.rate), self.at, **options)
            return self.finish(r, outputs={"viscosity": r.shear_stress / self.rate})

    @dataclass(frozen=True)
    class Undeclared(ViscosityGrowth):
        """Declares axes but neither an axis setting nor its own ``for_data``."""

        axis_setting = None

    return ViscosityGrowth, Undeclared


def test_a_protocol_defined_outside_the_fit_is_fitted(protocols):
    """Exact UCM viscosity growth at irregular times: the fit runs the new protocol at the
    data's times and recovers G and lambda."""
    t = np.array([0.2, 0.5, 0.6, 1.5, 4.0, 9.0])
    assert grid.X_COLUMNS["ViscosityGrowth"] == ("time",)
    assert grid.axis_columns("ViscosityGrowth") == ("strain", "time", "rate", "frequency",
                                                   "amplitude")
    d = rff.Dataset("ViscosityGrowth", "time", t, {"viscosity": _growth(t)},
                    settings={"rate": RATE})
    cols = d.grid().run(rf.models.Maxwell(modulus=G, relaxation_time=LAM))
    np.testing.assert_array_equal(cols["time"], t)
    np.testing.assert_allclose(cols["viscosity"], _growth(t), rtol=1e-7)
    res = rff.fit(rff.FitProblem("Maxwell", [d], ["modulus", "relaxation_time"],
                                 initial={"modulus": 1.0, "relaxation_time": 1.0}))
    np.testing.assert_allclose(res.values, [G, LAM], rtol=1e-6)


def test_what_the_data_set_is_not_given_twice(protocols):
    t = np.array([0.5, 1.0])
    with pytest.raises(ValueError, match="settings.at comes from the data's 'time' column"):
        rff.Dataset("ViscosityGrowth", "time", t, {"viscosity": t},
                    settings={"rate": RATE, "at": t}).grid()
    with pytest.raises(ValueError, match=r"need an x column from \('time',\)"):
        rff.Dataset("ViscosityGrowth", "strain", t, {"viscosity": t})
    with pytest.raises(ValueError, match="declares no axis_setting: override "
                                         "Undeclared.for_data"):
        rff.Dataset("Undeclared", "time", t, {"viscosity": t}, settings={"rate": RATE}).grid()


def test_the_tables_follow_the_registry(protocols):
    """The derived tables list a protocol while it is registered, and only fittable ones."""
    names = set(grid.X_COLUMNS)
    assert {"ViscosityGrowth", "Undeclared", "Startup", "StepStrain"} <= names
    assert "Oscillatory" not in names
    assert dict(grid.MEASURED_AXES) == {"Creep": ("strain", "rate")}
    assert sorted(grid.RELAXATIONS) == ["Cessation", "Creep", "StepStrain"]
    with pytest.raises(ValueError, match="protocol 'Oscillatory' cannot be fitted"):
        grid.fittable_class("Oscillatory")


def test_declarations_of_the_built_in_protocols():
    """Each built-in protocol's declared axes, and a run on its data grid puts its outputs
    on the data's x values (the check the fit makes)."""
    P = rf.protocols
    assert {name: cls.axes for name, cls in P.registry().items() if cls.axes} == {
        "Startup": ("strain", "time"), "PlanarExtension": ("strain", "time"),
        "FlowCurve": ("rate",), "ExtensionalFlowCurve": ("rate",),
        "FrequencySweep": ("frequency",), "AmplitudeSweep": ("amplitude",),
        "StepStrain": ("time",), "Creep": ("time",), "Cessation": ("time",)}
    maxwell = rf.models.Maxwell(modulus=G, relaxation_time=LAM)
    cases = [("Startup", "strain", np.linspace(0.0, 2.0, 11), {"rate": RATE}),
             ("Startup", "time", np.array([0.1, 0.3, 0.35, 2.5]), {"rate": RATE}),
             ("PlanarExtension", "time", np.array([0.5, 1.5, 2.0]), {"rate": 0.1}),
             ("Creep", "time", np.geomspace(0.01, 10.0, 5), {"stress": 0.5}),
             ("FlowCurve", "rate", np.geomspace(0.01, 1.0, 3), {}),
             ("AmplitudeSweep", "amplitude", np.array([0.01, 0.5]), {})]
    for name, x_name, x, settings in cases:
        g = grid.ProtocolGrid(name, settings, x_name, x)
        g.check_axis(g.run(maxwell), name)
