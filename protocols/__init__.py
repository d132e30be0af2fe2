"""Deformation protocols: each builds a flow, asks a material, and post-processes.

Every protocol subclasses :class:`Protocol` (``run(material, **options)``, ``to_dict()`` /
``Protocol.from_dict()``, validation on construction) and is registered by class name
(:func:`get`, :func:`registry`).  A protocol never looks inside a material: it uses the
material interface and declared capabilities of :mod:`rheoframe.material`.
"""

from .base import Protocol, get, registry
from .cessation import Cessation
from .creep import Creep
from .extension import ExtensionalFlowCurve, PlanarExtension
from .flow_curve import FlowCurve
from .oscillatory import AmplitudeSweep, FrequencySweep, Oscillatory, OscillatoryResult, SweepResult
from .startup import Startup
from .step_strain import StepStrain

__all__ = ["Protocol", "get", "registry", "Creep", "Startup", "FlowCurve", "StepStrain",
           "Cessation", "PlanarExtension", "ExtensionalFlowCurve", "Oscillatory",
           "FrequencySweep", "AmplitudeSweep", "OscillatoryResult", "SweepResult"]
