"""``controller.kind = "osc_force"``: operational-space hybrid motion/force control.

Khatib's OSC on the estimated model M̂, ĥ = Ĉ v + ĝ, with the task x = the task rows of
r = [Φ̂; Ψ] (:func:`~vsc_force.control.baselines.split_rows`), Ω selecting its motion rows
and Ω̄ its force rows (Khatib 1987, "unified approach"):

    τ = J_xᵀ F_x + N_xᵀ τ_posture + ĥ,
    F_x = Λ_x (Ω ẍ* - J̇_x v) + Ω̄ λ*,
    ẍ* = r̈_pd - K_d ė_p - K_k e_p           (motion rows, PD on Ψ with the VSC's r_pd),
    λ* = (T D̂ᵀ)⁻¹ (f_d - k_P e_f - k_I ∫e_f dt)   (force rows, f_d fed forward),

and the posture (Ψ's joint rows) as a second task in the null space of the first
(dynamically consistent, Sentis & Khatib 2005):

    τ_posture = (J_n N_x)ᵀ Λ_n|x (ẍ_n* - J̇_n v - J_n q̈_x),  Λ_n|x = (J_n N_x M̂⁻¹ J_nᵀ)⁻¹,

with q̈_x = M̂⁻¹ J_xᵀ Λ_x (Ω ẍ* - J̇_x v). Gains and their default rule: :class:`OscGains`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from ..exceptions import ScenarioError
from ..model.coordinates import ConstraintCoordinates, CoordinateState
from ..model.forces import ForceSelection
from ..model.trajectories import Trajectory
from ..validation import check_table, real
from .baselines import BaselineController, multipliers, per_row, task_dynamics
from .bounds import RobustBounds
from .controller import Gains

OSC_KEYS = ("scale", "bandwidth", "damping_ratio", "force_kp", "force_ki")
DEFAULT_FORCE_KP = 0.5
"""k_P [-]: half the stability limit k_P < 1 of a proportional force loop on a rigid contact
read one sample late (f_k+1 = λ*_k: e_k+1 = -k_P e_k)."""


@dataclass(frozen=True)
class OscGains:
    """Gains of the OSC law (per row of Ψ for the motion, per constraint for the force).

    Attributes:
        stiffness: K_k = ω² per Ψ row [1/s²].
        damping: K_d = 2 ζ ω per Ψ row [1/s].
        force_kp: k_P [-] on e_f.
        force_ki: k_I [1/s] on ∫e_f dt.
    """

    stiffness: np.ndarray
    damping: np.ndarray
    force_kp: float
    force_ki: float

    @classmethod
    def from_spec(cls, spec: Mapping, vsc_gains: Gains, key: str = "controller.osc"
                  ) -> OscGains:
        """Gains of ``[controller.osc]``; omitted keys follow the default rule.

        The rule: the VSC's sliding surface s_p = ė_p + K_p e_p = 0 makes e_p decay at the
        rate K_p [1/s]; the OSC motion loop gets the same bandwidth, critically damped
        (ω = K_p, ζ = 1, a double pole at -K_p), and the force loop the same rate,
        k_I = min K_p [1/s] (with f_d fed forward on a rigid contact, ∫e_f decays at
        k_I / (1 + k_P)), and k_P = :data:`DEFAULT_FORCE_KP`. ``scale`` c (default 1)
        multiplies ω and k_I (the tuning's one knob; each built-in scenario states its
        tuned c in its TOML, docs/comparison.md).

        Raises:
            ScenarioError: An unknown key or a non-positive gain (names the key).
        """
        check_table(spec, key, OSC_KEYS, ScenarioError)
        n = vsc_gains.Kp.size
        c = real(spec.get("scale", 1.0), f"{key}.scale", positive=True, error=ScenarioError)
        omega = c * (per_row(spec["bandwidth"], f"{key}.bandwidth", n) if "bandwidth" in spec
                     else vsc_gains.Kp.copy())
        zeta = real(spec.get("damping_ratio", 1.0), f"{key}.damping_ratio", positive=True,
                    error=ScenarioError)
        kp = real(spec.get("force_kp", DEFAULT_FORCE_KP), f"{key}.force_kp", nonnegative=True,
                  error=ScenarioError)
        ki = real(spec.get("force_ki", float(np.min(vsc_gains.Kp))), f"{key}.force_ki",
                  nonnegative=True, error=ScenarioError)
        return cls(stiffness=omega**2, damping=2.0 * zeta * omega, force_kp=kp,
                   force_ki=c * ki)


class OscForceController(BaselineController):
    """Khatib OSC with a PI force loop along Φ̂ and a null-space posture task.

    Args:
        osc_gains: The OSC gains.
        *args: As :class:`~vsc_force.control.baselines.BaselineController`.
    """

    KIND = "osc_force"

    def __init__(self, osc_gains: OscGains, *args):
        super().__init__(*args)
        self.osc_gains = osc_gains

    def torque(self, state: CoordinateState, e_p, de_p, ddr_pd, e_f, f_d) -> np.ndarray:
        """τ of the module docstring."""
        g, rows, m = self.osc_gains, self.rows, self.m
        terms, Jq, dJv = state.terms, state.Jq, state.dJq_v
        acc = ddr_pd - g.damping * de_p - g.stiffness * e_p     # ẍ* on every Ψ row
        J_x = Jq[rows.task]
        td = task_dynamics(terms.M, J_x)
        x_cmd = np.zeros(len(rows.task))
        x_cmd[m:] = acc[rows.motion - m]
        F_motion = td.Lambda @ (x_cmd - dJv[rows.task])           # Λ_x (Ω ẍ* - J̇_x v)
        lam = multipliers(state, self.force_selection,
                          f_d - g.force_kp * e_f - g.force_ki * self._integral)
        F_x = F_motion.copy()
        F_x[:m] += lam
        tau = J_x.T @ F_x + terms.nle
        if rows.posture.size:
            J_n = Jq[rows.posture]
            qdd_x = td.M_inv @ (J_x.T @ F_motion)
            J_nx = J_n @ td.N_T.T                                 # J_n N_x
            Lambda_n = np.linalg.inv(J_nx @ td.M_inv @ J_n.T)
            F_n = Lambda_n @ (acc[rows.posture - m] - dJv[rows.posture] - J_n @ qdd_x)
            tau += J_nx.T @ F_n
        return tau


def build_osc_force(spec: Mapping, coordinates: ConstraintCoordinates,
                    selection: ForceSelection, gains: Gains, bounds: RobustBounds,
                    position: Trajectory, force: Trajectory) -> OscForceController:
    """The ``osc_force`` controller of a scenario (``[controller.osc]`` gains)."""
    return OscForceController(OscGains.from_spec(spec, gains), coordinates, selection, gains,
                              bounds, position, force)
