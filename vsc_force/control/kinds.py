"""Every controller kind a scenario can ask for, and the factory that builds one by name.

The VSC law and its ε = 0 and uncontrolled variants (:mod:`.controller`) and the baselines
(:mod:`.osc_force`, :mod:`.impedance`, over :mod:`.baselines`). A new kind is a module with
its ``build_<kind>`` and one entry here (docs/architecture.md).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from ..exceptions import InvalidInput
from ..model.coordinates import ConstraintCoordinates
from ..model.forces import ForceSelection
from ..model.trajectories import Trajectory
from .bounds import RobustBounds
from .controller import CONTROLLER_KINDS, Gains, VscController
from .impedance import build_impedance
from .osc_force import build_osc_force

BASELINE_KINDS = ("osc_force", "impedance")
"""The baseline controllers of docs/comparison.md."""
ALL_KINDS = CONTROLLER_KINDS + BASELINE_KINDS
"""Every ``controller.kind``."""


def build_scenario_controller(ctrl: Mapping, coordinates: ConstraintCoordinates,
                              selection: ForceSelection, gains: Gains, bounds: RobustBounds,
                              position: Trajectory, force: Trajectory,
                              q0: np.ndarray) -> VscController:
    """The controller of a scenario's ``[controller]`` table, by ``kind``.

    Raises:
        InvalidInput: An unknown kind (the message lists all of them).
        ScenarioError: A bad baseline gain.
    """
    kind = ctrl["kind"]
    if kind not in ALL_KINDS:
        raise InvalidInput(f"kind must be one of {list(ALL_KINDS)}, got {kind!r}")
    if kind == "osc_force":
        return build_osc_force(ctrl.get("osc", {}), coordinates, selection, gains, bounds,
                               position, force)
    if kind == "impedance":
        return build_impedance(ctrl.get("impedance", {}), coordinates, selection, gains,
                               bounds, position, force, q0)
    return VscController(coordinates, selection, gains, bounds, position, force, kind=kind)
