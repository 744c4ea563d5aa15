"""From a scenario document to the objects of one experiment.

:func:`build_experiment` turns a :class:`~vsc_force.scenario.Scenario` into an
:class:`Experiment`: the true robot and surfaces in a :class:`~vsc_force.plant.Plant`, the
controller with its estimated model and surfaces, the trajectories, the initial state on
the true surface, and the robust bounds (configured and/or computed from the
``[uncertainty]`` box, Remark 1). :meth:`Experiment.check` gives the paper's a-priori
verdicts (Eq. 20, Eq. 26, Theorem 2) without simulating.

The start: ``initial.q`` names joint values (the others neutral); Ψ is the scenario's
``controller.coordinates`` or, for ``"default"``, the arm default of
:func:`~vsc_force.model.default_psi.default_coordinates` built at that guess on the estimated
model and surfaces. The guess is projected onto the true surfaces by Newton's method on
Eq. (6), holding Ψ at its value at the guess (``trajectory.position.origin = "start"``,
the trajectory then starts at the projected Ψ(q0)) or at r_pd(0) + e_p(0) (absolute).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..control.bounds import (
    BOUND_NAMES,
    BoundsReport,
    RobustBounds,
    WorldSample,
    compute_bounds,
    configuration_on_track,
)
from ..control.certificates import (
    ContactCertificate,
    ReachingCertificate,
    contact_certificate,
    reaching_certificate,
)
from ..control.controller import Gains, VscController
from ..control.kinds import build_scenario_controller
from ..control.sampling_checks import sampling_notes
from ..exceptions import AssumptionViolated, ScenarioError, VscForceError
from ..model.coordinates import ConstraintCoordinates
from ..model.disturbances import disturbance_from_spec
from ..model.forces import ForceSelection
from ..model.robot import Robot
from ..model.trajectories import Trajectory, trajectory_from_spec
from ..model.transformed import transformed_dynamics
from ..plant.compliant import contact_plant
from ..plant.front import Plant
from ..validation import shown
from .approach import ApproachPlan, build_approach
from .bounds_cache import cache_key
from .bounds_cache import load as load_bounds
from .bounds_cache import store as store_bounds
from .builders import (
    bounds_from,
    check_force_directions,
    check_independent,
    check_inertia,
    explained_singularity,
    force_selection,
    inertia_scales,
    key_context,
    load_base_robot,
    model_variant,
    project_start,
    psi_components,
    surface_stack,
    urdf_record,
    vector_of,
)
from .realism import Realism, build_realism
from .schema import Scenario
from .start_checks import start_failures, start_warnings
from .uncertainty import world_samples

# A Psi component whose equalizing scale (builders.inertia_scales) is outside
# [1/4, 4] is warned about; the defaults of the built-in scenarios give 0.59 to 1.29.
_SCALE_WARN = 4.0


@dataclass
class CheckReport:
    """A-priori analysis of an experiment (``vsc-force check``).

    Attributes:
        bounds_configured: Bounds given in ``[controller.bounds]`` (None when absent).
        bounds_computed: Bounds computed by Remark 1 from the uncertainty box.
        bounds_used: The bounds the controller uses.
        gamma_ok: Eq. (20): used γ < 1 and the computed γ does not exceed it.
        reaching: Reaching-time certificate (Eq. 26).
        contact: Theorem 2's verdict.
        report: Norms and extremes from the bound computation.
        warnings: Things a user should know (near-singular J_q, bounds below computed).
        coordinates: Labels of r = [Φ; Ψ] (the Ψ the controller tracks).
        failures: Assumptions that fail (Eq. 20, Theorem 1's bounds, a pull on a
            unilateral contact); ``vsc-force check`` exits with status 3 when there is one.
        start: The projected start: ``q`` (nq), contact ``point`` [m], ``psi`` = Ψ(q0).
    """

    bounds_configured: RobustBounds | None
    bounds_computed: RobustBounds
    bounds_used: RobustBounds
    gamma_ok: bool
    reaching: ReachingCertificate
    contact: ContactCertificate
    report: BoundsReport
    warnings: list[str] = field(default_factory=list)
    coordinates: list[str] = field(default_factory=list)
    failures: list[str] = field(default_factory=list)
    start: dict = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)  # sampling and sensor

    def as_dict(self) -> dict:
        """JSON document with the keys of ``vsc-force check --json``."""
        return {
            "coordinates": list(self.coordinates),
            "bounds_configured": (None if self.bounds_configured is None
                                  else self.bounds_configured.as_dict()),
            "bounds_computed": self.bounds_computed.as_dict(),
            "bounds_used": self.bounds_used.as_dict(),
            "gamma_ok": bool(self.gamma_ok),
            "reaching_time_bound": self.reaching.t_r,
            "reaching": self.reaching.as_dict(),
            "contact_certificate": self.contact.as_dict(),
            "analysis": {
                "k_r_min": self.report.k_r_min, "k_r_max": self.report.k_r_max,
                "norm_M_hat": self.report.norm_M_hat, "norm_C_hat": self.report.norm_C_hat,
                "norm_g_hat": self.report.norm_g_hat, "norm_B_hat": self.report.norm_B_hat,
                "norm_C": self.report.norm_C,
                "worst_condition": self.report.worst_condition,
                "worst_condition_time": self.report.worst_condition_time,
                "world_samples": self.report.n_world_samples,
                "time_samples": self.report.n_time_samples,
            },
            "warnings": list(self.warnings),
            "failures": list(self.failures),
            "start": {k: np.asarray(v).tolist() for k, v in self.start.items()},
            "notes": list(self.notes),
        }


@dataclass
class Experiment:
    """Everything one run needs, built from a scenario.

    Attributes:
        scenario: The scenario document.
        robot: The true robot model (the plant's).
        robot_hat: The controller's estimated robot model.
        coordinates: Constraint coordinates on the true model and surfaces.
        coordinates_hat: Constraint coordinates on the estimated model and surfaces (Ĵ_q).
        plant: The true constrained robot.
        controller: The controller a loop calls: the law behind the input conditioning and
            the torque limits (:class:`~vsc_force.control.conditioning.
            ConditionedController`, the stage :func:`~vsc_force.scenarios.simulate` runs).
        law: The bare law inside it (``controller.controller``).
        force_selection: The force reading's selection T.
        position_trajectory: r_pd(t).
        force_trajectory: f_d(t) [N].
        q0: Initial configuration on the true surfaces.
        v0: Initial velocity, consistent with the constraints.
        f0: First force reading [N].
        e_p0: Initial position error.
        worlds: World samples of the uncertainty box (plus the nominal).
        bounds_configured: The bounds of ``controller.bounds`` (None: computed).
        urdf: The robot's URDF as loaded: resolved ``path`` and ``sha256`` (None for a
            named robot of example-robot-data).
    """

    scenario: Scenario
    robot: Robot
    robot_hat: Robot
    coordinates: ConstraintCoordinates
    coordinates_hat: ConstraintCoordinates
    plant: Plant
    controller: VscController
    force_selection: ForceSelection
    position_trajectory: Trajectory
    force_trajectory: Trajectory
    q0: np.ndarray
    v0: np.ndarray
    f0: np.ndarray
    e_p0: np.ndarray
    worlds: list[WorldSample]
    bounds_configured: RobustBounds | None
    urdf: dict | None = None
    realism: Realism | None = None  # sensor, conditioning, actuators
    approach: ApproachPlan | None = None  # [approach]
    law: VscController | None = None
    bounds_time: float = 0.0  # [s] spent on the bounds (bounds_report)
    bounds_cached: bool = False  # the bounds came from the disk cache
    _report: BoundsReport | None = None
    _check: CheckReport | None = None

    @property
    def m(self) -> int:
        """Number of constraints."""
        return self.coordinates.m

    @property
    def frame(self) -> str:
        """Contact frame name."""
        return self.coordinates.frame

    def analysis_times(self) -> np.ndarray:
        """Trajectory sample times for the bounds and certificates [s]."""
        n = int(self.scenario.data["analysis"]["time_samples"])
        return np.linspace(0.0, self.scenario.duration, n)

    def bounds_report(self) -> BoundsReport:
        """Bounds computed by Remark 1 over the world samples (cached in memory and on disk).

        The disk cache (:mod:`.bounds_cache`) is keyed by the scenario's content, its URDF
        and the code; :attr:`bounds_time` is the time spent here [s] (0 from the cache).
        """
        if self._report is None:
            track = np.array([self.position_trajectory(float(t))[0]
                              for t in self.analysis_times()])  # a CSV's content too
            key = cache_key(self.scenario.data, self.urdf, track.tobytes())
            start = time.perf_counter()
            self._report = load_bounds(key)
            if self._report is not None:
                self.bounds_time, self.bounds_cached = time.perf_counter() - start, True
                return self._report
            m = self.m
            st = self.coordinates.evaluate(self.q0, self.v0, check=False)
            extra = [(st.r[m:], st.r_dot[m:])]
            where = "uncertainty" if self.scenario.data["uncertainty"] else \
                "controller.coordinates"
            with key_context(where), \
                    explained_singularity(self.robot_hat, self.frame, self.q0, where):
                self._report = compute_bounds(
                    self.worlds, self.coordinates_hat, self.force_selection,
                    self.position_trajectory, self.analysis_times(), self.q0,
                    extra_points=extra)
            self.bounds_time, self.bounds_cached = time.perf_counter() - start, False
            store_bounds(key, self._report)
        return self._report

    def initial_switching(self) -> np.ndarray:
        """s(0) of Eq. (21) at the initial state (∫e_f = 0)."""
        m = self.m
        st = self.coordinates_hat.evaluate(self.q0, self.v0, check=False)
        r_pd, dr_pd, _ = self.position_trajectory(0.0)
        Kp = self.controller.gains.Kp
        return np.concatenate([np.zeros(m), (st.r_dot[m:] - dr_pd) + Kp * (st.r[m:] - r_pd)])

    def check(self) -> CheckReport:
        """The paper's a-priori verdicts: Eq. (20), Eq. (26), Theorem 2 (cached)."""
        if self._check is not None:
            return self._check
        report = self.bounds_report()
        used = self.controller.bounds
        notes: list[str] = []
        failures: list[str] = []
        computed = report.bounds
        gamma_ok = used.gamma < 1.0 and computed.gamma <= used.gamma + 1e-9
        if computed.gamma >= 1.0:
            failures.append(f"computed gamma = {computed.gamma:.4g} >= 1: Eq. (20) fails for "
                            "the uncertainty box")
        elif not gamma_ok:
            failures.append(f"configured gamma = {used.gamma:.4g} is below the computed "
                            f"{computed.gamma:.4g}: Eq. (20) is not guaranteed")
        if self.bounds_configured is not None:
            for name in BOUND_NAMES:
                c, u = getattr(computed, name), getattr(self.bounds_configured, name)
                if name != "gamma" and c > u * (1 + 1e-6) + 1e-9:
                    failures.append(f"configured {name} = {u:.4g} is below the computed "
                                    f"{c:.4g}: Theorem 1 is not guaranteed")
        pull = self.pull_warning()
        if pull:
            failures.append(pull)
        failures += start_failures(self)
        notes += start_warnings(self)
        scaling = self.scaling_warning(report)
        if scaling:
            notes.append(scaling)
        limit = float(self.scenario.data["analysis"]["warn_condition"])
        if report.worst_condition > limit:
            notes.append(self._condition_warning(report, limit))
        sampling_warnings, sampling_info = sampling_notes(self)
        notes += sampling_warnings
        s0 = self.initial_switching()
        st = self.coordinates.evaluate(self.q0, self.v0, check=False)
        M_r0 = transformed_dynamics(st).M
        gains: Gains = self.controller.gains
        reaching = reaching_certificate(report, gains, s0, M_r0)
        contact = contact_certificate(
            report, used, gains, reaching, self.position_trajectory, self.force_trajectory,
            np.linspace(0.0, self.scenario.duration, 401), float(np.linalg.norm(self.e_p0)))
        self._check = CheckReport(bounds_configured=self.bounds_configured,
                                  bounds_computed=computed, bounds_used=used,
                                  gamma_ok=bool(gamma_ok), reaching=reaching, contact=contact,
                                  report=report, warnings=notes,
                                  coordinates=self.coordinates_hat.labels(),
                                  failures=failures, start=self.start(),
                                  notes=sampling_info)
        return self._check

    def start(self) -> dict:
        """The projected start: configuration q0, contact point [m] and Ψ(q0)."""
        p = self.robot.frame_position(self.q0, self.coordinates.frame_id)
        psi = self.coordinates.value(self.q0)[self.m:]
        return {"q": self.q0.copy(), "point": p, "psi": psi}

    def pull_warning(self) -> str | None:
        """Why f_d cannot be held, when it asks a unilateral contact to pull (λ_d < 0).

        The desired multipliers are λ_d = (T L̂)⁻¹ f_d (L̂ = D̂ᵀ at the start contact point,
        Eq. 4); λ_i > 0 is a push. They are checked at the analysis times.
        """
        if not self.scenario.data["plant"]["unilateral"]:
            return None
        p = self.robot.frame_position(self.q0, self.coordinates.frame_id)
        D_hat = self.coordinates_hat.surfaces.jacobian(p)
        TL = self.force_selection.matrix(D_hat) @ D_hat.T
        for t in self.analysis_times():
            f_d = np.asarray(self.force_trajectory(float(t))[0], dtype=float)
            lam = np.linalg.solve(TL, f_d)
            if np.any(lam < 0.0):
                i = int(np.argmin(lam))
                cause = ("f_d < 0" if f_d[i] < 0 else
                         "controller.force.direction points away from the surface, so f_d > 0")
                return (f"{cause} cannot be held on a unilateral contact: at t = {t:.3g} s "
                        f"f_d = {shown(np.round(f_d, 4))} N asks constraint {i} to pull "
                        f"(lambda_d = {lam[i]:.4g}); give f_d > 0 (a push) or set "
                        "plant.unilateral = false")
        return None

    def scaling_warning(self, report: BoundsReport) -> str | None:
        """Names the Ψ component whose effective inertia is far from the others'."""
        psi = self.coordinates_hat.psi
        try:
            k = inertia_scales(self.robot_hat, self.frame, self.coordinates_hat.surfaces,
                               psi, self.q0)
        except VscForceError:
            return None
        i = int(np.argmax(np.abs(np.log(k))))
        if 1.0 / _SCALE_WARN <= k[i] <= _SCALE_WARN:
            return None
        new = psi[i].scale * k[i]
        return (f"M^(r) is badly conditioned: k_r'' / k_r' = {report.k_r_max:.4g} / "
                f"{report.k_r_min:.4g} = {report.k_r_max / report.k_r_min:.3g}; Psi component "
                f"{i} ({psi[i].describe()}) has an effective inertia {k[i] ** 2:.3g} times the "
                f"others'; set controller.coordinates.{i}.scale = {new:.3g} (or omit scale "
                "with coordinate_scaling = \"inertia\")")

    def _condition_warning(self, report: BoundsReport, limit: float) -> str:
        """Where along the desired trajectory J_q comes closest to singular."""
        t = report.worst_condition_time
        r_pd = self.position_trajectory(t)[0]
        where = f"t = {t:.3g} s, Psi_d = {np.round(r_pd, 4).tolist()}"
        try:
            q = configuration_on_track(self.coordinates, r_pd, self.q0)
            p = self.robot.frame_position(q, self.coordinates.frame_id)
            where += (f", contact point {np.round(p, 4).tolist()} m, q = "
                      f"{np.round(q, 3).tolist()}")
        except VscForceError:
            pass
        return (f"J_q is close to singular along the desired trajectory: worst condition "
                f"number {report.worst_condition:.3g} (warned above analysis.warn_condition "
                f"= {limit:g}) at {where}; move the start configuration or the trajectory "
                "away from the singularity, or choose other Psi components")


ENGINES = ("rigid", "mujoco")


def _engine_plant(spec, robot, frame, surfaces, disturbance, scenario, q0):
    """The plant of ``plant.engine`` other than the rigid one (built after q0 is known)."""
    if spec["engine"] not in ENGINES:
        raise ScenarioError(f"plant.engine must be one of {list(ENGINES)}, got "
                            f"{spec['engine']!r}")
    contact = spec.get("contact") or {}
    if isinstance(contact, dict) and contact.get("kind", "rigid") != "rigid":
        raise ScenarioError(f"plant.contact.kind = {contact.get('kind')!r} is not used by "
                            "plant.engine = \"mujoco\" (its contact is set by plant.mujoco: "
                            "solref, solimp); use kind = \"rigid\" with MuJoCo, or the "
                            "\"rigid\" engine for a compliant wall")
    from ..plant.mujoco_plant import build_mujoco_plant

    with key_context("plant"):
        return build_mujoco_plant(spec, robot, frame, surfaces, disturbance,
                                  scenario.sample_time, scenario.substeps, q0)


def build_experiment(scenario: Scenario, base_robot: Robot | None = None) -> Experiment:
    """Build all the objects of a scenario.

    ``base_robot`` is the robot ``[robot]`` loads, when the caller has it already (a
    campaign loads it once per worker); the result is the same as without it.

    Raises:
        ScenarioError: Any invalid entry, with its key path.
        AssumptionViolated: γ ≥ 1 (Eq. 20).
    """
    data = scenario.data
    base = load_base_robot(data, scenario.base_dir) if base_robot is None else base_robot
    frame = data["robot"]["contact_frame"]
    with key_context("robot.contact_frame"):
        base.frame_id(frame)
    robot = model_variant(base, data["plant"], frame, "plant")
    robot_hat = model_variant(base, data["controller"], frame, "controller")
    true_surfaces = surface_stack(data["plant"]["surfaces"], "plant.surfaces",
                                  scenario.base_dir)
    hat_surfaces = surface_stack(data["controller"]["surfaces"], "controller.surfaces",
                                 scenario.base_dir)
    m, nv = true_surfaces.m, base.nv
    if nv <= m:
        locked = data["robot"].get("locked_joints") or []
        raise ScenarioError(f"robot{'.locked_joints' if locked else '.model'}: the robot has "
                            f"nv = {nv} joint(s) for m = {m} constraint(s), so no motion "
                            f"coordinate is left (nv - m = {nv - m}, Eq. 6)"
                            + (f" after locking {locked}; lock fewer joints" if locked
                               else "; use a robot with more joints or fewer surfaces"))
    if hat_surfaces.m != m:
        raise ScenarioError(f"controller.surfaces: the controller estimates {hat_surfaces.m} "
                            f"surface(s) but the plant has m = {m}")
    init = data["initial"]
    with key_context("initial.q"):
        q_guess = base.configuration(init.get("q") or {})
    p_guess = base.frame_position(q_guess, frame)
    check_inertia(robot, q_guess, "plant (robot.model and plant.link_masses)")
    check_inertia(robot_hat, q_guess, "controller (robot.model and controller.link_masses)")
    check_independent(hat_surfaces, p_guess, "controller.surfaces")
    check_independent(true_surfaces, p_guess, "plant.surfaces")
    ctrl = data["controller"]
    psi = psi_components(ctrl, robot_hat, frame, hat_surfaces, q_guess)
    max_condition = float(data["analysis"]["max_condition"])
    with key_context("controller.coordinates"), \
            explained_singularity(robot_hat, frame, q_guess, "controller.coordinates"):
        coords = ConstraintCoordinates(robot, frame, true_surfaces, psi, max_condition)
        coords_hat = ConstraintCoordinates(robot_hat, frame, hat_surfaces, psi, max_condition)
    plant_spec = data["plant"]
    with key_context("plant.disturbance"):
        disturbance = disturbance_from_spec(plant_spec["disturbance"], nv)
    plant_options = {k: float(plant_spec[k]) for k in (
        "baumgarte_damping", "baumgarte_frequency", "sliding_regularization", "max_residual")
        if k in plant_spec}
    with key_context("plant"):
        plant = Plant(robot, frame, true_surfaces, friction=float(plant_spec["friction"]),
                      disturbance=disturbance, unilateral=bool(plant_spec["unilateral"]),
                      **plant_options)
        plant = contact_plant(plant_spec.get("contact"), plant)
    selection = force_selection(data["controller"]["force"], m)
    check_force_directions(selection, hat_surfaces.jacobian(p_guess))

    traj = data["trajectory"]
    with key_context("trajectory.position"):
        position = trajectory_from_spec(traj["position"], nv - m, "trajectory",
                                        scenario.base_dir)
    with key_context("trajectory.force"):
        force = trajectory_from_spec(traj["force"], m, "trajectory", scenario.base_dir)
    if traj["force"].get("origin", "absolute") != "absolute":
        raise ScenarioError("trajectory.force.origin: a force trajectory is absolute [N]; "
                            f"only 'absolute' is valid, got {traj['force'].get('origin')!r}")

    e_p0 = vector_of(init.get("position_error", [0.0] * (nv - m)), "initial.position_error",
                   nv - m)
    de_p0 = vector_of(init.get("velocity_error", [0.0] * (nv - m)), "initial.velocity_error",
                    nv - m)
    origin = traj["position"].get("origin", "absolute")
    if origin == "start":
        with key_context("initial.q"):
            psi_guess = coords.evaluate(q_guess, np.zeros(nv), check=False).r[m:]
        q_guess = project_start(coords, psi_guess, q_guess, "initial.q")
        psi_start = coords.evaluate(q_guess, np.zeros(nv), check=False).r[m:]
        position = position.shifted(psi_start - position(0.0)[0])
    elif origin != "absolute":
        raise ScenarioError("trajectory.position.origin: must be 'absolute' or 'start', got "
                            f"{origin!r}")
    r_pd0, dr_pd0, _ = position(0.0)
    q0 = project_start(coords, r_pd0 + e_p0, q_guess, "initial")
    with key_context("initial"), explained_singularity(robot, frame, q0, "initial"):
        st0 = coords.evaluate(q0, np.zeros(nv))
        v0 = np.linalg.solve(st0.Jq, np.concatenate([np.zeros(m), dr_pd0 + de_p0]))
        coords_hat.evaluate(q0, v0)
    if plant_spec["engine"] != "rigid":
        plant = _engine_plant(plant_spec, robot, frame, true_surfaces, disturbance, scenario, q0)
    f0 = (vector_of(init["force"], "initial.force", m) if "force" in init
          else np.asarray(force(0.0)[0], dtype=float))

    with key_context("controller"):
        gains = Gains.build(m, nv, ctrl["Kf"], ctrl["Kp"], ctrl["Ks"], ctrl["eps1"],
                            ctrl["boundary_layer"])
    configured = bounds_from(ctrl.get("bounds"))
    worlds = world_samples(data, base, frame, psi, max_condition,
                            robot.frame_position(q0, frame), base_dir=scenario.base_dir)
    experiment = Experiment(
        scenario=scenario, robot=robot, robot_hat=robot_hat, coordinates=coords,
        coordinates_hat=coords_hat, plant=plant, controller=None,  # type: ignore[arg-type]
        force_selection=selection, position_trajectory=position, force_trajectory=force,
        q0=q0, v0=v0, f0=f0, e_p0=e_p0, worlds=worlds, bounds_configured=configured,
        urdf=urdf_record(base))
    if configured is None:
        used = experiment.bounds_report().bounds
        if used.gamma >= 1.0:
            raise AssumptionViolated(
                f"computed gamma = {used.gamma:.4g} violates Eq. (20) (gamma < 1): the "
                "estimated surfaces are too far from the uncertainty box; improve the "
                "estimate or narrow [uncertainty]")
    else:
        used = configured
    with key_context("controller"):
        experiment.controller = build_scenario_controller(ctrl, coords_hat, selection, gains,
                                                          used, position, force, q0)
    experiment.law = experiment.controller
    experiment.realism = build_realism(experiment)
    experiment.controller = experiment.realism.stage
    experiment.approach = build_approach(experiment)
    return experiment
