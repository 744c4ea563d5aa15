"""Discrete-time checks of the switching term (Remark 6) and the force loop (Remark 8).

Inside the boundary layer the switching term is a linear feedback of gain G = K_s + ε/Δ
on s. Held over one sample T_s, it changes s by ρ s with the per-sample loop gain
ρ = T_s G g, g = 1/λ_min(M̂_r) for s_p and g = K_f ‖B̂_f⁻¹‖ for s_f. A loop
s_k+1 = s_k - ρ s_k-n with n samples of delay is stable iff ρ < ρ_c(n) = 2 sin(π/(2(2n+1)))
(:func:`critical_gain`); the rigid force loop has n = 1 (the reading is the force under
the previous torque), plus the sensor's delay and filter lags. Derivation: docs/theory.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..model.transformed import transformed_dynamics
from .damping import rule_damping


def critical_gain(delay: float) -> float:
    """ρ_c(n) = 2 sin(π / (2 (2n + 1))): the largest stable ρ of s_k+1 = s_k - ρ s_k-n.

    The roots of z^n (z - 1) + ρ = 0 cross the unit circle at z = e^{iθ} with
    |e^{iθ} - 1| = ρ and n θ + θ/2 + π/2 = π, i.e. θ = π/(2n + 1). A non-integer n (a
    filter's lag in samples) is used as an approximation.
    """
    return 2.0 * math.sin(math.pi / (2.0 * (2.0 * float(delay) + 1.0)))


def lag_samples(cutoff_hz: float, sample_time: float) -> float:
    """A first-order low-pass's low-frequency lag 1/(2π f_c) in samples (0 for no filter)."""
    return 0.0 if cutoff_hz <= 0.0 else 1.0 / (2.0 * math.pi * cutoff_hz * sample_time)


@dataclass(frozen=True)
class SamplingCheck:
    """The per-sample loop gains at the start of a run.

    Attributes:
        epsilon: ε of Eq. (25) at the initial state.
        gain: G = K_s,max + ε/Δ.
        rho_motion: ρ of the s_p loop (no delay: stable below 2).
        rho_force: ρ of the s_f loop.
        force_delay: Samples of delay in the force loop (1 + sensor delay + filter lags).
        rho_force_critical: ρ_c(force_delay).
        min_boundary_layer: The Δ for which max(ρ_f/ρ_c, ρ_p/2) = 1.
        torque_noise: Standard deviation of τ per joint from the sensor noise [N or N m].
        kf_max: The largest K_f (scale of the current one) within the delay margin.
    """

    epsilon: float
    gain: float
    rho_motion: float
    rho_force: float
    force_delay: float
    rho_force_critical: float
    min_boundary_layer: float
    torque_noise: np.ndarray | None = None
    kf_max: float | None = None


def sampling_check(experiment) -> SamplingCheck | None:
    """Evaluate the loop gains of an experiment's VSC controller at its initial state."""
    ctrl = experiment.law or experiment.controller
    if ctrl.kind != "vsc":
        return None
    sc = experiment.scenario
    Ts, m = sc.sample_time, experiment.m
    q0, v0, f0 = experiment.q0, experiment.v0, np.asarray(experiment.f0, dtype=float)
    ctrl.reset()
    try:
        tau0 = ctrl.step(0.0, q0, v0, f0)
        eps = float(ctrl.log.eps)
        sensor = getattr(experiment.realism, "sensor", None)
        noise = None
        if sensor is not None and sensor.spec.noise_std > 0.0:
            dtau = np.empty((len(tau0), m))
            h = max(1e-3, 1e-4 * float(np.max(np.abs(f0))))
            for i in range(m):
                ctrl.reset()
                df = f0.copy()
                df[i] += h
                dtau[:, i] = (ctrl.step(0.0, q0, v0, df) - tau0) / h
            noise = sensor.spec.noise_std * np.sqrt(np.sum(dtau**2, axis=1))
    finally:
        ctrl.reset()
    g = ctrl.gains
    st = ctrl.coordinates.evaluate(q0, v0, check=False)
    T = ctrl.force_selection.matrix(st.D)
    td = transformed_dynamics(st, L=st.D.T, T=T)
    lam_min = float(np.min(np.linalg.eigvalsh(td.M[m:, m:]))) if td.M.shape[0] > m else np.inf
    try:
        b_inv = float(np.linalg.norm(np.linalg.inv(td.B[:m]), 2))
    except np.linalg.LinAlgError:
        b_inv = 1.0
    ks = float(np.max(g.Ks))
    G = ks + eps / g.boundary_layer
    g_motion = 1.0 / lam_min
    g_force = float(np.max(g.Kf)) * b_inv
    delay = 1.0 + lag_samples(_conditioning_hz(experiment), Ts)
    if sensor is not None:
        delay += sensor.spec.delay_samples + lag_samples(sensor.spec.bandwidth_hz, Ts)
    rho_c = critical_gain(delay)
    # Smallest Δ with ρ_f ≤ ρ_c and ρ_p ≤ 2: T_s (K_s + ε/Δ) g ≤ limit.
    need = []
    for gain, limit in ((g_force, rho_c), (g_motion, 2.0)):
        room = limit / (Ts * gain) - ks
        need.append(math.inf if room <= 0 else eps / room)
    kf_max = None
    if sensor is not None:
        kf_max = float(np.max(g.Kf)) * rho_c / (Ts * G * g_force)
    return SamplingCheck(epsilon=eps, gain=G, rho_motion=Ts * G * g_motion,
                         rho_force=Ts * G * g_force, force_delay=delay,
                         rho_force_critical=rho_c, min_boundary_layer=max(need),
                         torque_noise=noise, kf_max=kf_max)


def _conditioning_hz(experiment) -> float:
    stage = getattr(experiment.realism, "stage", None)
    return 0.0 if stage is None else float(stage.spec.filter_hz)


def sampling_notes(experiment) -> tuple[list[str], list[str]]:
    """(warnings, notes) of ``vsc-force check`` about sampling, delay and sensor noise."""
    chk = sampling_check(experiment)
    if chk is None:
        return [], []
    sc = experiment.scenario
    delta = experiment.controller.gains.boundary_layer
    Ts = sc.sample_time
    warnings, notes = [], []
    notes.append(f"sampling (Remark 6): epsilon = {chk.epsilon:.4g}, per-sample loop gains "
                 f"rho_p = {chk.rho_motion:.3g} (stable < 2), rho_f = {chk.rho_force:.3g} "
                 f"(stable < {chk.rho_force_critical:.3g} with {chk.force_delay:.3g} "
                 f"sample(s) of delay); boundary layer needs >= {chk.min_boundary_layer:.3g}")
    if delta < chk.min_boundary_layer:
        warnings.append(
            f"boundary layer controller.boundary_layer = {delta:g} is too thin for the "
            f"sample time sample_time = {Ts:g} s: the switching term's per-sample gain "
            f"T_s (K_s + eps/Delta) g is rho_f = {chk.rho_force:.3g} (force loop, stable below "
            f"{chk.rho_force_critical:.3g}) and rho_p = {chk.rho_motion:.3g} (motion, below 2); "
            f"use boundary_layer >= {chk.min_boundary_layer:.3g} or a shorter sample time")
    if chk.torque_noise is not None:
        notes.append("Remark 8: sensor noise gives a torque noise of std "
                     f"{np.round(chk.torque_noise, 3).tolist()} per sample through the law")
    if chk.kf_max is not None:
        kf = float(np.max(experiment.controller.gains.Kf))
        notes.append(f"Remark 8: with the sensor's delay and bandwidth the force loop allows "
                     f"K_f up to {chk.kf_max:.3g} (K_f = {kf:g})")
        if kf > chk.kf_max:
            warnings.append(f"force gain controller.Kf = {kf:g} is too high for the sensor's "
                            f"delay ({chk.force_delay:.3g} samples in the force loop): Remark 8 "
                            f"allows K_f <= {chk.kf_max:.3g}; lower Kf or the delay")
    more = damping_notes(experiment, chk.epsilon)
    return warnings + more[0], notes + more[1]


def damping_notes(experiment, epsilon: float) -> tuple[list[str], list[str]]:
    """(warnings, notes) of ``vsc-force check`` on the force-loop damping (ε at the start).

    The note gives the gain and the per-sample loop gain ρ_d = c T_s / m̂ of the damping,
    which must stay below ρ_c(n) of its delay n (0 for Φ̂̇ from the joint velocity; the
    sensor's delay, lags and half a sample of the backward difference for ḟ).
    """
    stage = getattr(experiment.realism, "stage", None)
    ctrl = experiment.law or experiment.controller
    if stage is None or not stage.spec.damping.on or ctrl.kind not in ("vsc", "nominal"):
        return [], []
    spec, g, m = stage.spec.damping, ctrl.gains, experiment.m
    Ts = experiment.scenario.sample_time
    st = ctrl.coordinates.evaluate(experiment.q0, experiment.v0, check=False)
    T = ctrl.force_selection.matrix(st.D)
    m_hat = np.diag(transformed_dynamics(st, L=st.D.T, T=T).M)[:m]
    c = rule_damping(g.Ks[:m], epsilon if ctrl.kind == "vsc" else 0.0, g.boundary_layer,
                     ctrl.bounds.delta_M, m_hat, spec.margin)
    if spec.kind == "force_rate":
        gain = np.full(m, spec.gain) if spec.gain is not None else c / spec.stiffness
        sensor = getattr(experiment.realism, "sensor", None)
        delay = 0.5 + lag_samples(spec.filter_hz, Ts)
        if sensor is not None:
            delay += sensor.spec.delay_samples + lag_samples(sensor.spec.bandwidth_hz, Ts)
        what = f"kappa = {np.round(gain, 6).tolist()} s"
        c_eff = gain * spec.stiffness if spec.stiffness else None
    else:
        gain = np.full(m, spec.gain) if spec.gain is not None else c
        delay, what, c_eff = 0.0, f"c_a = {np.round(gain, 1).tolist()} N s/m", gain
    rho_c = critical_gain(delay)
    notes = [f"force-loop damping ({spec.kind}): {what}; the rule sigma (1 + delta_M/m_hat) "
             f"(K_s + eps/Delta) gives c = {np.round(c, 1).tolist()} N s/m"]
    warnings = []
    if c_eff is not None:
        rho = float(np.max(c_eff * Ts / m_hat))
        notes[0] += (f", per-sample gain rho_d = c T_s/m_hat = {rho:.3g} (stable < {rho_c:.3g} "
                     f"with {delay:.3g} sample(s) of delay)")
        if rho >= rho_c:
            warnings.append(f"force-loop damping controller.force_input.damping: rho_d = "
                            f"{rho:.3g} >= {rho_c:.3g}, the damping is too strong for the "
                            f"sample time sample_time = {Ts:g} s; lower its gain or margin")
        if np.any(c_eff < c / spec.margin):
            warnings.append(f"force-loop damping controller.force_input.damping: c = "
                            f"{np.round(c_eff, 1).tolist()} N s/m is below the Routh-Hurwitz "
                            f"bound {np.round(c / spec.margin, 1).tolist()} N s/m")
    return warnings, notes
