"""vsc-force: robust VSC motion and force control on uncertain constraint surfaces.

The variable structure controller of "VSC Motion and Force Control of Robot Manipulators
in the Presence of Environmental Constraint Uncertainties" (1994), on any Pinocchio robot.
"""

from .bounds import BoundsReport, RobustBounds, WorldSample, compute_bounds
from .certificates import ContactCertificate, ReachingCertificate
from .controller import Gains, VscController, build_controller, reference_torque
from .coordinates import (
    ConstraintCoordinates,
    CoordinateState,
    JointCoordinate,
    PositionCoordinate,
    RpyCoordinate,
    coordinate_from_spec,
)
from .disturbances import (
    CallableDisturbance,
    ConstantDisturbance,
    Disturbance,
    NoDisturbance,
    SineDisturbance,
    disturbance_from_spec,
)
from .events import LIFT_OFF, TOUCH_DOWN, ContactEvent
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
from .experiment import CheckReport, Experiment, build_experiment
from .forces import ForceSelection, interaction_matrix, sliding_direction
from .plant import DEFAULT_STEP, ContactDynamics, Plant
from .results import SimulationResult
from .robot import Robot, RobotTerms
from .scenario import Scenario
from .simulation import simulate
from .surfaces import Cylinder, Plane, Sphere, Surface, SurfaceStack, surface_from_spec
from .trajectories import (
    Circle,
    Constant,
    Cosine,
    MinimumJerk,
    Table,
    Trajectory,
    trajectory_from_spec,
)
from .transformed import TransformedDynamics, transformed_dynamics
from .view import view

__version__ = "0.1.0"

__all__ = [
    "DEFAULT_STEP",
    "LIFT_OFF",
    "TOUCH_DOWN",
    "AssumptionViolated",
    "BoundsReport",
    "CallableDisturbance",
    "CheckReport",
    "Circle",
    "Constant",
    "ConstantDisturbance",
    "ConstraintCoordinates",
    "ContactCertificate",
    "ContactDynamics",
    "ContactEvent",
    "CoordinateState",
    "Cosine",
    "Cylinder",
    "Disturbance",
    "Experiment",
    "ForceSelection",
    "Gains",
    "InvalidCoordinates",
    "InvalidInput",
    "InvalidSurface",
    "JointCoordinate",
    "MinimumJerk",
    "NoDisturbance",
    "Plane",
    "Plant",
    "PositionCoordinate",
    "ProjectionFailed",
    "ReachingCertificate",
    "Robot",
    "RobotTerms",
    "RobustBounds",
    "RpyCoordinate",
    "Scenario",
    "ScenarioError",
    "SimulationDiverged",
    "SimulationResult",
    "SineDisturbance",
    "SingularJacobian",
    "Sphere",
    "Surface",
    "SurfaceStack",
    "Table",
    "Trajectory",
    "TransformedDynamics",
    "UnknownFrame",
    "UnknownJoint",
    "UnknownLink",
    "UnknownRobot",
    "VscController",
    "VscForceError",
    "WorldSample",
    "__version__",
    "build_controller",
    "build_experiment",
    "compute_bounds",
    "coordinate_from_spec",
    "disturbance_from_spec",
    "interaction_matrix",
    "reference_torque",
    "simulate",
    "sliding_direction",
    "surface_from_spec",
    "trajectory_from_spec",
    "transformed_dynamics",
    "view",
]
