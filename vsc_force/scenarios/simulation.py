"""The closed loop: a discrete-time controller on the continuous plant.

At each sample t_k = k T_s the controller reads q_k, v_k and the force f_k and returns τ_k,
held constant over [t_k, t_k+1) (zero-order hold) while the plant integrates with RK4 in
``substeps`` steps. The force reading is, at the first sample, the scenario's
``initial.force`` (default f_d(0)) and, at sample k > 0, the contact force at t_k under
the torque held since t_k-1: f_k = T(x_k) F(q_k, v_k, τ_k-1) (the rigid contact force
depends on the torque instantaneously).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable

import numpy as np
import pinocchio as pin

from .experiment import Experiment
from .results import SimulationResult


def _event_dict(event) -> dict:
    if dataclasses.is_dataclass(event):
        out = dataclasses.asdict(event)
    elif isinstance(event, dict):
        out = dict(event)
    else:  # pragma: no cover
        out = {"description": str(event)}
    return {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in out.items()}


def simulate(experiment: Experiment, duration: float | None = None,
             progress: Callable[[float, float], None] | None = None,
             analyse: bool = True) -> SimulationResult:
    """Run the closed loop of an experiment.

    Args:
        experiment: The built experiment.
        duration: Simulated time [s]; default the scenario's.
        progress: Called as progress(t, duration) about every 2 % of the run.
        analyse: Add the a-priori certificates (``vsc-force check``) to the result.

    Returns:
        The recorded run.

    Raises:
        SimulationDiverged: The plant produced a non-finite value or left its surfaces;
            the message names the time and a likely cause.
        SingularJacobian: The controller's torque is not finite (Ĵ_q singular).
    """
    sc = experiment.scenario
    Ts, substeps = sc.sample_time, sc.substeps
    duration = sc.duration if duration is None else float(duration)
    n = int(np.floor(duration / Ts + 1e-9)) + 1
    plant, ctrl = experiment.plant, experiment.controller
    robot, coords = experiment.robot, experiment.coordinates
    m, nv, nq = experiment.m, robot.nv, robot.nq
    surfaces_hat = ctrl.coordinates.surfaces
    selection = experiment.force_selection
    # The loop keeps only what it must (state, torque, reading, the plant's and the
    # controller's outputs); everything derived is formed after it, over all samples.
    model, data, frame_id = robot.model, robot.model.createData(), coords.frame_id
    kinematics, placement = pin.forwardKinematics, pin.updateFramePlacement
    jacobian, selection_matrix = surfaces_hat.jacobian, selection.matrix
    advance, dynamics, step = plant.advance, plant.dynamics, ctrl.step
    T_fixed = (selection.matrix(np.zeros((m, 3))) if selection.kind == "direction"
               else None)  # fixed world directions: T does not depend on the state
    rec = {
        "q": np.empty((n, nq)), "v": np.empty((n, nv)), "tau": np.empty((n, nv)),
        "f": np.empty((n, m)), "f_d": np.empty((n, m)), "r_p": np.empty((n, nv - m)),
        "r_pd": np.empty((n, nv - m)), "e_p": np.empty((n, nv - m)), "e_f": np.empty((n, m)),
        "s": np.empty((n, nv)), "phi": np.empty((n, m)), "lam": np.empty((n, m)),
        "p": np.empty((n, 3)), "F": np.empty((n, 3)), "phi_hat": np.empty((n, m)),
        "eps": np.empty(n), "active": np.empty((n, m), dtype=bool),
    }
    D_hats, Ts_ = np.empty((n, m, 3)), np.empty((n, m, 3))
    q_, v_, tau_, f_, fd_, rp_, rpd_, ep_, ef_, s_ = (rec[k] for k in (
        "q", "v", "tau", "f", "f_d", "r_p", "r_pd", "e_p", "e_f", "s"))
    phi_, lam_, p_, F_, phihat_, eps_, active_ = (rec[k] for k in (
        "phi", "lam", "p", "F", "phi_hat", "eps", "active"))
    plant.reset()
    ctrl.reset()
    q, v = experiment.q0.copy(), experiment.v0.copy()
    tau = None
    wall = time.perf_counter()
    every = max(1, n // 50)
    for k in range(n):
        t = k * Ts
        kinematics(model, data, q)
        p = placement(model, data, frame_id).translation
        D_hat = jacobian(p)
        T = T_fixed if T_fixed is not None else selection_matrix(D_hat)
        if tau is None:
            f = np.asarray(experiment.f0, dtype=float)
        else:
            dyn = dynamics(t, q, v, tau)
            f = T @ dyn.F
        tau = step(t, q, v, f)  # finite, or the controller raised (SingularJacobian)
        if k == 0:
            dyn = dynamics(t, q, v, tau)
        log = ctrl.log
        q_[k], v_[k], tau_[k], f_[k], p_[k] = q, v, tau, f, p
        fd_[k], rp_[k], rpd_[k], ep_[k], ef_[k] = log.f_d, log.r_p, log.r_pd, log.e_p, log.e_f
        s_[k], phihat_[k], eps_[k] = log.s, log.phi_hat, log.eps
        phi_[k], lam_[k], active_[k], F_[k] = dyn.phi, dyn.lam, dyn.active, dyn.F
        D_hats[k], Ts_[k] = D_hat, T
        if progress is not None and k % every == 0:
            progress(t, duration)
        if k == n - 1:
            break
        q, v = advance(t, q, v, tau, Ts, substeps)
    rec["t"] = np.arange(n) * Ts
    # The desired force as a world vector, for drawing: F_d = L̂ (T L̂)⁻¹ f_d, L̂ = D̂ᵀ.
    Dt = np.swapaxes(D_hats, 1, 2)
    rec["f_d_world"] = (Dt @ np.linalg.solve(Ts_ @ Dt, rec["f_d"][:, :, None]))[:, :, 0]
    wall = time.perf_counter() - wall
    if progress is not None:
        progress(duration, duration)
    info: dict = {"wall_time": wall}
    bounds = ctrl.bounds.as_dict()
    info["bounds"] = bounds
    if analyse:
        report = experiment.check()
        info["reaching_time_bound"] = report.reaching.t_r
        info["contact_certificate"] = report.contact.as_dict()
        info["bounds_computed"] = report.bounds_computed.as_dict()
        info["gamma_ok"] = report.gamma_ok
    else:
        info["reaching_time_bound"] = None
        info["contact_certificate"] = None
    info["controller_kind"] = ctrl.kind
    return SimulationResult(arrays=rec, events=[_event_dict(e) for e in plant.events],
                            scenario=sc.data, info=info,
                            boundary_layer=ctrl.gains.boundary_layer)
