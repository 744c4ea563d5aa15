"""The true robot that the controller acts on: the Plant front over its engines.

``Plant(robot, frame, surfaces, ..., contact="rigid" | "compliant",
engine="pinocchio" | "mujoco", backend="compiled" | "reference" | None)``; the engines are
listed in :mod:`vsc_force.plant.backends`.
"""

from . import backends
from .compliant import CompliantPlant
from .events import LIFT_OFF, TOUCH_DOWN, ContactEvent
from .front import Plant
from .mujoco_plant import MujocoEngine, MujocoPlant
from .parameters import DEFAULT_STEP, ContactDynamics, PlantParameters

backends.register("mujoco", MujocoEngine)  # imported only when built: MuJoCo is optional

__all__ = ["DEFAULT_STEP", "LIFT_OFF", "TOUCH_DOWN", "CompliantPlant", "ContactDynamics",
           "ContactEvent", "MujocoPlant", "Plant", "PlantParameters"]
