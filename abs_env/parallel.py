"""How batched kernels split their vehicles over numba's threads."""

import numba

#: Batches at least this large are split over threads; smaller ones run serially (opening a
#: parallel region costs tens of µs, more than a few vehicles' work).
PARALLEL_MIN_BATCH = 64


def thread_chunks(n: int) -> int:
    """Number of thread chunks for a batch of n vehicles (1 means run serially)."""
    return 1 if n < PARALLEL_MIN_BATCH else min(n, 4 * numba.get_num_threads())
