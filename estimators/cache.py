"""Numba's on-disk cache kept in step with the package's sources.

The kernels are compiled with ``cache=True``. Numba checks a cached kernel against the contents
of the one file that defines it, not of the files whose functions it calls and compiles into
itself, nor of the module constants it freezes in: after a change of ``guard.py`` alone (an edit,
or an upgrade that leaves ``srekf.py`` as it was), a kernel of ``srekf.py`` would load its old
machine code. So the package keeps, in the same cache, a kernel that returns the hash of all its
sources as they were when it was compiled (:func:`_compiled_stamp`). At import, :func:`refresh`
compares it with the sources' hash now; when they differ, or the stamp was not in the cache (it
was compiled now: a cache of unknown sources), it drops every cached kernel of the package
through numba's public ``Dispatcher.recompile``, so that each is compiled afresh when next used.
The check costs one cache load per process; it works wherever the cache lives (``__pycache__``
beside the sources or ``NUMBA_CACHE_DIR``). ``abs_env.kernel_cache`` does the same for the plant's
and the environment's kernels through :func:`refresh_kernels`.
"""

from __future__ import annotations

import hashlib
import importlib
import pkgutil
import random
from pathlib import Path
from typing import Callable, Iterable, Iterator

from numba import njit

_PACKAGE_DIR = Path(__file__).parent


def sources_hash(*packages: Path) -> int:
    """62 bits of the SHA-256 of the names and contents of the ``*.py`` files directly in each of ``packages``."""
    digest = hashlib.sha256()
    for package in packages:
        for path in sorted(package.glob("*.py")):
            digest.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    return int.from_bytes(digest.digest()[:8], "little") >> 2


#: The hash of this package's sources, and a token of this process.
SOURCES = sources_hash(_PACKAGE_DIR)
_TOKEN = random.getrandbits(62)


@njit(cache=True)
def _compiled_stamp():
    """:data:`SOURCES` and the token of the process that compiled this kernel (frozen in then)."""
    return SOURCES, _TOKEN


def kernels(modules: Iterable[str] | None = None) -> Iterator:
    """Every numba dispatcher defined in the named modules (importing them); by default in the
    modules of this package."""
    if modules is None:
        modules = [f"{__package__}.{info.name}" for info in pkgutil.iter_modules([str(_PACKAGE_DIR)])]
    for name in modules:
        module = importlib.import_module(name)
        for obj in vars(module).values():
            py_func = getattr(obj, "py_func", None)
            if py_func is not None and py_func.__module__ == module.__name__ and hasattr(obj, "recompile"):
                yield obj


def refresh_kernels(stamp: Callable, sources: int, token: int, modules: Iterable[str] | None) -> bool:
    """Drop the cached kernels of ``modules`` if ``stamp`` (a cached kernel among them that returns
    ``sources, token`` as they were when it was compiled) says the cache holds them for other
    sources (module docstring); returns whether it did."""
    compiled, compiled_token = stamp()
    if compiled == sources and compiled_token != token:
        return False
    for kernel in kernels(modules):
        if kernel is not stamp or compiled != sources:
            kernel.recompile()
    return True


def refresh() -> bool:
    """:func:`refresh_kernels` for this package. Call before any kernel of the package runs."""
    return refresh_kernels(_compiled_stamp, SOURCES, _TOKEN, None)
