"""Symbolic tensor algebra for writing constitutive laws (2x2 sympy matrices)."""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from sympy import Expr, Matrix

__all__ = ["double_dot", "trace", "deviator", "identity", "convective_terms",
           "positive_definite"]


def identity():
    """The 2x2 identity (sympy)."""
    import sympy as sp

    return sp.eye(2)


def double_dot(a: Matrix, b: Matrix) -> Expr:
    """Full contraction ``a_ij b_ij`` (trace included)."""
    return sum(a[i, j] * b[i, j] for i in range(2) for j in range(2))


def trace(a: Matrix) -> Expr:
    """``a_kk``."""
    return a[0, 0] + a[1, 1]


def deviator(a: Matrix) -> Matrix:
    """Traceless part ``a - (1/2) tr(a) I`` (two dimensions)."""
    return a - trace(a) / 2 * identity()


def convective_terms(tensor: Matrix, velocity_gradient: Matrix) -> Matrix:
    """``L T + T L^T``: what turns the upper-convected rate into ``dT/dt``.

    ``dT/dt = T^nabla + L T + T L^T`` with ``L[i, j] = d v_i / d x_j``.  In index form
    ``(L T + T L^T)_ij = T_ik L_jk + L_ik T_kj`` — the paper's ``sigma_ik K_kj + K_ki sigma_kj``
    with ``K = L^T`` (see docs/conventions.md).
    """
    L = velocity_gradient
    return L * tensor + tensor * L.T


def positive_definite(a) -> bool:
    """Whether a numeric symmetric 2x2 array is positive definite (trace and determinant)."""
    return bool(a[0, 0] + a[1, 1] > 0 and a[0, 0] * a[1, 1] - a[0, 1] * a[1, 0] > 0)
