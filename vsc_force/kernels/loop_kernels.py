"""The closed loop's bookkeeping of one sample in one call: recording and checks.

:func:`~vsc_force.scenarios.simulation.simulate` keeps every per-sample quantity in one
row of a float matrix (columns laid out by :class:`RecordLayout`) and calls
:func:`record` once per sample: it writes the row, gathers the compiled controller's log
from its work matrix, and runs the per-sample sanity test of the state, the force and Φ
(the exact test and its message stay in ``simulation._sanity``). :func:`within` is the
joint-limit watcher's common-case test. Written with numpy slices, so that the same code
runs compiled (numba) or, without numba, as plain Python.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .jit import LazyKernels

kernel = LazyKernels(globals())

INSANE = 1
"""Bit of :func:`record`'s result: the sample failed the cheap sanity test."""

# Columns of ``cols`` (start of each block in a row).
(K_Q, K_V, K_TAU, K_F, K_P, K_FW, K_PHI, K_LAM, K_ACT, K_LOG, K_END) = range(11)
# Entries of ``lim``: squared limits, then the start point p0.
L_TRAVEL2, L_SPEED2, L_FORCE2, L_P0 = 0, 1, 2, 3


class RecordLayout:
    """Named column blocks of the record matrix.

    Args:
        blocks: (name, width) in order; the first ten are those of :func:`record`.
    """

    def __init__(self, blocks: Sequence[tuple[str, int]]):
        self.slices: dict[str, slice] = {}
        at = 0
        for name, width in blocks:
            self.slices[name] = slice(at, at + width)
            at += width
        self.width = at
        starts = [s.start for s in self.slices.values()][:K_END]
        self.cols = np.array([*starts, at], dtype=np.int64)

    def arrays(self, R: np.ndarray, n: int) -> dict[str, np.ndarray]:
        """Each block of the first n rows as its own contiguous array."""
        return {name: np.ascontiguousarray(R[:n, s]) for name, s in self.slices.items()}


@kernel
def record(k, q, v, tau, f, p, F, phi, lam, active, W, widx, R, cols, lim):
    """Write sample k's row of R and test it; returns 0 or :data:`INSANE`.

    ``widx``: flat indices into the work matrix W of the controller's log (empty: the
    caller writes the log itself). The test is that of ``simulation._sanity``'s cheap
    bound: ‖p - p0‖², ‖v‖², ‖F‖² and ‖Φ‖² within the squared limits (NaN fails).
    """
    row = R[k]
    row[cols[K_Q]:cols[K_V]] = q
    row[cols[K_V]:cols[K_TAU]] = v
    row[cols[K_TAU]:cols[K_F]] = tau
    row[cols[K_F]:cols[K_P]] = f
    row[cols[K_P]:cols[K_FW]] = p
    row[cols[K_FW]:cols[K_PHI]] = F
    row[cols[K_PHI]:cols[K_LAM]] = phi
    row[cols[K_LAM]:cols[K_ACT]] = lam
    row[cols[K_ACT]:cols[K_LOG]] = active
    if widx.size:
        row[cols[K_LOG]:cols[K_LOG] + widx.size] = W.ravel()[widx]
    d = p - lim[L_P0:L_P0 + 3]
    if ((d * d).sum() <= lim[L_TRAVEL2] and (v * v).sum() <= lim[L_SPEED2]
            and (F * F).sum() <= lim[L_FORCE2] and (phi * phi).sum() <= lim[L_TRAVEL2]):
        return 0
    return INSANE


@kernel
def within(q, iq, lower, upper):
    """Whether lower ≤ q[iq] ≤ upper entry by entry (NaN is outside)."""
    x = q[iq]
    return bool(np.all(x >= lower) and np.all(x <= upper))


_F1 = "float64[::1]"
_SIGNATURES = {
    "record": f"int64(int64, {_F1}, {_F1}, {_F1}, {_F1}, {_F1}, {_F1}, {_F1}, {_F1}, "
              f"int64[::1], float64[:, ::1], int64[::1], float64[:, ::1], int64[::1], {_F1})",
    "within": f"boolean({_F1}, int64[::1], {_F1}, {_F1})",
}


def ensure_compiled() -> bool:
    """Compile (or load from the cache) the kernels once; False when numba may not be used."""
    from .jit import jit_available

    if kernel.compiled:
        return True
    if not jit_available()[0]:
        return False
    try:
        kernel.compile(_SIGNATURES)
    except Exception:  # numba could not compile: the plain Python functions remain
        return False
    return True
