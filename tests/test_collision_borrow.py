"""The kernels' borrowed views (:mod:`urctl.collision._borrow`): they share the owner's memory,
and own none of it, so that numba counts no references for them."""

from __future__ import annotations

import numpy as np
import pytest

from urctl.collision._borrow import borrow
from urctl.kinematics._jit import HAVE_NUMBA

pytestmark = pytest.mark.skipif(not HAVE_NUMBA, reason="borrowing exists only in compiled code")


def test_in_python_a_borrowed_array_is_the_array_itself() -> None:
    a = np.arange(4.0)
    assert borrow(a) is a


if HAVE_NUMBA:
    import numba
    from numba.core import cgutils
    from numba.extending import intrinsic

    @intrinsic
    def _owns(typingctx, arr):  # type: ignore[no-untyped-def]
        """Whether an array in compiled code carries a meminfo (numba's reference count)."""

        def codegen(context, builder, sig, args):  # type: ignore[no-untyped-def]
            ary = context.make_array(sig.args[0])(context, builder, args[0])
            null = cgutils.get_null_value(ary.meminfo.type)
            return builder.icmp_unsigned("!=", ary.meminfo, null)

        return numba.types.boolean(arr), codegen

    @numba.njit
    def _probe(a):  # type: ignore[no-untyped-def]
        b = borrow(a)
        v = b[1:].reshape((3, 1))
        v[0, 0] = 7.0  # writes reach the owner's memory
        return _owns(a), _owns(b), _owns(v), b.shape[0], v.sum()


def test_a_borrowed_view_and_its_views_own_nothing_and_share_the_memory() -> None:
    a = np.arange(4.0)
    owns_a, owns_b, owns_v, n, total = _probe(a)
    assert owns_a  # the argument itself is counted
    assert not owns_b  # the borrowed view is not: numba's NRT_incref skips a null meminfo
    assert not owns_v  # nor any view made from it
    assert n == 4
    assert a[1] == 7.0
    assert total == 7.0 + 2.0 + 3.0
