"""Pluggable models: the continuum tissue model, its baselines, and the vertex backend."""

from rheoframe.sweep.registry import register_material

from .fluidity import FluidityMaxwell
from .maxwell import Maxwell
from .tissue import TissueModel

register_material(Maxwell)
register_material(FluidityMaxwell)
register_material(TissueModel)

__all__ = ["Maxwell", "FluidityMaxwell", "TissueModel"]
