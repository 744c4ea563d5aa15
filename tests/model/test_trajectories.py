"""Trajectories: derivatives against finite differences, spec errors."""

from __future__ import annotations

import numpy as np
import pytest

from vsc_force.exceptions import InvalidInput
from vsc_force.model.trajectories import Circle, Constant, Cosine, MinimumJerk, trajectory_from_spec

CASES = [
    Cosine([0.3, 1.0], [-0.3, 0.2], [np.pi / 2, 2.0], [0.0, 0.4]),
    Constant([1.0, 2.0]),
    Circle([0.1, 0.2, 0.0], 0.05, 4.0, axes=(0, 1), phase=0.3),
    MinimumJerk([0.0, 1.0], [0.1, -1.0], 2.0, t0=0.5),
]


@pytest.mark.parametrize("traj", CASES, ids=lambda c: type(c).__name__)
def test_derivatives_match_finite_differences(traj):
    h = 1e-6
    for t in np.linspace(0.1, 3.0, 13):
        _, dx, ddx = traj(t)
        xp, dxp, _ = traj(t + h)
        xm, dxm, _ = traj(t - h)
        assert np.allclose(dx, (xp - xm) / (2 * h), atol=1e-6)
        assert np.allclose(ddx, (dxp - dxm) / (2 * h), atol=1e-5)


def test_paper_trajectories():
    r = trajectory_from_spec({"kind": "cosine", "offset": [0.3], "amplitude": [-0.3],
                              "omega": np.pi / 2}, 1)
    f = trajectory_from_spec({"kind": "cosine", "offset": [30.0], "amplitude": [10.0],
                              "omega": np.pi}, 1)
    for t in (0.0, 0.7, 2.0, 3.3):
        assert r(t)[0][0] == pytest.approx(0.3 * (1 - np.cos(0.5 * np.pi * t)))
        assert f(t)[0][0] == pytest.approx(30 + 10 * np.cos(np.pi * t))


def test_csv_table(tmp_path):
    t = np.linspace(0, 2, 41)
    path = tmp_path / "traj.csv"
    rows = ["t,a,b"] + [f"{x},{np.sin(x)},{x * x}" for x in t]
    path.write_text("\n".join(rows))
    traj = trajectory_from_spec({"kind": "csv", "path": str(path)}, 2)
    x, dx, _ = traj(1.0)
    assert x == pytest.approx([np.sin(1.0), 1.0], abs=1e-4)
    assert dx == pytest.approx([np.cos(1.0), 2.0], abs=1e-3)
    with pytest.raises(InvalidInput, match="needs time plus 3 column"):
        trajectory_from_spec({"kind": "csv", "path": str(path)}, 3)
    with pytest.raises(InvalidInput, match="no column 'c'"):
        trajectory_from_spec({"kind": "csv", "path": str(path), "columns": ["a", "c"]}, 2)


def test_spec_errors():
    with pytest.raises(InvalidInput, match="valid kinds"):
        trajectory_from_spec({"kind": "spirale"}, 1)
    with pytest.raises(InvalidInput, match="missing key 'radius'"):
        trajectory_from_spec({"kind": "spiral"}, 2)
    with pytest.raises(InvalidInput, match="unknown key 'omgea'"):
        trajectory_from_spec({"kind": "cosine", "offset": [0], "amplitude": [1], "omgea": 1}, 1)
    with pytest.raises(InvalidInput, match="expected length 2"):
        trajectory_from_spec({"kind": "constant", "value": [1.0]}, 2)
    with pytest.raises(InvalidInput, match="period"):
        Circle([0, 0], 1.0, 0.0)


def test_circle_without_ramp_before_start():
    traj = Circle([0.0, 0.0], 1.0, 2.0, ramp=0.0)
    x, dx, _ = traj(-0.5)
    assert x == pytest.approx([np.cos(-np.pi / 2), np.sin(-np.pi / 2)])
    assert np.linalg.norm(dx) == pytest.approx(np.pi)
