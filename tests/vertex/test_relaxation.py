"""Relaxed disordered tilings: the shape index saturates below the transition, follows p0 above.

Statistical test over 3 seeds of 64 cells.  Measured (this bidisperse Lloyd-smoothed Voronoi
tiling, FIRE with T1s): p0 = 3.6 gives p = 3.83-3.87 per seed (mean ~3.85); p0 = 4.0 gives
p = 4.000 to 1e-6.  Tolerances: the seed mean within [3.80, 3.90] and seed spread < 0.06 below;
|p - p0| < 2e-3 per seed above.
"""

import numpy as np
import pytest

from rheoframe.models.vertex import VertexModel
from rheoframe.models.vertex.observables import shape_index


def relaxed_shape_indices(p0):
    out = []
    for seed in range(3):
        model = VertexModel(p0, n_cells=64, seed=seed)
        out.append(shape_index(model.system()))
    return np.array(out)


def test_shape_index_saturates_below_transition():
    p = relaxed_shape_indices(3.6)
    assert 3.80 <= p.mean() <= 3.90
    assert p.max() - p.min() < 0.06


def test_shape_index_follows_p0_above_transition():
    p = relaxed_shape_indices(4.0)
    assert p == pytest.approx(4.0, abs=2e-3)
