"""Gain sets of a scenario: its own gains, or the tuned gains of ``vsc-force tune``.

``controller.gains`` selects which gains the controller runs:

- ``"own"`` (the default): the keys of ``[controller]`` as written (``Kf``, ``Kp``,
  ``Ks``, ``eps1``, ``boundary_layer``, ``bounds``) and the baselines' ``[controller.osc]``
  and ``[controller.impedance]`` tables;
- ``"tuned"``: the table ``[controller.tuned.KIND]`` of the controller's kind, written by
  ``vsc-force tune`` (docs/tuning.md), replaces them.

The tuned table of ``vsc`` and ``nominal`` holds ``[controller]`` keys; the one of
``osc_force`` replaces ``[controller.osc]`` and the one of ``impedance`` replaces
``[controller.impedance]``. A key ``scale`` in a ``vsc`` or ``nominal`` table records the
bandwidth scale the tuner chose; it is informational and not applied.
"""

from __future__ import annotations

import copy

from ..exceptions import ScenarioError

GAIN_SETS = ("own", "tuned")
"""Values of ``controller.gains``."""
TUNABLE_KINDS = ("vsc", "nominal", "osc_force", "impedance")
"""Controller kinds with a tuned-gain table."""
LAW_KEYS = ("Kf", "Kp", "Ks", "eps1", "boundary_layer", "bounds", "scale")
"""Keys of a tuned ``vsc`` or ``nominal`` table (``scale`` informational)."""
BASELINE_TABLE = {"osc_force": "osc", "impedance": "impedance"}
"""The ``[controller]`` sub-table a baseline's tuned table replaces."""


def apply_gain_set(data: dict) -> None:
    """Apply ``controller.gains`` to a validated scenario document, in place.

    Raises:
        ScenarioError: ``gains`` is not one of :data:`GAIN_SETS`, or ``"tuned"`` is asked
            for a kind without a ``[controller.tuned.KIND]`` table, or the table has keys
            its kind does not take.
    """
    ctrl = data["controller"]
    choice = ctrl.get("gains", "own")
    if choice not in GAIN_SETS:
        raise ScenarioError(f"controller.gains: {choice!r} is not a gain set; valid values "
                            f"are {list(GAIN_SETS)}")
    tuned = ctrl.get("tuned", {})
    for kind, table in tuned.items():
        if kind not in TUNABLE_KINDS:
            raise ScenarioError(f"controller.tuned.{kind}: unknown controller kind; tuned "
                                f"gains exist for {list(TUNABLE_KINDS)}")
        if kind in BASELINE_TABLE:
            continue
        bad = sorted(set(table) - set(LAW_KEYS))
        if bad:
            raise ScenarioError(f"controller.tuned.{kind}: unknown key(s) {bad}; valid keys "
                                f"are {list(LAW_KEYS)}")
    if choice == "own":
        return
    kind = ctrl.get("kind", "vsc")
    if kind not in tuned:
        have = sorted(tuned) or "none"
        raise ScenarioError(
            f"controller.gains = \"tuned\" but the scenario has no [controller.tuned.{kind}] "
            f"table (tuned kinds: {have}); run `vsc-force tune SCENARIO --kind {kind}` and "
            "use its tuned.toml")
    table = copy.deepcopy(tuned[kind])
    if kind in BASELINE_TABLE:
        ctrl[BASELINE_TABLE[kind]] = table
        return
    for key, value in table.items():
        if key != "scale":
            ctrl[key] = value
