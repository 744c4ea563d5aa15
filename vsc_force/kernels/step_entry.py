"""The controller step's one compiled call: Pinocchio's buffers by address, checks, the law.

:func:`vsc_step_at` takes (t, q, v, f) and one int64 array ``views``: the addresses and
shapes of the Pinocchio buffers the step reads and of the controller's packed arrays
``ipar``, ``fpar`` and work matrix ``W`` (:data:`VIEWS`). It checks the sample (lengths,
a finite t, not before the last accepted sample) and runs
:func:`~vsc_force.kernels.step_kernels.vsc_step` on arrays it forms over those addresses.
Five arguments instead of fourteen (one of them a tuple of four matrices) cut numba's
dispatch, which types and unboxes every argument on every call, to a third.

The addresses are those of buffers the caller keeps alive and never reallocates
(:class:`vsc_force.control.compiled.FastStep` owns them all and refuses to be copied).

This module imports numba: it is imported only by :mod:`vsc_force.control.compiled`, when
a controller is given its compiled step.
"""

from __future__ import annotations

import numpy as np
from numba import carray, farray, types
from numba.core import cgutils
from numba.extending import intrinsic

from . import step_kernels as kern
from .jit import LazyKernels
from .layout import INPUT_MAX

kernel = LazyKernels(globals())

VIEWS = ("M", "C", "g", "J", "dJ", "translation", "rotation0", "rotation1", "rotation2",
         "rotation3", "ipar", "fpar", "W")
"""The buffers ``views`` addresses, three int64 each (address, rows, columns), in order."""
V_M, V_C, V_G, V_J, V_DJ, V_TRANS, V_ROT = range(7)
V_IPAR, V_FPAR, V_W = 10, 11, 12
VIEW_STRIDE = 3

STATUS_BAD_SHAPE, STATUS_BACKWARDS = 5, 6
"""Refusals before anything changed (beside ``step_kernels.STATUS_*``): a q, v or f of
the wrong length; a t before the last accepted sample."""


@intrinsic
def _pointer(typingctx, address):
    """The int64 ``address`` as a ``void*`` (for ``carray``/``farray``)."""
    if not isinstance(address, types.Integer):
        return None

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], cgutils.voidptr_t)

    return types.voidptr(address), codegen


@kernel(inline="always")
def _matrix(views, k):
    """The Fortran-ordered float64 matrix of entry ``k`` of ``views``."""
    o = VIEW_STRIDE * k
    return farray(_pointer(views[o]), (views[o + 1], views[o + 2]), np.float64)


@kernel(inline="always")
def _vector(views, k):
    """The float64 vector of entry ``k`` of ``views``."""
    o = VIEW_STRIDE * k
    return carray(_pointer(views[o]), (views[o + 1],), np.float64)


@kernel(inline="always")
def _ivector(views, k):
    """The int64 vector of entry ``k`` of ``views``."""
    o = VIEW_STRIDE * k
    return carray(_pointer(views[o]), (views[o + 1],), np.int64)


@kernel(inline="always")
def _work(views, k):
    """The C-ordered float64 matrix of entry ``k`` of ``views``."""
    o = VIEW_STRIDE * k
    return carray(_pointer(views[o]), (views[o + 1], views[o + 2]), np.float64)


@kernel
def vsc_step_at(t, q, v, f, views):
    """One controller sample on the Pinocchio buffers at ``views``; τ in row R_TAU of W.

    Args:
        t: Sample time [s].
        q: Configuration (nq).
        v: Velocity (nv).
        f: Force reading (m) [N].
        views: Addresses and shapes of ``data.M``, ``data.C``, ``data.g``, ``data.J``,
            ``data.dJ``, the contact joint's translation and four rotations, filled by
            ``crba``, ``computeGeneralizedGravity`` and ``computeCoriolisMatrix`` before
            the call, then of the integer parameters ``ipar`` (``step_kernels.STEP``),
            the float parameters ``fpar`` and the work matrix ``W`` (:data:`VIEWS`).

    Returns:
        A status: 0, :data:`STATUS_BAD_SHAPE`, :data:`STATUS_BACKWARDS`,
        ``STATUS_BAD_INPUT`` (a non-finite or too large t, q, v or f) or a surface's
        failure code; only 0 and a surface's code come after a change of W.
    """
    ipar, fpar, W = _ivector(views, V_IPAR), _vector(views, V_FPAR), _work(views, V_W)
    if (q.shape[0] != ipar[kern.H_NQ] or v.shape[0] != ipar[kern.H_NV]
            or f.shape[0] != ipar[kern.H_M]):
        return STATUS_BAD_SHAPE
    if not abs(t) <= INPUT_MAX:
        return kern.STATUS_BAD_INPUT
    sc = W[ipar[kern.R_SC]]
    if sc[kern.SC_HAS_LAST] != 0.0 and t < sc[kern.SC_LAST_T]:
        return STATUS_BACKWARDS
    rots = (_matrix(views, V_ROT), _matrix(views, V_ROT + 1), _matrix(views, V_ROT + 2),
            _matrix(views, V_ROT + 3))
    return kern.vsc_step(t, q, v, f, _matrix(views, V_M), _matrix(views, V_C),
                         _vector(views, V_G), _matrix(views, V_J), _matrix(views, V_DJ),
                         rots, _vector(views, V_TRANS), ipar, fpar, W)


def view_table(arrays) -> np.ndarray:
    """``views`` for the arrays of :data:`VIEWS` (held alive by the caller).

    Raises:
        ValueError: Not one array per entry of :data:`VIEWS`, or ``W`` not C-ordered.
    """
    arrays = tuple(arrays)
    if len(arrays) != len(VIEWS) or not arrays[V_W].flags.c_contiguous:
        raise ValueError(f"view_table needs the {len(VIEWS)} arrays {VIEWS}, W C-ordered")
    table = np.zeros(VIEW_STRIDE * len(VIEWS), dtype=np.int64)
    for k, x in enumerate(arrays):
        shape = (*x.shape, 1)[:2]
        table[VIEW_STRIDE * k:VIEW_STRIDE * (k + 1)] = (x.ctypes.data, *shape)
    return table


def ensure_compiled() -> None:
    """Compile (or load from the cache) :func:`vsc_step_at` for its one signature."""
    if kernel.compiled:
        return
    kern.ensure_compiled()
    f1 = types.Array(types.float64, 1, "C")
    i1 = types.Array(types.int64, 1, "C")
    kernel.compile({"vsc_step_at": types.int64(types.float64, f1, f1, f1, i1)})
