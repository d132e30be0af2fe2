"""Numba signatures shared by generated model code and the compiled integrators.

Generated functions are compiled eagerly with these signatures, so the integrators take
them as first-class function arguments of a fixed type: one compiled (and disk-cached)
integrator serves every model.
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
