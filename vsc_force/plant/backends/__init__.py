"""The plant engines behind :class:`~vsc_force.plant.Plant`, by contact, engine and name.

Every engine is a :class:`~.base.PlantBackend` subclass with one interface (``dynamics``,
``sample``, ``advance``, ``reset``, ``penetration``, ``energy``):

====================  ==========  =====================================================
contact / engine      backend     module
====================  ==========  =====================================================
rigid, pinocchio      compiled    :mod:`.compiled` (numba kernels)
rigid, pinocchio      reference   :mod:`.reference` (Pinocchio and numpy)
compliant, pinocchio  compiled    :mod:`.compliant` (``CompliantCompiled``)
compliant, pinocchio  reference   :mod:`.compliant` (``CompliantReference``)
rigid, mujoco         (MuJoCo's)  :mod:`vsc_force.plant.mujoco_plant` (registered by
                                  ``vsc_force.plant`` through :func:`register`)
====================  ==========  =====================================================

This module imports each rigid engine it can and records it in :data:`engines` (in order
of preference), or the import error in :data:`missing`; :func:`create` builds a rigid one,
:func:`build` any engine from an :class:`EngineSpec`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..parameters import PlantWorld
from .base import PlantBackend
from .compliant import CompliantWorld, compliant_engine
from .reference import ReferenceBackend

CONTACTS = ("rigid", "compliant")
"""The contact models of the Pinocchio engines."""
ENGINES = ("pinocchio", "mujoco")
"""The simulators."""

external: dict[str, type] = {}
"""Engines other than Pinocchio's, by ``engine`` name (filled by :func:`register`)."""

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


def register(engine: str, cls: type) -> None:
    """Make ``Plant(..., engine=engine)`` build ``cls(world, options, timestep, ...)``."""
    external[engine] = cls


@dataclass(frozen=True)
class EngineSpec:
    """Which engine a front runs, and the parameters only that engine has.

    Attributes:
        contact: ``"rigid"`` or ``"compliant"`` (the Pinocchio engines).
        engine: ``"pinocchio"`` or ``"mujoco"``.
        backend: ``"compiled"``, ``"reference"`` or None (the first that runs the world).
        jit: The older spelling of backend (None, True: compiled, False: reference).
        stiffness: k > 0 of the compliant contact [N/m].
        damping: c ≥ 0 of the compliant contact [N s/m].
        mujoco: The ``[plant.mujoco]`` options (a ``MujocoOptions``), or None.
        timestep: MuJoCo's step [s], or None (its default).
        max_penetration: A MuJoCo penetration beyond this stops ``advance`` [m].
        check_at: Where the MuJoCo model is checked against Pinocchio's (nq), or None.
    """

    contact: str = "rigid"
    engine: str = "pinocchio"
    backend: str | None = None
    jit: bool | None = None
    stiffness: float | None = None
    damping: float = 0.0
    mujoco: object | None = None
    timestep: float | None = None
    max_penetration: float = 0.005
    check_at: np.ndarray | None = None


def build(world: PlantWorld, spec: EngineSpec) -> tuple[PlantBackend, str]:
    """The engine a spec asks for, on the world.

    Returns:
        (the engine, why the compiled one is not used; "" when it is).

    Raises:
        InvalidInput: The named backend cannot run this world (the message says why).
        MujocoUnavailable, MujocoModelError: The MuJoCo engine cannot be built.
    """
    from ...exceptions import InvalidInput

    if spec.engine != "pinocchio":
        if spec.engine not in external:
            raise InvalidInput(f"the {spec.engine} engine is not registered (import "
                               "vsc_force.plant)")
        return external[spec.engine](world, spec.mujoco, spec.timestep,
                                     spec.max_penetration, spec.check_at), ""
    if spec.contact == "compliant":
        p = world.parameters
        cw = CompliantWorld(model=world.model, frame_id=world.frame_id,
                            surfaces=world.surfaces, friction=p.friction,
                            sliding_regularization=p.sliding_regularization,
                            disturbance=world.disturbance, stiffness=spec.stiffness,
                            damping=spec.damping)
        jit = spec.jit if spec.backend is None else spec.backend == "compiled"
        return compliant_engine(cw, jit)
    name = spec.backend
    if name is None and spec.jit is not None:
        name = "compiled" if spec.jit else "reference"
    return create(name, world)


def installed() -> dict[str, dict]:
    """Every engine that can run here, by label, as the ``Plant`` keywords that pick it.

    Labels: ``"rigid-compiled"``, ``"rigid-reference"``, ``"compliant-compiled"``,
    ``"compliant-reference"``, ``"mujoco"`` (the compiled ones need numba, MuJoCo its
    package). The engine conformance test runs each of them.
    """
    from importlib.util import find_spec

    from ...kernels.jit import jit_available

    out = {f"rigid-{name}": {"backend": name} for name in available()}
    if jit_available()[0]:
        out["compliant-compiled"] = {"contact": "compliant", "backend": "compiled"}
    out["compliant-reference"] = {"contact": "compliant", "backend": "reference"}
    if "mujoco" in external and find_spec("mujoco") is not None:
        out["mujoco"] = {"engine": "mujoco"}
    return out
