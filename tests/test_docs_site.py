"""The documentation site builds with every warning an error, with its API reference and a
gallery of every figure.  CI runs it; it is skipped where the ``docs`` extra is missing."""

import importlib.util
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"


def load_hook(name):
    spec = importlib.util.spec_from_file_location(name, DOCS / "_hooks" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_source_mirror_has_the_installed_layout(tmp_path):
    mirror = load_hook("source_layout").mirror_layout(ROOT, tmp_path / "mirror")
    package = mirror / "rheoframe"
    for path in ("__init__.py", "models/__init__.py", "models/tissue.py",
                 "models/vertex/__init__.py", "protocols/startup.py", "solvers/__init__.py"):
        assert (package / path).is_file(), path
    assert (package / "models" / "tissue.py").resolve() == ROOT / "models" / "tissue.py"
    assert not (package / "__pycache__").exists()
    load_hook("source_layout").mirror_layout(ROOT, tmp_path / "mirror")   # rebuilds cleanly


def test_the_gallery_hook_finds_what_the_page_does_not_show(tmp_path):
    hook = load_hook("gallery")
    (tmp_path / "figures").mkdir()
    for name in ("figures/a.png", "figures/b.png", "c.png"):
        (tmp_path / name).write_bytes(b"")
    page = "![a](figures/a.png)\n\ntext ![c]( c.png)\n"
    assert hook.missing_figures(page, tmp_path) == ["c.png", "figures/b.png"]


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    for module in ("mkdocs", "material", "mkdocstrings", "mkdocstrings_handlers.python"):
        pytest.importorskip(module, reason="the docs extra is not installed: "
                                           "pip install -e '.[docs]' to build the site")
    out = tmp_path_factory.mktemp("site")
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}
    done = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict",
                           "--config-file", str(ROOT / "mkdocs.yml"), "--site-dir", str(out)],
                          cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stdout[-4000:] + done.stderr[-4000:]
    return out


def test_the_site_builds_strictly_with_an_api_reference(site):
    pages = sorted(p.stem for p in (DOCS / "api").glob("*.md") if p.stem != "index")
    assert {"models", "protocols", "figures", "solvers"} <= set(pages)
    for stem in pages:
        html = (site / "api" / stem / "index.html").read_text()
        assert html.count('class="doc doc-heading"') >= 1, stem
    models = (site / "api" / "models" / "index.html").read_text()
    for name in ("TissueModel", "Maxwell", "FluidityMaxwell", "yield_stress"):
        assert 'id="rheoframe.models.' in models and name in models, name
    # numpydoc sections are parsed, not shown as raw text
    figures = (site / "api" / "figures" / "index.html").read_text()
    assert "p0_colour" in figures and "Parameters" in figures and "----------" not in figures


def test_every_tutorial_page_is_built(site):
    for page in DOCS.glob("*.md"):
        built = site / ("index.html" if page.stem == "index" else f"{page.stem}/index.html")
        assert built.is_file(), page.name


def test_the_gallery_shows_every_figure(site):
    html = (site / "gallery" / "index.html").read_text()
    shown = {Path(src).name for src in re.findall(r'<img[^>]+src="([^"]+)"', html)}
    every = {p.name for p in DOCS.rglob("*.png")}
    assert every and every <= shown, every - shown
    assert {"fig1_quasistatic.png", "fig2_startup.png", "fig3_flow_curves.png"} <= shown
