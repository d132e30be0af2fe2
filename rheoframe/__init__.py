"""rheoframe: rheology of biological tissue and soft matter.

Compose a model with a protocol::

    import rheoframe as rf
    r = rf.protocols.Startup(rate=1e-3, strain=10.0).run(rf.models.TissueModel(p0=3.7))
"""

from . import models, protocols
from ._version import __version__ as __version__
from .fields import Parameter, Scalar, SymmetricTensor
from .flow import Flow, FlowHistory
from .material import Material, SteadyState
from .model import ConstitutiveModel
from .response import FlowCurveResponse, Response, load
from .solvers import Odeint, Rosenbrock, Scipy, SolverError

__all__ = ["models", "protocols", "Flow", "FlowHistory", "Material", "SteadyState",
           "ConstitutiveModel", "Response", "FlowCurveResponse", "load", "Scalar",
           "SymmetricTensor", "Parameter", "Rosenbrock", "Scipy", "Odeint", "SolverError"]
