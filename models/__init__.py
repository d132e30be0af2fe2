"""Pluggable models: the continuum tissue model, its baselines, and the vertex backend."""

from .fluidity import FluidityMaxwell
from .maxwell import Maxwell
from .tissue import TissueModel

__all__ = ["Maxwell", "FluidityMaxwell", "TissueModel"]
