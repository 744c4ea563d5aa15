"""vsc-force: robust VSC motion and force control on uncertain constraint surfaces.

The variable structure controller of "VSC Motion and Force Control of Robot Manipulators
in the Presence of Environmental Constraint Uncertainties" (1994), on any Pinocchio robot.
The top-level names are what the README uses and the main types; everything else lives in
the layer it belongs to: :mod:`vsc_force.model`, :mod:`vsc_force.control`,
:mod:`vsc_force.plant`, :mod:`vsc_force.scenarios`, :mod:`vsc_force.viewing`.
"""

from .control.bounds import RobustBounds, compute_bounds
from .control.controller import Gains, VscController, build_controller
from .exceptions import ScenarioError, VscForceError
from .model.coordinates import (
    ConstraintCoordinates,
    JointCoordinate,
    PositionCoordinate,
    RpyCoordinate,
)
from .model.disturbances import ConstantDisturbance, SineDisturbance
from .model.forces import ForceSelection
from .model.robot import Robot
from .model.surfaces import Cylinder, Ellipsoid, Plane, Sphere, SurfaceStack
from .model.trajectories import Circle, Constant, Cosine, MinimumJerk, Table
from .plant.front import Plant
from .scenarios.experiment import Experiment, build_experiment
from .scenarios.results import SimulationResult
from .scenarios.schema import Scenario
from .scenarios.simulation import simulate
from .viewing.view import view

__version__ = "0.1.0"


def __getattr__(name: str):
    if name in ("sweep", "tune", "frontier"):  # imported on first use: campaigns pull in
        from . import campaigns  # scipy.stats and tqdm

        return getattr(campaigns, name)
    raise AttributeError(f"module 'vsc_force' has no attribute {name!r}")


__all__ = [
    "Circle",
    "Constant",
    "ConstantDisturbance",
    "ConstraintCoordinates",
    "Cosine",
    "Cylinder",
    "Ellipsoid",
    "Experiment",
    "ForceSelection",
    "Gains",
    "JointCoordinate",
    "MinimumJerk",
    "Plane",
    "Plant",
    "PositionCoordinate",
    "Robot",
    "RobustBounds",
    "RpyCoordinate",
    "Scenario",
    "ScenarioError",
    "SimulationResult",
    "SineDisturbance",
    "Sphere",
    "SurfaceStack",
    "Table",
    "VscController",
    "VscForceError",
    "__version__",
    "build_controller",
    "build_experiment",
    "compute_bounds",
    "frontier",
    "simulate",
    "sweep",
    "tune",
    "view",
]
