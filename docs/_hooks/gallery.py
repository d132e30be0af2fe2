"""MkDocs hook: keep the gallery complete.

``docs/gallery.md`` shows the figures with captions.  Any PNG under ``docs/`` that the page
does not show yet (a figure added by a new page or benchmark) is appended to it under
"Other figures", so the gallery shows every figure of the site.
"""

from __future__ import annotations

import re
from pathlib import Path

GALLERY = "gallery.md"


def missing_figures(markdown: str, docs_dir: Path) -> list[str]:
    """PNG paths under ``docs_dir`` (relative, POSIX) that ``markdown`` does not show.

    Parameters
    ----------
    markdown : str
        Source of the gallery page.
    docs_dir : Path
        The site's ``docs_dir``.

    Returns
    -------
    list of str
        Sorted relative paths.
    """
    shown = set(re.findall(r"!\[[^\]]*\]\(([^)\s]+)", markdown))
    every = {p.relative_to(docs_dir).as_posix() for p in docs_dir.rglob("*.png")}
    return sorted(every - shown)


def on_page_markdown(markdown: str, page, config, files) -> str:
    """Append the figures the gallery page does not show yet."""
    if page.file.src_uri != GALLERY:
        return markdown
    extra = missing_figures(markdown, Path(config["docs_dir"]))
    if not extra:
        return markdown
    lines = ["", "## Other figures", ""]
    lines += [f"![{path}]({path})\n\n`{path}`\n" for path in extra]
    return markdown + "\n".join(lines)
