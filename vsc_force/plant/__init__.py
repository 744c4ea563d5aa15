"""The true constrained robot that the controller acts on."""

from .events import LIFT_OFF, TOUCH_DOWN, ContactEvent
from .front import DEFAULT_STEP, ContactDynamics, Plant

__all__ = ["DEFAULT_STEP", "LIFT_OFF", "TOUCH_DOWN", "ContactDynamics", "ContactEvent", "Plant"]
