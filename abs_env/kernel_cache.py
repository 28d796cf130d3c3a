"""numba's on-disk cache of the plant's and the environment's kernels kept in step with their sources.

As ``estimators.cache`` does for the estimators: numba checks a cached kernel against the file
that defines it only, so after a change of ``vehicle/dynamics.py`` alone the integrator's kernels,
which compile the right-hand side into themselves, would load their old machine code. At import
of ``abs_env``, :func:`refresh` compares the stamp cached with the kernels against the hash of the
sources of ``abs_env``, ``abs_env.vehicle`` and ``abs_env.tires`` now, and drops every cached kernel
of those packages when they differ.
"""

from __future__ import annotations

import pkgutil
import random
from pathlib import Path

from numba import njit

from estimators.cache import refresh_kernels, sources_hash

_ROOT = Path(__file__).parent
_PACKAGES = {"abs_env": _ROOT, "abs_env.vehicle": _ROOT / "vehicle", "abs_env.tires": _ROOT / "tires"}

#: The hash of the sources of the three packages, and a token of this process.
SOURCES = sources_hash(*_PACKAGES.values())
_TOKEN = random.getrandbits(62)


@njit(cache=True)
def _compiled_stamp():
    """:data:`SOURCES` and the token of the process that compiled this kernel (frozen in then)."""
    return SOURCES, _TOKEN


def kernel_modules() -> list[str]:
    """The modules of the three packages that define compiled kernels (their source calls ``njit``)."""
    return [f"{package}.{info.name}" for package, folder in _PACKAGES.items()
            for info in pkgutil.iter_modules([str(folder)])
            if not info.ispkg and "njit(" in (folder / f"{info.name}.py").read_text()]


def refresh() -> bool:
    """Drop the cached kernels if the cache holds them for other sources; returns whether it did.
    Runs at import of ``abs_env``, before any of its kernels."""
    return refresh_kernels(_compiled_stamp, SOURCES, _TOKEN, kernel_modules())
