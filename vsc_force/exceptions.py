"""Exceptions raised by vsc-force.

Every error the library raises on purpose derives from :class:`VscForceError`, so a user
catches one class. Messages name the offending key or value and, where there is a finite
set of valid choices, list them.
"""

from __future__ import annotations

from collections.abc import Iterable


def _choices(valid: Iterable[str], limit: int = 40) -> str:
    items = sorted(str(v) for v in valid)
    text = ", ".join(repr(v) for v in items[:limit])
    if len(items) > limit:
        text += f", ... ({len(items) - limit} more)"
    return text


class VscForceError(Exception):
    """Base class of every error raised by vsc-force."""


class InvalidInput(VscForceError, ValueError):
    """A value given to the library has the wrong shape, sign or type."""


class UnknownRobot(VscForceError, LookupError):
    """A robot name is neither a URDF path, a file in ``robots/`` nor an example-robot-data name."""

    def __init__(self, name: str, valid: Iterable[str]):
        super().__init__(f"unknown robot {name!r}: give a URDF path or one of {_choices(valid)}")
        self.name = name


class UnknownFrame(VscForceError, LookupError):
    """A frame name does not exist in the robot model."""

    def __init__(self, name: str, valid: Iterable[str]):
        super().__init__(f"unknown frame {name!r}; the model's frames are {_choices(valid, 80)}")
        self.name = name


class UnknownJoint(VscForceError, LookupError):
    """A joint name does not exist in the robot model."""

    def __init__(self, name: str, valid: Iterable[str], context: str = "joint"):
        super().__init__(f"unknown {context} {name!r}; the model's joints are {_choices(valid)}")
        self.name = name


class UnknownLink(VscForceError, LookupError):
    """A link name does not name a moving body of the robot model."""

    def __init__(self, name: str, valid: Iterable[str]):
        super().__init__(
            f"unknown link {name!r}; links whose mass can be set are {_choices(valid)}"
        )
        self.name = name


class InvalidSurface(VscForceError, ValueError):
    """A constraint surface is ill-defined (zero normal, non-positive radius, ...)."""


class InvalidCoordinates(VscForceError, ValueError):
    """The generalized coordinates Psi(q) do not fit the robot and the surfaces."""


class SingularJacobian(VscForceError, ArithmeticError):
    """The constraint-coordinate Jacobian J_q (Eq. 8) is singular or nearly so."""

    def __init__(self, message: str, condition_number: float):
        super().__init__(message)
        self.condition_number = condition_number


class ProjectionFailed(VscForceError, ArithmeticError):
    """A configuration could not be projected onto the constraint surfaces."""


class SimulationDiverged(VscForceError, ArithmeticError):
    """A simulation produced a non-finite state or left its constraint surfaces."""

    def __init__(self, message: str, time: float, last_state: tuple | None = None):
        super().__init__(message)
        self.time = time
        self.last_state = last_state


class FrozenParameter(VscForceError, AttributeError):
    """An attribute fixed at construction was assigned (build a new object instead)."""


class AssumptionViolated(VscForceError, ValueError):
    """An assumption of the paper (e.g. Eq. 20, gamma < 1) does not hold."""


class ScenarioError(VscForceError, ValueError):
    """A scenario file or override is invalid: unknown key, wrong type or length."""

class ResultError(VscForceError, ValueError):
    """A result directory is missing or incomplete."""

class PlottingUnavailable(VscForceError, ImportError):
    """matplotlib is not installed (``pip install "vsc-force[plot]"``)."""

class ViewerServerError(VscForceError, RuntimeError):
    """The meshcat server could not be started."""


class Unsupported(VscForceError):
    """The compiled step cannot evaluate part of this controller (the message says what)."""


class OutputError(VscForceError, OSError):
    """An output path cannot be written: under a file, onto a folder or file, unwritable."""


class MujocoUnavailable(VscForceError, ImportError):
    """MuJoCo is not installed (the ``mujoco`` extra)."""


class MujocoModelError(VscForceError, ValueError):
    """The world cannot be built in MuJoCo, or its model disagrees with Pinocchio's."""


class CampaignError(VscForceError, RuntimeError):
    """A campaign cannot start or continue (its folder, its executor, --resume)."""
