"""Desired trajectories r_pd(t) and f_d(t) with their first two time derivatives.

Every trajectory is vector-valued (dimension ``dim``) and returns (value, first
derivative, second derivative) at time t [s]. Kinds (scenario ``kind`` key):

- ``cosine``: offset + amplitude cos(ω t + phase) (the paper's r_pd and f_d);
- ``constant``: a fixed value;
- ``circle``: two components tracing a circle of a given centre, radius and period,
  optionally spun up from rest over ``ramp`` seconds;
- ``minimum_jerk``: point to point, 10 τ³ - 15 τ⁴ + 6 τ⁵ with τ = (t - start)/duration;
- ``raster``, ``spiral``: coverage paths of two components (:mod:`.paths`);
- ``csv``: a table (time column plus one column per component) interpolated with a cubic
  spline (``scipy.interpolate.CubicSpline``).

A trajectory may be given relative to the start (``origin = "start"``): its value at t = 0
is then subtracted and the starting Ψ(q0) added by the scenario layer. In a scenario, a
number given for a vector key of ``constant``, ``circle`` or ``minimum_jerk`` (``value``,
``center``, ``start``, ``goal``) is repeated on every component.
"""

from __future__ import annotations

import csv
from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from ..exceptions import InvalidInput
from ..kernels import layout
from ..validation import check_kind_table


def _vec(value, name: str, dim: int | None = None) -> np.ndarray:
    try:
        arr = np.array(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise InvalidInput(f"{name} must be a list of numbers, got {value!r}") from None
    if not np.all(np.isfinite(arr)):
        raise InvalidInput(f"{name} must be finite, got {value!r}")
    if dim is not None and arr.size == 1 and dim > 1:
        arr = np.full(dim, arr[0])
    if dim is not None and arr.size != dim:
        raise InvalidInput(f"{name} must have length {dim}, got {arr.size}")
    return arr


def _vec_or_number(value, name: str, dim: int | None) -> np.ndarray:
    """A vector; a bare number is repeated ``dim`` times (a list is taken as given)."""
    if dim is not None and np.ndim(value) == 0:
        return _vec(value, name, dim)
    return _vec(value, name)


class Trajectory(ABC):
    """A vector-valued function of time with two derivatives."""

    dim: int

    @abstractmethod
    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(value, d/dt value, d²/dt² value) at time t [s]."""

    def value(self, t: float) -> np.ndarray:
        """Value only."""
        return self(t)[0]

    def shifted(self, offset: np.ndarray) -> Trajectory:
        """The same trajectory plus a constant offset."""
        return _Shifted(self, np.asarray(offset, dtype=float))

    def kernel_record(self) -> layout.KernelRecord | None:
        """The compiled step's record (``layout.TRAJ_*``), or None: evaluated in Python.

        Its floats are a constant shift (dim) and then the kind's parameters.
        """
        return None

    def _record(self, code: int, params, ints=()) -> layout.KernelRecord:
        floats = np.concatenate([np.zeros(self.dim), np.asarray(params, dtype=float).ravel()])
        return layout.KernelRecord(code, tuple(floats.tolist()), tuple(int(i) for i in ints))


class _Shifted(Trajectory):
    def __init__(self, base: Trajectory, offset: np.ndarray):
        self.base, self.offset, self.dim = base, offset, base.dim

    def __call__(self, t):
        x, dx, ddx = self.base(t)
        return x + self.offset, dx, ddx

    def kernel_record(self):
        """The base's record with this offset added to its shift."""
        base = layout.record_of(self.base)
        if base is None:
            return None
        shift = np.asarray(base.floats[:self.dim]) + self.offset
        return base._replace(floats=(*shift.tolist(), *base.floats[self.dim:]))


class Cosine(Trajectory):
    """offset + amplitude cos(ω t + phase), per component.

    Args:
        offset: Offset (dim).
        amplitude: Amplitude (dim).
        omega: Angular frequency ω [rad/s] (scalar or dim).
        phase: Phase [rad] (scalar or dim).
    """

    def __init__(self, offset, amplitude, omega, phase=0.0):
        self.offset = _vec(offset, "cosine offset")
        self.dim = self.offset.size
        self.amplitude = _vec(amplitude, "cosine amplitude", self.dim)
        self.omega = _vec(omega, "cosine omega", self.dim)
        self.phase = _vec(phase, "cosine phase", self.dim)

    def __call__(self, t):
        """Value and derivatives."""
        arg = self.omega * t + self.phase
        c, s = np.cos(arg), np.sin(arg)
        a, w = self.amplitude, self.omega
        return self.offset + a * c, -a * w * s, -a * w * w * c

    def kernel_record(self):
        """[shift, offset, amplitude, ω, phase]."""
        return self._record(layout.TRAJ_COSINE, [self.offset, self.amplitude, self.omega,
                                                 self.phase])


class Constant(Trajectory):
    """A constant value (a number is repeated on every one of ``dim`` components)."""

    def __init__(self, value, dim: int | None = None):
        self.c = _vec_or_number(value, "constant value", dim)
        self.dim = self.c.size
        self._zero = np.zeros(self.dim)

    def __call__(self, t):
        """Value and (zero) derivatives."""
        return self.c.copy(), self._zero.copy(), self._zero.copy()

    def kernel_record(self):
        """[shift, value]."""
        return self._record(layout.TRAJ_CONSTANT, self.c)


class Circle(Trajectory):
    """A circle in two components: centre + radius [cos θ(t), sin θ(t)].

    θ(t) = θ0 + 2π t/T. With a ``ramp`` T_r > 0 the motion starts from rest: the angular
    speed rises as θ̇ = ω h(t/T_r), h(τ) = 10τ³ - 15τ⁴ + 6τ⁵ (ω = 2π/T), so that
    θ = θ0 + ω T_r (2.5τ⁴ - 3τ⁵ + τ⁶) for t < T_r and θ = θ0 + ω (t - T_r/2) after.
    Components other than ``axes`` stay at ``centre``.

    Args:
        center: Centre (dim) [m]; a number is repeated on every component.
        radius: Radius [m].
        period: Period T [s] (> 0).
        axes: The two components that move (default the first two).
        phase: Start angle θ0 [rad].
        ramp: Spin-up time T_r [s] (≥ 0; 0 starts at full speed).
        dim: Dimension, used to repeat a scalar centre.
    """

    def __init__(self, center, radius, period, axes=(0, 1), phase=0.0, ramp=0.0,
                 dim: int | None = None):
        self.center = _vec_or_number(center, "circle center", dim)
        self.dim = self.center.size
        if self.dim < 2:
            raise InvalidInput("circle needs at least 2 components")
        if not float(period) > 0:
            raise InvalidInput(f"circle period must be positive [s], got {period}")
        if not float(ramp) >= 0:
            raise InvalidInput(f"circle ramp must be >= 0 [s], got {ramp}")
        self.radius, self.period, self.phase = float(radius), float(period), float(phase)
        self.ramp = float(ramp)
        self.axes = tuple(int(a) for a in axes)
        if len(self.axes) != 2 or not all(0 <= a < self.dim for a in self.axes):
            raise InvalidInput(f"circle axes must be two indices below {self.dim}, got {axes}")

    def angle(self, t: float) -> tuple[float, float, float]:
        """(θ, θ̇, θ̈) at time t [rad, rad/s, rad/s²]."""
        w, Tr = 2 * np.pi / self.period, self.ramp
        if t <= 0.0 and Tr > 0.0:
            return self.phase, 0.0, 0.0
        if t >= Tr or Tr == 0.0:
            return self.phase + w * (t - 0.5 * Tr), w, 0.0
        tau = t / Tr
        th = self.phase + w * Tr * (2.5 * tau**4 - 3 * tau**5 + tau**6)
        dth = w * (10 * tau**3 - 15 * tau**4 + 6 * tau**5)
        ddth = w * (30 * tau**2 - 60 * tau**3 + 30 * tau**4) / Tr
        return th, dth, ddth

    def __call__(self, t):
        """Value and derivatives."""
        th, dth, ddth = self.angle(t)
        x, dx, ddx = self.center.copy(), np.zeros(self.dim), np.zeros(self.dim)
        i, j = self.axes
        R = self.radius
        c, s = np.cos(th), np.sin(th)
        x[i] += R * c
        x[j] += R * s
        dx[i], dx[j] = -R * s * dth, R * c * dth
        ddx[i] = -R * c * dth * dth - R * s * ddth
        ddx[j] = -R * s * dth * dth + R * c * ddth
        return x, dx, ddx

    def kernel_record(self):
        """[shift, center, radius, period, phase, ramp]; ints: the two axes."""
        return self._record(layout.TRAJ_CIRCLE, [*self.center, self.radius, self.period,
                                                 self.phase, self.ramp], self.axes)


class MinimumJerk(Trajectory):
    """Minimum-jerk motion from ``start`` to ``goal`` over [t0, t0 + duration].

    x = start + (goal - start)(10 τ³ - 15 τ⁴ + 6 τ⁵), τ = clip((t - t0)/duration, 0, 1).
    """

    def __init__(self, start, goal, duration, t0=0.0, dim: int | None = None):
        if dim is None and np.ndim(start) == 0:
            dim = int(np.size(goal))
        self.start = _vec_or_number(start, "minimum_jerk start", dim)
        self.dim = self.start.size
        self.goal = _vec(goal, "minimum_jerk goal", self.dim)
        if not float(duration) > 0:
            raise InvalidInput(f"minimum_jerk duration must be positive [s], got {duration}")
        self.duration, self.t0 = float(duration), float(t0)

    def __call__(self, t):
        """Value and derivatives."""
        T = self.duration
        tau = (t - self.t0) / T
        d = self.goal - self.start
        if tau <= 0:
            return self.start.copy(), np.zeros(self.dim), np.zeros(self.dim)
        if tau >= 1:
            return self.goal.copy(), np.zeros(self.dim), np.zeros(self.dim)
        s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
        ds = (30 * tau**2 - 60 * tau**3 + 30 * tau**4) / T
        dds = (60 * tau - 180 * tau**2 + 120 * tau**3) / T**2
        return self.start + d * s, d * ds, d * dds

    def kernel_record(self):
        """[shift, start, goal, duration, t0]."""
        return self._record(layout.TRAJ_MINJERK, [*self.start, *self.goal, self.duration,
                                                  self.t0])


class Table(Trajectory):
    """A CSV table interpolated with a cubic spline (held constant outside its range).

    The file has a header row; the first column is time [s] (strictly increasing) and the
    next ``dim`` columns are the components.
    """

    def __init__(self, path, dim: int | None = None, columns: Sequence[str] | None = None):
        from scipy.interpolate import CubicSpline

        path = Path(path)
        if not path.is_file():
            raise InvalidInput(f"trajectory table {str(path)!r} does not exist")
        with path.open(newline="") as fh:
            rows = list(csv.reader(fh))
        if len(rows) < 3:
            raise InvalidInput(f"trajectory table {path.name}: needs a header and at least "
                               "2 rows")
        header = [h.strip() for h in rows[0]]
        try:
            data = np.array([[float(x) for x in row] for row in rows[1:] if row], dtype=float)
        except ValueError as err:
            raise InvalidInput(f"trajectory table {path.name}: non-numeric entry ({err})"
                               ) from None
        if data.ndim != 2 or data.shape[1] != len(header):
            raise InvalidInput(f"trajectory table {path.name}: every row must have "
                               f"{len(header)} columns like the header {header}")
        if columns is not None:
            missing = [c for c in columns if c not in header]
            if missing:
                raise InvalidInput(f"trajectory table {path.name}: no column {missing[0]!r}; "
                                   f"the columns are {header}")
            idx = [header.index(c) for c in columns]
        else:
            idx = list(range(1, len(header)))
        if dim is not None and len(idx) != dim:
            raise InvalidInput(f"trajectory table {path.name}: needs time plus {dim} "
                               f"column(s), got columns {header}")
        t = data[:, 0]
        if np.any(np.diff(t) <= 0):
            raise InvalidInput(f"trajectory table {path.name}: the time column "
                               f"{header[0]!r} must be strictly increasing")
        self.dim = len(idx)
        self.t_range = (float(t[0]), float(t[-1]))
        self._spline = CubicSpline(t, data[:, idx], axis=0)

    def __call__(self, t):
        """Value and derivatives."""
        lo, hi = self.t_range
        if t <= lo or t >= hi:
            x = self._spline(min(max(t, lo), hi))
            return np.asarray(x, float), np.zeros(self.dim), np.zeros(self.dim)
        return (np.asarray(self._spline(t), float), np.asarray(self._spline(t, 1), float),
                np.asarray(self._spline(t, 2), float))

    def kernel_record(self):
        """[shift, breakpoints x_i, coefficients c[k, i, :] of (t - x_i)^(3-k)].

        Ints: the number of breakpoints. None for a spline of another shape.
        """
        c = self._spline.c
        if c.ndim != 3 or c.shape[0] != 4 or c.shape[2] != self.dim or self._spline.axis != 0:
            return None
        return self._record(layout.TRAJ_TABLE, [*self._spline.x, *np.ascontiguousarray(c)
                                                .ravel()], (len(self._spline.x),))


TRAJECTORY_KINDS = {
    "cosine": (Cosine, ("offset", "amplitude", "omega", "phase"),
               ("offset", "amplitude", "omega")),
    "constant": (Constant, ("value",), ("value",)),
    "circle": (Circle, ("center", "radius", "period", "axes", "phase", "ramp"),
               ("center", "radius", "period")),
    "minimum_jerk": (MinimumJerk, ("start", "goal", "duration", "t0"),
                     ("start", "goal", "duration")),
    "csv": (Table, ("path", "columns"), ("path",)),
}


_COMMON_KEYS = ("kind", "origin")
_BROADCAST = ["constant", "circle", "minimum_jerk"]


def trajectory_from_spec(spec: Mapping, dim: int, name: str = "trajectory",
                         base_dir: Path | None = None) -> Trajectory:
    """Build a trajectory from a scenario table.

    Args:
        spec: Table with ``kind`` and the kind's keys (see the module docstring).
        dim: Required dimension.
        name: Name used in error messages (e.g. ``"trajectory.position"``).
        base_dir: Folder that relative CSV paths are resolved against.

    Raises:
        InvalidInput: Unknown kind or key, missing key, wrong length.
    """
    kind = check_kind_table(
        spec, name, TRAJECTORY_KINDS,
        {k: [*entry[1], *(c for c in _COMMON_KEYS if c != "kind")]
         for k, entry in TRAJECTORY_KINDS.items()},
        {k: entry[2] for k, entry in TRAJECTORY_KINDS.items()}, InvalidInput)
    cls, keys, _ = TRAJECTORY_KINDS[kind]
    args = {k: spec[k] for k in keys if k in spec}
    if kind == "csv":
        path = Path(args["path"])
        if base_dir is not None and not path.is_absolute():
            path = base_dir / path
        traj = Table(path, dim=dim, columns=args.get("columns"))
    else:
        if kind in _BROADCAST:
            args["dim"] = dim  # a number given for a vector is repeated on every component
        try:
            traj = cls(**args)
        except InvalidInput as err:
            raise InvalidInput(f"{name}: {err}") from None
    if traj.dim != dim:
        raise InvalidInput(f"{name}: expected length {dim}, got {traj.dim}")
    return traj
