"""The ``[plant.contact]`` table: the rigid contact or the compliant one, on the Plant front.

The compliant contact (``Plant(..., contact="compliant", stiffness=k, damping=c)``) is a
spring-damper per surface that never pulls; its engines are in
:mod:`vsc_force.plant.backends.compliant` and its model in docs/sensing.md.
:func:`CompliantPlant` is the older constructor's name for it.
"""

from __future__ import annotations

from collections.abc import Mapping

from ..exceptions import ScenarioError
from .front import Plant

CONTACT_KINDS = ("rigid", "compliant")

CONTACT_KEYS = {"rigid": (), "compliant": ("stiffness", "damping")}


def CompliantPlant(rigid: Plant, stiffness: float, damping: float,
                   jit: bool | None = None) -> Plant:
    """The front of ``rigid``'s world with the compliant contact (the older name).

    Args:
        rigid: A plant of the same world (robot, frame, surfaces, friction, disturbance,
            sliding regularization).
        stiffness: k > 0 [N/m].
        damping: c ≥ 0 [N s/m].
        jit: None: the compiled engine when it can run the world, else the reference one;
            True: compiled or InvalidInput; False: the reference engine.

    Raises:
        ScenarioError: A stiffness or damping out of range.
    """
    return Plant(rigid.robot, rigid.frame, rigid.surfaces, rigid.friction, rigid.disturbance,
                 sliding_regularization=rigid.sliding_regularization, jit=jit,
                 contact="compliant", stiffness=stiffness, damping=damping)


def contact_plant(spec: Mapping | None, rigid: Plant, key: str = "plant.contact") -> Plant:
    """The plant a ``[plant.contact]`` table asks for: ``rigid`` itself or a compliant one.

    Raises:
        ScenarioError: An unknown kind or key, or a stiffness/damping out of range.
    """
    if not spec:
        return rigid
    if not isinstance(spec, Mapping):
        raise ScenarioError(f"{key}: expected a table with a kind in {list(CONTACT_KINDS)}")
    kind = spec.get("kind", "rigid")
    if kind not in CONTACT_KINDS:
        raise ScenarioError(f"{key}.kind: expected one of {list(CONTACT_KINDS)}, got {kind!r}")
    for name in spec:
        if name != "kind" and name not in CONTACT_KEYS[kind]:
            raise ScenarioError(f"{key}: unknown key {name!r} for kind {kind!r}; valid keys "
                                f"are {['kind', *CONTACT_KEYS[kind]]}")
    if kind == "rigid":
        return rigid
    if "stiffness" not in spec:
        raise ScenarioError(f"{key}.stiffness: a compliant contact needs a stiffness [N/m]")
    return CompliantPlant(rigid, spec["stiffness"], spec.get("damping", 0.0))
