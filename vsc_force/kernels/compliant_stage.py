"""The compliant contact plant's compiled stage (numba, compiled on request).

After a WORLD-convention ``pin.aba`` at τ - f̄(t) and ``pin.computeMinverse``: the contact
terms of :mod:`~vsc_force.kernels.plant_solve` (p, J, ṗ, Φ, D, w), the spring-damper
law N_i = max(0, k d_i + c ḋ_i) on the penetration d_i = φ_i/w_i > 0 with regularized
Coulomb friction (docs/sensing.md), q̈ = q̈_free - M⁻¹ Jᵀ F, and the shared RK4
bookkeeping (:mod:`~vsc_force.kernels.rk4`). The work arrays are the rigid plant kernel's
(:class:`~vsc_force.kernels.plant_stage.PlantKernel`) plus ``cw`` (:data:`C_K` ...).
"""

from __future__ import annotations

import math
import time

import numpy as np

from . import plant_solve as ps
from . import plant_stage, rk4
from . import primitives as prim
from .jit import LazyKernels
from .plant_layout import (
    BAD_V,
    F_E,
    F_H,
    F_MU,
    F_PDOT,
    F_T0,
    F_TH,
    F_TK,
    F_VREG,
    I_M,
    I_NQ,
    I_NV,
    I_STAGE,
    I_SUB,
    NON_FINITE,
    O_AS,
    O_D,
    O_DA,
    O_DF,
    O_DLAM,
    O_DPHID,
    O_DPHIDD,
    O_IDX,
    O_J,
    O_PHI,
    O_Q,
    O_QN,
    O_V,
    O_VB,
    O_VN,
    O_W,
    O_X,
    O_Y,
)

kernel = LazyKernels(globals())

C_K, C_C = 0, 1
"""cw[0], cw[1]: stiffness k [N/m] and damping c [N s/m]; then m flags (:data:`C_IN`):
1.0 where the last recorded state penetrated surface i, 0.0 where not, -1.0 unknown."""
C_IN = 2

EVENT = 8
"""Return bit: the penetrated set changed at the start of this substep (the flags in cw
hold the new set; the time is ``fw[F_TK]``)."""


@kernel
def accel(ptrs, fw, iw, cw, v, a):
    """q̈ (into a), λ (O_DLAM) and F (O_DF) at the last ABA's state with velocity v.

    Returns:
        0 or a surface failure code (``plant_layout.AT_CENTRE``, ``ON_AXIS``).
    """
    code = ps.contact(ptrs, fw, iw, v)
    if code:
        return code
    nv, m = iw[I_NV], iw[I_M]
    phi, w = ps.seg(fw, iw, O_PHI, m), ps.seg(fw, iw, O_W, m)
    D = ps.mat(fw, iw[O_D], m, 3)
    lam, F = ps.seg(fw, iw, O_DLAM, m), ps.seg(fw, iw, O_DF, 3)
    pdot = fw[F_PDOT:F_PDOT + 3]
    idx = iw[iw[O_IDX]:iw[O_IDX] + m]
    k_, c_ = cw[C_K], cw[C_C]
    pressed = ps.ZERO
    total = 0.0
    F[0], F[1], F[2] = 0.0, 0.0, 0.0
    for i in range(m):
        lam[i] = 0.0
        if phi[i] > 0.0:  # d_i = φ_i/w_i > 0: the spring is compressed
            N = k_ * (phi[i] / w[i]) + c_ * (prim.dot3(D[i], pdot) / w[i])
            if N > 0.0:  # it never pulls
                lam[i] = N / w[i]
                for r in range(3):
                    F[r] += D[i, r] * lam[i]
                idx[pressed] = i
                pressed += 1
                total += N
    if pressed == 0:
        ps.copy(ps.free_acceleration(ptrs, nv), a, nv)
        return 0
    mu = fw[F_MU]
    if mu != 0.0:
        th = fw[F_TH:F_TH + 3]
        prim.tangential_velocity(D, idx, pressed, pdot, ps.mat(fw, F_E, 3, 3), th)
        speed = max(math.sqrt(prim.dot3(th, th)), fw[F_VREG])
        for r in range(3):
            F[r] += mu * (th[r] / speed) * total
    J = ps.mat(fw, iw[O_J], 3, nv)
    x = ps.seg(fw, iw, O_X, nv)
    y = ps.mat(fw, iw[O_Y], 3, nv)[0]
    for c in range(nv):
        x[c] = J[0, c] * F[0] + J[1, c] * F[1] + J[2, c] * F[2]
    Minv = ps.inverse_mass(ptrs, nv)
    ps.symv(Minv, x, y, nv)
    a0 = ps.free_acceleration(ptrs, nv)
    for c in range(nv):
        a[c] = a0[c] - y[c]
    return 0


@kernel
def _changed(fw, iw, cw):
    """Update the penetrated flags from Φ (O_PHI); whether a known flag changed."""
    m = iw[I_M]
    phi = ps.seg(fw, iw, O_PHI, m)
    changed = False
    for i in range(m):
        now = 1.0 if phi[i] > 0.0 else 0.0
        if cw[C_IN + i] >= 0.0 and cw[C_IN + i] != now:
            changed = True
        cw[C_IN + i] = now
    return changed


@kernel
def stage(ptrs, cw):
    """One RK4 stage after ``pin.aba`` (WORLD, at the stage inputs) and ``computeMinverse``.

    Returns:
        0; EVENT (at the first stage of substeps after the first, the penetrated set
        changed); NON_FINITE; or a surface failure code. On an error Q, V hold the
        substep's start state.
    """
    fw, iw = ps.work(ptrs)
    nv, nq = iw[I_NV], iw[I_NQ]
    s = iw[I_STAGE]
    a = ps.mat(fw, iw[O_AS], 4, nv)[s]
    fw[F_TK] = fw[F_T0] + iw[I_SUB] * fw[F_H]
    code = accel(ptrs, fw, iw, cw, ps.seg(fw, iw, O_VB, nv), a)
    if code:
        return code
    flags = 0
    if s == 0 and iw[I_SUB] > 0 and _changed(fw, iw, cw):
        flags = EVENT
    done = rk4.rk4_step(fw, iw, s, a)
    if done == NON_FINITE:
        return NON_FINITE
    if done:
        ps.copy(ps.seg(fw, iw, O_QN, nq), ps.seg(fw, iw, O_Q, nq), nq)
        ps.copy(ps.seg(fw, iw, O_VN, nv), ps.seg(fw, iw, O_V, nv), nv)
    iw[I_STAGE] = (s + 1) % 4
    return flags


@kernel
def settle(ptrs, cw):
    """The penetrated flags at the final state, after ``pin.forwardKinematics`` there.

    Returns:
        EVENT if the set changed over the last substep, else 0; or a surface failure code.
    """
    fw, iw = ps.work(ptrs)
    p = ps.frame_position(ptrs, fw)
    code = ps.geometry(fw, iw, p, p)  # κ (with ṗ := p) is not used
    if code:
        return code
    return EVENT if _changed(fw, iw, cw) else 0


@kernel
def evaluate(ptrs, cw, v):
    """``CompliantPlant.dynamics`` after ``pin.aba`` (WORLD) and ``computeMinverse``.

    Writes q̈ (O_DA), λ (O_DLAM), F (O_DF), Φ̇ (O_DPHID) and Φ̈ = D p̈ + κ (O_DPHIDD).

    Returns:
        0, BAD_V, a surface failure code, or NON_FINITE.
    """
    fw, iw = ps.work(ptrs)
    nv, m = iw[I_NV], iw[I_M]
    if v.size != nv:
        return BAD_V
    a = ps.seg(fw, iw, O_DA, nv)
    code = accel(ptrs, fw, iw, cw, v, a)
    if code:
        return code
    phidd = ps.seg(fw, iw, O_DPHIDD, m)
    ps.rates(fw, iw, a, ps.free_acceleration(ptrs, nv), ps.seg(fw, iw, O_DPHID, m), phidd)
    ok = (ps.finite(a, nv) and ps.finite(ps.seg(fw, iw, O_DF, 3), 3)
          and ps.finite(phidd, m))
    return 0 if ok else NON_FINITE


_SIGNATURES = {
    "stage": "int64(int64[::1], float64[::1])",
    "settle": "int64(int64[::1], float64[::1])",
    "evaluate": "int64(int64[::1], float64[::1], float64[::1])",
}


def ensure_compiled() -> float:
    """Compile these kernels (after the rigid plant's), or load them from the cache, once.

    Returns:
        The seconds it took; 0 when they were ready.
    """
    if kernel.compiled:
        return 0.0
    start = time.perf_counter()
    plant_stage.ensure_compiled()
    rk4.ensure_compiled()
    kernel.compile(_SIGNATURES)
    return time.perf_counter() - start


def new_work(stiffness: float, damping: float, m: int) -> np.ndarray:
    """The compliant work array cw: k, c and m unknown penetrated flags."""
    cw = np.full(C_IN + m, -1.0)
    cw[C_K], cw[C_C] = stiffness, damping
    return cw
