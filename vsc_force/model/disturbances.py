"""Joint-space disturbances f̄(t) of Eq. (1).

Eq. (1) carries an external disturbance f̄(t) ∈ Rⁿ on the left-hand side:
M q̈ + C q̇ + g + Jᵀ F + f̄(t) = τ. A disturbance object is called at a time t [s] and
returns f̄(t) (nv) [N or N m]; :meth:`Disturbance.peak` gives an entry-wise bound
|f̄_j(t)| ≤ peak_j over all t, the δ the robust bounds need (Eq. 14), or None when no
bound is known.

Kinds:

- :class:`NoDisturbance`: f̄ = 0;
- :class:`ConstantDisturbance`: f̄ = c;
- :class:`SineDisturbance`: f̄_j = a_j sin(2π ν_j t + φ_j), ν [Hz], φ [rad]. The paper's
  f̄ = [10, 10]ᵀ sin(π t) is ``SineDisturbance([10, 10], frequency=0.5)``;
- :class:`CallableDisturbance`: any function of t, with an optional user-given peak.

:func:`disturbance_from_spec` builds one from a scenario table such as
``{ kind = "sine", amplitude = [10.0, 10.0], frequency = 0.5 }``.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping, Sequence

import numpy as np

from ..exceptions import InvalidInput, ScenarioError
from ..kernels import layout
from ..validation import check_kind_table


def _joint_vector(value, name: str, nv: int, kind: str) -> np.ndarray:
    """A finite vector of length nv; a scalar is repeated on every joint."""
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise InvalidInput(f"{kind} disturbance: {name} must be numbers, got {value!r}") from None
    if arr.ndim == 0:
        arr = np.full(nv, float(arr))
    if arr.shape != (nv,):
        raise InvalidInput(f"{kind} disturbance: {name} must have nv = {nv} entries (one per "
                           f"joint velocity), got {arr.size}: {value!r}")
    if not np.all(np.isfinite(arr)):
        raise InvalidInput(f"{kind} disturbance: {name} must be finite, got {arr.tolist()}")
    return arr


def _check_nv(nv, kind: str) -> int:
    if isinstance(nv, bool) or not isinstance(nv, (int, np.integer)) or nv < 1:
        raise InvalidInput(f"{kind} disturbance: nv must be a positive integer, got {nv!r}")
    return int(nv)


class Disturbance(ABC):
    """A joint-space disturbance f̄(t) (nv) [N or N m] of Eq. (1).

    Attributes:
        nv: Number of joint velocities (the length of f̄).
        kind: Name of the disturbance kind in scenario tables.
    """

    kind: str = "disturbance"
    nv: int

    @abstractmethod
    def __call__(self, t: float) -> np.ndarray:
        """f̄(t) (nv) at time t [s]; a fresh array."""

    @abstractmethod
    def peak(self) -> np.ndarray | None:
        """Entry-wise bound on |f̄_j(t)| over all t (nv), or None when unknown."""

    @property
    def is_zero(self) -> bool:
        """Whether f̄ is identically zero (lets the plant skip it)."""
        return False

    def spec(self) -> dict:
        """The disturbance as a scenario table (``kind`` plus parameters).

        Raises:
            ScenarioError: The disturbance has no scenario-table form.
        """
        raise ScenarioError(f"a {self.kind} disturbance has no scenario-table form")

    def kernel_record(self) -> layout.KernelRecord | None:
        """The compiled plant's record (``layout.DIST_*``), or None (evaluated in Python)."""
        return None


class NoDisturbance(Disturbance):
    """f̄(t) = 0.

    Args:
        nv: Number of joint velocities.
    """

    kind = "none"

    def __init__(self, nv: int):
        self.nv = _check_nv(nv, "none")

    def kernel_record(self) -> layout.KernelRecord:
        """No parameters."""
        return layout.KernelRecord(layout.DIST_NONE)

    def __call__(self, t: float) -> np.ndarray:
        """Zeros (nv)."""
        return np.zeros(self.nv)

    def peak(self) -> np.ndarray:
        """Zeros (nv)."""
        return np.zeros(self.nv)

    @property
    def is_zero(self) -> bool:
        """Always True."""
        return True

    def spec(self) -> dict:
        """``{kind = "none"}``."""
        return {"kind": "none"}

    def __repr__(self) -> str:
        return f"NoDisturbance(nv={self.nv})"


class ConstantDisturbance(Disturbance):
    """f̄(t) = c, a constant joint-space load.

    Args:
        value: c (nv) [N or N m].
        nv: Number of joint velocities; default the length of ``value`` (needed to
            repeat a scalar).
    """

    kind = "constant"

    def __init__(self, value: Sequence[float] | float, nv: int | None = None):
        if nv is None:
            nv = int(np.size(value))
        self.nv = _check_nv(nv, "constant")
        self.value = _joint_vector(value, "value", self.nv, "constant")
        self.value.flags.writeable = False

    def __call__(self, t: float) -> np.ndarray:
        """The constant c (nv)."""
        return self.value.copy()

    def peak(self) -> np.ndarray:
        """|c| (nv)."""
        return np.abs(self.value)

    @property
    def is_zero(self) -> bool:
        """Whether c = 0."""
        return not np.any(self.value)

    def kernel_record(self) -> layout.KernelRecord:
        """Floats [c]."""
        return layout.KernelRecord(layout.DIST_CONSTANT, tuple(self.value.tolist()))

    def spec(self) -> dict:
        """``{kind = "constant", value = [...]}``."""
        return {"kind": "constant", "value": self.value.tolist()}

    def __repr__(self) -> str:
        return f"ConstantDisturbance({self.value.tolist()})"


class SineDisturbance(Disturbance):
    """f̄_j(t) = a_j sin(2π ν_j t + φ_j).

    The paper's disturbance [10, 10]ᵀ sin(π t) is ``SineDisturbance([10, 10], 0.5)``.

    Args:
        amplitude: a (nv) [N or N m]; a scalar needs ``nv``.
        frequency: ν [Hz], one for all joints or one per joint; ≥ 0.
        phase: φ [rad], one for all joints or one per joint.
        nv: Number of joint velocities; default the length of ``amplitude``.
    """

    kind = "sine"

    def __init__(self, amplitude: Sequence[float] | float,
                 frequency: Sequence[float] | float, phase: Sequence[float] | float = 0.0,
                 nv: int | None = None):
        if nv is None:
            nv = int(np.size(amplitude))
        self.nv = _check_nv(nv, "sine")
        self.amplitude = _joint_vector(amplitude, "amplitude", self.nv, "sine")
        self.frequency = _joint_vector(frequency, "frequency [Hz]", self.nv, "sine")
        self.phase = _joint_vector(phase, "phase [rad]", self.nv, "sine")
        if np.any(self.frequency < 0):
            raise InvalidInput(f"sine disturbance: frequency [Hz] must be >= 0, got "
                               f"{self.frequency.tolist()}")
        self._omega = 2.0 * math.pi * self.frequency
        for arr in (self.amplitude, self.frequency, self.phase, self._omega):
            arr.flags.writeable = False
        # One shared frequency and phase (the common case): a scalar sin per call.
        self._scalar = (bool(np.all(self._omega == self._omega[0]))
                        and bool(np.all(self.phase == self.phase[0])))

    def __call__(self, t: float) -> np.ndarray:
        """The value a ∘ sin(2π ν t + φ) (nv)."""
        if self._scalar:
            return self.amplitude * math.sin(self._omega[0] * t + self.phase[0])
        return self.amplitude * np.sin(self._omega * t + self.phase)

    def peak(self) -> np.ndarray:
        """|a| (nv)."""
        return np.abs(self.amplitude)

    @property
    def is_zero(self) -> bool:
        """Whether a = 0."""
        return not np.any(self.amplitude)

    def kernel_record(self) -> layout.KernelRecord:
        """Floats [a, ω, φ] (3 x nv); DIST_SINE1 when ω and φ are shared (one sine)."""
        code = layout.DIST_SINE1 if self._scalar else layout.DIST_SINE
        return layout.KernelRecord(code, tuple(np.concatenate([self.amplitude, self._omega,
                                                               self.phase]).tolist()))

    def spec(self) -> dict:
        """``{kind = "sine", amplitude = [...], frequency = ..., phase = ...}``."""
        out = {"kind": "sine", "amplitude": self.amplitude.tolist()}
        out["frequency"] = (float(self.frequency[0]) if np.all(self.frequency
                                                               == self.frequency[0])
                            else self.frequency.tolist())
        if np.any(self.phase):
            out["phase"] = (float(self.phase[0]) if np.all(self.phase == self.phase[0])
                            else self.phase.tolist())
        return out

    def __repr__(self) -> str:
        return (f"SineDisturbance(amplitude={self.amplitude.tolist()}, "
                f"frequency={self.frequency.tolist()}, phase={self.phase.tolist()})")


class CallableDisturbance(Disturbance):
    """f̄(t) = func(t), any user function of time.

    Args:
        func: t [s] -> f̄ (nv); checked for shape and finiteness at every call.
        nv: Number of joint velocities.
        peak: Entry-wise bound on |f̄_j(t)| (nv), if known; a scalar is repeated.
    """

    kind = "callable"

    def __init__(self, func: Callable[[float], Sequence[float]], nv: int,
                 peak: Sequence[float] | float | None = None):
        if not callable(func):
            raise InvalidInput(f"callable disturbance: func must be callable, got {func!r}")
        self.nv = _check_nv(nv, "callable")
        self.func = func
        self._peak = None
        if peak is not None:
            self._peak = _joint_vector(peak, "peak", self.nv, "callable")
            if np.any(self._peak < 0):
                raise InvalidInput(f"callable disturbance: peak must be >= 0, got "
                                   f"{self._peak.tolist()}")
            self._peak.flags.writeable = False

    def __call__(self, t: float) -> np.ndarray:
        """func(t) as a float array (nv).

        Raises:
            InvalidInput: func returned the wrong shape or a non-finite value.
        """
        out = np.array(self.func(t), dtype=float)
        if out.shape != (self.nv,):
            raise InvalidInput(f"callable disturbance: func({t!r}) must return nv = "
                               f"{self.nv} numbers, got shape {out.shape}")
        if not np.all(np.isfinite(out)):
            raise InvalidInput(f"callable disturbance: func({t!r}) returned a non-finite "
                               f"value {out.tolist()}")
        return out

    def peak(self) -> np.ndarray | None:
        """The user-given bound (nv), or None."""
        return None if self._peak is None else self._peak.copy()

    def __repr__(self) -> str:
        return f"CallableDisturbance({self.func!r}, nv={self.nv})"


DISTURBANCE_KINDS: dict[str, tuple[str, ...]] = {
    "none": (),
    "constant": ("value",),
    "sine": ("amplitude", "frequency", "phase"),
}
_REQUIRED = {"none": (), "constant": ("value",), "sine": ("amplitude", "frequency")}


def disturbance_from_spec(spec: Mapping | None, nv: int) -> Disturbance:
    """Build a disturbance from a scenario table.

    Examples: ``{kind = "none"}``, ``{kind = "constant", value = [1.0, 0.0]}``,
    ``{kind = "sine", amplitude = [10.0, 10.0], frequency = 0.5}`` (the paper's
    [10, 10]ᵀ sin(π t)), optionally with ``phase`` [rad]. ``None`` means no disturbance.

    Args:
        spec: The table.
        nv: The robot's number of joint velocities.

    Returns:
        The disturbance.

    Raises:
        ScenarioError: Not a table, unknown kind (the message lists the kinds), unknown
            or missing key (lists the valid keys), or a wrong length (states nv).
    """
    if spec is None:
        return NoDisturbance(nv)
    kind = check_kind_table(spec, "disturbance", DISTURBANCE_KINDS, DISTURBANCE_KINDS,
                            _REQUIRED, ScenarioError)
    try:
        if kind == "none":
            return NoDisturbance(nv)
        if kind == "constant":
            return ConstantDisturbance(spec["value"], nv=nv)
        return SineDisturbance(spec["amplitude"], spec["frequency"], spec.get("phase", 0.0),
                               nv=nv)
    except InvalidInput as err:
        raise ScenarioError(str(err)) from None
