"""Every tutorial in docs/ is code: its ```python blocks run, in order, in one namespace, as
the main module of a script would (so ``if __name__ == "__main__":`` blocks run too); code
that starts a local Dask cluster is guarded, and runs as a script as it stands."""

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

DOCS = Path(__file__).resolve().parents[1] / "docs"
PAGES = sorted(p for p in DOCS.glob("*.md") if "```python" in p.read_text())
GUARD = 'if __name__ == "__main__":'


def python_blocks(page: Path) -> list[str]:
    return re.findall(r"```python\n(.*?)```", page.read_text(), flags=re.DOTALL)


def test_there_are_tutorials():
    assert {"tutorial.md", "conventions.md"} <= {p.name for p in DOCS.glob("*.md")}


@pytest.mark.parametrize("page", PAGES, ids=[p.stem for p in PAGES])
def test_tutorial_runs(page, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setitem(os.environ, "MPLBACKEND", "Agg")
    namespace: dict = {"__name__": "__main__"}
    for block in python_blocks(page):
        exec(compile(block, str(page), "exec"), namespace)


def starts_a_local_cluster(line: str) -> bool:
    """A sweep or paper run on local workers, or a LocalCluster of its own."""
    return bool(re.search(r"\.run\(.*workers=|run_paper\(.*workers=|LocalCluster\(", line))


def unguarded_cluster_lines(block: str) -> list[str]:
    """Lines of ``block`` that start a local cluster outside an ``if __name__`` guard."""
    out, guarded = [], False
    for line in block.splitlines():
        if line.startswith(GUARD):
            guarded = True
        elif line and not line[0].isspace():
            guarded = False
        if starts_a_local_cluster(line) and not guarded:
            out.append(line)
    return out


CLUSTER_PAGES = [p for p in PAGES if any(starts_a_local_cluster(line) for b in python_blocks(p)
                                         for line in b.splitlines())]


def test_the_guard_check_sees_guards():
    code = 'import x\nstore = sweep.run("s", workers=2)\n'
    assert unguarded_cluster_lines(code) == ['store = sweep.run("s", workers=2)']
    assert unguarded_cluster_lines(f'{GUARD}\n    sweep.run("s", workers=2)\n') == []
    assert unguarded_cluster_lines(f'{GUARD}\n    pass\nsweep.run("s", workers=2)\n')
    assert "sweeps.md" in [p.name for p in CLUSTER_PAGES]


@pytest.mark.parametrize("page", CLUSTER_PAGES, ids=[p.stem for p in CLUSTER_PAGES])
def test_code_that_starts_a_local_cluster_is_guarded(page):
    """Copied as is into a script, code that starts local Dask workers needs the guard:
    the workers import the main module again."""
    for block in python_blocks(page):
        assert unguarded_cluster_lines(block) == [], page.name


@pytest.mark.slow
def test_the_sweep_example_runs_as_a_script(tmp_path):
    """docs/sweeps.md's first example, copied as is into a file and run by python."""
    (block,) = [b for b in python_blocks(DOCS / "sweeps.md") if "sweep.run(" in b]
    (tmp_path / "sweep_example.py").write_text(block)
    done = subprocess.run([sys.executable, "sweep_example.py"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=600,
                          env={**os.environ, "MPLBACKEND": "Agg"})
    assert done.returncode == 0, done.stderr[-3000:]
    assert "'done': 6" in done.stdout and "'failed': 0" in done.stdout, done.stdout
