"""A controller's models, gains and trajectories packed into the kernel's flat arrays.

:func:`pack` reads a :class:`~vsc_force.controller.VscController` once, at construction,
and returns a :class:`Packed`: ``ipar`` (int64) and ``fpar`` (float64) in the layout of
:mod:`vsc_force.kernels.step_kernels`, the work matrix ``W`` and what the caller must supply per
call (the parent joints whose rotations the kernel reads, trajectories evaluated in
Python). What the kernel cannot evaluate raises :class:`Unsupported`, and the controller
keeps its numpy path.

Supported: planes, spheres and cylinders (exactly these classes, not subclasses); joint,
position and RPY components of Ψ (RPY of at most three frames besides the contact frame);
force selections ``"normal"`` and ``"direction"``; trajectories ``Cosine``, ``Constant``,
``Circle``, ``MinimumJerk`` and ``Table`` (cubic spline), each possibly shifted. Any other
trajectory is evaluated in Python at each step and handed to the kernel.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..exceptions import VscForceError
from ..model.coordinates import JointCoordinate, PositionCoordinate, RpyCoordinate
from ..model.surfaces import Cylinder, Plane, Sphere
from ..model.trajectories import Circle, Constant, Cosine, MinimumJerk, Table, Trajectory, _Shifted
from . import step_kernels as kern


class Unsupported(VscForceError):
    """The compiled step cannot evaluate part of this controller (the message says what)."""


@dataclass
class Packed:
    """The flat arrays of one controller (see :mod:`vsc_force.kernels.step_kernels`).

    Attributes:
        ipar: Integer parameters and offsets.
        fpar: Float parameters.
        W: Work matrix: state, log and scratch rows.
        rows: First row of each region of W, by its R_* index.
        slot_joints: Parent joint of each slot's frame (slot 0: the contact frame).
        external: Trajectories evaluated in Python: (R_* row of the value, trajectory).
    """

    ipar: np.ndarray
    fpar: np.ndarray
    W: np.ndarray
    rows: list[int]
    slot_joints: list[int]
    external: list[tuple[int, Trajectory]] = field(default_factory=list)

    def row(self, k: int) -> np.ndarray:
        """Row k of W (a view)."""
        return self.W[self.rows[k]]


class _Builder:
    """Appends records to growing int and float lists."""

    def __init__(self):
        self.i: list[int] = [0] * kern.HEADER
        self.f: list[float] = []

    def ints(self, values) -> int:
        start = len(self.i)
        self.i.extend(int(x) for x in values)
        return start

    def floats(self, values) -> int:
        start = len(self.f)
        self.f.extend(float(x) for x in np.asarray(values, dtype=float).reshape(-1))
        return start


def _surface(surface) -> tuple[int, list[float]]:
    kind = type(surface)
    if kind is Plane:
        return kern.SURF_PLANE, [*surface.point, *surface.normal, 0.0, 0.0]
    if kind is Sphere:
        return kern.SURF_SPHERE, [*surface.center, 0.0, 0.0, 0.0, surface.radius, surface._sign]
    if kind is Cylinder:
        return kern.SURF_CYLINDER, [*surface.point, *surface.axis, surface.radius, surface._sign]
    raise Unsupported(f"surface {kind.__name__} is not one of Plane, Sphere, Cylinder")


def _slot_of(frame_id: int, frames: list[int]) -> int:
    if frame_id not in frames:
        if len(frames) == kern.MAX_SLOTS:
            raise Unsupported(f"RPY components of more than {kern.MAX_SLOTS - 1} frames besides "
                              "the contact frame")
        frames.append(frame_id)
    return frames.index(frame_id)


def _psi(component, frames: list[int]) -> tuple[list[int], list[float]]:
    kind = type(component)
    pad = [0.0] * kern.PSI_FSTRIDE
    if kind is JointCoordinate:
        c = component
        return ([kern.PSI_JOINT, c._idx_q, c._idx_v, c._nq], [c._k, *pad[1:]])
    if kind is PositionCoordinate:
        c = component
        return [kern.PSI_POSITION, 0, 0, 0], [*c._kd, *c._o, *pad[6:]]
    if kind is RpyCoordinate:
        c = component
        R0T = np.eye(3) if c._R0T is None else np.asarray(c._R0T, dtype=float)
        slot = _slot_of(c._fid, frames)
        return [kern.PSI_RPY, c._k, slot, 0], [c._scale, *R0T.reshape(-1)]
    raise Unsupported(f"Psi component {kind.__name__} is not one of JointCoordinate, "
                      "PositionCoordinate, RpyCoordinate")


def _trajectory(traj: Trajectory, b: _Builder) -> tuple[int, int, int, int, int]:
    """Pack a trajectory: (kind, dim, fpar offset, i0, i1); EXTERNAL when unsupported."""
    offset = np.zeros(traj.dim)
    base = traj
    while type(base) is _Shifted:
        offset = offset + base.offset
        base = base.base
    kind = type(base)
    dim = traj.dim
    if kind is Cosine:
        o = b.floats(offset)
        b.floats(np.concatenate([base.offset, base.amplitude, base.omega, base.phase]))
        return kern.TRAJ_COSINE, dim, o, 0, 0
    if kind is Constant:
        o = b.floats(offset)
        b.floats(base.c)
        return kern.TRAJ_CONSTANT, dim, o, 0, 0
    if kind is Circle:
        o = b.floats(offset)
        b.floats(np.concatenate([base.center, [base.radius, base.period, base.phase,
                                               base.ramp]]))
        return kern.TRAJ_CIRCLE, dim, o, base.axes[0], base.axes[1]
    if kind is MinimumJerk:
        o = b.floats(offset)
        b.floats(np.concatenate([base.start, base.goal, [base.duration, base.t0]]))
        return kern.TRAJ_MINJERK, dim, o, 0, 0
    spline = getattr(base, "_spline", None)
    if (kind is Table and spline is not None and spline.c.ndim == 3 and spline.c.shape[0] == 4
            and spline.c.shape[2] == dim and spline.axis == 0):
        o = b.floats(offset)
        b.floats(spline.x)
        b.floats(np.ascontiguousarray(spline.c))
        return kern.TRAJ_TABLE, dim, o, len(spline.x), 0
    return kern.TRAJ_EXTERNAL, dim, 0, 0, 0


def _support_mask(model, frame_id: int) -> tuple[int, list[int]]:
    """(parent joint, 0/1 per velocity index: the joints that move the frame)."""
    joint = model.frames[frame_id].parentJoint
    mask = [0] * model.nv
    for j in model.supports[joint]:
        if j > 0:
            jm = model.joints[j]
            for k in range(jm.idx_v, jm.idx_v + jm.nv):
                mask[k] = 1
    return joint, mask


def pack(controller) -> Packed:
    """The kernel's arrays for a controller (read once; the controller is not changed).

    Raises:
        Unsupported: A surface, Ψ component or force selection the kernel cannot evaluate.
    """
    coords = controller.coordinates
    robot = coords.robot
    model = robot.model
    m, nv = coords.m, coords.nv
    n = nv - m
    if nv < 2:
        raise Unsupported("nv < 2 (Pinocchio's 1-column matrices have another layout)")
    b = _Builder()
    b.i[kern.H_NV], b.i[kern.H_NQ], b.i[kern.H_M] = nv, model.nq, m
    b.i[kern.H_KIND] = {"vsc": kern.KIND_VSC, "nominal": kern.KIND_NOMINAL,
                     "none": kern.KIND_NONE}[controller.kind]

    codes, records = zip(*(_surface(s) for s in coords.surfaces), strict=True)
    b.i[kern.H_SURF_I] = b.ints(codes)
    b.i[kern.H_SURF_F] = b.floats(np.concatenate(records))

    frames = [coords.frame_id]
    psi = [_psi(c, frames) for c in coords.psi]
    b.i[kern.H_PSI_I] = b.ints([x for p in psi for x in p[0]])
    b.i[kern.H_PSI_F] = b.floats([x for p in psi for x in p[1]])
    b.i[kern.H_NSLOT] = len(frames)
    slot_joints, masks, slot_floats = [], [], []
    for fid in frames:
        joint, mask = _support_mask(model, fid)
        placement = model.frames[fid].placement
        slot_joints.append(joint)
        masks.extend(mask)
        slot_floats.extend([*placement.rotation.reshape(-1), *placement.translation])
    b.i[kern.H_MASK_I] = b.ints(masks)
    b.i[kern.H_SLOT_F] = b.floats(slot_floats)

    selection = controller.force_selection
    if selection.kind == "direction":
        T = np.array(selection.directions, dtype=float)
        if T.shape != (m, 3):
            raise Unsupported(f"the force selection has {T.shape[0]} direction(s) for "
                              f"m = {m} (the numpy path reports it)")
        b.i[kern.H_SEL] = kern.SEL_DIRECTION
        b.i[kern.H_SEL_F] = b.floats(T)
    else:
        b.i[kern.H_SEL] = kern.SEL_NORMAL

    g = controller.gains
    b.i[kern.H_GAIN_F] = b.floats(np.concatenate([g.Kf, g.Kp, g.Ks, [g.eps1,
                                                                  g.boundary_layer]]))
    bd = controller.bounds
    b.i[kern.H_BOUND_F] = b.floats([bd.delta_M, bd.delta_C, bd.delta_g, bd.delta_B, bd.delta_F,
                                 bd.gamma])

    external = []
    for header, traj, row in ((kern.H_TRP_I, controller.position_trajectory, kern.R_RPD),
                              (kern.H_TRF_I, controller.force_trajectory, kern.R_FD)):
        if traj.dim != (n if header == kern.H_TRP_I else m):
            raise Unsupported("trajectory dimension mismatch")
        record = _trajectory(traj, b)
        b.i[header] = b.ints(record)
        if record[0] == kern.TRAJ_EXTERNAL:
            external.append((row, traj))

    ns = len(frames)
    rows, total = [], 0
    for a, per_nv, per_m, per_slot in kern.ROW_SIZES:
        rows.append(total)
        total += a + per_nv * nv + per_m * m + per_slot * ns
    b.i[kern.H_ROW_I] = b.ints(rows)
    if not b.f:
        b.f.append(0.0)
    W = np.zeros((total, max(nv, 3)))
    return Packed(ipar=np.array(b.i, dtype=np.int64), fpar=np.array(b.f, dtype=float), W=W,
                  rows=rows, slot_joints=slot_joints, external=external)
