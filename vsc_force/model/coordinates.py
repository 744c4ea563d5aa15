"""Constraint coordinates r = [Φ(p(q)); Ψ(q)] and their Jacobian J_q (Eqs. 6-8).

The first m coordinates r_f = Φ(p(q)) vanish on the surfaces; the other nv - m,
r_p = Ψ(q), are the generalized coordinates the controller tracks. Ψ is composed of
components, each a scalar function of q with its gradient row and that row's time
variation:

- :class:`JointCoordinate`: a 1-dof joint's value (by name), e.g. for redundancy;
- :class:`PositionCoordinate`: the contact point's position along a world direction;
- :class:`RpyCoordinate`: one roll-pitch-yaw angle of a frame (``pin.rpy``).

:class:`ConstraintCoordinates` evaluates, at (q, v): r, ṙ = J_q v (Eq. 7),
J_q = [D J; J_qp] (Eq. 8, nv x nv), J̇_q and J̇_q v, and refuses a near-singular J_q.
"""

from __future__ import annotations

import copy
import numbers
from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..exceptions import InvalidCoordinates, InvalidInput, SingularJacobian
from ..kernels import layout
from ..validation import check_kind_table
from .robot import LWA as _LWA
from .robot import Robot, RobotTerms
from .surfaces import SurfaceStack

_RPY_AXES = {"roll": 0, "pitch": 1, "yaw": 2}


class Kinematics:
    """What a Ψ component's :meth:`Coordinate.evaluate` may read at one state.

    Attributes:
        robot: The robot (its Pinocchio data hold the state's kinematics).
        q: Configuration (nq).
        v: Velocity (nv).
        terms: The contact frame's terms at (q, v) (p, J, J̇, and R, J_ang, J̇_ang when
            angular terms were asked for).
    """

    def __init__(self, robot: Robot, q: np.ndarray, v: np.ndarray, terms: RobotTerms,
                 contact_frame: int):
        self.robot, self.q, self.v, self.terms = robot, q, v, terms
        self._contact = contact_frame
        self._angular: dict[int, tuple] = {}

    def angular(self, fid: int):
        """(R, J_ang, dJ_ang) of frame ``fid`` in the world."""
        if fid == self._contact and self.terms.R is not None:
            return self.terms.R, self.terms.J_ang, self.terms.dJ_ang
        if fid not in self._angular:
            model, data = self.robot.model, self.robot.data
            pin.updateFramePlacement(model, data, fid)
            J6 = pin.getFrameJacobian(model, data, fid, _LWA)
            dJ6 = pin.getFrameJacobianTimeVariation(model, data, fid, _LWA)
            self._angular[fid] = (data.oMf[fid].rotation.copy(), J6[3:].copy(),
                                  dJ6[3:].copy())
        return self._angular[fid]


def _check_scale(value, kind: str) -> float:
    """A positive finite scale factor, else InvalidCoordinates."""
    if (isinstance(value, bool) or not isinstance(value, numbers.Real)
            or not np.isfinite(value) or value <= 0):
        raise InvalidCoordinates(f"{kind} coordinate: scale must be a positive number, got "
                                 f"{value!r}")
    return float(value)


class Coordinate(ABC):
    """One component ψ_i(q) of Ψ(q).

    Every component carries a ``scale`` k > 0: ψ = k ψ_raw, its row k ∂ψ_raw/∂q. A length
    k [m/rad] turns an angle into an arc length, so that the r-space inertia M(r) of
    Eq. (10) has comparable entries for lengths and angles (its entry i scales by 1/k²).
    """

    kind: str = "coordinate"

    @abstractmethod
    def bind(self, robot: Robot, contact_frame: int) -> None:
        """Resolve names against the robot; raise a VscForceError if they do not exist."""

    @abstractmethod
    def evaluate(self, kin: Kinematics) -> tuple[float, np.ndarray, np.ndarray]:
        """(ψ, ∂ψ/∂q row (nv), its time derivative (nv)) at the state of ``kin``."""

    @property
    def needs_angular(self) -> bool:
        """Whether the contact frame's angular kinematics are needed."""
        return False

    @abstractmethod
    def spec(self) -> dict:
        """The component as a scenario table."""

    def kernel_record(self) -> layout.KernelRecord | None:
        """The compiled step's record (``layout.PSI_*``) once bound, or None (none)."""
        return None

    def describe(self) -> str:
        """A short label for plots and tables."""
        return self.kind


@dataclass
class JointCoordinate(Coordinate):
    """ψ = value of a 1-dof joint [m or rad] (an angle for continuous joints).

    Attributes:
        joint: The joint's name.
        scale: Scale k > 0 [m/rad or -]; ψ = k q_j.
    """

    joint: str
    scale: float = 1.0
    kind = "joint"

    def bind(self, robot, contact_frame):
        """Find the joint's velocity index."""
        self._k = _check_scale(self.scale, "joint")
        jid = robot.joint_id(self.joint)
        jmodel = robot.model.joints[jid]
        if jmodel.nv != 1:
            raise InvalidCoordinates(f"joint coordinate {self.joint!r}: the joint has "
                                     f"{jmodel.nv} degrees of freedom, 1 is needed")
        self._idx_q, self._idx_v, self._nq = jmodel.idx_q, jmodel.idx_v, jmodel.nq
        self._nv = robot.nv

    def evaluate(self, kin):
        """ψ = q_j, row = e_j, zero time derivative."""
        q = kin.q
        if self._nq == 2:
            value = float(np.arctan2(q[self._idx_q + 1], q[self._idx_q]))
        else:
            value = float(q[self._idx_q])
        row = np.zeros(self._nv)
        row[self._idx_v] = self._k
        return self._k * value, row, np.zeros(self._nv)

    def kernel_record(self):
        """Floats [k]; ints [idx_q, idx_v, nq]."""
        return layout.KernelRecord(layout.PSI_JOINT, (self._k,),
                                   (self._idx_q, self._idx_v, self._nq))

    def spec(self):
        """Scenario table."""
        return _with_scale({"kind": "joint", "joint": self.joint}, self.scale)

    def describe(self):
        """Label."""
        return _scaled_label(f"joint {self.joint}", self.scale)


@dataclass
class PositionCoordinate(Coordinate):
    """ψ = dᵀ (p(q) - o): the contact point's position along a unit direction d [m].

    Attributes:
        direction: World direction d (normalized on binding).
        origin: Reference point o [m].
        scale: Scale k > 0 [-]; ψ = k dᵀ(p - o).
    """

    direction: Sequence[float]
    origin: Sequence[float] = (0.0, 0.0, 0.0)
    scale: float = 1.0
    kind = "position"

    def bind(self, robot, contact_frame):
        """Normalize the direction."""
        self._k = _check_scale(self.scale, "position")
        d = np.array(self.direction, dtype=float).reshape(-1)
        o = np.array(self.origin, dtype=float).reshape(-1)
        if d.shape != (3,) or not np.all(np.isfinite(d)) or np.linalg.norm(d) < 1e-12:
            raise InvalidCoordinates(
                f"position coordinate: direction must be 3 finite numbers, not all zero, "
                f"got {self.direction!r}")
        if o.shape != (3,) or not np.all(np.isfinite(o)):
            raise InvalidCoordinates(
                f"position coordinate: origin must be 3 finite numbers, got {self.origin!r}")
        self._d = d / np.linalg.norm(d)
        self._o = o
        self._kd = self._k * self._d

    def evaluate(self, kin):
        """ψ = dᵀ(p - o), row = dᵀ J, derivative dᵀ J̇."""
        t, kd = kin.terms, self._kd
        return float(kd @ (t.p - self._o)), kd @ t.J, kd @ t.dJ

    def kernel_record(self):
        """Floats [k d, o]."""
        return layout.KernelRecord(layout.PSI_POSITION, (*self._kd, *self._o))

    def spec(self):
        """Scenario table."""
        return _with_scale({"kind": "position", "direction": list(map(float, self.direction)),
                            "origin": list(map(float, self.origin))}, self.scale)

    def describe(self):
        """Label."""
        return _scaled_label(f"position along {np.round(self._d, 3).tolist()}", self.scale)


@dataclass
class RpyCoordinate(Coordinate):
    """ψ = one roll-pitch-yaw angle of a frame's world rotation [rad] (``pin.rpy``).

    With rpy = (r, p, y) and the world angular velocity ω = E(rpy) d(rpy)/dt
    (``pin.rpy.computeRpyJacobian`` in the world frame), the gradient row is
    (E⁻¹ J_ang)_k and its time derivative (E⁻¹ J̇_ang - E⁻¹ Ė E⁻¹ J_ang)_k.

    With a ``reference`` orientation R0 (given as its rpy angles), the angles are those of
    R0ᵀ R, so that a tool pointing down (roll = π) can be tracked without wrapping: the
    rows use R0ᵀ J_ang and R0ᵀ J̇_ang.

    Attributes:
        angle: ``"roll"``, ``"pitch"`` or ``"yaw"`` (or 0, 1, 2).
        frame: Frame name; default the contact frame.
        reference: rpy angles of the reference orientation R0 [rad]; default identity.
        scale: Scale k > 0 [m/rad or -]; ψ = k rpy_k.
    """

    angle: str | int
    frame: str | None = None
    reference: Sequence[float] | None = None
    scale: float = 1.0
    kind = "rpy"

    def bind(self, robot, contact_frame):
        """Resolve the angle index and the frame."""
        self._scale = _check_scale(self.scale, "rpy")
        if isinstance(self.angle, str):
            if self.angle not in _RPY_AXES:
                raise InvalidCoordinates(f"rpy coordinate: angle must be one of "
                                         f"{list(_RPY_AXES)}, got {self.angle!r}")
            self._k = _RPY_AXES[self.angle]
        elif self.angle in (0, 1, 2):
            self._k = int(self.angle)
        else:
            raise InvalidCoordinates(f"rpy coordinate: angle must be one of "
                                     f"{list(_RPY_AXES)}, got {self.angle!r}")
        self._fid = contact_frame if self.frame is None else robot.frame_id(self.frame)
        self._contact = self._fid == contact_frame
        if self.reference is None:
            self._R0T = None
        else:
            ref = np.array(self.reference, dtype=float).reshape(-1)
            if ref.shape != (3,) or not np.all(np.isfinite(ref)):
                raise InvalidCoordinates(f"rpy coordinate: reference must be 3 angles [rad], "
                                         f"got {self.reference!r}")
            self._R0T = pin.rpy.rpyToMatrix(ref).T

    @property
    def needs_angular(self):
        """The contact frame's rotation is needed when the angle is of that frame."""
        return self._contact

    def evaluate(self, kin):
        """ψ = rpy_k, row (E⁻¹ J_ang)_k, derivative (E⁻¹ (J̇_ang - Ė E⁻¹ J_ang))_k."""
        R, J_ang, dJ_ang = kin.angular(self._fid)
        if self._R0T is not None:
            R, J_ang, dJ_ang = self._R0T @ R, self._R0T @ J_ang, self._R0T @ dJ_ang
        rpy = pin.rpy.matrixToRpy(R)
        E = pin.rpy.computeRpyJacobian(rpy, _LWA)
        Einv = np.linalg.inv(E)
        rows = Einv @ J_ang
        rpy_dot = rows @ kin.v
        Edot = pin.rpy.computeRpyJacobianTimeDerivative(rpy, rpy_dot, _LWA)
        drows = Einv @ (dJ_ang - Edot @ rows)
        k = self._scale
        return k * float(rpy[self._k]), k * rows[self._k], k * drows[self._k]

    def kernel_record(self):
        """Floats [k, R0ᵀ (row-major)]; ints [angle]; the frame whose rotation is read."""
        R0T = np.eye(3) if self._R0T is None else np.asarray(self._R0T, dtype=float)
        return layout.KernelRecord(layout.PSI_RPY, (self._scale, *R0T.ravel()), (self._k,),
                                   frame=self._fid)

    def spec(self):
        """Scenario table."""
        out = {"kind": "rpy", "angle": self.angle}
        if self.frame is not None:
            out["frame"] = self.frame
        if self.reference is not None:
            out["reference"] = [float(x) for x in self.reference]
        return _with_scale(out, self.scale)

    def describe(self):
        """Label."""
        name = ("roll", "pitch", "yaw")[self._k]
        return _scaled_label(f"{name} of {self.frame or 'contact frame'}", self.scale)


def _with_scale(table: dict, scale) -> dict:
    if float(scale) != 1.0:
        table["scale"] = float(scale)
    return table


def _scaled_label(label: str, scale) -> str:
    return label if float(scale) == 1.0 else f"{float(scale):.4g} x {label}"


COORDINATE_KINDS = {"joint": JointCoordinate, "position": PositionCoordinate,
                    "rpy": RpyCoordinate}
_COORD_KEYS = {"joint": ("joint", "scale"), "position": ("direction", "origin", "scale"),
               "rpy": ("angle", "frame", "reference", "scale")}
_COORD_REQUIRED = {"joint": ("joint",), "position": ("direction",), "rpy": ("angle",)}


def coordinate_from_spec(spec: Mapping) -> Coordinate:
    """Build a Ψ component from a scenario table such as ``{kind = "position", ...}``.

    Raises:
        InvalidCoordinates: Unknown kind or key (the message lists the valid ones).
    """
    kind = check_kind_table(spec, "coordinate", COORDINATE_KINDS, _COORD_KEYS,
                            _COORD_REQUIRED, InvalidCoordinates)
    return COORDINATE_KINDS[kind](**{k: spec[k] for k in _COORD_KEYS[kind] if k in spec})


@dataclass
class CoordinateState:
    """Constraint coordinates and their Jacobians at one state (Eqs. 6-8).

    Attributes:
        q: Configuration (nq).
        v: Velocity (nv).
        r: r = [Φ(p(q)); Ψ(q)] (nv).
        r_dot: ṙ = J_q v (nv), Eq. (7).
        Jq: J_q = [D J; J_qp] (nv x nv), Eq. (8).
        dJq: J̇_q (nv x nv).
        dJq_v: J̇_q v (nv).
        D: D = ∂Φ/∂p at p(q) (m x 3).
        dD: Ḋ (m x 3).
        terms: The robot's joint-space terms at (q, v).
    """

    q: np.ndarray
    v: np.ndarray
    r: np.ndarray
    r_dot: np.ndarray
    Jq: np.ndarray
    dJq: np.ndarray
    dJq_v: np.ndarray
    D: np.ndarray
    dD: np.ndarray
    terms: RobotTerms

    @property
    def m(self) -> int:
        """Number of constraints."""
        return self.D.shape[0]

    @property
    def phi(self) -> np.ndarray:
        """r_f = Φ(p(q)) (m)."""
        return self.r[: self.m]

    @property
    def psi(self) -> np.ndarray:
        """r_p = Ψ(q) (nv - m)."""
        return self.r[self.m:]


class ConstraintCoordinates:
    """The map q -> r = [Φ(p(q)); Ψ(q)] of Eq. (6) for one robot, frame and surface stack.

    Args:
        robot: The robot whose kinematics define p(q) and J(q).
        frame: Name of the contact frame.
        surfaces: The m surfaces Φ (true or estimated).
        psi: nv - m components of Ψ(q).
        max_condition: Largest accepted condition number of J_q.

    Raises:
        InvalidCoordinates: The number of Ψ components differs from nv - m.
        UnknownFrame, UnknownJoint: A name does not exist in the robot.
    """

    def __init__(self, robot: Robot, frame: str, surfaces: SurfaceStack,
                 psi: Sequence[Coordinate], max_condition: float = 1e8):
        self.robot = robot
        self.frame = frame
        self.frame_id = robot.frame_id(frame)
        if not isinstance(surfaces, SurfaceStack):
            surfaces = SurfaceStack(surfaces)
        self.surfaces = surfaces
        # Binding stores robot-specific indices on a component: bind copies, so that one
        # Ψ list can serve several robots or contact frames.
        self.psi = [copy.copy(c) for c in psi]
        m, nv = surfaces.m, robot.nv
        if len(self.psi) != nv - m:
            raise InvalidCoordinates(
                f"Psi needs nv - m = {nv} - {m} = {nv - m} components for this robot "
                f"(nv = {nv}) and {m} surface(s), got {len(self.psi)}")
        for c in self.psi:
            c.bind(robot, self.frame_id)
        self._angular = any(c.needs_angular for c in self.psi)
        if not max_condition > 1:
            raise InvalidInput(f"max_condition must be > 1, got {max_condition}")
        self.max_condition = float(max_condition)

    @property
    def m(self) -> int:
        """Number of constraints."""
        return self.surfaces.m

    @property
    def nv(self) -> int:
        """Number of coordinates (= the robot's nv)."""
        return self.robot.nv

    def with_surfaces(self, surfaces: SurfaceStack, robot: Robot | None = None
                      ) -> ConstraintCoordinates:
        """The same Ψ on other surfaces (and optionally another model of the robot)."""
        return ConstraintCoordinates(robot or self.robot, self.frame, surfaces, self.psi,
                                     self.max_condition)

    def evaluate(self, q: np.ndarray, v: np.ndarray, check: bool = True) -> CoordinateState:
        """r, ṙ, J_q, J̇_q and J̇_q v at (q, v) (Eqs. 6-8).

        Args:
            q: Configuration (nq).
            v: Velocity (nv).
            check: Refuse a J_q with condition number above ``max_condition``.

        Raises:
            SingularJacobian: J_q is (near) singular; names q and the condition number.
        """
        terms = self.robot.terms(q, v, self.frame_id, angular=self._angular)
        return self.from_terms(q, v, terms, check=check)

    def from_terms(self, q, v, terms: RobotTerms, check: bool = True) -> CoordinateState:
        """As :meth:`evaluate`, reusing joint-space terms already computed at (q, v)."""
        m, nv = self.m, self.nv
        pdot = terms.J @ v
        phi, D, dD = self.surfaces.evaluate(terms.p, pdot)
        r = np.empty(nv)
        Jq = np.empty((nv, nv))
        dJq = np.empty((nv, nv))
        r[:m] = phi
        Jq[:m] = D @ terms.J
        dJq[:m] = dD @ terms.J + D @ terms.dJ
        kin = Kinematics(self.robot, q, v, terms, self.frame_id)
        for i, c in enumerate(self.psi):
            r[m + i], Jq[m + i], dJq[m + i] = c.evaluate(kin)
        state = CoordinateState(q=q, v=v, r=r, r_dot=Jq @ v, Jq=Jq, dJq=dJq,
                                dJq_v=dJq @ v, D=D, dD=dD, terms=terms)
        if check:
            self.check_condition(state)
        return state

    def condition_number(self, state: CoordinateState) -> float:
        """2-norm condition number of J_q."""
        sv = np.linalg.svd(state.Jq, compute_uv=False)
        return float(sv[0] / sv[-1]) if sv[-1] > 0 else float("inf")

    def check_condition(self, state: CoordinateState) -> None:
        """Raise :class:`SingularJacobian` when cond(J_q) exceeds ``max_condition``."""
        cond = self.condition_number(state)
        if not cond <= self.max_condition:
            raise SingularJacobian(
                f"J_q is singular or nearly so at q = {np.round(state.q, 6).tolist()}: "
                f"condition number {cond:.3g} > {self.max_condition:.3g}; choose Psi "
                "components independent of the surface normals (Eq. 8)", cond)

    def value(self, q: np.ndarray) -> np.ndarray:
        """r(q) only."""
        return self.evaluate(q, np.zeros(self.nv), check=False).r

    def solve(self, target: np.ndarray, q_guess: np.ndarray, rows: Sequence[int] | None = None,
              tol: float = 1e-12, max_iterations: int = 100, damping: float = 1e-10):
        """Find q with r_i(q) = target_i for the given rows (damped Newton on the group).

        Each iteration steps q <- integrate(q, -J⁺ (r - target)) with the damped pseudo-
        inverse of the selected rows of J_q, so that with all rows it is Newton's method
        on r(q) = target and with fewer rows the minimal-norm correction.

        Args:
            target: Target values (nv), only ``rows`` are used.
            q_guess: Initial configuration (nq).
            rows: Indices of r to match; default all.
            tol: Stop when max |r_i - target_i| < tol.
            max_iterations: Iteration cap.
            damping: Levenberg damping of the pseudo-inverse.

        Returns:
            (q, residual): the configuration and the final max residual.
        """
        idx = np.arange(self.nv) if rows is None else np.asarray(rows, dtype=int)
        q = np.array(q_guess, dtype=float)
        zero_v = np.zeros(self.nv)
        residual = np.inf
        for _ in range(max_iterations):
            st = self.evaluate(q, zero_v, check=False)
            err = st.r[idx] - np.asarray(target, dtype=float)[idx]
            residual = float(np.max(np.abs(err))) if err.size else 0.0
            if not np.isfinite(residual):
                break
            if residual < tol:
                return q, residual
            A = st.Jq[idx]
            step = A.T @ np.linalg.solve(A @ A.T + damping * np.eye(len(idx)), err)
            # Limit the step for robustness far from the solution.
            norm = np.linalg.norm(step)
            if norm > 0.5:
                step *= 0.5 / norm
            q = self.robot.integrate(q, -step)
        return q, residual

    def labels(self) -> list[str]:
        """Labels of r's components."""
        return [f"phi_{i}" for i in range(self.m)] + [c.describe() for c in self.psi]
