"""Compilation option shared by the estimators' compiled helpers."""

#: For compiled helpers that work on arrays their caller owns and neither allocate an array nor
#: return one: they are compiled without numba's reference counting of arrays (NRT). A counted
#: call increments and decrements the count of every array argument, two atomic operations, and
#: a one-vehicle step makes about 150 such calls. Arrays made inside a helper compiled this way
#: would not be counted, so any helper that allocates or returns an array keeps the default.
NO_REFCOUNT = {"_nrt": False}
