"""MkDocs hook: give the API reference the installed package layout.

``pyproject.toml`` maps ``rheoframe.models`` to ``models/`` and ``rheoframe.protocols`` to
``protocols/`` (``[tool.setuptools] package-dir``), which griffe's static analysis cannot
follow from a source checkout.  At startup this hook mirrors the installed layout with
symbolic links under ``build/griffe/`` (``build/`` is git-ignored); ``mkdocs.yml`` points
mkdocstrings there.  The links point at the working tree, so the reference is always the
current source.
"""

from __future__ import annotations

import shutil
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
MIRROR = ROOT / "build" / "griffe"


def mirror_layout(root: Path = ROOT, mirror: Path = MIRROR) -> Path:
    """Mirror the installed package tree of ``root`` under ``mirror`` with symlinks.

    Parameters
    ----------
    root : Path
        Repository root (holds ``pyproject.toml``).
    mirror : Path
        Directory to (re)create.

    Returns
    -------
    Path
        ``mirror``.
    """
    package_dir = tomllib.loads((root / "pyproject.toml").read_text())["tool"]["setuptools"][
        "package-dir"]
    shutil.rmtree(mirror, ignore_errors=True)
    # parents before children: a mapped subpackage replaces what its parent would hold
    for name in sorted(package_dir, key=lambda n: n.count(".")):
        source = root / package_dir[name]
        target = mirror.joinpath(*name.split("."))
        if target.is_symlink():
            target.unlink()
        target.mkdir(parents=True, exist_ok=True)
        for entry in source.iterdir():
            link = target / entry.name
            if entry.name != "__pycache__" and not link.exists() and not link.is_symlink():
                link.symlink_to(entry)
    return mirror


def on_startup(command: str, dirty: bool) -> None:
    """Create the mirror before mkdocstrings looks for the package."""
    mirror_layout()
