"""``controller.kind = "impedance"``: Cartesian impedance with the set point pushed in.

A spring and a damper per axis of r = [Φ̂; Ψ] (stiffness K_i, damping D_i), gravity and
Coriolis compensated on the estimated model (as franka_example_controllers'
cartesian_impedance_example_controller), the posture (Ψ's joint rows) in the
dynamically consistent null space of the task rows (:mod:`.baselines`):

    w = K (r_d - r) + D (ṙ_d - ṙ),   r_d = [λ_d / K_f; r_pd],   ṙ_d = [0; ṙ_pd],
    τ = J_xᵀ w_x + N_xᵀ J_nᵀ w_n + Ĉ v + ĝ,

with λ_d = (T D̂ᵀ)⁻¹ f_d: on the estimated surface (Φ̂ = 0) at rest the spring of a force
row pushes exactly λ_d, i.e. the set point lies λ_d / K_f inside the estimated surface.
No force feedback: f is read only for the log. Gains and their rule: :class:`ImpedanceGains`.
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
from .baselines import (
    BaselineController,
    effective_masses,
    multipliers,
    per_row,
    task_dynamics,
)
from .bounds import RobustBounds
from .controller import Gains

IMPEDANCE_KEYS = ("scale", "bandwidth", "damping_ratio", "stiffness", "damping")


@dataclass(frozen=True)
class ImpedanceGains:
    """Stiffness and damping per row of r = [Φ̂; Ψ] (force rows first).

    Attributes:
        stiffness: K_i (nv) [N/m for a Φ̂ row with a unit gradient, N/m per r unit].
        damping: D_i (nv) [N s/m per r unit].
    """

    stiffness: np.ndarray
    damping: np.ndarray

    @classmethod
    def from_spec(cls, spec: Mapping, vsc_gains: Gains, coordinates: ConstraintCoordinates,
                  q0: np.ndarray, key: str = "controller.impedance") -> ImpedanceGains:
        """Gains of ``[controller.impedance]``; omitted keys follow the default rule.

        The rule: each row i alone is a mass m_i = 1 / (Ĵ_q M̂⁻¹ Ĵ_qᵀ)_ii (at q0) on a
        spring K_i and a damper D_i, K_i = m_i ω_i², D_i = 2 ζ m_i ω_i: the bandwidth
        ω_i is the VSC's K_p [1/s] on each Ψ row and min K_p on the force rows, ζ = 1.
        ``scale`` c (default 1) multiplies every ω_i (the tuning's one knob; each built-in
        scenario states its tuned c in its TOML, docs/comparison.md);
        ``bandwidth`` (nv numbers, or one) and ``damping_ratio`` change the rule;
        ``stiffness`` and ``damping`` (nv numbers, or one) replace it.

        Raises:
            ScenarioError: An unknown key or a non-positive gain (names the key).
        """
        check_table(spec, key, IMPEDANCE_KEYS, ScenarioError)
        m, nv = coordinates.m, coordinates.nv
        c = real(spec.get("scale", 1.0), f"{key}.scale", positive=True, error=ScenarioError)
        if "bandwidth" in spec:
            omega = per_row(spec["bandwidth"], f"{key}.bandwidth", nv)
        else:
            omega = np.concatenate([np.full(m, np.min(vsc_gains.Kp)), vsc_gains.Kp])
        omega = c * omega
        zeta = real(spec.get("damping_ratio", 1.0), f"{key}.damping_ratio", positive=True,
                    error=ScenarioError)
        mass = effective_masses(coordinates, q0)
        stiffness = (per_row(spec["stiffness"], f"{key}.stiffness", nv) if "stiffness" in spec
                     else mass * omega**2)
        damping = (per_row(spec["damping"], f"{key}.damping", nv) if "damping" in spec
                   else 2.0 * zeta * np.sqrt(mass * stiffness))
        return cls(stiffness=stiffness, damping=damping)


class ImpedanceController(BaselineController):
    """Cartesian impedance along r = [Φ̂; Ψ], set point λ_d / K_f inside Φ̂.

    Args:
        impedance_gains: Stiffness and damping per row of r.
        *args: As :class:`~vsc_force.control.baselines.BaselineController`.
    """

    KIND = "impedance"

    def __init__(self, impedance_gains: ImpedanceGains, *args):
        super().__init__(*args)
        self.impedance_gains = impedance_gains

    def torque(self, state: CoordinateState, e_p, de_p, ddr_pd, e_f, f_d) -> np.ndarray:
        """τ of the module docstring."""
        g, rows, m = self.impedance_gains, self.rows, self.m
        K, D = g.stiffness, g.damping
        lam_d = multipliers(state, self.force_selection, f_d)
        w = np.empty(self.nv)
        w[:m] = K[:m] * (lam_d / K[:m] - state.r[:m]) - D[:m] * state.r_dot[:m]
        w[m:] = -K[m:] * e_p - D[m:] * de_p
        terms = state.terms
        J_x = state.Jq[rows.task]
        tau = J_x.T @ w[rows.task] + terms.nle
        if rows.posture.size:
            N_T = task_dynamics(terms.M, J_x).N_T
            tau += N_T @ (state.Jq[rows.posture].T @ w[rows.posture])
        return tau


def build_impedance(spec: Mapping, coordinates: ConstraintCoordinates,
                    selection: ForceSelection, gains: Gains, bounds: RobustBounds,
                    position: Trajectory, force: Trajectory,
                    q0: np.ndarray) -> ImpedanceController:
    """The ``impedance`` controller of a scenario (``[controller.impedance]`` gains)."""
    return ImpedanceController(ImpedanceGains.from_spec(spec, gains, coordinates, q0),
                               coordinates, selection, gains, bounds, position, force)
