"""Checking a scenario table that has a ``kind`` (surfaces, coordinates, trajectories, ...).

One place builds the messages, so that every such table refuses bad input the same way:
the message names the table, the offending kind or key, and lists the valid ones.
"""

from __future__ import annotations

from collections.abc import Collection, Mapping, Sequence


def check_kind_table(spec, what: str, kinds: Collection[str],
                     keys: Mapping[str, Sequence[str]],
                     required: Mapping[str, Sequence[str]],
                     error: type[Exception]) -> str:
    """Check a ``{kind = ..., ...}`` table and return its kind.

    Args:
        spec: The table.
        what: What the table describes, in messages (``"surface"``, ``"trajectory.force"``).
        kinds: The valid kinds.
        keys: For each kind, the keys it accepts besides ``kind``.
        required: For each kind, the keys it needs.
        error: Exception class to raise (a VscForceError subclass).

    Raises:
        error: Not a table, an unknown kind, an unknown key or a missing key.
    """
    if not isinstance(spec, Mapping):
        raise error(f"a {what} must be a table with a 'kind', got {spec!r}")
    kind = spec.get("kind")
    if not isinstance(kind, str) or kind not in kinds:
        raise error(f"unknown {what} kind {kind!r}; valid kinds are {sorted(kinds)}")
    valid = list(keys[kind])
    for key in spec:
        if key != "kind" and key not in valid:
            raise error(f"{kind} {what}: unknown key {key!r}; valid keys are {valid}")
    for key in required[kind]:
        if key not in spec:
            raise error(f"{kind} {what}: missing key {key!r}; required keys are "
                        f"{list(required[kind])}")
    return kind
