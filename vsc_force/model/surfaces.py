"""Constraint surfaces φ(p) = 0 in world coordinates (Eq. 2) and their stack Φ (Eq. 3).

φ > 0 inside the material, φ < 0 in free space, the robot pushes along +∇φ, λ > 0 is a push
(Section 4). Each kind: φ, ∇φ, ∇²φ, its table, its compiled record; ``tilt``, ``shift``
misplace the true surface (Eq. 12). Freeform kinds register from :mod:`.freeform`.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..exceptions import InvalidSurface
from ..kernels import layout
from ..validation import check_kind_table, real, shown, vector

_SIDES = ("outside", "inside")


def _vector3(value, name: str, kind: str) -> np.ndarray:
    return vector(value, f"{kind}: {name}", 3, error=InvalidSurface)


def _radius(value, kind: str) -> float:
    return real(value, f"{kind}: radius [m]", positive=True, error=InvalidSurface)


def _freeze(surface, **fields) -> None:
    for name, value in fields.items():
        object.__setattr__(surface, name, value)


def _side(value: str, kind: str) -> float:
    if value not in _SIDES:
        raise InvalidSurface(f"{kind}: side must be one of {list(_SIDES)}, got {value!r}")
    return 1.0 if value == "outside" else -1.0


class Surface(ABC):
    """A twice-differentiable scalar constraint φ(p) on the world position p [m]."""

    kind: str = "surface"

    @abstractmethod
    def value(self, p: np.ndarray) -> float:
        """φ(p); zero on the surface, positive inside the material."""

    @abstractmethod
    def gradient(self, p: np.ndarray) -> np.ndarray:
        """∇φ(p) (3), pointing into the material."""

    @abstractmethod
    def hessian(self, p: np.ndarray) -> np.ndarray:
        """∇²φ(p) (3 x 3), symmetric."""

    def terms(self, p: np.ndarray, pdot: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
        """(φ(p), ∇φ(p), ∇²φ(p) ṗ): so Ḋ_i = (∇²φ ṗ)ᵀ and ṗᵀ∇²φ ṗ = ṗᵀ(∇²φ ṗ) (Eq. 3).

        A kind may override it with a form that needs no 3 x 3 Hessian.
        """
        return self.value(p), self.gradient(p), self.hessian(p) @ pdot

    @abstractmethod
    def spec(self) -> dict:
        """The surface as a scenario-file table (``kind`` plus parameters)."""

    def kernel_record(self) -> layout.KernelRecord | None:
        """The compiled kernels' record (``layout.SURF_*``), or None (no compiled form)."""
        return None

    @property
    def _sign(self) -> float:
        """+1 for ``side="outside"``, -1 for ``"inside"`` (the kinds with a side)."""
        return _side(self.side, self.kind)

    @property
    def reference_point(self) -> np.ndarray:
        """The point a tilt turns about [m] (plane point, sphere centre, axis point)."""
        raise InvalidSurface(f"a {self.kind} surface has no reference point")

    def moved(self, rotation: np.ndarray, translation: np.ndarray) -> Surface:
        """The surface after the rigid motion p -> c + R (p - c) + d.

        Args:
            rotation: R (3 x 3), a rotation about the reference point c.
            translation: d (3) [m], applied after the rotation.

        Raises:
            InvalidSurface: The surface kind cannot be tilted or shifted.
        """
        raise InvalidSurface(f"a {self.kind} surface cannot be tilted or shifted")

    def closest_point(self, p: np.ndarray) -> np.ndarray:
        """A point of the surface near p (used for drawing and initial guesses)."""
        p = np.asarray(p, dtype=float)
        for _ in range(50):
            grad, phi = self.gradient(p), self.value(p)
            p = p - phi * grad / float(grad @ grad)
            if abs(phi) < 1e-13:
                break
        return p


@dataclass(frozen=True, eq=False)
class Plane(Surface):
    """Plane φ(p) = nᵀ (p - p0).

    The normal n points into the material (from the robot's side into the surface). Its
    length scales φ and is kept as given, so that the paper's UMS-2 wall x - α y = 0 is
    ``Plane(point=[0, 0, 0], normal=[1, -α, 0])`` and Eq. (46) holds exactly. Give a unit
    normal for φ in metres.

    Attributes:
        point: A point p0 of the plane [m].
        normal: Normal n, into the material (non-zero).
    """

    point: np.ndarray
    normal: np.ndarray
    kind = "plane"

    def __init__(self, point: Sequence[float], normal: Sequence[float]):
        p0 = _vector3(point, "point", "plane")
        n = _vector3(normal, "normal", "plane")
        if np.linalg.norm(n) < 1e-12:
            raise InvalidSurface(f"plane: normal must be non-zero, got {list(normal)}")
        _freeze(self, point=p0, normal=n)

    def value(self, p):
        """φ(p) = nᵀ (p - p0)."""
        return float(self.normal @ (p - self.point))

    def gradient(self, p):
        """∇φ = n."""
        return self.normal.copy()

    def hessian(self, p):
        """∇²φ = 0."""
        return np.zeros((3, 3))

    def terms(self, p, pdot):
        """(nᵀ(p - p0), n, 0)."""
        return self.value(p), self.normal.copy(), np.zeros(3)

    def kernel_record(self):
        """[n, p0, nᵀp0, ‖n‖]."""
        n = self.normal
        return layout.KernelRecord(layout.SURF_PLANE, (*n, *self.point, float(n @ self.point),
                                                       float(np.linalg.norm(n))))

    def spec(self):
        """Scenario table of the plane."""
        return {"kind": "plane", "point": self.point.tolist(), "normal": self.normal.tolist()}

    @property
    def reference_point(self):
        """The plane's point p0."""
        return self.point.copy()

    def moved(self, rotation, translation):
        """Plane through p0 + d with normal R n (the normal's length is kept)."""
        return Plane(self.point + translation, rotation @ self.normal)


@dataclass(frozen=True, eq=False)
class Sphere(Surface):
    """Sphere of centre c and radius R, φ = ±(R - ‖p - c‖).

    ``side="outside"`` (default): the robot is outside a solid ball, φ = R - ‖p - c‖.
    ``side="inside"``: the robot is inside a spherical shell (a bowl), φ = ‖p - c‖ - R.

    Attributes:
        center: Centre c [m].
        radius: Radius R > 0 [m].
        side: ``"outside"`` or ``"inside"``.
    """

    center: np.ndarray
    radius: float
    side: str
    kind = "sphere"

    def __init__(self, center: Sequence[float], radius: float, side: str = "outside"):
        _side(side, "sphere")
        _freeze(self, center=_vector3(center, "center", "sphere"),
                radius=_radius(radius, "sphere"), side=side)

    def _radial(self, p):
        d = np.asarray(p, dtype=float) - self.center
        rho = float(np.sqrt(d @ d))
        if rho < 1e-12:
            raise InvalidSurface(layout.SURFACE_FAILURES[layout.SURFACE_AT_CENTRE])
        return d, rho

    def value(self, p):
        """φ = ±(R - ‖p - c‖)."""
        _, rho = self._radial(p)
        return self._sign * (self.radius - rho)

    def gradient(self, p):
        """∇φ = ∓ u with u = (p - c)/‖p - c‖."""
        d, rho = self._radial(p)
        return -self._sign * d / rho

    def hessian(self, p):
        """∇²φ = ∓ (I - u uᵀ)/‖p - c‖."""
        d, rho = self._radial(p)
        u = d / rho
        return -self._sign * (np.eye(3) - np.outer(u, u)) / rho

    def terms(self, p, pdot):
        """(±(R - ρ), ∓u, ∓(ṗ - u uᵀṗ)/ρ)."""
        d, rho = self._radial(p)
        u, sign = d / rho, self._sign
        return sign * (self.radius - rho), -sign * u, -sign * (pdot - u * (u @ pdot)) / rho

    def kernel_record(self):
        """[c, R, sign]."""
        return layout.KernelRecord(layout.SURF_SPHERE, (*self.center, self.radius, self._sign))

    def spec(self):
        """Scenario table of the sphere."""
        return {"kind": "sphere", "center": self.center.tolist(), "radius": self.radius,
                "side": self.side}

    @property
    def reference_point(self):
        """The centre c."""
        return self.center.copy()

    def moved(self, rotation, translation):
        """Sphere of centre c + d (a rotation about the centre changes nothing)."""
        return Sphere(self.center + translation, self.radius, self.side)


@dataclass(frozen=True, eq=False)
class Cylinder(Surface):
    """Infinite circular cylinder of axis (point, axis) and radius R, φ = ±(R - ρ).

    ρ is the distance of p from the axis. ``side`` as for :class:`Sphere`.

    Attributes:
        point: A point of the axis [m].
        axis: Axis direction (normalized on construction).
        radius: Radius R > 0 [m].
        side: ``"outside"`` or ``"inside"``.
    """

    point: np.ndarray
    axis: np.ndarray
    radius: float
    side: str
    kind = "cylinder"

    def __init__(self, point: Sequence[float], axis: Sequence[float], radius: float,
                 side: str = "outside"):
        c = _vector3(point, "point", "cylinder")
        a = _vector3(axis, "axis", "cylinder")
        norm = np.linalg.norm(a)
        if norm < 1e-12:
            raise InvalidSurface(f"cylinder: axis must be non-zero, got {list(axis)}")
        _side(side, "cylinder")
        _freeze(self, point=c, axis=a / norm, radius=_radius(radius, "cylinder"), side=side)

    def _radial(self, p):
        d = np.asarray(p, dtype=float) - self.point
        w = d - (self.axis @ d) * self.axis
        rho = float(np.sqrt(w @ w))
        if rho < 1e-12:
            raise InvalidSurface(layout.SURFACE_FAILURES[layout.SURFACE_ON_AXIS])
        return w, rho

    def value(self, p):
        """φ = ±(R - ρ)."""
        _, rho = self._radial(p)
        return self._sign * (self.radius - rho)

    def gradient(self, p):
        """∇φ = ∓ w with w the unit radial direction."""
        w, rho = self._radial(p)
        return -self._sign * w / rho

    def hessian(self, p):
        """∇²φ = ∓ (P - w wᵀ)/ρ with P = I - a aᵀ."""
        w, rho = self._radial(p)
        u = w / rho
        projector = np.eye(3) - np.outer(self.axis, self.axis)
        return -self._sign * (projector - np.outer(u, u)) / rho

    def terms(self, p, pdot):
        """(±(R - ρ), ∓u, ∓(P ṗ - u uᵀṗ)/ρ) with P = I - a aᵀ."""
        w, rho = self._radial(p)
        u, sign = w / rho, self._sign
        along = self.axis * (self.axis @ pdot)
        return (sign * (self.radius - rho), -sign * u,
                -sign * (pdot - along - u * (u @ pdot)) / rho)

    def kernel_record(self):
        """[p0, a, R, sign]."""
        return layout.KernelRecord(layout.SURF_CYLINDER, (*self.point, *self.axis, self.radius,
                                                          self._sign))

    def spec(self):
        """Scenario table of the cylinder."""
        return {"kind": "cylinder", "point": self.point.tolist(), "axis": self.axis.tolist(),
                "radius": self.radius, "side": self.side}

    @property
    def reference_point(self):
        """The axis point."""
        return self.point.copy()

    def moved(self, rotation, translation):
        """Cylinder of axis (point + d, R axis)."""
        return Cylinder(self.point + translation, rotation @ self.axis, self.radius, self.side)


@dataclass(frozen=True, eq=False)
class Ellipsoid(Surface):
    """Ellipsoid of centre c, semi-axes a along the columns of R: φ = ±(ℓ/2)(1 - uᵀu).

    u = Λ⁻¹ Rᵀ (p - c), Λ = diag(a), ℓ = (a₁a₂a₃)^⅓ [m]: for equal semi-axes R, φ = (R² -
    ‖p - c‖²)/(2R), with the zero set and unit gradient of :class:`Sphere` there. ``side``
    as for :class:`Sphere`; φ is smooth everywhere, ∇²φ = ∓ℓ R Λ⁻² Rᵀ.

    Attributes:
        center: Centre c [m].
        semi_axes: Semi-axes a > 0 [m] (3), along R's columns.
        rotation: R (3 x 3), the axes' orientation in the world.
        side: ``"outside"`` or ``"inside"``.
    """

    center: np.ndarray
    semi_axes: np.ndarray
    rotation: np.ndarray
    side: str
    kind = "ellipsoid"

    def __init__(self, center: Sequence[float], semi_axes: Sequence[float],
                 rotation: Sequence[Sequence[float]] | None = None,
                 rpy: Sequence[float] | None = None, side: str = "outside"):
        c = _vector3(center, "center", "ellipsoid")
        a = vector(semi_axes, "ellipsoid: semi_axes [m]", 3, positive=True, error=InvalidSurface)
        if rotation is not None and rpy is not None:
            raise InvalidSurface("ellipsoid: give rotation (3 x 3) or rpy [deg], not both")
        R = (pin.rpy.rpyToMatrix(np.radians(_vector3(rpy, "rpy [deg]", "ellipsoid")))
             if rpy is not None else np.eye(3) if rotation is None else _rotation(rotation))
        sign = _side(side, "ellipsoid")
        scale = float(np.prod(a) ** (1.0 / 3.0))  # ℓ
        _freeze(self, center=c, semi_axes=a, rotation=R, side=side, _half=0.5 * sign * scale,
                _K=sign * scale * (R / a**2) @ R.T)  # ±ℓ/2 and K = ±ℓ R Λ⁻² Rᵀ

    def value(self, p):
        """φ = ±(ℓ/2)(1 - uᵀu) = ±ℓ/2 - dᵀK d/2 with d = p - c."""
        d = np.asarray(p, dtype=float) - self.center
        return float(self._half - 0.5 * d @ self._K @ d)

    def gradient(self, p):
        """∇φ = -K (p - c)."""
        return -self._K @ (np.asarray(p, dtype=float) - self.center)

    def hessian(self, p):
        """∇²φ = -K."""
        return -self._K.copy()

    def kernel_record(self):
        """[c, K (row-major), ±ℓ/2]."""
        return layout.KernelRecord(layout.SURF_ELLIPSOID, (*self.center, *self._K.ravel(),
                                                           self._half))

    def spec(self):
        """Scenario table of the ellipsoid."""
        return {"kind": "ellipsoid", "center": self.center.tolist(),
                "semi_axes": self.semi_axes.tolist(), "rotation": self.rotation.tolist(),
                "side": self.side}

    @property
    def reference_point(self):
        """The centre c."""
        return self.center.copy()

    def moved(self, rotation, translation):
        """Ellipsoid of centre c + d and axes R_tilt R."""
        return Ellipsoid(self.center + translation, self.semi_axes, rotation @ self.rotation,
                         side=self.side)


def _rotation(value) -> np.ndarray:
    try:
        R = np.array(value, dtype=float)
    except (TypeError, ValueError):
        R = np.zeros(0)
    if (R.shape != (3, 3) or not np.all(np.isfinite(R))
            or np.abs(R.T @ R - np.eye(3)).max() > 1e-9 or np.linalg.det(R) < 0):
        raise InvalidSurface(f"ellipsoid: rotation must be a 3 x 3 rotation matrix (RᵀR = I, "
                             f"det R = +1), got {shown(value)}")
    return R


SURFACE_KINDS: dict[str, Callable[..., Surface]] = {"plane": Plane, "sphere": Sphere,
                                           "cylinder": Cylinder, "ellipsoid": Ellipsoid}
_SURFACE_KEYS = {"plane": ("point", "normal"), "sphere": ("center", "radius", "side"),
                 "cylinder": ("point", "axis", "radius", "side"),
                 "ellipsoid": ("center", "semi_axes", "rotation", "rpy", "side")}
_REQUIRED_KEYS = {"plane": ("point", "normal"), "sphere": ("center", "radius"),
                  "cylinder": ("point", "axis", "radius"), "ellipsoid": ("center", "semi_axes")}


def register_kind(kind: str, build: Callable[..., Surface], keys: Sequence[str],
                  required: Sequence[str]) -> None:
    """Add a surface kind to the scenario tables: its builder, keys and required keys."""
    SURFACE_KINDS[kind], _SURFACE_KEYS[kind], _REQUIRED_KEYS[kind] = build, keys, required


MOTION_KEYS = ("tilt", "tilt_axis", "shift", "shift_direction")
"""Keys every surface table takes to misplace the surface (see :func:`rotation_about`)."""


def rotation_about(axis: Sequence[float], angle_deg: float) -> np.ndarray:
    """Rotation matrix of ``angle_deg`` [deg] about ``axis`` (right-hand rule, Rodrigues).

    Raises:
        InvalidSurface: The axis is not 3 finite numbers or is zero, or the angle is not a
            finite number.
    """
    a = _vector3(axis, "tilt_axis", "tilt")
    norm = float(np.linalg.norm(a))
    if norm < 1e-12:
        raise InvalidSurface(f"tilt: tilt_axis must be non-zero, got {list(axis)}")
    angle_deg = real(angle_deg, "tilt [deg]", error=InvalidSurface)
    k = a / norm
    th = np.radians(float(angle_deg))
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + np.sin(th) * K + (1.0 - np.cos(th)) * (K @ K)


def _motion(surface: Surface, spec: Mapping) -> Surface:
    """Apply the ``tilt``/``shift`` keys of a scenario table to a surface."""
    kind = surface.kind
    tilt = spec.get("tilt", 0.0)
    R = rotation_about(spec.get("tilt_axis", (1.0, 0.0, 0.0)), tilt)
    shift = spec.get("shift", 0.0)
    if isinstance(shift, (list, tuple, np.ndarray)):
        if "shift_direction" in spec:
            raise InvalidSurface(f"{kind}: shift is a world vector [m]; shift_direction "
                                 "applies only to a scalar shift")
        d = _vector3(shift, "shift", kind)
    else:
        shift = real(shift, f"{kind}: shift [m] (a distance, or 3 numbers)",
                     error=InvalidSurface)
        default = (surface.normal if isinstance(surface, Plane) else (0.0, 0.0, 1.0))
        u = _vector3(spec.get("shift_direction", default), "shift_direction", kind)
        if np.linalg.norm(u) < 1e-12:
            raise InvalidSurface(f"{kind}: shift_direction must be non-zero, got {list(u)}")
        d = float(shift) * u / np.linalg.norm(u)
    if float(tilt) == 0.0 and not np.any(d):
        return surface
    return surface.moved(R, d)


def surface_from_spec(spec: Mapping) -> Surface:
    """Build a surface from a scenario table such as ``{kind = "plane", ...}``.

    Every table also takes :data:`MOTION_KEYS`: ``tilt`` [deg] about ``tilt_axis``
    (default [1, 0, 0]) through the reference point, then ``shift`` [m] (a vector, or a
    distance along ``shift_direction``: a plane's normal, else [0, 0, 1]).

    Raises:
        InvalidSurface: Unknown kind, missing or unknown keys (each listed), bad values.
    """
    kind = check_kind_table(spec, "surface", SURFACE_KINDS,
                            {k: [*v, *MOTION_KEYS] for k, v in _SURFACE_KEYS.items()},
                            _REQUIRED_KEYS, InvalidSurface)
    valid = _SURFACE_KEYS[kind]
    args = {k: spec[k] for k in valid if k in spec}
    return _motion(SURFACE_KINDS[kind](**args), spec)


class SurfaceStack:
    """m ≤ 3 mutually independent surfaces: Φ(p) = [φ_1(p), ..., φ_m(p)]ᵀ (Eq. 2).

    Args:
        surfaces: The surfaces, in the order of Φ's components.
    """

    def __init__(self, surfaces: Sequence[Surface]):
        surfaces = list(surfaces)
        if not 1 <= len(surfaces) <= 3:
            raise InvalidSurface(f"between 1 and 3 surfaces are needed, got {len(surfaces)}")
        for s in surfaces:
            if not isinstance(s, Surface):
                raise InvalidSurface(f"not a surface: {s!r}")
        self.surfaces = surfaces

    @property
    def m(self) -> int:
        """Number of constraints m."""
        return len(self.surfaces)

    def __len__(self) -> int:
        return len(self.surfaces)

    def __iter__(self):
        return iter(self.surfaces)

    def __getitem__(self, i: int) -> Surface:
        return self.surfaces[i]

    def value(self, p: np.ndarray) -> np.ndarray:
        """Φ(p) (m)."""
        return np.array([s.value(p) for s in self.surfaces])

    def jacobian(self, p: np.ndarray) -> np.ndarray:
        """D(p) = ∂Φ/∂p (m x 3), Eq. (3)."""
        return np.array([s.gradient(p) for s in self.surfaces])

    def hessians(self, p: np.ndarray) -> np.ndarray:
        """Stack of the Hessians ∇²φ_i(p) (m x 3 x 3)."""
        return np.array([s.hessian(p) for s in self.surfaces])

    def evaluate(self, p: np.ndarray, pdot: np.ndarray):
        """Φ, D and Ḋ = dD/dt along ṗ in one call.

        Args:
            p: Position [m].
            pdot: Velocity ṗ [m/s].

        Returns:
            (Φ (m), D (m x 3), Ḋ (m x 3)) with Ḋ_i = (∇²φ_i ṗ)ᵀ.
        """
        phi = np.empty(self.m)
        D = np.empty((self.m, 3))
        Ddot = np.empty((self.m, 3))
        for i, s in enumerate(self.surfaces):
            phi[i], D[i], Ddot[i] = s.terms(p, pdot)
        return phi, D, Ddot

    def closest_point(self, p: np.ndarray, iterations: int = 50) -> np.ndarray:
        """A point on all m surfaces near p: Newton steps p <- p - D⁺ Φ(p).

        Raises:
            InvalidSurface: The iteration did not reach |Φ| < 1e-10 (e.g. the surfaces
                do not meet); states how far it got.
        """
        p = np.array(p, dtype=float)
        phi = self.value(p)
        for _ in range(iterations):
            if float(np.max(np.abs(phi))) < 1e-13:
                break
            p = p - np.linalg.pinv(self.jacobian(p)) @ phi
            phi = self.value(p)
        if not float(np.max(np.abs(phi))) < 1e-10:
            raise InvalidSurface(f"no point common to the {self.m} surfaces was found near "
                                 f"{np.round(p, 6).tolist()} (|Phi| = "
                                 f"{np.abs(phi).tolist()}); do the surfaces meet?")
        return p

    def tangent_basis(self, p: np.ndarray) -> np.ndarray:
        """Orthonormal basis of the common tangent space at p (3 x (3 - m)).

        Raises:
            InvalidSurface: The gradients are dependent (e.g. parallel planes).
        """
        D = self.jacobian(p)
        _, sv, vt = np.linalg.svd(D)
        if sv[-1] < 1e-9 * max(sv[0], 1e-300):
            raise InvalidSurface(f"the surfaces' gradients at p = {np.round(p, 6).tolist()} "
                                 f"are dependent (singular values {sv.tolist()})")
        return vt[self.m:].T.copy()

    def tangential(self, p: np.ndarray, velocity: np.ndarray) -> np.ndarray:
        """Component of a velocity tangent to all surfaces at p: (I - D⁺ D) ṗ."""
        D = self.jacobian(p)
        return velocity - np.linalg.pinv(D) @ (D @ velocity)

    def check_independent(self, p: np.ndarray, min_angle: float = 1e-3) -> None:
        """Raise when two gradients at p are parallel within ``min_angle`` [rad].

        Raises:
            InvalidSurface: Names the two surfaces and their angle.
        """
        D = self.jacobian(p)
        units = D / np.linalg.norm(D, axis=1, keepdims=True)
        for i in range(self.m):
            for j in range(i + 1, self.m):
                angle = float(np.arccos(np.clip(abs(units[i] @ units[j]), 0.0, 1.0)))
                if angle < min_angle:
                    raise InvalidSurface(
                        f"surfaces {i} ({self.surfaces[i].kind}) and {j} "
                        f"({self.surfaces[j].kind}) are parallel at the contact point "
                        f"{np.round(p, 6).tolist()} (angle {angle:.2e} rad); m = {self.m} "
                        "constraints need independent normals")

    def specs(self) -> list[dict]:
        """The surfaces as scenario tables."""
        return [s.spec() for s in self.surfaces]
