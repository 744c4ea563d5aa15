"""The stages of the closed loop, each one call per sample: read, control, record.

:func:`~vsc_force.scenarios.simulation.simulate` is the paper's block diagram as a loop::

    F = plant.sample(t, q, v, τ)          the plant: the contact force under the held τ
    f = read(q, F)                         the reading: p, D̂, T from q and f = T F (sensed)
    τ = control(t, q, v, f)                conditioning, the law (or the approach), the
                                           actuators' limits
    record(k, t, q, v, τ, f, F)            one row of the record
    q, v = integrate(t, q, v, τ)           actuators, the plant over one sample, joint limits

Each stage is chosen once, before the loop, by :func:`reading_stage` (the compiled
reading when the kernels, the surfaces and the placement allow it, else Pinocchio and
numpy), :func:`control_stage` (the conditioned controller, or the approach's phase
machine when the run starts in free space) and :class:`Recorder` (the compiled
controller's log gathered from its work matrix, else copied from its log).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pinocchio as pin

from ..kernels import loop_kernels
from ..kernels.loop_kernels import RecordLayout
from .approach import CONTACT, ApproachRun

Control = Callable[[float, np.ndarray, np.ndarray, np.ndarray], np.ndarray]
"""The control stage: τ (nv) [N or N m] = control(t [s], q, v, f [N])."""


class NumpyReading:
    """The reading with Pinocchio and numpy: p, D̂(p), T(D̂), then f = T F through the sensor.

    Args:
        experiment: The built experiment.
        realism: Its sensor and conditioning stages.
        model: The true robot's model (the loop's kinematics).
        frame_id: The contact frame.
        f0: The reading at the first sample (m) [N].

    Attributes:
        p: The contact point of the last call (3) [m].
        DT: D̂ and T of the last call, row-major, concatenated (6 m).
    """

    def __init__(self, experiment, realism, model, frame_id: int, f0: np.ndarray):
        m, selection = experiment.m, experiment.force_selection
        self.model, self.data, self.frame_id = model, model.createData(), frame_id
        self.jacobian = experiment.controller.coordinates.surfaces.jacobian
        self.selection_matrix = selection.matrix
        self.T_fixed = (selection.matrix(np.zeros((m, 3))) if selection.kind == "direction"
                        else None)  # fixed world directions: T does not depend on the state
        self.read_sensor, self.f0, self.m = realism.read, f0, m
        self.DT = np.empty(6 * m)
        self.p = np.zeros(3)

    def __call__(self, q: np.ndarray, F: np.ndarray | None) -> np.ndarray:
        """The reading f (m) [N] at q from the world force F (None: the first sample's f0)."""
        pin.forwardKinematics(self.model, self.data, q)
        p = self.p = pin.updateFramePlacement(self.model, self.data, self.frame_id).translation
        D_hat = self.jacobian(p)
        T = self.T_fixed if self.T_fixed is not None else self.selection_matrix(D_hat)
        m = self.m
        f = np.asarray(self.f0, dtype=float) if F is None else self.read_sensor(F, T, self.f0)
        self.DT[:3 * m], self.DT[3 * m:] = D_hat.ravel(), T.ravel()
        return f


class CompiledReading:
    """The reading in one compiled call (:func:`~vsc_force.kernels.loop_kernels.reading`).

    Built by :func:`reading_stage` only where it runs: the plant's forces are contiguous
    float64 vectors (the contract of ``Plant.sample``), so no conversion is needed.
    """

    def __init__(self, reader: loop_kernels.Reading, joint, experiment, realism, model, data,
                 f0: np.ndarray):
        self.reader, self.work, self.model, self.data = reader, reader.work, model, data
        self.R, self.t, self.zero = joint.rotation, joint.translation, np.zeros(3)
        self.p, self.T, self.DT = reader.p, reader.T, reader.DT
        self.jacobian = experiment.controller.coordinates.surfaces.jacobian
        self.ideal, self.read_sensor, self.f0 = realism.sensor is None, realism.read, f0

    def __call__(self, q: np.ndarray, F: np.ndarray | None) -> np.ndarray:
        """The reading f (m) [N] at q from the world force F (None: the first sample's f0)."""
        pin.forwardKinematics(self.model, self.data, q)
        if loop_kernels.reading(self.R, self.t, self.zero if F is None else F, self.work):
            self.jacobian(self.p)  # raises the surface's own InvalidSurface
        if F is None:
            return np.asarray(self.f0, dtype=float)
        return self.reader.f.copy() if self.ideal else self.read_sensor(F, self.T, self.f0)


def reading_stage(experiment, realism, model, frame_id: int, f0: np.ndarray):
    """The compiled reading when it can run this experiment, else :class:`NumpyReading`.

    ``f0`` is the reading at the first sample (m) [N]: the scenario's ``initial.force``,
    or zero for a run that starts in free space.

    The compiled one needs the loop kernels, a compiled form of every estimated surface
    and the contact joint's placement as eigenpy views (contiguous).
    """
    loop_kernels.ensure_compiled()
    if loop_kernels.kernel.compiled:
        data = model.createData()
        joint = data.oMi[model.frames[frame_id].parentJoint]
        if joint.rotation.flags.f_contiguous and joint.translation.flags.c_contiguous:
            try:
                reader = loop_kernels.Reading(experiment.controller.coordinates.surfaces,
                                              experiment.force_selection,
                                              model.frames[frame_id].placement.translation,
                                              realism.sensor is None)
            except ValueError:  # a surface without a compiled form
                reader = None
            if reader is not None:
                return CompiledReading(reader, joint, experiment, realism, model, data, f0)
    return NumpyReading(experiment, realism, model, frame_id, f0)


def control_stage(experiment, realism) -> tuple[Control, ApproachRun | None]:
    """(τ = control(t, q, v, f), the approach's phase machine or None).

    The conditioned controller's step (conditioning, the law, the torque limits), or, with
    ``[approach]``, the phase machine that runs the approach law until touch-down and the
    conditioned VSC law after it.
    """
    if experiment.approach is None:
        return realism.stage.step, None
    run = ApproachRun(experiment.approach, realism.stage)
    return run.step, run


RECORD_BLOCKS = ("q", "v", "tau", "f", "p", "F", "phi", "lam", "active", "DT", "r_p", "r_pd",
                 "e_p", "e_f", "f_d", "s", "phi_hat", "eps")
"""The record's column blocks, in order (the first ten are those of ``loop_kernels.record``)."""


class Recorder:
    """The record stage: one row per sample, the sanity test, penetration and phase.

    Args:
        experiment: The built experiment.
        n: Samples to record (the run may end earlier: :meth:`__call__`).
        run: The approach's phase machine, or None.
        p0: The contact point at the start (3) [m].
        limits: The squared limits of the cheap sanity test: travel [m²], speed, force
            [N²].
        sanity: Called as sanity(t, q, v, p - p0, F, Φ) when the cheap test fails; raises.
        progress: Called as progress(t, duration) about every 2 % of the run, or None.
        duration: The run's duration [s] (for ``progress``).
    """

    def __init__(self, experiment, n: int, run: ApproachRun | None, p0: np.ndarray,
                 limits: tuple[float, float, float], sanity, progress, duration: float):
        m, nv, nq = experiment.m, experiment.robot.nv, experiment.robot.nq
        n_p = nv - m
        widths = (nq, nv, nv, m, 3, 3, m, m, m, 6 * m, n_p, n_p, n_p, m, m, nv, m, 1)
        self.layout = RecordLayout(tuple(zip(RECORD_BLOCKS, widths, strict=True)))
        self.R, self.cols = np.empty((n, self.layout.width)), self.layout.cols
        ctrl, plant = experiment.controller, experiment.plant
        gather = None if run is not None else getattr(ctrl, "log_gather", lambda: None)()
        self.W, self.widx = (gather if gather is not None
                             else (np.zeros((1, 1)), np.zeros(0, np.int64)))
        self.log_cols = slice(self.layout.slices["r_p"].start, self.layout.width)
        self.log_source = None if gather is not None else (ctrl if run is None else run)
        self.depth = plant.penetration if plant.measures_penetration else None
        self.penetration = np.zeros((n, m))
        self.phase = np.full(n, CONTACT, dtype=np.int8)  # 0 approach, 1 settle, 2 contact
        self.lim = np.array([*limits, *p0])
        self.p0, self.run, self.n, self.sanity = p0, run, n, sanity
        self.progress, self.duration, self.every = progress, duration, max(1, n // 50)
        loop_kernels.ensure_compiled()

    def __call__(self, k: int, t: float, q, v, tau, f, reading, dyn) -> bool:
        """Record sample k at t; True when it is the run's last sample."""
        active = dyn.active
        if active.dtype != np.int64:
            active = active.astype(np.int64)
        if loop_kernels.record(k, q, v, tau, f, reading.p, dyn.F, dyn.phi, dyn.lam, active,
                               reading.DT, self.W, self.widx, self.R, self.cols, self.lim):
            self.sanity(t, q, v, reading.p - self.p0, dyn.F, dyn.phi)
        if self.log_source is not None:
            log = self.log_source.log
            self.R[k, self.log_cols] = np.concatenate((log.r_p, log.r_pd, log.e_p, log.e_f,
                                                       log.f_d, log.s, log.phi_hat, [log.eps]))
        if self.depth is not None:
            self.penetration[k] = self.depth(q)
        if self.progress is not None and k % self.every == 0:
            self.progress(t, self.duration)
        if self.run is not None:
            self.phase[k] = self.run.phase
            if self.run.finished:  # no contact within max_distance: the run ends here
                self.n = k + 1
        return k == self.n - 1

    def arrays(self, sample_time: float) -> dict[str, np.ndarray]:
        """The recorded arrays of the samples run, and those derived from them."""
        n = self.n
        rec = self.layout.arrays(self.R, n)
        m = rec["f"].shape[1]
        DTs = rec.pop("DT").reshape(n, 2, m, 3)
        D_hats, Ts_ = DTs[:, 0], DTs[:, 1]
        rec["active"] = rec["active"].astype(bool)
        rec["eps"] = rec["eps"][:, 0].copy()
        rec["f_true"] = (Ts_ @ rec["F"][:, :, None])[:, :, 0]  # T F, the true selected force
        rec["penetration"], rec["phase"] = self.penetration[:n], self.phase[:n]
        rec["t"] = np.arange(n) * sample_time
        # The desired force as a world vector, for drawing: F_d = L̂ (T L̂)⁻¹ f_d, L̂ = D̂ᵀ.
        Dt = np.swapaxes(D_hats, 1, 2)
        rec["f_d_world"] = (Dt @ np.linalg.solve(Ts_ @ Dt, rec["f_d"][:, :, None]))[:, :, 0]
        return rec
