"""The true constrained robot that the controller acts on: the Plant front over engines."""

from .events import LIFT_OFF, TOUCH_DOWN, ContactEvent
from .front import Plant
from .parameters import DEFAULT_STEP, ContactDynamics, PlantParameters

__all__ = ["DEFAULT_STEP", "LIFT_OFF", "TOUCH_DOWN", "ContactDynamics", "ContactEvent", "Plant",
           "PlantParameters"]
