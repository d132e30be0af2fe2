"""The periodic box as a lattice deformed by the flow: Lees-Edwards and Kraynik-Reinelt.

The box is the lattice spanned by the columns ``a1, a2`` of a 2x2 matrix ``h(t)`` with
``dh/dt = L h``: every image of a vertex moves with the affine flow.  A :class:`Lattice`
holds the flow's pattern (``kind``) and the lattice at strain 0 (``h_ref``); the lattice at
the flow's strain ``s`` (shear strain ``gamma`` or Hencky strain ``e t``) is

- simple shear (``kind`` 0): ``h = [[1, s], [0, 1]] h_ref`` with ``h_ref = diag(L_x, L_y)``,
  reduced to the Lees-Edwards form ``a1 = (L_x, 0)``, ``a2 = (s L_y mod L_x, L_y)``;
- planar extension (``kind`` 1): ``h = diag(e^s', e^-s') h_ref`` with ``s' = s - k period``
  (Kraynik-Reinelt remap): for a box at the magic angle (:func:`kraynik_reinelt`)
  ``diag(e^period, e^-period) h_ref = h_ref M`` with ``M = [[2, -1], [-1, 1]]``, the same
  lattice, so ``s'`` may jump back by ``period = ln((3 + sqrt 5) / 2) = 0.9624`` whenever
  ``(s + phase) / period`` passes an integer.  The basis is then Lagrange-Gauss reduced.

A box is passed to the kernels as the 8-tuple ``(a1x, a1y, a2x, a2y, b2x, b2y, c1x, c1y)``:
the two lattice vectors, ``b2`` the second row of ``h^-1`` (``b2 . a1 = 0``, ``b2 . a2 = 1``)
and ``c1 = a1 / |a1|^2``.  The minimum image of a separation ``d`` takes off
``round(b2 . d)`` times ``a2``, then ``round(c1 . d)`` times ``a1``; for the Lees-Edwards box
(``b2 = (0, 1/L_y)``, ``c1 = (1/L_x, 0)``) these are the sheared minimum image's operations,
bit for bit.  It is the right image for separations shorter than half of ``|a1|`` and of the
strip width ``1 / |b2|``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

__all__ = ["Lattice", "SHEAR", "EXTENSION", "KR_PERIOD", "KR_ANGLE", "lees_edwards",
           "kraynik_reinelt", "rectangular_extension", "cell_at", "affine", "width",
           "lattice_vectors"]

#: lattice kinds: simple shear (Lees-Edwards), planar extension
SHEAR, EXTENSION = 0, 1

#: Hencky strain after which the Kraynik-Reinelt box maps onto itself: ``ln`` of the larger
#: eigenvalue ``(3 + sqrt 5) / 2`` of ``M = [[2, -1], [-1, 1]]``.
KR_PERIOD = math.log((3.0 + math.sqrt(5.0)) / 2.0)

#: Angle (radians) of the Kraynik-Reinelt box's first vector from the extension axis ``x``:
#: the direction of ``M``'s eigenvector ``(1, (sqrt 5 - 1) / 2)`` up to the sign convention.
KR_ANGLE = math.atan((math.sqrt(5.0) - 1.0) / 2.0)


class Lattice(NamedTuple):
    """The box's reference lattice and how the flow deforms it.

    Attributes
    ----------
    kind : int
        :data:`SHEAR` or :data:`EXTENSION`.
    h00, h01, h10, h11 : float
        ``h_ref``, the lattice vectors as columns at strain 0 (length units).
    period : float
        Strain after which an extension lattice maps onto itself (``inf``: never remapped).
    phase : float
        The remaps happen where ``(strain + phase) / period`` is an integer (``0 <= phase <
        period``; only the remap times depend on it, not the physics).
    """

    kind: int
    h00: float
    h01: float
    h10: float
    h11: float
    period: float
    phase: float


def lees_edwards(lx: float, ly: float) -> Lattice:
    """The simple-shear box of sides ``(lx, ly)`` (``a1 = (lx, 0)`` at every strain)."""
    return Lattice(SHEAR, float(lx), 0.0, 0.0, float(ly), math.inf, 0.0)


def kraynik_reinelt(side: float, phase: float = 0.0) -> Lattice:
    """The planar-extension box that maps onto itself every :data:`KR_PERIOD`: a square of
    ``side`` rotated by :data:`KR_ANGLE` (its images of a square tiling are the tiling rotated
    by the same angle).

    Raises
    ------
    ValueError
        If ``side`` is not finite and > 0 or ``phase`` not in ``[0, KR_PERIOD)``.
    """
    if not (math.isfinite(side) and side > 0):
        raise ValueError(f"side must be a finite number > 0, got {side!r}")
    if not (math.isfinite(phase) and 0.0 <= phase < KR_PERIOD):
        raise ValueError(f"phase must be in [0, {KR_PERIOD:.6g}), got {phase!r}")
    c, s = math.cos(KR_ANGLE), math.sin(KR_ANGLE)
    return Lattice(EXTENSION, side * c, -side * s, side * s, side * c, KR_PERIOD, float(phase))


def rectangular_extension(lx: float, ly: float) -> Lattice:
    """A planar-extension box of sides ``(lx, ly)`` along the axes, never remapped (small
    strains only: it turns into a sliver).
    """
    return Lattice(EXTENSION, float(lx), 0.0, 0.0, float(ly), math.inf, 0.0)


@njit(cache=True)
def _reduce(ax, ay, bx, by):
    """Lagrange-Gauss reduction of the basis ``(a, b)``, orientation kept: ``|a| <= |b|``
    and ``|a . b| <= |a|^2 / 2``.
    """
    for _ in range(200):
        na = ax * ax + ay * ay
        if bx * bx + by * by < na:
            ax, ay, bx, by = bx, by, -ax, -ay
            na = ax * ax + ay * ay
        m = np.floor((ax * bx + ay * by) / na + 0.5)
        if m == 0.0:
            break
        bx -= m * ax
        by -= m * ay
    return ax, ay, bx, by


@njit(cache=True)
def cell_at(lat, strain):
    """The box (8-tuple, see the module docstring) of lattice ``lat`` at ``strain``."""
    if lat.kind == 0:
        lx, ly = lat.h00, lat.h11
        return (lx, 0.0, (strain * ly) % lx, ly, 0.0, 1.0 / ly, 1.0 / lx, 0.0)
    s = strain
    if np.isfinite(lat.period):
        s = strain - lat.period * np.floor((strain + lat.phase) / lat.period)
    e = np.exp(s)
    ax, ay, bx, by = _reduce(e * lat.h00, lat.h10 / e, e * lat.h01, lat.h11 / e)
    det = ax * by - ay * bx
    na = ax * ax + ay * ay
    return (ax, ay, bx, by, -ay / det, ax / det, ax / na, ay / na)


@njit(cache=True, inline="always")
def affine(lat, x, y):
    """The affine velocity at ``(x, y)`` per unit rate: ``(y, 0)`` in simple shear,
    ``(x, -y)`` in planar extension.
    """
    if lat.kind == 0:
        return y, 0.0
    return x, -y


def lattice_vectors(lat: Lattice, strain: float) -> np.ndarray:
    """The reduced lattice vectors at ``strain`` as the columns of a (2, 2) array."""
    a1x, a1y, a2x, a2y = cell_at(lat, float(strain))[:4]
    return np.array([[a1x, a2x], [a1y, a2y]])


def width(lat: Lattice, strain: float) -> float:
    """Twice the longest separation the minimum image gets right at ``strain``:
    ``min(|a1|, 1 / |b2|)`` (length units).
    """
    box = cell_at(lat, float(strain))
    return float(min(math.hypot(box[0], box[1]), 1.0 / math.hypot(box[4], box[5])))
