"""The plant engines behind :class:`~vsc_force.plant.Plant`, by name.

Each engine is a sibling module with a :class:`~.base.PlantBackend` subclass; this module
imports each one it can and records it in :data:`engines` (in order of preference), or
the import error in :data:`missing`. :func:`create` builds one for a world.
"""

from __future__ import annotations

from .base import PlantBackend
from .reference import ReferenceBackend

engines: dict[str, type[PlantBackend]] = {}
"""Importable engines by name, most preferred first."""

missing: dict[str, str] = {}
"""Engines that could not be imported, with the reason."""

try:
    from .compiled import CompiledBackend
except ImportError as err:  # pragma: no cover - the kernels import no optional package
    missing["compiled"] = f"{type(err).__name__}: {err}"
else:
    engines["compiled"] = CompiledBackend
engines["reference"] = ReferenceBackend

DEFAULT_ORDER = tuple(engines)
"""What ``backend=None`` tries, in this order (the reference engine always works)."""


def names() -> list[str]:
    """Every engine name, importable or not."""
    return [*engines, *missing]


def available() -> dict[str, str]:
    """The engines that can run at all here: name -> "" ; the others are left out."""
    return {name: "" for name, cls in engines.items() if not cls.unavailable(None)}


def create(name: str | None, world) -> tuple[PlantBackend, str]:
    """An engine for the world: the named one, or the first of DEFAULT_ORDER that runs it.

    Returns:
        (the engine, why a preferred engine was not used; "" when it was).

    Raises:
        InvalidInput: An unknown name, or the named engine cannot run this world (the
            message says why).
    """
    from ...exceptions import InvalidInput

    if name is not None:
        if name not in engines:
            why = f" ({missing[name]})" if name in missing else ""
            raise InvalidInput(f"unknown plant backend {name!r}{why}; valid backends are "
                               f"{names()}")
        backend, reason = _build(engines[name], world)
        if backend is None:
            raise InvalidInput(f"the {name} plant backend is unavailable: {reason}")
        return backend, ""
    reasons = []
    for candidate in DEFAULT_ORDER:
        backend, reason = _build(engines[candidate], world)
        if backend is not None:
            return backend, "; ".join(reasons)
        reasons.append(reason)
    raise AssertionError("the reference backend always builds")  # pragma: no cover


def _build(cls: type[PlantBackend], world) -> tuple[PlantBackend | None, str]:
    reason = cls.unavailable(world)
    if reason:
        return None, reason
    try:
        return cls(world), ""
    except Exception as err:  # any failure leaves the next engine
        return None, (f"the {cls.name} plant could not be built ({type(err).__name__}: "
                      f"{err})")
