"""Scenario files: TOML documents describing robot, world, controller and trajectories.

A scenario is read from a built-in name (``vsc_force/scenarios/NAME.toml``) or a file
path, checked key by key against :data:`SCHEMA` (unknown keys and wrong types are errors
that list the valid keys), completed with defaults, and optionally modified by overrides
``KEY=VALUE`` where KEY is a dotted path with list indices (``plant.surfaces.0.normal``)
and VALUE a TOML value (``[1.0, -0.2, 0.0]``, ``0.1``, ``"nominal"``; a bare word is taken
as a string). Every key is documented in ``docs/scenarios.md``.
"""

from __future__ import annotations

import copy
import difflib
import math
import re
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from ..exceptions import ScenarioError
from ..validation import shown
from .gains import apply_gain_set

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


class _Open:
    """Marks a table whose keys are free (e.g. link names) with values of one type."""

    def __init__(self, value_type, what: str):
        self.value_type, self.what = value_type, what


class _TableList:
    """Marks a list of tables checked by their own builder (surfaces, coordinates).

    ``words`` are strings accepted instead of the list (``coordinates = "default"``).
    """

    def __init__(self, what: str, words: tuple[str, ...] = ()):
        self.what, self.words = what, words


class _Table:
    """Marks a table checked by its own builder (disturbance, trajectory, force)."""

    def __init__(self, what: str, booleans: bool = False):
        self.what, self.booleans = what, booleans  # booleans: its builder takes some


NUMBER = "number"
INTEGER = "integer"
STRING = "string"
BOOL = "boolean"
NUMBERS = "list of numbers"
STRINGS = "list of strings"
NUMBER_OR_NUMBERS = "number or list of numbers"
STRING_OR_NUMBERS = "string or list of numbers"

_MODEL_KEYS = {
    "link_masses": _Open(NUMBER, "link name"),
    "link_mass_scale": _Open(NUMBER, "link name"),
    "payload": NUMBER,
    "payload_frame": STRING,
    "surfaces": _TableList("surface"),
}

SCHEMA: dict[str, Any] = {
    "name": STRING,
    "description": STRING,
    "duration": NUMBER,
    "sample_time": NUMBER,
    "substeps": INTEGER,
    "seed": INTEGER,
    "robot": {
        "model": STRING,
        "contact_frame": STRING,
        "gravity": NUMBERS,
        "locked_joints": STRINGS,
        "locked_values": _Open(NUMBER, "joint name"),
    },
    "plant": {
        "friction": NUMBER,
        "disturbance": _Table("disturbance"),
        "unilateral": BOOL,
        "baumgarte_damping": NUMBER,
        "baumgarte_frequency": NUMBER,
        "sliding_regularization": NUMBER,
        "max_residual": NUMBER,
        "sensor": _Table("sensor"), "contact": _Table("contact"),       # the realism layer
        "torque_limits": STRING_OR_NUMBERS, "joint_limits": STRING,
        "engine": STRING,
        "mujoco": {"timestep": NUMBER, "solref": NUMBERS, "solimp": NUMBERS, "cone": STRING,
                   "impratio": NUMBER, "friction": STRING, "tool_radius": NUMBER,
                   "cone_correction": BOOL},
        **_MODEL_KEYS,
    },
    "controller": {
        "kind": STRING,
        **_MODEL_KEYS,
        "coordinates": _TableList("coordinate", words=("default",)),
        "redundant_joints": STRINGS,
        "coordinate_scaling": STRING,
        "tangent": NUMBERS,
        "force": _Table("force selection"),
        "Kf": NUMBER_OR_NUMBERS,
        "Kp": NUMBER_OR_NUMBERS,
        "Ks": NUMBER_OR_NUMBERS,
        "eps1": NUMBER,
        "boundary_layer": NUMBER,
        "force_input": _Table("force input", booleans=True),  # conditional_integration
        "osc": _Table("osc_force gain"),              # vsc_force.control.osc_force
        "impedance": _Table("impedance gain"),        # vsc_force.control.impedance
        "gains": STRING,                              # vsc_force.scenarios.gains
        "tuned": {"vsc": _Table("tuned vsc gain"), "nominal": _Table("tuned nominal gain"),
                  "osc_force": _Table("tuned osc_force gain"),
                  "impedance": _Table("tuned impedance gain")},
        "bounds": {
            "delta_M": NUMBER, "delta_C": NUMBER, "delta_g": NUMBER, "delta_B": NUMBER,
            "delta_F": NUMBER, "gamma": NUMBER,
        },
    },
    "trajectory": {
        "position": _Table("trajectory"),
        "force": _Table("trajectory"),
    },
    "initial": {
        "position_error": NUMBERS,
        "velocity_error": NUMBERS,
        "force": NUMBER_OR_NUMBERS,
        "q": _Open(NUMBER, "joint name"),
    },
    "uncertainty": _Open("interval", "parameter path"),
    "approach": _Table("approach"),                   # vsc_force.control.approach
    "analysis": {
        "time_samples": INTEGER,
        "max_world_samples": INTEGER,
        "max_condition": NUMBER,
        "warn_condition": NUMBER,
    },
    "acceptance": {  # pass/fail of one run in a campaign (vsc-force sweep)
        "max_position_error": NUMBER, "max_rms_force_error_ratio": NUMBER,
        "contact_kept": BOOL, "force_settle_time": NUMBER,
    },
}

DEFAULTS: dict[str, Any] = {
    "name": "scenario",
    "description": "",
    "duration": 4.0,
    "sample_time": 0.00125,
    "substeps": 4,
    "robot": {"contact_frame": "tool", "locked_joints": [], "locked_values": {}},
    "plant": {
        "friction": 0.0, "disturbance": {"kind": "none"}, "unilateral": True, "engine": "rigid",
        "link_masses": {}, "link_mass_scale": {}, "payload": 0.0, "payload_frame": "",
    },
    "controller": {
        "kind": "vsc", "link_masses": {}, "link_mass_scale": {}, "payload": 0.0,
        "payload_frame": "", "force": {"kind": "normal"}, "eps1": 1.0,
        "boundary_layer": 0.1, "coordinates": "default", "coordinate_scaling": "inertia",
    },
    "trajectory": {},
    "initial": {"q": {}},
    "uncertainty": {},
    "analysis": {"time_samples": 41, "max_world_samples": 256, "max_condition": 1e8,
                 "warn_condition": 1e3},
    "acceptance": {"max_position_error": 2e-3, "max_rms_force_error_ratio": 0.05,
                   "contact_kept": True, "force_settle_time": 0.0},
}

MAX_SUBSTEPS = 1000
"""Upper limit of ``substeps`` (RK4 steps per controller sample)."""
MAX_TIME_SAMPLES = 10001
"""Upper limit of ``analysis.time_samples`` (each costs one bound evaluation per world)."""
MAX_WORLD_SAMPLES = 4096
"""Upper limit of ``analysis.max_world_samples``."""
_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.\-]*")

REQUIRED = ("robot.model", "plant.surfaces", "controller.surfaces", "controller.Kf",
            "controller.Kp", "controller.Ks", "trajectory.position", "trajectory.force")


def builtin_dir() -> Path:
    """Folder of the built-in scenario files."""
    return Path(str(resources.files("vsc_force") / "scenarios"))


def builtin_names() -> list[str]:
    """Names of the built-in scenarios."""
    return sorted(p.stem for p in builtin_dir().glob("*.toml"))


def _type_name(value) -> str:
    return {bool: "boolean", int: "integer", float: "number", str: "string", list: "list",
            dict: "table"}.get(type(value), type(value).__name__)


def _is_number(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def _article(kind: str) -> str:
    return "an" if kind[0] in "aeiou" else "a"


def _no_booleans(value, path: str) -> None:
    """Refuse booleans in builder tables (surfaces, Ψ, trajectories): no key takes one."""
    if isinstance(value, bool):
        raise ScenarioError(f"{path}: expected a number, got {str(value).lower()} (boolean)")
    if isinstance(value, Mapping):
        for key, item in value.items():
            _no_booleans(item, f"{path}.{key}")
    elif isinstance(value, list):
        for i, item in enumerate(value):
            _no_booleans(item, f"{path}.{i}")


def _check_leaf(path: str, kind, value) -> None:
    bad = False
    if kind == NUMBER:
        bad = not _is_number(value)
    elif kind == INTEGER:
        bad = not isinstance(value, int) or isinstance(value, bool)
    elif kind == STRING:
        bad = not isinstance(value, str)
    elif kind == BOOL:
        bad = not isinstance(value, bool)
    elif kind == NUMBERS:
        bad = not isinstance(value, list) or not all(_is_number(x) for x in value)
    elif kind == STRINGS:
        bad = not isinstance(value, list) or not all(isinstance(x, str) for x in value)
    elif kind == STRING_OR_NUMBERS:
        bad = not (isinstance(value, str) or (isinstance(value, list)
                                              and all(_is_number(x) for x in value)))
    elif kind == NUMBER_OR_NUMBERS:
        bad = not (_is_number(value) or (isinstance(value, list) and value
                                         and all(_is_number(x) for x in value)))
    elif kind == "interval":
        bad = not (isinstance(value, list) and len(value) == 2
                   and all(_is_number(x) for x in value) and value[0] <= value[1])
        if bad:
            raise ScenarioError(f"{path}: expected an interval [lo, hi] with lo <= hi, got "
                                f"{shown(value)}")
    if bad:
        finite = " (finite)" if "number" in kind else ""
        raise ScenarioError(f"{path}: expected {_article(kind)} {kind}{finite}, got "
                            f"{shown(value)} ({_type_name(value)})")


def _unknown_key(path: str, key: str, valid: Sequence[str]) -> ScenarioError:
    full = f"{path}.{key}" if path else key
    near = difflib.get_close_matches(key, list(valid), n=3, cutoff=0.5)
    hint = f"; did you mean {' or '.join(repr(n) for n in near)}?" if near else ";"
    where = f"in [{path}]" if path else "at the top level"
    return ScenarioError(f"unknown key {full!r}{hint} valid keys {where} are "
                         f"{sorted(valid)}")


def _validate(data: Mapping, schema: Mapping, path: str = "") -> None:
    if not isinstance(data, Mapping):
        raise ScenarioError(f"{path or 'scenario'}: expected a table, got {shown(data)}")
    for key, value in data.items():
        full = f"{path}.{key}" if path else key
        if key not in schema:
            raise _unknown_key(path, key, list(schema))
        kind = schema[key]
        if isinstance(kind, dict):
            _validate(value, kind, full)
        elif isinstance(kind, _Open):
            if not isinstance(value, Mapping):
                raise ScenarioError(f"{full}: expected a table of {kind.what} = "
                                    f"{kind.value_type}, got {shown(value)}")
            for sub, item in value.items():
                _check_leaf(f"{full}.{sub}", kind.value_type, item)
        elif isinstance(kind, _TableList):
            if isinstance(value, str) and kind.words:
                if value not in kind.words:
                    raise ScenarioError(f"{full}: expected a list of {kind.what} tables or one "
                                        f"of {list(kind.words)}, got {value!r}")
            elif not isinstance(value, list) or not all(isinstance(x, Mapping) for x in value):
                words = f" or one of {list(kind.words)}" if kind.words else ""
                raise ScenarioError(f"{full}: expected a list of {kind.what} tables{words}, "
                                    f"got {shown(value)}")
            if isinstance(value, list):
                _no_booleans(value, full)
        elif isinstance(kind, _Table):
            if not isinstance(value, Mapping):
                raise ScenarioError(f"{full}: expected {_article(kind.what)} {kind.what} "
                                    f"table, got {shown(value)}")
            if not kind.booleans:
                _no_booleans(value, full)
        else:
            _check_leaf(full, kind, value)


def _merge_defaults(data: dict, defaults: Mapping) -> dict:
    out = copy.deepcopy(dict(defaults))
    for key, value in data.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), Mapping) and key not in (
                "disturbance", "force", "position"):
            out[key] = _merge_defaults(dict(value), out[key])
        else:
            out[key] = copy.deepcopy(value)
    return out


def parse_value(text: str):
    """A TOML value from the command line; a bare word is a string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def _schema_at(parts: Sequence[str]):
    node: Any = SCHEMA
    for part in parts:
        if isinstance(node, dict) and part in node:
            node = node[part]
        else:
            return None
    return node


def apply_override(data: dict, key: str, value) -> None:
    """Set ``data[key] = value`` for a dotted key path with list indices.

    Raises:
        ScenarioError: An unknown key (listing the valid ones nearby) or a bad index.
    """
    if not isinstance(key, str) or not key or any(not p for p in key.split(".")):
        raise ScenarioError(f"override key must be a dotted path like 'plant.friction', got "
                            f"{key!r}")
    parts = key.split(".")
    # Keys of [uncertainty] are themselves dotted parameter paths.
    if parts[0] == "uncertainty" and len(parts) > 1:
        parts = ["uncertainty", ".".join(parts[1:])]
    node: Any = data
    schema: Any = SCHEMA
    trail: list[str] = []
    for i, part in enumerate(parts):
        last = i == len(parts) - 1
        where = ".".join(trail)
        if isinstance(node, list):
            try:
                idx = int(part)
            except ValueError:
                raise ScenarioError(f"{where}: is a list; use an index 0..{len(node) - 1}, "
                                    f"got {part!r}") from None
            if idx < 0:
                raise ScenarioError(f"{where}: negative index {part!r}; use an index "
                                    f"0..{len(node) - 1} (or {len(node)} to append)")
            if not idx < len(node):
                if idx == len(node) and last:
                    node.append(value)
                    return
                raise ScenarioError(f"{where}: index {idx} is out of range (the list has "
                                    f"{len(node)} item(s))")
            if last:
                node[idx] = value
                return
            node = node[idx]
            schema = None
        elif isinstance(node, dict):
            if isinstance(schema, dict) and part not in schema:
                raise _unknown_key(where, part, list(schema))
            if last:
                node[part] = value
                return
            if part not in node:
                sub = schema.get(part) if isinstance(schema, dict) else None
                if isinstance(sub, (dict, _Open, _Table)):
                    node[part] = {}
                else:
                    valid = list(node)
                    raise _unknown_key(where, part, valid)
            node = node[part]
            schema = schema.get(part) if isinstance(schema, dict) else None
        else:
            kind = _type_name(node)
            raise ScenarioError(f"{where}: is {_article(kind)} {kind}, it has no key {part!r}")
        trail.append(part)


@dataclass
class Scenario:
    """A validated scenario document.

    Attributes:
        data: The full document with defaults filled in.
        source: File it was read from.
        overrides: The overrides applied, as given.
    """

    data: dict
    source: Path | None = None
    overrides: list[str] = field(default_factory=list)

    @classmethod
    def load(cls, spec: str | Path, overrides: Sequence[str] = ()) -> Scenario:
        """Read a built-in scenario by name or a TOML file, then apply overrides.

        Args:
            spec: A built-in name (see :func:`builtin_names`) or a path to a .toml file.
            overrides: ``KEY=VALUE`` strings.

        Raises:
            ScenarioError: Unknown name (lists the built-ins), unreadable or invalid TOML,
                unknown keys, wrong types.
        """
        path = Path(str(spec)).expanduser()
        if not path.is_file():
            candidate = builtin_dir() / f"{spec}.toml"
            if candidate.is_file():
                path = candidate
            else:
                raise ScenarioError(f"unknown scenario {str(spec)!r}: not a file, and the "
                                    f"built-in scenarios are {builtin_names()}")
        try:
            raw = tomllib.loads(path.read_text(encoding="utf-8"))
        except tomllib.TOMLDecodeError as err:
            raise ScenarioError(f"{path}: not a valid TOML file ({err})") from None
        except (OSError, UnicodeDecodeError) as err:
            raise ScenarioError(f"{path}: cannot be read ({err})") from None
        return cls.from_dict(raw, source=path, overrides=overrides)

    @classmethod
    def from_dict(cls, raw: Mapping, source: Path | None = None,
                  overrides: Sequence[str] = ()) -> Scenario:
        """Validate a document given as a dictionary, then apply overrides."""
        _validate(raw, SCHEMA)
        data = _merge_defaults(dict(raw), DEFAULTS)
        applied = []
        for item in overrides:
            if not isinstance(item, str) or "=" not in item:
                raise ScenarioError(f"override must look like KEY=VALUE, got {item!r}")
            key, text = item.split("=", 1)
            apply_override(data, key.strip(), parse_value(text.strip()))
            applied.append(item)
        _validate(data, SCHEMA)
        apply_gain_set(data)
        _validate(data, SCHEMA)
        for req in REQUIRED:
            node: Any = data
            for part in req.split("."):
                if not isinstance(node, Mapping) or part not in node:
                    raise ScenarioError(f"missing required key {req!r}")
                node = node[part]
        _check_ranges(data)
        return cls(data=data, source=source, overrides=applied)

    # Convenience accessors.
    @property
    def name(self) -> str:
        """Scenario name."""
        return str(self.data["name"])

    @property
    def duration(self) -> float:
        """Simulated duration [s]."""
        return float(self.data["duration"])

    @property
    def sample_time(self) -> float:
        """Controller sample period [s]."""
        return float(self.data["sample_time"])

    @property
    def substeps(self) -> int:
        """RK4 steps per sample."""
        return int(self.data["substeps"])

    @property
    def base_dir(self) -> Path:
        """Folder relative paths in the scenario are resolved against."""
        return self.source.parent if self.source is not None else Path.cwd()

    def get(self, key: str, default=None):
        """Value at a dotted key path, or ``default``."""
        node: Any = self.data
        for part in key.split("."):
            if isinstance(node, Mapping) and part in node:
                node = node[part]
            elif isinstance(node, list) and part.lstrip("-").isdigit() and \
                    -len(node) <= int(part) < len(node):
                node = node[int(part)]
            else:
                return default
        return node

    def with_overrides(self, overrides: Sequence[str]) -> Scenario:
        """A copy with more overrides applied."""
        out = Scenario.from_dict(copy.deepcopy(self.data), self.source, overrides)
        out.overrides = self.overrides + out.overrides
        return out

    def nominal_world(self) -> Scenario:
        """A copy whose plant is the controller's estimate (the tuning world).

        No uncertainty, no friction, no disturbance: the world the baselines are tuned on
        (docs/comparison.md).
        """
        data = copy.deepcopy(self.data)
        plant, ctrl = data["plant"], data["controller"]
        for key in ("surfaces", "link_masses", "link_mass_scale", "payload", "payload_frame"):
            plant[key] = copy.deepcopy(ctrl[key])
        plant.update(friction=0.0, disturbance={"kind": "none"})
        data["uncertainty"] = {}
        return Scenario(data=data, source=self.source, overrides=[*self.overrides, "nominal"])


def _check_ranges(data: Mapping) -> None:
    def positive(key, value, strict=True):
        if not (value > 0 if strict else value >= 0):
            raise ScenarioError(f"{key} must be {'positive' if strict else 'non-negative'}, "
                                f"got {shown(value)}")

    name = data["name"]
    if not _NAME.fullmatch(name) or name in (".", ".."):
        raise ScenarioError(f"name: {name!r} is not a plain name (it names the results folder "
                            "results/NAME): use letters, digits, '_', '-' and '.', no '/' and "
                            "no leading '.'")
    positive("duration", data["duration"])
    positive("sample_time", data["sample_time"])
    if not 1 <= data["substeps"] <= MAX_SUBSTEPS:
        raise ScenarioError(f"substeps must be between 1 and {MAX_SUBSTEPS} (RK4 steps per "
                            f"sample), got {data['substeps']}")
    if data["sample_time"] > data["duration"]:
        raise ScenarioError(f"sample_time ({data['sample_time']}) must not exceed duration "
                            f"({data['duration']})")
    if data["duration"] / data["sample_time"] > 5e7:
        raise ScenarioError("duration / sample_time exceeds 5e7 samples")
    ctrl = data["controller"]
    positive("controller.boundary_layer", ctrl["boundary_layer"])
    positive("controller.eps1", ctrl["eps1"])
    for key in ("Kf", "Kp", "Ks"):
        values = ctrl[key] if isinstance(ctrl[key], list) else [ctrl[key]]
        for v in values:
            positive(f"controller.{key}", v)
    positive("plant.friction", data["plant"]["friction"], strict=False)
    for section in ("plant", "controller"):
        positive(f"{section}.payload", data[section]["payload"], strict=False)
        for table in ("link_masses", "link_mass_scale"):
            for link, value in data[section][table].items():
                positive(f"{section}.{table}.{link}", value)
    bounds = ctrl.get("bounds")
    if bounds:
        for key, value in bounds.items():
            positive(f"controller.bounds.{key}", value, strict=False)
    for key in ("max_position_error", "max_rms_force_error_ratio"):
        positive(f"acceptance.{key}", data["acceptance"][key])
    positive("acceptance.force_settle_time", data["acceptance"]["force_settle_time"],
             strict=False)
    analysis = data["analysis"]
    positive("analysis.warn_condition", analysis["warn_condition"])
    if not 2 <= analysis["time_samples"] <= MAX_TIME_SAMPLES:
        raise ScenarioError(f"analysis.time_samples must be between 2 and {MAX_TIME_SAMPLES}, "
                            f"got {analysis['time_samples']}")
    if not 1 <= analysis["max_world_samples"] <= MAX_WORLD_SAMPLES:
        raise ScenarioError(f"analysis.max_world_samples must be between 1 and "
                            f"{MAX_WORLD_SAMPLES}, got {analysis['max_world_samples']}")
