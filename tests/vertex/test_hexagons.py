"""Regular hexagons: the exact shape index and shear moduli (see ANCHORS / DESIGN section 4)."""

import numpy as np
import pytest

from rheoframe.models.vertex.fire import affine_shear, minimize
from rheoframe.models.vertex.observables import shape_index, stress
from rheoframe.models.vertex.parameters import VertexParameters
from rheoframe.models.vertex.system import System
from rheoframe.models.vertex.tiling import hexagonal_tiling

P_HEX = np.sqrt(8 * np.sqrt(3))
GAMMA = 1e-4


def hexagons(p0):
    params = VertexParameters(p0, small_area=1.0, large_area=1.0, area_per_cell=1.0)
    return System(hexagonal_tiling(4, 4), params)


def test_shape_index_of_regular_hexagons():
    assert shape_index(hexagons(3.5)) == pytest.approx(P_HEX, rel=1e-14)
    assert P_HEX == pytest.approx(3.722419, abs=1e-6)


@pytest.mark.parametrize("p0, modulus", [(3.50, 0.206985), (3.60, 0.113924), (3.70, 0.020864)])
def test_relaxed_and_affine_shear_modulus_below_p_hex(p0, modulus):
    system = hexagons(p0)
    assert abs(stress(system)[0, 1]) < 1e-14
    affine_shear(system, GAMMA)
    affine = stress(system)[0, 1] / GAMMA
    result = minimize(system, ftol=1e-13)
    assert result.converged and result.n_t1 == 0
    relaxed = stress(system)[0, 1] / GAMMA
    exact = (P_HEX - p0) * P_HEX / 4  # kP (P - P0) P / (4 A), A = 1
    assert exact == pytest.approx(modulus, abs=1e-6)
    assert relaxed == pytest.approx(exact, rel=1e-6)
    assert affine / relaxed == pytest.approx(1.5, rel=1e-5)


def test_no_shear_modulus_above_p_hex():
    system = hexagons(3.80)
    rng = np.random.default_rng(0)
    system.tissue.positions += rng.normal(scale=1e-3, size=system.tissue.positions.shape)
    minimize(system, ftol=1e-12, etol=1e-20)
    assert system.energy() < 1e-12
    affine_shear(system, 0.01)
    minimize(system, ftol=1e-12, etol=1e-20)
    assert abs(stress(system)[0, 1]) < 1e-6


def test_orientation_normalisations_of_regular_hexagons():
    """A regular hexagon of side a: sum_e l t t = 3 a I, so the paper's (1/6) form is a/2 I,
    the edge sum 3 a I and the shape-index form has trace p_hex."""
    from rheoframe.models.vertex.observables import ORIENTATIONS, measure, shape_tensor

    system = hexagons(3.6)
    side = np.sqrt(2 / (3 * np.sqrt(3)))
    obs = measure(system)
    expected = {"paper": side / 2, "edge_sum": 3 * side, "shape_index": P_HEX / 2}
    assert set(expected) == set(ORIENTATIONS)
    for name, diagonal in expected.items():
        np.testing.assert_allclose(obs[f"orientation_{name}"], diagonal * np.eye(2), atol=1e-13)
        np.testing.assert_allclose(shape_tensor(system, name).mean(axis=0), diagonal * np.eye(2),
                                   atol=1e-13)  # fmt: skip
    np.testing.assert_array_equal(obs["orientation"], obs["orientation_paper"])
    with pytest.raises(ValueError, match="orientation"):
        shape_tensor(system, "unit")
