"""Topology invariants, forces = -grad E (Lees-Edwards included), stress identities."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rheoframe.models.vertex.fire import affine_shear
from rheoframe.models.vertex.geometry import wrap_positions
from rheoframe.models.vertex.observables import shape_tensor, stress, virial_stress
from rheoframe.models.vertex.parameters import VertexParameters
from rheoframe.models.vertex.state import T1Rule
from rheoframe.models.vertex.system import System
from rheoframe.models.vertex.t1 import t1_pass
from rheoframe.models.vertex.tiling import check_topology, random_tiling


def sheared_system(n=64, seed=3, strain=0.37, p0=3.7):
    tissue = random_tiling(n, seed)
    tissue.strain = strain
    wrap_positions(tissue.positions, tissue.cell)
    return System(tissue, VertexParameters(p0))


def assert_invariants(system):
    t = system.tissue
    check_topology(t)
    assert t.n_vertices == 2 * t.n_cells
    assert t.n_edges() == 3 * t.n_cells
    system.compute()
    assert np.all(system.area > 0)
    assert system.area.sum() == pytest.approx(t.box_area, rel=1e-12)


def test_fresh_tiling_invariants():
    for seed in range(3):
        assert_invariants(sheared_system(seed=seed, strain=0.0))


def test_invariants_after_every_t1_pass_at_finite_strain():
    system = sheared_system(strain=0.73)
    t = system.tissue
    total = 0
    for pass_id in range(1, 16):
        # a large threshold forces many T1s per pass
        rule = T1Rule(l_c=0.35, l_new=0.4, energy_check=False, l_force=0.0)
        total += t1_pass(
            system.mesh, t.cell, system.targets, rule, system.stamp,
            pass_id, system.work.counters, system.work.shortest,
        )  # fmt: skip
        assert_invariants(system)
    assert total > 20


def test_forces_are_minus_energy_gradient_across_lees_edwards_boundary():
    system = sheared_system()
    t = system.tissue
    assert 0 < t.offset < t.box[0]
    system.compute()
    force = system.force.copy()
    # vertices with an edge crossing the y boundary (where the offset matters)
    crossing = [
        v
        for v in range(t.n_vertices)
        if any(abs(t.positions[n, 1] - t.positions[v, 1]) > t.box[1] / 2
               for n in t.vertex_neighbors[v])
    ]  # fmt: skip
    assert len(crossing) > 4
    h = 1e-5
    base = t.positions.copy()
    for v in range(t.n_vertices):
        for d in range(2):
            t.positions[:] = base
            t.positions[v, d] += h
            e_plus = system.energy()
            t.positions[v, d] -= 2 * h
            e_minus = system.energy()
            assert -(e_plus - e_minus) / (2 * h) == pytest.approx(force[v, d], abs=1e-7)
    t.positions[:] = base


def test_stress_is_energy_derivative_under_affine_shear():
    system = sheared_system()
    sigma = stress(system)
    h = 1e-5
    affine_shear(system, h)
    e_plus = system.energy()
    affine_shear(system, -2 * h)
    e_minus = system.energy()
    affine_shear(system, h)
    dE = (e_plus - e_minus) / (2 * h)
    assert sigma[0, 1] == pytest.approx(dE / system.tissue.box_area, abs=1e-9)
    assert sigma[0, 1] == sigma[1, 0]


def test_shear_stress_from_shape_tensor_and_virial_relation():
    system = sheared_system()
    t, p = system.tissue, system.parameters
    sigma = stress(system)
    shapes = shape_tensor(system)
    system.compute()
    nu = t.cell_sides
    expected = p.k_perimeter / t.box_area * np.sum(
        nu * (system.perimeter - system.perimeter0) * shapes[:, 0, 1]
    )
    assert sigma[0, 1] == pytest.approx(expected, rel=1e-12)
    # trace of the shape sum is the perimeter
    assert np.allclose(nu * np.trace(shapes, axis1=1, axis2=2), system.perimeter)
    # the paper's (1/N) sum F x is -(A_box / N_v) times the stress, full tensor
    virial = virial_stress(system)
    np.testing.assert_allclose(virial, -(t.box_area / t.n_vertices) * sigma, atol=1e-12)


@settings(max_examples=15)
@given(
    strain=st.floats(-3.0, 3.0),
    vertex=st.integers(0, 127),
    images=st.tuples(st.integers(-2, 2), st.integers(-2, 2)),
)
def test_forces_do_not_depend_on_which_periodic_image_is_stored(strain, vertex, images):
    system = sheared_system(strain=strain)
    t = system.tissue
    system.compute()
    force, area = system.force.copy(), system.area.copy()
    i, j = images  # image i boxes right, j boxes up: x + i L_x + j offset, y + j L_y
    t.positions[vertex] += (i * t.box[0] + j * t.offset, j * t.box[1])
    system.compute()
    np.testing.assert_allclose(system.force, force, atol=1e-9)
    np.testing.assert_allclose(system.area, area, atol=1e-9)


def test_one_geometry_pass_gives_every_observable():
    """``measure`` derives everything from one walk over the cells; each value equals the one
    computed on its own (forces, the virial form, the shape tensors)."""
    from rheoframe.models.vertex.observables import ORIENTATIONS, measure, shape_index

    system = sheared_system()
    obs = measure(system, "shape_index")
    np.testing.assert_array_equal(obs["stress"], stress(system))
    np.testing.assert_allclose(obs["paper_stress"], virial_stress(system), atol=1e-12)
    assert obs["perimeter"] == shape_index(system)
    assert obs["energy"] == pytest.approx(system.energy() / system.tissue.n_cells, rel=1e-13)
    for name in ORIENTATIONS:
        np.testing.assert_allclose(obs[f"orientation_{name}"],
                                   shape_tensor(system, name).mean(axis=0), rtol=1e-13)  # fmt: skip
    np.testing.assert_array_equal(obs["orientation"], obs["orientation_shape_index"])
