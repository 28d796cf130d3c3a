"""The compiled view constructor of estimators.jit against numpy's reshape."""

import gc

import numpy as np
import pytest
from numba import njit

from estimators.jit import NO_REFCOUNT, c_view


@njit(**NO_REFCOUNT)
def _fill_views(buf, offset, rows, cols):
    """Write each entry's flat index through a 2-D and a 3-D view (a caller without reference counting)."""
    a = c_view(buf, offset, (rows, cols))
    for i in range(rows):
        for j in range(cols):
            a[i, j] = i * cols + j
    b = c_view(buf, offset, (rows, 1, cols))
    return b[rows - 1, 0, cols - 1]


@njit
def _view(buf, offset, shape):
    """A view returned to Python (a counting caller: the view keeps ``buf`` alive)."""
    return c_view(buf, offset, shape)


@pytest.mark.parametrize("dtype", [np.float64, np.float32, np.uint32])
def test_compiled_view_is_the_reshape(dtype):
    buf = np.zeros(40, dtype)
    last = _fill_views(buf, 7, 3, 5)
    assert last == 14
    np.testing.assert_array_equal(buf[7:22], np.arange(15))
    assert buf[:7].sum() == 0 and buf[22:].sum() == 0
    src = np.arange(24, dtype=dtype).reshape(2, 12)
    view = _view(src, 4, (2, 2, 3))
    np.testing.assert_array_equal(view, src.reshape(-1)[4:16].reshape(2, 2, 3))
    assert view.flags.c_contiguous and view.dtype == dtype
    view[0, 0, 0] = 99
    assert src[0, 4] == 99  # a view, not a copy
    np.testing.assert_array_equal(_view(src, 0, (24,)), src.reshape(-1))
    kept = _view(np.arange(1000, dtype=dtype), 990, (10,))
    gc.collect()
    _ = np.ones(1000, dtype)  # would likely reuse the memory of a released array
    np.testing.assert_array_equal(kept, np.arange(990, 1000))  # the view keeps its array alive


def test_uncompiled_view_checks_its_range():
    buf = np.arange(10.0)
    np.testing.assert_array_equal(c_view(buf, 4, (2, 3)), buf[4:10].reshape(2, 3))
    with pytest.raises(ValueError, match="outside an array of 10"):
        c_view(buf, 5, (2, 3))
