"""Deformation protocols: each builds a flow, asks a material, and post-processes.

A protocol never looks inside a model; it needs only the material interface of
:mod:`rheoframe.material`.
"""

from .flow_curve import FlowCurve
from .startup import Startup

__all__ = ["Startup", "FlowCurve"]
