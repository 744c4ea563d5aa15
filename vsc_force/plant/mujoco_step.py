"""The MuJoCo engine's per-step work with as little Python as MuJoCo's API allows.

Every MuJoCo step of :class:`~vsc_force.plant.mujoco_plant.MujocoPlant` finds the tool's
contacts, adds the omitted velocity-product term to their normal references, solves
MuJoCo's constraints with the explicit friction (or the cone correction) and reads the
contact forces. Done with numpy on arrays of one to four entries, each of these costs
more in Python than MuJoCo's own step: this module does the same arithmetic on Python
floats over one read of MuJoCo's contact arrays per step (``d.contact`` builds a new
wrapper at every access), keeps the site Jacobian of the step instead of asking MuJoCo
for it twice, and evaluates the disturbance once per step instead of once per solve.
"""

from __future__ import annotations

import math

import numpy as np


class ContactRead:
    """One step's contacts of the tool: which surfaces, which contact rows, the normals.

    Attributes:
        present: Whether each surface is touched (m, bool).
        ids: MuJoCo contact indices per surface.
        normals: Unit normals into each touched surface's material (m x 3).
        frames: Each contact's frame (ncon x 9) as read once this step.
        flipped: Per contact whether the tool is geom2 (its force on the tool is then
            the force of the robot on the surface with the opposite sign).
    """

    __slots__ = ("dims", "efc", "flipped", "frames", "ids", "normals", "present")

    def __init__(self, plant):
        d = plant._data
        m = plant.m
        self.present = present = np.zeros(m, dtype=bool)
        self.ids = ids = [[] for _ in range(m)]
        self.normals = normals = np.zeros((m, 3))
        self.flipped: dict[int, bool] = {}
        n = d.ncon
        if n == 0:
            self.frames = self.dims = self.efc = None
            return
        con = d.contact
        self.frames, self.dims, self.efc = con.frame, con.dim, con.efc_address
        index, tool = plant._geom_index, plant.world.tool_geom
        for c, (g1, g2) in enumerate(con.geom.tolist()):
            other = g1 if g2 == tool else g2 if g1 == tool else -1
            i = index.get(other, -1)
            if i < 0:
                continue
            present[i] = True
            ids[i].append(c)
            self.flipped[c] = g2 == tool
            # The frame's first row points from geom1 to geom2; into the surface is from
            # the tool to the surface geom.
            normal = self.frames[c, :3]
            normals[i] = normal if g2 == other else -normal


def forces(plant, read: ContactRead) -> tuple[np.ndarray, np.ndarray]:
    """(normal force per surface (m) [N], world force of the robot on them (3) [N])."""
    mj, model, d, f6 = plant._mj, plant.world.model, plant._data, plant._f6
    normal = np.zeros(plant.m)
    F = np.zeros(3)
    frames = read.frames
    for i, contacts in enumerate(read.ids):
        for c in contacts:
            mj.mj_contactForce(model, d, c, f6)
            # f6[:3] in the contact frame is the force on geom2 (pushing it along the
            # frame's normal); the surface is geom2 unless the tool is.
            world = frames[c].reshape(3, 3).T @ f6[:3]
            if read.flipped[c]:
                world = -world
            normal[i] += f6[0]
            F += world
    return normal, F


def site_jacobian(plant) -> np.ndarray:
    """The contact site's translational Jacobian (3 x nv), into the plant's buffer."""
    plant._mj.mj_jacSite(plant.world.model, plant._data, plant._jac, None, plant.world.site)
    return plant._jac


def restore_bias(plant, read: ContactRead) -> np.ndarray | None:
    """The velocity-product term out of the contacts' normal references (see the plant).

    Returns:
        The site Jacobian (3 x nv) when it was computed on the way, else None.
    """
    present = read.present
    if not present.any():
        return None
    mj, m, d = plant._mj, plant.world.model, plant._data
    site = d.site_xpos[plant.world.site]
    mj.mj_jacDot(m, d, plant._jdot, None, site, plant.world.body)
    J = site_jacobian(plant)
    qvel = d.qvel
    pdot = J @ qvel
    _, D, w, kappa = plant._geometry.evaluate(np.array(site), pdot)
    c = (-(D @ (plant._jdot @ qvel) + kappa) / w).tolist()
    elliptic = m.opt.cone == plant._elliptic_code
    dims, efc = read.dims, read.efc
    aref = d.efc_aref
    for i in np.flatnonzero(present).tolist():
        for k in read.ids[i]:
            start = int(efc[k])
            if start < 0:
                continue
            dim = int(dims[k])
            rows = 1 if (dim == 1 or elliptic) else 2 * (dim - 1)
            aref[start:start + rows] -= c[i]
    return J


def direction(plant, read: ContactRead, J: np.ndarray | None
              ) -> tuple[np.ndarray, np.ndarray]:
    """(J (3 x nv), μ t̂ (3)): the plant's explicit friction per newton of normal force."""
    from .contact_geometry import tangential_velocity

    if J is None:
        J = site_jacobian(plant)
    if not (plant.explicit and plant.friction) or not read.present.any():
        return J, np.zeros(3)
    vt = tangential_velocity(read.normals[read.present], J @ plant._data.qvel)
    that = vt / max(math.sqrt(float(vt @ vt)), plant.sliding_regularization)
    return J, plant.friction * that


def solve(plant, base: np.ndarray, read: ContactRead, J: np.ndarray, F_t: np.ndarray | None
          ) -> tuple[np.ndarray, np.ndarray]:
    """MuJoCo's q̈ and contact forces with qfrc_applied = base - Jᵀ F_t.

    ``base`` is τ - f̄(t) of the step; F_t None (or zero) is no explicit friction.
    """
    mj, m, d = plant._mj, plant.world.model, plant._data
    if F_t is None or not F_t.any():
        d.qfrc_applied[:] = base - J.T @ np.zeros(3)
    else:
        d.qfrc_applied[:] = base - J.T @ F_t
    mj.mj_fwdActuation(m, d)
    mj.mj_fwdAcceleration(m, d)
    mj.mj_fwdConstraint(m, d)
    return forces(plant, read)
