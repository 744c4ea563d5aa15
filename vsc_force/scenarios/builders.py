"""Builders: from the tables of a scenario document to model objects.

Each builder reads one part of the document (robot, model variant, surfaces, Ψ, force
selection, bounds, start configuration) and raises :class:`ScenarioError` with the key
path in front when the part is invalid. :func:`vsc_force.scenarios.experiment.build_experiment`
composes them; the viewer uses the robot and surface builders.
"""

from __future__ import annotations

import contextlib
import copy
import hashlib
import os
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from ..control.bounds import BOUND_NAMES, RobustBounds
from ..exceptions import ScenarioError, SingularJacobian, VscForceError
from ..model.coordinates import (
    ConstraintCoordinates,
    Coordinate,
    PositionCoordinate,
    coordinate_from_spec,
)
from ..model.default_psi import COORDINATE_SCALINGS, default_coordinates
from ..model.forces import ForceSelection
from ..model.robot import Robot
from ..model.surfaces import SurfaceStack, surface_from_spec
from ..model.transformed import transformed_dynamics
from ..validation import check_kind_table, shown, vector


def key_context(key: str):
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


def vector_of(value, key: str, dim: int) -> np.ndarray:
    """A number (repeated ``dim`` times) or a list of ``dim`` numbers as a float vector."""
    arr = vector(value if isinstance(value, list) else [value], key, error=ScenarioError)
    if arr.size == 1 and dim > 1:
        arr = np.full(dim, arr[0])
    if arr.size != dim:
        raise ScenarioError(f"{key}: expected length {dim}, got {arr.size} ({shown(value)})")
    return arr


def robot_model_path(model: str, base_dir: Path | None) -> str:
    """``robot.model`` as :meth:`Robot.load` takes it: a URDF path resolved like CSV paths.

    A relative path ending in ``.urdf`` (or naming a file) is taken relative to the
    scenario file's folder ``base_dir``, never the current directory, so that a scenario
    loads the same robot wherever it is run from. Names (``"panda"``) pass unchanged.

    Raises:
        ScenarioError: A ``.urdf`` path whose file does not exist (says where it looked).
    """
    text = str(model)
    path = Path(text).expanduser()
    looks_like_file = text.endswith(".urdf") or "/" in text or os.sep in text
    if not path.is_absolute() and base_dir is not None:
        candidate = Path(base_dir) / path
        if candidate.is_file() or looks_like_file:
            path = candidate
    if looks_like_file and not path.is_file():
        raise ScenarioError(f"robot.model: URDF file not found: {text!r} (looked for "
                            f"{path.resolve()})")
    return str(path.resolve()) if path.is_file() else text


def urdf_record(robot: Robot) -> dict | None:
    """The URDF a robot was loaded from: resolved ``path`` and ``sha256`` of its content.

    None for an example-robot-data robot (its source is not one file).
    """
    path = Path(str(robot.source))
    if not path.is_file():
        return None
    return {"path": str(path.resolve()), "sha256": hashlib.sha256(path.read_bytes()).hexdigest()}


def load_base_robot(data: Mapping, base_dir: Path | None = None) -> Robot:
    """The robot of ``[robot]`` (before the link masses of plant or controller).

    Args:
        data: The scenario document.
        base_dir: Folder a relative URDF path is resolved against (the scenario's).

    Raises:
        ScenarioError: Unknown robot, missing URDF file, unknown locked joint, bad gravity.
    """
    robot_spec = data["robot"]
    model = robot_model_path(robot_spec["model"], base_dir)
    with key_context("robot.model"):
        robot = Robot.load(model, locked_joints=robot_spec["locked_joints"],
                           gravity=robot_spec.get("gravity"),
                           lock_configuration=robot_spec.get("locked_values") or None)
    locked = list(robot_spec.get("locked_joints") or [])
    for name in robot_spec.get("locked_values") or {}:
        if name not in locked:
            raise ScenarioError(f"robot.locked_values.{name}: not a locked joint; the locked "
                                f"joints are {locked} (robot.locked_joints)")
    return robot


def model_variant(base: Robot, section: Mapping, frame: str, key: str) -> Robot:
    """The robot with ``section``'s link masses, link mass scales and payload.

    Args:
        base: The robot of ``[robot]``.
        section: ``data["plant"]`` or ``data["controller"]``.
        frame: Contact frame, the default payload frame.
        key: ``"plant"`` or ``"controller"``, for messages.
    """
    robot = base
    masses, scales = section.get("link_masses") or {}, section.get("link_mass_scale") or {}
    if masses:
        with key_context(f"{key}.link_masses"):
            robot = robot.with_link_masses(masses)
    if scales:
        with key_context(f"{key}.link_mass_scale"):
            robot = robot.with_link_masses({}, scales)
    payload = float(section.get("payload", 0.0))
    payload_frame = section.get("payload_frame") or frame
    with key_context(f"{key}.payload_frame"):
        robot.frame_id(payload_frame)
    if payload:
        with key_context(f"{key}.payload"):
            robot = robot.with_link_masses(payload=payload, payload_frame=payload_frame)
    return robot


def _with_paths(spec, base_dir: Path | None):
    """A surface table whose file keys (``heights``, ``path``, nested in ``of``) are absolute.

    A relative file is looked for in ``base_dir``, then among the built-in scenarios' files
    (so that a saved result of a built-in scenario finds its heights from any folder).
    """
    if base_dir is None or not isinstance(spec, Mapping):
        return spec
    out = dict(spec)
    for name in ("heights", "path"):
        if isinstance(out.get(name), str) and not Path(out[name]).is_absolute():
            here, builtin = Path(base_dir) / out[name], Path(__file__).parent / out[name]
            out[name] = str(builtin if not here.exists() and builtin.exists() else here)
    if "of" in out:
        out["of"] = _with_paths(out["of"], base_dir)
    return out


def surface_stack(specs, key: str, base_dir: Path | None = None) -> SurfaceStack:
    """The surfaces of a list of surface tables (``plant.surfaces``, ``controller.surfaces``).

    File keys of freeform surfaces (a heightfield's ``heights``, a mesh's ``path``) are
    resolved against ``base_dir`` (the scenario file's folder).
    """
    if not specs:
        raise ScenarioError(f"{key}: at least one surface is needed")
    surfaces = []
    for i, spec in enumerate(specs):
        for name in ("normal", "axis", "tilt_axis", "shift_direction"):
            value = spec.get(name) if isinstance(spec, Mapping) else None
            if isinstance(value, list) and all(isinstance(x, int | float) for x in value):
                with np.errstate(all="ignore"):
                    norm = float(np.linalg.norm(np.asarray(value, dtype=float)))
                if np.all(np.isfinite(value)) and not np.isfinite(norm):
                    raise ScenarioError(f"{key}.{i}.{name}: {shown(value)} is too large (its "
                                        "norm overflows); give a direction of moderate size")
        with key_context(f"{key}.{i}"):
            surfaces.append(surface_from_spec(_with_paths(spec, base_dir)))
    with key_context(key):
        return SurfaceStack(surfaces)


def coordinate_list(specs, key: str) -> list[Coordinate]:
    """The Ψ components of a list of coordinate tables."""
    out = []
    for i, spec in enumerate(specs):
        with key_context(f"{key}.{i}"):
            out.append(coordinate_from_spec(spec))
    return out


_DEFAULT_PSI_KEYS = ("redundant_joints", "tangent")


def psi_components(ctrl: Mapping, robot_hat: Robot, frame: str, surfaces: SurfaceStack,
                   q_guess: np.ndarray) -> list[Coordinate]:
    """Ψ's components: the scenario's list, or the arm default built at the guess."""
    spec = ctrl["coordinates"]
    scaling = ctrl.get("coordinate_scaling", "inertia")
    if scaling not in COORDINATE_SCALINGS:
        raise ScenarioError(f"controller.coordinate_scaling: unknown scaling {scaling!r}; "
                            f"valid scalings are {list(COORDINATE_SCALINGS)}")
    if spec != "default":
        for key in _DEFAULT_PSI_KEYS:
            if key in ctrl:
                raise ScenarioError(f"controller.{key}: applies only to the default Psi "
                                    "(controller.coordinates = \"default\" or omitted), but "
                                    "controller.coordinates lists the components")
        psi = coordinate_list(spec, "controller.coordinates")
        if ctrl.get("coordinate_scaling", "inertia") == "inertia":
            unset = [i for i, item in enumerate(spec) if "scale" not in item
                     and not isinstance(psi[i], PositionCoordinate)]
            with key_context("controller.coordinates"), \
                    explained_singularity(robot_hat, frame, q_guess, "controller.coordinates"):
                ks = inertia_scales(robot_hat, frame, surfaces, psi, q_guess)
            for i in unset:
                psi[i] = copy.copy(psi[i])
                psi[i].scale = float(f"{ks[i]:.3g}")
        return psi
    with key_context("controller.coordinates"):
        return default_coordinates(robot_hat, frame, surfaces, q_guess,
                                   redundant_joints=ctrl.get("redundant_joints"),
                                   tangent=ctrl.get("tangent"),
                                   scaling=ctrl.get("coordinate_scaling", "inertia"))


def project_start(coords: ConstraintCoordinates, psi_target: np.ndarray,
                  q_guess: np.ndarray, key: str) -> np.ndarray:
    """The configuration on the true surfaces with Ψ = psi_target (Newton on Eq. 6).

    Raises:
        ScenarioError: Newton did not converge; says how far from the surfaces it got.
    """
    m = coords.m
    target = np.concatenate([np.zeros(m), np.asarray(psi_target, dtype=float)])
    with key_context(key):
        start = surface_distance(coords, q_guess)
        q, residual = coords.solve(target, q_guess, tol=1e-11, max_iterations=200)
    if residual < 1e-8:
        return q
    with key_context(key):
        distance = surface_distance(coords, q)
        psi_error = float(np.max(np.abs(coords.value(q)[m:] - target[m:])))
    raise ScenarioError(
        f"{key}: the initial guess cannot be projected onto the true surface(s): its contact "
        f"point starts {start:.3g} m from them and after 200 damped Newton steps on Eq. (6) "
        f"it is still {distance:.3g} m away (Psi off by {psi_error:.3g}); start the arm "
        "closer to the surface (initial.q) or move the surface within reach")


def surface_distance(coords: ConstraintCoordinates, q: np.ndarray) -> float:
    """Largest |φ_i| / ‖∇φ_i‖ at the contact point [m]: a distance to the surfaces."""
    p = coords.robot.frame_position(q, coords.frame_id)
    phi = coords.surfaces.value(p)
    grad = np.linalg.norm(coords.surfaces.jacobian(p), axis=1)
    return float(np.max(np.abs(phi) / np.maximum(grad, 1e-300)))


def check_independent(surfaces: SurfaceStack, p: np.ndarray, key: str) -> None:
    """Refuse m ≥ 2 surfaces whose normals are parallel near the contact point p."""
    if surfaces.m < 2:
        return
    with key_context(key):
        with contextlib.suppress(VscForceError):  # if they do not meet, p's normals tell
            p = surfaces.closest_point(p)
        surfaces.check_independent(p, min_angle=np.radians(1.0))


def force_selection(spec: Mapping, m: int) -> ForceSelection:
    """T of ``controller.force``: ``{kind = "normal"}`` or ``{kind = "direction", direction}``.

    Raises:
        ScenarioError: An unknown kind or key, ``direction`` without ``kind = "direction"``
            (it would silently measure along the normal), a non-finite or zero direction,
            or the wrong number of directions.
    """
    key = "controller.force"
    if "kind" not in spec and "direction" in spec:
        raise ScenarioError(f"{key}: 'direction' is given without kind; write "
                            "{ kind = \"direction\", direction = [...] } (kind \"normal\", "
                            "the default, measures along the estimated normals)")
    spec = {"kind": "normal", **spec}
    kind = check_kind_table(spec, "force selection", ("normal", "direction"),
                            {"normal": (), "direction": ("direction",)},
                            {"normal": (), "direction": ("direction",)}, ScenarioError)
    if kind == "normal":
        return ForceSelection(kind="normal")
    rows = spec["direction"]
    nested = isinstance(rows, list) and rows and all(isinstance(r, list) for r in rows)
    rows = rows if nested else [rows]
    checked = [vector(r, f"{key}.direction" + (f".{i}" if nested else ""), 3,
                      error=ScenarioError) for i, r in enumerate(rows)]
    for i, d in enumerate(checked):
        if np.linalg.norm(d) < 1e-12:
            raise ScenarioError(f"{key}.direction{f'.{i}' if nested else ''}: must be "
                                f"non-zero, got {d.tolist()}")
    if len(checked) != m:
        raise ScenarioError(f"{key}.direction: expected {m} direction(s) (one per "
                            f"surface), got {len(checked)}")
    with key_context(key):
        return ForceSelection.along([d.tolist() for d in checked])


def check_force_directions(selection: ForceSelection, D_hat: np.ndarray) -> None:
    """Refuse force directions (nearly) tangent to the estimated surfaces at the start.

    T L̂ (L̂ = D̂ᵀ) maps the contact multipliers to the reading f = T F; when a direction
    is within 5° of the tangent plane, T L̂ is (nearly) singular and the force is not
    observable along it.

    Raises:
        ScenarioError: The smallest singular value of T L̂ (unit rows) is below sin 5°.
    """
    if selection.kind != "direction":
        return
    units = D_hat / np.linalg.norm(D_hat, axis=1, keepdims=True)
    T = selection.matrix(D_hat)
    smallest = float(np.linalg.svd(T @ units.T, compute_uv=False).min())
    if smallest < np.sin(np.radians(5.0)):
        angle = float(np.degrees(np.arccos(np.clip(smallest, 0.0, 1.0))))
        raise ScenarioError(
            f"controller.force.direction: {shown(np.round(T, 4))} is {angle:.1f} deg from the "
            f"estimated surface normal(s) {shown(np.round(units, 4))} at the start: the "
            "contact force cannot be measured along a tangent direction (T L^ singular); "
            "give directions close to the normals or use kind = \"normal\"")


def bounds_from(spec: Mapping | None) -> RobustBounds | None:
    """The configured bounds of ``controller.bounds`` (None when the table is absent)."""
    if not spec:
        return None
    missing = [n for n in BOUND_NAMES if n not in spec]
    if missing:
        raise ScenarioError(f"controller.bounds: missing {missing}; give all of "
                            f"{list(BOUND_NAMES)} or drop the table to compute them")
    bounds = RobustBounds(**{n: float(spec[n]) for n in BOUND_NAMES})
    with key_context("controller.bounds"):
        bounds.check()
    return bounds


def singular_reason(robot: Robot, frame: str, q: np.ndarray) -> str:
    """Whether the robot's configuration or the choice of Ψ makes J_q singular at q.

    The robot's configuration is singular when its contact-frame Jacobian [J; J_ω]
    (6 x nv) loses rank (condition number of its min(6, nv) singular values above 1e6):
    then no choice of Ψ helps. Otherwise Ψ with Φ does not fix q (Eq. 8).
    """
    fid = robot.frame_id(frame)
    terms = robot.terms(q, np.zeros(robot.nv), fid, angular=True)
    sv = np.linalg.svd(np.vstack([terms.J, terms.J_ang]), compute_uv=False)
    sv = sv[:min(6, robot.nv)]
    cond = float(sv[0] / sv[-1]) if sv[-1] > 0 else np.inf
    if not cond <= 1e6:
        return (f"diagnosis: the robot's configuration is singular (its contact-frame "
                f"Jacobian has condition number {cond:.3g}: a stretched or folded arm), not "
                "the choice of Psi; move initial.q away from the singularity")
    return (f"diagnosis: the robot's configuration is regular (contact-frame Jacobian "
            f"condition number {cond:.3g}); the choice of Psi is singular there: choose "
            "Psi components independent of the surface normals")


def inertia_scales(robot: Robot, frame: str, surfaces: SurfaceStack,
                   psi: list[Coordinate], q: np.ndarray) -> np.ndarray:
    """The scale k_i = (m_i / m_ref)^½ of each Ψ component that equalizes its inertia.

    m_i = 1 / (M(r)⁻¹)_ii is the effective inertia of r_i, with M(r) = J_q⁻ᵀ M J_q⁻¹ of
    Eq. (10) (so M(r)⁻¹ = J_q M⁻¹ J_qᵀ), at q for Ψ as given (its scales included);
    m_ref [kg] is the mean of m_i over the position components of Ψ, or over the m normal
    directions when Ψ has none. Multiplying component i by k_i gives it the effective
    inertia m_ref, as the default Ψ does (``coordinate_scaling = "inertia"``).

    Returns:
        k (nv - m), one per Ψ component (1 for a component already at m_ref).
    """
    coords = ConstraintCoordinates(robot, frame, surfaces, psi)
    st = coords.evaluate(q, np.zeros(robot.nv))
    M_r = transformed_dynamics(st).M
    m_eff = 1.0 / np.diag(np.linalg.inv(M_r))
    m = coords.m
    ref = [m + i for i, c in enumerate(psi) if isinstance(c, PositionCoordinate)] or \
        list(range(m))
    m_ref = float(np.mean(m_eff[ref]))
    return np.sqrt(m_eff[m:] / m_ref)


@contextlib.contextmanager
def explained_singularity(robot: Robot, frame: str, q: np.ndarray, key: str):
    """Re-raise a :class:`SingularJacobian` under ``key`` with :func:`singular_reason`."""
    try:
        yield
    except SingularJacobian as err:
        raise ScenarioError(f"{key}: {err}; {singular_reason(robot, frame, q)}") from err


def check_inertia(robot: Robot, q: np.ndarray, key: str) -> None:
    """Refuse a robot whose joint-space inertia M(q) is singular (massless links).

    Raises:
        ScenarioError: cond(M(q)) > 1e12 or M(q) is not finite; names the joints whose
            diagonal entry of M is (nearly) zero: they move no mass or inertia.
    """
    M = robot.terms(q, np.zeros(robot.nv), robot.model.nframes - 1).M
    with np.errstate(all="ignore"):
        cond = float(np.linalg.cond(M)) if np.all(np.isfinite(M)) else np.inf
    if cond <= 1e12:
        return
    diag = np.abs(np.diag(M))
    idx = [i for i in range(robot.nv) if not diag[i] > 1e-9 * max(float(diag.max()), 1e-300)]
    names = [robot.joint_names[j - 1] for j in range(1, robot.model.njoints)
             if robot.model.joints[j].idx_v in idx]
    what = (f"joint(s) {names} move no mass or inertia" if names
            else f"its condition number is {cond:.3g}")
    raise ScenarioError(f"{key}: the joint-space inertia M(q) is singular ({what}); give the "
                        "links they carry a positive mass and inertia in the URDF (or via "
                        "link_masses)")
