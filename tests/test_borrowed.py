"""Borrowed views alias their arrays exactly, nested tuples included."""

import numpy as np
from numba import njit
from numba.core import types
from numba.extending import intrinsic

from advice.borrowed import borrowed


@njit
def _write_through(a, pair):
    b = borrowed(a)
    (x, (y, k)) = borrowed(pair)
    for i in range(b.shape[0]):
        b[i] = 2.0 * b[i]
    x[1, 2] = 7.0
    y[0] = k
    return b.sum(), x.shape[0], x.strides[0]


def test_borrowed_views_alias_the_originals():
    a = np.arange(5.0)
    x = np.zeros((3, 4))
    y = np.zeros(2, dtype=np.int64)
    total, rows, stride = _write_through(a, (x, (y, 9)))
    np.testing.assert_array_equal(a, 2.0 * np.arange(5.0))
    assert total == 20.0 and rows == 3 and stride == 32
    assert x[1, 2] == 7.0 and x.sum() == 7.0
    assert y[0] == 9


@njit
def _column_view(a):
    v = borrowed(a[:, 1])  # a strided view keeps its strides
    v[:] = -1.0
    return v.strides[0]


def test_borrowed_strided_view_keeps_layout():
    a = np.zeros((4, 3))
    assert _column_view(a) == 24
    np.testing.assert_array_equal(a[:, 1], -np.ones(4))
    assert a[:, [0, 2]].sum() == 0.0


@intrinsic
def _meminfo_address(typingctx, arr):
    """The address of an array's meminfo (its reference count), 0 when it has none."""

    def codegen(context, builder, signature, args):
        a = context.make_array(signature.args[0])(context, builder, args[0])
        return builder.ptrtoint(a.meminfo, context.get_value_type(types.intp))

    return types.intp(arr), codegen


@njit
def _meminfos(a):
    (b,) = borrowed((a,))
    return _meminfo_address(a), _meminfo_address(borrowed(a)), _meminfo_address(b)


def test_borrowed_views_carry_no_reference_count():
    own, lent, in_tuple = _meminfos(np.zeros(3))
    assert own != 0
    assert lent == 0 and in_tuple == 0
