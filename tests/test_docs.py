"""Every tutorial in docs/ is code: its ```python blocks run, in order, in one namespace."""

import os
import re
from pathlib import Path

import pytest

DOCS = Path(__file__).resolve().parents[1] / "docs"
PAGES = sorted(p for p in DOCS.glob("*.md") if "```python" in p.read_text())


def test_there_are_tutorials():
    assert {"tutorial.md", "conventions.md"} <= {p.name for p in DOCS.glob("*.md")}


@pytest.mark.parametrize("page", PAGES, ids=[p.stem for p in PAGES])
def test_tutorial_runs(page, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setitem(os.environ, "MPLBACKEND", "Agg")
    blocks = re.findall(r"```python\n(.*?)```", page.read_text(), flags=re.DOTALL)
    namespace: dict = {"__name__": "__tutorial__"}
    for block in blocks:
        exec(compile(block, str(page), "exec"), namespace)
