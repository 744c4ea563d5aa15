"""What a plant is fixed to at construction: its parameters, its world, its outputs.

:class:`PlantParameters` holds the validated numbers (friction, Baumgarte gains, ...),
:class:`PlantWorld` bundles them with the true robot, surfaces and disturbance for the
backends, and :class:`ContactDynamics` is what :meth:`Plant.dynamics` returns.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from ..exceptions import InvalidInput
from ..model.disturbances import Disturbance
from ..model.forces import DEFAULT_SLIDING_REGULARIZATION
from ..model.robot import Robot
from ..model.surfaces import SurfaceStack
from ..validation import real
from .contact_geometry import ContactGeometry

DEFAULT_STEP = 0.00125 / 4
"""Default integration substep [s]: the paper's 1.25 ms sample time split in 4."""

DEFAULT_BAUMGARTE_DAMPING = 1.0
"""Default Baumgarte damping ratio ζ [-]: critical damping, no overshoot."""

DEFAULT_BAUMGARTE_FREQUENCY = 100.0
"""Default Baumgarte natural frequency ω [rad/s]: a 10 ms time constant."""

DEFAULT_MAX_RESIDUAL = 1e-3
"""Default divergence threshold on |φ_i| of an active constraint [units of φ, m]."""

TOUCH_DOWN_TOLERANCE = 1e-9
"""Penetration φ_i [units of φ] that re-imposes a released constraint even if it never
separated (φ_i < 0) after its lift-off."""


@dataclass(frozen=True)
class PlantParameters:
    """The plant's numbers, checked once; a different world is a new Plant.

    Attributes:
        friction: Coulomb coefficient μ ≥ 0 of every surface [-].
        unilateral: Contacts can lift off and touch down again (Section 4); False keeps
            every constraint imposed (bilateral, λ may be negative).
        baumgarte_damping: ζ ≥ 0 [-].
        baumgarte_frequency: ω ≥ 0 [rad/s]; 0 disables the stabilization.
        sliding_regularization: v_reg > 0 [m/s]: below this sliding speed friction fades
            linearly to zero (``forces.sliding_direction``).
        max_residual: An active |φ_i| above this stops ``Plant.advance`` with
            ``SimulationDiverged`` [units of φ].

    Raises:
        InvalidInput: A value of the wrong type, not finite or out of range (names it).
    """

    friction: float = 0.0
    unilateral: bool = True
    baumgarte_damping: float = DEFAULT_BAUMGARTE_DAMPING
    baumgarte_frequency: float = DEFAULT_BAUMGARTE_FREQUENCY
    sliding_regularization: float = DEFAULT_SLIDING_REGULARIZATION
    max_residual: float = DEFAULT_MAX_RESIDUAL

    def __post_init__(self):
        if not isinstance(self.unilateral, bool | np.bool_):
            raise InvalidInput(f"unilateral must be True or False, got {self.unilateral!r}")
        checked = {
            "friction": real(self.friction, "friction μ", nonnegative=True),
            "unilateral": bool(self.unilateral),
            "baumgarte_damping": real(self.baumgarte_damping, "baumgarte_damping ζ",
                                      nonnegative=True),
            "baumgarte_frequency": real(self.baumgarte_frequency,
                                        "baumgarte_frequency ω [rad/s]", nonnegative=True),
            "sliding_regularization": real(self.sliding_regularization,
                                           "sliding_regularization [m/s]", positive=True),
            "max_residual": real(self.max_residual, "max_residual", positive=True),
        }
        for name, value in checked.items():
            object.__setattr__(self, name, value)

    @property
    def kd(self) -> float:
        """Baumgarte velocity gain 2 ζ ω [1/s]."""
        return 2.0 * self.baumgarte_damping * self.baumgarte_frequency

    @property
    def kp(self) -> float:
        """Baumgarte position gain ω² [1/s²]."""
        return self.baumgarte_frequency ** 2


@dataclass(frozen=True)
class PlantWorld:
    """Everything a backend evaluates: the true robot on its true surfaces.

    Attributes:
        robot: The true robot.
        model: ``robot.model``.
        data: The plant's own ``pin.Data`` (``robot.data`` is never touched); the
            compiled backend reads its buffers in place.
        frame_id: Contact frame.
        surfaces: The true surfaces Φ.
        geometry: Their lean evaluator (Φ, D, ‖∇φ_i‖, κ).
        disturbance: f̄(t), or None when there is none or it is identically zero.
        parameters: The plant's parameters.
    """

    robot: Robot
    model: pin.Model
    data: pin.Data
    frame_id: int
    surfaces: SurfaceStack
    geometry: ContactGeometry
    disturbance: Disturbance | None
    parameters: PlantParameters

    @property
    def m(self) -> int:
        """Number of constraints."""
        return self.surfaces.m

    def tau_eff(self, t: float, tau: np.ndarray) -> np.ndarray:
        """τ - f̄(t) (Eq. 1) [N or N m]."""
        return tau if self.disturbance is None else tau - self.disturbance(t)


class SampleForces(NamedTuple):
    """What a closed loop records of the plant at each sample (see ``Plant.sample``).

    Attributes:
        F: World force of the robot on the environment (3) [N].
        phi: Φ(p(q)) (m).
        lam: λ (m) [N per unit of ‖∇φ_i‖].
        active: Which constraints were imposed (m; bool or 0/1).
    """

    F: np.ndarray
    phi: np.ndarray
    lam: np.ndarray
    active: np.ndarray


@dataclass(frozen=True)
class ContactDynamics:
    """The plant's forward dynamics at one state (q, v), torque τ and time t.

    Attributes:
        a: q̈ (nv) [m/s² or rad/s²].
        lam: λ (m), zero where a constraint is inactive; λ_i > 0 is a push [N per unit
            of ‖∇φ_i‖].
        F: World force of the robot on the environment, F = L λ (3) [N].
        f: The reading f = T F (m) [N], or None when no T was given.
        phi: Φ(p(q)) (m) [units of φ].
        phi_dot: Φ̇ = D J v (m).
        phi_ddot: Φ̈ = D p̈ + ṗᵀ∇²φ ṗ (m), for every constraint.
        active: Which constraints were imposed (m, bool).
        residual: Φ̈ minus the Baumgarte target -2ζωΦ̇ - ω²Φ (m), zero where inactive.
    """

    a: np.ndarray
    lam: np.ndarray
    F: np.ndarray
    f: np.ndarray | None
    phi: np.ndarray
    phi_dot: np.ndarray
    phi_ddot: np.ndarray
    active: np.ndarray
    residual: np.ndarray
