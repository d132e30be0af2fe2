"""Issue 8 items 5-8: no silent NaN or empty results, one input rule, failures that name the
protocol, and damaged result files that say so (regression tests of the reported cases)."""

import zipfile

import numpy as np
import pytest

import rheoframe as rf
from rheoframe.models import FluidityMaxwell, Maxwell, TissueModel

P = rf.protocols


# --- item 5: silent NaN and empty results ---------------------------------------------------

@pytest.mark.parametrize("model", [TissueModel(p0=3.7), FluidityMaxwell(), Maxwell()],
                         ids=["tissue", "fluidity", "maxwell"])
def test_unrepresentable_flow_curve_raises_naming_the_rate(model):
    with pytest.raises(ValueError, match=r"rate.*1e\+300"):
        P.FlowCurve(rates=[1e-300, 1e300]).run(model)


def test_tiny_rates_give_finite_flow_curves():
    # the representable end of the reported case is fine, and on the closed form
    r = P.FlowCurve(rates=[1e-300, 1e-9]).run(FluidityMaxwell(beta=2.0, tau0=1.0))
    assert np.all(np.isfinite(r.stress))
    np.testing.assert_allclose(r.shear_stress, (1 + r.rate / 2) / 2, rtol=1e-15)


@pytest.mark.parametrize("make", [
    lambda: P.FrequencySweep([]), lambda: P.AmplitudeSweep([]), lambda: P.FlowCurve([]),
    lambda: P.ExtensionalFlowCurve(np.array([])), lambda: P.FrequencySweep([[1.0, 2.0]])])
def test_empty_sweeps_are_refused(make):
    with pytest.raises(ValueError, match=r"^(frequencies|amplitudes|rates) must be a non-empty"):
        make()


# --- item 6: one rule: real finite numbers only, bools refused ------------------------------

BAD_TYPES = ["1e-3", True, None, 1j, object()]


@pytest.mark.parametrize("value", BAD_TYPES, ids=repr)
@pytest.mark.parametrize("make, name", [
    (lambda v: P.Startup(rate=v, strain=1.0), "rate"),
    (lambda v: P.Startup(rate=1.0, strain=v), "strain"),
    (lambda v: P.Oscillatory(amplitude=v, frequency=1.0), "amplitude"),
    (lambda v: P.Creep(stress=v, duration=1.0), "stress"),
    (lambda v: P.StepStrain(amplitude=0.1, duration=v), "duration"),
    (lambda v: P.Cessation(rate=v, strain_before=1.0, duration=1.0), "rate"),
    (lambda v: P.PlanarExtension(rate=v, strain=1.0), "rate"),
    (lambda v: P.FlowCurve(rates=[1.0, v]), r"rates\[1\]"),
    (lambda v: P.FrequencySweep([1.0], amplitude=v), "amplitude"),
    (lambda v: Maxwell(modulus=v), "modulus"),
    (lambda v: TissueModel(p0=v), "p0"),
    (lambda v: rf.ShearStress(v), "stress"),
])
def test_non_numbers_are_type_errors_naming_the_parameter(make, name, value):
    with pytest.raises(TypeError, match=rf"^{name} must be a real number \(.*<.*\)"):
        make(value)


@pytest.mark.parametrize("value", [np.nan, np.inf, -np.inf, 0.0, -1.0])
@pytest.mark.parametrize("make, name", [
    (lambda v: P.Startup(rate=v, strain=1.0), "rate"),
    (lambda v: P.Oscillatory(amplitude=1.0, frequency=v), "frequency"),
    (lambda v: P.FrequencySweep([v]), r"frequencies\[0\]"),
    (lambda v: Maxwell(relaxation_time=v), "relaxation_time"),
])
def test_out_of_range_numbers_are_value_errors_naming_the_range(make, name, value):
    with pytest.raises(ValueError, match=rf"^{name} = .* outside the allowed range 0 < "):
        make(value)


@pytest.mark.parametrize("value", [True, "201", 2.5, np.nan])
def test_counts_must_be_integers(value):
    error = TypeError if isinstance(value, bool | str) else ValueError
    with pytest.raises(error, match="^n"):
        P.Startup(rate=1.0, strain=1.0, n=value)


def test_numpy_numbers_are_accepted():
    s = P.Startup(rate=np.float32(0.5), strain=np.int64(2), n=np.int64(5))
    assert type(s.rate) is float and s.rate == 0.5 and type(s.n) is int
    assert Maxwell(modulus=np.float64(2.0)).modulus == 2.0


def test_not_a_material_is_a_type_error_for_every_protocol():
    shipped = {n: c for n, c in P.registry().items() if c.__module__.startswith("rheoframe.")}
    for name, cls in shipped.items():
        protocol = cls.from_dict({"name": name, **EXAMPLES[name]})
        with pytest.raises(TypeError, match=rf"^{name}\.run: material must be a rheoframe "
                                            r"Material.*'not a model'"):
            protocol.run("not a model")


EXAMPLES = {"Startup": {"rate": 1.0, "strain": 1.0}, "FlowCurve": {"rates": [1.0]},
            "ExtensionalFlowCurve": {"rates": [0.1]},
            "Oscillatory": {"amplitude": 0.1, "frequency": 1.0},
            "FrequencySweep": {"frequencies": [1.0]}, "AmplitudeSweep": {"amplitudes": [0.1]},
            "StepStrain": {"amplitude": 0.1, "duration": 1.0},
            "Cessation": {"rate": 1.0, "strain_before": 1.0, "duration": 1.0},
            "Creep": {"stress": 0.1, "duration": 1.0},
            "PlanarExtension": {"rate": 0.1, "strain": 1.0}}


@pytest.mark.parametrize("solver", ["rk45", "Radau", 1e-6, {"rtol": 1e-6}])
def test_a_bad_solver_is_a_type_error_naming_it(solver):
    with pytest.raises(TypeError, match="^solver must be a rheoframe Solver"):
        P.Startup(rate=1.0, strain=1.0, n=3).run(Maxwell(), solver=solver)


def test_unknown_respond_options_are_refused():
    with pytest.raises(TypeError, match=r"unexpected keyword argument 'tolerance'"):
        Maxwell().respond(rf.Flow.simple_shear(1.0), [0.0, 1.0], tolerance=1e-3)
    with pytest.raises(TypeError, match=r"unexpected keyword argument 'rtol'"):
        Maxwell().respond(rf.ShearStress(1.0), [0.0, 1.0], rtol=1e-6)   # a solver's job now


def test_every_loading_has_a_driver_and_a_non_loading_is_a_type_error():
    from rheoframe.flow import Loading
    from rheoframe.solving.drive import DRIVERS, driver_for

    for cls in DRIVERS:
        assert issubclass(cls, Loading) and cls.control in ("rate", "stress")
    assert {c.__name__ for c in Loading.__subclasses__()} == {c.__name__ for c in DRIVERS}
    with pytest.raises(TypeError, match="flow must be a loading"):
        Maxwell().respond(1.0, [0.0, 1.0])
    with pytest.raises(TypeError, match="flow must be a loading"):
        driver_for(np.array([[0.0, 1.0], [0.0, 0.0]]))


def test_a_creep_takes_its_integration_from_the_solver():
    """A Scipy solver sets the creep's method and rtol, another solver its rtol (LSODA);
    a bad solver is the same TypeError as for any loading; a creep has no initial state."""
    m, times = Maxwell(), np.linspace(0.0, 2.0, 5)
    default = m.respond(rf.ShearStress(0.5), times)
    assert default.info["solver"] == "scipy LSODA rtol=1e-10"
    radau = m.respond(rf.ShearStress(0.5), times, solver=rf.Scipy("Radau", rtol=1e-9))
    assert radau.info["solver"] == "scipy Radau rtol=1e-09"
    loose = m.respond(rf.ShearStress(0.5), times, solver=rf.solvers.Rosenbrock(rtol=1e-6))
    assert loose.info["solver"] == "scipy LSODA rtol=1e-06"
    np.testing.assert_allclose(radau.strain, default.strain, rtol=1e-7)
    with pytest.raises(TypeError, match="^solver must be a rheoframe Solver"):
        m.respond(rf.ShearStress(0.5), times, solver="LSODA")
    with pytest.raises(ValueError, match="starts from rest"):
        m.respond(rf.ShearStress(0.5), times, initial=m.rest_state())


# --- item 7: failures name the protocol, its parameters and where ---------------------------

class Picky(Maxwell):
    """Refuses initial states with a sizeable orientation: the states an oscillation reaches
    after its first period (as TissueModel refused the bad states of a failed integration,
    blaming an "initial perimeter" the user never set)."""

    def check_initial(self, state):
        if abs(state["orientation"][0, 1]) > 1e-3:
            raise ValueError("initial orientation_xy is too large")


def test_a_rejected_intermediate_state_is_blamed_on_the_protocol_and_period():
    with pytest.raises(rf.SolverError) as info:
        P.Oscillatory(amplitude=0.1, frequency=1.0).run(Picky())
    message = str(info.value)
    assert message.startswith("Oscillatory(amplitude=0.1, frequency=1.0, cycles=3, ")
    assert "on Picky(" in message and "period 1 (t = " in message
    assert "the state reached by integration was rejected" in message


def test_solver_failures_name_protocol_parameters_and_period():
    with pytest.raises(rf.SolverError, match=r"^Oscillatory\(amplitude=1\.0, frequency=1\.0, "
                                             r".* on TissueModel\(.*\): period 0 \(t = 0 to "
                                             r"6\.28319\): .*max"):
        P.Oscillatory(amplitude=1.0, frequency=1.0).run(TissueModel(p0=3.7),
                                                        solver=rf.Rosenbrock(max_steps=5))


def test_phase_failures_name_the_phase():
    with pytest.raises(rf.SolverError, match=r"^Cessation\(rate=0\.1, .*shear before the stop"):
        P.Cessation(0.1, 10.0, 1.0).run(TissueModel(p0=3.7),
                                        solver=rf.Rosenbrock(max_steps=2))
    with pytest.raises(rf.SolverError, match=r"^StepStrain\(amplitude=0\.5, .*, ramp: "):
        P.StepStrain(0.5, 1.0, ramp_time=1.0).run(TissueModel(p0=3.7),
                                                  solver=rf.Rosenbrock(max_steps=2))


# --- item 8: damaged result files -------------------------------------------------------------

@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    path = tmp_path_factory.mktemp("results") / "good.npz"
    P.Startup(rate=1.0, strain=1.0, n=5).run(Maxwell()).save(path)
    return path


def damaged_files(saved, tmp_path):
    data = saved.read_bytes()
    files = {
        "empty": b"",
        "truncated": data[: len(data) // 2],
        "truncated_tail": data[:-30],
        "random": np.random.default_rng(0).bytes(4096),
        "text": b"time,stress\n0,1\n",
        "zip_garbage": b"PK\x03\x04" + b"\x00" * 200,
    }
    out = {}
    for name, content in files.items():
        path = tmp_path / f"{name}.npz"
        path.write_bytes(content)
        out[name] = path
    objects = tmp_path / "objects.npy"
    np.save(objects, np.array([{"a": 1}], dtype=object), allow_pickle=True)
    out["object_npy"] = objects
    foreign = tmp_path / "foreign.npz"
    np.savez(foreign, x=np.arange(3))
    out["foreign_npz"] = foreign
    bare = tmp_path / "bare.npy"
    np.save(bare, np.arange(3))
    out["bare_npy"] = bare
    obj = tmp_path / "object.npz"
    np.savez(obj, header=np.array([{"a": 1}], dtype=object))
    out["object_header"] = obj
    # a member of a good archive flipped: the zip CRC or zlib stream breaks on read
    flipped = tmp_path / "flipped.npz"
    with zipfile.ZipFile(saved) as zin, zipfile.ZipFile(flipped, "w") as zout:
        for item in zin.infolist():
            body = zin.read(item.filename)
            if item.filename == "stress.npy":
                body = body[:-8]
            zout.writestr(item, body)
    out["member_short"] = flipped
    bad_header = tmp_path / "bad_header.npz"
    np.savez(bad_header, header=np.frombuffer(b"{not json", dtype=np.uint8))
    out["bad_header"] = bad_header
    other_format = tmp_path / "other_format.npz"
    np.savez(other_format, header=np.frombuffer(b'{"format": "x"}', dtype=np.uint8))
    out["other_format"] = other_format
    return out


def test_damaged_files_raise_a_clear_error_naming_the_file(saved, tmp_path):
    for name, path in damaged_files(saved, tmp_path).items():
        with pytest.raises(rf.ResultFileError) as info:
            rf.load(path)
        message = str(info.value)
        assert message.startswith(str(path)), name
        assert "not a readable rheoframe result file" in message, name
        assert "pickle" not in message[len(str(path)):].lower(), name
        error = info.value      # no chained numpy/zipfile traceback behind it
        assert error.__cause__ is None, name
        assert error.__context__ is None or error.__suppress_context__, name


def test_result_file_error_is_a_value_error_and_missing_files_say_so(tmp_path):
    assert issubclass(rf.ResultFileError, ValueError)
    with pytest.raises(FileNotFoundError, match="no such result file"):
        rf.load(tmp_path / "absent.npz")


def test_a_good_file_still_loads(saved):
    r = rf.load(saved)
    assert isinstance(r, rf.Response) and r.protocol["name"] == "Startup"


@pytest.mark.parametrize("make, error, name", [
    (lambda: rf.Flow.simple_shear("1e-3"), TypeError, "rate"),
    (lambda: rf.Flow.simple_shear(True), TypeError, "rate"),
    (lambda: rf.Flow.simple_shear(np.nan), ValueError, "rate"),
    (lambda: rf.Flow.oscillatory_shear(1.0, "1"), TypeError, "frequency"),
    (lambda: rf.Flow(((0, 1), (0, 0)), 1.0, frequency=-1.0), ValueError, "frequency"),
    (lambda: rf.Rosenbrock(rtol="1e-7"), TypeError, "rtol"),
    (lambda: rf.Rosenbrock(atol={"perimeter": -1.0}), ValueError, r"atol\['perimeter'\]"),
    (lambda: rf.Rosenbrock(max_steps=0), ValueError, "max_steps"),
    (lambda: rf.Rosenbrock(max_steps=True), TypeError, "max_steps"),
    (lambda: rf.Scipy(rtol=np.nan), ValueError, "rtol"),
    (lambda: Maxwell().respond(rf.Flow.simple_shear(1.0), ["0", "1"]), TypeError, "times"),
    (lambda: Maxwell().respond(rf.Flow.simple_shear(1.0), [True, False]), TypeError, "times"),
])
def test_flows_solvers_and_times_follow_the_same_rule(make, error, name):
    with pytest.raises(error, match=f"^{name}"):
        make()


@pytest.mark.parametrize("make, names", [
    (lambda: P.Startup(rate=1e-300, strain=1e300), "strain / rate"),
    (lambda: P.PlanarExtension(rate=1e-300, strain=1e300), "strain / rate"),
    (lambda: P.Cessation(rate=1e-300, strain_before=1e300, duration=1.0), "strain_before / rate"),
], ids=["Startup", "PlanarExtension", "Cessation"])
def test_overflowing_duration_names_strain_and_rate(make, names):
    """``strain / rate`` overflowing said "times must be finite"; it names both settings."""
    with pytest.raises(ValueError, match=rf"{names} = 1e\+300 / 1e-300 overflows"):
        make()


# --- issue 16 item 13: settings that would only fail later, refused by the protocol's check ---

@pytest.mark.parametrize("settings, named", [
    ({"decades": 400}, r"^decades = 400.0 is too many for duration = 10.0: .* underflows to 0 "
                       r"\(0 < decades <= about 323.3 here\)"),
    ({"decades": 1e-20}, r"^decades = 1e-20 is too few for n = 201 log-spaced outputs"),
    ({"spacing": "linear", "duration": 1e-321, "n": 1000},
     r"^duration = 1e-321 is too short for n = 1000 linearly spaced outputs"),
])
def test_step_strain_grids_that_cannot_be_built_are_refused(settings, named):
    with pytest.raises(ValueError, match=named):
        P.StepStrain(**{"amplitude": 0.1, "duration": 10.0, **settings})


def test_step_strain_grids_at_the_edge_are_accepted_and_increasing():
    for settings in ({"decades": 308.5}, {"decades": 1e-6}, {"duration": 1e-300, "n": 40,
                                                              "decades": 12.0},
                     {"spacing": "linear", "duration": 1e-300}):
        t = P.StepStrain(**{"amplitude": 0.1, "duration": 10.0, **settings}).times()
        assert t[0] == 0 and np.all(np.diff(t) > 0) and np.all(np.isfinite(t)), settings


@pytest.mark.parametrize("make", [
    lambda **kw: P.Creep(stress=0.5, duration=10.0, **kw),
    lambda **kw: P.Cessation(rate=1e-2, strain_before=None, duration=10.0, **kw),
], ids=["Creep", "Cessation"])
@pytest.mark.parametrize("settings, named", [
    ({"decades": 400}, r"^decades = 400.0 is too many for duration = 10.0"),
    ({"decades": 1e-20}, r"^decades = 1e-20 is too few"),
])
def test_creep_and_cessation_grids_that_cannot_be_built_are_refused(make, settings, named):
    """``Creep(decades=400)`` and ``Cessation(decades=400)`` were built and then failed in
    numpy at run time ("Geometric sequence cannot include zero")."""
    with pytest.raises(ValueError, match=named):
        make(**settings)


def test_a_vertex_model_refuses_a_stress_loading_by_name():
    """Before: ``AttributeError`` from deep inside the run (a ShearStress has no rate)."""
    from rheoframe.material import NotSupported
    from rheoframe.models.vertex import VertexModel

    with pytest.raises(NotSupported, match="follows an imposed rate.*ShearStress"):
        VertexModel(p0=3.8, n_cells=16, seed=0).respond(rf.ShearStress(0.1), [0.0, 1.0])
