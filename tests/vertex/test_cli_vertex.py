"""``rheoframe vertex`` flag checks, before anything runs (issue 8 item 10)."""

import numpy as np
import pytest

from rheoframe.cli import main

COMMON = ["--cells", "16", "--p0", "3.9", "--quiet"]


def fails(capsys, argv, *words):
    with pytest.raises(SystemExit) as err:
        main(argv)
    assert err.value.code == 2
    message = capsys.readouterr().err.strip().splitlines()[-1]
    for word in words:
        assert word in message, message
    return message


@pytest.mark.parametrize(
    "flag, value",
    [("--strain", "inf"), ("--strain", "nan"), ("--strain", "0"), ("--strain", "-1"),
     ("--rate", "0"), ("--rate", "inf"), ("--n", "0"), ("--n", "1"), ("--cells", "3"),
     ("--checkpoint-interval", "-5"), ("--seed", "-1")],
)  # fmt: skip
def test_bad_values_name_their_flag(capsys, tmp_path, flag, value):
    fails(capsys, ["vertex", "startup", *COMMON, "--out", str(tmp_path), flag, value], flag)


def test_quasistatic_step_checks(capsys, tmp_path):
    argv = ["vertex", "quasistatic", *COMMON, "--out", str(tmp_path), "--strain", "0.1"]
    fails(capsys, [*argv, "--step", "0"], "--step")
    fails(capsys, [*argv, "--step", "0.5"], "--step")


def test_checkpoint_and_resume_checks(capsys, tmp_path):
    argv = ["vertex", "startup", *COMMON, "--out", str(tmp_path), "--strain", "0.2",
            "--rate", "0.2", "--n", "3"]  # fmt: skip
    fails(capsys, [*argv, "--checkpoint", str(tmp_path / "no" / "c.npz")], "--checkpoint",
          "cannot be written")  # fmt: skip
    fails(capsys, [*argv, "--resume"], "--resume", "--checkpoint")
    fails(capsys, [*argv, "--resume", "--checkpoint", str(tmp_path / "c.npz")], "does not exist")
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a checkpoint")
    fails(capsys, [*argv, "--resume", "--checkpoint", str(bad)], "--checkpoint", "bad.npz")


def test_resume_reports_what_it_resumes(capsys, tmp_path):
    path = tmp_path / "c.npz"
    argv = ["vertex", "startup", *COMMON, "--out", str(tmp_path), "--rate", "0.2",
            "--checkpoint", str(path), "--checkpoint-interval", "0"]  # fmt: skip
    main([*argv, "--strain", "0.2", "--n", "3"])
    first = np.loadtxt(tmp_path / "vertex_startup.csv", delimiter=",", skiprows=1)
    capsys.readouterr()
    main([*argv, "--strain", "0.4", "--n", "5", "--resume"])
    out = capsys.readouterr().out
    assert f"resuming {path}: t = 1, 3 of 3 outputs recorded (strain 0.2" in out
    whole = np.loadtxt(tmp_path / "vertex_startup.csv", delimiter=",", skiprows=1)
    np.testing.assert_array_equal(whole[:3], first)
    assert whole.shape[0] == 5
    # a checkpoint of another run is refused, naming the flag
    fails(capsys, [*argv, "--strain", "0.4", "--n", "5", "--resume", "--p0", "3.7"],
          "--checkpoint", "different run")  # fmt: skip
