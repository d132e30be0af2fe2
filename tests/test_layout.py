"""One state layout (issue 7 item 4) and no hidden state on frozen models (item 7)."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import rheoframe as rf
from rheoframe.constitutive.layout import StateLayout
from rheoframe.constitutive.unknowns import Variable
from rheoframe.memo import BoundedMemo
from rheoframe.models import Maxwell, TissueModel
from rheoframe.solving.bind import LAYOUTS, REST_STATES, layout_for, system_for
from rheoframe.solving.integrate import check_times

finite = st.floats(-1e6, 1e6, allow_nan=False)


@given(p=finite, xx=finite, xy=finite, yy=finite, a=finite,
       rate=st.floats(1e-6, 1e3), p0=st.floats(0.1, 10.0))
def test_pack_unpack_round_trip_with_reference_and_rate_scaling(p, xx, xy, yy, a, rate, p0):
    layout = StateLayout((Variable("perimeter", reference="p0"),
                          Variable("orientation", "xx"), Variable("orientation", "xy"),
                          Variable("fluidity", rate_power=1), Variable("time")),
                         {"perimeter": 0, "orientation": 2, "fluidity": 0})
    state = {"perimeter": p, "orientation": np.array([[xx, xy], [xy, yy]]), "fluidity": a}
    y = layout.pack(state, {"p0": p0}, rate, time=7.0)
    assert y[0] == p - p0 and y[3] == a / rate and y[4] == 7.0
    back = layout.unpack(y, {"p0": p0}, rate)
    np.testing.assert_allclose(back["perimeter"], p, rtol=1e-15, atol=1e-15 * abs(p0))
    np.testing.assert_allclose(back["fluidity"], a, rtol=1e-15, atol=1e-300)   # subnormals
    # yy is not in the layout (pruned): it unpacks as 0; the tensor stays symmetric
    expected = np.array([[xx, xy], [xy, 0.0]])
    np.testing.assert_array_equal(back["orientation"], expected)
    many = layout.unpack(np.stack([y, 2 * y]), {"p0": p0}, rate)
    assert many["orientation"].shape == (2, 2, 2) and many["perimeter"].shape == (2,)
    np.testing.assert_array_equal(many["orientation"][1], many["orientation"][1].T)


def test_of_state_covers_every_component_in_order():
    state = {"perimeter": 3.9, "orientation": np.array([[0.1, 0.2], [0.2, 0.3]])}
    layout = StateLayout.of_state(state)
    assert layout.labels() == ["perimeter", "orientation_xx", "orientation_xy",
                               "orientation_yy"]
    np.testing.assert_array_equal(layout.pack(state), [3.9, 0.1, 0.2, 0.3])
    back = layout.unpack(layout.pack(state))
    assert back["perimeter"] == 3.9
    np.testing.assert_array_equal(back["orientation"], state["orientation"])


def test_the_integration_uses_the_systems_layout():
    m = TissueModel(p0=3.7)
    flow = rf.Flow.simple_shear(1e-2)
    r = m.respond(flow, [0.0, 1.0, 2.0])
    system = system_for(m, flow, {k: v[0] for k, v in r.fields.items()})
    layout = layout_for(TissueModel, system)
    assert layout.labels() == r.info["variables"]
    y = layout.pack({k: v[-1] for k, v in r.fields.items()}, m.parameters, flow.rate)
    again = layout.unpack(y[None, :], m.parameters, flow.rate)
    for name in r.fields:
        np.testing.assert_allclose(again[name][0], r[name][-1], rtol=1e-15, atol=1e-300)


def test_frozen_models_hold_no_hidden_state():
    m = Maxwell(modulus=1.5)
    before = dict(vars(m))
    m.respond(rf.Flow.simple_shear(1.0), [0.0, 1.0])
    rf.protocols.StepStrain(0.1, 1.0, n=3).run(m)
    assert vars(m) == before and set(before) == {"_values"}
    assert m in REST_STATES


def test_memo_tables_are_bounded_lru():
    memo = BoundedMemo("test", 3)
    calls = []
    for key in [1, 2, 3, 1, 4, 2]:
        memo.get(key, lambda key=key: calls.append(key) or key * 10)
    # 1 was used again before 4 came in, so 2 (least recently used) was dropped, then 3
    assert len(memo) == 3 and calls == [1, 2, 3, 4, 2]
    assert 1 in memo and 4 in memo and 3 not in memo
    assert memo.get(4, lambda: pytest.fail("recomputed")) == 40
    memo.clear()
    assert len(memo) == 0
    with pytest.raises(ValueError, match="maxsize"):
        BoundedMemo("x", 0)
    assert REST_STATES.maxsize >= 1 and LAYOUTS.maxsize >= 1


def test_a_peek_marks_an_entry_as_recently_used():
    memo = BoundedMemo("test", 2)
    memo.put(1, 10)
    memo.put(2, 20)
    assert memo.peek(1) == 10 and memo.peek(3) is None
    memo.put(5, 50)                           # 1 was peeked, so 2 is the oldest now
    assert 2 not in memo and 1 in memo


def test_the_step_system_memo_is_bounded_and_keyed_by_class_and_shape():
    from rheoframe.solving.step import STEP_SYSTEMS, step_system

    first = step_system(Maxwell)
    assert step_system(Maxwell, rf.Flow.simple_shear(1.0).shape) is first
    assert (Maxwell, rf.Flow.simple_shear(1.0).shape) in STEP_SYSTEMS
    assert STEP_SYSTEMS.maxsize == 64


def test_bind_packs_the_validated_state_of_its_compiled_system():
    from rheoframe.solving.bind import bind

    m = TissueModel(p0=3.7)
    flow = rf.Flow.simple_shear(2.0)
    bound = bind(m, flow, m.instantaneous_step(0.3))
    assert bound.system is system_for(m, flow, bound.state) and bound.flow is flow
    assert bound.layout is layout_for(TissueModel, bound.system)
    assert bound.constants[-1] == 2.0 and bound.y0.shape == (bound.system.size,)
    np.testing.assert_array_equal(bound.y0, bound.layout.pack(bound.state, m.parameters, 2.0))
    with pytest.raises(ValueError, match="unknown fields"):
        bind(m, flow, {"nonsense": 1.0})


def test_many_models_do_not_grow_the_rest_state_table_without_bound():
    for k in range(REST_STATES.maxsize + 5):
        rf.models.Maxwell(modulus=1.0 + k).tangent_modulus(rf.Flow.simple_shear(1.0))
    assert len(REST_STATES) == REST_STATES.maxsize


def test_compiled_systems_are_remembered_per_model_class_and_flow_pattern():
    from rheoframe.constitutive import codegen

    m = Maxwell(modulus=3.0)
    flow = rf.Flow.simple_shear(1.0)
    state = {"orientation": np.zeros((2, 2))}
    first = system_for(m, flow, state)
    assert system_for(Maxwell(modulus=5.0), rf.Flow.simple_shear(7.0), state) is first
    pattern = (Maxwell, flow.name, flow.shape, "strain",
               frozenset({"orientation_xx", "orientation_xy", "orientation_yy"}), "constant")
    assert codegen._MEMO.peek(pattern)[0] is first and vars(m) == {"_values": m._values}


@pytest.mark.parametrize("times", [[np.nan], [np.inf], [0.0, np.nan], [np.nan, 1.0],
                                   [0.0, np.nan, 2.0], [0.0, np.inf], [0.0, np.inf, 2.0],
                                   [-np.inf, 0.0, 1.0], [-1.0, 1.0], [0.0, 2.0, 1.0],
                                   [0.0, 1.0, 1.0]])
def test_times_that_are_not_finite_or_increasing_are_refused(times):
    with pytest.raises(ValueError, match="times must be finite, start at >= 0 and increase "
                                         "strictly"):
        check_times(times)


def test_valid_times_pass_unchanged():
    t = np.linspace(0.0, 10.0, 11)
    assert check_times(t) is t and check_times([0, 1]).dtype == float
