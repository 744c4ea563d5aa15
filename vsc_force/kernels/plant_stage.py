"""The plant's compiled inner loop: everything of an RK4 stage after Pinocchio's ABA.

Per stage ``pin.aba(..., Convention.WORLD)`` (and ``pin.computeMinverse`` while a
constraint is active) on the plant's own ``pin.Data``, then :func:`stage`, which reads
those buffers in place: contact terms and constraint solve (``plant_solve``), divergence
check and lift-off loop, RK4 bookkeeping (:func:`rk4_step`), τ - f̄(t) and
⊕ = ``pin.integrate``. The numpy plant's mathematics (tests: to 1e-12); touch-downs,
events and messages are reported by a code and left to the plant engine.
"""

from __future__ import annotations

import time

import numpy as np
import pinocchio as pin

from ..model.disturbances import Disturbance
from . import layout, rk4
from . import plant_solve as ps
from .jit import LazyKernels
from .layout import DIST_NONE, DIST_PYTHON, SURFACE_FAILURES
from .plant_layout import (
    AT_CENTRE,
    BAD_Q,
    BAD_TAU,
    BAD_V,
    DIVERGED,
    F_FP,
    F_H,
    F_INFOF,
    F_KD,
    F_KP,
    F_LAM,
    F_MAXRES,
    F_MU,
    F_SGN,
    F_T0,
    F_TH,
    F_TK,
    F_VREG,
    FREE,
    I_DIST,
    I_INFO,
    I_M,
    I_NACT,
    I_NEV,
    I_NJ,
    I_NQ,
    I_NSUB,
    I_NSUP,
    I_NV,
    I_RANK_OK,
    I_STAGE,
    I_SUB,
    I_UNI,
    LIFTED,
    NON_FINITE,
    O_ACT,
    O_AS,
    O_D,
    O_DA,
    O_DACT,
    O_DF,
    O_DIST,
    O_DLAM,
    O_DPHID,
    O_DPHIDD,
    O_DRES,
    O_EV,
    O_EVF,
    O_IDX,
    O_J,
    O_PHI,
    O_Q,
    O_QB,
    O_QN,
    O_SURF,
    O_TAU,
    O_TB,
    O_V,
    O_VB,
    O_VN,
    O_W,
    ON_AXIS,
    PLANT,
    SINGULAR,
    SO2,
    TOUCH,
    VECTOR,
)

kernel = LazyKernels(globals())

_JOINT_KINDS = {
    **{f"JointModel{k}{a}": VECTOR for k in ("R", "P") for a in "XYZ"},
    "JointModelRevoluteUnaligned": VECTOR,
    "JointModelPrismaticUnaligned": VECTOR,
    **{f"JointModelRUB{a}": SO2 for a in "XYZ"},
    "JointModelRevoluteUnboundedUnaligned": SO2,
}




@kernel
def begin(ptrs, q_in, v_in, tau_in, t, h, substeps, mu, v_reg, max_residual):
    """Start a sample at (q, v) with τ held: copy them in, write the first stage's inputs.

    Returns:
        0 or FREE, or BAD_Q, BAD_V, BAD_TAU for a wrong length or a non-finite entry.
    """
    fw, iw = ps.work(ptrs)
    nv, nq = iw[I_NV], iw[I_NQ]
    if q_in.size != nq:
        return BAD_Q
    if v_in.size != nv:
        return BAD_V
    if tau_in.size != nv:
        return BAD_TAU
    q, v = ps.seg(fw, iw, O_Q, nq), ps.seg(fw, iw, O_V, nv)
    tau = ps.seg(fw, iw, O_TAU, nv)
    ps.copy(q_in, q, nq)
    ps.copy(v_in, v, nv)
    ps.copy(tau_in, tau, nv)
    if not ps.finite(q, nq):
        return BAD_Q
    if not ps.finite(v, nv):
        return BAD_V
    if not ps.finite(tau, nv):
        return BAD_TAU
    fw[F_T0], fw[F_H], fw[F_TK] = t, h, t
    fw[F_MU], fw[F_VREG], fw[F_MAXRES] = mu, v_reg, max_residual
    iw[I_NSUB] = substeps
    iw[I_STAGE] = 0
    iw[I_SUB] = 0
    iw[I_NEV] = 0
    ps.copy(q, ps.seg(fw, iw, O_QB, nq), nq)
    ps.copy(v, ps.seg(fw, iw, O_VB, nv), nv)
    rk4.tau_eff(fw, iw, t, ps.seg(fw, iw, O_TB, nv))
    return 0 if iw[I_NACT] > 0 else FREE


@kernel
def stage(ptrs):
    """One RK4 stage after ``pin.aba`` (and ``computeMinverse`` while constrained).

    Takes q̈ of the stage at the inputs QB, VB, TB, does the RK4 bookkeeping and writes
    the next stage's inputs. After the fourth stage the new state is in QN, VN and the
    next substep's first inputs; it is also copied to Q, V unless TOUCH is returned (then
    the compiled engine checks the touch-down and sets Q, V). Returns the FREE/LIFTED/TOUCH bits or
    an error code; on an error Q, V still hold the substep's start state.
    """
    fw, iw = ps.work(ptrs)
    nv, nq, m = iw[I_NV], iw[I_NQ], iw[I_M]
    s = iw[I_STAGE]
    q, v, vb = ps.seg(fw, iw, O_Q, nq), ps.seg(fw, iw, O_V, nv), ps.seg(fw, iw, O_VB, nv)
    a = ps.mat(fw, iw[O_AS], 4, nv)[s]
    fw[F_TK] = fw[F_T0] + iw[I_SUB] * fw[F_H]
    flags = 0
    if iw[I_NACT] > 0:
        code = ps.contact(ptrs, fw, iw, vb)
        if code:
            return code
        if s == 0:
            phi = ps.seg(fw, iw, O_PHI, m)
            act = iw[iw[O_ACT]:iw[O_ACT] + iw[I_NACT]]
            for i in act:
                if not abs(phi[i]) <= fw[F_MAXRES]:
                    iw[I_INFO] = i
                    fw[F_INFOF] = abs(phi[i])
                    return DIVERGED
            if iw[I_UNI]:
                idx = iw[iw[O_IDX]:iw[O_IDX] + m]
                ps.copy(act, idx, iw[I_NACT])
                code, k, nev = ps.release(ptrs, fw, iw, idx, iw[I_NACT], vb, a)
                if code:
                    return code
                iw[I_NEV] = nev
                if nev:
                    ps.copy(idx, act, k)
                    iw[I_NACT] = k
                    flags = LIFTED
            else:
                code = ps.solve(ptrs, fw, iw, iw[I_NACT], act, vb, a)
                if code:
                    return code
        else:
            act = iw[iw[O_ACT]:iw[O_ACT] + iw[I_NACT]]
            code = ps.solve(ptrs, fw, iw, iw[I_NACT], act, vb, a)
            if code:
                return code
    else:
        ps.copy(ps.free_acceleration(ptrs, nv), a, nv)
    done = rk4.rk4_step(fw, iw, s, a)
    if done == NON_FINITE:
        return NON_FINITE
    if done:
        if iw[I_UNI] and iw[I_NACT] < m:
            flags |= TOUCH  # Q, V keep the substep's start; the engine checks touch-down
        else:
            ps.copy(ps.seg(fw, iw, O_QN, nq), q, nq)
            ps.copy(ps.seg(fw, iw, O_VN, nv), v, nv)
    iw[I_STAGE] = (s + 1) % 4
    if iw[I_NACT] == 0:
        flags |= FREE
    return flags


@kernel
def effective(ptrs, tau_in, t):
    """τ - f̄(t) into TB (the effective torque ``pin.aba`` takes) for a torque τ at t.

    For the disturbances the kernel knows (not DIST_PYTHON). Returns 0, or BAD_TAU when
    τ has not nv finite entries (TB unchanged).
    """
    fw, iw = ps.work(ptrs)
    nv = iw[I_NV]
    if tau_in.size != nv or not ps.finite(tau_in, nv):
        return BAD_TAU
    tau = ps.seg(fw, iw, O_TAU, nv)
    ps.copy(tau_in, tau, nv)
    rk4.tau_eff(fw, iw, t, ps.seg(fw, iw, O_TB, nv))
    return 0


@kernel
def reuse(ptrs, tb_before):
    """Stage 0's ``pin.aba`` and ``computeMinverse`` from an evaluation at the same (q, v).

    Call after :func:`begin` instead of those two Pinocchio calls when the data still hold
    their outputs at this (q, v) under the effective torque ``tb_before`` (the closed
    loop's reading, ``Plant.sample``): ABA is affine in τ (:func:`plant_solve.shift_free`).
    Then :func:`stage` as usual. Returns 0, or BAD_TAU when tb_before has not nv entries.
    """
    fw, iw = ps.work(ptrs)
    nv = iw[I_NV]
    if tb_before.size != nv:
        return BAD_TAU
    tb = ps.seg(fw, iw, O_TB, nv)
    dtau = np.empty(nv)
    for c in range(nv):
        dtau[c] = tb[c] - tb_before[c]
    ps.shift_free(ptrs, fw, iw, dtau, np.empty(nv))
    return 0


@kernel
def evaluate(ptrs, v, mask, resolve, mu, v_reg):
    """``Plant.dynamics`` after ``pin.aba`` (WORLD) and ``computeMinverse`` at (q, v, τ_eff).

    Imposes the constraints of ``mask``, dropping (without events) those whose λ_i would
    be negative when ``resolve``; writes q̈, λ (m), F, Φ̇, Φ̈, the residual and the
    enforced set to the DA ... DRES and DACT segments (Φ, D, w and J stay in theirs).

    Returns:
        0; a failure code; or NON_FINITE with the first non-finite output (0 q̈, 1 λ,
        2 F, 3 Φ̇, 4 Φ̈, 5 the residual) in iw[I_INFO].
    """
    fw, iw = ps.work(ptrs)
    nv, m = iw[I_NV], iw[I_M]
    if v.size != nv or mask.size != m:
        return BAD_V
    fw[F_MU], fw[F_VREG] = mu, v_reg
    code = ps.contact(ptrs, fw, iw, v)
    if code:
        return code
    idx = iw[iw[O_IDX]:iw[O_IDX] + m]
    k = ps.ZERO
    for i in range(m):
        if mask[i]:
            idx[k] = i
            k += 1
    iw[I_RANK_OK] = ps.clear_rank(fw, iw, idx, k)
    a = ps.seg(fw, iw, O_DA, nv)
    a0 = ps.free_acceleration(ptrs, nv)
    if resolve:
        code, k, _ = ps.release(ptrs, fw, iw, idx, k, v, a)
    elif k > 0:
        code = ps.solve(ptrs, fw, iw, k, idx, v, a)
    else:
        ps.copy(a0, a, nv)
    if code:
        return code
    phi = ps.seg(fw, iw, O_PHI, m)
    D = ps.mat(fw, iw[O_D], m, 3)
    w = ps.seg(fw, iw, O_W, m)
    lam_k, sgn, th = fw[F_LAM:F_LAM + 3], fw[F_SGN:F_SGN + 3], fw[F_TH:F_TH + 3]
    lam = ps.seg(fw, iw, O_DLAM, m)
    F = ps.seg(fw, iw, O_DF, 3)
    phid = ps.seg(fw, iw, O_DPHID, m)
    phidd = ps.seg(fw, iw, O_DPHIDD, m)
    res = ps.seg(fw, iw, O_DRES, m)
    enforced = iw[iw[O_DACT]:iw[O_DACT] + m]
    for i in range(m):
        lam[i] = 0.0
        enforced[i] = 0
    for j in range(3):
        F[j] = 0.0
    for r in range(k):
        lam[idx[r]] = lam_k[r]
        enforced[idx[r]] = 1
    if k > 0:
        for j in range(3):
            f = 0.0
            for r in range(k):
                f += D[idx[r], j] * lam_k[r]
            F[j] = f
        if fw[F_MU] != 0.0:
            c = 0.0
            for r in range(k):
                c += (w[idx[r]] * sgn[r]) * lam_k[r]
            for j in range(3):
                F[j] = F[j] + fw[F_MU] * th[j] * c
    ps.rates(fw, iw, a, a0, phid, phidd)
    kd, kp = fw[F_KD], fw[F_KP]
    for i in range(m):
        target = -kd * phid[i] - kp * phi[i]
        res[i] = phidd[i] - target if enforced[i] else 0.0
    outputs = (a, lam, F, phid, phidd, res)
    for n in range(6):
        if not ps.finite(outputs[n], outputs[n].size):
            iw[I_INFO] = n
            return NON_FINITE
    return 0


@kernel
def guard(ptrs):
    """Check |φ_i| ≤ max_residual of the active constraints at the state's kinematics.

    Call after ``pin.forwardKinematics(model, data, q)``. Returns 0, DIVERGED or a
    failure code.
    """
    fw, iw = ps.work(ptrs)
    p = ps.frame_position(ptrs, fw)
    code = ps.geometry(fw, iw, p, p)  # κ (with ṗ := p) is not used
    if code:
        return code
    phi = ps.seg(fw, iw, O_PHI, iw[I_M])
    for i in iw[iw[O_ACT]:iw[O_ACT] + iw[I_NACT]]:
        if not abs(phi[i]) <= fw[F_MAXRES]:
            iw[I_INFO] = i
            fw[F_INFOF] = abs(phi[i])
            return DIVERGED
    return 0


# ---------------------------------------------------------------------------- Python side
OUTPUT_NAMES = ("a", "lam", "F", "phi_dot", "phi_ddot", "residual")
"""The outputs of evaluate, in the order of its NON_FINITE index."""

FAILURES = {
    AT_CENTRE: SURFACE_FAILURES[layout.SURFACE_AT_CENTRE],
    ON_AXIS: SURFACE_FAILURES[layout.SURFACE_ON_AXIS],
    SINGULAR: "Singular matrix",
}
"""The messages of the numpy path's exceptions for the kernel's failure codes."""

_SIGNATURES = {
    "begin": "int64(int64[::1], float64[::1], float64[::1], float64[::1], float64, float64, "
             "int64, float64, float64, float64)",
    "stage": "int64(int64[::1])",
    "guard": "int64(int64[::1])",
    "reuse": "int64(int64[::1], float64[::1])",
    "effective": "int64(int64[::1], float64[::1], float64)",
    "evaluate": "int64(int64[::1], float64[::1], boolean[::1], boolean, float64, float64)",
}


def ensure_compiled() -> float:
    """Compile the kernels, or load them from numba's on-disk cache, once per process.

    Compiles the primitives and :mod:`~vsc_force.kernels.plant_solve`, then the entry
    points of this module for the only argument types they take, and locks them (other
    types raise TypeError).

    Returns:
        The seconds it took; 0 when they were ready.

    Raises:
        Exception: Whatever numba raises when it cannot compile them (the plant then
            stays on its numpy path).
    """
    if kernel.compiled:
        return 0.0
    start = time.perf_counter()
    rk4.ensure_compiled()
    kernel.compile(_SIGNATURES)
    return time.perf_counter() - start


def unsupported(model: pin.Model, surfaces, disturbance: Disturbance | None) -> str:
    """Why the kernel cannot run this plant ("" when it can)."""
    for jid in range(1, model.njoints):
        name = model.joints[jid].shortname()
        if name not in _JOINT_KINDS:
            return f"joint {model.names[jid]!r} is a {name}, which the kernel does not integrate"
    for s in surfaces:
        if layout.record_of(s) is None:
            return f"surface {type(s).__name__} has no compiled form (no kernel_record)"
    return ""


class PlantKernel:
    """Buffers and compiled stages of one plant (private to it; nothing is shared).

    Args:
        model: The plant's model.
        data: The plant's own data; the kernel reads its buffers in place, so it must live
            as long as the kernel (the plant keeps both).
        frame_id: Contact frame.
        surfaces: The true surfaces (planes, spheres, cylinders).
        disturbance: f̄(t) or None; constant and sine ones are evaluated in the kernel,
            any other by ``plant/backends/compiled.py`` before each stage
            (:attr:`python_disturbance`).
        unilateral: Whether lift-off is possible.
        kd: 2 ζ ω.
        kp: ω².
    """

    def __init__(self, model: pin.Model, data: pin.Data, frame_id: int, surfaces,
                 disturbance: Disturbance | None, unilateral: bool, kd: float, kp: float):
        nv, nq, m = model.nv, model.nq, len(surfaces)
        frame = model.frames[frame_id]
        parent = frame.parentJoint
        joints = range(1, model.njoints)
        support = [c for j in model.supports[parent] if j > 0
                   for c in range(model.joints[j].idx_v,
                                  model.joints[j].idx_v + model.joints[j].nv)]
        records = [layout.record_of(s) for s in surfaces]
        block = layout.surface_block(records)
        ints = {
            "joint kinds": [_JOINT_KINDS[model.joints[j].shortname()] for j in joints],
            "idx_q": [model.joints[j].idx_q for j in joints],
            "idx_v": [model.joints[j].idx_v for j in joints],
            "support columns": support, "surface codes": [r.code for r in records],
            "active": [0] * m, "lift-offs": [0] * m, "index": [0] * m, "enforced": [0] * m,
        }
        sizes = {
            "q": nq, "v": nv, "tau": nv, "q stage": nq, "v stage": nv, "tau stage": nv,
            "q next": nq, "v next": nv, "stage accel": 4 * nv, "v2": nv, "v3": nv, "v4": nv,
            "dq": nv, "J": 3 * nv, "A": 3 * nv, "Y": 3 * nv, "Y trial": 3 * nv, "x": nv,
            "tJ": nv, "phi": m, "D": 3 * m, "w": m, "kappa": m,
            "surfaces": block.size, "disturbance parameters": 3 * nv,
            "lift-off lambdas": m, "a out": nv, "lambda out": m, "F out": 3,
            "phi_dot out": m, "phi_ddot out": m, "residual out": m,
        }
        iw, totals = PLANT.build(sizes, ints)
        fw = np.zeros(totals["f"])
        iw[I_NV], iw[I_NQ], iw[I_M], iw[I_NJ] = nv, nq, m, model.njoints - 1
        iw[I_NSUP], iw[I_UNI] = len(support), int(unilateral)
        fw[F_KD], fw[F_KP] = kd, kp
        fw[F_FP:F_FP + 3] = frame.placement.translation
        self._seg(fw, iw, O_SURF, block.size)[:] = block
        dist = layout.KernelRecord(DIST_NONE) if disturbance is None else layout.record_of(
            disturbance)
        self.python_disturbance = dist is None
        iw[I_DIST] = DIST_PYTHON if dist is None else dist.code
        if dist is not None and dist.floats:
            self._seg(fw, iw, O_DIST, 3 * nv)[:len(dist.floats)] = dist.floats
        self.fw, self.iw = fw, iw
        # Pinocchio's buffers, viewed in place; the views keep their addresses alive.
        self._views = (data.J, data.Minv, data.ddq, data.oMi[parent].translation,
                       data.oMi[parent].rotation, data.ov[parent].vector,
                       data.oa[parent].vector)
        shapes = ((6, nv), (nv, nv), (nv,), (3,), (3, 3), (6,), (6,))
        orders = ("F", "C", "C", "C", "F", "C", "C")  # as Pinocchio stores them
        for view, shape, order in zip(self._views, shapes, orders, strict=True):
            if view.shape != shape or view.dtype != np.float64 or view.flags.owndata:
                raise RuntimeError(f"a pinocchio buffer of shape {view.shape} is not a view")
            if not view.flags[f"{order}_CONTIGUOUS"]:
                raise RuntimeError(f"a pinocchio buffer of shape {view.shape} is not "
                                   f"{order}-contiguous")
        self.ptrs = np.array([*(view.ctypes.data for view in self._views), fw.ctypes.data,
                              iw.ctypes.data, fw.size, iw.size], dtype=np.int64)
        self.q, self.v = self._seg(fw, iw, O_Q, nq), self._seg(fw, iw, O_V, nv)
        self.tau = self._seg(fw, iw, O_TAU, nv)
        self.qb, self.vb = self._seg(fw, iw, O_QB, nq), self._seg(fw, iw, O_VB, nv)
        self.tb = self._seg(fw, iw, O_TB, nv)
        self.qn, self.vn = self._seg(fw, iw, O_QN, nq), self._seg(fw, iw, O_VN, nv)
        # What evaluate() leaves (Plant.dynamics).
        self.phi, self.w = self._seg(fw, iw, O_PHI, m), self._seg(fw, iw, O_W, m)
        self.D = self._seg(fw, iw, O_D, 3 * m).reshape(m, 3)
        self.J = self._seg(fw, iw, O_J, 3 * nv).reshape(3, nv)
        self.outputs = {name: self._seg(fw, iw, slot, n) for name, slot, n in (
            ("a", O_DA, nv), ("lam", O_DLAM, m), ("F", O_DF, 3), ("phi_dot", O_DPHID, m),
            ("phi_ddot", O_DPHIDD, m), ("residual", O_DRES, m))}
        o = int(iw[O_DACT])
        self.enforced = iw[o:o + m]

    def rank_is_clear(self) -> bool:
        """After evaluate: whether D J of the given constraints clearly has full rank."""
        return bool(self.iw[I_RANK_OK])

    @staticmethod
    def _seg(fw, iw, slot, n):
        o = int(iw[slot])
        return fw[o:o + n]

    def set_active(self, idx) -> None:
        """Impose exactly the constraints idx (sorted)."""
        o = int(self.iw[O_ACT])
        self.iw[I_NACT] = len(idx)
        self.iw[o:o + len(idx)] = idx

    def active(self) -> list[int]:
        """The kernel's active constraints."""
        o = int(self.iw[O_ACT])
        return [int(i) for i in self.iw[o:o + self.iw[I_NACT]]]

    def lift_offs(self) -> list[tuple[int, float]]:
        """(constraint, λ_i) of the lift-offs of the last first stage."""
        o, f = int(self.iw[O_EV]), int(self.iw[O_EVF])
        return [(int(self.iw[o + r]), float(self.fw[f + r])) for r in range(self.iw[I_NEV])]

    def info(self) -> tuple[int, float]:
        """(constraint, |φ_i|) of a DIVERGED code."""
        return int(self.iw[I_INFO]), float(self.fw[F_INFOF])

    def substep_time(self) -> float:
        """Start time of the substep of the last stage [s]."""
        return float(self.fw[F_TK])
