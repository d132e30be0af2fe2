"""``rheoframe vertex extension``: planar extension from the command line, with resume."""

import numpy as np

import rheoframe as rf
from rheoframe.apps.cli import main
from rheoframe.models.vertex import VertexModel

ARGV = ["vertex", "extension", "--cells", "16", "--p0", "3.8", "--seed", "1", "--quiet",
        "--rate", "0.05"]  # fmt: skip


def test_extension_writes_the_protocol_response_and_resumes(capsys, tmp_path):
    path = tmp_path / "c.npz"
    argv = [*ARGV, "--out", str(tmp_path), "--checkpoint", str(path),
            "--checkpoint-interval", "0"]  # fmt: skip
    main([*argv, "--strain", "0.6", "--n", "4"])
    assert (tmp_path / "vertex_extension.png").stat().st_size > 0
    first = np.genfromtxt(tmp_path / "vertex_extension.csv", delimiter=",", names=True)
    capsys.readouterr()
    main([*argv, "--strain", "1.2", "--n", "7", "--resume"])
    assert f"resuming {path}" in capsys.readouterr().out
    whole = np.genfromtxt(tmp_path / "vertex_extension.csv", delimiter=",", names=True)
    np.testing.assert_array_equal(whole[:4], first)
    direct = rf.protocols.PlanarExtension(rate=0.05, strain=1.2, n=7).run(
        VertexModel(3.8, n_cells=16, seed=1))
    s = direct.stress
    np.testing.assert_allclose(whole["stress_xx"] - whole["stress_yy"], s[:, 0, 0] - s[:, 1, 1],
                               rtol=1e-12, atol=1e-14)
