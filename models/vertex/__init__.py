"""Vertex-model backend: 2D confluent-tissue simulations behind the material interface.

``VertexModel(p0, n_cells, seed)`` answers ``respond(flow, times)`` by overdamped
simulation under Lees-Edwards simple shear, with T1 transitions; ``QuasistaticShear`` gives
the athermal quasistatic (``gd -> 0``) limit by FIRE minimisation; ``respond_ensemble`` runs
several models on all cores.  A run that stops part-way raises a :class:`VertexRunError`
whose ``partial`` attribute holds the outputs reached.  See ``docs/vertex.md``.
"""

from rheoframe.sweep.registry import register_material

from .checkpoint import CheckpointError
from .dynamics import (
    BoxTooSmallError,
    CellInversionError,
    NonFiniteStateError,
    StepStallError,
    VertexRunError,
)
from .ensemble import respond_ensemble
from .model import VertexModel
from .observables import ORIENTATIONS
from .parameters import VertexParameters
from .quasistatic import QuasistaticShear
from .tiling import Tissue, hexagonal_tiling, random_tiling

register_material(VertexModel)

__all__ = [
    "VertexModel",
    "VertexParameters",
    "QuasistaticShear",
    "BoxTooSmallError",
    "CellInversionError",
    "NonFiniteStateError",
    "StepStallError",
    "VertexRunError",
    "CheckpointError",
    "ORIENTATIONS",
    "respond_ensemble",
    "Tissue",
    "random_tiling",
    "hexagonal_tiling",
]
