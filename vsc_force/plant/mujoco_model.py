"""The MuJoCo model of a true world: robot, contact sphere and surfaces, built by MjSpec.

The model is built from the Pinocchio model of the true robot (locked joints already
welded, link masses and payload of the scenario's ``[plant]`` section), one MuJoCo body
per Pinocchio joint with the same placement and spatial inertia, so that both engines
start from one description. A sphere of radius r at the contact frame touches the true
surfaces, each drawn as a MuJoCo geom moved r into the material (the offset surface), so
that contact begins when the contact frame reaches φ = 0. :func:`check_model` then holds
MuJoCo's M, bias forces, contact point and Jacobian to Pinocchio's. See ``docs/mujoco.md``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..exceptions import InvalidInput, MujocoModelError, MujocoUnavailable
from ..model.robot import Robot
from ..model.surfaces import Cylinder, Plane, Sphere, Surface, SurfaceStack
from ..validation import check_table, real, shown, vector

MUJOCO_EXTRA = "pip install 'vsc-force[mujoco]'"
FRICTION_MODES = ("explicit", "contact")
CONES = ("pyramidal", "elliptic")
CHECK_TOLERANCE = 1e-6
"""Relative tolerance of :func:`check_model` on M, bias forces, p and J."""

START_OVERLAP = 1e-8
"""[m] The geoms sit this much less deep than the offset surfaces, so that a start exactly on
a surface (|φ| ~ 1e-12 after the projection) is already in contact, as the rigid plant's
start is: a contact MuJoCo misses for the first step lets the robot hit the surface at
g h and ring (0.9 µm overshoot, 5 N on the UMS-2's first reading)."""

_HALF_LENGTH = 50.0  # [m] half-length of a cylinder geom: "infinite" at robot scale


def import_mujoco():
    """The ``mujoco`` module, or MujocoUnavailable naming the extra to install."""
    try:
        import mujoco
    except ImportError:
        raise MujocoUnavailable(f"plant.engine = 'mujoco' needs the MuJoCo package: "
                                f"{MUJOCO_EXTRA}") from None
    return mujoco


@dataclass(frozen=True)
class MujocoOptions:
    """The ``[plant.mujoco]`` keys.

    Attributes:
        timestep: MuJoCo step h [s]; None: the scenario's sample_time / substeps.
        solref: (time constant [s], damping ratio [-]) of the soft contact.
        solimp: (d0, dwidth, width [m], midpoint, power) impedance of the soft contact.
        cone: Friction cone of ``friction = "contact"``: ``"elliptic"`` or ``"pyramidal"``.
        impratio: Ratio of frictional to normal impedance [-] (elliptic cones).
        friction: ``"explicit"``: a frictionless MuJoCo contact plus the scenario's Coulomb
            law at the contact point, solved with the normal force it causes;
            ``"contact"``: MuJoCo's own contact friction.
        tool_radius: Radius r of the contact sphere [m].
        cone_correction: With ``friction = "contact"`` (elliptic cone only): take out of
            each contact's normal reference the separating term μ‖a_t − a_ref,t‖ that
            MuJoCo's convex cone adds to a sliding contact, so that it does not hop
            (docs/mujoco.md); False: MuJoCo's contact as it is.
    """

    timestep: float | None = None
    solref: tuple[float, float] = (0.002, 1.0)
    solimp: tuple[float, float, float, float, float] = (0.99, 0.99, 0.001, 0.5, 2.0)
    cone: str = "elliptic"
    impratio: float = 1.0
    friction: str = "explicit"
    tool_radius: float = 0.001
    cone_correction: bool = True

    KEYS = ("timestep", "solref", "solimp", "cone", "impratio", "friction", "tool_radius",
            "cone_correction")

    @classmethod
    def from_spec(cls, spec: Mapping | None, key: str = "plant.mujoco") -> MujocoOptions:
        """Validated options from a ``[plant.mujoco]`` table (missing keys: defaults).

        Raises:
            InvalidInput: An unknown key (lists the valid ones) or a bad value (names it).
        """
        spec = dict(check_table(spec or {}, key, cls.KEYS, InvalidInput))
        out = {}
        if spec.get("timestep") is not None:
            out["timestep"] = real(spec["timestep"], f"{key}.timestep [s]", positive=True)
        if "solref" in spec:
            ref = vector(spec["solref"], f"{key}.solref", 2, positive=True)
            out["solref"] = (float(ref[0]), float(ref[1]))
        if "solimp" in spec:
            imp = vector(spec["solimp"], f"{key}.solimp", 5)
            if not (0 < imp[0] < 1 and 0 < imp[1] < 1 and imp[2] >= 0 and 0 < imp[3] < 1
                    and imp[4] >= 1):
                raise InvalidInput(f"{key}.solimp must be [d0, dwidth, width, midpoint, "
                                   f"power] with 0 < d0, dwidth, midpoint < 1, width >= 0 "
                                   f"and power >= 1, got {shown(imp)}")
            out["solimp"] = tuple(float(x) for x in imp)
        for name, valid in (("cone", CONES), ("friction", FRICTION_MODES)):
            if name in spec:
                if spec[name] not in valid:
                    raise InvalidInput(f"{key}.{name} must be one of {list(valid)}, got "
                                       f"{shown(spec[name])}")
                out[name] = spec[name]
        if "impratio" in spec:
            out["impratio"] = real(spec["impratio"], f"{key}.impratio", positive=True)
        if "tool_radius" in spec:
            out["tool_radius"] = real(spec["tool_radius"], f"{key}.tool_radius [m]",
                                      positive=True)
        if "cone_correction" in spec:
            if not isinstance(spec["cone_correction"], bool):
                raise InvalidInput(f"{key}.cone_correction must be true or false, got "
                                   f"{shown(spec['cone_correction'])}")
            out["cone_correction"] = spec["cone_correction"]
        options = cls(**out)
        if (options.friction == "contact" and options.cone == "pyramidal"
                and options.cone_correction):
            raise InvalidInput(f"{key}.cone = 'pyramidal' has no cone correction (its edges "
                               f"mix the normal and friction rows): use cone = 'elliptic', "
                               f"or set {key}.cone_correction = false for MuJoCo's "
                               f"pyramidal contact as it is (it hops while sliding)")
        return options


@dataclass(frozen=True)
class MujocoWorld:
    """A compiled MuJoCo model and the indices that tie it to the Pinocchio model.

    Attributes:
        model: The ``mujoco.MjModel``.
        site: Id of the site at the contact frame.
        body: Id of the body carrying the contact sphere.
        tool_geom: Id of the contact sphere geom.
        surface_geoms: Geom id of each surface (one per constraint).
        unbounded: Per Pinocchio joint (in order), whether it is stored as (cos, sin).
        idx_q: Per joint, its first index in the Pinocchio q.
        idx_v: Per joint, its index in v (= MuJoCo's qpos and qvel index).
    """

    model: object
    site: int
    body: int
    tool_geom: int
    surface_geoms: tuple[int, ...]
    unbounded: tuple[bool, ...]
    idx_q: tuple[int, ...]
    idx_v: tuple[int, ...]

    def qpos(self, q: np.ndarray) -> np.ndarray:
        """MuJoCo qpos (nv) from a Pinocchio configuration q (nq)."""
        out = np.empty(len(self.idx_v))
        for k, (iq, un) in enumerate(zip(self.idx_q, self.unbounded, strict=True)):
            out[k] = np.arctan2(q[iq + 1], q[iq]) if un else q[iq]
        return out

    def configuration(self, qpos: np.ndarray, nq: int) -> np.ndarray:
        """Pinocchio q (nq) from MuJoCo qpos."""
        q = np.empty(nq)
        for k, (iq, un) in enumerate(zip(self.idx_q, self.unbounded, strict=True)):
            if un:
                q[iq], q[iq + 1] = np.cos(qpos[k]), np.sin(qpos[k])
            else:
                q[iq] = qpos[k]
        return q


_AXES = {"X": (1.0, 0.0, 0.0), "Y": (0.0, 1.0, 0.0), "Z": (0.0, 0.0, 1.0)}


def _joint_kind(joint) -> tuple[str, np.ndarray, bool]:
    """(``"hinge"`` or ``"slide"``, axis in the joint frame, unbounded) of a 1-dof joint."""
    name = joint.shortname().replace("JointModel", "")
    if name[:-1] in ("R", "P", "RUB") and name[-1] in _AXES:
        kind = "slide" if name[0] == "P" else "hinge"
        return kind, np.array(_AXES[name[-1]]), name.startswith("RUB")
    unaligned = {"RevoluteUnaligned": ("hinge", False), "PrismaticUnaligned": ("slide", False),
                 "RevoluteUnboundedUnaligned": ("hinge", True)}
    if name in unaligned:
        kind, unbounded = unaligned[name]
        return kind, np.array(joint.extract().axis, dtype=float), unbounded
    raise MujocoModelError(f"joint kind {name!r} is not supported by the MuJoCo engine; "
                           "valid kinds are revolute and prismatic joints (aligned, unaligned "
                           "or unbounded)")


def _quat(rotation: np.ndarray) -> list[float]:
    """MuJoCo quaternion (w, x, y, z) of a rotation matrix."""
    c = pin.Quaternion(np.asarray(rotation, dtype=float)).coeffs()  # (x, y, z, w)
    return [float(c[3]), float(c[0]), float(c[1]), float(c[2])]


def _z_to(direction: np.ndarray) -> list[float]:
    """Quaternion of a rotation taking the z axis to ``direction``."""
    z = np.asarray(direction, dtype=float) / np.linalg.norm(direction)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return _quat(np.column_stack([x, np.cross(z, x), z]))


HFIELD_REFINE = 2
"""A heightfield's MuJoCo ``hfield`` has this many nodes per grid spacing (its triangles
then differ from the C² spline by at most Δ²κ/(8 HFIELD_REFINE²), 0.5 µm at Δ = 2.5 mm and
κ = 2.6 /m)."""
HFIELD_BASE = 0.05  # [m] the hfield's thickness below its lowest node


def _hfield_geom(mujoco, spec, surface, r: float, i: int) -> dict:
    """An ``hfield`` of the heightfield's offset surface h - r (1 + ‖∇h‖²)^½.

    That offset is exact for a plane (the normal distance r); the nodes are sampled from
    the same spline ``HFIELD_REFINE`` times finer than its grid; MuJoCo's columns run
    along e_u and its rows along e_v.
    """
    if surface.side != "below":
        raise MujocoModelError(f"surface {i} (heightfield, side = {surface.side!r}): a "
                               "MuJoCo hfield is solid below its heights; give side = 'below'")
    extent = surface.extent
    n = (np.array(surface.heights.shape) - 1) * HFIELD_REFINE + 1
    us, vs = (np.linspace(0.0, extent[k], n[k]) for k in range(2))
    h = np.empty((n[0], n[1]))
    for a, u in enumerate(us):
        for b, v in enumerate(vs):
            z, g, _ = surface.height(u, v)
            h[a, b] = z - r * np.sqrt(1.0 + g @ g)
    lo, span = float(h.min()), max(float(h.max() - h.min()), 1e-9)
    spec.add_hfield(name=f"hfield_{i}", nrow=int(n[1]), ncol=int(n[0]),
                    size=[0.5 * extent[0], 0.5 * extent[1], span, HFIELD_BASE],
                    userdata=((h - lo) / span).T.ravel().tolist())
    R = surface.frame
    pos = surface.origin + R[:, :2] @ (0.5 * extent) + R[:, 2] * lo
    return {"type": mujoco.mjtGeom.mjGEOM_HFIELD, "hfieldname": f"hfield_{i}", "pos": pos,
            "quat": _quat(R)}


def _surface_geom(mujoco, surface: Surface, r: float, i: int, spec=None) -> dict:
    """Geom arguments of the surface offset by r into its material (MuJoCo primitives)."""
    G = mujoco.mjtGeom
    if surface.kind == "heightfield" and spec is not None:
        return _hfield_geom(mujoco, spec, surface, r, i)
    side = getattr(surface, "side", "outside")
    if side != "outside":
        raise MujocoModelError(
            f"surface {i} ({surface.kind}, side = {side!r}): MuJoCo has no hollow "
            f"{surface.kind} primitive; the MuJoCo engine supports planes, and spheres, "
            "cylinders and ellipsoids with side = 'outside'")
    if isinstance(surface, Plane):
        n = surface.normal / np.linalg.norm(surface.normal)
        # MuJoCo's plane is solid below its local z: z is the free side, -n.
        return {"type": G.mjGEOM_PLANE, "pos": surface.point + r * n, "quat": _z_to(-n),
                "size": [0.0, 0.0, 1.0]}
    if isinstance(surface, Sphere):
        _smaller(surface.radius, r, i, surface.kind)
        return {"type": G.mjGEOM_SPHERE, "pos": surface.center,
                "size": [surface.radius - r, 0.0, 0.0]}
    if isinstance(surface, Cylinder):
        _smaller(surface.radius, r, i, surface.kind)
        return {"type": G.mjGEOM_CYLINDER, "pos": surface.point, "quat": _z_to(surface.axis),
                "size": [surface.radius - r, _HALF_LENGTH, 0.0]}
    if surface.kind == "ellipsoid":
        radii = np.asarray(getattr(surface, "radii", getattr(surface, "semi_axes", None)),
                           dtype=float)
        rotation = np.asarray(getattr(surface, "rotation", np.eye(3)), dtype=float)
        center = np.asarray(surface.center, dtype=float)
        _smaller(float(np.min(radii)), r, i, surface.kind)
        # The offset of an ellipsoid is not an ellipsoid: shrinking each semi-axis by r
        # is exact at the axes' ends and off by O(r eccentricity) between (r = 1 mm).
        return {"type": G.mjGEOM_ELLIPSOID, "pos": center, "quat": _quat(rotation),
                "size": list(radii - r)}
    raise MujocoModelError(f"surface {i}: kind {surface.kind!r} has no MuJoCo geom; valid "
                           "kinds are ['cylinder', 'ellipsoid', 'heightfield', 'plane', "
                           "'sphere'] (a scan of another kind is a heightfield)")


def _smaller(radius: float, r: float, i: int, kind: str) -> None:
    if radius <= 2.0 * r:
        raise MujocoModelError(f"surface {i} ({kind}): radius {radius:g} m must exceed twice "
                               f"plant.mujoco.tool_radius = {r:g} m")


def build_world(robot: Robot, frame: str, surfaces: SurfaceStack | Sequence[Surface],
                friction: float, options: MujocoOptions, timestep: float) -> MujocoWorld:
    """Build and compile the MuJoCo model of the true world.

    Args:
        robot: The true robot (Pinocchio model with the true masses and payload).
        frame: Contact frame name.
        surfaces: The true surfaces.
        friction: Coulomb coefficient μ (used by MuJoCo only with ``friction = "contact"``).
        options: The ``[plant.mujoco]`` options.
        timestep: MuJoCo step h [s].

    Returns:
        The compiled model with its index maps.

    Raises:
        MujocoUnavailable: MuJoCo is not installed.
        MujocoModelError: A joint or surface MuJoCo cannot represent, or a compile error.
    """
    mujoco = import_mujoco()
    model = robot.model
    fid = robot.frame_id(frame)
    spec = mujoco.MjSpec()
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    spec.option.timestep = float(timestep)
    spec.option.gravity = np.array(model.gravity.linear, dtype=float)
    spec.option.cone = getattr(mujoco.mjtCone, f"mjCONE_{options.cone.upper()}")
    spec.option.impratio = float(options.impratio)
    bodies = [spec.worldbody]
    unbounded, idx_q, idx_v = [], [], []
    for j in range(1, model.njoints):
        joint = model.joints[j]
        kind, axis, unb = _joint_kind(joint)
        placement = model.jointPlacements[j]
        inertia = model.inertias[j]
        body = bodies[model.parents[j]].add_body(
            name=f"body_{model.names[j]}", pos=placement.translation.copy(),
            quat=_quat(placement.rotation))
        body.explicitinertial = True
        body.mass = max(float(inertia.mass), 1e-12)
        body.ipos = np.array(inertia.lever, dtype=float)
        rot = np.array(inertia.inertia, dtype=float)  # about the centre of mass
        body.fullinertia = [rot[0, 0], rot[1, 1], rot[2, 2], rot[0, 1], rot[0, 2], rot[1, 2]]
        jtype = mujoco.mjtJoint.mjJNT_HINGE if kind == "hinge" else mujoco.mjtJoint.mjJNT_SLIDE
        body.add_joint(name=model.names[j], type=jtype, axis=axis,
                       armature=float(model.armature[joint.idx_v]))
        bodies.append(body)
        unbounded.append(unb)
        idx_q.append(joint.idx_q)
        idx_v.append(joint.idx_v)
    if idx_v != list(range(model.nv)):
        raise MujocoModelError("the joints' velocity indices are not in tree order")
    fr = model.frames[fid]
    if fr.parentJoint == 0:
        raise MujocoModelError(f"contact frame {frame!r} is fixed to the world")
    carrier = bodies[fr.parentJoint]
    r = options.tool_radius
    deep = r - START_OVERLAP
    condim = 1 if options.friction == "explicit" else 3
    mu = [float(friction), 0.0, 0.0]
    contact = {"solref": list(options.solref), "solimp": list(options.solimp),
               "condim": condim, "friction": mu, "margin": 0.0}
    pos = fr.placement.translation.copy()
    carrier.add_site(name="contact", pos=pos, quat=_quat(fr.placement.rotation))
    carrier.add_geom(name="tool", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[r, 0.0, 0.0],
                     pos=pos, contype=1, conaffinity=0, **contact)
    stack = list(surfaces)
    for i, surface in enumerate(stack):
        args = _surface_geom(mujoco, surface, deep, i, spec)
        for k in ("pos",):
            args[k] = np.asarray(args[k], dtype=float)
        spec.worldbody.add_geom(name=f"surface_{i}", contype=0, conaffinity=1, **args,
                                **contact)
    try:
        compiled = spec.compile()
    except Exception as err:  # MuJoCo raises ValueError with its compiler's message
        raise MujocoModelError(f"MuJoCo could not compile the world: {err}") from err
    name = mujoco.mj_name2id
    geoms = tuple(name(compiled, mujoco.mjtObj.mjOBJ_GEOM, f"surface_{i}")
                  for i in range(len(stack)))
    return MujocoWorld(model=compiled,
                       site=name(compiled, mujoco.mjtObj.mjOBJ_SITE, "contact"),
                       body=int(compiled.site_bodyid[name(compiled, mujoco.mjtObj.mjOBJ_SITE,
                                                          "contact")]),
                       tool_geom=name(compiled, mujoco.mjtObj.mjOBJ_GEOM, "tool"),
                       surface_geoms=geoms, unbounded=tuple(unbounded), idx_q=tuple(idx_q),
                       idx_v=tuple(idx_v))


def check_model(world: MujocoWorld, robot: Robot, frame: str, q0: np.ndarray,
                states: int = 4, seed: int = 0, tol: float = CHECK_TOLERANCE) -> float:
    """Hold the MuJoCo model to Pinocchio's true model at a few states.

    At q0 (zero velocity) and ``states - 1`` random states near it (joint offsets of up to
    0.3 rad or 3 cm, velocities up to 1 rad/s or 0.1 m/s), compare M(q), the bias forces
    C(q, v) v + g(q) (``pin.rnea`` at zero q̈ against ``qfrc_bias``), the contact point p(q)
    and its Jacobian J(q) (``mj_jacSite`` against the world-aligned frame Jacobian).

    Returns:
        The largest relative difference found.

    Raises:
        MujocoModelError: A relative difference above ``tol``; names the quantity, the
            state and the likely cause.
    """
    mujoco = import_mujoco()
    m = world.model
    d = mujoco.MjData(m)
    model, data = robot.model, robot.model.createData()
    fid = robot.frame_id(frame)
    rng = np.random.default_rng(seed)
    nv = model.nv
    scale = np.array([0.3 if k else 0.03 for k in _hinges(m)])
    worst = 0.0
    for k in range(states):
        dq = np.zeros(nv) if k == 0 else rng.uniform(-1, 1, nv) * scale
        v = np.zeros(nv) if k == 0 else rng.uniform(-1, 1, nv) * scale * 3.3
        q = pin.integrate(model, np.asarray(q0, dtype=float), dq)
        d.qpos[:] = world.qpos(q)
        d.qvel[:] = v
        mujoco.mj_forward(m, d)
        M_mj = np.zeros((nv, nv))
        mujoco.mj_fullM(m, d, M_mj)
        jacp = np.zeros((3, nv))
        mujoco.mj_jacSite(m, d, jacp, None, world.site)
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        bias = pin.rnea(model, data, q, v, np.zeros(nv))
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        p = data.oMf[fid].translation
        J = pin.getFrameJacobian(model, data, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[:3]
        for what, ours, theirs, ref in (
                ("the mass matrix M", M, M_mj, np.linalg.norm(M)),
                ("the bias forces C v + g", bias, d.qfrc_bias, np.linalg.norm(M) * 9.81),
                ("the contact point p", p, d.site_xpos[world.site], 1.0),
                ("the contact Jacobian J", J, jacp, max(np.linalg.norm(J), 1.0))):
            err = float(np.linalg.norm(np.asarray(theirs) - ours) / ref)
            worst = max(worst, err)
            if not err <= tol:
                raise MujocoModelError(
                    f"the MuJoCo model disagrees with Pinocchio's true model in {what}: "
                    f"relative difference {err:.3g} > {tol:g} at q = "
                    f"{np.round(q, 4).tolist()}, v = {np.round(v, 4).tolist()}; the MuJoCo "
                    "world was not built from the true robot (link masses, payload, locked "
                    "joints or gravity differ)")
    return worst


def _hinges(m) -> list[bool]:
    import mujoco

    return [int(t) == int(mujoco.mjtJoint.mjJNT_HINGE) for t in m.jnt_type]
