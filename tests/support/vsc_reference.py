"""An independent evaluation of the VSC torque (Eqs. 21-25), for tests.

The controller's numpy path (``vsc_force.control.law``) forms the r-space matrices of
Eq. (10) and applies Eq. (23) literally. This evaluation never forms them: with
a = Ĵ_q⁻¹ ṙ_eq and b = Ĵ_q⁻¹ (r̈_eq - J̇_q a),

    Ĵ_qᵀ T1 = M̂ b + Ĉ a + ĝ + Jᵀ D̂ᵀ (T D̂ᵀ)⁻¹ f - Ĵ_qᵀ K_s s,   T1 = Ĵ_q⁻ᵀ (Ĵ_qᵀ T1),

which equals Ĵ_qᵀ [M̂(r) r̈_eq + Ĉ(r, ṙ) ṙ_eq + ĝ(r) + B̂(r) f - K_s s] by Eq. (10). The
two agree to round-off only if both are right.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import lu_factor, lu_solve


def reference_torque(controller, t: float, q, v, f, integral=None) -> np.ndarray:
    """τ of Eq. (23) for the controller's models, gains and bounds; no state change.

    Args:
        controller: A ``VscController`` (its models, gains, bounds, trajectories, kind).
        t: Time [s].
        q: Configuration (nq).
        v: Velocity (nv).
        f: Force reading (m) [N].
        integral: ∫e_f dt to use (default the controller's current integral).
    """
    c = controller
    m, g, b = c.m, c.gains, c.bounds
    f = np.asarray(f, dtype=float).reshape(-1)
    st = c.coordinates.evaluate(np.asarray(q, float), np.asarray(v, float), check=False)
    r_pd, dr_pd, ddr_pd = c.position_trajectory(t)
    f_d = c.force_trajectory(t)[0]
    e_p, de_p, e_f = st.r[m:] - r_pd, st.r_dot[m:] - dr_pd, f - f_d
    integ = c.integral if integral is None else np.asarray(integral, dtype=float)
    s = np.concatenate([g.Kf * integ, de_p + g.Kp * e_p])
    rdot_eq = np.concatenate([-s[:m], dr_pd - g.Kp * e_p])
    rddot_eq = np.concatenate([-g.Kf * e_f, ddr_pd - g.Kp * de_p])
    if c.kind == "none":
        return np.zeros(c.nv)
    lu = lu_factor(st.Jq)
    a = lu_solve(lu, rdot_eq)
    bb = lu_solve(lu, rddot_eq - st.dJq @ a)
    D_t = st.D.T
    F_hat = D_t @ np.linalg.solve(c.force_selection.matrix(st.D) @ D_t, f)
    terms = st.terms
    tau1 = terms.M @ bb + terms.C @ a + terms.g + terms.J.T @ F_hat - st.Jq.T @ (g.Ks * s)
    if c.kind == "nominal":
        return tau1
    T1 = lu_solve(lu, tau1, trans=1)
    eps = (b.delta_M * np.linalg.norm(rddot_eq) + b.delta_C * np.linalg.norm(rdot_eq)
           + b.delta_g + b.delta_F + b.delta_B * np.linalg.norm(f)
           + b.gamma * np.linalg.norm(T1) + g.eps1) / (1.0 - b.gamma)
    ns = np.linalg.norm(s)
    unit = s / ns if ns > g.boundary_layer else s / g.boundary_layer
    return tau1 - eps * (st.Jq.T @ unit)
