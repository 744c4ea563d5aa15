"""The kernels' data contract: kind codes, record strides and named array segments.

Numba-free, so that the model's kinds can build their kernel records without importing
numba. :class:`KernelRecord` is what a kind's ``kernel_record()`` returns; :class:`Layout`
gives every segment of a kernel's flat arrays a name and computes all offsets, so that no
kernel keeps an offset table by hand. A change here changes the compiled kernels' cache
key (:func:`vsc_force.kernels.jit.kernel_sources_hash`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import NamedTuple

import numpy as np

# ---------------------------------------------------------------- surfaces (one encoding)
SURF_PLANE, SURF_SPHERE, SURF_CYLINDER, SURF_ELLIPSOID = 0, 1, 2, 3
SURF_HEIGHTFIELD, SURF_IMPLICIT = 4, 5
SURF_STRIDE = 16
"""Floats of one surface record (zero-padded): plane [n, p0, nᵀp0, ‖n‖]; sphere [c, R,
sign]; cylinder [p0, a, R, sign]; ellipsoid [c, K (3 x 3, row-major), sign ℓ/2];
heightfield [o, e_u, e_v, a, 1/Δu, 1/Δv, σ, data offset]; implicit [data offset at
SURF_DATA]. A kind whose parameters do not fit (a grid, a program) puts them in its
record's ``data``: :func:`surface_block` stores them after the m records and writes, at
``SURF_DATA`` of the record, their offset from the record's first float."""
SURF_DATA = SURF_STRIDE - 1
"""The record's slot holding the offset of its data (kinds with ``data``)."""

(OP_CONST, OP_ADD, OP_MUL, OP_POW, OP_NEG, OP_SIN, OP_COS, OP_TAN, OP_EXP, OP_LOG, OP_SQRT,
 OP_TANH, OP_ATAN, OP_SINH, OP_COSH) = range(15)
"""The operations of an implicit surface's program (``primitives.implicit_terms``)."""

SURFACE_OK, SURFACE_AT_CENTRE, SURFACE_ON_AXIS = 0, 1, 2
INPUT_MAX = 1e12
"""Largest |entry| of a controller step's q, v or f [rad, m, rad/s, m/s, N]: far beyond any
robot or sensor, small enough that ∫e_f dt and the torque stay finite."""
SURFACE_FAILURES = {
    SURFACE_AT_CENTRE: "sphere: φ is not differentiable at the centre",
    SURFACE_ON_AXIS: "cylinder: φ is not differentiable on the axis",
}
"""The messages of the numpy surfaces' exceptions for the primitives' failure codes."""

# ---------------------------------------------------------------- Ψ components
PSI_JOINT, PSI_POSITION, PSI_RPY = 0, 1, 2
PSI_ISTRIDE = 4   # code, then joint: idx_q, idx_v, nq; rpy: angle, slot
PSI_FSTRIDE = 10  # joint: k; position: k d, o; rpy: k, R0ᵀ (row-major)

# ---------------------------------------------------------------- trajectories
(TRAJ_EXTERNAL, TRAJ_COSINE, TRAJ_CONSTANT, TRAJ_CIRCLE, TRAJ_MINJERK, TRAJ_TABLE,
 TRAJ_PPOLY) = range(7)
TRAJ_ISTRIDE = 4  # kind, dim, i0, i1 (circle axes; table breakpoints; ppoly breaks, order)

# ---------------------------------------------------------------- disturbances
DIST_NONE, DIST_CONSTANT, DIST_SINE1, DIST_SINE, DIST_PYTHON = range(5)


class KernelRecord(NamedTuple):
    """One kind's packed form: its code, float parameters and integer parameters.

    Attributes:
        code: The kind's code (``SURF_*``, ``PSI_*``, ``TRAJ_*``, ``DIST_*``).
        floats: Float parameters, in the order the kernel reads them.
        ints: Integer parameters (joint indices, axes, sizes).
        frame: A frame the kernel must read (RPY components), else -1.
        data: Further floats of any length (a surface's grid or program), placed after
            the records by :func:`surface_block`.
    """

    code: int
    floats: tuple[float, ...] = ()
    ints: tuple[int, ...] = ()
    frame: int = -1
    data: tuple[float, ...] | np.ndarray = ()


def record_of(kind) -> KernelRecord | None:
    """``kind.kernel_record()`` when ``type(kind)`` itself defines it, else None.

    A subclass may redefine the math (φ, a trajectory's value) without redefining the
    record, so a record is trusted only from the class that defines it.
    """
    cls = type(kind)
    if "kernel_record" not in cls.__dict__:
        return None
    return kind.kernel_record()


def padded(values: Sequence[float], stride: int) -> tuple[float, ...]:
    """The values followed by zeros up to ``stride`` entries."""
    values = tuple(float(x) for x in np.asarray(values, dtype=float).reshape(-1))
    if len(values) > stride:
        raise ValueError(f"a record of {len(values)} floats does not fit a stride of {stride}")
    return values + (0.0,) * (stride - len(values))


def surface_block(records: Sequence[KernelRecord]) -> np.ndarray:
    """The m surface records (``SURF_STRIDE`` floats each) followed by their data.

    A record with ``data`` gets, at ``SURF_DATA``, the offset of its data from the
    record's first float, so that a kernel given the block from that record on (``s =
    block[SURF_STRIDE i:]``) reads it at ``s[int(s[SURF_DATA]):]``.
    """
    m = len(records)
    sizes = [len(r.data) for r in records]
    block = np.zeros(SURF_STRIDE * m + sum(sizes))
    at = SURF_STRIDE * m
    for i, r in enumerate(records):
        o = SURF_STRIDE * i
        block[o:o + SURF_STRIDE] = padded(r.floats, SURF_STRIDE)
        if sizes[i]:
            if len(r.floats) > SURF_DATA:
                raise ValueError("a record with data leaves its last float free")
            block[o + SURF_DATA] = at - o
            block[at:at + sizes[i]] = np.asarray(r.data, dtype=float)
            at += sizes[i]
    return block


class Layout:
    """Named segments of one integer array and of float or row arrays, offsets computed.

    The integer array starts with a header of named slots: scalars (:meth:`scalar`) and,
    for each segment sized at build time (:meth:`segment`), the slot that holds its
    offset. Fixed segments (:meth:`fixed`) sit at the start of their array at offsets
    known when the module is imported, so kernels read them as constants.

    Args:
        arrays: Names of the arrays besides ``"i"`` (the integer array itself).
    """

    def __init__(self, arrays: Sequence[str] = ("f",)):
        self._header: list[str] = []
        self._fixed: dict[str, list[tuple[str, int]]] = {a: [] for a in arrays}
        self._segments: list[tuple[str, str]] = []  # (array, name), in declaration order
        self._slots: dict[str, int] = {}

    def _slot(self, name: str) -> int:
        if name in self._slots:
            raise ValueError(f"layout name {name!r} is used twice")
        self._slots[name] = len(self._header)
        self._header.append(name)
        return self._slots[name]

    def scalar(self, name: str) -> int:
        """A header slot for one integer; returns its index in the integer array."""
        return self._slot(name)

    def fixed(self, array: str, name: str, size: int = 1) -> int:
        """A segment of constant size at the start of ``array``; returns its offset."""
        if self._segments and any(a == array for a, _ in self._segments):
            raise ValueError("fixed segments come before the sized ones")
        offset = sum(n for _, n in self._fixed[array])
        self._fixed[array].append((name, size))
        return offset

    def segment(self, array: str, name: str) -> int:
        """A segment sized at build time; returns the header slot holding its offset."""
        if array != "i" and array not in self._fixed:
            raise ValueError(f"unknown layout array {array!r}")
        self._segments.append((array, name))
        return self._slot(name)

    def build(self, sizes: Mapping[str, int], ints: Mapping[str, Sequence[int]] = ()
              ) -> tuple[np.ndarray, dict[str, int]]:
        """The integer array (header filled) and the length of every other array.

        Args:
            sizes: Length of each non-integer segment (rows for a row array).
            ints: Values of each integer segment (its length is theirs).

        Returns:
            (the int64 array, {array name: its total length}).
        """
        ints = dict(ints)
        names = {name for _, name in self._segments}
        unknown = (set(sizes) | set(ints)) - names
        if unknown:
            raise ValueError(f"not segments of this layout: {sorted(unknown)}")
        values: list[int] = [0] * len(self._header)
        totals = {a: sum(n for _, n in fixed) for a, fixed in self._fixed.items()}
        for array, name in self._segments:
            if array == "i":
                seg = [int(x) for x in ints.get(name, ())]
                values[self._slots[name]] = len(values)
                values.extend(seg)
            else:
                values[self._slots[name]] = totals[array]
                totals[array] += int(sizes.get(name, 0))
        return np.array(values, dtype=np.int64), totals

    def slot(self, name: str) -> int:
        """The header slot of a scalar or segment, by name."""
        return self._slots[name]

    @property
    def header_size(self) -> int:
        """Slots of the integer header."""
        return len(self._header)
