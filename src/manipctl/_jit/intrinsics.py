"""numba intrinsics of the hot path: array views without a reference-counted owner, raw data pointers.

numba updates reference counts with atomic instructions whenever an array is bound or passed on; for the
~10 arrays of a dynamics kernel that is ~100 ns per call, more than half the arithmetic for N = 3. The
views made here carry no owner (NULL meminfo and parent), so those updates are no-ops. The contract of
every one: the caller keeps the owner alive for as long as the view or pointer is used; never return or
store it.
"""

from __future__ import annotations

from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

__all__ = ["borrow", "view", "borrow_tuple", "data_ptr", "keep_alive"]


def _ownerless(context, builder, signature, args):
    """Codegen of :func:`borrow` and :func:`view`: the array struct of ``args[0]`` with no owner (null
    meminfo and parent), so the reference-count updates on it are no-ops."""
    ary = cgutils.create_struct_proxy(signature.args[0])(context, builder, value=args[0])
    ary.meminfo = cgutils.get_null_value(ary.meminfo.type)
    ary.parent = cgutils.get_null_value(ary.parent.type)
    return ary._getvalue()


@intrinsic
def borrow(typingctx, arr):
    """A view of ``arr`` without a reference-counted owner (NULL meminfo).

    Numba updates reference counts with atomic instructions whenever an array is bound or passed
    on; for the ~10 arrays of a dynamics kernel that is ~100 ns per call, more than half the
    arithmetic for N = 3. A borrowed view makes those updates no-ops. It must not outlive the
    call that received ``arr`` (the caller keeps the owner alive), so it is never returned or
    stored.
    """
    if not isinstance(arr, types.Array):
        return None
    return arr(arr), _ownerless


@intrinsic
def view(typingctx, arr):
    """:func:`borrow` typed as a *writable* array whatever the flag of ``arr`` (the same data model: only
    numba's type differs). The recursive kernels take their arguments through it, so that read-only and
    writable callers share one compiled specialisation; the kernels never write to their inputs."""
    if not isinstance(arr, types.Array):
        return None
    return arr.copy(readonly=False)(arr), _ownerless


def _ownerless_members(context, builder, ttype, val):
    """``val`` (a tuple of type ``ttype``) with every array member, in nested tuples too, made ownerless."""
    for k, ty in enumerate(ttype):
        if isinstance(ty, types.Array):
            item = builder.extract_value(val, k)
            ary = cgutils.create_struct_proxy(ty)(context, builder, value=item)
            ary.meminfo = cgutils.get_null_value(ary.meminfo.type)
            ary.parent = cgutils.get_null_value(ary.parent.type)
            val = builder.insert_value(val, ary._getvalue(), k)
        elif isinstance(ty, types.BaseTuple) and len(ty) > 0:
            item = _ownerless_members(context, builder, ty, builder.extract_value(val, k))
            val = builder.insert_value(val, item, k)
    return val


@intrinsic
def borrow_tuple(typingctx, tup):
    """:func:`borrow` applied to every array member of a (heterogeneous, possibly named) tuple and of the
    tuples nested in it; other members pass."""
    if not isinstance(tup, types.BaseTuple):
        return None
    sig = tup(tup)

    def codegen(context, builder, signature, args):
        return _ownerless_members(context, builder, signature.args[0], args[0])

    return sig, codegen


@intrinsic
def data_ptr(typingctx, arr):
    """The data pointer of an array as ``CPointer(dtype)`` (no reference counting; for C callbacks).

    Valid while the array's owner is alive and the array is not reallocated.
    """
    if not isinstance(arr, types.Array):
        return None
    sig = types.CPointer(arr.dtype)(arr)

    def codegen(context, builder, signature, args):
        ary = cgutils.create_struct_proxy(signature.args[0])(context, builder, value=args[0])
        return ary.data

    return sig, codegen


@intrinsic
def keep_alive(typingctx, value):
    """Nothing at run time: a use of ``value`` (any value, a tuple of owners say) where it is called, so that
    numba, which releases a variable's references after its last use, keeps the arrays it owns alive up to
    this point. Needed where borrowed views of them are used after their owners' last use in the source
    (code inlined at numba-IR level after a :func:`borrow_tuple`)."""
    sig = types.none(value)

    def codegen(context, builder, signature, args):
        return context.get_dummy_value()

    return sig, codegen
