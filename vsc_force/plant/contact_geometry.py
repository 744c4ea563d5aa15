"""Constraint terms the plant needs at every integration stage, computed lean.

For the m surfaces of a :class:`~vsc_force.model.surfaces.SurfaceStack` and a contact point p
moving at ṗ, :meth:`ContactGeometry.evaluate` returns

- Φ(p) (m), D = ∂Φ/∂p (m x 3) and the row norms w_i = ‖∇φ_i‖ (m);
- the curvature term κ_i = ṗᵀ ∇²φ_i ṗ = Ḋ_i ṗ (m), so that Φ̈ = D p̈ + κ.

It is the same mathematics as ``SurfaceStack.evaluate`` (and is tested against it), with
each surface kind reduced to a few vector operations: planes have constant D and κ = 0
and are handled together; a sphere or cylinder needs no 3 x 3 Hessian. Surfaces of other
classes go through their ``value``/``gradient``/``hessian`` methods.

:func:`tangential_velocity` is the tangential part (I - D⁺D) ṗ of a velocity, the
sliding velocity of the friction law (``forces.sliding_direction``), without a
pseudo-inverse for one, two or three independent rows.
"""

from __future__ import annotations

import math

import numpy as np

from ..exceptions import InvalidSurface
from ..model.surfaces import Cylinder, Plane, Sphere, Surface, SurfaceStack


def _readonly(arr: np.ndarray) -> np.ndarray:
    arr.flags.writeable = False
    return arr


class ContactGeometry:
    """Φ, D, ‖∇φ_i‖ and ṗᵀ∇²φ_i ṗ of a surface stack, for the plant's inner loop.

    Args:
        surfaces: The (true) surfaces.

    Note:
        For an all-plane stack the returned D, w and κ are shared read-only arrays.
    """

    def __init__(self, surfaces: SurfaceStack):
        self.surfaces = surfaces
        self.m = surfaces.m
        self.all_planes = all(type(s) is Plane for s in surfaces)
        if self.all_planes:
            N = np.array([s.normal for s in surfaces], dtype=float)
            self._N = _readonly(N)
            self._offset = _readonly(np.array([float(s.normal @ s.point) for s in surfaces]))
            self._w = _readonly(np.linalg.norm(N, axis=1))
            self._zero = _readonly(np.zeros(self.m))
        self._kinds = [_kind(s) for s in surfaces]

    def evaluate(self, p: np.ndarray, pdot: np.ndarray):
        """(Φ (m), D (m x 3), w (m), κ (m)) at position p [m] and velocity ṗ [m/s].

        Raises:
            InvalidSurface: φ is not differentiable at p (a sphere's centre, a
                cylinder's axis).
        """
        if self.all_planes:
            return self._N @ p - self._offset, self._N, self._w, self._zero
        m = self.m
        phi = np.empty(m)
        D = np.empty((m, 3))
        w = np.empty(m)
        kappa = np.empty(m)
        for i, (kind, s) in enumerate(zip(self._kinds, self.surfaces, strict=True)):
            phi[i], D[i], w[i], kappa[i] = kind(s, p, pdot)
        return phi, D, w, kappa

    def value(self, p: np.ndarray) -> np.ndarray:
        """Φ(p) (m) only."""
        if self.all_planes:
            return self._N @ p - self._offset
        return self.evaluate(p, np.zeros(3))[0]


def _plane(s: Plane, p, pdot):
    n = s.normal
    return float(n @ (p - s.point)), n, math.sqrt(float(n @ n)), 0.0


def _sphere(s: Sphere, p, pdot):
    d = p - s.center
    rho = math.sqrt(float(d @ d))
    if rho < 1e-12:
        raise InvalidSurface("sphere: φ is not differentiable at the centre")
    sign = 1.0 if s.side == "outside" else -1.0
    radial = float(d @ pdot) / rho
    # φ = ±(R - ρ), ∇φ = ∓ u, ṗᵀ∇²φṗ = ∓ (‖ṗ‖² - (uᵀṗ)²)/ρ.
    kappa = -sign * (float(pdot @ pdot) - radial * radial) / rho
    return sign * (s.radius - rho), (-sign / rho) * d, 1.0, kappa


def _cylinder(s: Cylinder, p, pdot):
    a = s.axis
    d = p - s.point
    wv = d - float(a @ d) * a
    rho = math.sqrt(float(wv @ wv))
    if rho < 1e-12:
        raise InvalidSurface("cylinder: φ is not differentiable on the axis")
    sign = 1.0 if s.side == "outside" else -1.0
    along = float(a @ pdot)
    radial = float(wv @ pdot) / rho
    # ∇²φ = ∓ (P - u uᵀ)/ρ with P = I - a aᵀ: ṗᵀ∇²φṗ = ∓ (‖Pṗ‖² - (uᵀṗ)²)/ρ.
    kappa = -sign * (float(pdot @ pdot) - along * along - radial * radial) / rho
    return sign * (s.radius - rho), (-sign / rho) * wv, 1.0, kappa


def _generic(s: Surface, p, pdot):
    grad = np.asarray(s.gradient(p), dtype=float)
    hess = np.asarray(s.hessian(p), dtype=float)
    return (float(s.value(p)), grad, math.sqrt(float(grad @ grad)),
            float(pdot @ hess @ pdot))


def _kind(s: Surface):
    # Exact types only: a subclass may redefine φ, so it takes the generic path.
    return {Plane: _plane, Sphere: _sphere, Cylinder: _cylinder}.get(type(s), _generic)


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
