"""Contact events of the unilateral plant: lift-off and touch-down (Section 4).

The paper assumes the robot never loses contact and gives a sufficient condition for it
(Theorem 2). The plant checks it: when the normal force of constraint i would become a
pull (λ_i < 0) the constraint is released (a *lift-off*), and when the contact point
reaches the surface again (φ_i ≥ 0) it is re-imposed with a plastic impact (a
*touch-down*). Each such change is recorded as a :class:`ContactEvent`.
"""

from __future__ import annotations

from dataclasses import dataclass

LIFT_OFF = "lift-off"
TOUCH_DOWN = "touch-down"
EVENT_KINDS = (LIFT_OFF, TOUCH_DOWN)


@dataclass(frozen=True)
class ContactEvent:
    """One change of the active constraint set.

    Attributes:
        time: When the plant applied the change [s]: the start of the substep whose
            initial λ_i was negative (lift-off), or the end of the substep after which
            φ_i ≥ 0 (touch-down). The true instant lies within one substep before it.
        kind: ``"lift-off"`` or ``"touch-down"``.
        constraint: Index i of the constraint in the plant's surface stack.
        force: λ_i at lift-off (negative: the pull the surface would have had to exert)
            [N per unit of ‖∇φ_i‖]; 0 for a touch-down.
        normal_speed: φ̇_i just before the impact at touch-down (≥ 0: moving into the
            material) [m/s times ‖∇φ_i‖]; 0 for a lift-off.
        impulse: Norm of the joint-space impulse of the plastic impact, ‖M (v⁺ - v⁻)‖
            [N s or N m s]; 0 for a lift-off.
    """

    time: float
    kind: str
    constraint: int
    force: float = 0.0
    normal_speed: float = 0.0
    impulse: float = 0.0

    def __str__(self) -> str:
        if self.kind == LIFT_OFF:
            return f"t = {self.time:.6f} s: lift-off of constraint {self.constraint} " \
                   f"(λ = {self.force:.4g})"
        return f"t = {self.time:.6f} s: touch-down of constraint {self.constraint} " \
               f"(normal speed {self.normal_speed:.4g})"
