"""The closed loop's bookkeeping of one sample in one call each: reading and recording.

:func:`~vsc_force.scenarios.simulation.simulate` calls, per sample,

- :func:`reading` (compiled only, :class:`Reading`): the contact point p from the loop's
  kinematics, the estimated gradients D̂(p) (Eq. 3, the primitives the compiled step
  uses), the selection T (the normalised rows of D̂, or fixed directions) and, with an
  ideal sensor, the reading f = T F;
- :func:`record`: every per-sample quantity into one row of a float matrix (columns laid
  out by :class:`RecordLayout`), the compiled controller's log gathered from its work
  matrix, and the per-sample sanity test of the state, the force and Φ (the exact test and
  its message stay in ``simulation._sanity``).

:func:`within` is the joint-limit watcher's common-case test. :func:`record` and
:func:`within` are written with numpy slices, so that they also run, without numba, as
plain Python.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from . import primitives as prim
from .jit import LazyKernels
from .layout import SURF_STRIDE, record_of, surface_block

kernel = LazyKernels(globals())

INSANE = 1
"""Bit of :func:`record`'s result: the sample failed the cheap sanity test."""

# Columns of ``cols`` (start of each block in a row).
(K_Q, K_V, K_TAU, K_F, K_P, K_FW, K_PHI, K_LAM, K_ACT, K_DT, K_LOG, K_END) = range(12)
# Entries of ``lim``: squared limits, then the start point p0.
L_TRAVEL2, L_SPEED2, L_FORCE2, L_P0 = 0, 1, 2, 3


class RecordLayout:
    """Named column blocks of the record matrix.

    Args:
        blocks: (name, width) in order; the first eleven are those of :func:`record`.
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
def record(k, q, v, tau, f, p, F, phi, lam, active, dt, W, widx, R, cols, lim):
    """Write sample k's row of R and test it; returns 0 or :data:`INSANE`.

    ``dt``: D̂ and T (row-major, m x 3 each) concatenated. ``widx``: flat indices into
    the work matrix W of the controller's log (empty: the caller writes the log itself).
    The test is that of ``simulation._sanity``'s cheap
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
    row[cols[K_ACT]:cols[K_DT]] = active
    row[cols[K_DT]:cols[K_LOG]] = dt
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


# ---------------------------------------------------------------- the reading
# Header of the reading's work vector: sizes and flags, then segment offsets.
G_M, G_KIND, G_IDEAL, G_PF, G_P, G_D, G_T, G_F, G_CODES, G_RECS, G_HV, G_HEADER = range(12)


class Reading:
    """The reading's work vector of one run, and views of its outputs.

    Args:
        surfaces: The estimated surfaces (each with a ``kernel_record``).
        selection: The force selection (``kind`` "normal" or "direction").
        frame_offset: The contact frame's position in its joint frame (3) [m].
        ideal: Whether the sensor is ideal (then :func:`reading` forms f = T F).

    Attributes:
        p, D, T, f: Views of the outputs: p (3) [m], D̂ (m x 3), T (m x 3), f (m) [N].

    Raises:
        ValueError: A surface without a compiled form (the caller keeps the numpy path).
    """

    def __init__(self, surfaces, selection, frame_offset, ideal: bool):
        records = [record_of(s) for s in surfaces]
        if any(r is None for r in records):
            raise ValueError("a surface has no compiled form")
        m = len(records)
        block = surface_block(records)
        at, header = G_HEADER, {}
        for name, size in (("pf", 3), ("p", 3), ("D", 3 * m), ("T", 3 * m), ("f", m),
                           ("codes", m), ("hv", 6), ("recs", block.size)):
            header[name] = at
            at += size
        w = np.zeros(at)
        w[G_M], w[G_KIND], w[G_IDEAL] = m, selection.kind == "direction", ideal
        for key, name in ((G_PF, "pf"), (G_P, "p"), (G_D, "D"), (G_T, "T"), (G_F, "f"),
                          (G_CODES, "codes"), (G_RECS, "recs"), (G_HV, "hv")):
            w[key] = header[name]
        w[header["pf"]:header["pf"] + 3] = frame_offset
        for i, r in enumerate(records):
            w[header["codes"] + i] = r.code
        w[header["recs"]:header["recs"] + block.size] = block
        if selection.kind == "direction":
            w[header["T"]:header["T"] + 3 * m] = np.asarray(selection.directions).ravel()
        self.work = w
        view = {name: w[o:] for name, o in header.items()}
        self.p = view["p"][:3]
        self.D = view["D"][:3 * m].reshape(m, 3)
        self.T = view["T"][:3 * m].reshape(m, 3)
        self.f = view["f"][:m]
        self.DT = view["D"][:6 * m]  # D̂ then T, as record() takes them


@kernel
def reading(R, t, F, w):
    """The contact point p = R p_f + t, D̂(p), T and (ideal sensor) f = T F, into w.

    ``R``, ``t``: the contact joint's world rotation and translation. Returns 0, or the
    primitives' failure code (a point where an estimated surface is not differentiable).
    """
    m = int(w[G_M])
    pf, p = w[int(w[G_PF]):int(w[G_PF]) + 3], w[int(w[G_P]):int(w[G_P]) + 3]
    for r in range(3):
        p[r] = (R[r, 0] * pf[0] + R[r, 1] * pf[1] + R[r, 2] * pf[2]) + t[r]
    o_d, o_t, o_f = int(w[G_D]), int(w[G_T]), int(w[G_F])
    o_c, o_r, o_h = int(w[G_CODES]), int(w[G_RECS]), int(w[G_HV])
    pdot, hv = w[o_h:o_h + 3], w[o_h + 3:o_h + 6]
    for i in range(m):
        grad = w[o_d + 3 * i:o_d + 3 * i + 3]
        status, _, _ = prim.surface_terms(int(w[o_c + i]), w[o_r + SURF_STRIDE * i:],
                                          p, pdot, grad, hv)
        if status:
            return status
        if w[G_KIND] == 0.0:  # the normalised estimated gradient (ForceSelection.matrix)
            norm = np.sqrt(grad[0] * grad[0] + grad[1] * grad[1] + grad[2] * grad[2])
            for j in range(3):
                w[o_t + 3 * i + j] = grad[j] / norm
    if w[G_IDEAL] != 0.0:
        for i in range(m):
            w[o_f + i] = (w[o_t + 3 * i] * F[0] + w[o_t + 3 * i + 1] * F[1]
                          + w[o_t + 3 * i + 2] * F[2])
    return 0


_F1 = "float64[::1]"
_SIGNATURES = {
    "record": f"int64(int64, {_F1}, {_F1}, {_F1}, {_F1}, {_F1}, {_F1}, {_F1}, {_F1}, "
              f"int64[::1], {_F1}, float64[:, ::1], int64[::1], float64[:, ::1], "
              f"int64[::1], {_F1})",
    "within": f"boolean({_F1}, int64[::1], {_F1}, {_F1})",
    "reading": f"int64(float64[::1, :], {_F1}, {_F1}, {_F1})",
}


def ensure_compiled() -> bool:
    """Compile (or load from the cache) the kernels once; False when numba may not be used."""
    from .jit import jit_available

    if kernel.compiled:
        return True
    if not jit_available()[0]:
        return False
    try:
        prim.ensure_compiled()
        kernel.compile(_SIGNATURES)
    except Exception:  # numba could not compile: the plain Python functions remain
        return False
    return True
