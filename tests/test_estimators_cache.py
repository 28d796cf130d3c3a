"""numba's on-disk cache follows a change of any source of the package (estimators.cache)."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import estimators
from estimators import cache

CALLER = "from numba import njit\nfrom .b import g\n\n\n@njit(cache=True)\ndef f():\n    return g()\n"
CALLEE = "from numba import njit\n\n\n@njit(cache=True)\ndef g():\n    return {}\n"
INIT = "from .cache import refresh\n\nprint(refresh())\n"


def test_the_stamp_is_that_of_the_sources_and_every_kernel_is_found():
    assert cache.sources_hash(Path(estimators.__file__).parent) == cache.SOURCES
    assert cache._compiled_stamp()[0] == cache.SOURCES  # the import refreshed a cache of other sources
    names = {k.py_func.__name__ for k in cache.kernels()}
    assert {"_run_range", "_run_lanes", "structured", "gate", "step_kernel", "_compiled_stamp"} <= names


def test_a_cached_kernel_follows_a_change_of_the_module_it_calls(tmp_path):
    """The callee's file changes, the caller's does not: the caller's cached kernel is recompiled
    (numba alone would load it from its cache: it checks the caller's file only)."""
    pkg = tmp_path / "pk"
    pkg.mkdir()
    shutil.copy(cache.__file__, pkg / "cache.py")
    (pkg / "__init__.py").write_text(INIT)
    (pkg / "a.py").write_text(CALLER)
    (pkg / "b.py").write_text(CALLEE.format(1))
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}  # the cache beside the sources

    def run() -> list[str]:
        out = subprocess.run([sys.executable, "-c", "import pk.a; print(pk.a.f())"], cwd=tmp_path, env=env,
                             capture_output=True, text=True, check=True)  # fmt: skip
        return out.stdout.split()

    assert run() == ["True", "1"]  # no cache yet
    assert any(p.suffix == ".nbi" for p in (pkg / "__pycache__").iterdir())
    assert run() == ["False", "1"]  # loaded from the cache
    (pkg / "b.py").write_text(CALLEE.format(2))
    assert run() == ["True", "2"]
    assert run() == ["False", "2"]
