"""A force sensor between the plant and the controller (``[plant.sensor]``, all off by default).

The chain, in order: the true world force F(t) → the sensor's own first-order low-pass
(bandwidth f_c, applied to the continuous force inside the plant's substeps) → sampling and
selection f = T F → a delay of ``delay_samples`` samples → bias, Gaussian noise and random
one-sample spikes → quantization to ``resolution`` → saturation at ±``range``.
The low-pass is the exact discretization of ẏ = ω_c (u - y), ω_c = 2π f_c, for an input u
linear between the substep ends where the true force is evaluated (see docs/sensing.md).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from ..exceptions import ScenarioError
from ..validation import check_table, integer, real

SENSOR_KEYS = ("noise_std", "bias", "delay_samples", "bandwidth_hz", "resolution", "range",
               "spikes")
SPIKE_KEYS = ("rate_hz", "magnitude")


@dataclass(frozen=True)
class SensorSpec:
    """The sensor's parameters (0 means off for every entry).

    Attributes:
        noise_std: Standard deviation of the additive Gaussian noise [N].
        bias: Constant offset added to every component [N].
        delay_samples: Samples of transport delay.
        bandwidth_hz: Cut-off of the sensor's first-order low-pass [Hz] (0: none).
        resolution: Quantization step [N] (0: none).
        range: The reading saturates at ±range [N] (0: no saturation).
        spike_rate_hz: Mean rate of one-sample spikes per component [1/s].
        spike_magnitude: Size of a spike, of random sign [N].
    """

    noise_std: float = 0.0
    bias: float = 0.0
    delay_samples: int = 0
    bandwidth_hz: float = 0.0
    resolution: float = 0.0
    range: float = 0.0
    spike_rate_hz: float = 0.0
    spike_magnitude: float = 0.0

    @property
    def ideal(self) -> bool:
        """True when the sensor changes nothing (the default)."""
        return self == SensorSpec()


def sensor_from_spec(spec: Mapping | None, key: str = "plant.sensor") -> SensorSpec:
    """Check a ``[plant.sensor]`` table.

    Raises:
        ScenarioError: An unknown key or a value out of range (names ``key.name``).
    """
    if spec is None:
        return SensorSpec()
    check_table(spec, key, SENSOR_KEYS, ScenarioError)

    def nonneg(name):
        return real(spec.get(name, 0.0), f"{key}.{name}", nonnegative=True, error=ScenarioError)

    spikes = spec.get("spikes", {})
    if not isinstance(spikes, Mapping) or any(k not in SPIKE_KEYS for k in spikes):
        raise ScenarioError(f"{key}.spikes: expected a table with keys {list(SPIKE_KEYS)}, "
                            f"got {spikes!r}")
    rate = real(spikes.get("rate_hz", 0.0), f"{key}.spikes.rate_hz", nonnegative=True,
                error=ScenarioError)
    magnitude = real(spikes.get("magnitude", 0.0), f"{key}.spikes.magnitude",
                     nonnegative=True, error=ScenarioError)
    return SensorSpec(noise_std=nonneg("noise_std"),
                      bias=real(spec.get("bias", 0.0), f"{key}.bias", error=ScenarioError),
                      delay_samples=integer(spec.get("delay_samples", 0),
                                            f"{key}.delay_samples", minimum=0,
                                            maximum=10_000, error=ScenarioError),
                      bandwidth_hz=nonneg("bandwidth_hz"), resolution=nonneg("resolution"),
                      range=nonneg("range"), spike_rate_hz=rate, spike_magnitude=magnitude)


def lowpass_step(y: np.ndarray, u0: np.ndarray, u1: np.ndarray, h: float,
                 omega: float) -> np.ndarray:
    """One exact step of ẏ = ω (u - y) over h for u linear from u0 to u1.

    y(h) = a y + (1 - a) u0 + (u1 - u0) (1 - (1 - a)/(ω h)),  a = exp(-ω h).

    Args:
        y: Filter state at the start.
        u0: Input at the start.
        u1: Input at the end.
        h: Step [s] (> 0).
        omega: Cut-off [rad/s] (> 0).
    """
    wh = omega * h
    a = math.exp(-wh)
    ramp = 1.0 - (-math.expm1(-wh)) / wh
    return a * y + (1.0 - a) * u0 + (u1 - u0) * ramp


class ForceSensor:
    """The stateful sensor of one run.

    Args:
        spec: The parameters.
        m: Components of the reading.
        sample_time: T_s [s].
        seed: Seed of the noise and spike generators (the scenario's ``seed``).
    """

    def __init__(self, spec: SensorSpec, m: int, sample_time: float, seed: int = 0):
        self.spec, self.m, self.sample_time, self.seed = spec, int(m), float(sample_time), seed
        self.omega = 2.0 * math.pi * spec.bandwidth_hz
        self.reset()

    @property
    def filters(self) -> bool:
        """Whether the force must be sampled inside the substeps (a bandwidth is set)."""
        return self.omega > 0.0

    def reset(self) -> None:
        """Clear the filter, the delay line, the generators and the spike count."""
        self._noise = np.random.default_rng([int(self.seed), 11])
        self._spikes = np.random.default_rng([int(self.seed), 12])
        self._y: np.ndarray | None = None
        self._u: np.ndarray | None = None
        self._line: list[np.ndarray] = []
        self.spike_count = 0

    # ------------------------------------------------------------ continuous part
    def start_interval(self, F: np.ndarray) -> None:
        """The true world force at the start of a sample interval (under the new torque)."""
        F = np.asarray(F, dtype=float)
        if self._y is None:
            self._y = F.copy()
        self._u = F.copy()

    def substep(self, F_end: np.ndarray, h: float) -> None:
        """Advance the low-pass over one substep of length h to the true force F_end."""
        F_end = np.asarray(F_end, dtype=float)
        self._y = lowpass_step(self._y, self._u, F_end, h, self.omega)
        self._u = F_end.copy()

    def hold(self, F: np.ndarray, h: float) -> None:
        """Advance the low-pass over h with the true force held at F (an engine step's)."""
        F = np.asarray(F, dtype=float)
        if self._y is None:
            self._y = F.copy()
        self._y = lowpass_step(self._y, F, F, h, self.omega)
        self._u = F.copy()

    def filtered(self, F_true: np.ndarray) -> np.ndarray:
        """The world force the sensor sees at the sample: filtered, or the true one."""
        if not self.filters or self._y is None:
            return np.asarray(F_true, dtype=float)
        return self._y.copy()

    # ------------------------------------------------------------ sampled part
    def read(self, f: np.ndarray, first: np.ndarray | None = None) -> np.ndarray:
        """The reading at this sample from the (filtered, selected) force f (m) [N].

        Args:
            f: The selected force the sensor sees now.
            first: What the delay line holds before the first sample (default f).
        """
        s = self.spec
        f = np.asarray(f, dtype=float).reshape(self.m)
        if s.delay_samples:
            if not self._line:
                start = f if first is None else np.asarray(first, dtype=float)
                self._line = [start.copy() for _ in range(s.delay_samples)]
            self._line.append(f.copy())
            f = self._line.pop(0)
        out = f + s.bias
        noise = self._noise.standard_normal(self.m)
        if s.noise_std:
            out = out + s.noise_std * noise
        if s.spike_rate_hz and s.spike_magnitude:
            hit = self._spikes.random(self.m) < s.spike_rate_hz * self.sample_time
            sign = np.where(self._spikes.random(self.m) < 0.5, -1.0, 1.0)
            out = out + np.where(hit, sign * s.spike_magnitude, 0.0)
            self.spike_count += int(np.count_nonzero(hit))
        if s.resolution:
            out = s.resolution * np.round(out / s.resolution)
        if s.range:
            out = np.clip(out, -s.range, s.range)
        return out


def advance_sampling(plant, sensor: ForceSensor | None, t: float, q: np.ndarray,
                     v: np.ndarray, tau: np.ndarray, dt: float, substeps: int):
    """``plant.advance`` over one sample, feeding the sensor's low-pass at the substep ends.

    Without a filtering sensor this is one ``plant.advance(t, q, v, tau, dt, substeps)``;
    with one, the plant advances one substep at a time and the true force F(q, v, τ) is
    evaluated at the start of the interval (under the new torque) and at every substep end.
    """
    if sensor is None or not sensor.filters:
        return plant.advance(t, q, v, tau, dt, substeps)
    if hasattr(plant, "force_listener"):  # MuJoCo: the force of each of its own steps
        return _advance_listening(plant, sensor, t, q, v, tau, dt, substeps)
    h = dt / substeps
    forces = plant.sample  # unchecked: q, v from advance, τ from the controller
    sensor.start_interval(forces(t, q, v, tau).F)
    for j in range(substeps):
        q, v = plant.advance(t + j * h, q, v, tau, h, 1)
        sensor.substep(forces(t + (j + 1) * h, q, v, tau).F, h)
    return q, v


def _advance_listening(plant, sensor: ForceSensor, t, q, v, tau, dt, substeps):
    """``plant.advance`` with the low-pass fed the force of every engine step.

    An engine that holds its contact force over each of its steps (MuJoCo's semi-implicit
    Euler) reports it through ``plant.force_listener(t, F)``; the filter then takes the
    exact step of a held input, y ← e^{-ω h} y + (1 - e^{-ω h}) F, for each of them. A
    listener already set (a benchmark's) still hears every step.
    """
    previous = plant.force_listener
    steps = max(1, round(dt / plant.timestep))
    h = dt / steps

    def hear(t_step: float, F: np.ndarray) -> None:
        sensor.hold(F, h)
        if previous is not None:
            previous(t_step, F)

    plant.force_listener = hear
    try:
        return plant.advance(t, q, v, tau, dt, substeps)
    finally:
        plant.force_listener = previous
