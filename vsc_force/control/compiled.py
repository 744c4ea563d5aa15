"""The compiled controller step: three Pinocchio calls and one numba kernel.

:class:`FastStep` owns its own ``pin.Data`` and reads, through numpy views that eigenpy
hands out without copying (``data.M``, ``data.C``, ``data.g``, ``data.J``, ``data.dJ``,
``data.oMi[j].rotation`` and ``.translation``), what

- ``pin.crba`` (M, upper triangle),
- ``pin.computeGeneralizedGravity`` (g),
- ``pin.computeCoriolisMatrix`` (C, and on the way the world joint Jacobians J and their
  time variation J̇, the same arrays ``computeJointJacobiansTimeVariation`` fills)

leave there, and hands their addresses, with those of the packed parameters and the work
matrix, to :func:`vsc_force.kernels.step_entry.vsc_step_at` in one int64 table: one
compiled call per step, five arguments. The kernel checks the sample (lengths, finite
entries, the time order) before it changes anything, so that a good sample costs no check
in Python. Per call nothing is allocated but the returned torque's copy.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..exceptions import InvalidInput, InvalidSurface
from ..kernels import step_entry as entry
from ..kernels import step_kernels as kern
from ..kernels.layout import SURFACE_FAILURES
from ..kernels.packing import Packed, Unsupported, pack
from .inputs import StepInputs, raise_bad_state, raise_not_finite

entry.ensure_compiled()


def _jacobians_from_coriolis(model: pin.Model) -> bool:
    """Whether computeCoriolisMatrix leaves the J, J̇ of computeJointJacobiansTimeVariation."""
    rng = np.random.default_rng(0)
    q = pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq))
    v = rng.normal(size=model.nv)
    d1, d2 = model.createData(), model.createData()
    pin.computeCoriolisMatrix(model, d1, q, v)
    pin.computeJointJacobiansTimeVariation(model, d2, q, v)
    return bool(np.array_equal(d1.J, d2.J) and np.array_equal(d1.dJ, d2.dJ))


class FastStep:
    """One controller's compiled step, with its buffers.

    Args:
        controller: A :class:`~vsc_force.controller.VscController` (read once).

    Raises:
        Unsupported: The kernel cannot evaluate this controller (the numpy path can).
    """

    def __init__(self, controller):
        packed: Packed = pack(controller)
        self.packed = packed
        model = controller.coordinates.robot.model
        self._model = model
        self._robot_nq, self._robot_nv = model.nq, model.nv
        # Names the bad entry when the kernel refuses its inputs (STATUS_BAD_INPUT).
        self._inputs = StepInputs(model.nq, model.nv, controller.m)
        self.refuse = self._inputs.refuse
        self._data = data = model.createData()
        self._M, self._C, self._g = data.M, data.C, data.g
        self._J, self._dJ = data.J, data.dJ
        joints = packed.slot_joints
        rotations = [data.oMi[j].rotation for j in joints]
        rotations += [rotations[0]] * (kern.MAX_SLOTS - len(rotations))
        self._rots = tuple(rotations)
        self._trans = data.oMi[joints[0]].translation
        for name, view in (("M", self._M), ("C", self._C), ("J", self._J), ("dJ", self._dJ),
                           ("rotation", self._rots[0])):
            if not (view.flags.f_contiguous and not view.flags.c_contiguous
                    and view.flags.writeable and view.dtype == np.float64):
                raise Unsupported(f"data.{name} is not a writeable Fortran-ordered float64 "
                                  "view (eigenpy layout)")
        for name, view in (("g", self._g), ("translation", self._trans)):
            if not (view.flags.c_contiguous and view.dtype == np.float64):
                raise Unsupported(f"data.{name} is not a contiguous float64 view")
        # computeJointJacobiansTimeVariation is only called if computeCoriolisMatrix does
        # not already leave the same J and J̇ (it does in Pinocchio 2.6 to 4).
        self._extra_jacobians = not _jacobians_from_coriolis(model)
        self._ipar, self._fpar, self._W = packed.ipar, packed.fpar, packed.W
        self._external = [(*(packed.row(r) for r in rows), traj)
                          for rows, traj in packed.external]
        self._slow_extras = self._extra_jacobians or bool(self._external)
        self._views = entry.view_table((self._M, self._C, self._g, self._J, self._dJ,
                                        self._trans, *self._rots, self._ipar, self._fpar,
                                        self._W))
        self._kernel = entry.vsc_step_at
        m, nv = controller.m, controller.nv
        self.m, self.nv = m, nv
        row = packed.row
        self.tau = row(kern.R_TAU)[:nv]
        self.integral = row(kern.R_INT)[:m]
        self._last_e_f = row(kern.R_LEF)[:m]
        self._scalars = row(kern.R_SC)
        r = row(kern.R_R)
        n = nv - m
        self._log_views = (r[m:nv], row(kern.R_RPD)[:n], row(kern.R_EP)[:n], row(kern.R_EF)[:m],
                           row(kern.R_FD)[:m], row(kern.R_S)[:nv], r[:m])
        self.reset()

    @property
    def pinocchio_calls(self) -> tuple[str, ...]:
        """Names of the Pinocchio functions one step calls."""
        calls = ("crba", "computeGeneralizedGravity", "computeCoriolisMatrix")
        if self._extra_jacobians:
            calls += ("computeJointJacobiansTimeVariation",)
        return calls

    def reset(self) -> None:
        """Clear ∫e_f, the last sample and the log."""
        self.integral[:] = 0.0
        self._last_e_f[:] = 0.0
        self._scalars[:] = 0.0
        self.has_run = False

    def step(self, t: float, q: np.ndarray, v: np.ndarray, f: np.ndarray) -> np.ndarray:
        """τ (a new array): three Pinocchio calls and one compiled call.

        The common case (a float t and contiguous float64 vectors of the right lengths,
        finite, not before the last accepted sample) costs no check in Python: numba's
        dispatcher refuses other types (TypeError, then converted once and retried) and
        the kernel refuses bad lengths, entries and times before it changes anything.

        Raises:
            InvalidInput: q, v or f of the wrong length or type, an entry not finite or
                too large, or t before the last accepted sample.
            InvalidSurface: The contact point is where a surface is not differentiable.
        """
        model, data = self._model, self._data
        try:
            pin.crba(model, data, q)
            pin.computeGeneralizedGravity(model, data, q)
            pin.computeCoriolisMatrix(model, data, q, v)
            if self._slow_extras:
                self._extras(t, q, v)
            status = self._kernel(t, q, v, f, self._views)
        except ValueError as err:  # Pinocchio refused a length: name it like the numpy path
            self._inputs.converted(t, q, v, f)
            raise_bad_state(self._robot_nq, self._robot_nv, q, v, err)
        except TypeError:
            # Lists, integer or strided arrays: Pinocchio or the kernel (compiled for
            # contiguous float64 only) refused them before anything changed. Check and
            # convert once (naming a bad input) and retry; a second refusal is genuine.
            converted = self._inputs.converted(t, q, v, f)
            if all(a is b for a, b in zip(converted[1:], (q, v, f), strict=True)):
                raise
            return self.step(*converted)
        if status:
            self._refused(status, t, q, v, f)
        self.has_run = True
        return self.tau.copy()

    def __deepcopy__(self, memo):
        raise TypeError("a compiled controller step holds the addresses of its own "
                        "buffers and cannot be copied: build a new controller")

    __copy__ = __reduce_ex__ = lambda self, *args: self.__deepcopy__(None)

    def __call__(self, t: float, q: np.ndarray, v: np.ndarray, f: np.ndarray) -> np.ndarray:
        """τ (a view of the buffer, overwritten by the next call); see :meth:`step`."""
        self.step(t, q, v, f)
        return self.tau

    def _extras(self, t: float, q: np.ndarray, v: np.ndarray) -> None:
        """What only some controllers need: the extra Jacobian call, Python trajectories."""
        if self._extra_jacobians:
            pin.computeJointJacobiansTimeVariation(self._model, self._data, q, v)
        for x, dx, ddx, traj in self._external:
            x[: traj.dim], dx[: traj.dim], ddx[: traj.dim] = traj(t)

    def _refused(self, status: int, t: float, q, v, f) -> None:
        """Raise what a non-zero kernel status means."""
        if status == entry.STATUS_BACKWARDS:
            last = float(self._scalars[kern.SC_LAST_T])
            raise InvalidInput(f"t = {t!r} s is before the last sample t = {last!r} s: "
                               "samples must not go back in time (reset() starts over)")
        if status in (entry.STATUS_BAD_SHAPE, kern.STATUS_BAD_INPUT):
            self.refuse(t, q, v, f)
        if status == kern.STATUS_NOT_FINITE:
            self.has_run = True
            raise_not_finite(self._robot_nq, self._robot_nv, q, v, f)
        self.has_run = True
        raise InvalidSurface(SURFACE_FAILURES[status])

    def log_gather(self) -> tuple[np.ndarray, np.ndarray]:
        """Where the log is: ``W.ravel()[idx]`` is what :meth:`log_arrays` and :attr:`eps` copy.

        That is (r_p, r_pd, e_p, e_f, f_d, s, phi_hat, ε) of the last call, concatenated.
        Each call of the step overwrites W in place, so a loop that records every sample
        gathers these indices after each step (``kernels.loop_kernels.record``).
        """
        W = self._W
        base, item = W.__array_interface__["data"][0], W.itemsize
        views = (*self._log_views, self._scalars[kern.SC_EPS:kern.SC_EPS + 1])
        idx = [np.arange(x.size) + (x.__array_interface__["data"][0] - base) // item
               for x in views]
        return W, np.concatenate(idx).astype(np.int64)

    def log_arrays(self) -> tuple[np.ndarray, ...]:
        """Copies of (r_p, r_pd, e_p, e_f, f_d, s, phi_hat) of the last call."""
        return tuple(view.copy() for view in self._log_views)

    @property
    def eps(self) -> float:
        """ε of the last call (0 for the nominal and none kinds)."""
        return float(self._scalars[kern.SC_EPS])
