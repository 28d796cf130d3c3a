"""What the estimators' compiled helpers share: a compilation option and a view constructor."""

import math

from numba import types
from numba.core import cgutils
from numba.core.imputils import impl_ret_borrowed
from numba.extending import lower_builtin, type_callable
from numba.np.arrayobj import make_array, populate_array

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


def c_view(buf, offset: int, shape: tuple):
    """The C-contiguous view of shape ``shape`` (a tuple of integers) onto the entries of the
    C-contiguous array ``buf`` from flat index ``offset`` on: ``buf.reshape(-1)[offset:offset +
    prod(shape)].reshape(shape)``.

    In compiled code the view is made in place (a few instructions, where ``reshape`` calls a
    library function that takes as long as a dozen small loops), and the range is not checked:
    the caller keeps ``offset + prod(shape) <= buf.size``. Run uncompiled (the flop counts of
    :mod:`estimators.flops`), it is the reshape above, which raises for a range outside ``buf``.
    """
    size = math.prod(shape)
    flat = buf.reshape(-1)
    if offset < 0 or offset + size > flat.shape[0]:
        raise ValueError(f"c_view: entries {offset}..{offset + size} outside an array of {flat.shape[0]}")
    return flat[offset:offset + size].reshape(shape)


@type_callable(c_view)
def _type_c_view(context):
    def typer(buf, offset, shape):
        if (isinstance(buf, types.Array) and buf.layout == "C" and isinstance(offset, types.Integer)
                and isinstance(shape, types.UniTuple) and isinstance(shape.dtype, types.Integer)):  # fmt: skip
            return types.Array(buf.dtype, shape.count, "C")

    return typer


@lower_builtin(c_view, types.Array, types.Integer, types.UniTuple)
def _lower_c_view(context, builder, sig, args):
    buf_type, offset_type, shape_type = sig.args
    buf, offset, shape = args
    src = make_array(buf_type)(context, builder, buf)
    view = make_array(sig.return_type)(context, builder)
    itemsize = context.get_constant(types.intp, context.get_abi_sizeof(context.get_data_type(buf_type.dtype)))
    dims = [context.cast(builder, d, shape_type.dtype, types.intp) for d in cgutils.unpack_tuple(builder, shape)]
    strides, stride = [], itemsize
    for d in reversed(dims):  # C order: the last axis has the item size as its stride
        strides.insert(0, stride)
        stride = builder.mul(stride, d)
    data = builder.gep(src.data, [context.cast(builder, offset, offset_type, types.intp)])
    populate_array(view, data=data, shape=dims, strides=strides, itemsize=itemsize, meminfo=src.meminfo,
                   parent=src.parent)
    return impl_ret_borrowed(context, builder, sig.return_type, view._getvalue())
