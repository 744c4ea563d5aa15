"""vsc-force: robust VSC motion and force control on uncertain constraint surfaces.

The variable structure controller of "VSC Motion and Force Control of Robot Manipulators
in the Presence of Environmental Constraint Uncertainties" (1994), on any Pinocchio robot.
"""

from .coordinates import (
    ConstraintCoordinates,
    CoordinateState,
    JointCoordinate,
    PositionCoordinate,
    RpyCoordinate,
    coordinate_from_spec,
)
from .exceptions import (
    AssumptionViolated,
    InvalidCoordinates,
    InvalidInput,
    InvalidSurface,
    ProjectionFailed,
    ScenarioError,
    SimulationDiverged,
    SingularJacobian,
    UnknownFrame,
    UnknownJoint,
    UnknownLink,
    UnknownRobot,
    VscForceError,
)
from .forces import ForceSelection, interaction_matrix, sliding_direction
from .robot import Robot, RobotTerms
from .surfaces import Cylinder, Plane, Sphere, Surface, SurfaceStack, surface_from_spec
from .transformed import TransformedDynamics, transformed_dynamics

__version__ = "0.1.0"

__all__ = [
    "AssumptionViolated",
    "ConstraintCoordinates",
    "CoordinateState",
    "Cylinder",
    "ForceSelection",
    "InvalidCoordinates",
    "InvalidInput",
    "InvalidSurface",
    "JointCoordinate",
    "Plane",
    "PositionCoordinate",
    "ProjectionFailed",
    "Robot",
    "RobotTerms",
    "RpyCoordinate",
    "ScenarioError",
    "SimulationDiverged",
    "SingularJacobian",
    "Sphere",
    "Surface",
    "SurfaceStack",
    "TransformedDynamics",
    "UnknownFrame",
    "UnknownJoint",
    "UnknownLink",
    "UnknownRobot",
    "VscForceError",
    "__version__",
    "coordinate_from_spec",
    "interaction_matrix",
    "sliding_direction",
    "surface_from_spec",
    "transformed_dynamics",
]
