"""Borrowed views for the compiled kernels: an array that shares another's memory but owns
none of it, so that numba counts no references for it.

Numba counts a reference up and down, with an atomic instruction, every time an array enters a
compiled function as an argument or becomes a view (a slice, a reshape). A clearance
evaluation handed arrays over some two hundred times; perf attached to the planner put about
40 % of its samples on those two atomic instructions, and the kernels' plans got about 25 %
faster without them. An array whose ``meminfo`` is null (what ``numba.carray`` makes from a
raw pointer) has nothing to count: numba's ``NRT_incref`` returns at once when it sees the
null, and every view of it is null as well.

:func:`borrow` makes such a view. It is sound only while something else keeps the memory
alive for as long as the view is used. The rule kept here: a function borrows only its own
arguments, which its caller holds for the whole call. A local array is never borrowed:
numba frees a local after its last use in its block, which can come before a view's last use.
"""

from __future__ import annotations

from typing import Any

from urctl.kinematics._jit import HAVE_NUMBA

borrow: Any

if HAVE_NUMBA:  # pragma: no cover
    from numba.core import cgutils
    from numba.extending import intrinsic, overload

    @intrinsic
    def _borrowed(typingctx, arr):  # type: ignore[no-untyped-def]
        def codegen(context, builder, sig, args):  # type: ignore[no-untyped-def]
            src = context.make_array(sig.args[0])(context, builder, args[0])
            out = context.make_array(sig.return_type)(context, builder)
            cgutils.copy_struct(out, src)
            out.meminfo = cgutils.get_null_value(out.meminfo.type)
            out.parent = cgutils.get_null_value(out.parent.type)
            return out._getvalue()

        return arr(arr), codegen

    def borrow(a):  # type: ignore[no-untyped-def]
        """``a`` itself in Python; in compiled code a view of ``a`` that owns nothing."""
        return a

    @overload(borrow, inline="always")
    def _borrow_compiled(a):  # type: ignore[no-untyped-def]
        return lambda a: _borrowed(a)  # type: ignore[call-arg]  # numba supplies typingctx
else:  # pragma: no cover

    def borrow(a):  # type: ignore[no-untyped-def]
        """Without numba an array is just itself."""
        return a
