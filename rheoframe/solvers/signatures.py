"""Numba signatures of the generated model functions.

Generated functions are compiled eagerly (and cached on disk) with these signatures, so a
warm start loads them without type inference.
"""

from numba import types

VEC = types.float64[::1]
MAT = types.float64[:, ::1]

#: ``f(y, c, out)``: right-hand side into ``out`` (shape ``(m,)``).
VECTOR_FUNCTION = types.void(VEC, VEC, VEC)
#: ``f(y, c, out)``: matrix-valued (Jacobian ``(m, m)``, stress ``(2, 2)``) into ``out``.
MATRIX_FUNCTION = types.void(VEC, VEC, MAT)
#: ``g(y, c)``: a scalar (event function: the shear stress).
SCALAR_FUNCTION = types.float64(VEC, VEC)
