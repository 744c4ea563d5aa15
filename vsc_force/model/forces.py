"""Interaction force F = L λ (Eq. 3) and its controlled components f = T F (Eqs. 4-5).

F is the force the robot exerts on the environment (errata: +Jᵀ F in Eq. 1). With
Coulomb friction of coefficient μ, the friction force on the environment points along the
contact point's sliding velocity and has magnitude μ times the normal force, so that

    F = Dᵀ λ + μ t̂ wᵀ λ = L λ,   L = Dᵀ + μ t̂ wᵀ  (3 x m),

with w_i = ‖∇φ_i‖ (so that ‖D_iᵀ λ_i‖ = w_i λ_i is the i-th normal force for a push
λ_i ≥ 0) and t̂ the regularized unit sliding direction. For the UMS-2 plane x - α y = 0
this is exactly Eq. (44): L = [1 + α μ sgn(ẏ), -α + μ sgn(ẏ)]ᵀ.

Regularization: t̂ = v_t / max(‖v_t‖, v_reg), with v_t the tangential sliding velocity.
Above v_reg (default 1e-4 m/s) it is Coulomb's law exactly; below, friction fades
linearly to zero with the sliding speed. μ = 0 gives L = Dᵀ exactly.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..exceptions import InvalidInput
from .surfaces import SurfaceStack

DEFAULT_SLIDING_REGULARIZATION = 1e-4  # [m/s]


def sliding_direction(D: np.ndarray, pdot: np.ndarray,
                      v_reg: float = DEFAULT_SLIDING_REGULARIZATION) -> np.ndarray:
    """Regularized sliding direction t̂ = v_t / max(‖v_t‖, v_reg) (3).

    Args:
        D: Surface gradients (m x 3).
        pdot: Contact-point velocity ṗ [m/s].
        v_reg: Regularization speed [m/s] (> 0).

    Returns:
        t̂, of norm ≤ 1, tangent to all surfaces.
    """
    v_t = pdot - np.linalg.pinv(D) @ (D @ pdot)
    speed = float(np.linalg.norm(v_t))
    return v_t / max(speed, v_reg)


def interaction_matrix(D: np.ndarray, pdot: np.ndarray, mu: float,
                       v_reg: float = DEFAULT_SLIDING_REGULARIZATION,
                       signs: np.ndarray | None = None) -> np.ndarray:
    """L(x, ẋ, μ) of Eq. (3) (3 x m): F = L λ.

    Args:
        D: Surface gradients D = ∂Φ/∂x (m x 3).
        pdot: Contact-point velocity [m/s].
        mu: Coulomb friction coefficient μ ≥ 0.
        v_reg: Sliding-speed regularization [m/s].
        signs: Signs of λ_i (default all +1, a push); friction grows with |λ_i|.

    Returns:
        L (3 x m). With μ = 0, L = Dᵀ.

    Raises:
        InvalidInput: μ is negative or not finite, or v_reg is not positive.
    """
    if not np.isfinite(mu) or mu < 0.0:
        raise InvalidInput(f"friction coefficient mu must be a finite number >= 0, got {mu!r}")
    if not v_reg > 0.0:
        raise InvalidInput(f"sliding regularization v_reg must be > 0 [m/s], got {v_reg!r}")
    L = np.array(D, dtype=float).T.copy()
    if mu:
        w = np.linalg.norm(D, axis=1)
        if signs is not None:
            w = w * np.asarray(signs, dtype=float)
        L += mu * np.outer(sliding_direction(D, pdot, v_reg), w)
    return L


_FORCE_KINDS = ("direction", "normal")


@dataclass(frozen=True)
class ForceSelection:
    """The controlled force components f = T(x) F (Eq. 4), T (m x 3).

    Attributes:
        kind: ``"direction"``: rows of T are given world directions (normalized);
            ``"normal"``: row i is the unit normal of the i-th (estimated) surface at x.
        directions: The m directions for ``kind="direction"``.
    """

    kind: str = "normal"
    directions: tuple[tuple[float, float, float], ...] = ()

    def __post_init__(self):
        if self.kind not in _FORCE_KINDS:
            raise InvalidInput(f"force selection kind must be one of {list(_FORCE_KINDS)}, "
                               f"got {self.kind!r}")
        if self.kind == "normal" and self.directions:
            raise InvalidInput("force selection kind 'normal' takes no directions (it uses "
                               "the estimated surface normals); use kind 'direction'")
        if self.kind == "direction":
            T = np.array(self.directions, dtype=float)
            if T.ndim == 1:
                T = T[None, :]
            if T.ndim != 2 or T.shape[1] != 3 or not np.all(np.isfinite(T)):
                raise InvalidInput(f"force directions must be m rows of 3 numbers, "
                                   f"got {self.directions!r}")
            norms = np.linalg.norm(T, axis=1)
            if np.any(norms < 1e-12):
                raise InvalidInput("force directions must be non-zero")
            object.__setattr__(self, "directions",
                               tuple(tuple(row) for row in (T / norms[:, None]).tolist()))

    @classmethod
    def along(cls, directions: Sequence[Sequence[float]] | Sequence[float]) -> ForceSelection:
        """F along given world directions (one per constraint)."""
        arr = np.array(directions, dtype=float)
        if arr.ndim == 1:
            arr = arr[None, :]
        return cls(kind="direction", directions=tuple(tuple(r) for r in arr.tolist()))

    def matrix(self, D_hat: np.ndarray) -> np.ndarray:
        """T (m x 3) at a point where the estimated gradients are ``D_hat`` (m x 3)."""
        if self.kind == "direction":
            T = np.array(self.directions)
            if T.shape[0] != D_hat.shape[0]:
                raise InvalidInput(f"force selection has {T.shape[0]} direction(s) but there "
                                   f"are m = {D_hat.shape[0]} constraint(s)")
            return T
        # The row norms as np.linalg.norm(D_hat, axis=1) forms them, without its overhead.
        return D_hat / np.sqrt(np.add.reduce(D_hat * D_hat, axis=1, keepdims=True))

    def matrix_at(self, surfaces: SurfaceStack, p: np.ndarray) -> np.ndarray:
        """T at position p, with the controller's estimated surfaces."""
        return self.matrix(surfaces.jacobian(p))

    def spec(self) -> dict:
        """Scenario table."""
        if self.kind == "direction":
            d = [list(r) for r in self.directions]
            return {"kind": "direction", "direction": d[0] if len(d) == 1 else d}
        return {"kind": "normal"}
