"""Shared test settings: an isolated code cache, a headless matplotlib and hypothesis
profiles sized for CI."""

import os
import tempfile

import matplotlib
import pytest
from hypothesis import HealthCheck, settings

# The tests never touch the user's cache: unless RHEOFRAME_CACHE_DIR names one (CI and the
# developers point it at a cache of their own), the session compiles into a temporary
# directory, removed at exit.  Set here, at import, so that subprocesses inherit it too.
if not os.environ.get("RHEOFRAME_CACHE_DIR"):
    _SESSION_CACHE = tempfile.TemporaryDirectory(prefix="rheoframe-test-cache-")
    os.environ["RHEOFRAME_CACHE_DIR"] = _SESSION_CACHE.name

matplotlib.use("Agg")

settings.register_profile("default", deadline=None, max_examples=25,
                          suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("default")


def pytest_collection_modifyitems(config, items):
    """Tests marked ``fuzz`` run only when a ``-m`` expression names the marker
    (``pytest -m fuzz``), so the default run and ``-m "not slow"`` both leave them out."""
    if "fuzz" in (config.option.markexpr or ""):
        return
    skip = pytest.mark.skip(reason="the long fuzz run: select it with -m fuzz")
    for item in items:
        if "fuzz" in item.keywords:
            item.add_marker(skip)
