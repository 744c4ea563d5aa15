"""The force sensor: each stage against an independent fact."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vsc_force.exceptions import ScenarioError
from vsc_force.plant.sensor import ForceSensor, SensorSpec, lowpass_step, sensor_from_spec

TS = 0.00125


def _ode_filter(y, u0, u1, h, omega):
    """ẏ = ω (u - y) with u linear, by scipy's adaptive Runge-Kutta (independent)."""
    from scipy.integrate import solve_ivp

    sol = solve_ivp(lambda t, x: omega * (u0 + (u1 - u0) * t / h - x), (0.0, h), [y],
                    rtol=1e-11, atol=1e-12)
    return sol.y[0, -1]


def test_lowpass_step_matches_fine_integration():
    omega = 2 * math.pi * 500.0
    for y0, u0, u1, h in ((0.0, 1.0, 1.0, 3e-4), (2.0, -1.0, 5.0, 3e-4), (1.0, 0.0, 10.0, 2e-3)):
        exact = lowpass_step(np.array([y0]), np.array([u0]), np.array([u1]), h, omega)[0]
        assert exact == pytest.approx(_ode_filter(y0, u0, u1, h, omega), abs=1e-8)
    # A constant input: y(h) = u + (y0 - u) e^{-ωh}.
    y = lowpass_step(np.array([3.0]), np.array([1.0]), np.array([1.0]), 1e-3, omega)[0]
    assert y == pytest.approx(1.0 + 2.0 * math.exp(-omega * 1e-3), rel=1e-12)


def test_delay_bias_resolution_range():
    sensor = ForceSensor(SensorSpec(delay_samples=2, bias=0.2), 1, TS)
    out = [sensor.read(np.array([float(k)]), first=np.array([-1.0]))[0] for k in range(6)]
    assert out == pytest.approx([-0.8, -0.8, 0.2, 1.2, 2.2, 3.2])
    q = ForceSensor(SensorSpec(resolution=0.5, range=10.0), 2, TS)
    assert q.read(np.array([1.26, -30.0])).tolist() == [1.5, -10.0]


def test_noise_statistics_and_seed():
    spec = SensorSpec(noise_std=0.3)
    a = ForceSensor(spec, 1, TS, seed=3)
    x = np.array([a.read(np.array([5.0]))[0] for _ in range(5000)])
    assert np.mean(x) == pytest.approx(5.0, abs=5 * 0.3 / math.sqrt(5000))
    assert np.std(x) == pytest.approx(0.3, rel=0.06)
    b = ForceSensor(spec, 1, TS, seed=3)
    assert b.read(np.array([5.0]))[0] == x[0]
    c = ForceSensor(spec, 1, TS, seed=4)
    assert c.read(np.array([5.0]))[0] != x[0]


def test_spikes_rate_sign_and_size():
    n, rate = 8000, 50.0
    s = ForceSensor(SensorSpec(spike_rate_hz=rate, spike_magnitude=500.0), 1, TS, seed=1)
    x = np.array([s.read(np.array([0.0]))[0] for _ in range(n)])
    hits = x[x != 0.0]
    expected = n * rate * TS
    assert abs(len(hits) - expected) < 5 * math.sqrt(expected)
    assert s.spike_count == len(hits)
    assert set(np.abs(hits)) == {500.0}
    assert 0.3 < np.mean(hits > 0) < 0.7


def test_ideal_by_default():
    assert sensor_from_spec(None).ideal and sensor_from_spec({}).ideal


@pytest.mark.parametrize("spec, key", [
    ({"noise_std": float("nan")}, "plant.sensor.noise_std"),
    ({"noise_std": -1.0}, "plant.sensor.noise_std"),
    ({"delay_samples": 1.5}, "plant.sensor.delay_samples"),
    ({"delay_samples": -1}, "plant.sensor.delay_samples"),
    ({"bandwidth_hz": -5.0}, "plant.sensor.bandwidth_hz"),
    ({"spikes": {"rate_hz": -1.0, "magnitude": 1.0}}, "plant.sensor.spikes.rate_hz"),
    ({"spikes": {"rate": 1.0}}, "plant.sensor.spikes"),
    ({"noise": 1.0}, "noise"),
])
def test_bad_keys_are_named(spec, key):
    with pytest.raises(ScenarioError, match=key.replace(".", r"\.")) as err:
        sensor_from_spec(spec)
    assert "\n" not in str(err.value)
