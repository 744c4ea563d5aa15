"""Robot layer: a Pinocchio model and the joint-space terms of Eq. (1).

A :class:`Robot` owns a ``pin.Model`` and its ``pin.Data``. It is loaded from a URDF path,
a name in the project's ``robots/`` folder (``"ums2"``) or an example-robot-data name
(``"panda"``, ``"ur5"``, ``"kinova"``, ...), optionally with joints locked (the Panda's
fingers) and gravity set.

:meth:`Robot.terms` computes, in one pass at (q, v), everything Eq. (1) and the constraint
coordinates need for one contact frame: M(q), the Coriolis matrix C(q, v), g(q), the
frame position p(q), its world-aligned linear Jacobian J(q) (3 x nv), its time variation
J̇ and J̇ v, and optionally the frame rotation and angular Jacobian.

Configurations live on the model's Lie group: use :meth:`Robot.integrate` and
:meth:`Robot.difference`, never ``q + v * dt``.
"""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
import warnings
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..exceptions import InvalidInput, UnknownFrame, UnknownJoint, UnknownLink, UnknownRobot

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
"""The frame convention of every Jacobian in the package (world axes at the frame)."""
_LWA = LWA


def robots_dir() -> Path:
    """Folder holding the project's URDF robots (``robots/``).

    Installed wheels carry it as ``vsc_force/robots``; in a source checkout it is the
    top-level ``robots/`` folder.
    """
    package = Path(__file__).resolve().parent.parent
    for candidate in (package / "robots", package.parent / "robots"):
        if (candidate / "ums2.urdf").is_file():
            return candidate
    raise FileNotFoundError("the vsc-force robots/ folder is missing from this installation")


def builtin_robot_names() -> list[str]:
    """Names of the URDF robots shipped in ``robots/``."""
    return sorted(p.stem for p in robots_dir().glob("*.urdf"))


@lru_cache(maxsize=1)
def example_robot_names() -> tuple[str, ...]:
    """Names example-robot-data can load (empty when the loaders are not installed)."""
    try:
        from example_robot_data.robots_loader import ROBOTS
    except ImportError:  # pragma: no cover - dependency is declared
        return ()
    return tuple(sorted(ROBOTS))


def _unknown_robot(name: str) -> UnknownRobot:
    """An UnknownRobot whose message lists every valid name.

    The project's own robots come first; the example-robot-data names follow in full
    (a single sorted list cut at 40 names hid ``ums2`` among the cut ones).
    """
    err = UnknownRobot(name, builtin_robot_names())
    erd_names = ", ".join(repr(n) for n in example_robot_names())
    if erd_names:
        err.args = (f"{err.args[0]}, or an example-robot-data name: {erd_names}",)
    return err


@dataclass
class RobotTerms:
    """Joint-space terms at one state (q, v) for one contact frame.

    Attributes:
        M: Joint-space inertia matrix M(q), symmetric (nv x nv) [kg, kg m, kg m^2].
        C: Coriolis matrix C(q, v) with Ṁ - 2C skew-symmetric (nv x nv).
        g: Generalized gravity g(q) (nv) [N, N m].
        nle: Nonlinear effects C(q, v) v + g(q) (nv).
        p: Contact-frame position in the world (3) [m].
        J: World-aligned linear Jacobian of the frame origin, ṗ = J v (3 x nv).
        dJ: Its time variation J̇ (3 x nv).
        dJ_v: J̇ v (3) [m/s^2], the frame's classical acceleration at zero q̈.
        R: Frame rotation in the world (3 x 3), or None when not asked.
        J_ang: World angular Jacobian, ω = J_ang v (3 x nv), or None.
        dJ_ang: Its time variation (3 x nv), or None.
    """

    M: np.ndarray
    C: np.ndarray
    g: np.ndarray
    nle: np.ndarray
    p: np.ndarray
    J: np.ndarray
    dJ: np.ndarray
    dJ_v: np.ndarray
    R: np.ndarray | None = None
    J_ang: np.ndarray | None = None
    dJ_ang: np.ndarray | None = None


@dataclass(eq=False)
class Robot:
    """A Pinocchio robot model with the contact-frame terms of Eq. (1).

    Attributes:
        model: The Pinocchio model (never modified after construction).
        name: A human-readable name (``"ums2"``, ``"panda"``, a URDF stem).
        visual_model: Pinocchio visual geometry, when it could be loaded.
        collision_model: Pinocchio collision geometry, when it could be loaded.
        source: Where the model came from (URDF path or example-robot-data name).
    """

    model: pin.Model
    name: str = "robot"
    visual_model: pin.GeometryModel | None = None
    collision_model: pin.GeometryModel | None = None
    source: str = ""
    data: pin.Data = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self.data = self.model.createData()

    # ------------------------------------------------------------------ loading
    @classmethod
    def load(
        cls,
        spec: str | os.PathLike,
        locked_joints: Sequence[str] = (),
        gravity: Sequence[float] | None = None,
        lock_configuration: Mapping[str, float] | None = None,
    ) -> Robot:
        """Load a robot from a URDF path, a ``robots/`` name or an example-robot-data name.

        Args:
            spec: A path to a ``.urdf`` file, a name in ``robots/`` (``"ums2"``) or an
                example-robot-data name (``"panda"``, ``"ur5"``, ``"kinova"``, ...).
            locked_joints: Joint names to lock (removed from q and v) with
                ``pin.buildReducedModel``, e.g. the Panda's finger joints.
            gravity: World gravity [m/s^2]; default Pinocchio's [0, 0, -9.81].
            lock_configuration: Values of locked joints [m or rad]; default the model's
                neutral configuration (its reference configuration for erd robots).

        Returns:
            The loaded robot.

        Raises:
            UnknownRobot: The name matches no file and no example-robot-data robot.
            UnknownJoint: A joint to lock does not exist.
        """
        text = os.fspath(spec)
        path = Path(text).expanduser()
        visual = collision = None
        reference_q = None
        if text.endswith(".urdf") or path.is_file():
            if not path.is_file():
                raise _unknown_robot(text)
            model, visual, collision = _load_urdf(path)
            name = path.stem
            source = str(path)
        elif (robots_dir() / f"{text}.urdf").is_file():
            path = robots_dir() / f"{text}.urdf"
            model, visual, collision = _load_urdf(path)
            name, source = text, str(path)
        elif text in example_robot_names():
            import example_robot_data as erd

            wrapper = erd.load(text)
            model = wrapper.model
            visual, collision = wrapper.visual_model, wrapper.collision_model
            reference_q = getattr(wrapper, "q0", None)
            name, source = text, f"example-robot-data:{text}"
        else:
            raise _unknown_robot(text)

        if locked_joints:
            model, visual, collision = _lock_joints(
                model, visual, collision, locked_joints, reference_q, lock_configuration or {}
            )
        if gravity is not None:
            g = np.asarray(gravity, dtype=float)
            if g.shape != (3,) or not np.all(np.isfinite(g)):
                raise InvalidInput(f"gravity must be 3 finite numbers [m/s^2], got {gravity!r}")
            model.gravity = pin.Motion(g, np.zeros(3))
        return cls(model=model, name=name, visual_model=visual, collision_model=collision,
                   source=source)

    # ------------------------------------------------------------------ names
    @property
    def nq(self) -> int:
        """Number of configuration coordinates."""
        return self.model.nq

    @property
    def nv(self) -> int:
        """Number of velocity coordinates (degrees of freedom)."""
        return self.model.nv

    @property
    def joint_names(self) -> list[str]:
        """Names of the model's joints, without the universe."""
        return list(self.model.names)[1:]

    @property
    def frame_names(self) -> list[str]:
        """Names of all the model's frames."""
        return [f.name for f in self.model.frames]

    @property
    def gravity(self) -> np.ndarray:
        """World gravity [m/s^2]."""
        return np.array(self.model.gravity.linear)

    def frame_id(self, name: str) -> int:
        """Index of frame ``name``.

        Raises:
            UnknownFrame: No frame has that name; the message lists the frames.
        """
        if not isinstance(name, str) or not self.model.existFrame(name):
            raise UnknownFrame(str(name), self.frame_names)
        return self.model.getFrameId(name)

    def joint_id(self, name: str) -> int:
        """Index of joint ``name`` (1-based, as in Pinocchio).

        Raises:
            UnknownJoint: No joint has that name; the message lists the joints.
        """
        if not isinstance(name, str) or not self.model.existJointName(name):
            raise UnknownJoint(str(name), self.joint_names)
        return self.model.getJointId(name)

    def neutral(self) -> np.ndarray:
        """The model's neutral configuration (nq)."""
        return pin.neutral(self.model)

    def configuration(self, values: Mapping[str, float] | None = None) -> np.ndarray:
        """A configuration with the given joint values, others neutral.

        Args:
            values: Joint name to value [m or rad]. Continuous (unbounded revolute)
                joints take an angle and are stored as (cos, sin).

        Raises:
            UnknownJoint: A name is not a joint of the model.
            InvalidInput: A joint has more than one degree of freedom.
        """
        q = self.neutral()
        for name, value in (values or {}).items():
            jid = self.joint_id(name)
            joint = self.model.joints[jid]
            if joint.nv != 1:
                raise InvalidInput(f"joint {name!r} has {joint.nv} degrees of freedom; "
                                   "only 1-dof joints can be set by value")
            if joint.nq == 2:
                q[joint.idx_q: joint.idx_q + 2] = np.cos(value), np.sin(value)
            else:
                q[joint.idx_q] = float(value)
        return q

    def joint_value(self, q: np.ndarray, name: str) -> float:
        """Value of a 1-dof joint in ``q`` [m or rad] (an angle for continuous joints)."""
        joint = self.model.joints[self.joint_id(name)]
        if joint.nq == 2:
            return float(np.arctan2(q[joint.idx_q + 1], q[joint.idx_q]))
        return float(q[joint.idx_q])

    # ------------------------------------------------------------------ Lie group
    def integrate(self, q: np.ndarray, dv: np.ndarray) -> np.ndarray:
        """Configuration reached from q along the tangent vector dv (``pin.integrate``)."""
        return pin.integrate(self.model, q, dv)

    def difference(self, q0: np.ndarray, q1: np.ndarray) -> np.ndarray:
        """Tangent vector from q0 to q1 (``pin.difference``)."""
        return pin.difference(self.model, q0, q1)

    def check_state(self, q: np.ndarray, v: np.ndarray | None = None) -> None:
        """Check the shapes and finiteness of a state.

        Raises:
            InvalidInput: q is not of length nq, v not of length nv, or either not finite.
        """
        q = np.asarray(q)
        if q.shape != (self.nq,):
            raise InvalidInput(f"q must have length nq = {self.nq}, got shape {q.shape}")
        if not np.all(np.isfinite(q)):
            raise InvalidInput(f"q must be finite, got {q}")
        if v is not None:
            v = np.asarray(v)
            if v.shape != (self.nv,):
                raise InvalidInput(f"v must have length nv = {self.nv}, got shape {v.shape}")
            if not np.all(np.isfinite(v)):
                raise InvalidInput(f"v must be finite, got {v}")

    # ------------------------------------------------------------------ terms
    def terms(self, q: np.ndarray, v: np.ndarray, frame: str | int,
              angular: bool = False) -> RobotTerms:
        """Joint-space terms of Eq. (1) and contact-frame kinematics at (q, v).

        Pinocchio calls: ``computeAllTerms`` (M, nle, joint Jacobians),
        ``computeCoriolisMatrix`` (C), ``computeJointJacobiansTimeVariation`` (J̇), and
        frame placement/Jacobian getters. g = nle - C v.

        Args:
            q: Configuration (nq).
            v: Velocity (nv) [m/s or rad/s].
            frame: Contact frame name or index.
            angular: Also return the frame rotation and angular Jacobians.

        Returns:
            The terms, as fresh arrays.
        """
        model, data = self.model, self.data
        fid = frame if isinstance(frame, int) else self.frame_id(frame)
        try:
            pin.computeAllTerms(model, data, q, v)
        except (ValueError, TypeError):
            self.check_state(np.asarray(q), np.asarray(v))  # names the bad length
            raise
        pin.computeCoriolisMatrix(model, data, q, v)
        pin.computeJointJacobiansTimeVariation(model, data, q, v)
        pin.updateFramePlacement(model, data, fid)
        M = np.triu(data.M) + np.triu(data.M, 1).T
        C = data.C.copy()
        nle = data.nle.copy()
        g = nle - C @ v
        J6 = pin.getFrameJacobian(model, data, fid, _LWA)
        dJ6 = pin.getFrameJacobianTimeVariation(model, data, fid, _LWA)
        placement = data.oMf[fid]
        terms = RobotTerms(M=M, C=C, g=g, nle=nle, p=placement.translation.copy(),
                           J=J6[:3].copy(), dJ=dJ6[:3].copy(), dJ_v=dJ6[:3] @ v)
        if angular:
            terms.R = placement.rotation.copy()
            terms.J_ang = J6[3:].copy()
            terms.dJ_ang = dJ6[3:].copy()
        return terms

    def frame_position(self, q: np.ndarray, frame: str | int) -> np.ndarray:
        """World position of a frame at q [m]."""
        fid = frame if isinstance(frame, int) else self.frame_id(frame)
        pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[fid].translation.copy()

    def frame_placement(self, q: np.ndarray, frame: str | int) -> pin.SE3:
        """World placement of a frame at q."""
        fid = frame if isinstance(frame, int) else self.frame_id(frame)
        pin.framesForwardKinematics(self.model, self.data, q)
        return pin.SE3(self.data.oMf[fid])

    def energy(self, q: np.ndarray, v: np.ndarray) -> float:
        """Total mechanical energy, kinetic plus gravitational potential [J]."""
        return float(pin.computeKineticEnergy(self.model, self.data, q, v)
                     + pin.computePotentialEnergy(self.model, self.data, q))

    # ------------------------------------------------------------------ perturbation
    @property
    def link_names(self) -> list[str]:
        """Links whose mass can be set: the child link of each moving joint."""
        return list(self._link_joints())

    def link_mass(self, link: str) -> float:
        """Mass of the rigid body moved by ``link``'s joint [kg] (fixed children included)."""
        return float(self.model.inertias[self._link_joint(link)].mass)

    def with_link_masses(
        self,
        masses: Mapping[str, float] | None = None,
        scales: Mapping[str, float] | None = None,
        payload: float = 0.0,
        payload_frame: str | None = None,
    ) -> Robot:
        """A perturbed copy of the robot: "true" versus "estimated" models.

        A link's rigid body (the link and every link fixed to it, as Pinocchio merges them)
        gets a new mass; its rotational inertia is scaled by the same factor and its centre
        of mass is kept.

        Args:
            masses: Link name to new mass [kg].
            scales: Link name to mass factor [-] (applied after ``masses``).
            payload: A point mass added at ``payload_frame`` [kg].
            payload_frame: Frame carrying the payload.

        Returns:
            A new Robot sharing nothing mutable with this one.

        Raises:
            UnknownLink: A link name is not a moving link (the message lists them).
            InvalidInput: A mass is not positive or a factor not positive.
        """
        model = pin.Model(self.model)
        for table, kind in ((masses or {}, "mass"), (scales or {}, "scale")):
            for link, value in table.items():
                jid = self._link_joint(link)
                value = float(value)
                if not np.isfinite(value) or value <= 0.0:
                    raise InvalidInput(f"link {kind} for {link!r} must be positive, got {value}")
                inertia = model.inertias[jid]
                old = inertia.mass
                new = value if kind == "mass" else old * value
                if old <= 0.0:
                    raise InvalidInput(f"link {link!r} has zero mass; it cannot be rescaled")
                model.inertias[jid] = pin.Inertia(new, inertia.lever.copy(),
                                                  inertia.inertia * (new / old))
        if payload:
            if payload < 0.0 or not np.isfinite(payload):
                raise InvalidInput(f"payload must be a non-negative mass [kg], got {payload}")
            if payload_frame is None:
                raise InvalidInput("a payload needs a payload_frame")
            frame = model.frames[self.frame_id(payload_frame)]
            point = pin.Inertia(float(payload), frame.placement.translation.copy(),
                                np.zeros((3, 3)))
            model.inertias[frame.parentJoint] = model.inertias[frame.parentJoint] + point
        return Robot(model=model, name=self.name, visual_model=self.visual_model,
                     collision_model=self.collision_model, source=self.source)

    def _link_joints(self) -> dict[str, int]:
        table: dict[str, int] = {}
        for frame in self.model.frames:
            if frame.type != pin.FrameType.BODY or frame.parentJoint == 0:
                continue
            parent = self.model.frames[frame.parentFrame]
            if parent.type == pin.FrameType.JOINT:
                table.setdefault(frame.name, frame.parentJoint)
        return table

    def _link_joint(self, link: str) -> int:
        table = self._link_joints()
        if link not in table:
            raise UnknownLink(str(link), table)
        return table[link]


@contextlib.contextmanager
def _captured_stderr(out: list):
    """Collect what C++ code writes to file descriptor 2 (urdfdom's parse errors) in out."""
    fd = 2  # the C++ side writes to the process's descriptor 2, whatever sys.stderr is
    sys.stderr.flush()
    saved = os.dup(fd)
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), fd)
        try:
            yield
        finally:
            os.dup2(saved, fd)
            os.close(saved)
            tmp.seek(0)
            out.append(tmp.read().decode(errors="replace"))


def _load_urdf(path: Path):
    said: list[str] = []
    try:
        with _captured_stderr(said):
            model = pin.buildModelFromUrdf(str(path))
    except (RuntimeError, ValueError) as err:
        # urdfdom's own lines ("Error: Joint [j] ...", "at line N in file.cpp"): the first.
        lines = [x.strip() for x in "".join(said).splitlines() if x.strip()]
        first = next((x.removeprefix("Error:").strip() for x in lines
                      if x.startswith("Error")), "")
        raise ValueError(" ".join(str(err).split()).rstrip(".") + (f": {first}" if first else "")
                         ) from None
    if said and said[0].strip():
        sys.stderr.write(said[0])  # a warning of the parser on a model that loaded
    # package://NAME/... resolves against any folder holding NAME: search every ancestor
    # of the URDF (e.g. .../share for example-robot-data's own URDF files).
    package_dirs = [str(d) for d in list(path.resolve().parents)[:8]]
    geometry = []
    for kind in (pin.GeometryType.VISUAL, pin.GeometryType.COLLISION):
        try:
            geometry.append(
                pin.buildGeomFromUrdf(model, str(path), kind, package_dirs=package_dirs))
        except (RuntimeError, ValueError, OSError) as err:
            warnings.warn(f"{path.name}: {kind.name.lower()} geometry not loaded ({err})",
                          stacklevel=3)
            geometry.append(None)
    return model, geometry[0], geometry[1]


def _lock_joints(model, visual, collision, locked: Iterable[str], reference_q, values):
    names = list(model.names)[1:]
    ids = []
    for name in locked:
        if not model.existJointName(name):
            raise UnknownJoint(str(name), names, context="joint to lock")
        ids.append(model.getJointId(name))
    q_ref = pin.neutral(model) if reference_q is None else np.array(reference_q, dtype=float)
    for name, value in values.items():
        if name not in locked:
            continue
        joint = model.joints[model.getJointId(name)]
        q_ref[joint.idx_q] = float(value)
    geoms = [g for g in (visual, collision) if g is not None]
    if geoms:
        reduced, reduced_geoms = pin.buildReducedModel(model, geoms, ids, q_ref)
        it = iter(reduced_geoms)
        visual = next(it) if visual is not None else None
        collision = next(it) if collision is not None else None
    else:
        reduced = pin.buildReducedModel(model, ids, q_ref)
    return reduced, visual, collision
