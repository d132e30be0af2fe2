import numpy as np
import pytest

from rheoframe import Flow


def test_simple_shear_kinematics():
    f = Flow.simple_shear(2.0)
    np.testing.assert_array_equal(f.velocity_gradient(), [[0, 2], [0, 0]])
    np.testing.assert_array_equal(f.rate_of_strain(), [[0, 1], [1, 0]])
    assert f.invariant_rate() == pytest.approx(2.0)
    assert f.strain(3.0) == pytest.approx(6.0)


def test_planar_extension_invariant_rate_is_twice_the_rate():
    f = Flow.planar_extension(0.3)
    np.testing.assert_allclose(f.velocity_gradient(), [[0.3, 0], [0, -0.3]])
    assert f.invariant_rate() == pytest.approx(0.6)


def test_rotation_preserves_invariant_rate():
    f = Flow.simple_shear(1.5)
    g = f.rotated(0.7)
    assert g.invariant_rate() == pytest.approx(f.invariant_rate())
    c, s = np.cos(0.7), np.sin(0.7)
    Q = np.array([[c, -s], [s, c]])
    np.testing.assert_allclose(g.velocity_gradient(), Q @ f.velocity_gradient() @ Q.T)


@pytest.mark.parametrize("shape", [((1, 0), (0, 1)), ((0, 1),), ((np.nan, 0), (0, 0))])
def test_bad_shapes(shape):
    with pytest.raises(ValueError, match="shape"):
        Flow(shape, 1.0)


def test_bad_rate_and_kind():
    with pytest.raises(ValueError, match="rate"):
        Flow.simple_shear(np.inf)
    with pytest.raises(ValueError, match="kind"):
        Flow.of_kind("uniaxial", 1.0)
