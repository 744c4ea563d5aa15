"""Raster and spiral paths: C² continuity, speed, finite differences, compiled twin."""

from __future__ import annotations

import numpy as np
import pytest

from vsc_force.exceptions import InvalidInput
from vsc_force.kernels.jit import jit_available
from vsc_force.model.paths import Raster, Spiral
from vsc_force.model.trajectories import trajectory_from_spec

needs_numba = pytest.mark.skipif(not jit_available(), reason="numba not installed")
RASTER = {"kind": "raster", "size": [0.2, 0.12], "spacing": 0.03, "speed": 0.05,
          "blend": 0.5, "t0": 0.5}
SPIRAL = {"kind": "spiral", "radius": 0.05, "spacing": 0.01, "speed": 0.03, "blend": 0.5}


@pytest.mark.parametrize("spec", [RASTER, SPIRAL])
def test_c2_speed_and_finite_differences(spec):
    tr = trajectory_from_spec(spec, 6)
    T = tr.breaks[-1]
    for xb in tr.breaks[1:-1]:  # value, rate and acceleration continuous at every break
        left, right = tr(xb - 1e-9), tr(xb + 1e-9)
        for k in range(3):
            np.testing.assert_allclose(left[k], right[k], atol=2e-6)
    h = 1e-5
    for t in np.linspace(0.1, T - 0.1, 300):
        x, dx, ddx = tr(t)
        np.testing.assert_allclose((tr(t + h)[0] - tr(t - h)[0]) / (2 * h), dx, atol=1e-8)
        np.testing.assert_allclose((tr(t + h)[1] - tr(t - h)[1]) / (2 * h), ddx, atol=2e-5)
        assert np.linalg.norm(dx[:2]) <= spec["speed"] * (1 + 1e-4)
        assert not np.any(x[2:])
    assert tr(-1.0)[0] == pytest.approx(tr(0.0)[0]) and not np.any(tr(T + 1)[1])


def test_raster_covers_the_rectangle_line_by_line():
    r = Raster((0.2, 0.12), 0.03, 0.05, dim=2)
    ts = np.linspace(0.0, r.breaks[-1], 20001)
    xy = np.array([r(t)[0] for t in ts])
    assert xy[:, 0].min() == pytest.approx(0.0, abs=1e-12)
    assert xy[:, 0].max() == pytest.approx(0.2)
    assert xy[:, 1].max() == pytest.approx(0.12)
    lines = np.unique(np.round(xy[np.abs(np.diff(xy[:, 1], prepend=-1)) < 1e-12, 1], 9))
    np.testing.assert_allclose(lines, [0.0, 0.03, 0.06, 0.09, 0.12], atol=1e-9)
    assert r.breaks[-1] == pytest.approx((5 * 0.2 + 4 * 0.03) / 0.05 + 9 * 0.5)


def test_spiral_radius_and_bad_tables():
    s = Spiral(0.05, 0.01, 0.03, dim=2)
    assert np.linalg.norm(s(s.breaks[-1])[0]) == pytest.approx(0.05, rel=1e-3)
    with pytest.raises(InvalidInput, match="raster speed"):
        trajectory_from_spec({**RASTER, "speed": 0.0}, 6)
    with pytest.raises(InvalidInput, match="axes must be two different"):
        trajectory_from_spec({**RASTER, "axes": [1, 1]}, 6)
    with pytest.raises(InvalidInput, match="unknown key 'radius'"):
        trajectory_from_spec({**RASTER, "radius": 0.1}, 6)


@needs_numba
@pytest.mark.parametrize("spec", [RASTER, SPIRAL])
def test_compiled_trajectory_matches_numpy(spec):
    from vsc_force.kernels import trajectory_kernels as tk
    from vsc_force.kernels.packing import _trajectory

    tk.ensure_compiled()
    tr = trajectory_from_spec(spec, 6).shifted(np.arange(6.0))
    ints, floats = _trajectory(tr)
    ipar, fpar = np.array(ints, dtype=np.int64), np.array(floats)
    x, dx, ddx = np.zeros(6), np.zeros(6), np.zeros(6)
    for t in np.linspace(-1.0, tr.base.breaks[-1] + 1.0, 2001):
        tk.trajectory(t, ipar, fpar, 0, 0, x, dx, ddx)
        want = tr(t)
        np.testing.assert_allclose(x, want[0], atol=1e-14)
        np.testing.assert_allclose(dx, want[1], atol=1e-13)
        np.testing.assert_allclose(ddx, want[2], atol=1e-12)
