"""A controller's models, gains and trajectories packed into the kernel's flat arrays.

:func:`pack` reads a :class:`~vsc_force.control.controller.VscController` once, at
construction, and returns a :class:`Packed`: ``ipar`` (int64) and ``fpar`` (float64) at
the offsets of :data:`vsc_force.kernels.step_kernels.STEP`, the work matrix ``W`` and what
the caller must supply per call. Every surface, Ψ component and trajectory gives its own
record (``kernel_record()``, :mod:`vsc_force.kernels.layout`); a surface or Ψ component
without one raises :class:`Unsupported` (the controller keeps its numpy path), a
trajectory without one is evaluated in Python at each step and handed to the kernel.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..exceptions import Unsupported
from ..model.trajectories import Trajectory
from . import layout
from . import step_kernels as kern


@dataclass
class Packed:
    """The flat arrays of one controller (see :mod:`vsc_force.kernels.step_kernels`).

    Attributes:
        ipar: Integer parameters and offsets.
        fpar: Float parameters.
        W: Work matrix: state, log and scratch rows.
        slot_joints: Parent joint of each slot's frame (slot 0: the contact frame).
        external: Trajectories evaluated in Python: (the R_* regions of their value and
            two derivatives, the trajectory).
    """

    ipar: np.ndarray
    fpar: np.ndarray
    W: np.ndarray
    slot_joints: list[int]
    external: list[tuple[tuple[int, int, int], Trajectory]] = field(default_factory=list)

    def row(self, region: int) -> np.ndarray:
        """The first row of the W region ``region`` (an R_* constant), a view."""
        return self.W[self.ipar[region]]


def _surface(surface) -> layout.KernelRecord:
    record = layout.record_of(surface)
    if record is None:
        raise Unsupported(f"surface {type(surface).__name__} has no compiled form (no "
                          "kernel_record)")
    return record


def _psi(component, frames: list[int]) -> tuple[list[int], list[float]]:
    """(ints, floats) of a Ψ component, its frame (RPY) given a slot of ``frames``."""
    record = layout.record_of(component)
    if record is None:
        raise Unsupported(f"Psi component {type(component).__name__} has no compiled form "
                          "(no kernel_record)")
    ints = list(record.ints)
    if record.frame >= 0:
        if record.frame not in frames:
            if len(frames) == kern.MAX_SLOTS:
                raise Unsupported(f"RPY components of more than {kern.MAX_SLOTS - 1} frames "
                                  "besides the contact frame")
            frames.append(record.frame)
        ints.append(frames.index(record.frame))
    ints = [record.code, *ints] + [0] * (layout.PSI_ISTRIDE - 1 - len(ints))
    return ints, list(layout.padded(record.floats, layout.PSI_FSTRIDE))


def _trajectory(traj: Trajectory) -> tuple[list[int], tuple[float, ...]]:
    """(ints, floats) of a trajectory; TRAJ_EXTERNAL when it has no record."""
    record = layout.record_of(traj)
    if record is None:
        return [layout.TRAJ_EXTERNAL, traj.dim, 0, 0], ()
    ints = list(record.ints) + [0] * (layout.TRAJ_ISTRIDE - 2 - len(record.ints))
    return [record.code, traj.dim, *ints], record.floats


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
    model = coords.robot.model
    m, nv = coords.m, coords.nv
    n = nv - m
    if nv < 2:
        raise Unsupported("nv < 2 (Pinocchio's 1-column matrices have another layout)")
    ints: dict[str, list[int]] = {}
    floats: dict[str, np.ndarray] = {}

    records = [_surface(s) for s in coords.surfaces]
    ints["surface codes"] = [r.code for r in records]
    floats["surfaces"] = layout.surface_block(records)
    frames = [coords.frame_id]
    psi = [_psi(c, frames) for c in coords.psi]
    ints["psi ints"] = [x for p in psi for x in p[0]]
    floats["psi floats"] = np.array([x for p in psi for x in p[1]])
    slot_joints, masks, slot_floats = [], [], []
    for fid in frames:
        joint, mask = _support_mask(model, fid)
        placement = model.frames[fid].placement
        slot_joints.append(joint)
        masks.extend(mask)
        slot_floats.extend([*placement.rotation.reshape(-1), *placement.translation])
    ints["slot masks"] = masks
    ints["contact columns"] = [c for c in range(nv) if masks[c]]
    floats["slot placements"] = np.array(slot_floats)

    selection = controller.force_selection
    if selection.kind == "direction":
        T = np.array(selection.directions, dtype=float)
        if T.shape != (m, 3):
            raise Unsupported(f"the force selection has {T.shape[0]} direction(s) for "
                              f"m = {m} (the numpy path reports it)")
        floats["selection directions"] = T
    g = controller.gains
    floats["gains"] = np.concatenate([g.Kf, g.Kp, g.Ks, [g.eps1, g.boundary_layer]])
    bd = controller.bounds
    floats["bounds"] = np.array([bd.delta_M, bd.delta_C, bd.delta_g, bd.delta_B, bd.delta_F,
                                 bd.gamma])

    external = []
    for name, traj, rows, dim in (("position trajectory", controller.position_trajectory,
                                   (kern.R_RPD, kern.R_DRPD, kern.R_DDRPD), n),
                                  ("force trajectory", controller.force_trajectory,
                                   (kern.R_FD, kern.R_FD1, kern.R_FD2), m)):
        if traj.dim != dim:
            raise Unsupported("trajectory dimension mismatch")
        ints[name], floats[f"{name} floats"] = _trajectory(traj)
        if ints[name][0] == layout.TRAJ_EXTERNAL:
            external.append((rows, traj))

    ns = len(frames)
    rows = {name: a + per_nv * nv + per_m * m + per_slot * ns
            for name, (a, per_nv, per_m, per_slot) in kern.ROW_SIZES.items()}
    flat = {name: np.asarray(x, dtype=float).reshape(-1) for name, x in floats.items()}
    ipar, totals = kern.STEP.build({**{k: v.size for k, v in flat.items()}, **rows}, ints)
    ipar[kern.H_NV], ipar[kern.H_NQ], ipar[kern.H_M] = nv, model.nq, m
    ipar[kern.H_KIND] = {"vsc": kern.KIND_VSC, "nominal": kern.KIND_NOMINAL,
                         "none": kern.KIND_NONE}[controller.kind]
    ipar[kern.H_SEL] = (kern.SEL_DIRECTION if selection.kind == "direction"
                        else kern.SEL_NORMAL)
    ipar[kern.H_NSLOT] = ns
    ipar[kern.H_NSUP] = len(ints["contact columns"])
    fpar = np.zeros(max(totals["f"], 1))
    for name, x in flat.items():
        slot = kern.STEP.slot(name)
        fpar[ipar[slot]:ipar[slot] + x.size] = x
    W = np.zeros((totals["w"], max(nv, 3)))
    return Packed(ipar=ipar, fpar=fpar, W=W, slot_joints=slot_joints, external=external)
