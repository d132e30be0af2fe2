import numpy as np
import pytest

import rheoframe as rf
from rheoframe.models import TissueModel


@pytest.fixture(scope="module")
def startup():
    return rf.protocols.Startup(1e-3, 5.0, n=51).run(TissueModel(p0=3.7))


def test_shapes_and_fields(startup):
    r = startup
    assert r.stress.shape == (51, 2, 2) and r["orientation"].shape == (51, 2, 2)
    assert r["perimeter"].shape == r["fluidity"].shape == r.time.shape == (51,)
    np.testing.assert_array_equal(r.shear_stress, r.stress[:, 0, 1])
    np.testing.assert_allclose(r.strain, 1e-3 * r.time)
    assert r.parameters["p0"] == 3.7 and r.model == "TissueModel"
    assert r.info["stats"]["steps"] > 0 and r.info["pruned"] == ["orientation_yy"]
    with pytest.raises(KeyError, match="available"):
        r["shape_index"]


def test_save_load_roundtrip(startup, tmp_path):
    path = startup.save(tmp_path / "run.npz")
    back = rf.load(path)
    assert type(back) is rf.Response
    for name in ("time", "strain", "stress"):
        np.testing.assert_array_equal(getattr(back, name), getattr(startup, name))
    for name in startup.fields:
        np.testing.assert_array_equal(back[name], startup[name])
    assert back.parameters == startup.parameters and back.flow == startup.flow
    assert back.info["stats"] == startup.info["stats"]
    with np.load(path, allow_pickle=False) as data:   # portable: no pickled objects
        assert all(data[k].dtype != object for k in data.files)


def test_flow_curve_roundtrip_and_dataframe(tmp_path):
    f = rf.protocols.FlowCurve(np.logspace(-4, 0, 5)).run(TissueModel(p0=3.9))
    back = rf.load(f.save(tmp_path / "fc.npz"))
    np.testing.assert_array_equal(back.rate, f.rate)
    frame = f.to_dataframe()
    assert list(frame.columns[:6]) == ["rate", "shear_stress", "first_normal_stress_difference",
                                       "stress_xx", "stress_xy", "stress_yy"]
    np.testing.assert_array_equal(frame["viscosity"], f.shear_stress / f.rate)
    assert {"perimeter", "orientation_xy", "fluidity"} <= set(frame.columns)
    np.testing.assert_array_equal(frame["stress_xy"], f.shear_stress)


def test_csv_has_a_header(startup, tmp_path):
    path = startup.to_csv(tmp_path / "s.csv")
    header = path.read_text().splitlines()[0].split(",")
    assert header[:2] == ["strain", "time"] and "perimeter" in header
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    np.testing.assert_allclose(data[:, header.index("stress_xy")], startup.shear_stress)


def test_plot(startup):
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    startup.plot("perimeter", ax=ax, label="p")
    startup.plot(ax=ax)
    assert len(ax.lines) == 2 and ax.get_xlabel() == "strain"
    with pytest.raises(KeyError):
        startup.plot("nonsense", ax=ax)
    plt.close(fig)


def test_result_is_abstract():
    """Result is a contract: it cannot be made, nor can a subclass that leaves out part of it."""
    with pytest.raises(TypeError, match="abstract"):
        rf.Result()

    class ColumnsOnly(rf.Result):
        def columns(self):
            return {}

    with pytest.raises(TypeError, match="_payload"):
        ColumnsOnly()
