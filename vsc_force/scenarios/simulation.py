"""The closed loop: a discrete-time controller on the continuous plant.

At each sample t_k = k T_s the controller reads q_k, v_k and the force f_k and returns τ_k,
held constant over [t_k, t_k+1) (zero-order hold) while the plant integrates with RK4 in
``substeps`` steps. The force reading is, at the first sample, the scenario's
``initial.force`` (default f_d(0)) and, at sample k > 0, the contact force at t_k under
the torque held since t_k-1: f_k = T(x_k) F(q_k, v_k, τ_k-1) (the rigid contact force
depends on the torque instantaneously). The scenario's sensor, input conditioning, torque
and joint limits (:mod:`.realism`, docs/sensing.md) sit between the plant and the law;
``f`` records the reading, ``f_true`` the true selected force.
"""

from __future__ import annotations

import copy
import dataclasses
import time
from collections.abc import Callable

import numpy as np
import pinocchio as pin

from ..exceptions import SimulationDiverged, VscForceError
from ..kernels import loop_kernels
from ..kernels.loop_kernels import RecordLayout
from .approach import CONTACT, ApproachRun
from .builders import robot_model_path
from .experiment import Experiment
from .realism import build_realism
from .results import SimulationResult


def _event_dict(event) -> dict:
    if dataclasses.is_dataclass(event):
        out = dataclasses.asdict(event)
    elif isinstance(event, dict):
        out = dict(event)
    else:  # pragma: no cover
        out = {"description": str(event)}
    return {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in out.items()}


# Per-sample sanity limits: a manipulator's contact point does not travel 10 m, nor its
# joints move at 1e3 rad/s, nor its contact force reach 1e7 N (the blow-ups seen
# before these limits reached 2e6 m and 1e11 N). Far above every built-in scenario (max |F| 60 N, |v| 3).
MAX_TRAVEL = 10.0  # [m]
MAX_SPEED = 1e3  # [rad/s or m/s]
MAX_FORCE = 1e7  # [N]
_TRAVEL2, _SPEED2, _FORCE2 = MAX_TRAVEL ** 2, MAX_SPEED ** 2, MAX_FORCE ** 2


def _sanity(experiment: Experiment, t: float, q, v, travel, F, phi) -> None:
    """Raise SimulationDiverged when one sample's state, force or |Φ| is out of bounds."""
    # Cheap first (the 2-norm bounds the largest entry; NaN fails): the exact test only
    # when it fails.
    if (travel.dot(travel) <= _TRAVEL2 and v.dot(v) <= _SPEED2 and F.dot(F) <= _FORCE2
            and phi.dot(phi) <= _TRAVEL2):
        return
    size = (float(np.linalg.norm(travel)), float(np.max(np.abs(v))),
            float(np.max(np.abs(F))), float(np.max(np.abs(phi))))
    if size[0] <= MAX_TRAVEL and size[1] <= MAX_SPEED and size[2] <= MAX_FORCE \
            and size[3] <= MAX_TRAVEL:
        return
    what = (f"contact point {size[0]:.3g} m from its start, |v| {size[1]:.3g}, |F| "
            f"{size[2]:.3g} N, |Phi| {size[3]:.3g}")
    raise SimulationDiverged(
        f"the simulation diverged at t = {t:.6g} s ({what}; limits {MAX_TRAVEL:g} m, "
        f"{MAX_SPEED:g}, {MAX_FORCE:g} N); {_divergence_hint(experiment)}",
        t, (t, np.array(q, copy=True), np.array(v, copy=True)))


def _divergence_hint(experiment: Experiment) -> str:
    """The scenario values most likely behind a blow-up, else the usual knobs."""
    data = experiment.scenario.data
    h = experiment.scenario.sample_time / experiment.scenario.substeps
    plant = data["plant"]
    hints = []
    omega = plant.get("baumgarte_frequency")
    if omega is not None and omega * h > 0.5:
        hints.append(f"plant.baumgarte_frequency = {omega:g} 1/s is too stiff for the RK4 "
                     f"step h = sample_time / substeps = {h:.3g} s (keep it below {0.5 / h:.3g})")
    gravity = data["robot"].get("gravity")
    if gravity is not None and float(np.linalg.norm(gravity)) > 100.0:
        hints.append(f"robot.gravity = {np.asarray(gravity).tolist()} m/s^2 is far beyond "
                     "Earth's 9.81")
    disturbance = experiment.plant.disturbance
    peak = None if disturbance is None else disturbance.peak()
    if peak is not None and float(np.max(np.abs(peak))) > 1e3:
        hints.append(f"plant.disturbance peaks at {float(np.max(np.abs(peak))):.3g} N or N m")
    pull = experiment.pull_warning()
    if pull:
        hints.append(pull)
    try:
        scaling = experiment.scaling_warning(experiment.bounds_report())
    except VscForceError:
        scaling = None
    if scaling:
        hints.append(scaling)
    if not hints:
        hints.append("reduce sample_time or increase substeps, lower the gains (Kp, Ks, Kf) "
                     "or the boundary layer, or check the estimated surfaces")
    return "likely cause: " + "; ".join(hints)


def _reader(experiment: Experiment, realism, model, data, frame_id: int):
    """The compiled reading of this run and the contact joint's placement it reads.

    Returns:
        (:class:`loop_kernels.Reading`, the joint's ``data.oMi`` entry), or None without
        the compiled loop kernels, when an estimated surface has no compiled form, or when
        the placement is not an eigenpy view (then the loop forms p, D̂ and T with
        Pinocchio and numpy).
    """
    if not loop_kernels.kernel.compiled:
        return None
    joint = data.oMi[model.frames[frame_id].parentJoint]
    if not (joint.rotation.flags.f_contiguous and joint.translation.flags.c_contiguous):
        return None
    try:
        return loop_kernels.Reading(experiment.controller.coordinates.surfaces,
                                    experiment.force_selection,
                                    model.frames[frame_id].placement.translation,
                                    realism.sensor is None), joint
    except ValueError:
        return None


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
    T_fixed = (selection.matrix(np.zeros((m, 3))) if selection.kind == "direction"
               else None)  # fixed world directions: T does not depend on the state
    pen_, phase_ = np.zeros((n, m)), np.full(n, CONTACT, dtype=np.int8)  # phase: 0 approach,
    realism = experiment.realism or build_realism(experiment)  # 1 settle, 2 contact
    read, step, advance = realism.read, realism.stage.step, realism.advance
    run = None if experiment.approach is None else ApproachRun(experiment.approach,
                                                               realism.stage)
    plant.reset(None if run is None else experiment.approach.q_start)
    realism.reset()  # resets the controller too
    q, v = (experiment.q0.copy(), experiment.v0.copy()) if run is None else run.start()
    f0, step = (experiment.f0, step) if run is None else (np.zeros(m), run.step)
    # The plant's forces at each sample without the checks and copies of dynamics(); each
    # sample's quantities go to one row of R in one call (kernels/loop_kernels.record),
    # the compiled step's log gathered from its work matrix (None: read ctrl.log / run.log).
    forces = getattr(plant, "sample", None) or plant.dynamics
    gather = None if run is not None else getattr(ctrl, "log_gather", lambda: None)()
    n_p = nv - m
    layout = RecordLayout((("q", nq), ("v", nv), ("tau", nv), ("f", m), ("p", 3), ("F", 3),
                           ("phi", m), ("lam", m), ("active", m), ("DT", 6 * m), ("r_p", n_p),
                           ("r_pd", n_p), ("e_p", n_p), ("e_f", m), ("f_d", m), ("s", nv),
                           ("phi_hat", m), ("eps", 1)))
    R, cols = np.empty((n, layout.width)), layout.cols
    W, widx = gather if gather is not None else (np.zeros((1, 1)), np.zeros(0, np.int64))
    log_cols = slice(layout.slices["r_p"].start, layout.width)
    loop_kernels.ensure_compiled()
    record = loop_kernels.record
    depth = getattr(plant, "penetration", None)  # compliant and MuJoCo engines
    tau = None
    p0 = robot.frame_position(q, frame_id)
    lim = np.array([_TRAVEL2, _SPEED2, _FORCE2, *p0])
    wall = time.perf_counter()
    every = max(1, n // 50)
    found = _reader(experiment, realism, model, data, frame_id)
    reader = None if found is None else found[0]
    if reader is not None:  # p, D̂, T and an ideal reading in one compiled call
        reading, work = loop_kernels.reading, reader.work
        Rj, tj, zero = found[1].rotation, found[1].translation, np.zeros(3)
        p, D_hat, T, DT = reader.p, reader.D, reader.T, reader.DT
        ideal = realism.sensor is None
    else:
        DT = np.empty(6 * m)  # D̂ and T for record()
    for k in range(n):
        t = k * Ts
        kinematics(model, data, q)
        if tau is not None:
            dyn = forces(t, q, v, tau)
        if reader is None:
            p = placement(model, data, frame_id).translation
            D_hat = jacobian(p)
            T = T_fixed if T_fixed is not None else selection_matrix(D_hat)
            f = np.asarray(f0, dtype=float) if tau is None else read(dyn.F, T, f0)
            DT[:3 * m], DT[3 * m:] = D_hat.ravel(), T.ravel()
        else:
            F_in = zero if tau is None else dyn.F
            try:
                code = reading(Rj, tj, F_in, work)
            except TypeError:  # an engine's force not a contiguous float64 vector
                code = reading(Rj, tj, np.ascontiguousarray(F_in, dtype=float), work)
            if code:
                jacobian(p)  # raises the surface's own InvalidSurface
            if tau is None:
                f = np.asarray(f0, dtype=float)
            else:
                f = reader.f.copy() if ideal else read(dyn.F, T, f0)
        tau = step(t, q, v, f)  # finite, or the controller raised (SingularJacobian)
        if k == 0:
            dyn = forces(t, q, v, tau)
        F, phi, active = dyn.F, dyn.phi, dyn.active
        if active.dtype != np.int64:
            active = active.astype(np.int64)
        try:
            insane = record(k, q, v, tau, f, p, F, phi, dyn.lam, active, DT, W, widx, R,
                            cols, lim)
        except TypeError:  # an engine's arrays not contiguous float64: convert once
            insane = record(k, *(np.ascontiguousarray(x, dtype=float) for x in (
                q, v, tau, f, p, F, phi, dyn.lam)), active, DT, W, widx, R, cols, lim)
        if insane:
            _sanity(experiment, t, q, v, p - p0, F, phi)
        if gather is None:
            log = ctrl.log if run is None else run.log
            R[k, log_cols] = np.concatenate((log.r_p, log.r_pd, log.e_p, log.e_f, log.f_d,
                                             log.s, log.phi_hat, [log.eps]))
        if depth is not None:
            pen_[k] = depth(q)
        if progress is not None and k % every == 0:
            progress(t, duration)
        if run is not None:
            phase_[k] = run.phase
            if run.finished:  # no contact within max_distance: the run ends here
                n = k + 1
        if k == n - 1:
            break
        q, v = advance(plant, t, q, v, tau, Ts, substeps, clipped=True)
    rec = layout.arrays(R, n)
    DTs = rec.pop("DT").reshape(n, 2, m, 3)
    D_hats, Ts_ = DTs[:, 0], DTs[:, 1]
    rec["active"] = rec["active"].astype(bool)
    rec["eps"] = rec["eps"][:, 0].copy()
    rec["f_true"] = (Ts_ @ rec["F"][:, :, None])[:, :, 0]  # T F, the true selected force
    rec["penetration"], rec["phase"] = pen_[:n], phase_[:n]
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
    info["urdf"] = experiment.urdf
    scenario = copy.deepcopy(sc.data)  # as run: a URDF path resolved (builders.robot_model_path)
    scenario["robot"]["model"] = robot_model_path(scenario["robot"]["model"], sc.base_dir)
    info.update(realism.summary())
    info["run_warnings"] = realism.warnings()
    if run is not None:
        info.update(run.summary(rec, [_event_dict(e) for e in plant.events]))
    return SimulationResult(arrays=rec, events=[_event_dict(e) for e in plant.events],
                            scenario=scenario, info=info,
                            boundary_layer=ctrl.gains.boundary_layer)
