"""The package's one set of input checks: numbers, vectors, whole numbers, kind tables.

One place builds the messages, so that every check refuses bad input the same way: the
message names the key or argument, what was given (as plain numbers), and what is valid.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Collection, Mapping, Sequence

import numpy as np

from .exceptions import InvalidInput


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


def check_table(spec, key: str, valid: Collection[str], error: type[Exception]) -> Mapping:
    """Check that ``spec`` is a table whose keys are all in ``valid``, and return it.

    Args:
        spec: The table.
        key: Its key path, in messages (``"plant.sensor"``).
        valid: The keys it may hold.
        error: Exception class to raise (a VscForceError subclass).

    Raises:
        error: Not a table, or an unknown key (the message lists the valid ones).
    """
    if not isinstance(spec, Mapping):
        raise error(f"{key}: expected a table with keys {list(valid)}, got {spec!r}")
    for name in spec:
        if name not in valid:
            raise error(f"{key}: unknown key {name!r}; valid keys are {list(valid)}")
    return spec


_ARRAY, _F64 = np.ndarray, np.dtype(np.float64)


def plain_vectors(*pairs: tuple[object, tuple[int]]) -> bool:
    """True when each (x, shape) is a finite float64 array of exactly that shape.

    The cheap test in front of a per-sample call (a few attribute compares and one dot
    product per vector): when it fails, the caller runs the full checks (:func:`vector`),
    which name what is wrong. A finite entry whose square overflows fails it too.
    """
    total = 0.0
    for x, shape in pairs:
        if type(x) is not _ARRAY or x.dtype is not _F64 or x.shape != shape:
            return False
        total += x.dot(x)
    return total - total == 0.0  # NaN and inf fail


def shown(value) -> str:
    """A value as a message shows it: plain numbers and lists, never ``np.float64(0.0)``."""
    if isinstance(value, np.ndarray | np.generic):
        value = value.tolist()
    return repr(value)


def _is_number(value) -> bool:
    return (isinstance(value, numbers.Real) and not isinstance(value, bool | np.bool_))


def real(value, name: str, *, positive: bool = False, nonnegative: bool = False,
         error: type[Exception] = InvalidInput) -> float:
    """A finite real number (booleans are refused), optionally > 0 or ≥ 0.

    Args:
        value: What the user gave.
        name: The key or argument, as the message names it.
        positive: Require value > 0.
        nonnegative: Require value ≥ 0.
        error: Exception class to raise (a VscForceError subclass).

    Raises:
        error: Not a number, not finite, or of the wrong sign.
    """
    if not _is_number(value):
        raise error(f"{name} must be a number, got {shown(value)}")
    x = float(value)
    if not math.isfinite(x):
        raise error(f"{name} must be finite, got {x}")
    if positive and x <= 0.0:
        raise error(f"{name} must be > 0, got {x:g}")
    if nonnegative and x < 0.0:
        raise error(f"{name} must be >= 0, got {x:g}")
    return x


def integer(value, name: str, *, minimum: int | None = None, maximum: int | None = None,
            error: type[Exception] = InvalidInput) -> int:
    """A whole number (booleans and floats are refused) within [minimum, maximum]."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Integral):
        raise error(f"{name} must be a whole number, got {shown(value)}")
    n = int(value)
    if minimum is not None and n < minimum:
        raise error(f"{name} must be >= {minimum}, got {n}")
    if maximum is not None and n > maximum:
        raise error(f"{name} must be <= {maximum}, got {n}")
    return n


def vector(value, name: str, dim: int | None = None, *, positive: bool = False,
           nonnegative: bool = False, error: type[Exception] = InvalidInput) -> np.ndarray:
    """A finite 1-D float vector (of length ``dim`` when given); booleans are refused.

    Raises:
        error: Not a flat list of numbers, the wrong length, not finite, or of the wrong sign.
    """
    if (type(value) is np.ndarray and value.dtype == np.float64 and value.ndim == 1
            and (dim is None or value.shape[0] == dim) and not (positive or nonnegative)
            and np.isfinite(value).all()):
        return value.copy()  # the common case, without the element-wise type checks
    flags = (isinstance(value, Sequence | np.ndarray)
             and any(isinstance(x, bool | np.bool_)
                     for x in np.ravel(np.asarray(value, dtype=object))))
    if isinstance(value, str | bytes | Mapping) or flags:
        raise error(f"{name} must be a list of numbers, got {shown(value)}")
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise error(f"{name} must be a list of numbers, got {shown(value)}") from None
    if arr.ndim != 1:
        raise error(f"{name} must be a flat list of numbers, got shape {arr.shape}")
    if dim is not None and arr.shape != (dim,):
        raise error(f"{name} must have length {dim}, got length {arr.size}")
    if not np.all(np.isfinite(arr)):
        raise error(f"{name} must be finite, got {arr.tolist()}")
    if positive and np.any(arr <= 0.0):
        raise error(f"{name} must be > 0 in every entry, got {arr.tolist()}")
    if nonnegative and np.any(arr < 0.0):
        raise error(f"{name} must be >= 0 in every entry, got {arr.tolist()}")
    return arr
