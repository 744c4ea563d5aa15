"""Robust bounds on the modelling errors (Eq. 14, 20) and their computation (Remarks 1-2).

The controller needs scalar bounds

    ‖ΔM(r)‖ ≤ δ_M,  ‖ΔC(r, ṙ)‖ ≤ δ_C,  ‖Δg(r)‖ ≤ δ_G,  ‖ΔB(r)‖ ≤ δ_B,  ‖F̃(r, t)‖ ≤ δ_F

(Eq. 14, Δ· = true - estimate, 2-norms) and γ with ‖Ĵ_q ΔJ_q⁻¹‖ = ‖Ĵ_q J_q⁻¹ - I‖ ≤ γ < 1
(Eq. 20). They are either given, or computed by :func:`compute_bounds` from samples of the
true world (the vertices and samples of an uncertainty box: link masses, surface
parameters, friction, disturbance amplitude) along samples of the desired trajectory,
following Remark 1: at each trajectory sample the entry-wise worst case
E_ij = max |Δ_ij| over the world samples is formed and bounded by ‖E‖ (Eq. 15); the bound
is the largest ‖E‖ over the trajectory samples.

The disturbance enters through F̃ = J_q⁻ᵀ f̄(t); with the entry-wise peak |f̄_j| ≤ f̄_j,max,
|F̃_i| ≤ Σ_j |(J_q⁻ᵀ)_ij| f̄_j,max. Friction enters B(r) through L (Eq. 3), evaluated for
sliding along the desired motion and along ± each Ψ direction (friction can point any
way the contact point may slide).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass, field

import numpy as np

from ..exceptions import AssumptionViolated, InvalidInput, ProjectionFailed
from ..model.coordinates import ConstraintCoordinates
from ..model.forces import ForceSelection, interaction_matrix
from ..model.trajectories import Trajectory
from ..model.transformed import transformed_dynamics

BOUND_NAMES = ("delta_M", "delta_C", "delta_g", "delta_B", "delta_F", "gamma")


@dataclass(frozen=True)
class RobustBounds:
    """Scalar bounds of Eq. (14) and γ of Eq. (20).

    Attributes:
        delta_M: Bound on ‖M(r) - M̂(r)‖.
        delta_C: Bound on ‖C(r, ṙ) - Ĉ(r, ṙ)‖.
        delta_g: Bound on ‖g(r) - ĝ(r)‖.
        delta_B: Bound on ‖B(r) - B̂(r)‖.
        delta_F: Bound on ‖F̃(r, t)‖ (the disturbance in r-space).
        gamma: Bound on ‖Ĵ_q ΔJ_q⁻¹‖, must be < 1 (Eq. 20).
    """

    delta_M: float = 0.0
    delta_C: float = 0.0
    delta_g: float = 0.0
    delta_B: float = 0.0
    delta_F: float = 0.0
    gamma: float = 0.0

    def check(self) -> None:
        """Raise when a bound is negative or not finite, or γ ≥ 1.

        Raises:
            InvalidInput: A bound is negative or not finite.
            AssumptionViolated: γ ≥ 1 violates Eq. (20).
        """
        for name in BOUND_NAMES:
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not np.isfinite(value) or value < 0:
                raise InvalidInput(f"bound {name} must be a non-negative number, got {value!r}")
        if not self.gamma < 1.0:
            raise AssumptionViolated(
                f"gamma = {self.gamma:g} violates Eq. (20): the estimated constraint "
                "Jacobian must satisfy ||J^_q (J_q^-1 - J^_q^-1)|| <= gamma < 1; improve "
                "the surface estimate or the choice of Psi")

    def as_dict(self) -> dict[str, float]:
        """The six bounds by name."""
        return {k: float(v) for k, v in asdict(self).items()}


@dataclass
class WorldSample:
    """One sample of the true world for bound computation.

    Attributes:
        coordinates: Constraint coordinates on the *true* robot model and *true* surfaces.
        friction: True Coulomb coefficient μ.
        disturbance_peak: Entry-wise bound on |f̄_j(t)| (nv) [N or N m].
        label: Description of the sample (parameter values).
    """

    coordinates: ConstraintCoordinates
    friction: float = 0.0
    disturbance_peak: np.ndarray | None = None
    label: str = ""


@dataclass
class BoundsReport:
    """Computed bounds and the model norms the certificates need.

    Attributes:
        bounds: The computed RobustBounds.
        k_r_min: k_r' = min λ_min(M(r)) over the samples (Property 3).
        k_r_max: k_r'' = max λ_max(M(r)).
        norm_M_hat: max ‖M̂(r)‖.
        norm_C_hat: max ‖Ĉ(r, ṙ)‖ along the desired motion.
        norm_g_hat: max ‖ĝ(r)‖.
        norm_B_hat: max ‖B̂(r)‖.
        norm_C: max ‖C(r, ṙ)‖ of the true model.
        worst_condition: Largest condition number of the true or estimated J_q.
        worst_condition_time: Trajectory time [s] where it occurs.
        n_world_samples: Number of world samples used.
        n_time_samples: Number of trajectory samples used.
        where: For each bound, the trajectory time [s] of its largest value.
    """

    bounds: RobustBounds
    k_r_min: float
    k_r_max: float
    norm_M_hat: float
    norm_C_hat: float
    norm_g_hat: float
    norm_B_hat: float
    norm_C: float
    worst_condition: float
    worst_condition_time: float
    n_world_samples: int
    n_time_samples: int
    where: dict[str, float] = field(default_factory=dict)

    def as_dict(self) -> dict:
        """JSON-ready dictionary."""
        out = asdict(self)
        out["bounds"] = self.bounds.as_dict()
        return out


def _norm2(A: np.ndarray) -> float:
    A = np.atleast_2d(A)
    return float(np.linalg.norm(A, 2)) if A.size else 0.0


def configuration_on_track(coordinates: ConstraintCoordinates, r_p: np.ndarray,
                           q_guess: np.ndarray, tol: float = 1e-11) -> np.ndarray:
    """Configuration with Φ(p(q)) = 0 and Ψ(q) = r_p (Newton on Eq. 6).

    Raises:
        ProjectionFailed: Newton did not converge; states the residual reached.
    """
    target = np.concatenate([np.zeros(coordinates.m), np.asarray(r_p, dtype=float)])
    q, residual = coordinates.solve(target, q_guess, tol=tol)
    if not residual < 1e-8:
        raise ProjectionFailed(
            f"could not place the robot on the surfaces at Psi = {np.round(r_p, 6).tolist()}: "
            f"the residual |r(q) - r_target| reached {residual:.3g} (needs < 1e-8); check "
            "that the trajectory stays in the workspace")
    return q


def compute_bounds(worlds: Sequence[WorldSample], estimate: ConstraintCoordinates,
                   force_selection: ForceSelection, position_trajectory: Trajectory,
                   times: Sequence[float], q_guess: np.ndarray,
                   extra_points: Sequence[tuple[np.ndarray, np.ndarray]] = ()
                   ) -> BoundsReport:
    """Bounds of Eq. (14) and γ of Eq. (20) by Remark 1 over world and trajectory samples.

    Args:
        worlds: Samples of the true world (vertices of the uncertainty box, nominal, ...).
        estimate: Coordinates on the controller's estimated model and surfaces.
        force_selection: The force selection T of the reading.
        position_trajectory: r_pd(t).
        times: Trajectory sample times [s].
        q_guess: Initial guess for placing the robot on the true surfaces.
        extra_points: Further (r_p, ṙ_p) points, e.g. the initial state with its errors.

    Returns:
        The bounds, with the norms and extremes the certificates need.
    """
    if not worlds:
        raise InvalidInput("compute_bounds needs at least one world sample")
    m, nv = estimate.m, estimate.nv
    points = []
    for t in times:
        r_pd, dr_pd, _ = position_trajectory(t)
        points.append((float(t), r_pd, dr_pd))
    for r_p, dr_p in extra_points:
        points.append((0.0, np.asarray(r_p, float), np.asarray(dr_p, float)))

    best = {name: (0.0, 0.0) for name in BOUND_NAMES}
    k_min, k_max = np.inf, 0.0
    norms = dict(M_hat=0.0, C_hat=0.0, g_hat=0.0, B_hat=0.0, C=0.0)
    worst_cond, worst_cond_t = 0.0, 0.0
    guesses = [np.array(q_guess, dtype=float) for _ in worlds]
    for t, r_p, dr_p in points:
        E = {name: None for name in BOUND_NAMES}
        directions = [np.eye(nv - m)[i] * sgn for i in range(nv - m) for sgn in (1.0, -1.0)]
        if np.linalg.norm(dr_p) > 1e-12:
            directions.append(dr_p / np.linalg.norm(dr_p))
        for k, world in enumerate(worlds):
            coords = world.coordinates
            q = configuration_on_track(coords, r_p, guesses[k])
            guesses[k] = q
            st0 = coords.evaluate(q, np.zeros(nv), check=False)
            v = np.linalg.solve(st0.Jq, np.concatenate([np.zeros(m), dr_p]))
            st = coords.evaluate(q, v, check=False)
            st_hat = estimate.evaluate(q, v, check=False)
            T = force_selection.matrix(st_hat.D)
            true = transformed_dynamics(st)
            hat = transformed_dynamics(st_hat, L=st_hat.D.T, T=T)
            for cond in (np.linalg.cond(st.Jq), np.linalg.cond(st_hat.Jq)):
                if cond > worst_cond:
                    worst_cond, worst_cond_t = float(cond), t
            eig = np.linalg.eigvalsh(true.M)
            k_min, k_max = min(k_min, eig[0]), max(k_max, eig[-1])
            norms["M_hat"] = max(norms["M_hat"], _norm2(hat.M))
            norms["C_hat"] = max(norms["C_hat"], _norm2(hat.C))
            norms["g_hat"] = max(norms["g_hat"], float(np.linalg.norm(hat.g)))
            norms["B_hat"] = max(norms["B_hat"], _norm2(hat.B))
            norms["C"] = max(norms["C"], _norm2(true.C))
            # Friction: B(r) for each possible sliding direction (Eq. 3, 10).
            Jt = st.terms.J.T
            JqinvT = true.Jq_inv.T
            dB = np.zeros((nv, m))
            for d in directions:
                pdot = st.terms.J @ (true.Jq_inv @ np.concatenate([np.zeros(m), d]))
                L = interaction_matrix(st.D, pdot, world.friction)
                B = JqinvT @ Jt @ L @ np.linalg.inv(T @ L)
                dB = np.maximum(dB, np.abs(B - hat.B))
            peak = (np.zeros(nv) if world.disturbance_peak is None
                    else np.asarray(world.disturbance_peak, float))
            entries = {
                "delta_M": np.abs(true.M - hat.M),
                "delta_C": np.abs(true.C - hat.C),
                "delta_g": np.abs(true.g - hat.g)[:, None],
                "delta_B": dB,
                "delta_F": (np.abs(JqinvT) @ peak)[:, None],
                "gamma": np.abs(st_hat.Jq @ true.Jq_inv - np.eye(nv)),
            }
            for name, value in entries.items():
                E[name] = value if E[name] is None else np.maximum(E[name], value)
        for name in BOUND_NAMES:
            bound = _norm2(E[name])
            if bound > best[name][0]:
                best[name] = (bound, t)
    bounds = RobustBounds(**{name: best[name][0] for name in BOUND_NAMES})
    return BoundsReport(
        bounds=bounds, k_r_min=float(k_min), k_r_max=float(k_max),
        norm_M_hat=norms["M_hat"], norm_C_hat=norms["C_hat"], norm_g_hat=norms["g_hat"],
        norm_B_hat=norms["B_hat"], norm_C=norms["C"], worst_condition=worst_cond,
        worst_condition_time=worst_cond_t, n_world_samples=len(worlds),
        n_time_samples=len(points), where={name: best[name][1] for name in BOUND_NAMES})
