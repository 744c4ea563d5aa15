"""What the baseline controllers (``osc_force``, ``impedance``) share with the VSC law.

A baseline reads what the VSC law reads (q, v and the force reading f = T F), uses the same
estimated model M̂, Ĉ, ĝ and surfaces Φ̂ (hence Ĵ_q), the same r_pd(t) and f_d(t), and logs
the same e_p, e_f and s of Eq. (21) (with the scenario's K_f, K_p: a common yardstick, not
part of its law). Only the torque differs. The rows of r = [Φ̂; Ψ] split into the *task*
(the m force rows and every Ψ component that is not a joint) and the *posture* (the Ψ
joint components that resolve the redundancy of an arm, ``JointCoordinate``).
Derivations: ``docs/comparison.md``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..exceptions import ScenarioError
from ..model.coordinates import ConstraintCoordinates, CoordinateState, JointCoordinate
from ..model.forces import ForceSelection
from ..model.trajectories import Trajectory
from ..validation import real, vector
from . import law
from .bounds import RobustBounds
from .controller import ControllerLog, Gains, VscController


class TaskSplit(NamedTuple):
    """Indices of r = [Φ̂; Ψ] by role.

    Attributes:
        task: The m force rows, then the non-joint Ψ rows (the operational space).
        motion: The Ψ rows among ``task`` (indices into r).
        posture: The joint Ψ rows, controlled in the task's null space.
    """

    task: np.ndarray
    motion: np.ndarray
    posture: np.ndarray


def split_rows(coordinates: ConstraintCoordinates) -> TaskSplit:
    """Task and posture rows of r: joint components of Ψ are the posture."""
    m = coordinates.m
    joint = [m + i for i, c in enumerate(coordinates.psi) if isinstance(c, JointCoordinate)]
    motion = [m + i for i, c in enumerate(coordinates.psi)
              if not isinstance(c, JointCoordinate)]
    return TaskSplit(task=np.array(list(range(m)) + motion, dtype=int),
                     motion=np.array(motion, dtype=int), posture=np.array(joint, dtype=int))


class TaskDynamics(NamedTuple):
    """The operational-space terms of a task Jacobian J_x on the model M (Khatib 1987).

    Attributes:
        M_inv: M⁻¹ (nv x nv).
        Lambda: Λ = (J_x M⁻¹ J_xᵀ)⁻¹, the task-space inertia.
        N_T: N_xᵀ = I - J_xᵀ Λ J_x M⁻¹, the dynamically consistent null-space projector
            of torques: J_x M⁻¹ N_xᵀ τ0 = 0 for every τ0.
    """

    M_inv: np.ndarray
    Lambda: np.ndarray
    N_T: np.ndarray


def task_dynamics(M: np.ndarray, J_x: np.ndarray) -> TaskDynamics:
    """Λ and N_xᵀ of a task Jacobian J_x (k x nv) on the inertia M (nv x nv)."""
    M_inv = np.linalg.inv(M)
    Lambda = np.linalg.inv(J_x @ M_inv @ J_x.T)
    N_T = np.eye(M.shape[0]) - J_x.T @ Lambda @ J_x @ M_inv
    return TaskDynamics(M_inv=M_inv, Lambda=Lambda, N_T=N_T)


def multipliers(state: CoordinateState, selection: ForceSelection,
                f: np.ndarray) -> np.ndarray:
    """λ = (T D̂ᵀ)⁻¹ f (Eq. 5 with L̂ = D̂ᵀ): the push along the Φ̂ rows that reads f."""
    T = selection.matrix(state.D)
    return np.linalg.solve(T @ state.D.T, f)


def effective_masses(coordinates: ConstraintCoordinates, q: np.ndarray) -> np.ndarray:
    """m_i = 1 / (Ĵ_q M̂⁻¹ Ĵ_qᵀ)_ii at q: the inertia each row of r feels alone (nv)."""
    st = coordinates.evaluate(q, np.zeros(coordinates.nv), check=False)
    Minv_JT = np.linalg.solve(st.terms.M, st.Jq.T)
    return 1.0 / np.einsum("ij,ji->i", st.Jq, Minv_JT)


def per_row(value, name: str, dim: int, *, positive: bool = True) -> np.ndarray:
    """A gain given as one number or ``dim`` numbers, checked (ScenarioError names it)."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        value = [real(value, name, positive=positive, nonnegative=not positive,
                      error=ScenarioError)] * dim
    return vector(value, name, dim, positive=positive, nonnegative=not positive,
                  error=ScenarioError)


class BaselineController(VscController):
    """Base of the baseline controllers: the VSC's interface, its errors and its log.

    The inherited ``_errors`` gives e_p, e_f, s (Eq. 21) and the trapezoidal ∫e_f dt; the
    inherited :meth:`step` checks q, v, f and refuses a non-finite torque. Subclasses set
    ``KIND`` and implement :meth:`torque`. There is no compiled path (``path = "numpy"``).

    Args:
        coordinates: Ĵ_q's coordinates (estimated model and surfaces).
        force_selection: T (Eq. 4).
        vsc_gains: The scenario's VSC gains (only K_f, K_p for the logged s, and Δ).
        bounds: The scenario's robust bounds (recorded in the result, unused).
        position_trajectory: r_pd(t).
        force_trajectory: f_d(t) [N].
    """

    KIND = "baseline"

    def __init__(self, coordinates: ConstraintCoordinates, force_selection: ForceSelection,
                 vsc_gains: Gains, bounds: RobustBounds, position_trajectory: Trajectory,
                 force_trajectory: Trajectory):
        super().__init__(coordinates, force_selection, vsc_gains, bounds, position_trajectory,
                         force_trajectory, kind="none", jit=False)
        self._kind = self.KIND
        self.jit_reason = f"{self.KIND} has no compiled step"
        self.rows = split_rows(coordinates)

    def _numpy_step(self, t: float, dt: float, q: np.ndarray, v: np.ndarray,
                    f: np.ndarray) -> np.ndarray:
        m, g = self.m, self.gains
        state = self.coordinates.evaluate(q, v, check=False)
        r_pd, dr_pd, ddr_pd = self.position_trajectory(t)
        f_d = self.force_trajectory(t)[0]
        err = law.errors(g.Kf, g.Kp, state.r[m:], state.r_dot[m:], f, r_pd, dr_pd, ddr_pd,
                         f_d, self._integral, dt, self._last_e_f)  # Eqs. 19, 21 (one copy)
        self._integral, self._last_e_f = err.integral, err.e_f
        self._log = ControllerLog(r_p=state.r[m:], r_pd=r_pd, e_p=err.e_p, e_f=err.e_f,
                                  f_d=f_d, s=err.s, phi_hat=state.r[:m].copy())
        return self.torque(state, err.e_p, err.de_p, ddr_pd, err.e_f, f_d)

    def torque(self, state: CoordinateState, e_p: np.ndarray, de_p: np.ndarray,
               ddr_pd: np.ndarray, e_f: np.ndarray, f_d: np.ndarray) -> np.ndarray:
        """τ (nv) from the state and the errors of this sample."""
        raise NotImplementedError
