"""The compiled plant engine: numba kernels over Pinocchio's buffers.

Per RK4 stage ``pin.aba``, ``pin.computeMinverse`` and one call of the kernel of
:mod:`vsc_force.kernels.plant_stage`, which reads Pinocchio's buffers in place and
reports events and failures by status codes.
"""

from __future__ import annotations

import contextlib

import numpy as np
import pinocchio as pin

from ...exceptions import InvalidInput, InvalidSurface
from ...kernels import plant_stage as plant_kernel
from ...kernels.jit import jit_available
from ...validation import vector
from ..contacts import ContactSet
from ..parameters import ContactDynamics, PlantWorld, SampleForces
from .base import (
    FAILURES,
    WORLD,
    PlantBackend,
    check_rank,
    diverged,
    failed,
    not_finite,
    residual_exceeded,
)

_RK4_NODES = (0.0, 0.5, 0.5, 1.0)
"""The RK4 stage times as fractions of the substep."""


class CompiledBackend(PlantBackend):
    """The numba engine; the same results as the reference engine to round-off."""

    name = "compiled"
    path = "compiled"

    @classmethod
    def unavailable(cls, world: PlantWorld | None) -> str:
        """Numba missing or switched off, or a joint or surface the kernel lacks."""
        ok, reason = jit_available()
        if not ok or world is None:
            return reason
        return plant_kernel.unsupported(world.model, world.surfaces, world.disturbance)

    def __init__(self, world: PlantWorld):
        super().__init__(world)
        plant_kernel.ensure_compiled()
        p = world.parameters
        self.kernel = plant_kernel.PlantKernel(world.model, world.data, world.frame_id,
                                               list(world.surfaces), world.disturbance,
                                               p.unilateral, p.kd, p.kp)
        self._synced: list[int] | None = None
        # The (t, q, v) whose pin.aba and computeMinverse the data hold (set by _evaluate,
        # cleared by advance), with that effective torque: advance's first stage reuses them.
        self._held: tuple | None = None
        self._held_tb = np.zeros(world.model.nv)

    @property
    def checks_state(self) -> bool:
        """True: ``plant_kernel.begin`` checks lengths and finiteness in one pass."""
        return True  # plant_kernel.begin checks lengths and finiteness in one pass

    def _sync(self, contacts: ContactSet) -> None:
        """Give the kernel the front's active set when it changed since the last call."""
        if contacts.idx is not self._synced:
            self.kernel.set_active(contacts.idx)
            self._synced = contacts.idx

    # ------------------------------------------------------------------ dynamics
    def _evaluate(self, t, q, v, tau, mask, resolve) -> int:
        """Pinocchio's ``aba`` and M⁻¹ at (q, v, τ), then the kernel; its status code."""
        K, w, p = self.kernel, self.world, self.world.parameters
        tb = None
        if not K.python_disturbance:  # τ - f̄(t) by the kernel, as advance forms it
            with contextlib.suppress(TypeError):  # not a float64 vector: the Python form
                tb = K.tb if plant_kernel.effective(K.ptrs, tau, float(t)) == 0 else None
        if tb is None:
            tb = w.tau_eff(t, tau)
        self._held = None
        pin.aba(w.model, w.data, q, v, tb, WORLD)
        pin.computeMinverse(w.model, w.data)
        if not K.python_disturbance:
            self._held_tb[:] = tb
            self._held = (t, q, v)
        return plant_kernel.evaluate(K.ptrs, v, mask, bool(resolve), p.friction,
                                     p.sliding_regularization)

    def _check(self, code: int, t, q, v, mask) -> None:
        """Raise what a failure code of :meth:`_evaluate` or a near loss of rank means."""
        K = self.kernel
        if code in (plant_kernel.AT_CENTRE, plant_kernel.ON_AXIS):
            raise InvalidSurface(plant_kernel.FAILURES[code])
        if not K.rank_is_clear():  # near a loss of rank: the SVD test decides
            check_rank(q, K.D, K.J, K.w, [int(i) for i in np.flatnonzero(mask)])
        if code == plant_kernel.SINGULAR:
            raise np.linalg.LinAlgError(plant_kernel.FAILURES[code])
        if code == plant_kernel.NON_FINITE:
            name = plant_kernel.OUTPUT_NAMES[K.info()[0]]
            raise not_finite(t, name, K.outputs[name].copy(), q, v)

    def dynamics(self, t, q, v, tau, mask, resolve) -> ContactDynamics:
        """See :meth:`PlantBackend.dynamics`."""
        K = self.kernel
        mask = np.ascontiguousarray(mask, dtype=bool)
        code = self._evaluate(t, q, np.ascontiguousarray(v), tau, mask, resolve)
        self._check(code, t, q, v, mask)
        out = {name: x.copy() for name, x in K.outputs.items()}
        return ContactDynamics(f=None, phi=K.phi.copy(), active=K.enforced.astype(bool), **out)

    def sample(self, t, q, v, tau, mask, resolve) -> SampleForces:
        """See :meth:`PlantBackend.sample`: the kernel's buffers, no copies."""
        K = self.kernel
        code = self._evaluate(t, q, v, tau, mask, resolve)
        if code or not K.rank_is_clear():  # rare: raise what dynamics() would
            self._check(code, t, q, v, mask)
        out = K.outputs
        return SampleForces(out["F"], K.phi, out["lam"], K.enforced)

    # ------------------------------------------------------------------ integration
    def advance(self, t, q, v, tau, dt, substeps, contacts: ContactSet):
        """See :meth:`PlantBackend.advance`."""
        K, w, p = self.kernel, self.world, self.world.parameters
        self._sync(contacts)
        h = dt / substeps
        ptrs = K.ptrs
        args = (t, h, substeps, p.friction, p.sliding_regularization, p.max_residual)
        try:
            code = plant_kernel.begin(ptrs, q, v, tau, *args)
        except TypeError:  # not float64 vectors: convert them (or raise the usual error)
            q, v, tau = self._converted(q, v, tau)
            code = plant_kernel.begin(ptrs, q, v, tau, *args)
        if code >= plant_kernel.DIVERGED:  # a wrong length or a non-finite entry
            self._converted(q, v, tau)
            raise InvalidInput(f"q, v and tau must be finite vectors of nq = {w.model.nq}, "
                               f"nv = {w.model.nv} and nv numbers")
        model, data = w.model, w.data
        aba, minverse, stage = pin.aba, pin.computeMinverse, plant_kernel.stage
        qb, vb, tb = K.qb, K.vb, K.tb
        free = plant_kernel.FREE
        constrained = code == 0
        # A disturbance the kernel cannot evaluate is subtracted here, at each RK4 stage's
        # time t + k h + c_j h (c = 0, 1/2, 1/2, 1); otherwise the kernel sets tb itself.
        dist = w.disturbance if K.python_disturbance else None
        if dist is not None:
            tau = K.tau.copy()
        held, self._held = self._held, None
        # The loop's reading evaluated the dynamics at this very (t, q, v) (Plant.sample):
        # the first stage shifts that ABA to the new torque instead of repeating it.
        reused = (held is not None and held[1] is q and held[2] is v and held[0] == t
                  and plant_kernel.reuse(ptrs, self._held_tb) == 0)
        for i in range(4 * substeps):
            if i or not reused:
                if dist is not None:
                    k, j = divmod(i, 4)
                    tb[:] = tau - dist(t + k * h + _RK4_NODES[j] * h)
                aba(model, data, qb, vb, tb, WORLD)
                if constrained:
                    minverse(model, data)
            code = stage(ptrs)
            if code:
                if code > free:
                    code = self._event(code, h, dt, substeps, contacts)
                constrained = code == 0
        if contacts.idx:
            # The returned state is guarded too (substeps check their start states).
            pin.forwardKinematics(model, data, K.q)
            code = plant_kernel.guard(ptrs)
            if code == plant_kernel.DIVERGED:
                i, phi = K.info()
                raise residual_exceeded(i, phi, p.max_residual, t + dt, K.q, K.v, dt, substeps)
            if code:
                raise InvalidSurface(plant_kernel.FAILURES[code])
        return K.q.copy(), K.v.copy()

    def _converted(self, q, v, tau):
        """q, v, τ as float vectors of the right lengths, or the front's InvalidInput."""
        nq, nv = self.world.model.nq, self.world.model.nv
        return (vector(q, f"q (nq = {nq})", nq), vector(v, f"v (nv = {nv})", nv),
                vector(tau, f"tau (nv = {nv})", nv))

    def _event(self, code, h, dt, substeps, contacts: ContactSet) -> int:
        """Handle a kernel code above FREE: raise, record lift-offs, check touch-down.

        Returns:
            The code for the next stage: 0 (constrained) or FREE.
        """
        K = self.kernel
        tk = K.substep_time()
        if code == plant_kernel.DIVERGED:
            i, phi = K.info()
            raise residual_exceeded(i, phi, self.world.parameters.max_residual, tk, K.q, K.v,
                                    dt, substeps)
        if code == plant_kernel.NON_FINITE:
            raise diverged("the state became non-finite", tk, K.q, K.v, dt, substeps)
        if code in plant_kernel.FAILURES:
            message = plant_kernel.FAILURES[code]
            err = (np.linalg.LinAlgError(message) if code == plant_kernel.SINGULAR
                   else InvalidSurface(message))
            raise failed(err, tk, K.q, K.v, dt, substeps) from err
        if code & plant_kernel.LIFTED:
            contacts.released(tk, K.active(), K.lift_offs())
            self._synced = contacts.idx  # the kernel already holds this set
        if code & plant_kernel.TOUCH:
            q, v = K.qn.copy(), K.vn.copy()
            try:
                with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
                    q, v = contacts.touch_down(tk + h, q, v)
            except FAILURES as err:
                raise failed(err, tk, K.q, K.v, dt, substeps) from err
            self._sync(contacts)
            K.q[:] = K.qb[:] = q
            K.v[:] = K.vb[:] = v
        return 0 if contacts.idx else plant_kernel.FREE
