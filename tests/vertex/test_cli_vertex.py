"""``rheoframe vertex`` flag checks, before anything runs (issue 8 item 10)."""

import numpy as np
import pytest

from rheoframe.apps.cli import main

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


# --- issue 16 items 12, 13, 15, 17 ------------------------------------------------------------

def test_a_stalled_run_saves_its_outputs_as_partial_and_exits_2(capsys, tmp_path):
    """The reported case (StepStallError near strain 6.2): one line, the outputs kept."""
    argv = ["vertex", "startup", "--cells", "16", "--p0", "3.5", "--strain", "8", "--rate", "1",
            "--out", str(tmp_path), "--quiet"]  # fmt: skip
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "Traceback" not in err[0], err
    assert err[0].startswith("rheoframe vertex: error: StepStallError: ")
    csv = tmp_path / "vertex_startup.partial.csv"
    assert f"saved in {csv} and {tmp_path / 'vertex_startup.partial.png'}" in err[0]
    rows = np.loadtxt(csv, delimiter=",", skiprows=1)
    assert 2 <= rows.shape[0] < 101 and rows[-1, 0] < 8.0             # strain column
    assert (tmp_path / "vertex_startup.partial.png").stat().st_size > 0
    assert not (tmp_path / "vertex_startup.csv").exists()


@pytest.mark.parametrize("flags, words", [
    (["--strain", "1e300", "--rate", "1e-300"], ["--strain", "--rate"]),
    (["--strain", "1e-321", "--n", "1000"], ["--strain", "--n"]),
])
def test_unrepresentable_output_times_name_their_flags(capsys, tmp_path, flags, words):
    fails(capsys, ["vertex", "startup", *COMMON, "--out", str(tmp_path), *flags], *words)


def test_an_overflowing_quasistatic_step_count_is_refused(capsys, tmp_path):
    fails(capsys, ["vertex", "quasistatic", *COMMON, "--out", str(tmp_path), "--strain", "1e300",
                   "--step", "1e-300"], "--strain", "--step", "overflows")  # fmt: skip


def test_too_many_cells_for_memory_is_refused_naming_the_estimate(capsys, tmp_path,
                                                                  monkeypatch):
    from rheoframe.models.vertex import resources

    monkeypatch.setattr(resources, "memory_limit", lambda: 10**8)
    fails(capsys, ["vertex", "startup", "--cells", "100000", "--quiet", "--out", str(tmp_path)],
          "--cells", "n_cells = 100000", "1.5 GB", "0.1 GB")  # fmt: skip


def test_out_that_is_a_file_is_named(capsys, tmp_path):
    target = tmp_path / "o16"
    target.write_text("not a directory")
    fails(capsys, ["vertex", "startup", *COMMON, "--out", str(target)],
          f"--out {target} is a file, not a directory")  # fmt: skip
    fails(capsys, ["vertex", "quasistatic", *COMMON, "--out", str(target / "sub")],
          f"{target} is a file, not a directory")  # fmt: skip


def test_resume_names_the_settings_that_differ(capsys, tmp_path):
    path = tmp_path / "c.npz"
    argv = ["vertex", "startup", *COMMON, "--out", str(tmp_path), "--rate", "0.2", "--strain",
            "0.2", "--n", "3", "--checkpoint", str(path)]  # fmt: skip
    main(argv)
    capsys.readouterr()
    message = fails(capsys, [*argv, "--resume", "--p0", "3.7", "--seed", "2"], "--checkpoint",
                    "different run", "p0: 3.9 in the checkpoint, 3.7 here",
                    "seed: 0 in the checkpoint, 2 here", "differing flags: --p0, --seed")
    assert "rate" not in message
    fails(capsys, [*argv[:-6], "--strain", "0.3", "--n", "3", "--checkpoint", str(path),
                   "--resume"], "times: output time 1 is", "--strain/--n/--rate")  # fmt: skip
