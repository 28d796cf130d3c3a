"""How batched kernels split their vehicles over numba's threads.

A batch below :data:`PARALLEL_MIN_BATCH` runs on the calling thread through a serial kernel
that no parallel kernel is compiled into, so that it never starts numba's threading layer: a
process that simulates one vehicle (``gym.make``) starts no thread pool, and it can be forked
(``AsyncVectorEnv``, SB3's ``SubprocVecEnv``), which GNU OpenMP's pool does not survive.
"""

import numba

#: Batches at least this large are split over threads; smaller ones run serially (opening a
#: parallel region costs tens of µs, more than a few vehicles' work).
PARALLEL_MIN_BATCH = 64


def thread_chunks(n: int) -> int:
    """Number of thread chunks for a batch of n vehicles (1 means run serially)."""
    return 1 if n < PARALLEL_MIN_BATCH else min(n, 4 * numba.get_num_threads())


def run_batch(serial, threaded, n: int, *args) -> None:
    """Run a batch of n vehicles: ``serial(0, n, *args)`` when :func:`thread_chunks` gives 1,
    else ``threaded(chunks, *args)`` (which splits vehicles ``0:n`` into that many chunks)."""
    chunks = thread_chunks(n)
    if chunks == 1:
        serial(0, n, *args)
    else:
        threaded(chunks, *args)
