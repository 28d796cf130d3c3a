"""numba's on-disk cache of the plant and environment kernels follows their sources (abs_env.kernel_cache)."""

from pathlib import Path

import abs_env
from abs_env import kernel_cache
from estimators.cache import kernels, sources_hash


def test_the_stamp_is_that_of_the_sources_and_every_kernel_module_is_found():
    root = Path(abs_env.__file__).parent
    assert sources_hash(root, root / "vehicle", root / "tires") == kernel_cache.SOURCES
    assert kernel_cache._compiled_stamp()[0] == kernel_cache.SOURCES  # the import refreshed a stale cache
    modules = kernel_cache.kernel_modules()
    assert {"abs_env.vehicle.dynamics", "abs_env.vehicle.integrator", "abs_env.tires.kernels",
            "abs_env.core_kernels", "abs_env.sensors"} <= set(modules)
    names = {k.py_func.__name__ for k in kernels(modules)}
    assert {"rhs", "_advance_range", "tire_force", "reward_v1", "_compiled_stamp"} <= names
