"""Worlds of the uncertainty box: its parameters, quasi-random samples, and overrides.

The box is every ``[uncertainty]`` parameter the scenario declares (read by the same code
that computes the robust bounds, so that a new numeric key is sampled with no change
here). A world is a point of the box, written as ``--set`` overrides of the scenario, so
that ``vsc-force run SCENARIO --set ...`` replays it exactly (floats are written with
``repr``, which TOML reads back to the same double).
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.stats import qmc

from ..exceptions import ScenarioError
from ..scenarios.schema import SCHEMA, Scenario
from ..scenarios.toml_writer import toml_value
from ..scenarios.uncertainty import get_path, plant_variant, uncertain_parameters

METHODS = ("sobol", "lhs")
"""Sampling designs: scrambled Sobol' (prefix-stable) and Latin hypercube."""


@dataclass(frozen=True)
class Parameter:
    """One axis of the uncertainty box.

    Attributes:
        path: The parameter's path relative to ``[plant]`` (``"surfaces.0.tilt"``).
        lo: Lower end of the interval.
        hi: Upper end of the interval.
    """

    path: str
    lo: float
    hi: float

    @property
    def key(self) -> str:
        """The scenario key that sets it (``plant.surfaces.0.tilt``)."""
        head = self.path.split(".", 1)[0]
        return self.path if head in SCHEMA and head != "plant" else f"plant.{self.path}"

    def value(self, u: float) -> float:
        """The parameter at the unit coordinate u ∈ [0, 1]."""
        return float(self.lo + u * (self.hi - self.lo))


@dataclass(frozen=True)
class World:
    """One sampled world.

    Attributes:
        index: Sample index i (sample i of seed S is the same world everywhere).
        values: The parameter values, in the order of the box's parameters.
        overrides: ``KEY=VALUE`` strings that set them on the scenario.
    """

    index: int
    values: tuple[float, ...]
    overrides: tuple[str, ...]


def box_parameters(scenario: Scenario) -> tuple[Parameter, ...]:
    """The parameters of the scenario's ``[uncertainty]`` box, in the file's order.

    Raises:
        ScenarioError: The box is empty, or a path does not lead to a numeric plant value.
    """
    params = tuple(Parameter(p, lo, hi) for p, lo, hi in uncertain_parameters(scenario.data))
    if not params:
        raise ScenarioError(f"uncertainty: scenario {scenario.name!r} has an empty "
                            "[uncertainty] box; a campaign samples it (add intervals, e.g. "
                            "--set 'uncertainty.friction=[0.0,0.3]')")
    return params


def unit_samples(method: str, dim: int, n: int, seed: int) -> np.ndarray:
    """Points 0 .. n-1 of a design in the unit cube [0, 1]^dim, shape (n, dim).

    ``sobol``: the first n points of the scrambled Sobol' sequence of ``seed``; point i
    does not depend on n. ``lhs``: a Latin hypercube of n points of ``seed`` (a design of
    n points: point i depends on n too).

    Raises:
        ScenarioError: An unknown method (lists the valid ones).
    """
    if method not in METHODS:
        raise ScenarioError(f"sampling method {method!r} is unknown; valid methods are "
                            f"{list(METHODS)}")
    if method == "lhs":
        return qmc.LatinHypercube(d=dim, seed=seed).random(n)
    with warnings.catch_warnings():  # n need not be a power of 2 for a campaign
        warnings.simplefilter("ignore", UserWarning)
        return qmc.Sobol(d=dim, scramble=True, seed=seed).random(n)


def world_overrides(scenario: Scenario, params: Sequence[Parameter],
                    values: Sequence[float]) -> tuple[str, ...]:
    """The ``KEY=VALUE`` overrides that put the scenario's plant at a point of the box.

    They set what the bound computation's world sample sets (an interval on a list sets
    every component).
    """
    assignment = {p.path: float(x) for p, x in zip(params, values, strict=True)}
    plant = plant_variant(scenario.data["plant"], assignment)
    return tuple(f"{p.key}={toml_value(get_path(plant, p.path))}" for p in params)


def sample_worlds(scenario: Scenario, n: int, seed: int = 0, method: str = "sobol",
                  params: Sequence[Parameter] | None = None) -> list[World]:
    """Worlds 0 .. n-1 of the box: deterministic functions of (seed, i) (and n for lhs)."""
    params = box_parameters(scenario) if params is None else tuple(params)
    units = unit_samples(method, len(params), n, seed)
    worlds = []
    for i, u in enumerate(units):
        values = tuple(p.value(x) for p, x in zip(params, u, strict=True))
        worlds.append(World(index=i, values=values,
                            overrides=world_overrides(scenario, params, values)))
    return worlds
