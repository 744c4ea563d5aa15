"""The true world simulated by MuJoCo: the ``engine="mujoco"`` engine of the Plant front.

:class:`MujocoEngine` is a :class:`~.backends.base.PlantBackend`: the
:class:`~vsc_force.plant.Plant` front validates the calls, keeps the events and projects
states onto the surfaces, as for every engine. The torque
τ is held over each control sample while MuJoCo takes steps of ``timestep``; the joint
disturbance enters as ``qfrc_applied = τ - f̄(t)``. With ``friction = "explicit"`` the
MuJoCo contact is frictionless and the scenario's Coulomb law is applied at the contact
point as the joint force -Jᵀ F_t with F_t = μ Σ f_n t̂, solved consistently with the
normal forces f_n it causes (``forces.interaction_matrix``'s law); with ``"contact"``
MuJoCo's own friction acts, by default on the elliptic cone with the separating term of its
convex cone taken out of each sliding contact's normal reference (``cone_correction``,
:meth:`MujocoPlant._correct`), so that the contact does not hop. The force F is the
force of the robot on the environment in the world frame (``mj_contactForce`` rotated out
of the contact frame). See ``docs/mujoco.md``. :func:`MujocoPlant` is the older
constructor's name for ``Plant(..., engine="mujoco")``.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable, Mapping, Sequence

import numpy as np
import pinocchio as pin

from ..exceptions import InvalidInput, SimulationDiverged
from ..model.disturbances import Disturbance
from ..model.forces import DEFAULT_SLIDING_REGULARIZATION
from ..model.robot import Robot
from ..model.surfaces import Surface, SurfaceStack
from ..validation import real, vector
from . import mujoco_step as per_step
from .backends.base import PlantBackend
from .contact_geometry import ContactGeometry
from .contacts import ObservedContacts
from .front import Plant
from .mujoco_model import MujocoOptions, build_world, check_model, import_mujoco
from .parameters import ContactDynamics, PlantWorld

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
CONE_ITERATIONS = 8
"""Most constraint solves per step of the elliptic cone's correction (MujocoPlant._correct)."""
CONE_TOLERANCE = 1e-6
"""The cone correction's solves stop when T [m/s²] changes by at most this times 1 + T."""

ForceListener = Callable[[float, np.ndarray], None]
"""Called after every MuJoCo step as listener(t, F) with the world force F (3) [N] of the
robot on the environment at the step's start time t [s]: the hook through which a sensor
model (filter, noise) sees the force inside the control sample."""


DEFAULT_TIMESTEP = 0.0003125
"""MuJoCo's step h [s] when neither the options nor the caller give one."""


class MujocoEngine(PlantBackend):
    """The true constrained robot of Eq. (1), simulated by MuJoCo.

    Args:
        plant_world: The front's world (robot, frame, surfaces, friction, disturbance,
            sliding regularization).
        options: The ``[plant.mujoco]`` options.
        timestep: MuJoCo step h [s] when ``options.timestep`` is None.
        max_penetration: A penetration beyond this stops :meth:`advance` [m].
        check_at: A configuration (nq) at which (and near which) the MuJoCo model is
            checked against Pinocchio's (:func:`~.mujoco_model.check_model`); None skips.

    Attributes:
        world: The MuJoCo world (:func:`~.mujoco_model.build_world`).
        force_listener: Called after every MuJoCo step (:data:`ForceListener`), or None.

    Raises:
        MujocoUnavailable: MuJoCo is not installed.
        MujocoModelError: The world cannot be built, or the model check failed.
        InvalidInput: A parameter is out of range.
    """

    name = path = contact = "mujoco"
    active_argument, measures_penetration = "refuse", True

    def __init__(self, plant_world: PlantWorld, options: MujocoOptions | None = None,
                 timestep: float | None = None, max_penetration: float = 0.005,
                 check_at: np.ndarray | None = None):
        self._mj = mujoco = import_mujoco()
        self.plant_world = plant_world
        robot, frame_id = plant_world.robot, plant_world.frame_id
        frame = robot.model.frames[frame_id].name
        self.robot, self.frame, self.frame_id = robot, frame, frame_id
        self.surfaces = plant_world.surfaces
        self.friction = plant_world.parameters.friction
        self._dist = plant_world.disturbance
        self.sliding_regularization = plant_world.parameters.sliding_regularization
        self.check_at = None if check_at is None else np.array(check_at, dtype=float)
        timestep = DEFAULT_TIMESTEP if timestep is None else timestep
        self.options = options or MujocoOptions()
        self.timestep = real(self.options.timestep or timestep, "plant.mujoco.timestep [s]",
                             positive=True)
        self.max_penetration = real(max_penetration, "max_penetration [m]", positive=True)
        self.explicit = self.options.friction == "explicit"
        self._correct_cone = (not self.explicit and self.options.cone_correction
                              and self.options.cone == "elliptic")
        self.world = build_world(robot, frame, self.surfaces, self.friction, self.options,
                                 self.timestep)
        self.model_check_error = None
        if check_at is not None:
            self.model_check_error = check_model(self.world, robot, frame, check_at)
        m = self.world.model
        m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)
        self._data = mujoco.MjData(m)
        self._geometry = ContactGeometry(self.surfaces)
        self._geom_index = {g: i for i, g in enumerate(self.world.surface_geoms)}
        self._pin_data = robot.model.createData()
        self._jac = np.zeros((3, robot.nv))
        self._jdot = np.zeros((3, robot.nv))
        self._f6 = np.zeros(6)
        self._elliptic_code = int(mujoco.mjtCone.mjCONE_ELLIPTIC)
        self.force_listener: ForceListener | None = None
        self._cone_shift: dict = {}  # the cone correction's T of the last step (_correct)
        self._cone_trial: dict = {}

    m = property(lambda self: self.surfaces.m, doc="Number of constraints.")
    nv = property(lambda self: self.robot.nv, doc="Number of joint velocities.")
    nq = property(lambda self: self.robot.nq, doc="Number of configuration coordinates.")

    def portable(self):
        """A pickled front rebuilds its MuJoCo world (MjModel holds the module's state)."""
        return self.name

    def contact_state(self) -> ObservedContacts:
        """The contacts MuJoCo finds, reported after every one of its steps."""
        return ObservedContacts(self.m)

    def reset(self, q: np.ndarray | None, contacts: ObservedContacts) -> None:
        """Clear MuJoCo's data (warm start) and the event list.

        Args:
            q: Optional initial configuration (nq): the contacts present there start
                present; without it every contact starts present (as the rigid plant).
            contacts: The front's contact state.
        """
        self._mj.mj_resetData(self.world.model, self._data)
        self._cone_shift, self._cone_trial = {}, {}
        present = np.ones(self.m, dtype=bool)
        if q is not None:
            q = vector(q, "q", self.nq)
            self._set_state(0.0, q, np.zeros(self.nv))
            self._mj.mj_fwdPosition(self.world.model, self._data)
            present = self._contacts()[0]
        contacts.reset(present)

    # ------------------------------------------------------------------ one step
    def _set_state(self, t: float, q: np.ndarray, v: np.ndarray) -> None:
        d = self._data
        d.time = t
        d.qpos[:] = self.world.qpos(q)
        d.qvel[:] = v

    def _contacts(self):
        """(present (m), contact ids per surface, unit normals into the material (m x 3))."""
        read = per_step.ContactRead(self)
        return read.present, read.ids, read.normals

    def _restore_bias(self, read: per_step.ContactRead) -> np.ndarray | None:
        """Add the contact point's velocity-product acceleration to MuJoCo's reference.

        MuJoCo imposes its soft contact on J q̈ (``efc_aref`` = -b J v - k r) and leaves out
        J̇ v and the surface's curvature, so a contact point whose path curves away from
        the surface (an arm sweeping a plane) settles at the depth (R f - c)/k with c the
        omitted separating acceleration, and lifts off once c > R f (R: MuJoCo's
        regularizer): 49 lift-offs on kinova_plane, c = 0.05 m/s² against R f = 0.026
        m/s² (docs/mujoco.md). With c = -(D J̇ v + ṗᵀ∇²φ ṗ)/‖∇φ‖ per surface (φ > 0
        in the material, Φ̈ = D p̈ + κ) subtracted from the reference of each of its
        contact rows' normal part, the target holds for the true distance.

        Returns:
            The site Jacobian when it was computed on the way (:mod:`.mujoco_step`).
        """
        return per_step.restore_bias(self, read)

    def _solve(self, base: np.ndarray, read: per_step.ContactRead, J: np.ndarray,
               F_t: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        """MuJoCo's q̈ and contact forces with qfrc_applied = τ - f̄(t) - Jᵀ F_t.

        Args:
            base: τ - f̄(t) of the step (nv) [N m].
            read: The step's contacts.
            J: The site Jacobian (3 x nv).
            F_t: The explicit friction (3) [N], or None.

        Returns:
            (normal force per surface (m) [N], MuJoCo's world contact force of the robot on
            the surfaces (3) [N]); q̈ is left in the data.
        """
        return per_step.solve(self, base, read, J, F_t)

    def _accelerate(self, base: np.ndarray, read: per_step.ContactRead, J, direction):
        """q̈ and the forces with the explicit friction consistent with the normal force.

        The total normal force S is affine in the friction magnitude x it is solved with,
        S(x) = S(0) + s x (one soft contact row per surface, fixed active set), so two
        solves give s and a third the fixed point x = S(0) / (1 - s), as the rigid plant
        solves λ with its friction in one system. A friction lagged by one step instead
        rings where s < -1 (46 lift-offs on kinova_plane, docs/mujoco.md); for s ≥ 1 (no
        consistent push, a Painlevé-type case) x = S(0) is used.

        Returns:
            (normal force per surface (m) [N], world force of the robot on the surfaces,
            friction included (3) [N]).
        """
        if self._correct_cone:
            return self._correct(base, read, J)
        normal, F = self._solve(base, read, J, None)
        S0 = float(np.sum(normal))
        if not direction.any() or S0 <= 0.0:
            return normal, F
        slope = (float(np.sum(self._solve(base, read, J, S0 * direction)[0])) - S0) / S0
        x = S0 / (1.0 - slope) if slope < 1.0 else S0
        normal, F = self._solve(base, read, J, x * direction)
        return normal, F + x * direction

    def _correct(self, applied: np.ndarray, read: per_step.ContactRead, J
                 ) -> tuple[np.ndarray, np.ndarray]:
        """MuJoCo's solve with the elliptic cone's separating term out of the normal rows.

        MuJoCo's elliptic cone (its primal cost, ``mj_constraintUpdate``) classifies a
        contact by the residuals jar = J q̈ − a_ref of its rows: N = μ_c jar_n and
        T = ‖μ ⊙ jar_t‖; it is sliding ("middle zone") while jar_n < T, with the normal
        force −D_m μ_c² (jar_n − T). So a sliding contact is held at J_n q̈ = a_ref,n + T,
        not at a_ref,n: with a_ref,t = −b v_t, T ≈ μ b ‖v_t‖ pushes the tool away from the
        surface, and it hops (docs/mujoco.md). Subtracting T from the normal reference
        gives the force −D_m μ_c² (J_n q̈ − a_ref,n) and lifts off only where the normal
        target is met (the complementarity of Coulomb's cone, not of its relaxation). T
        depends on the solution, T = g(T): the solve starts from the last step's T (per
        surface and contact) and takes secant steps on g(T) − T until the T MuJoCo's
        solution gives differs from the one it was solved with by at most
        ``CONE_TOLERANCE`` (1 + T) (at most ``CONE_ITERATIONS`` solves). The friction rows keep
        MuJoCo's reference, so the friction opposes the slip.

        Returns:
            (normal force per surface (m) [N], world force of the robot on them (3) [N]);
            the T found is kept in ``_cone_trial`` for :meth:`_step` to keep.
        """
        mj, m, d = self._mj, self.world.model, self._data
        rows = [(int(read.efc[k]), int(read.dims[k]), k, (i, j))
                for i, contacts in enumerate(read.ids) for j, k in enumerate(contacts)]
        rows = [row for row in rows if row[0] >= 0 and row[1] > 1]
        base = np.array(d.efc_aref)
        shift = np.array([self._cone_shift.get(key, 0.0) for *_, key in rows])

        def apply(x):
            for (s, *_), xi in zip(rows, x, strict=True):
                d.efc_aref[s] = base[s] - xi

        apply(shift)
        self._solve(applied, read, J, None)
        jv = np.zeros(d.nefc)
        friction = d.contact.friction if rows else None
        last = None  # (T, its residual g(T) - T) of the solve before
        for _ in range(CONE_ITERATIONS - 1):
            if not rows:
                break
            mj.mj_mulJacVec(m, d, jv, d.qacc)
            found = np.array([np.linalg.norm(friction[k][:n - 1]
                                             * (jv[s + 1:s + n] - base[s + 1:s + n]))
                              for s, n, k, _ in rows])
            residual = found - shift
            if np.all(np.abs(residual) <= CONE_TOLERANCE * (1.0 + found)):
                shift = found
                break
            # T = g(T) by secant steps (g is affine while the contacts keep their zones):
            # the first step is the plain iteration T <- g(T).
            step = residual.copy()
            if last is not None:
                slope = residual - last[1]
                ok = np.abs(slope) > 1e-12 * (1.0 + np.abs(residual))
                step[ok] = -residual[ok] * (shift[ok] - last[0][ok]) / slope[ok]
            last = (shift, residual)
            shift = np.maximum(shift + step, 0.0)
            apply(shift)
            mj.mj_fwdConstraint(m, d)
        self._cone_trial = {key: x for (*_, key), x in zip(rows, shift, strict=True)}
        return per_step.forces(self, read)

    def _step(self, tau: np.ndarray, contacts: ObservedContacts) -> None:
        """One MuJoCo step (semi-implicit Euler) with the torque held; records events."""
        mj, m, d = self._mj, self.world.model, self._data
        t = float(d.time)
        mj.mj_step1(m, d)  # position and velocity stages, collision
        read = per_step.ContactRead(self)
        J, direction = per_step.direction(self, read, self._restore_bias(read))
        base = tau if self._dist is None else tau - self._dist(t)
        F = self._accelerate(base, read, J, direction)[1]
        self._cone_shift = self._cone_trial
        mj.mj_Euler(m, d)
        if self.force_listener is not None:
            self.force_listener(t, F)
        present = read.present
        if np.any(present != contacts.observed):
            contacts.observe(t, present, read.normals @ (J @ d.qvel))

    # ------------------------------------------------------------------ public
    def advance(self, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray, dt: float,
                substeps: int, contacts: ObservedContacts) -> tuple[np.ndarray, np.ndarray]:
        """Integrate over [t, t + dt] with τ held constant (zero-order hold).

        MuJoCo takes n = round(dt / timestep) steps of dt / n (``substeps`` is the rigid
        plant's and is not used). Contact presence changes are recorded in :attr:`events`.

        Returns:
            (q, v) at t + dt, new arrays.

        Raises:
            InvalidInput: A shape is wrong, a value is not finite or dt ≤ 0.
            SimulationDiverged: The state became non-finite or the contact sphere went
                deeper than ``max_penetration`` into a surface; carries the last state.
        """
        n = max(1, round(dt / self.timestep))
        self.world.model.opt.timestep = dt / n
        self._set_state(t, q, v)
        d = self._data
        for _ in range(n):
            self._step(tau, contacts)
        qpos, qvel = np.array(d.qpos), np.array(d.qvel)
        if not (np.all(np.isfinite(qpos)) and np.all(np.isfinite(qvel))):
            raise self._diverged("the MuJoCo state became non-finite", t + dt, q, v)
        q_new = self.world.configuration(qpos, self.nq)
        depth = self.penetration(q_new)
        if float(np.max(depth)) > self.max_penetration:
            raise self._diverged(
                f"the contact sphere is {float(np.max(depth)):.3g} m deep in surface "
                f"{int(np.argmax(depth))} (max_penetration = {self.max_penetration:g} m)",
                t + dt, q, v)
        return q_new, qvel

    def dynamics(self, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray,
                 mask=None, resolve: bool = False) -> ContactDynamics:
        """MuJoCo's forward dynamics at (q, v, τ, t) (checked inputs); the events are kept.

        ``mask`` and ``resolve`` are not used: MuJoCo decides the contacts.

        Returns:
            q̈, λ (the normal force per unit ‖∇φ_i‖), F, Φ, Φ̇, Φ̈, the present contacts
            and a zero residual (MuJoCo imposes no Baumgarte target); ``f`` is None.
        """
        self._set_state(t, q, v)
        mj, m, d = self._mj, self.world.model, self._data
        mj.mj_fwdPosition(m, d)
        mj.mj_fwdVelocity(m, d)
        read = per_step.ContactRead(self)
        J, direction = per_step.direction(self, read, self._restore_bias(read))
        base = tau if self._dist is None else tau - self._dist(t)
        normal, F = self._accelerate(base, read, J, direction)
        present = read.present
        a = np.array(d.qacc)
        model, data = self.robot.model, self._pin_data
        pin.forwardKinematics(model, data, q, v, a)
        p = pin.updateFramePlacement(model, data, self.frame_id).translation.copy()
        pddot = pin.getFrameClassicalAcceleration(model, data, self.frame_id, _LWA).linear
        pdot = J @ v
        phi, D, w, kappa = self._geometry.evaluate(p, pdot)
        out = ContactDynamics(a=a, lam=normal / w, F=F, f=None,
                              phi=np.array(phi), phi_dot=D @ pdot,
                              phi_ddot=D @ pddot + kappa, active=present,
                              residual=np.zeros(self.m))
        if not (np.all(np.isfinite(a)) and np.all(np.isfinite(F))):
            raise SimulationDiverged(f"the MuJoCo dynamics are not finite at t = {t}", t,
                                     (t, q.copy(), v.copy()))
        return out

    def penetration(self, q: np.ndarray) -> np.ndarray:
        """Depth of the contact sphere in each surface at q (m) [m], 0 where apart.

        MuJoCo's own distance (``mj_fwdPosition``'s contacts), not Φ.
        """
        mj, m, d = self._mj, self.world.model, self._data
        qpos, qvel = np.array(d.qpos), np.array(d.qvel)
        d.qpos[:] = self.world.qpos(vector(q, "q", self.nq))
        mj.mj_fwdPosition(m, d)
        depth = np.zeros(self.m)
        for i, contacts in enumerate(self._contacts()[1]):
            for c in contacts:
                depth[i] = max(depth[i], -float(d.contact.dist[c]))
        d.qpos[:], d.qvel[:] = qpos, qvel
        return depth

    def _diverged(self, what: str, t: float, q, v) -> SimulationDiverged:
        return SimulationDiverged(
            f"MuJoCo simulation diverged at t = {t:.6g} s: {what}. Likely causes: a torque "
            "that chatters (boundary layer too thin for the sample time), a contact "
            "reading the controller cannot use (try plant.mujoco.friction = 'explicit'), "
            "or a timestep too large for plant.mujoco.solref. The last finite state is "
            "attached.", t, (t, np.array(q), np.array(v)))


def MujocoPlant(robot: Robot, frame: str, surfaces: SurfaceStack | Sequence[Surface],
                friction: float = 0.0, disturbance: Disturbance | None = None, *,
                options: MujocoOptions | None = None, timestep: float = DEFAULT_TIMESTEP,
                sliding_regularization: float = DEFAULT_SLIDING_REGULARIZATION,
                max_penetration: float = 0.005, check_at: np.ndarray | None = None) -> Plant:
    """``Plant(..., engine="mujoco")`` under the older constructor's name and arguments.

    Args:
        robot: The true robot (masses and payload of the true world).
        frame: Contact frame name.
        surfaces: The true surfaces (m ≤ 3).
        friction: Coulomb coefficient μ ≥ 0.
        disturbance: Joint-space disturbance f̄(t), or None.
        options: The ``[plant.mujoco]`` options.
        timestep: MuJoCo step h [s] when ``options.timestep`` is None.
        sliding_regularization: v_reg > 0 [m/s] of the explicit friction law.
        max_penetration: A penetration beyond this stops ``advance`` [m].
        check_at: A configuration (nq) at which the MuJoCo model is checked against
            Pinocchio's; None skips.
    """
    return Plant(robot, frame, surfaces, friction, disturbance, engine="mujoco",
                 mujoco=options, timestep=timestep,
                 sliding_regularization=sliding_regularization,
                 max_penetration=max_penetration, check_at=check_at)


def build_mujoco_plant(spec: Mapping, robot: Robot, frame: str, surfaces: SurfaceStack,
                       disturbance: Disturbance | None, sample_time: float, substeps: int,
                       q0: np.ndarray) -> Plant:
    """The MuJoCo plant of a scenario's ``[plant]`` section, checked at q0.

    The default MuJoCo step is the rigid plant's substep, sample_time / substeps.

    Raises:
        InvalidInput: A bad ``[plant.mujoco]`` key or a timestep that does not divide the
            sample time.
        MujocoUnavailable, MujocoModelError: See :class:`MujocoEngine`.
    """
    options = MujocoOptions.from_spec(spec.get("mujoco"))
    h = options.timestep or sample_time / substeps
    n = sample_time / h
    if abs(n - round(n)) > 1e-6 * n or round(n) < 1:
        raise InvalidInput(f"plant.mujoco.timestep = {h:g} s must divide sample_time = "
                           f"{sample_time:g} s into a whole number of steps")
    return MujocoPlant(robot, frame, surfaces, float(spec["friction"]), disturbance,
                       options=options, timestep=h,
                       sliding_regularization=float(spec.get(
                           "sliding_regularization", DEFAULT_SLIDING_REGULARIZATION)),
                       check_at=q0)


def cost_per_sample(plant, experiment, samples: int = 100, repeats: int = 5) -> float:
    """Median wall time of one ``plant.advance`` over a control sample [µs].

    Any plant with the rigid plant's ``advance`` and ``reset``: from the experiment's start
    with the controller's first torque held, ``repeats`` blocks of ``samples`` samples.
    """
    sc = experiment.scenario
    ctrl = experiment.controller
    ctrl.reset()
    tau = ctrl.step(0.0, experiment.q0, experiment.v0, experiment.f0)
    times = []
    for _ in range(repeats):
        plant.reset()
        q, v = experiment.q0.copy(), experiment.v0.copy()
        start = time.perf_counter()
        for k in range(samples):
            q, v = plant.advance(k * sc.sample_time, q, v, tau, sc.sample_time, sc.substeps)
        times.append((time.perf_counter() - start) / samples * 1e6)
    return statistics.median(times)
