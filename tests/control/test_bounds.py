"""Robust bounds by Remark 1 reproduce the paper's Eq. (49)-(50) for the UMS-2."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from vsc_force import (
    ConstraintCoordinates,
    ForceSelection,
    Plane,
    PositionCoordinate,
    Robot,
    SurfaceStack,
)
from vsc_force.control.bounds import RobustBounds, WorldSample, compute_bounds
from vsc_force.exceptions import InvalidInput
from vsc_force.model.trajectories import Cosine


def ums2_coords(robot, alpha):
    return ConstraintCoordinates(robot, "tool", SurfaceStack([Plane([0, 0, 0], [1, -alpha, 0])]),
                                 [PositionCoordinate([0, 1, 0])])


@pytest.fixture(scope="module")
def paper_report():
    base = Robot.load("ums2", gravity=[0, -9.8, 0])
    estimate = ums2_coords(base.with_link_masses({"arm": 8.0}), 0.0)
    worlds = [WorldSample(ums2_coords(base.with_link_masses({"arm": m2}), a), mu,
                          np.array([amp, amp]))
              for a, m2, mu, amp in itertools.product([-0.3, 0.3], [6, 10], [0, 0.2], [0, 10])]
    return compute_bounds(worlds, estimate, ForceSelection.along([1, 0, 0]),
                          Cosine([0.3], [-0.3], np.pi / 2), np.linspace(0, 4, 21),
                          base.neutral())


def test_paper_bounds(paper_report):
    b = paper_report.bounds
    # Eq. (49): the worst-case entries [[2, 3], [3, 2.9]] have spectral norm 5.48.
    assert b.delta_M == pytest.approx(5.49, abs=0.01)
    assert b.delta_C == pytest.approx(0.0, abs=1e-9)
    assert b.delta_g == pytest.approx(19.6, abs=0.01)
    assert b.delta_B == pytest.approx(0.232, abs=0.001)
    assert b.gamma == pytest.approx(0.300, abs=0.001)
    # ||[10, 13]|| for |alpha| <= 0.3: tighter than the paper's 19.6 (docs/errata.md).
    assert b.delta_F == pytest.approx(np.hypot(10, 13), rel=1e-9)


def test_closed_form_norms(paper_report):
    r = paper_report
    assert r.norm_M_hat == pytest.approx(18.0)
    assert r.norm_g_hat == pytest.approx(18 * 9.8)
    assert r.norm_B_hat == pytest.approx(1.0)
    # k_r' and k_r'': extreme eigenvalues of M(r) = [[m2, a m2], [a m2, 10 + m2 + a^2 m2]].
    eig = [np.linalg.eigvalsh([[m2, a * m2], [a * m2, 10 + m2 + a * a * m2]])
           for a in (-0.3, 0.3) for m2 in (6, 10)]
    assert r.k_r_min == pytest.approx(min(e[0] for e in eig))
    assert r.k_r_max == pytest.approx(max(e[-1] for e in eig))


def test_exact_model_gives_zero_bounds():
    base = Robot.load("ums2", gravity=[0, -9.8, 0])
    c = ums2_coords(base, 0.2)
    report = compute_bounds([WorldSample(c, 0.0, np.zeros(2))], ums2_coords(base, 0.2),
                            ForceSelection.along([1, 0, 0]), Cosine([0.3], [-0.3], 1.0),
                            [0.0, 1.0], base.neutral())
    for value in report.bounds.as_dict().values():
        assert value == pytest.approx(0.0, abs=1e-12)


def test_bounds_validation():
    with pytest.raises(InvalidInput, match="delta_M"):
        RobustBounds(delta_M=-1.0).check()
    with pytest.raises(InvalidInput, match="world sample"):
        compute_bounds([], None, None, None, [0.0], None)
