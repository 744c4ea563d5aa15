"""From a scenario document to the objects of one experiment.

:func:`build_experiment` turns a :class:`~vsc_force.scenario.Scenario` into an
:class:`Experiment`: the true robot and surfaces in a :class:`~vsc_force.plant.Plant`, the
controller with its estimated model and surfaces, the trajectories, the initial state on
the true surface, and the robust bounds (configured and/or computed from the
``[uncertainty]`` box, Remark 1). :meth:`Experiment.check` gives the paper's a-priori
verdicts (Eq. 20, Eq. 26, Theorem 2) without simulating.

The start: ``initial.q`` names joint values (the others neutral); Ψ is the scenario's
``controller.coordinates`` or, for ``"default"``, the arm default of
:func:`~vsc_force.coordinates.default_coordinates` built at that guess on the estimated
model and surfaces. The guess is projected onto the true surfaces by Newton's method on
Eq. (6), holding Ψ at its value at the guess (``trajectory.position.origin = "start"``,
the trajectory then starts at the projected Ψ(q0)) or at r_pd(0) + e_p(0) (absolute).
"""

from __future__ import annotations

import contextlib
import copy
import itertools
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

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
from ..exceptions import AssumptionViolated, ScenarioError, VscForceError
from ..model.coordinates import (
    ConstraintCoordinates,
    Coordinate,
    coordinate_from_spec,
    default_coordinates,
)
from ..model.disturbances import disturbance_from_spec
from ..model.forces import ForceSelection
from ..model.robot import Robot
from ..model.surfaces import MOTION_KEYS, SurfaceStack, surface_from_spec
from ..model.trajectories import Trajectory, trajectory_from_spec
from ..model.transformed import transformed_dynamics
from ..plant.front import Plant
from .schema import Scenario


def _context(key: str):
    """Re-raise library errors raised while building ``key`` with the key in front."""

    class _Ctx:
        def __enter__(self):
            return self

        def __exit__(self, exc_type, exc, tb):
            if exc is None or isinstance(exc, ScenarioError):
                return False
            if isinstance(exc, VscForceError):
                raise ScenarioError(f"{key}: {exc}") from exc
            if isinstance(exc, (TypeError, ValueError, KeyError, IndexError)):
                raise ScenarioError(f"{key}: invalid value ({exc})") from exc
            return False

    return _Ctx()


def _vector(value, key: str, dim: int) -> np.ndarray:
    arr = np.array(value if isinstance(value, list) else [value], dtype=float)
    if arr.size == 1 and dim > 1:
        arr = np.full(dim, arr[0])
    if arr.size != dim:
        raise ScenarioError(f"{key}: expected length {dim}, got {arr.size} ({value!r})")
    return arr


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
        controller: The controller.
        force_selection: The force reading's selection T.
        position_trajectory: r_pd(t).
        force_trajectory: f_d(t) [N].
        q0: Initial configuration on the true surfaces.
        v0: Initial velocity, consistent with the constraints.
        f0: First force reading [N].
        e_p0: Initial position error.
        worlds: World samples of the uncertainty box (plus the nominal).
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
        """Bounds computed by Remark 1 over the world samples (cached)."""
        if self._report is None:
            m = self.m
            st = self.coordinates.evaluate(self.q0, self.v0, check=False)
            extra = [(st.r[m:], st.r_dot[m:])]
            with _context("uncertainty"):
                self._report = compute_bounds(
                    self.worlds, self.coordinates_hat, self.force_selection,
                    self.position_trajectory, self.analysis_times(), self.q0,
                    extra_points=extra)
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
        computed = report.bounds
        gamma_ok = used.gamma < 1.0 and computed.gamma <= used.gamma + 1e-9
        if computed.gamma >= 1.0:
            notes.append(f"computed gamma = {computed.gamma:.4g} >= 1: Eq. (20) fails for "
                         "the uncertainty box")
        if self.bounds_configured is not None:
            for name in BOUND_NAMES:
                c, u = getattr(computed, name), getattr(self.bounds_configured, name)
                if c > u * (1 + 1e-6) + 1e-9:
                    notes.append(f"configured {name} = {u:.4g} is below the computed "
                                 f"{c:.4g}: Theorem 1 is not guaranteed")
        limit = float(self.scenario.data["analysis"]["warn_condition"])
        if report.worst_condition > limit:
            notes.append(self._condition_warning(report, limit))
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
                                  coordinates=self.coordinates_hat.labels())
        return self._check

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


# ---------------------------------------------------------------------- builders
def _load_base_robot(data: Mapping) -> Robot:
    robot_spec = data["robot"]
    with _context("robot.model"):
        return Robot.load(robot_spec["model"], locked_joints=robot_spec["locked_joints"],
                          gravity=robot_spec.get("gravity"),
                          lock_configuration=robot_spec.get("locked_values") or None)


def _model_variant(base: Robot, section: Mapping, frame: str, key: str) -> Robot:
    with _context(f"{key}.link_masses"):
        payload = float(section.get("payload", 0.0))
        payload_frame = section.get("payload_frame") or frame
        return base.with_link_masses(section.get("link_masses") or {},
                                     section.get("link_mass_scale") or {},
                                     payload=payload, payload_frame=payload_frame)


def _surfaces(specs, key: str) -> SurfaceStack:
    if not specs:
        raise ScenarioError(f"{key}: at least one surface is needed")
    surfaces = []
    for i, spec in enumerate(specs):
        with _context(f"{key}.{i}"):
            surfaces.append(surface_from_spec(spec))
    with _context(key):
        return SurfaceStack(surfaces)


def _coordinates(specs, key: str) -> list[Coordinate]:
    out = []
    for i, spec in enumerate(specs):
        with _context(f"{key}.{i}"):
            out.append(coordinate_from_spec(spec))
    return out


_DEFAULT_PSI_KEYS = ("redundant_joints", "tangent")


def _psi(ctrl: Mapping, robot_hat: Robot, frame: str, surfaces: SurfaceStack,
         q_guess: np.ndarray) -> list[Coordinate]:
    """Ψ's components: the scenario's list, or the arm default built at the guess."""
    spec = ctrl["coordinates"]
    if spec != "default":
        for key in _DEFAULT_PSI_KEYS:
            if key in ctrl:
                raise ScenarioError(f"controller.{key}: applies only to the default Psi "
                                    "(controller.coordinates = \"default\" or omitted), but "
                                    "controller.coordinates lists the components")
        return _coordinates(spec, "controller.coordinates")
    with _context("controller.coordinates"):
        return default_coordinates(robot_hat, frame, surfaces, q_guess,
                                   redundant_joints=ctrl.get("redundant_joints"),
                                   tangent=ctrl.get("tangent"),
                                   scaling=ctrl.get("coordinate_scaling", "inertia"))


def _project_start(coords: ConstraintCoordinates, psi_target: np.ndarray,
                   q_guess: np.ndarray, key: str) -> np.ndarray:
    """The configuration on the true surfaces with Ψ = psi_target (Newton on Eq. 6).

    Raises:
        ScenarioError: Newton did not converge; says how far from the surfaces it got.
    """
    m = coords.m
    target = np.concatenate([np.zeros(m), np.asarray(psi_target, dtype=float)])
    with _context(key):
        start = _surface_distance(coords, q_guess)
        q, residual = coords.solve(target, q_guess, tol=1e-11, max_iterations=200)
    if residual < 1e-8:
        return q
    with _context(key):
        distance = _surface_distance(coords, q)
        psi_error = float(np.max(np.abs(coords.value(q)[m:] - target[m:])))
    raise ScenarioError(
        f"{key}: the initial guess cannot be projected onto the true surface(s): its contact "
        f"point starts {start:.3g} m from them and after 200 damped Newton steps on Eq. (6) "
        f"it is still {distance:.3g} m away (Psi off by {psi_error:.3g}); start the arm "
        "closer to the surface (initial.q) or move the surface within reach")


def _surface_distance(coords: ConstraintCoordinates, q: np.ndarray) -> float:
    """Largest |φ_i| / ‖∇φ_i‖ at the contact point [m]: a distance to the surfaces."""
    p = coords.robot.frame_position(q, coords.frame_id)
    phi = coords.surfaces.value(p)
    grad = np.linalg.norm(coords.surfaces.jacobian(p), axis=1)
    return float(np.max(np.abs(phi) / np.maximum(grad, 1e-300)))


def _check_independent(surfaces: SurfaceStack, p: np.ndarray, key: str) -> None:
    """Refuse m ≥ 2 surfaces whose normals are parallel near the contact point p."""
    if surfaces.m < 2:
        return
    with _context(key):
        with contextlib.suppress(VscForceError):  # if they do not meet, p's normals tell
            p = surfaces.closest_point(p)
        surfaces.check_independent(p, min_angle=np.radians(1.0))


def _force_selection(spec: Mapping, m: int) -> ForceSelection:
    with _context("controller.force"):
        kind = spec.get("kind", "normal")
        unknown = [k for k in spec if k not in ("kind", "direction")]
        if unknown:
            raise ScenarioError(f"controller.force: unknown key {unknown[0]!r}; valid keys are "
                                "['direction', 'kind']")
        if kind == "direction":
            if "direction" not in spec:
                raise ScenarioError("controller.force: kind 'direction' needs 'direction'")
            sel = ForceSelection.along(spec["direction"])
            if len(sel.directions) != m:
                raise ScenarioError(f"controller.force.direction: expected {m} direction(s) "
                                    f"(one per surface), got {len(sel.directions)}")
            return sel
        return ForceSelection(kind=kind)


def _bounds_from(spec: Mapping | None) -> RobustBounds | None:
    if not spec:
        return None
    missing = [n for n in BOUND_NAMES if n not in spec]
    if missing:
        raise ScenarioError(f"controller.bounds: missing {missing}; give all of "
                            f"{list(BOUND_NAMES)} or drop the table to compute them")
    bounds = RobustBounds(**{n: float(spec[n]) for n in BOUND_NAMES})
    with _context("controller.bounds"):
        bounds.check()
    return bounds


def _set_path(table: dict, path: str, value) -> None:
    parts = path.split(".")
    node: Any = table
    for i, part in enumerate(parts):
        last = i == len(parts) - 1
        if isinstance(node, list):
            if not part.lstrip("-").isdigit() or not -len(node) <= int(part) < len(node):
                raise ScenarioError(f"uncertainty: {path!r}: no index {part!r} in the plant")
            idx = int(part)
            if last:
                node[idx] = value
            else:
                node = node[idx]
        elif isinstance(node, dict):
            if part not in node:
                raise ScenarioError(f"uncertainty: {path!r} is not a parameter of [plant]; "
                                    f"the keys there are {sorted(node)}")
            if last:
                node[part] = value
            else:
                node = node[part]
        else:
            raise ScenarioError(f"uncertainty: {path!r} does not lead to a number")


def _get_path(table: Mapping, path: str):
    node: Any = table
    for part in path.split("."):
        if isinstance(node, list) and part.lstrip("-").isdigit() and \
                -len(node) <= int(part) < len(node):
            node = node[int(part)]
        elif isinstance(node, Mapping) and part in node:
            node = node[part]
        else:
            valid = sorted(node) if isinstance(node, Mapping) else []
            raise ScenarioError(f"uncertainty: {path!r} is not a parameter of [plant]"
                                + (f"; the keys there are {valid}" if valid else ""))
    return node


def _with_motion_default(plant: dict, path: str) -> None:
    """Give a surface the tilt/shift key ``path`` names (0) when its table lacks it."""
    parts = path.split(".")
    if len(parts) != 3 or parts[0] != "surfaces" or parts[2] not in MOTION_KEYS[::2]:
        return
    surfaces = plant.get("surfaces")
    if (isinstance(surfaces, list) and parts[1].isdigit() and int(parts[1]) < len(surfaces)
            and isinstance(surfaces[int(parts[1])], dict)):
        surfaces[int(parts[1])].setdefault(parts[2], 0.0)


def _uncertain_parameters(data: Mapping) -> list[tuple[str, float, float]]:
    params = []
    plant = copy.deepcopy(data["plant"])
    for raw_path, interval in data["uncertainty"].items():
        path = raw_path[len("plant."):] if raw_path.startswith("plant.") else raw_path
        _with_motion_default(plant, path)
        if path.startswith("link_masses.") or path.startswith("link_mass_scale."):
            table, link = path.split(".", 1)
            plant.setdefault(table, {})
            if link not in plant[table]:
                # A link mass not set in [plant] is the URDF's: allowed as a parameter.
                params.append((path, float(interval[0]), float(interval[1])))
                continue
        current = _get_path(plant, path)
        numeric = (isinstance(current, (int, float)) and not isinstance(current, bool)) or (
            isinstance(current, list) and all(isinstance(x, (int, float)) for x in current))
        if not numeric:
            raise ScenarioError(f"uncertainty.{raw_path}: the plant value {current!r} is not "
                                "numeric")
        params.append((path, float(interval[0]), float(interval[1])))
    return params


def _plant_variant(plant: Mapping, assignment: Mapping[str, float]) -> dict:
    out = copy.deepcopy(dict(plant))
    for path, value in assignment.items():
        table, _, link = path.partition(".")
        if table in ("link_masses", "link_mass_scale") and "." not in link:
            out.setdefault(table, {})[link] = value
            continue
        _with_motion_default(out, path)
        current = _get_path(out, path)
        if isinstance(current, list):
            value = [value] * len(current)
        _set_path(out, path, value)
    return out


def _world_samples(data: Mapping, base: Robot, frame: str, psi: list[Coordinate],
                   max_condition: float, p0: np.ndarray) -> list[WorldSample]:
    params = _uncertain_parameters(data)
    nv = base.nv
    assignments: list[dict[str, float]] = [{}]
    if params:
        limit = int(data["analysis"]["max_world_samples"])
        vertices = list(itertools.product(*[(lo, hi) for _, lo, hi in params]))
        if len(vertices) > limit:
            rng = np.random.default_rng(0)
            keep = rng.choice(len(vertices), size=limit, replace=False)
            vertices = [vertices[i] for i in sorted(keep)]
        centre = tuple(0.5 * (lo + hi) for _, lo, hi in params)
        for vertex in [*vertices, centre]:
            assignments.append({p[0]: float(x) for p, x in zip(params, vertex, strict=True)})
    worlds = []
    for assignment in assignments:
        plant = _plant_variant(data["plant"], assignment)
        label = ", ".join(f"{k}={v:g}" for k, v in assignment.items()) or "nominal"
        robot = _model_variant(base, plant, frame, "plant")
        surfaces = _surfaces(plant["surfaces"], "plant.surfaces")
        _check_independent(surfaces, p0, f"uncertainty (world sample {label})")
        with _context("uncertainty"):
            coords = ConstraintCoordinates(robot, frame, surfaces, psi, max_condition)
        with _context("plant.disturbance"):
            disturbance = disturbance_from_spec(plant["disturbance"], nv)
        peak = None if disturbance is None else disturbance.peak()
        if peak is None and disturbance is not None:
            raise ScenarioError("plant.disturbance: a disturbance without a known peak cannot "
                                "enter the computed bounds; give controller.bounds")
        friction = float(plant["friction"])
        if friction < 0:
            raise ScenarioError(f"uncertainty: friction {friction} is negative")
        worlds.append(WorldSample(coordinates=coords, friction=friction,
                                  disturbance_peak=peak, label=label))
    return worlds


def build_experiment(scenario: Scenario, base_robot: Robot | None = None) -> Experiment:
    """Build all the objects of a scenario.

    ``base_robot`` is the robot ``[robot]`` loads, when the caller has it already (a
    campaign loads it once per worker); the result is the same as without it.

    Raises:
        ScenarioError: Any invalid entry, with its key path.
        AssumptionViolated: γ ≥ 1 (Eq. 20).
    """
    data = scenario.data
    base = _load_base_robot(data) if base_robot is None else base_robot
    frame = data["robot"]["contact_frame"]
    with _context("robot.contact_frame"):
        base.frame_id(frame)
    robot = _model_variant(base, data["plant"], frame, "plant")
    robot_hat = _model_variant(base, data["controller"], frame, "controller")
    true_surfaces = _surfaces(data["plant"]["surfaces"], "plant.surfaces")
    hat_surfaces = _surfaces(data["controller"]["surfaces"], "controller.surfaces")
    m, nv = true_surfaces.m, base.nv
    if hat_surfaces.m != m:
        raise ScenarioError(f"controller.surfaces: the controller estimates {hat_surfaces.m} "
                            f"surface(s) but the plant has m = {m}")
    init = data["initial"]
    with _context("initial.q"):
        q_guess = base.configuration(init.get("q") or {})
    p_guess = base.frame_position(q_guess, frame)
    _check_independent(hat_surfaces, p_guess, "controller.surfaces")
    _check_independent(true_surfaces, p_guess, "plant.surfaces")
    ctrl = data["controller"]
    psi = _psi(ctrl, robot_hat, frame, hat_surfaces, q_guess)
    max_condition = float(data["analysis"]["max_condition"])
    with _context("controller.coordinates"):
        coords = ConstraintCoordinates(robot, frame, true_surfaces, psi, max_condition)
        coords_hat = ConstraintCoordinates(robot_hat, frame, hat_surfaces, psi, max_condition)
    plant_spec = data["plant"]
    with _context("plant.disturbance"):
        disturbance = disturbance_from_spec(plant_spec["disturbance"], nv)
    plant_options = {k: float(plant_spec[k]) for k in (
        "baumgarte_damping", "baumgarte_frequency", "sliding_regularization", "max_residual")
        if k in plant_spec}
    with _context("plant"):
        plant = Plant(robot, frame, true_surfaces, friction=float(plant_spec["friction"]),
                      disturbance=disturbance, unilateral=bool(plant_spec["unilateral"]),
                      **plant_options)
    selection = _force_selection(data["controller"]["force"], m)

    traj = data["trajectory"]
    with _context("trajectory.position"):
        position = trajectory_from_spec(traj["position"], nv - m, "trajectory",
                                        scenario.base_dir)
    with _context("trajectory.force"):
        force = trajectory_from_spec(traj["force"], m, "trajectory", scenario.base_dir)
    if traj["force"].get("origin", "absolute") != "absolute":
        raise ScenarioError("trajectory.force.origin: a force trajectory is absolute [N]; "
                            f"only 'absolute' is valid, got {traj['force'].get('origin')!r}")

    e_p0 = _vector(init.get("position_error", [0.0] * (nv - m)), "initial.position_error",
                   nv - m)
    de_p0 = _vector(init.get("velocity_error", [0.0] * (nv - m)), "initial.velocity_error",
                    nv - m)
    origin = traj["position"].get("origin", "absolute")
    if origin == "start":
        with _context("initial.q"):
            psi_guess = coords.evaluate(q_guess, np.zeros(nv), check=False).r[m:]
        q_guess = _project_start(coords, psi_guess, q_guess, "initial.q")
        psi_start = coords.evaluate(q_guess, np.zeros(nv), check=False).r[m:]
        position = position.shifted(psi_start - position(0.0)[0])
    elif origin != "absolute":
        raise ScenarioError("trajectory.position.origin: must be 'absolute' or 'start', got "
                            f"{origin!r}")
    r_pd0, dr_pd0, _ = position(0.0)
    q0 = _project_start(coords, r_pd0 + e_p0, q_guess, "initial")
    with _context("initial"):
        st0 = coords.evaluate(q0, np.zeros(nv))
        v0 = np.linalg.solve(st0.Jq, np.concatenate([np.zeros(m), dr_pd0 + de_p0]))
        coords_hat.evaluate(q0, v0)
    f0 = (_vector(init["force"], "initial.force", m) if "force" in init
          else np.asarray(force(0.0)[0], dtype=float))

    with _context("controller"):
        gains = Gains.build(m, nv, ctrl["Kf"], ctrl["Kp"], ctrl["Ks"], ctrl["eps1"],
                            ctrl["boundary_layer"])
    configured = _bounds_from(ctrl.get("bounds"))
    worlds = _world_samples(data, base, frame, psi, max_condition,
                            robot.frame_position(q0, frame))
    experiment = Experiment(
        scenario=scenario, robot=robot, robot_hat=robot_hat, coordinates=coords,
        coordinates_hat=coords_hat, plant=plant, controller=None,  # type: ignore[arg-type]
        force_selection=selection, position_trajectory=position, force_trajectory=force,
        q0=q0, v0=v0, f0=f0, e_p0=e_p0, worlds=worlds, bounds_configured=configured)
    if configured is None:
        used = experiment.bounds_report().bounds
        if used.gamma >= 1.0:
            raise AssumptionViolated(
                f"computed gamma = {used.gamma:.4g} violates Eq. (20) (gamma < 1): the "
                "estimated surfaces are too far from the uncertainty box; improve the "
                "estimate or narrow [uncertainty]")
    else:
        used = configured
    with _context("controller"):
        experiment.controller = VscController(coords_hat, selection, gains, used, position,
                                              force, kind=ctrl["kind"])
    return experiment
