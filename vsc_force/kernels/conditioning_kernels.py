"""The input conditioning and output guard of ``[controller.force_input]``, one copy.

:class:`~vsc_force.control.conditioning.ConditionedController` keeps its state in one
float64 work vector (layout :data:`CW`, filled by :func:`new_work`) and calls

- :func:`condition` on each raw reading (outlier hold, clamp, first-order filter), and
- :func:`guard` on each torque (clip to the actuator limits, then conditional integration
  or the anti-windup clamp of ∫e_f).

Both run as plain Python when numba is missing or switched off, and compiled otherwise
(the simulation's loop calls them once per sample: about 1 µs together instead of the
numpy stage's 10). The formulas are those of docs/theory.md ("Input conditioning").
"""

from __future__ import annotations

import numpy as np

from .jit import LazyKernels

kernel = LazyKernels(globals())

# ---------------------------------------------------------------- the work vector
# Header scalars (floats; counts and flags stored as floats), then segments.
C_M, C_NV, C_HOLD, C_A = 0, 1, 2, 3            # m, nv, hold_samples, filter coefficient
C_RANGE, C_ILIM, C_COND, C_TLIM = 4, 5, 6, 7   # flags: range, ∫ limit, cond. int., τ limits
C_INSIDE, C_Y = 8, 9                           # flags: a last inside reading, filter state
C_CLAMPED, C_HELD, C_SAT, C_SAMPLES = 11, 12, 13, 14  # counts
C_HEADER = 16
# The segments after the header: m floats each, the last (the torque limits) nv; segment
# S starts at C_HEADER + S m (the kernels and offsets() both use this rule).
SEGMENTS = ("lo", "hi", "inside", "run", "y", "fc", "before", "ilim", "tlim")
S_LO, S_HI, S_INSIDE, S_RUN, S_Y, S_FC, S_BEFORE, S_ILIM, S_TLIM = range(len(SEGMENTS))


def offsets(m: int, nv: int) -> dict[str, int]:
    """Offset of each segment of the work vector for m constraints and nv joints."""
    out = {name: C_HEADER + i * m for i, name in enumerate(SEGMENTS)}
    out["end"] = out["tlim"] + nv
    return out


def new_work(m: int, nv: int, hold_samples: int, a: float, rng, integral_limit,
             conditional: bool, torque_limits) -> np.ndarray:
    """A reset work vector (``rng``: (low, high) or None; limits: arrays or None)."""
    o = offsets(m, nv)
    w = np.zeros(o["end"])
    w[C_M], w[C_NV], w[C_HOLD], w[C_A] = m, nv, hold_samples, a
    w[C_RANGE] = rng is not None
    w[C_ILIM] = integral_limit is not None
    w[C_COND] = bool(conditional)
    w[C_TLIM] = torque_limits is not None
    if rng is not None:
        w[o["lo"]:o["lo"] + m], w[o["hi"]:o["hi"] + m] = rng
    if integral_limit is not None:
        w[o["ilim"]:o["ilim"] + m] = integral_limit
    if torque_limits is not None:
        w[o["tlim"]:o["tlim"] + nv] = torque_limits
    return w


def reset_work(w: np.ndarray) -> None:
    """Forget the last reading, the filter state and the counts."""
    w[C_INSIDE] = w[C_Y] = 0.0
    o = offsets(int(w[C_M]), int(w[C_NV]))
    w[o["run"]:o["y"]] = 0.0
    w[C_CLAMPED] = w[C_HELD] = w[C_SAT] = w[C_SAMPLES] = 0.0


# ---------------------------------------------------------------- kernels
@kernel
def condition(f, w):
    """The reading the law sees, into the ``fc`` segment of w (updates the state).

    A component outside [lo, hi] (NaN included) is replaced by its last reading inside
    the range for up to ``hold_samples`` consecutive samples, then clamped; the sample is
    counted as clamped (and held, when a component was held). Then the first-order
    low-pass y ← a y + (1 − a) f when a > 0.

    Returns:
        0, or 1 when f has not m entries (nothing changed).
    """
    m = int(w[C_M])
    if f.size != m:
        return 1
    o = C_HEADER
    lo, hi, inside, run = o + S_LO * m, o + S_HI * m, o + S_INSIDE * m, o + S_RUN * m
    y, fc = o + S_Y * m, o + S_FC * m
    for i in range(m):
        w[fc + i] = f[i]
    if w[C_RANGE] != 0.0:
        any_out, any_held = False, False
        have = w[C_INSIDE] != 0.0
        hold = w[C_HOLD]
        for i in range(m):
            x = f[i]
            if w[lo + i] <= x <= w[hi + i]:
                w[inside + i] = x
                w[run + i] = 0.0
                continue
            any_out = True
            g = x  # NaN stays NaN unless held
            if x < w[lo + i]:
                g = w[lo + i]
            elif x > w[hi + i]:
                g = w[hi + i]
            if hold > 0.0 and have and w[run + i] < hold:
                g = w[inside + i]
                any_held = True
            elif not have:
                w[inside + i] = g
            w[fc + i] = g
            w[run + i] = w[run + i] + 1.0
        w[C_INSIDE] = 1.0
        if any_out:
            w[C_CLAMPED] += 1.0
            if any_held:
                w[C_HELD] += 1.0
    a = w[C_A]
    if a != 0.0:
        if w[C_Y] == 0.0:
            for i in range(m):
                w[y + i] = w[fc + i]
            w[C_Y] = 1.0
        else:
            for i in range(m):
                w[y + i] = a * w[y + i] + (1.0 - a) * w[fc + i]
        for i in range(m):
            w[fc + i] = w[y + i]
    return 0


@kernel
def condition_saving(f, integral, w):
    """:func:`condition`, and ∫e_f (m) copied to the ``before`` segment for :func:`guard`."""
    code = condition(f, w)
    m = int(w[C_M])
    before = C_HEADER + S_BEFORE * m
    for i in range(m):
        w[before + i] = integral[i]
    return code


@kernel
def guard(tau, before, integral, w):
    """Clip τ (nv) in place to ±limits; then restore or clamp ∫e_f (m) in place.

    While the torque saturates and conditional integration is on, ∫e_f goes back to
    ``before`` (its value before the step); otherwise, with a limit, it is clamped to
    ±integral_limit.

    Returns:
        Bit 0: the torque saturated; bit 1: ∫e_f was changed.
    """
    m, nv = int(w[C_M]), int(w[C_NV])
    ilim = C_HEADER + S_ILIM * m
    tlim = C_HEADER + S_TLIM * m
    w[C_SAMPLES] += 1.0
    saturated = False
    if w[C_TLIM] != 0.0:
        for j in range(nv):
            if not abs(tau[j]) <= w[tlim + j]:
                saturated = True
        if saturated:
            for j in range(nv):
                c = w[tlim + j]
                if tau[j] > c:
                    tau[j] = c
                elif tau[j] < -c:
                    tau[j] = -c
            w[C_SAT] += 1.0
    if saturated and w[C_COND] != 0.0:
        for i in range(m):
            integral[i] = before[i]
        return 3
    changed = False
    if w[C_ILIM] != 0.0:
        for i in range(m):
            c = w[ilim + i]
            if integral[i] > c:
                integral[i] = c
                changed = True
            elif integral[i] < -c:
                integral[i] = -c
                changed = True
    return (1 if saturated else 0) | (2 if changed else 0)


_SIGNATURES = {
    "condition": "int64(float64[::1], float64[::1])",
    "condition_saving": "int64(float64[::1], float64[::1], float64[::1])",
    "guard": "int64(float64[::1], float64[::1], float64[::1], float64[::1])",
}


def ensure_compiled() -> None:
    """Compile (or load from the cache) the kernels for their one signature, once."""
    kernel.compile(_SIGNATURES)
