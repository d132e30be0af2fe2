"""Deformation protocols: each builds a flow, asks a material, and post-processes.

A protocol never looks inside a model; it needs only the material interface of
:mod:`rheoframe.material`.
"""

from .cessation import Cessation
from .creep import Creep
from .extension import ExtensionalFlowCurve, PlanarExtension
from .flow_curve import FlowCurve
from .oscillatory import AmplitudeSweep, FrequencySweep, Oscillatory
from .startup import Startup
from .step_strain import StepStrain

__all__ = ["Creep", "Startup", "FlowCurve", "StepStrain", "Cessation", "PlanarExtension",
           "ExtensionalFlowCurve", "Oscillatory", "FrequencySweep", "AmplitudeSweep"]
