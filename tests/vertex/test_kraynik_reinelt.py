"""The box as a lattice (Lees-Edwards, Kraynik-Reinelt) and the vertex model in planar
extension, each against something independent of the code it tests."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import rheoframe as rf
from rheoframe.flow import Flow
from rheoframe.models.vertex import VertexModel
from rheoframe.models.vertex.box import (
    KR_PERIOD,
    cell_at,
    kraynik_reinelt,
    lattice_vectors,
    lees_edwards,
    rectangular_extension,
)
from rheoframe.models.vertex.checkpoint import load_checkpoint
from rheoframe.models.vertex.dynamics import advance
from rheoframe.models.vertex.fire import minimize
from rheoframe.models.vertex.geometry import min_image, wrap_positions, wrapped
from rheoframe.models.vertex.model import kraynik_reinelt_tissue
from rheoframe.models.vertex.observables import measure, stress
from rheoframe.models.vertex.parameters import VertexParameters
from rheoframe.models.vertex.system import System
from rheoframe.models.vertex.tiling import check_topology, hexagonal_tiling, random_tiling

P_HEX = np.sqrt(8 * np.sqrt(3))


def _sheared_min_image(dx, dy, lx, ly, offset):
    """The Lees-Edwards minimum image as the code wrote it before the lattice box."""
    n = np.floor(dy * (1.0 / ly) + 0.5)
    dy -= n * ly
    dx -= n * offset
    dx -= np.floor(dx * (1.0 / lx) + 0.5) * lx
    return dx, dy


def _sheared_wrap(x, y, lx, ly, offset):
    n = np.floor(y / ly)
    y -= n * ly
    x -= n * offset
    x -= np.floor(x / lx) * lx
    return (x if x < lx else x - lx), (y if y < ly else y - ly)


@given(strain=st.floats(-5.0, 5.0), dx=st.floats(-30.0, 30.0), dy=st.floats(-30.0, 30.0))
def test_lees_edwards_box_is_the_sheared_minimum_image_bit_for_bit(strain, dx, dy):
    lx, ly = 7.3, 5.1
    box = cell_at(lees_edwards(lx, ly), strain)
    offset = (strain * ly) % lx
    assert min_image(dx, dy, box) == _sheared_min_image(dx, dy, lx, ly, offset)
    assert wrapped(dx, dy, box) == _sheared_wrap(dx, dy, lx, ly, offset)


def test_kraynik_reinelt_box_maps_onto_itself():
    lat = kraynik_reinelt(3.0)
    h = lattice_vectors(lat, 0.0)
    lam = np.exp(KR_PERIOD)
    stretched = np.diag([lam, 1 / lam]) @ h
    m = np.linalg.solve(h, stretched)  # stretched = h m, m integer and unimodular
    np.testing.assert_allclose(m, np.round(m), atol=1e-12)
    assert round(abs(np.linalg.det(np.round(m)))) == 1
    assert np.linalg.det(h) == pytest.approx(9.0, rel=1e-14)


@given(strain=st.floats(0.0, 6.0), phase=st.floats(0.0, 0.96))
def test_reduced_box_spans_the_stretched_lattice(strain, phase):
    """At any strain and remap phase the reduced basis spans ``F(strain) h_ref``: each is an
    integer unimodular combination of the other, and the basis is reduced."""
    lat = kraynik_reinelt(4.0, phase)
    h = lattice_vectors(lat, strain)
    exact = np.diag([np.exp(strain), np.exp(-strain)]) @ lattice_vectors(lat._replace(
        period=np.inf), 0.0)
    m = np.linalg.solve(exact, h)
    np.testing.assert_allclose(m, np.round(m), atol=1e-6 * np.abs(m).max())
    assert round(abs(np.linalg.det(np.round(m)))) == 1
    a1, a2 = h[:, 0], h[:, 1]
    assert abs(a1 @ a2) <= 0.5 * (a1 @ a1) * (1 + 1e-12) and a1 @ a1 <= a2 @ a2 * (1 + 1e-12)


def _kr_system(n=32, seed=2, phase=0.0, **physics):
    params = VertexParameters(3.8, **physics)
    tissue = random_tiling(n, seed, params.area_per_cell)
    system = System(tissue, params)
    minimize(system, ftol=1e-8)
    return System(kraynik_reinelt_tissue(system.tissue, phase), params)


def test_turning_into_the_kraynik_reinelt_box_keeps_energy_and_rotates_stress():
    params = VertexParameters(3.7)
    square = System(random_tiling(32, 1, params.area_per_cell), params)
    turned = System(kraynik_reinelt_tissue(square.tissue), params)
    check_topology(turned.tissue)
    assert turned.energy() == pytest.approx(square.energy(), rel=1e-12)
    c, s = np.cos(np.arctan((np.sqrt(5) - 1) / 2)), np.sin(np.arctan((np.sqrt(5) - 1) / 2))
    r = np.array([[c, -s], [s, c]])
    np.testing.assert_allclose(stress(turned), r @ stress(square) @ r.T, atol=1e-12)


def test_without_forces_every_vertex_follows_the_affine_flow_through_a_remap():
    system = _kr_system(position_tol=1e-10, phase=0.9)     # remaps at Hencky strain 0.062
    system.targets = system.targets._replace(k_area=0.0, k_perimeter=0.0)
    system.rule = system.rule._replace(l_c=0.0, l_force=0.0)  # no T1s either
    t = system.tissue
    x0 = t.positions.copy()
    rate, hencky = 0.05, 0.6
    _, steps, n_t1 = advance(system, 0.0, hencky / rate, rate)
    assert n_t1 == 0
    assert t.strain == pytest.approx(hencky, rel=1e-12)
    affine = x0 * np.array([np.exp(hencky), np.exp(-hencky)])
    h = lattice_vectors(t.lattice, t.strain)
    frac = np.linalg.solve(h, (t.positions - affine).T)  # a lattice vector for every vertex
    assert np.abs(frac).max() >= 1  # wrapped across the box
    residual = np.hypot(*(h @ (frac - np.round(frac))))
    assert residual.max() <= steps * system.parameters.position_tol  # the local errors, summed


def test_a_remap_changes_nothing_beyond_round_off():
    """One configuration at a strain where one box has remapped and the other (another
    phase) has not: the same reduced box, energy, forces, stress and shapes to round-off."""
    system = _kr_system()
    t = system.tissue
    t.positions *= np.array([np.exp(0.7), np.exp(-0.7)])      # the affine stretch
    t.strain = 0.7
    other = System(t.copy(), system.parameters)
    other.tissue.lattice = t.lattice._replace(phase=0.5)     # stretched by -0.26 from h_ref M
    wrap_positions(t.positions, t.cell)
    m = np.linalg.solve(lattice_vectors(other.tissue.lattice, 0.7), lattice_vectors(t.lattice, 0.7))
    np.testing.assert_allclose(m, np.round(m), atol=1e-12)         # the same lattice
    assert round(abs(np.linalg.det(np.round(m)))) == 1
    for s in (system, other):
        s.compute()
    assert system.area.min() > 0
    np.testing.assert_allclose(other.force, system.force, atol=1e-11)
    np.testing.assert_allclose(other.area, system.area, rtol=1e-12)
    a, b = measure(system), measure(other)
    for key in ("stress", "orientation", "perimeter", "energy"):
        np.testing.assert_allclose(b[key], a[key], rtol=1e-11, atol=1e-13)


def _phase_runs(tol):
    runs = []
    for phase in (0.0, 0.45):  # remaps at Hencky strains 0.96 / 0.51
        system = _kr_system(phase=phase, position_tol=tol)
        stresses, t1 = [], 0
        for k in range(1, 13):
            _, _, n_t1 = advance(system, (k - 1) * 10.0, k * 10.0, 0.01)
            t1 += n_t1
            stresses.append(stress(system))
        runs.append((np.array(stresses), t1))
    return runs


def test_remap_phase_changes_the_run_only_by_the_integration_error():
    """Remaps at other strains: the same run up to the first remap, bit for bit; the same T1s
    after it, and stresses that differ by the integration error only (it falls with the
    position tolerance, where a remap that changed the physics would leave a gap)."""
    gaps = []
    for tol in (1e-4, 1e-6):
        (s0, t0), (s1, t1) = _phase_runs(tol)
        assert t0 == t1 and t0 > 0
        np.testing.assert_array_equal(s1[:5], s0[:5])  # Hencky strain <= 0.5: no remap yet
        gaps.append(np.abs(s1 - s0).max())
    assert gaps[1] < 1e-4 and gaps[1] < gaps[0] / 10


@pytest.mark.parametrize("p0", [3.50, 3.65])
def test_hexagons_in_small_extension_give_four_times_the_shear_modulus(p0):
    """Regular hexagons are isotropic to linear order: a Hencky strain e is a shear of 2e at
    45 degrees, so ``S_xx - S_yy = 4 G e`` with the relaxed shear modulus
    ``G = kP (P_hex - p0) P_hex / 4`` (tests/vertex/test_hexagons.py); the affine
    (unrelaxed) response is 1.5 times larger, as in shear."""
    params = VertexParameters(p0, small_area=1.0, large_area=1.0, area_per_cell=1.0)
    tissue = hexagonal_tiling(4, 4)
    tissue.lattice = rectangular_extension(*tissue.box)
    system = System(tissue, params)
    e = 1e-4
    tissue.positions *= np.array([np.exp(e), np.exp(-e)])
    tissue.strain = e
    affine = stress(system)
    assert minimize(system, ftol=1e-13).n_t1 == 0
    relaxed = stress(system)
    g = (P_HEX - p0) * P_HEX / 4
    assert (relaxed[0, 0] - relaxed[1, 1]) / e == pytest.approx(4 * g, rel=1e-3)
    assert (affine[0, 0] - affine[1, 1]) / (relaxed[0, 0] - relaxed[1, 1]) == pytest.approx(
        1.5, rel=1e-3)
    assert abs(relaxed[0, 1]) < 1e-12


def test_planar_extension_protocol_runs_past_several_remaps():
    model = VertexModel(p0=3.8, n_cells=32, seed=0)
    r = rf.protocols.PlanarExtension(rate=0.02, strain=2.5, n=11).run(model)
    n1 = r.stress[:, 0, 0] - r.stress[:, 1, 1]
    assert np.all(np.isfinite(r.stress)) and np.all(n1[3:] > 0)
    assert r["t1_count"][-1] > 0
    np.testing.assert_allclose(r.strain, np.linspace(0, 2.5, 11), rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(r["extensional_viscosity"], n1 / 0.02)


def test_mixed_flows_are_refused():
    model = VertexModel(3.8, n_cells=16)
    with pytest.raises(rf.material.NotSupported, match="planar extension"):
        model.respond(Flow.planar_extension(0.1).rotated(0.3), [0.0, 1.0])


def test_extension_resumes_bit_for_bit(tmp_path):
    model = VertexModel(p0=3.8, n_cells=16, seed=1)
    flow, times = Flow.planar_extension(0.05), np.linspace(0, 1.5, 7) / 0.05
    full = model.respond(flow, times)
    path = tmp_path / "ext.npz"
    model.respond(flow, times[:4], checkpoint=path)
    tissue = load_checkpoint(path)[0]
    assert tissue.lattice == kraynik_reinelt(float(tissue.box[0]))
    resumed = model.respond(flow, times, checkpoint=path, resume=True)
    assert resumed.info["resumed_from"] is not None
    np.testing.assert_array_equal(resumed.stress, full.stress)
    np.testing.assert_array_equal(resumed["t1_count"], full["t1_count"])


def test_extensional_flow_curve_runs_on_the_vertex_model():
    """Steady states in extension: the window is picked on S_xx - S_yy, and the T1 rate is
    per cell per unit Hencky strain."""
    curve = rf.protocols.ExtensionalFlowCurve([0.1], options={"strain": 4.0, "n": 41}).run(
        VertexModel(3.8, n_cells=16, seed=0))
    assert curve.normal_stress_difference[0] > 0
    assert 0 < curve["transient_strain"][0] < 4.0 and curve["t1_rate"][0] > 0
