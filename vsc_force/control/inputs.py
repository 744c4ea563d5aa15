"""The controller step's inputs, checked once in front of both implementations.

:class:`StepInputs` refuses a bad (t, q, v, f) before anything changes, so that the
numpy and the compiled step raise the same :class:`~vsc_force.exceptions.InvalidInput`
and a refused call leaves ∫e_f and the sample clock as they were. The two ``raise_*``
helpers explain a torque that came out non-finite.
"""

from __future__ import annotations

import numpy as np

from ..exceptions import InvalidInput, SingularJacobian
from ..kernels.layout import INPUT_MAX
from ..validation import real, vector

MAX_MAGNITUDE = INPUT_MAX
"""Largest |entry| of q, v or f accepted [rad, m, rad/s, m/s, N] (``kernels.layout``)."""

_MAX_SQUARED = MAX_MAGNITUDE ** 2
_ARRAY = np.ndarray
_F64 = np.dtype(np.float64)


class StepInputs:
    """The checks of one controller's step: lengths nq, nv, m.

    Args:
        nq: Configuration length.
        nv: Velocity length.
        m: Number of force readings.
    """

    def __init__(self, nq: int, nv: int, m: int):
        self.nq, self.nv, self.m = nq, nv, m
        self._shapes = ((nq,), (nv,), (m,))
        self._names = (f"q (nq = {nq})", f"v (nv = {nv})", f"the force reading f (m = {m})")

    def __call__(self, t, q, v, f, last_t: float | None):
        """(t, q, v, f) as a float and float64 vectors, or InvalidInput naming the culprit.

        Args:
            t: Sample time [s]: a finite number, not before ``last_t``.
            q: Configuration (nq).
            v: Velocity (nv).
            f: Force reading (m) [N]; a scalar is taken for m = 1.
            last_t: The previous sample's time, or None.

        Raises:
            InvalidInput: A wrong type, shape or length; a non-finite entry; an entry
                above :data:`MAX_MAGNITUDE`; t before the last sample.
        """
        if (self.plain(t, q, v, f, last_t)
                and q.dot(q) + v.dot(v) + f.dot(f) <= _MAX_SQUARED):
            return t, q, v, f  # the common case: NaN, inf and overflow fail the last test
        return self._checked(t, q, v, f, last_t)

    def plain(self, t, q, v, f, last_t: float | None) -> bool:
        """True when (t, q, v, f) are a float and float64 vectors of the right lengths.

        The compiled step's fast path: it checks the entries itself (finite, at most
        :data:`MAX_MAGNITUDE`) before changing anything, and calls :meth:`refuse` if not.
        """
        sq, sv, sf = self._shapes
        return (type(t) is float and type(q) is _ARRAY and type(v) is _ARRAY
                and type(f) is _ARRAY and q.dtype is _F64 and v.dtype is _F64
                and f.dtype is _F64 and q.shape == sq and v.shape == sv and f.shape == sf
                and t - t == 0.0 and (last_t is None or t >= last_t))

    def converted(self, t, q, v, f) -> tuple:
        """(t, q, v, f) checked one by one (naming what is wrong) and converted."""
        return self._checked(t, q, v, f, None)

    def refuse(self, t, q, v, f) -> None:
        """Raise the InvalidInput that names the bad entry of (t, q, v, f)."""
        self._checked(t, q, v, f, None)
        raise InvalidInput("the controller step refused its inputs: an entry of q, v or f "
                           f"is not finite or above {MAX_MAGNITUDE:g}")

    def _checked(self, t, q, v, f, last_t):
        """The same checks one by one, naming what is wrong."""
        t = real(t, "t [s]")
        if last_t is not None and t < last_t:
            raise InvalidInput(f"t = {t!r} s is before the last sample t = {last_t!r} s: "
                               "samples must not go back in time (reset() starts over)")
        if self.m == 1 and np.ndim(f) == 0 and not isinstance(f, str | bytes):
            f = [f]
        out = [t]
        for which, x in enumerate((q, v, f)):
            x = vector(x, self._names[which], self._shapes[which][0])
            if np.any(np.abs(x) > MAX_MAGNITUDE):
                raise InvalidInput(f"{self._names[which]} has an entry of magnitude "
                                   f"{float(np.max(np.abs(x))):.3g} > {MAX_MAGNITUDE:g}, "
                                   f"got {x.tolist()}: a sensor fault or a diverged "
                                   "simulation")
            out.append(x)
        return tuple(out)


def raise_bad_state(nq: int, nv: int, q, v, err: Exception | None = None) -> None:
    """Raise InvalidInput naming the wrong length of q or v (or re-raise ``err``)."""
    if np.shape(q) != (nq,):
        raise InvalidInput(f"q must have length nq = {nq}, got shape {np.shape(q)}")
    if np.shape(v) != (nv,):
        raise InvalidInput(f"v must have length nv = {nv}, got shape {np.shape(v)}")
    if err is not None:
        raise InvalidInput(f"the controller refused the state: {err}") from err


def raise_not_finite(nq: int, nv: int, q, v, f) -> None:
    """Raise for a non-finite torque: name a non-finite input, else a singular Ĵ_q."""
    raise_bad_state(nq, nv, q, v)
    for name, x in (("q", q), ("v", v), ("the force reading f", f)):
        arr = np.asarray(x, dtype=float)
        if not np.all(np.isfinite(arr)):
            raise InvalidInput(f"{name} must be finite, got {arr.tolist()}")
    raise SingularJacobian(
        f"the controller's torque is not finite at q = {np.round(np.asarray(q), 6).tolist()}: "
        "the estimated J^_q is singular there (check the estimated surfaces and Psi, Eq. 8)",
        float("inf"))
