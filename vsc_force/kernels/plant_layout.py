"""The plant kernel's work arrays (named segments) and its return codes.

:data:`PLANT` lays out the integer work array ``iw`` (a header of scalars and segment
offsets, then the integer segments) and the float work array ``fw`` (fixed scalars and
3-vectors, then the segments sized by the plant); the kernels of
:mod:`~vsc_force.kernels.plant_solve` and :mod:`~vsc_force.kernels.plant_stage` read every
offset from here. Numba-free.
"""

from __future__ import annotations

from .layout import SURFACE_AT_CENTRE, SURFACE_ON_AXIS, Layout

# Pinocchio buffers, by address (ptrs): data.J (6 x nv, column-major), data.Minv (nv x nv,
# row-major, upper triangle), data.ddq (nv), and of the frame's parent joint
# oMi.translation (3), oMi.rotation (3 x 3, column-major), ov (6) and oa (6).
# Then the kernel's own work arrays fw and iw and their lengths: the entry points take
# only ptrs and view everything through it, so that no view carries a reference count
# (a numba array argument costs ~0.1 µs to unbox, and each of its slices two atomics).
P_J, P_MINV, P_DDQ, P_T, P_R, P_OV, P_OA, P_FW, P_IW, P_NFW, P_NIW = range(11)

PLANT = Layout(arrays=("f",))
_s, _fx, _seg = PLANT.scalar, PLANT.fixed, PLANT.segment

# iw header: sizes, flags and state.
I_NV, I_NQ, I_M, I_NJ, I_NSUP = _s("nv"), _s("nq"), _s("m"), _s("joints"), _s("support size")
I_UNI, I_DIST = _s("unilateral"), _s("disturbance")
I_STAGE, I_SUB, I_NSUB = _s("stage"), _s("substep"), _s("substeps")
I_NACT, I_NEV, I_INFO = _s("active count"), _s("lift-off count"), _s("info")
I_RANK_OK = _s("rank ok")  # evaluate: D J of the given constraints clearly has full rank
# Integer segments (their offsets in the iw header).
O_JKIND, O_JQ, O_JV = _seg("i", "joint kinds"), _seg("i", "idx_q"), _seg("i", "idx_v")
O_SUP, O_SKIND = _seg("i", "support columns"), _seg("i", "surface codes")
O_ACT, O_EV, O_IDX = _seg("i", "active"), _seg("i", "lift-offs"), _seg("i", "index")
O_DACT = _seg("i", "enforced")

# fw: scalars and 3-vectors at fixed offsets.
F_KD, F_KP, F_MU, F_VREG = _fx("f", "kd"), _fx("f", "kp"), _fx("f", "mu"), _fx("f", "v_reg")
F_MAXRES, F_T0, F_H = _fx("f", "max residual"), _fx("f", "t0"), _fx("f", "h")
F_INFOF = _fx("f", "info value")
F_FP, F_P, F_PDOT, F_ACC = (_fx("f", n, 3) for n in ("frame point", "p", "p_dot", "p_ddot free"))
F_TH, F_RHS, F_RHS2 = _fx("f", "t_hat", 3), _fx("f", "rhs", 3), _fx("f", "rhs copy", 3)
F_LAM, F_LAMS = _fx("f", "lambda", 3), _fx("f", "lambda trial", 3)
F_SGN, F_SGNS, F_WI = _fx("f", "signs", 3), _fx("f", "signs trial", 3), _fx("f", "w_I", 3)
F_G = _fx("f", "G", 9)             # 3 x 3
F_TK = _fx("f", "substep start")   # start time of the current substep
F_PIV, F_HV = _fx("f", "pivots", 3), _fx("f", "hessian p_dot", 3)
F_E = _fx("f", "row basis", 9)     # 3 x 3
# Float segments sized by the plant (their offsets in the iw header).
(O_Q, O_V, O_TAU, O_QB, O_VB, O_TB, O_QN, O_VN, O_AS, O_V2, O_V3, O_V4, O_DQ,
 O_J, O_A, O_Y, O_YS, O_X, O_TJ, O_PHI, O_D, O_W, O_KAP, O_SURF, O_DIST,
 O_EVF, O_DA, O_DLAM, O_DF, O_DPHID, O_DPHIDD, O_DRES) = (_seg("f", n) for n in (
     "q", "v", "tau", "q stage", "v stage", "tau stage", "q next", "v next", "stage accel",
     "v2", "v3", "v4", "dq", "J", "A", "Y", "Y trial", "x", "tJ", "phi", "D", "w", "kappa",
     "surfaces", "disturbance parameters", "lift-off lambdas", "a out", "lambda out",
     "F out", "phi_dot out", "phi_ddot out", "residual out"))

# Joint kinds: nq = nv = 1 vector space (q + dq); SO(2) as (cos, sin), nq = 2, nv = 1.
VECTOR, SO2 = 0, 1

# Return codes of begin/stage/guard. Below 16 a bit set: FREE (the next stage has no
# active constraint: no computeMinverse), LIFTED (lift-off events are in EV/EVF),
# TOUCH (the substep ended with a released constraint: the plant engine checks touch-down).
FREE, LIFTED, TOUCH = 1, 2, 4
DIVERGED = 16     # an active |φ_i| > max_residual: i in iw[I_INFO], |φ_i| in fw[F_INFOF]
NON_FINITE = 17   # the state after the substep is not finite
AT_CENTRE = DIVERGED + 1 + SURFACE_AT_CENTRE   # 18: a sphere's φ is not differentiable at p
ON_AXIS = DIVERGED + 1 + SURFACE_ON_AXIS       # 19: a cylinder's φ is not differentiable at p
SURFACE_BASE = DIVERGED + 1  # a surface failure code s of the primitives is returned as this + s
SINGULAR = 20     # the k x k system is exactly singular
BAD_Q, BAD_V, BAD_TAU = 21, 22, 23  # begin: a wrong length or a non-finite entry
