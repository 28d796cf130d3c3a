"""Compilation option shared by the estimators' compiled helpers."""

#: For compiled helpers that work on arrays their caller owns and neither allocate an array nor
#: return one: they are compiled without numba's reference counting of arrays (NRT). A counted
#: call increments and decrements the count of every array argument, two atomic operations, and
#: a one-vehicle step calls such helpers many times. Views made inside such a helper are not
#: counted either, which is safe because they do not outlive the call. A helper that allocates
#: an array, or returns one (a counting caller would release it once more), keeps the default.
#: The estimators' step kernels, called from Python, are compiled the same way: their array
#: arguments are then passed without a counted wrapper each (the caller holds them for the
#: call), which halves the cost of the call itself.
NO_REFCOUNT = {"_nrt": False}
