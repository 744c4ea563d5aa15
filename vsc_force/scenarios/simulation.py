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

from ..exceptions import SimulationDiverged, VscForceError
from ..plant.actuators import saturation_fraction
from .builders import robot_model_path
from .experiment import Experiment
from .realism import build_realism
from .results import SimulationResult
from .stages import Recorder, control_stage, reading_stage


def _event_dict(event) -> dict:
    if dataclasses.is_dataclass(event):
        out = dataclasses.asdict(event)
    elif isinstance(event, dict):
        out = dict(event)
    else:  # pragma: no cover
        out = {"description": str(event)}
    return {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in out.items()}


# Per-sample sanity limits: a manipulator's contact point does not travel 10 m, nor its
# joints move at 1e3 rad/s, nor its contact force reach 1e7 N (the blow-ups seen before
# these limits reached 2e6 m and 1e11 N). Far above every built-in scenario (max |F| 60 N,
# |v| 3).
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


def simulate(experiment: Experiment, duration: float | None = None,
             progress: Callable[[float, float], None] | None = None,
             analyse: bool = True) -> SimulationResult:
    """Run the closed loop of an experiment: plant, reading, control, record, integrate.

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
    sc, plant, robot = experiment.scenario, experiment.plant, experiment.robot
    Ts, substeps = sc.sample_time, sc.substeps
    duration = sc.duration if duration is None else float(duration)
    n = int(np.floor(duration / Ts + 1e-9)) + 1
    realism = experiment.realism or build_realism(experiment)
    control, run = control_stage(experiment, realism)  # the approach's phases, or the law
    plant.reset(None if run is None else experiment.approach.q_start)
    realism.reset()  # resets the controller too
    q, v = (experiment.q0.copy(), experiment.v0.copy()) if run is None else run.start()
    f0 = experiment.f0 if run is None else np.zeros(experiment.m)  # free space: no force
    read = reading_stage(experiment, realism, robot.model, experiment.coordinates.frame_id, f0)
    record = Recorder(experiment, n, run, robot.frame_position(q, experiment.coordinates.frame_id),
                      (_TRAVEL2, _SPEED2, _FORCE2),
                      lambda *a: _sanity(experiment, *a), progress, duration)
    sample, integrate = plant.sample, realism.advance
    tau, wall = None, time.perf_counter()
    for k in range(n):
        t = k * Ts
        dyn = None if tau is None else sample(t, q, v, tau)  # the force under the held τ
        f = read(q, None if dyn is None else dyn.F)  # p, D̂, T and the reading f = T F
        tau = control(t, q, v, f)  # conditioning, the law, the torque limits
        if dyn is None:  # the first sample: the force under the first torque
            dyn = sample(t, q, v, tau)
        if record(k, t, q, v, tau, f, read, dyn):
            break
        q, v = integrate(plant, t, q, v, tau, Ts, substeps, clipped=True)
    wall = time.perf_counter() - wall
    if progress is not None:
        progress(duration, duration)
    return _result(experiment, record.arrays(Ts), realism, run, wall, analyse)


def _result(experiment: Experiment, rec: dict, realism, run, wall: float,
            analyse: bool) -> SimulationResult:
    """The result of a run: its arrays, events, the scenario as run and the run facts."""
    sc, ctrl, plant = experiment.scenario, experiment.controller, experiment.plant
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
    # The recorded τ is the controller's output after the conditioning stage clipped it:
    # the fraction of clipped samples is the stage's count (torque_saturated_fraction).
    info["torque_saturation"] = info.get("torque_saturated_fraction",
                                         saturation_fraction(rec["tau"],
                                                             realism.torque_limits))
    info["run_warnings"] = realism.warnings()
    if run is not None:
        info.update(run.summary(rec, [_event_dict(e) for e in plant.events]))
    return SimulationResult(arrays=rec, events=[_event_dict(e) for e in plant.events],
                            scenario=scenario, info=info,
                            boundary_layer=ctrl.gains.boundary_layer)
