"""The constraint terms the numpy plant needs at every integration stage.

:meth:`ContactGeometry.evaluate` gives, for the m surfaces of a
:class:`~vsc_force.model.surfaces.SurfaceStack` at a contact point p moving at ṗ, Φ(p),
D = ∂Φ/∂p, the row norms w_i = ‖∇φ_i‖ and the curvature terms κ_i = ṗᵀ∇²φ_i ṗ (so that
Φ̈ = D p̈ + κ), from each surface's :meth:`~vsc_force.model.surfaces.Surface.terms`.
:func:`tangential_velocity` is the sliding velocity (I - D⁺D) ṗ of the friction law
without a pseudo-inverse for independent rows.
"""

from __future__ import annotations

import numpy as np

from ..model.surfaces import Plane, SurfaceStack


class ContactGeometry:
    """Φ, D, ‖∇φ_i‖ and ṗᵀ∇²φ_i ṗ of a surface stack, for the plant's inner loop.

    Args:
        surfaces: The (true) surfaces.
    """

    def __init__(self, surfaces: SurfaceStack):
        self.surfaces = surfaces
        self.m = surfaces.m
        self.all_planes = all(type(s) is Plane for s in surfaces)
        """Whether κ = 0 whatever ṗ (the plant may then skip ṗ)."""

    def evaluate(self, p: np.ndarray, pdot: np.ndarray | None):
        """(Φ (m), D (m x 3), w (m), κ (m)) at position p [m] and velocity ṗ [m/s].

        Args:
            p: Position [m].
            pdot: Velocity [m/s]; None when only Φ, D and w are needed (κ is then 0).

        Raises:
            InvalidSurface: φ is not differentiable at p (a sphere's centre, a
                cylinder's axis).
        """
        pdot = np.zeros(3) if pdot is None else pdot
        phi, D, Hpdot = self.surfaces.evaluate(p, pdot)
        return phi, D, np.sqrt(np.einsum("ij,ij->i", D, D)), Hpdot @ pdot

    def value(self, p: np.ndarray) -> np.ndarray:
        """Φ(p) (m) only."""
        return self.surfaces.value(p)


def tangential_velocity(D: np.ndarray, pdot: np.ndarray) -> np.ndarray:
    """v_t = (I - D⁺ D) ṗ, the part of ṗ tangent to every surface of D (3).

    Args:
        D: k ≤ 3 independent surface gradients (k x 3).
        pdot: Velocity [m/s] (3).

    Returns:
        The tangential velocity (3), equal to ``forces.sliding_direction``'s v_t.
    """
    k = D.shape[0]
    if k == 1:
        n = D[0]
        return pdot - (float(n @ pdot) / float(n @ n)) * n
    if k == 2:
        a, b = D[0], D[1]
        t = np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                      a[0] * b[1] - a[1] * b[0]])
        tt = float(t @ t)
        if tt > 1e-24 * float(a @ a) * float(b @ b):
            return (float(t @ pdot) / tt) * t
    elif k == 3 and abs(np.linalg.det(D)) > 1e-12 * np.prod(np.linalg.norm(D, axis=1)):
        return np.zeros(3)
    return pdot - np.linalg.pinv(D) @ (D @ pdot)
