"""A loop of the user's own: the README's snippet, spikes, and the public conditioned law."""

from __future__ import annotations

import numpy as np
import pytest
from support.own_loop import run_snippet, snippet, spikes

import vsc_force as vf
from vsc_force.exceptions import InvalidInput

BARE = {"boundary_layer=0.1)": "boundary_layer=0.1, conditioned=False)"}


def test_readme_snippet_reads_the_force_through_the_selection():
    code = snippet()
    assert "F[:" not in code and ".f[" not in code
    assert "controller.force_reading(q, F)" in code


def test_readme_snippet_tracks_within_1_mm():
    env = run_snippet()
    assert isinstance(env["controller"], vf.ConditionedController)
    assert env["max_e_p"] < 1e-3
    assert abs(float(env["controller"].log.e_f[0])) < 0.1  # [N], f_d tracked at the end


@pytest.mark.slow
def test_readme_snippet_with_500_N_spikes_stays_within_2_mm():
    sp = spikes(3200, 0.00125)
    assert 4 <= np.count_nonzero(sp) <= 12  # about 2 per second over 4 s
    env = run_snippet(spike=sp)
    assert env["max_e_p"] < 2e-3
    assert env["controller"].clamped >= np.count_nonzero(sp[:3200]) - 1


def _panda_loop(bare: bool, spike: bool, duration: float = 1.5):
    """The Panda scenario's objects driven by a hand-written loop; (max |e_p|, max |τ|/limit)."""
    ex = vf.build_experiment(vf.Scenario.load("panda_tilted_plane"))
    ctrl = ex.law if bare else ex.controller
    plant, dt, sub = ex.plant, ex.scenario.sample_time, ex.scenario.substeps
    n = round(duration / dt)
    sp = spikes(n, dt, seed=3) if spike else np.zeros(n + 1)
    limits = np.asarray(ex.robot.model.effortLimit, dtype=float)
    ctrl.reset()
    plant.reset()
    q, v, f = ex.q0.copy(), ex.v0.copy(), ex.f0.copy()
    worst, over = 0.0, 0.0
    for k in range(n):
        tau = ctrl.step(k * dt, q, v, f)
        worst = max(worst, float(np.max(np.abs(ctrl.log.e_p))))
        over = max(over, float(np.max(np.abs(tau) / limits)))
        q, v = plant.advance(k * dt, q, v, tau, dt, substeps=sub)
        f = ctrl.force_reading(q, plant.dynamics((k + 1) * dt, q, v, tau).F) + sp[k]
    return worst, over


@pytest.mark.slow
def test_panda_own_loop_with_spikes_conditioned_against_bare():
    worst, over = _panda_loop(bare=False, spike=True)
    assert worst < 2e-3 and over <= 1.0 + 1e-12
    _, bare_over = _panda_loop(bare=True, spike=True)
    assert bare_over > 1.5  # the bare law asks for more than the motors give


def test_experiment_controller_is_the_conditioned_stage():
    ex = vf.build_experiment(vf.Scenario.load("ums2_paper"))
    assert isinstance(ex.controller, vf.ConditionedController)
    assert ex.controller.controller is ex.law
    assert ex.controller.gains is ex.law.gains


def _ums2_parts():
    robot = vf.Robot.load("ums2", gravity=[0.0, -9.8, 0.0])
    coords = vf.ConstraintCoordinates(robot, "tool", vf.SurfaceStack(
        [vf.Plane(point=[0, 0, 0], normal=[1.0, 0.0, 0.0])]), [vf.PositionCoordinate([0, 1, 0])])
    return robot, dict(
        coordinates=coords, force_selection=vf.ForceSelection.along([1.0, 0.0, 0.0]),
        position_trajectory=vf.Cosine([0.3], [-0.3], np.pi / 2),
        force_trajectory=vf.Cosine([30.0], [10.0], np.pi),
        bounds=vf.RobustBounds(delta_M=5.49, delta_g=19.6, delta_B=0.232, delta_F=19.6,
                               gamma=0.3),
        Kf=0.1, Kp=20.0, Ks=10.0, eps1=1.0, boundary_layer=0.1)


def test_build_controller_defaults_are_the_scenario_stage():
    robot, kw = _ums2_parts()
    ctrl = vf.build_controller(**kw)
    bare = vf.build_controller(**kw, conditioned=False)
    assert isinstance(bare, vf.VscController)
    # Range 2 max|f_d| + 10 N = 90 N, 0 below (f_d > 0); ∫e_f limit Δ/K_f = 1 N s; URDF efforts.
    lo, hi = ctrl.spec.range
    assert lo.tolist() == [0.0] and hi[0] == pytest.approx(90.0, rel=1e-6)
    assert ctrl.spec.integral_limit.tolist() == pytest.approx([1.0])
    assert ctrl.torque_limits.tolist() == [600.0, 300.0]
    q = robot.neutral()
    ctrl.step(0.0, q, np.zeros(2), np.array([40.0]))
    ctrl.step(0.00125, q, np.zeros(2), np.array([5000.0]))  # an outlier: the last in range
    assert ctrl.clamped == 1 and ctrl.held == 1 and ctrl.last_reading.tolist() == [40.0]


def test_build_controller_refuses_conditioning_keys_on_the_bare_law():
    _, kw = _ums2_parts()
    with pytest.raises(InvalidInput, match="conditioned=True"):
        vf.build_controller(**kw, conditioned=False, force_input={"filter_hz": 50.0})
    with pytest.raises(InvalidInput, match="sample_time"):
        vf.build_controller(**kw, force_input={"filter_hz": 50.0})
    with pytest.raises(InvalidInput, match="force_input"):
        vf.build_controller(**kw, force_input={"fliter_hz": 50.0})
    with pytest.raises(InvalidInput, match="torque_limits"):
        vf.build_controller(**kw, torque_limits=[1.0])


def test_force_reading_is_T_F_on_a_tilted_estimate():
    robot, kw = _ums2_parts()
    n = np.array([1.0, -0.3, 0.0]) / np.linalg.norm([1.0, -0.3, 0.0])
    kw["coordinates"] = vf.ConstraintCoordinates(robot, "tool", vf.SurfaceStack(
        [vf.Plane(point=[0, 0, 0], normal=n.tolist())]), [vf.PositionCoordinate([0, 1, 0])])
    kw["force_selection"] = vf.ForceSelection()  # the estimated normal
    ctrl = vf.build_controller(**kw)
    F = 40.0 * n + 8.0 * np.array([0.3, 1.0, 0.0]) / np.linalg.norm([0.3, 1.0, 0.0])
    # A push of 40 N along the normal plus 8 N of friction along the tangent: f = 40 N.
    assert ctrl.force_reading(robot.neutral(), F) == pytest.approx([40.0])
