"""The command line: one-line user errors with exit status 2, --version, lazy plug-ins."""

import subprocess
import sys
from pathlib import Path

import pytest

import rheoframe
from rheoframe import cache
from rheoframe.apps import cli

ROOT = Path(__file__).resolve().parents[1]


SCRIPT = Path(sys.executable).parent / "rheoframe"      # the installed console script


def _main(capsys, *args):
    with pytest.raises(SystemExit) as stop:
        cli.main(list(args))
    return stop.value.code, capsys.readouterr()


def test_version(capsys):
    code, out = _main(capsys, "--version")
    assert code == 0 and out.out.strip() == f"rheoframe {rheoframe.__version__}"


@pytest.mark.parametrize("args, named", [
    (["--bogus"], "--bogus"),
    (["figures", "--bogus"], "--bogus"),
    (["cache", "info", "--bogus=3"], "--bogus=3"),
    (["cache", "bogus"], "'bogus'"),
    (["bogus"], "'bogus'"),
    ([], "a command is required"),
    (["cache"], "ACTION"),
    (["figures", "--n", "many"], "--n"),
])
def test_usage_errors_are_one_line_naming_the_problem(capsys, args, named):
    code, out = _main(capsys, *args)
    assert code == 2
    assert out.out == "" and len(out.err.strip().splitlines()) == 1
    assert named in out.err and "Traceback" not in out.err


def test_refused_input_is_one_line_with_status_2(capsys, monkeypatch):
    """An error the library raises for bad input: one line, status 2, no traceback."""
    def refuse(args):
        raise ValueError("rate = -1 must be a finite number > 0\n(more detail)")

    def interrupted(args):
        raise KeyboardInterrupt

    monkeypatch.setattr(cache, "describe", lambda: refuse(None))
    assert cli.main(["cache", "info"]) == 2
    err = capsys.readouterr().err
    assert err.strip() == ("rheoframe cache: error: rate = -1 must be a finite number > 0 "
                           "(more detail)")
    with pytest.raises(ValueError, match="rate = -1"):
        cli.main(["--traceback", "cache", "info"])
    monkeypatch.setattr(cache, "describe", lambda: interrupted(None))
    assert cli.main(["cache", "info"]) == 130


def test_bad_cache_size_is_a_user_error(monkeypatch, capsys):
    monkeypatch.setenv("RHEOFRAME_CACHE_MAX_MB", "lots")
    assert cli.main(["cache", "info"]) == 2
    assert "RHEOFRAME_CACHE_MAX_MB" in capsys.readouterr().err


def test_console_script_exit_status():
    out = subprocess.run([SCRIPT, "--bogus"], capture_output=True, text=True, timeout=300)
    assert out.returncode == 2 and out.stderr.count("\n") == 1 and "--bogus" in out.stderr
    out = subprocess.run([SCRIPT, "--version"], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0 and out.stdout.strip() == f"rheoframe {rheoframe.__version__}"


def _fake_entry(directory, stem, size):
    (directory / f"{stem}.py").write_bytes(b"#" * size)


def test_cache_info_and_clear(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("RHEOFRAME_CACHE_DIR", str(tmp_path))
    _fake_entry(tmp_path, "rf_a_1", 1_500_000)
    _fake_entry(tmp_path, "rf_b_2", 500_000)
    (tmp_path / "mine.txt").write_text("not the cache's")
    assert cli.main(["cache", "info", "--entries"]) == 0
    out = capsys.readouterr().out
    assert f"directory: {tmp_path}" in out and "entries:   2" in out and "2.0 MB" in out
    assert "rf_a_1" in out and "rf_b_2" in out
    assert cli.main(["cache", "clear"]) == 0
    assert "removed 2 entries (2.0 MB)" in capsys.readouterr().out
    assert [p.name for p in tmp_path.iterdir()] == ["mine.txt"]
    assert cli.main(["cache", "info"]) == 0
    assert "entries:   0" in capsys.readouterr().out


def test_every_command_is_registered_by_its_plug_in():
    """Each listed module adds the command it is listed for; the help is the listing."""
    import argparse

    for command in cli.COMMANDS:
        module = __import__(command.module, fromlist=["add_subparser"])
        sub = argparse.ArgumentParser().add_subparsers()
        module.add_subparser(sub)
        assert list(sub.choices) == [command.name]


def test_the_core_imports_no_plug_in():
    """``--help``, ``--version`` and ``cache info`` import neither the other plug-ins nor
    matplotlib, and the library's modules never import the CLI or a plug-in command."""
    code = ("import sys; from rheoframe.apps import cli\n"
            "for args in (['--version'], ['--help'], ['cache', 'info']):\n"
            "    try:\n        cli.main(args)\n    except SystemExit:\n        pass\n"
            "print(sorted(m for m in sys.modules if m in ('rheoframe.apps.figures', "
            "'rheoframe.models.vertex.cli', 'matplotlib', 'rheoframe.apps.cache_cli')))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, timeout=300)
    assert out.stdout.strip().splitlines()[-1] == "['rheoframe.apps.cache_cli']"
    for path in (ROOT / "rheoframe").rglob("*.py"):
        if path.name not in ("cli.py", "cache_cli.py"):
            text = path.read_text()
            assert "rheoframe.apps.cli" not in text and "from .cli" not in text, path


# --- issue 16 items 15, 18, 21 -----------------------------------------------------------------

def test_a_cache_dir_that_is_a_file_is_one_line_naming_it(tmp_path, monkeypatch, capsys):
    target = tmp_path / "cache"
    target.write_text("a file")
    for root, problem in ((target, f"RHEOFRAME_CACHE_DIR={target} is a file, not a directory"),
                          (target / "sub", f"RHEOFRAME_CACHE_DIR={target / 'sub'} cannot be "
                                           f"created: {target} is a file, not a directory")):
        monkeypatch.setenv("RHEOFRAME_CACHE_DIR", str(root))
        with pytest.raises(NotADirectoryError, match="^" + problem.replace("(", r"\(")):
            cache.cache_dir()
        assert cli.main(["cache", "info"]) == 2
        err = capsys.readouterr().err
        assert err == f"rheoframe cache: error: {problem}\n"


@pytest.mark.parametrize("command", [["fit"], ["paper"], ["vertex", "startup"], ["sweep", "run"],
                                     ["cache", "info"], ["figures"]])
def test_help_is_plain_text(capsys, command):
    code, out = _main(capsys, *command, "--help")
    assert code == 0 and out.out.startswith("usage: rheoframe")
    for markup in ("``", "**", ":mod:`", ":class:`", ":func:`", ":meth:`"):
        assert markup not in out.out, (markup, out.out)


def test_plain_text_drops_rest_and_markdown_markup():
    text = ("``rheoframe fit``: see :mod:`rheoframe.fit.spec`, :class:`~rheoframe.flow.Flow`, "
            ":meth:`respond <rheoframe.Material.respond>`, **bold**, `code`, "
            "[docs](https://x.org/a), a * b * c, 2**3, example::\n    indented\n")
    assert cli.plain_text(text) == (
        "rheoframe fit: see rheoframe.fit.spec, Flow, respond, bold, code, docs "
        "(https://x.org/a), a * b * c, 2**3, example:\n    indented\n")


def test_fit_and_sweep_are_lazy_attributes():
    code = ("import sys, rheoframe as rf\n"
            "before = sorted(m for m in sys.modules if m.startswith(('rheoframe.fit', "
            "'rheoframe.sweep')))\n"
            "print(before, 'fit' in dir(rf), rf.fit.fit.__module__, rf.sweep.Sweep.__name__)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, timeout=300)
    assert out.stdout.split() == ["[]", "True", "rheoframe.fit.solve", "Sweep"]
