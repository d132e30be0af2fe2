"""Fuzz suite (issue 8): every protocol x every model x adversarial settings.

Each generated case builds a model and a protocol from drawn settings and runs it.  It must
end in one of two ways:

* a result whose numbers are finite and meet the invariants: ``q = p - p0 >= 0`` and
  fluidity ``>= 0`` (tissue model), ``sigma + I`` positive definite, a symmetric stress, and
  the output times the protocol asked for (:func:`check_result`); or
* a documented exception (:func:`check_exception`): ``TypeError``/``ValueError`` naming the
  bad setting or parameter (with its allowed range), ``NotSupported`` for a capability the
  material lacks, or a ``SolverError`` naming the protocol and its settings, which is
  accepted only (issue 16) for a documented divergence (:data:`DOCUMENTED_DIVERGENCES`:
  extension past the coil-stretch point, a creep stress the model cannot hold, a vertex
  tiling too small for its strain) or for settings outside the documented ranges
  (:func:`in_documented_range`: the extremes 1e-300 and 1e300, a creep longer than 1e10).
  Inside those ranges the continuum model's solution exists and is finite, so a
  ``SolverError`` there is a failure of the solver.

Drawn values: tiny and huge rates, amplitudes, strains and durations (1e-12 .. 1e6 and the
extremes 1e-300, 1e300), ``p0`` on both sides of ``p0*`` and ``p0**`` and exactly on them,
strings, bools, ``None``, NaN, inf, zero and negative numbers, and direct ``respond`` calls
with output grids starting after ``t = 0``.

``pytest -m fuzz tests/test_fuzz.py`` runs ``RHEOFRAME_FUZZ_CASES`` cases (default 10,000,
the vertex model on 16-cell tilings included); the default run (CI) draws a small sample of
the continuum models.  With ``RHEOFRAME_FUZZ_REPORT=<path>`` the counts per category are
written there as JSON (they go into ``docs/reliability.md``).
"""

from __future__ import annotations

import atexit
import json
import math
import os
import time
from collections import Counter
from functools import cache

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, event, given, settings
from hypothesis import strategies as st

import rheoframe as rf
from rheoframe import protocols
from rheoframe.material import NotSupported
from rheoframe.models import FluidityMaxwell, Maxwell, TissueModel
from rheoframe.solvers import SolverError

# the protocols rheoframe ships (a tutorial or a user may register more)
SHIPPED = sorted(n for n, c in protocols.registry().items()
                 if c.__module__.startswith("rheoframe."))

P0_STAR = 3.85
P0_2STAR = P0_STAR + 0.36 * (2 / 2.0**2 + 4 / 2.0**4)          # defaults: alpha 0.36, beta 2
COUNTS: Counter = Counter()
SECONDS: Counter = Counter()          # wall time per protocol (the long run's report)
FAILURES: list[str] = []              # cases of the long run that broke the rules


def _report() -> None:
    path = os.environ.get("RHEOFRAME_FUZZ_REPORT")
    if path and COUNTS:
        with open(path + ".tmp", "w") as fh:
            json.dump({"counts": dict(sorted(COUNTS.items())),
                       "seconds": {k: round(v, 1) for k, v in sorted(SECONDS.items())},
                       "failures": FAILURES}, fh, indent=1)
        os.replace(path + ".tmp", path)


atexit.register(_report)


def tally(*labels: str) -> None:
    for label in labels:
        COUNTS[label] += 1
        event(label)


# --- drawn values ---------------------------------------------------------------------------

#: bad values by kind of setting (each is wrong for every setting of that kind)
NOT_A_NUMBER = ["1e-3", "abc", True, False, None, [1.0], 1j, math.nan]
BAD = st.sampled_from(NOT_A_NUMBER + [math.inf, -math.inf, -1.0, 0.0])      # reals > 0
BAD_ANY_REAL = st.sampled_from([x for x in NOT_A_NUMBER if x is not None]
                               + [math.inf, -math.inf])                      # threshold
BAD_OPTIONAL = st.sampled_from([x for x in NOT_A_NUMBER if x is not None]
                               + [-math.inf, -1.0, 0.0])                     # > 0, None, inf
BAD_INTEGER = st.sampled_from(["3", True, None, math.nan, math.inf, 2.5, -1, 0, [3]])
BAD_FLAG = st.sampled_from(["yes", None, 1, 0.0, math.nan])
BAD_CHOICE = st.sampled_from(["other", "", None, 3, True])


def log_uniform(lo: float, hi: float):
    return st.floats(math.log10(lo), math.log10(hi)).map(lambda x: 10.0**x)


#: strictly positive magnitudes, tiny to huge (rates, amplitudes, strains, durations)
MAGNITUDE = st.one_of(log_uniform(1e-12, 1e6), st.sampled_from([1e-300, 1e-9, 1e3, 1e300]))


def p0_values():
    near = st.sampled_from([0.0, 1e-12, 1e-6, 1e-3, 0.05])
    sides = st.tuples(st.sampled_from([P0_STAR, P0_2STAR]), st.sampled_from([-1.0, 1.0]), near)
    return st.one_of(sides.map(lambda t: t[0] + t[1] * t[2]), st.floats(3.0, 4.6))


def value(good, bad=BAD):
    """``("ok", v)`` from ``good`` or, one time in 15, ``("bad", v)`` from ``bad`` (a
    fourteen-fold branch: cheaper to draw than a ``flatmap``)."""
    ok = good.map(lambda v: ("ok", v))
    return st.one_of(*([ok] * 14), bad.map(lambda v: ("bad", v)))


def integer(lo: int, hi: int):
    return value(st.integers(lo, hi), BAD_INTEGER.filter(lambda v: not (
        isinstance(v, int) and not isinstance(v, bool) and v >= lo)))


# --- models -----------------------------------------------------------------------------

@st.composite
def continuum_model(draw):
    kind = draw(st.sampled_from(["Maxwell", "FluidityMaxwell", "TissueModel"]))
    if kind == "Maxwell":
        spec = {"modulus": draw(value(log_uniform(1e-6, 1e6))),
                "relaxation_time": draw(value(log_uniform(1e-4, 1e4)))}
    elif kind == "FluidityMaxwell":
        spec = {"modulus": draw(value(log_uniform(1e-6, 1e6))),
                "beta": draw(value(st.floats(1.01, 10.0)))}
    else:
        spec = {"p0": draw(value(p0_values()))}
        if draw(st.booleans()):
            spec["tau_p"] = draw(value(log_uniform(1e-3, 10.0)))
    bad = {k for k, (tag, _) in spec.items() if tag == "bad"}
    return kind, {k: v for k, (_, v) in spec.items()}, bad


@cache
def _vertex(p0: float, seed: int):
    from rheoframe.models.vertex import VertexModel

    return VertexModel(p0=p0, n_cells=16, seed=seed)


@st.composite
def vertex_model(draw):
    p0 = draw(st.sampled_from([3.7, P0_STAR, 4.0]))
    return "VertexModel", {"p0": p0, "seed": draw(st.sampled_from([1, 2]))}, set()


def build_model(kind: str, params: dict):
    if kind == "VertexModel":
        return _vertex(params["p0"], params["seed"])
    return {"Maxwell": Maxwell, "FluidityMaxwell": FluidityMaxwell,
            "TissueModel": TissueModel}[kind](**params)


# --- protocols --------------------------------------------------------------------------

def _grid(draw, spec: dict) -> None:
    spec["n"] = draw(integer(2, 40))
    spec["spacing"] = draw(value(st.sampled_from(["log", "linear"]), BAD_CHOICE))
    spec["decades"] = draw(value(st.floats(0.5, 12.0)))


@st.composite
def protocol(draw, vertex: bool = False):
    """``(name, settings, bad settings)``; ``vertex`` keeps the simulated time short."""
    name = draw(st.sampled_from(SHIPPED))
    mag = log_uniform(1e-3, 1.0) if vertex else MAGNITUDE
    short = log_uniform(1e-3, 0.05) if vertex else MAGNITUDE
    spec: dict = {}
    if name == "Startup":
        spec = {"rate": draw(value(mag)), "strain": draw(value(short)), "n": draw(integer(2, 40))}
        if draw(st.booleans()):
            spec["threshold"] = draw(value(st.floats(-1.0, 10.0), BAD_ANY_REAL))
            spec["stop_at_threshold"] = draw(value(st.booleans(), BAD_FLAG))
    elif name == "Cessation":
        spec = {"rate": draw(value(mag)),
                "strain_before": draw(value(st.one_of(short, st.just(math.inf), st.none()),
                                            BAD_OPTIONAL)),
                "duration": draw(value(short))}
        _grid(draw, spec)
    elif name == "StepStrain":
        spec = {"amplitude": draw(value(st.one_of(short, log_uniform(1e-10, 10.0)))),
                "duration": draw(value(short))}
        if vertex or draw(st.booleans()):
            spec["ramp_time"] = draw(value(log_uniform(1e-3, 1.0), BAD_OPTIONAL.filter(
                lambda v: v is not None)))
        _grid(draw, spec)
    elif name == "Creep":
        spec = {"stress": draw(value(st.one_of(log_uniform(1e-10, 10.0), mag))),
                "duration": draw(value(short))}
        _grid(draw, spec)
    elif name == "PlanarExtension":
        spec = {"rate": draw(value(mag)), "strain": draw(value(short)), "n": draw(integer(2, 40))}
    elif name in ("FlowCurve", "ExtensionalFlowCurve"):
        rates = st.lists(mag, min_size=1, max_size=4).map(sorted)
        bad_rates = st.sampled_from([[], [math.nan], [-1.0], ["1"], [1e-3, math.inf], "fast"])
        spec = {"rates": draw(value(rates, bad_rates))}
    elif name == "Oscillatory":
        spec = {"amplitude": draw(value(log_uniform(1e-10, 10.0))),
                "frequency": draw(value(log_uniform(1e-2, 1e3))),
                "cycles": draw(integer(2 if vertex else 1, 4)),
                "points_per_cycle": draw(integer(32, 64)),
                "tol": draw(value(st.sampled_from([1e-8, 1e-6, 1e-3, 0.5]),
                                  BAD.map(lambda v: 2.0 if v == -1.0 else v)))}
        if not vertex and draw(st.booleans()):
            spec["method"] = draw(value(st.sampled_from(["shooting", "integrate"]), BAD_CHOICE))
            spec["max_cycles"] = draw(integer(1, 40))
    elif name in ("FrequencySweep", "AmplitudeSweep"):
        axis = "frequencies" if name == "FrequencySweep" else "amplitudes"
        values = st.lists(log_uniform(1e-2, 1e2) if axis == "frequencies"
                          else log_uniform(1e-8, 2.0), min_size=1, max_size=2)
        bad_values = st.sampled_from([[], [0.0], [math.nan], "x"])
        spec = {axis: draw(value(values, bad_values)),
                "points_per_cycle": draw(integer(32, 48))}
    else:                                      # a protocol this suite does not know yet
        raise AssertionError(f"the fuzz suite has no strategy for protocol {name}")
    bad = {k for k, (tag, _) in spec.items() if tag == "bad"}
    return name, {k: v for k, (_, v) in spec.items()}, bad


# --- what a case must end in ------------------------------------------------------------

def _positive_definite(c: np.ndarray) -> np.ndarray:
    return (c[..., 0, 0] > 0) & (c[..., 0, 0] * c[..., 1, 1] - c[..., 0, 1] ** 2 > 0)


def check_response(r, material, allow_nan_tail: bool = False) -> None:
    """Invariants of a transient or steady result with a stress."""
    stress = np.asarray(r.stress)
    rows = np.isfinite(stress).all(axis=(1, 2))
    if allow_nan_tail and not rows.all():            # a terminal event: nan after it
        first = np.argmin(rows)
        assert not rows[first:].any(), "finite outputs after the terminal event"
        stress = stress[:first]
    else:
        assert rows.all(), "non-finite stress"
    np.testing.assert_array_equal(stress[:, 0, 1], stress[:, 1, 0])   # symmetric
    n = stress.shape[0]
    fields = getattr(r, "fields", {})
    if isinstance(material, TissueModel):
        p, a = np.asarray(fields["perimeter"])[:n], np.asarray(fields["fluidity"])[:n]
        assert np.all(p - material.p0 >= -1e-12 * max(material.p0, 1.0)), "q = p - p0 < 0"
        assert np.all(a >= -1e-12 * max(np.abs(a).max(), 1e-300)), "fluidity < 0"
    if "orientation" in fields and not _is_vertex(material):
        c = np.asarray(fields["orientation"])[:n] + np.eye(2)
        assert np.all(_positive_definite(c)), "sigma + I not positive definite"


def _is_vertex(material) -> bool:
    return type(material).__name__ == "VertexModel"


def check_result(result, proto, material) -> None:
    """A finite result meeting the invariants, with the outputs the protocol asked for."""
    cols = result.columns()
    axis = result[result.axis]
    assert np.all(np.isfinite(axis)), "non-finite axis"
    if type(proto).__name__ == "Startup":
        np.testing.assert_array_equal(result.time, proto.times())
    if hasattr(result, "stress"):
        terminal = bool(getattr(proto, "stop_at_threshold", False))
        check_response(result, material, allow_nan_tail=terminal)
        if not terminal:
            for name, col in cols.items():
                assert np.all(np.isfinite(col)), f"non-finite column {name}"
    if hasattr(result, "response"):                   # oscillatory: the analysed period
        check_response(result.response, material)
        assert np.isfinite(result.storage_modulus) and np.isfinite(result.loss_modulus)
    if hasattr(result, "results"):                    # sweeps
        for one in result.results:
            check_response(one.response, material)
        for name in ("storage_modulus", "loss_modulus"):
            assert np.all(np.isfinite(cols[name])), f"non-finite {name}"


#: the divergences the documentation names, by the words of their message: there the
#: model's solution does not exist (or leaves floating point), so a SolverError is its answer
DOCUMENTED_DIVERGENCES = {
    "extension past the coil-stretch point": "as when a stretch grows without bound",
    "creep stress the model cannot hold": "the stress cannot be held after the jump",
    "creep stress no step reaches": "cannot support the shear stress",
    "vertex tiling too small for the strain": "no longer close",
}
#: and those of the vertex model alone (a simulated tiling need not have a periodic state)
VERTEX_DIVERGENCES = {"vertex tiling with no periodic state": "not periodic after"}
#: documented ranges of the drawn magnitudes (rates, strains, amplitudes, durations,
#: stresses, frequencies): MAGNITUDE's continuous part and the tiny amplitudes
DOCUMENTED = (1e-12, 1e6)
MAX_CREEP_DURATION = 1e10       # issue 16: a creep above yield settles for durations up to it


def in_documented_range(settings_: dict) -> bool:
    """Every positive magnitude among ``settings_`` in :data:`DOCUMENTED` (a creep's duration
    up to :data:`MAX_CREEP_DURATION`)."""
    values = [v for v in settings_.values() if isinstance(v, float)]
    values += [x for v in settings_.values() if isinstance(v, list)
               for x in v if isinstance(x, float)]
    return all(DOCUMENTED[0] <= abs(v) <= DOCUMENTED[1] for v in values if v != 0)


def documented_limit(model_case, proto_case) -> str | None:
    """The documented limitation a valid case falls under, if any (``docs/reliability.md``):
    the tissue at or near its critical point (``|p0 - p0*| <= 1e-3``) oscillated at
    amplitudes below 1e-5, whose periodic perimeter is reached only after many periods and
    where the shooting does not converge ("Left open");
    an ``Oscillatory(method="integrate")`` whose ``max_cycles`` the user set below what
    the transient needs (the protocol's documented refusal)."""
    kind, mparams, _ = model_case
    name, settings_, _ = proto_case
    # a sweep fails with any one of its amplitudes
    amplitudes = settings_.get("amplitudes", [settings_.get("amplitude")])
    oscillating = name in ("Oscillatory", "AmplitudeSweep", "FrequencySweep")
    p0 = mparams.get("p0")
    if (oscillating and kind == "TissueModel" and isinstance(p0, float)
            and abs(p0 - P0_STAR) <= 1e-3
            and any(isinstance(a, float) and a < 1e-5 for a in amplitudes)):
        return "tissue within 1e-3 of p0* at amplitude < 1e-5"
    if name == "Oscillatory" and settings_.get("method") == "integrate" \
            and "max_cycles" in settings_:
        return "max_cycles below what the transient needs"
    return None


def check_exception(exc: BaseException, names: set[str], proto_name: str,
                    in_range: bool = False, limit: str | None = None) -> str:
    """The category of a documented exception; ``AssertionError`` for anything else.

    ``in_range``: the settings are valid and inside the documented ranges, where a
    ``SolverError`` is accepted only for a documented divergence, or for the documented
    limitation ``limit`` (:func:`documented_limit`).
    """
    text = str(exc)
    if isinstance(exc, NotSupported):
        assert proto_name in text or "support" in text, text
        return "refused: NotSupported"
    if isinstance(exc, SolverError):       # names the protocol (a sweep: the point that failed)
        named = [p for p in (proto_name, *protocols.registry()) if f"{p}(" in text]
        assert named and "=" in text, f"SolverError not naming the protocol: {text}"
        documented = dict(DOCUMENTED_DIVERGENCES)
        if "VertexModel(" in text:
            documented.update(VERTEX_DIVERGENCES)
        for divergence, words in documented.items():
            if words in text:
                return f"documented divergence: {divergence}"
        if limit is not None and "not periodic" in text:
            return f"documented limitation: {limit}"
        assert not in_range, f"SolverError on a valid input inside the documented ranges: {text}"
        return "numerical limit outside the documented ranges: SolverError naming the protocol"
    if isinstance(exc, TypeError | ValueError):
        named = [n for n in names if n in text]
        assert named, f"{type(exc).__name__} names none of {sorted(names)}: {text}"
        return f"bad input: {type(exc).__name__} naming the parameter"
    raise AssertionError(f"undocumented {type(exc).__name__}: {text}") from exc


def overflowing_duration(settings_: dict) -> set[str]:
    """``{strain, rate}`` where each is a valid real but ``strain / rate`` overflows (a bad
    combination: the protocols refuse it, naming both)."""
    for strain in ("strain", "strain_before"):
        a, b = settings_.get(strain), settings_.get("rate")
        if all(isinstance(v, float) and math.isfinite(v) and v > 0 for v in (a, b)):
            with np.errstate(over="ignore"):
                if not np.isfinite(np.float64(a) / np.float64(b)):
                    return {strain, "rate"}
    return set()


def run_case(model_case, proto_case) -> None:
    kind, mparams, mbad = model_case
    name, settings_, pbad = proto_case
    tally(f"model {kind}", f"protocol {name}")
    if kind == "TissueModel" and isinstance(mparams.get("p0"), float):
        p0 = mparams["p0"]
        tally("p0 < p0*" if p0 < P0_STAR else "p0 = p0*" if p0 == P0_STAR else
              "p0* < p0 < p0**" if p0 < P0_2STAR else "p0 >= p0**")
    if mbad or pbad:
        tally("bad input drawn")
    names = set(mparams) | set(settings_)
    pbad = pbad | overflowing_duration(settings_)
    try:
        material = build_model(kind, mparams)
        proto = protocols.get(name)(**settings_)
    except Exception as exc:                                   # noqa: BLE001
        category = check_exception(exc, mbad | pbad or names, name)
        assert mbad or pbad, f"valid settings refused: {exc}"
        tally(category)
        return
    assert not (mbad or pbad), f"bad settings {sorted(mbad | pbad)} accepted"
    in_range = in_documented_range(settings_)
    if name == "Creep" and settings_.get("duration", 0.0) > MAX_CREEP_DURATION:
        in_range = False
    try:
        with np.errstate(all="ignore"):
            result = proto.run(material)
    except Exception as exc:                                   # noqa: BLE001
        tally(check_exception(exc, names, name, in_range,
                              documented_limit(model_case, proto_case)))
        return
    check_result(result, proto, material)
    tally("finite result meeting the invariants")


def has_steady_extension(material, rate: float) -> bool:
    """Whether ``material`` has a finite steady state in planar extension at ``rate``
    (decided by :class:`~rheoframe.protocols.ExtensionalFlowCurve`, a steady-state solver
    independent of the transient): past it (the coil-stretch point of Maxwell at
    ``Wi = 1/2``) the transient grows without bound and leaves floating point."""
    try:
        curve = protocols.get("ExtensionalFlowCurve")([rate]).run(material)
    except (SolverError, ValueError):
        return False
    return bool(np.all(np.isfinite(curve.stress)))


@st.composite
def late_grid(draw):
    """Output times starting after 0 for a direct ``respond``."""
    start = draw(log_uniform(1e-6, 1e4))
    steps = draw(st.lists(log_uniform(1e-6, 1e4), min_size=1, max_size=4))
    return start + np.concatenate([[0.0], np.cumsum(steps)])


def run_late_outputs(model_case, flow_kind: str, rate: float, times: np.ndarray) -> None:
    """``respond`` at times starting after 0 equals the run from 0 (bit for bit)."""
    kind, mparams, mbad = model_case
    tally("respond with outputs after t = 0", f"model {kind}")
    if mbad:
        with pytest.raises((TypeError, ValueError)):
            build_model(kind, mparams)
        tally("bad input: model parameter refused")
        return
    material = build_model(kind, mparams)
    flow = (rf.Flow.oscillatory_shear(rate, 1.0) if flow_kind == "oscillatory_shear"
            else rf.Flow.of_kind(flow_kind, rate))
    try:
        late = material.respond(flow, times)
        full = material.respond(flow, np.concatenate([[0.0], times]))
    except Exception as exc:                                   # noqa: BLE001
        in_range = flow_kind != "planar_extension" or has_steady_extension(material, rate)
        tally(check_exception(exc, set(mparams) | {"rate", "times"}, kind, in_range))
        return
    np.testing.assert_array_equal(late.stress, full.stress[1:])
    check_response(late, material)
    tally("finite result meeting the invariants")


COMMON = dict(deadline=None, database=None,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much,
                                     HealthCheck.data_too_large])
CASES = int(os.environ.get("RHEOFRAME_FUZZ_CASES", "10000"))


@settings(max_examples=40, **COMMON)
@given(model=continuum_model(), proto=protocol())
def test_fuzz_protocols_on_continuum_models(model, proto):
    run_case(model, proto)


@settings(max_examples=10, **COMMON)
@given(model=continuum_model(),
       flow_kind=st.sampled_from(["simple_shear", "planar_extension", "oscillatory_shear"]),
       rate=log_uniform(1e-6, 1.0), times=late_grid())
def test_fuzz_outputs_after_zero(model, flow_kind, rate, times):
    run_late_outputs(model, flow_kind, rate, times)


@pytest.mark.fuzz
@settings(max_examples=CASES, phases=[Phase.generate], **COMMON)
@given(data=st.data())
def test_fuzz_everything(data):
    """The long run: protocols on every model (1 case in 50 on the vertex model), and
    direct responds with late outputs (1 in 10).  A case that breaks the rules is recorded
    (not shrunk, the run goes on) and fails :func:`test_fuzz_everything_found_nothing`."""
    pick = data.draw(st.integers(0, 49))
    if pick == 0:
        label, case = "vertex", (data.draw(vertex_model()), data.draw(protocol(vertex=True)))
        runner = run_case
    elif pick <= 5:
        label, runner = "respond with outputs after t = 0", run_late_outputs
        case = (data.draw(continuum_model()),
                data.draw(st.sampled_from(["simple_shear", "planar_extension",
                                           "oscillatory_shear"])),
                data.draw(log_uniform(1e-6, 1.0)), data.draw(late_grid()))
    else:
        case, runner = (data.draw(continuum_model()), data.draw(protocol())), run_case
        label = case[1][0]
    start = time.perf_counter()
    try:
        runner(*case)
    except Exception as exc:                                   # noqa: BLE001
        FAILURES.append(f"{type(exc).__name__}: {str(exc)[:400]} | case {case!r}")
        tally("FAILED")
    SECONDS[label] += time.perf_counter() - start
    tally("cases")
    if COUNTS["cases"] % 100 == 0:
        _report()


@pytest.mark.fuzz
def test_fuzz_everything_found_nothing():
    """Runs after :func:`test_fuzz_everything` (module order): every case kept the rules."""
    _report()
    assert COUNTS["cases"] > 0
    assert not FAILURES, "\n".join(FAILURES[:20])
