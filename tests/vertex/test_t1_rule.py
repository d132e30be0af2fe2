"""The T1 rule: flips kept only where they lower the energy; no ping-pong in the liquid."""

import numpy as np
import pytest

from rheoframe.models.vertex import QuasistaticShear, VertexModel
from rheoframe.models.vertex.fire import minimize
from rheoframe.models.vertex.parameters import VertexParameters
from rheoframe.models.vertex.state import T1Rule
from rheoframe.models.vertex.system import System
from rheoframe.models.vertex.t1 import t1_pass
from rheoframe.models.vertex.tiling import check_topology, random_tiling


def one_pass(system, rule, pass_id):
    t = system.tissue
    return t1_pass(system.mesh, t.cell, system.targets, rule,
                   system.stamp, pass_id, system.work.counters, system.work.shortest)  # fmt: skip


@pytest.mark.parametrize("p0", [3.6, 4.0])
def test_every_kept_t1_lowers_the_energy(p0):
    """A large threshold makes many candidates; T1s in one pass touch disjoint cells, so the
    total energy falls by the sum of the kept flips' (negative) changes."""
    system = System(random_tiling(64, 5), VertexParameters(p0))
    rule = T1Rule(l_c=0.3, l_new=0.35, energy_check=True, l_force=0.0)
    kept = 0
    for pass_id in range(1, 11):
        before = system.energy()
        done = one_pass(system, rule, pass_id)
        after = system.energy()
        kept += done
        assert after < before if done else after == before
        check_topology(system.tissue)
    refused = system.work.counters[0]
    assert kept > 5 and refused > 5
    # without the check the same candidates include energy-raising flips
    system = System(random_tiling(64, 5), VertexParameters(p0))
    rises = 0
    for pass_id in range(1, 11):
        before = system.energy()
        one_pass(system, rule._replace(energy_check=False), pass_id)
        rises += system.energy() > before
    assert rises > 0


def test_forced_flip_below_l_force():
    system = System(random_tiling(64, 5), VertexParameters(4.0))
    strict = one_pass(system, T1Rule(0.3, 0.35, True, 0.0), 1)
    system = System(random_tiling(64, 5), VertexParameters(4.0))
    forced = one_pass(system, T1Rule(0.3, 0.35, True, 0.2999), 1)
    system = System(random_tiling(64, 5), VertexParameters(4.0))
    always = one_pass(system, T1Rule(0.3, 0.35, False, 0.0), 1)
    assert strict < always and forced == always


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_liquid_rest_states_converge_with_few_t1(seed):
    """p0 = 4.0, 64 cells: under t1_rule="always" one of these seeds does not converge in
    200k FIRE steps (ping-pong, ~100 T1s); with the energy rule every seed converges with a
    handful of T1s (measured 4-8), far below one per cell."""
    _, result = VertexModel(4.0, n_cells=64, seed=seed).rest_state()
    assert result.converged and result.n_t1 < 64 / 4


def test_quasistatic_shear_of_the_liquid_converges_with_order_one_t1_rate():
    model = VertexModel(4.0, n_cells=32, seed=0)
    r = QuasistaticShear(0.2, 0.01).run(model)
    assert np.all(r["converged"] == 1.0)
    assert r["t1_count"][-1] / (32 * 0.2) < 5


def test_parameters_validated():
    with pytest.raises(ValueError, match="t1_rule"):
        VertexParameters(3.8, t1_rule="sometimes")
    with pytest.raises(ValueError, match="l_force"):
        VertexParameters(3.8, l_force=0.02)
    assert VertexParameters(3.8, l_c=0.001).l_force == pytest.approx(2e-4)


def test_minimize_relaxes_after_t1s_without_ping_pong():
    """Repeated relaxation of a converged liquid makes no further T1s (no flip back)."""
    system = VertexModel(4.0, n_cells=64, seed=1).system()
    again = minimize(system, etol=1e-12)
    assert again.converged and again.n_t1 == 0
