"""Scenario documents written back as TOML that :class:`~vsc_force.scenarios.Scenario` reads.

Tables become ``[section]`` headers, lists of tables and tables inside lists become inline
tables, floats are written with ``repr`` (TOML reads back the same double). Used for the
tuner's ``tuned.toml`` and for pinning values into override strings.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence

import numpy as np

from ..exceptions import ScenarioError

_BARE = re.compile(r"[A-Za-z0-9_-]+")


def toml_key(key: str) -> str:
    """A key as TOML text: bare where it may be, quoted otherwise (``"surfaces.0.tilt"``)."""
    key = str(key)
    return key if _BARE.fullmatch(key) else toml_value(key)


def toml_value(value) -> str:
    """A value as TOML text that reads back exactly (floats by ``repr``).

    Raises:
        ScenarioError: A non-finite number or a value TOML cannot hold.
    """
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, np.integer)) and not isinstance(value, bool):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        x = float(value)
        if not math.isfinite(x):
            raise ScenarioError(f"cannot write the non-finite value {x!r} as a scenario value")
        return repr(x)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, Mapping):
        return "{" + ", ".join(f"{toml_key(k)} = {toml_value(v)}" for k, v in value.items()) + "}"
    if isinstance(value, (Sequence, np.ndarray)):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    raise ScenarioError(f"cannot write {value!r} as a scenario value")


def dumps(data: Mapping, header: str = "") -> str:
    """A scenario document as TOML text.

    Args:
        data: The document (nested tables, lists, numbers, strings, booleans).
        header: Comment lines put first (each prefixed with ``# ``).

    Returns:
        The TOML text; ``tomllib.loads`` of it equals ``data`` (ints stay ints).
    """
    lines = [f"# {line}" if line else "#" for line in header.splitlines()]

    def table(node: Mapping, path: tuple[str, ...]) -> None:
        leaves = [(k, v) for k, v in node.items() if not isinstance(v, Mapping)]
        subs = [(k, v) for k, v in node.items() if isinstance(v, Mapping)]
        if path and (leaves or not subs):
            lines.append("")
            lines.append("[" + ".".join(toml_key(p) for p in path) + "]")
        for key, value in leaves:
            lines.append(f"{toml_key(key)} = {toml_value(value)}")
        for key, value in subs:
            table(value, (*path, key))

    table(data, ())
    return "\n".join(lines) + "\n"


def replace_tables(text: str, tables: Mapping[str, Mapping], comment: str = "") -> str:
    """Scenario TOML text with tables replaced or appended, other lines kept as they are.

    Args:
        text: The file's text.
        tables: Header path (``"controller.tuned.vsc"``) to the table's key/value pairs;
            a table of that header in ``text`` is removed (to the next header), then every
            table is appended at the end.
        comment: Comment lines put before the appended tables.

    Returns:
        The new text (``tomllib`` reads the appended tables as given).
    """
    heads = {f"[{path}]" for path in tables}
    out, skipping = [], False
    for line in text.splitlines():
        stripped = line.strip()
        if stripped.startswith("["):
            skipping = stripped.split("#", 1)[0].strip() in heads
        if not skipping:
            out.append(line)
    while out and (not out[-1].strip() or out[-1].strip() in
                   {f"# {c}".strip() for c in comment.splitlines()}):
        out.pop()
    out.append("")
    out += [f"# {line}" if line else "#" for line in comment.splitlines()]
    for path, table in tables.items():
        out.append(f"[{path}]")
        out += [f"{toml_key(k)} = {toml_value(v)}" for k, v in table.items()]
        out.append("")
    return "\n".join(out).rstrip("\n") + "\n"
