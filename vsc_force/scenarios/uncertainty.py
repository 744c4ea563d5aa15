"""The uncertainty box of a scenario (Remark 1): its parameters and world samples.

``[uncertainty]`` maps parameter paths of ``[plant]`` to intervals [lo, hi]; the world
samples are the nominal plant, the box's vertices (at most ``analysis.max_world_samples``,
drawn with a fixed seed when there are more) and its centre.
"""

from __future__ import annotations

import copy
import itertools
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..control.bounds import WorldSample
from ..exceptions import ScenarioError
from ..model.coordinates import ConstraintCoordinates, Coordinate
from ..model.disturbances import disturbance_from_spec
from ..model.robot import Robot
from ..model.surfaces import MOTION_KEYS
from .builders import check_independent, key_context, model_variant, surface_stack


def _set_path(table: dict, path: str, value) -> None:
    parts = path.split(".")
    node: Any = table
    for i, part in enumerate(parts):
        last = i == len(parts) - 1
        if isinstance(node, list):
            if not part.isdigit() or not -len(node) <= int(part) < len(node):
                raise ScenarioError(f"uncertainty: {path!r}: no index {part!r} in the plant")
            idx = int(part)
            if last:
                node[idx] = value
            else:
                node = node[idx]
        elif isinstance(node, dict):
            if part not in node:
                raise ScenarioError(f"uncertainty: {path!r} is not a parameter of [plant]; "
                                    f"the keys there are {sorted(node)}")
            if last:
                node[part] = value
            else:
                node = node[part]
        else:
            raise ScenarioError(f"uncertainty: {path!r} does not lead to a number")


def get_path(table: Mapping, path: str):
    """The value at a dotted path with list indices (``surfaces.0.normal``)."""
    node: Any = table
    for part in path.split("."):
        if isinstance(node, list) and part.isdigit() and \
                -len(node) <= int(part) < len(node):
            node = node[int(part)]
        elif isinstance(node, Mapping) and part in node:
            node = node[part]
        else:
            valid = sorted(node) if isinstance(node, Mapping) else []
            raise ScenarioError(f"uncertainty: {path!r} is not a parameter of [plant]"
                                + (f"; the keys there are {valid}" if valid else ""))
    return node


def _with_motion_default(plant: dict, path: str) -> None:
    """Give a surface the tilt/shift key ``path`` names (0) when its table lacks it."""
    parts = path.split(".")
    if len(parts) != 3 or parts[0] != "surfaces" or parts[2] not in MOTION_KEYS[::2]:
        return
    surfaces = plant.get("surfaces")
    if (isinstance(surfaces, list) and parts[1].isdigit() and int(parts[1]) < len(surfaces)
            and isinstance(surfaces[int(parts[1])], dict)):
        surfaces[int(parts[1])].setdefault(parts[2], 0.0)


def uncertain_parameters(data: Mapping) -> list[tuple[str, float, float]]:
    """The box of ``[uncertainty]``: (plant path, low, high) for each uncertain number."""
    params = []
    plant = copy.deepcopy(data["plant"])
    for raw_path, interval in data["uncertainty"].items():
        path = raw_path[len("plant."):] if raw_path.startswith("plant.") else raw_path
        _with_motion_default(plant, path)
        if path.startswith("link_masses.") or path.startswith("link_mass_scale."):
            table, link = path.split(".", 1)
            plant.setdefault(table, {})
            if link not in plant[table]:
                # A link mass not set in [plant] is the URDF's: allowed as a parameter.
                params.append((path, float(interval[0]), float(interval[1])))
                continue
        current = get_path(plant, path)
        numeric = (isinstance(current, (int, float)) and not isinstance(current, bool)) or (
            isinstance(current, list) and all(isinstance(x, (int, float)) for x in current))
        if not numeric:
            raise ScenarioError(f"uncertainty.{raw_path}: the plant value {current!r} is not "
                                "numeric")
        params.append((path, float(interval[0]), float(interval[1])))
    return params


def plant_variant(plant: Mapping, assignment: Mapping[str, float]) -> dict:
    """A copy of the ``[plant]`` table with each path of ``assignment`` set."""
    out = copy.deepcopy(dict(plant))
    for path, value in assignment.items():
        table, _, link = path.partition(".")
        if table in ("link_masses", "link_mass_scale") and "." not in link:
            out.setdefault(table, {})[link] = value
            continue
        _with_motion_default(out, path)
        current = get_path(out, path)
        if isinstance(current, list):
            value = [value] * len(current)
        _set_path(out, path, value)
    return out


def world_samples(data: Mapping, base: Robot, frame: str, psi: list[Coordinate],
                  max_condition: float, p0: np.ndarray, base_dir=None) -> list[WorldSample]:
    """The nominal world, the box's vertices (at most max_world_samples) and its centre.

    Errors in the nominal world name the scenario key (``plant...``,
    ``controller.coordinates``); errors in another world sample name it under
    ``uncertainty``.
    """
    params = uncertain_parameters(data)
    nv = base.nv
    assignments: list[dict[str, float]] = [{}]
    if params:
        limit = int(data["analysis"]["max_world_samples"])
        vertices = list(itertools.product(*[(lo, hi) for _, lo, hi in params]))
        if len(vertices) > limit:
            rng = np.random.default_rng(0)
            keep = rng.choice(len(vertices), size=limit, replace=False)
            vertices = [vertices[i] for i in sorted(keep)]
        centre = tuple(0.5 * (lo + hi) for _, lo, hi in params)
        for vertex in [*vertices, centre]:
            assignments.append({p[0]: float(x) for p, x in zip(params, vertex, strict=True)})
    worlds = []
    for assignment in assignments:
        plant = plant_variant(data["plant"], assignment)
        label = ", ".join(f"{k}={v:g}" for k, v in assignment.items()) or "nominal"
        robot = model_variant(base, plant, frame, "plant")
        surfaces = surface_stack(plant["surfaces"], "plant.surfaces", base_dir)
        where = "uncertainty" if assignment else "controller.coordinates"
        check_independent(surfaces, p0, f"uncertainty (world sample {label})")
        with key_context(f"{where} (world sample {label})" if assignment else where):
            coords = ConstraintCoordinates(robot, frame, surfaces, psi, max_condition)
        with key_context("plant.disturbance"):
            disturbance = disturbance_from_spec(plant["disturbance"], nv)
        peak = None if disturbance is None else disturbance.peak()
        if peak is None and disturbance is not None:
            raise ScenarioError("plant.disturbance: a disturbance without a known peak cannot "
                                "enter the computed bounds; give controller.bounds")
        friction = float(plant["friction"])
        if friction < 0:
            raise ScenarioError(f"uncertainty: friction {friction} is negative")
        worlds.append(WorldSample(coordinates=coords, friction=friction,
                                  disturbance_peak=peak, label=label))
    return worlds
