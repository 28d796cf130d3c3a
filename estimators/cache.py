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
beside the sources or ``NUMBA_CACHE_DIR``).
"""

from __future__ import annotations

import hashlib
import importlib
import pkgutil
import random
from pathlib import Path
from typing import Iterator

from numba import njit

_PACKAGE_DIR = Path(__file__).parent


def sources_hash(package: Path) -> int:
    """62 bits of the SHA-256 of the names and contents of the ``*.py`` files directly in ``package``."""
    digest = hashlib.sha256()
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


def kernels() -> Iterator:
    """Every numba dispatcher defined in the modules of this package (importing them)."""
    for info in pkgutil.iter_modules([str(_PACKAGE_DIR)]):
        module = importlib.import_module(f"{__package__}.{info.name}")
        for obj in vars(module).values():
            py_func = getattr(obj, "py_func", None)
            if py_func is not None and py_func.__module__ == module.__name__ and hasattr(obj, "recompile"):
                yield obj


def refresh() -> bool:
    """Drop the package's cached kernels if the cache holds them for other sources (module
    docstring); returns whether it did. Call before any kernel of the package runs."""
    compiled, token = _compiled_stamp()
    if compiled == SOURCES and token != _TOKEN:
        return False
    for kernel in kernels():
        if kernel is not _compiled_stamp or compiled != SOURCES:
            kernel.recompile()
    return True
