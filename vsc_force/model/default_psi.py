"""The default Ψ(q) of an arm: tangential positions, RPY angles and redundant joints.

:func:`default_coordinates` builds, at a start configuration, the nv - m components of Ψ
that docs/arms.md describes (with their inertia scaling); the components themselves and
r = [Φ; Ψ] are in :mod:`vsc_force.model.coordinates`.
"""

from __future__ import annotations

import copy
import itertools
from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from ..exceptions import InvalidCoordinates
from .coordinates import (
    ConstraintCoordinates,
    Coordinate,
    JointCoordinate,
    PositionCoordinate,
    RpyCoordinate,
)
from .robot import Robot
from .surfaces import SurfaceStack

COORDINATE_SCALINGS = ("inertia", "none")
"""Scalings of the default Ψ's angular components (see :func:`default_coordinates`)."""

_TANGENT_MIN_SINE = 0.5  # world x is used as t_1 when it is at least 30° off the normal


def default_coordinates(robot: Robot, frame: str, surfaces: SurfaceStack, q: np.ndarray, *,
                        redundant_joints: Sequence[str] | None = None,
                        tangent: Sequence[float] | None = None,
                        scaling: str = "inertia") -> list[Coordinate]:
    """The default Ψ(q) of an arm, built at its start configuration q (docs/arms.md).

    Components, in this order (3 - m + 3 + (nv - 6) = nv - m of them, Eq. 6):

    1. 3 - m tangential positions ψ = tᵀ (p(q) - p_s) of the contact point, with p_s the
       point of the surfaces nearest p(q0). For m = 1, t_1 is ``tangent`` (default the
       world x axis, or y when x is within 30° of the normal) projected on the tangent
       plane and t_2 = ν x t_1, with ν = -∇φ/‖∇φ‖ the outward normal (toward the robot),
       so that (t_1, t_2, ν) is right-handed. For m = 2, t_1 is along the common edge,
       ∇φ_1 x ∇φ_2 normalized, signed to agree with ``tangent`` (default: its largest
       component positive). None for m = 3.
    2. roll, pitch and yaw of the contact frame relative to its orientation R(q0)
       (``reference``), so that they start at 0 and never wrap at ±π.
    3. nv - 6 joints for the redundancy: ``redundant_joints``, or else the 1-dof joints
       whose choice makes J_q(q0) best conditioned (the first such set in joint order).

    With ``scaling="inertia"`` every angular component i (RPY and joints) is scaled by
    k_i = (m_i / m_ref)^½ [m/rad], where m_i = 1/(J_q M⁻¹ J_qᵀ)_ii is its effective
    inertia at q0 and m_ref [kg] the mean effective mass of the tangential positions (of
    the normal directions when m = 3). Every scaled component then has the effective
    inertia m_ref, so that the scalar robust term ε s/‖s‖ of Eq. (23) and its boundary
    layer Δ (Remark 6) act alike on lengths and angles. ``scaling="none"`` keeps k_i = 1
    (angles in rad).

    Args:
        robot: The controller's (estimated) robot model.
        frame: Contact frame name.
        surfaces: The estimated surfaces Φ̂ (Eq. 12).
        q: Start configuration q0 (nq).
        redundant_joints: Names of the nv - 6 joint components; default automatic.
        tangent: World direction [3] fixing t_1 (m = 1) or the edge's sign (m = 2).
        scaling: ``"inertia"`` or ``"none"``.

    Returns:
        The nv - m components (unbound).

    Raises:
        InvalidCoordinates: nv < 6, a wrong number of joints, an unknown scaling or a
            tangent along the normal.
        InvalidSurface: The surfaces do not meet near p(q0) or are parallel there.
        UnknownFrame, UnknownJoint: A name does not exist (the message lists them).
    """
    if scaling not in COORDINATE_SCALINGS:
        raise InvalidCoordinates(f"unknown coordinate scaling {scaling!r}; valid scalings "
                                 f"are {list(COORDINATE_SCALINGS)}")
    fid = robot.frame_id(frame)
    if not isinstance(surfaces, SurfaceStack):
        surfaces = SurfaceStack(surfaces)
    m, nv = surfaces.m, robot.nv
    n_joints = nv - 6
    if n_joints < 0:
        raise InvalidCoordinates(
            f"the default Psi (3 - m tangential positions, 3 RPY angles, nv - 6 joints) "
            f"needs nv >= 6, but this robot has nv = {nv}; give controller.coordinates as "
            f"a list of nv - m = {nv - m} components")
    q = np.asarray(q, dtype=float)
    terms = robot.terms(q, np.zeros(nv), fid, angular=True)
    p_s = surfaces.closest_point(terms.p)
    if m > 1:
        surfaces.check_independent(p_s)
    units = surfaces.jacobian(p_s)
    units = units / np.linalg.norm(units, axis=1, keepdims=True)
    hint = None if tangent is None else np.array(tangent, dtype=float).reshape(-1)
    if hint is not None and (hint.shape != (3,) or not np.all(np.isfinite(hint))
                             or np.linalg.norm(hint) < 1e-12):
        raise InvalidCoordinates(f"tangent must be 3 finite numbers, not all zero, got "
                                 f"{tangent!r}")
    tangents = _tangents(units, hint)
    psi: list[Coordinate] = [PositionCoordinate(direction=t.tolist(), origin=p_s.tolist())
                             for t in tangents]
    reference = [float(x) for x in pin.rpy.matrixToRpy(terms.R)]
    psi += [RpyCoordinate(angle, reference=reference) for angle in ("roll", "pitch", "yaw")]
    psi += [JointCoordinate(name) for name in
            _redundant_joints(robot, frame, surfaces, psi, q, n_joints, redundant_joints)]
    if scaling == "inertia":
        st = ConstraintCoordinates(robot, frame, surfaces, psi).evaluate(
            q, np.zeros(nv), check=False)
        Minv_JT = np.linalg.solve(st.terms.M, st.Jq.T)
        m_eff = 1.0 / np.einsum("ij,ji->i", st.Jq, Minv_JT)
        ref_rows = slice(m, 3) if m < 3 else slice(0, m)
        m_ref = float(np.mean(m_eff[ref_rows]))
        for i in range(3 - m, nv - m):
            k = float(f"{np.sqrt(m_eff[m + i] / m_ref):.3g}")
            psi[i] = copy.copy(psi[i])
            psi[i].scale = k
    return psi


def _tangents(units: np.ndarray, hint: np.ndarray | None) -> list[np.ndarray]:
    """The 3 - m tangential directions of :func:`default_coordinates`."""
    m = units.shape[0]
    if m == 1:
        nu = -units[0]
        if hint is not None:
            t1 = hint - (hint @ nu) * nu
            if np.linalg.norm(t1) < 1e-6 * np.linalg.norm(hint):
                raise InvalidCoordinates(f"tangent {hint.tolist()} is along the surface "
                                         "normal; give a direction in the tangent plane")
        else:
            t1 = np.array([1.0, 0.0, 0.0]) - nu[0] * nu
            if np.linalg.norm(t1) < _TANGENT_MIN_SINE:
                t1 = np.array([0.0, 1.0, 0.0]) - nu[1] * nu
        t1 = t1 / np.linalg.norm(t1) + 0.0  # + 0.0 turns -0.0 into 0.0 (labels, specs)
        return [t1, np.cross(nu, t1) + 0.0]
    if m == 2:
        t1 = np.cross(units[0], units[1])
        t1 = t1 / np.linalg.norm(t1)
        sign = (t1 @ hint) if hint is not None else t1[int(np.argmax(np.abs(t1)))]
        return [(t1 if sign >= 0 else -t1) + 0.0]
    return []


def _redundant_joints(robot: Robot, frame: str, surfaces: SurfaceStack,
                      psi: list[Coordinate], q: np.ndarray, count: int,
                      names: Sequence[str] | None) -> list[str]:
    """The joints of the default Ψ's redundancy components."""
    m = surfaces.m
    if names is not None:
        names = list(names)
        if len(names) != count:
            raise InvalidCoordinates(
                f"redundant_joints: Psi needs nv - m = {robot.nv} - {m} = {robot.nv - m} "
                f"components; the default gives {robot.nv - m - count} (tangential positions "
                f"and RPY angles), so exactly nv - 6 = {count} joint(s) are needed, got "
                f"{len(names)}: {names}")
        for name in names:
            robot.joint_id(name)
        return names
    if count == 0:
        return []
    candidates = [name for name in robot.joint_names
                  if robot.model.joints[robot.joint_id(name)].nv == 1]
    base = ConstraintCoordinates(robot, frame, surfaces, psi + [JointCoordinate(
        candidates[0])] * count).evaluate(q, np.zeros(robot.nv), check=False).Jq[:6]
    best, best_cond = None, np.inf
    for combo in itertools.combinations(candidates, count):
        rows = np.zeros((count, robot.nv))
        for r, name in enumerate(combo):
            rows[r, robot.model.joints[robot.joint_id(name)].idx_v] = 1.0
        cond = float(np.linalg.cond(np.vstack([base, rows])))
        if cond < best_cond * (1.0 - 1e-9):
            best, best_cond = list(combo), cond
    if best is None:
        raise InvalidCoordinates(f"no choice of {count} joint(s) among {candidates} makes "
                                 f"J_q regular at the start configuration")
    return best
