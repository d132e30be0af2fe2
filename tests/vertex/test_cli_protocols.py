"""The ``rheoframe vertex`` command and the protocols running unchanged on the vertex model."""

import numpy as np

from rheoframe.apps.cli import main
from rheoframe.models.vertex import VertexModel
from rheoframe.protocols import FlowCurve, Startup


def test_cli_startup_and_quasistatic(tmp_path):
    common = ["--cells", "16", "--p0", "3.9", "--strain", "0.2", "--out", str(tmp_path), "--quiet"]
    main(["vertex", "startup", "--rate", "0.2", "--n", "5", *common])
    main(["vertex", "quasistatic", "--step", "0.1", *common])
    for mode, rows in (("startup", 5), ("quasistatic", 3)):
        csv = tmp_path / f"vertex_{mode}.csv"
        header = csv.read_text().splitlines()[0].split(",")
        assert header[:2] == ["strain", "time"] and "stress_xy" in header
        assert np.loadtxt(csv, delimiter=",", skiprows=1).shape[0] == rows
        assert (tmp_path / f"vertex_{mode}.png").stat().st_size > 0


def test_protocols_run_unchanged():
    model = VertexModel(3.9, n_cells=16, seed=0)
    r = Startup(rate=0.2, strain=1.0, n=6).run(model)
    assert r.shear_stress.shape == (6,) and r.info["protocol"]["name"] == "Startup"
    curve = FlowCurve([0.2, 0.4], options={"strain": 2.0, "n": 21}).run(model)
    assert curve.stress.shape == (2, 2, 2)
    assert np.all(np.isfinite(np.array(curve.info["stress_error"])))


def test_oscillatory_runs_on_the_vertex_model_unchanged():
    from rheoframe.protocols import Oscillatory

    osc = Oscillatory(amplitude=0.05, frequency=0.5, cycles=3, points_per_cycle=32, tol=0.5)
    res = osc.run(VertexModel(p0=3.6, n_cells=32, seed=0))
    assert res.analysis.storage_modulus > 0 and np.isfinite(res.analysis.loss_modulus)
    assert res.response.shear_stress.shape == (3 * 32 + 1,)
