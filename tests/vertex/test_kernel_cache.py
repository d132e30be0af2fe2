"""The vertex kernels' numba cache is dropped when any source of the package changes
(numba itself checks a kernel only against its own file, not its callees')."""

from pathlib import Path

import pytest

from rheoframe.models.vertex import _jit


def _files(folder: Path) -> set[str]:
    return {p.name for p in folder.iterdir()}


def test_cache_is_cleared_when_any_source_changes(tmp_path):
    src, cache = tmp_path / "src", tmp_path / "cache"
    src.mkdir()
    cache.mkdir()
    (src / "caller.py").write_text("def f(): return g()\n")
    (src / "callee.py").write_text("def g(): return 1\n")
    entries = {"caller.f-1.py311.nbi", "caller.f-1.py311.1.nbc"}
    for name in entries | {"notes.txt"}:
        (cache / name).write_text("x")

    assert _jit.clear_stale(src, cache)                  # no record yet: cleared
    assert _files(cache) == {"notes.txt", _jit.STAMP}
    for name in entries:                                 # compiled from these sources
        (cache / name).write_text("x")
    assert not _jit.clear_stale(src, cache)              # unchanged sources: kept
    assert entries <= _files(cache)

    (src / "callee.py").write_text("def g(): return 2\n")    # only the callee's file
    assert _jit.clear_stale(src, cache)
    assert _files(cache) == {"notes.txt", _jit.STAMP}
    assert (cache / _jit.STAMP).read_text() == _jit.sources_digest(src)


def test_import_records_the_digest_of_the_package_sources():
    """Importing the package checked numba's cache directory of the kernels against the
    present sources (serial mode; parallel kernels are not cached)."""
    if _jit.PARALLEL:
        pytest.skip("RHEOFRAME_VERTEX_PARALLEL=1: the kernels are not cached")
    cache = _jit._cache_directory()
    package = Path(_jit.__file__).parent
    assert (cache / _jit.STAMP).read_text() == _jit.sources_digest(package)


def test_an_unwritable_cache_is_left_alone(tmp_path):
    src = tmp_path / "src"
    src.mkdir()
    (src / "a.py").write_text("x = 1\n")
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    assert _jit.clear_stale(src, blocker / "cache")      # cannot be created: no error
