"""rheoframe: rheology of biological tissue and soft matter.

Compose a model with a protocol::

    import rheoframe as rf
    r = rf.protocols.Startup(rate=1e-3, strain=10.0).run(rf.models.TissueModel(p0=3.7))

The core (this package) imports none of its plug-ins and subpackages: ``rf.models`` and
``rf.protocols`` (the top-level ``models/`` and ``protocols/`` folders), ``rf.fit`` and
``rf.sweep`` are attributes loaded on first use (a module ``__getattr__``, as scipy does), and
so are sympy, numba, pandas, matplotlib and ``scipy.interpolate``.
"""

from __future__ import annotations

import importlib

from rheoframe._version import __version__ as __version__
from rheoframe.analysis.response import FlowCurveResponse, Response, Result, ResultFileError, load
from rheoframe.constitutive.fields import Parameter, Scalar, SymmetricTensor
from rheoframe.constitutive.model import ConstitutiveModel
from rheoframe.flow import Flow, FlowHistory, ShearStress
from rheoframe.material import Capabilities, Material, NotSupported, SteadyState
from rheoframe.solvers import (
    DOP853,
    Auto,
    Event,
    Odeint,
    Radau,
    Rosenbrock,
    Scipy,
    Solver,
    SolverError,
    StiffnessError,
)
from rheoframe.solving.events import Crossing

#: Subpackages loaded on first attribute access.
_LAZY = ("models", "protocols", "fit", "sweep")

__all__ = ["models", "protocols", "fit", "sweep", "Flow", "FlowHistory", "ShearStress", "Material",
           "Capabilities", "NotSupported", "SteadyState", "ConstitutiveModel", "Result",
           "Response", "FlowCurveResponse", "ResultFileError", "load", "Scalar",
           "SymmetricTensor", "Parameter", "Crossing", "Event", "Solver", "Auto", "Rosenbrock",
           "Radau", "DOP853", "Scipy", "Odeint", "SolverError", "StiffnessError"]


def __getattr__(name: str):
    """Load a subpackage (``models``, ``protocols``, ``fit``, ``sweep``) on first use."""
    if name in _LAZY:
        return importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
