"""The RK4 substep the compiled plant stages share (numba, compiled on request).

τ - f̄(t) for the disturbances with a kernel record, q ⊕ dq (``pin.integrate``) for
vector-space and SO(2) joints, and the RK4 bookkeeping between stages over the work
arrays of :mod:`~vsc_force.kernels.plant_layout`. :mod:`~vsc_force.kernels.plant_stage`
(the rigid plant) and :mod:`~vsc_force.kernels.compliant_stage` call them.
"""

from __future__ import annotations

import math

from . import plant_solve as ps
from .jit import LazyKernels
from .layout import DIST_CONSTANT, DIST_NONE, DIST_PYTHON, DIST_SINE1
from .plant_layout import (
    F_H,
    F_T0,
    I_DIST,
    I_NJ,
    I_NQ,
    I_NV,
    I_SUB,
    NON_FINITE,
    O_AS,
    O_DIST,
    O_DQ,
    O_JKIND,
    O_JQ,
    O_JV,
    O_Q,
    O_QB,
    O_QN,
    O_TAU,
    O_TB,
    O_V,
    O_V2,
    O_V3,
    O_V4,
    O_VB,
    O_VN,
    VECTOR,
)

kernel = LazyKernels(globals())


def ensure_compiled() -> None:
    """Compile these kernels and those they call (or load them from the cache), once."""
    ps.ensure_compiled()
    kernel.compile()


@kernel
def integrate(fw, iw, q, dq, out):
    """The configuration q ⊕ dq into out, for vector-space and SO(2) joints.

    As ``pin.integrate``: q + dq for nq = nv = 1; for a continuous joint (cos, sin)
    rotated by dq, then scaled by (3 - ‖·‖²)/2 (Pinocchio's first-order renormalization).
    """
    nj = iw[I_NJ]
    kinds = iw[iw[O_JKIND]:iw[O_JKIND] + nj]
    iq = iw[iw[O_JQ]:iw[O_JQ] + nj]
    iv = iw[iw[O_JV]:iw[O_JV] + nj]
    for j in range(nj):
        a, b = iq[j], iv[j]
        if kinds[j] == VECTOR:
            out[a] = q[a] + dq[b]
        else:
            ca, sa, omega = q[a], q[a + 1], dq[b]
            c, s = math.cos(omega), math.sin(omega)
            o0 = c * ca - s * sa
            o1 = s * ca + c * sa
            f = (3.0 - (o0 * o0 + o1 * o1)) / 2.0
            out[a], out[a + 1] = o0 * f, o1 * f


@kernel
def tau_eff(fw, iw, t, out):
    """The effective torque τ - f̄(t) into out, for the disturbances the kernel knows."""
    kind = iw[I_DIST]
    if kind == DIST_PYTHON:
        return
    nv = iw[I_NV]
    tau = ps.seg(fw, iw, O_TAU, nv)
    dist = ps.mat(fw, iw[O_DIST], 3, nv)
    if kind == DIST_NONE:
        ps.copy(tau, out, nv)
    elif kind == DIST_CONSTANT:
        for j in range(nv):
            out[j] = tau[j] - dist[0, j]
    elif kind == DIST_SINE1:
        s = math.sin(dist[1, 0] * t + dist[2, 0])
        for j in range(nv):
            out[j] = tau[j] - dist[0, j] * s
    else:
        for j in range(nv):
            out[j] = tau[j] - dist[0, j] * math.sin(dist[1, j] * t + dist[2, j])


@kernel
def rk4_step(fw, iw, s, a):
    """RK4 bookkeeping after stage s's q̈ (a): the next inputs QB, VB, TB (also compliant).

    Returns 0 after stages 0-2; 1 after the fourth (new state in QN, VN and the next
    substep's inputs written; Q, V left to the caller); NON_FINITE.
    """
    nv, nq = iw[I_NV], iw[I_NQ]
    h = fw[F_H]
    tk = fw[F_T0] + iw[I_SUB] * h
    q, v = ps.seg(fw, iw, O_Q, nq), ps.seg(fw, iw, O_V, nv)
    qb, vb, tb = ps.seg(fw, iw, O_QB, nq), ps.seg(fw, iw, O_VB, nv), ps.seg(fw, iw, O_TB, nv)
    acc = ps.mat(fw, iw[O_AS], 4, nv)
    h2 = 0.5 * h
    dq = ps.seg(fw, iw, O_DQ, nv)
    v2, v3, v4 = ps.seg(fw, iw, O_V2, nv), ps.seg(fw, iw, O_V3, nv), ps.seg(fw, iw, O_V4, nv)
    if s < 3:
        # Stages 0, 1, 2: v_{s+2} = v + c q̈_s and the next stage's q = q ⊕ c v_{s+1},
        # c = h/2, h/2, h; then the torque at the next stage's time (stages 1 and 2 share it).
        c = h if s == 2 else h2
        v_in, v_out = (v, v2, v3)[s], (v2, v3, v4)[s]
        for j in range(nv):
            v_out[j] = v[j] + c * a[j]
            dq[j] = c * v_in[j]
        integrate(fw, iw, q, dq, qb)
        ps.copy(v_out, vb, nv)
        if s != 1:
            tau_eff(fw, iw, tk + c, tb)
    else:
        h6 = h / 6.0
        qn, vn = ps.seg(fw, iw, O_QN, nq), ps.seg(fw, iw, O_VN, nv)
        for j in range(nv):
            dq[j] = h6 * (v[j] + 2.0 * (v2[j] + v3[j]) + v4[j])
            vn[j] = v[j] + h6 * (acc[0, j] + 2.0 * (acc[1, j] + acc[2, j]) + acc[3, j])
        integrate(fw, iw, q, dq, qn)
        if not (math.isfinite(ps.dot(vn, vn, nv)) and math.isfinite(ps.dot(qn, qn, nq))):
            return NON_FINITE
        iw[I_SUB] += 1
        ps.copy(qn, qb, nq)
        ps.copy(vn, vb, nv)
        tau_eff(fw, iw, fw[F_T0] + iw[I_SUB] * h, tb)
        return 1
    return 0
