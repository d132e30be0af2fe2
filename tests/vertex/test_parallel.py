"""The multithreaded kernels (RHEOFRAME_VERTEX_PARALLEL=1) reproduce the serial run exactly."""

import os
import subprocess
import sys

import numpy as np
import pytest

SCRIPT = """
import sys
import numpy as np
from rheoframe.flow import Flow
from rheoframe.models.vertex import VertexModel
r = VertexModel(3.9, n_cells=32, seed=3).respond(Flow.simple_shear(0.2), np.linspace(0, 10, 6))
np.save(sys.argv[1], np.concatenate([r.stress.ravel(), r["t1_count"], r["perimeter"]]))
"""


@pytest.mark.slow
def test_two_threads_match_serial_bit_for_bit(tmp_path):
    out = {}
    for mode, env in (("serial", {}), ("parallel", {"RHEOFRAME_VERTEX_PARALLEL": "1"})):
        path = tmp_path / f"{mode}.npy"
        env = dict(os.environ, NUMBA_NUM_THREADS="2", PYTHONWARNINGS="ignore", **env)
        subprocess.run([sys.executable, "-c", SCRIPT, str(path)], env=env, check=True)
        out[mode] = np.load(path)
    np.testing.assert_array_equal(out["serial"], out["parallel"])
    assert out["serial"][-12:-6].max() > 0  # the run made T1s


@pytest.mark.slow
def test_ensemble_over_processes_matches_the_serial_loop():
    """Worker processes load the cached kernels afresh: ~10-30 s on a loaded machine."""
    from rheoframe.flow import Flow
    from rheoframe.models.vertex import VertexModel, respond_ensemble

    models = [VertexModel(3.9, n_cells=16, seed=s) for s in (0, 1)]
    flow, times = Flow.simple_shear(0.2), np.linspace(0, 5, 4)
    parallel = respond_ensemble(models, flow, times, workers=2)
    for model, r in zip(models, parallel, strict=True):
        serial = model.respond(flow, times)
        np.testing.assert_array_equal(r.stress, serial.stress)
        np.testing.assert_array_equal(r["t1_count"], serial["t1_count"])
    with pytest.raises(ValueError, match="checkpoint"):
        respond_ensemble(models, flow, times, checkpoint="x.npz")
    with pytest.raises(TypeError, match="VertexModel"):
        respond_ensemble(["model"], flow, times)
