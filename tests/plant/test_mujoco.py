"""The MuJoCo plant engine against Pinocchio, statics and the rigid plant."""

from __future__ import annotations

import builtins
import json

import numpy as np
import pytest

pytest.importorskip("mujoco")

from vsc_force.cli import main
from vsc_force.exceptions import ScenarioError, VscForceError
from vsc_force.model.robot import Robot
from vsc_force.model.surfaces import Plane, Sphere, SurfaceStack
from vsc_force.plant.events import LIFT_OFF, TOUCH_DOWN
from vsc_force.plant.front import Plant
from vsc_force.plant.mujoco_model import (
    MujocoModelError,
    MujocoOptions,
    MujocoUnavailable,
    build_world,
    check_model,
    import_mujoco,
)
from vsc_force.plant.mujoco_plant import MujocoPlant
from vsc_force.scenarios.experiment import build_experiment
from vsc_force.scenarios.results import ARRAY_KEYS, SUMMARY_KEYS
from vsc_force.scenarios.schema import Scenario, builtin_names
from vsc_force.scenarios.simulation import simulate

WALL = Plane([0.0, 0.0, 0.0], [1.0, -0.3, 0.0])  # the UMS-2's true wall, x - 0.3 y = 0
PANDA_LOCK = ["panda_finger_joint1", "panda_finger_joint2"]
PANDA_Q = {"panda_joint1": 0.1, "panda_joint2": -0.25, "panda_joint3": -0.1,
           "panda_joint4": -2.2, "panda_joint6": 1.95, "panda_joint7": 0.785}


@pytest.fixture(scope="module")
def ums2():
    return Robot.load("ums2", gravity=[0.0, -9.8, 0.0])


@pytest.fixture(scope="module")
def panda():
    base = Robot.load("panda", locked_joints=PANDA_LOCK)
    return base, base.with_link_masses(payload=1.2, payload_frame="panda_hand_tcp")


# ---------------------------------------------------------------------- the model check
def test_model_matches_pinocchio_on_every_arm(ums2, panda):
    table = Plane([0.477, 0.0, 0.38], [0.0, 0.0, -1.0])
    cases = [(ums2, "tool", [WALL], np.zeros(2)),
             (panda[1], "panda_hand_tcp", [table], panda[1].configuration(PANDA_Q))]
    kinova = Robot.load("kinova")  # continuous joints: nq = 9, nv = 6
    cases.append((kinova, "j2s6s200_end_effector", [table], kinova.configuration(
        {"j2s6s200_joint_2": 3.77, "j2s6s200_joint_3": 0.77, "j2s6s200_joint_5": 4.57})))
    for robot, frame, surfaces, q0 in cases:
        world = build_world(robot, frame, surfaces, 0.0, MujocoOptions(), 3e-4)
        assert check_model(world, robot, frame, q0, states=5) < 1e-9
        # The configuration map is the identity on the Lie group, unbounded joints too.
        q = robot.integrate(q0, np.linspace(-1.0, 1.0, robot.nv))
        assert np.allclose(world.configuration(world.qpos(q), robot.nq), q, atol=1e-14)


def test_model_check_catches_a_payload_on_the_wrong_link(panda):
    base, true = panda
    wrong = base.with_link_masses(payload=1.2, payload_frame="panda_link4")
    table = [Plane([0.477, 0.0, 0.38], [0.0, 0.0, -1.0])]
    q0 = true.configuration(PANDA_Q)
    world = build_world(wrong, "panda_hand_tcp", table, 0.0, MujocoOptions(), 3e-4)
    with pytest.raises(MujocoModelError, match=r"mass matrix M.*relative difference"):
        check_model(world, true, "panda_hand_tcp", q0)
    # A wrong gravity shows in the bias forces alone (M and J do not see it).
    moon = Robot.load("ums2", gravity=[0.0, -1.62, 0.0])
    world = build_world(moon, "tool", [WALL], 0.0, MujocoOptions(), 3e-4)
    earth = Robot.load("ums2", gravity=[0.0, -9.8, 0.0])
    with pytest.raises(MujocoModelError, match="bias forces"):
        check_model(world, earth, "tool", np.zeros(2))


# ---------------------------------------------------------------------- statics, sign
def _static_torque(robot, frame, q, F):
    """τ = g(q) + Jᵀ F: at rest, the robot pushes with F on the environment (Eq. 1)."""
    t = robot.terms(q, np.zeros(robot.nv), frame)
    return t.g + t.J.T @ F


@pytest.mark.parametrize("friction", ["explicit", "contact"])
def test_static_push_reads_the_applied_force(ums2, friction):
    """Held still against the wall by τ = g + Jᵀ F, MuJoCo reads F (the robot's push)."""
    n = WALL.normal / np.linalg.norm(WALL.normal)
    F = 30.0 * n
    plant = MujocoPlant(ums2, "tool", [WALL], 0.2,
                        options=MujocoOptions(friction=friction), check_at=np.zeros(2))
    q, v = np.zeros(2), np.zeros(2)
    tau = _static_torque(ums2, "tool", q, F)
    for k in range(80):  # 0.1 s
        q, v = plant.advance(k * 0.00125, q, v, tau, 0.00125)
    dyn = plant.dynamics(0.1, q, v, tau, T=n[None, :])
    assert dyn.f[0] == pytest.approx(30.0, rel=1e-4)
    assert np.allclose(dyn.F, F, atol=3e-3)
    assert np.abs(v).max() < 1e-5 and dyn.active.all()
    assert dyn.lam[0] * np.linalg.norm(WALL.normal) == pytest.approx(30.0, rel=1e-4)
    depth = plant.penetration(q)[0]
    assert 0.0 < depth < 1e-6  # the soft contact's steady penetration [m]
    rigid = Plant(ums2, "tool", [WALL], 0.2, jit=False).dynamics(0.1, np.zeros(2),
                                                                 np.zeros(2), tau)
    assert np.allclose(rigid.F, F, atol=1e-9)  # the same statics on the rigid plant
    assert plant.events == []


def test_sliding_force_matches_the_rigid_plant(ums2):
    """Open loop, pushing and sliding along the wall with friction: F within 1 %."""
    n = WALL.normal / np.linalg.norm(WALL.normal)
    tau = _static_torque(ums2, "tool", np.zeros(2), 30.0 * n) + np.array([15.0, 0.0])
    mj = MujocoPlant(ums2, "tool", [WALL], 0.2, check_at=np.zeros(2))
    rigid = Plant(ums2, "tool", [WALL], 0.2, jit=False)
    q1 = q2 = np.zeros(2)
    v1 = v2 = np.zeros(2)
    for k in range(1, 161):  # 0.2 s: the tool slides up at about 0.1 m/s
        q1, v1 = mj.advance((k - 1) * 0.00125, q1, v1, tau, 0.00125, 4)
        q2, v2 = rigid.advance((k - 1) * 0.00125, q2, v2, tau, 0.00125, 4)
    F1 = mj.dynamics(0.2, q1, v1, tau).F
    F2 = rigid.dynamics(0.2, q2, v2, tau).F
    assert v2[0] > 0.05  # it slides
    assert np.linalg.norm(F1 - F2) < 0.01 * np.linalg.norm(F2)
    assert np.linalg.norm(v1 - v2) < 0.01 * np.linalg.norm(v2)
    # Friction opposes the sliding (on the robot): on the environment it points along ṗ.
    t_hat = np.array([0.3, 1.0, 0.0]) / np.hypot(0.3, 1.0)
    assert F1 @ t_hat == pytest.approx(0.2 * (F1 @ n), rel=1e-3)


def test_sphere_contact_and_the_sign_of_its_normal(panda):
    """A ball touched from above: the reading is along the inward normal, positive."""
    base, _ = panda
    q = base.configuration(PANDA_Q)
    p = base.frame_position(q, "panda_hand_tcp")
    ball = Sphere(p - np.array([0.0, 0.0, 0.2]), 0.2)  # the tool on its apex
    F = np.array([0.0, 0.0, -15.0])  # pushing down, into the ball
    plant = MujocoPlant(base, "panda_hand_tcp", [ball], 0.0, check_at=q)
    tau = _static_torque(base, "panda_hand_tcp", q, F)
    dyn = plant.dynamics(0.0, q, np.zeros(base.nv), tau, T=np.array([[0.0, 0.0, -1.0]]))
    assert dyn.f[0] == pytest.approx(15.0, rel=2e-2)  # at first contact (d = 0.99)
    assert dyn.F[2] < 0 and abs(dyn.F[0]) + abs(dyn.F[1]) < 1e-2


def test_lift_off_and_touch_down_events(ums2):
    n = WALL.normal / np.linalg.norm(WALL.normal)
    plant = MujocoPlant(ums2, "tool", [WALL], 0.0)
    q, v = np.zeros(2), np.zeros(2)
    away = _static_torque(ums2, "tool", q, -5.0 * n)  # pulls off the wall
    push = _static_torque(ums2, "tool", q, 20.0 * n)
    for k in range(40):
        q, v = plant.advance(k * 0.00125, q, v, away if k < 8 else push, 0.00125)
    kinds = [e.kind for e in plant.events]
    assert kinds == [LIFT_OFF, TOUCH_DOWN]
    assert 0.0 <= plant.events[0].time < 0.00125 < plant.events[1].time < 0.05
    assert plant.events[1].normal_speed > 0.0  # moving into the wall
    assert plant.active.all()


def test_constructor_and_option_errors(ums2):
    with pytest.raises(VscForceError, match="friction must be one of"):
        MujocoOptions.from_spec({"friction": "coulomb"})
    with pytest.raises(VscForceError, match=r"unknown key 'solrf'.*'solref'"):
        MujocoOptions.from_spec({"solrf": [0.01, 1.0]})
    with pytest.raises(VscForceError, match="solimp"):
        MujocoOptions.from_spec({"solimp": [1.2, 0.9, 0.001, 0.5, 2]})
    with pytest.raises(VscForceError, match="timestep"):
        MujocoOptions.from_spec({"timestep": -1e-3})
    bowl = Sphere([0.0, 0.0, 0.0], 1.0, side="inside")
    with pytest.raises(MujocoModelError, match="no hollow sphere"):
        MujocoPlant(ums2, "tool", [bowl])
    plant = MujocoPlant(ums2, "tool", SurfaceStack([WALL]))
    with pytest.raises(VscForceError, match=r"tau \(nv = 2\) must have length 2"):
        plant.advance(0.0, np.zeros(2), np.zeros(2), np.zeros(3), 0.00125)


def test_missing_mujoco_names_the_extra(monkeypatch):
    real_import = builtins.__import__

    def no_mujoco(name, *args, **kwargs):
        if name == "mujoco":
            raise ImportError("No module named 'mujoco'")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_mujoco)
    with pytest.raises(MujocoUnavailable, match=r"vsc-force\[mujoco\]"):
        import_mujoco()


# ---------------------------------------------------------------------- scenarios
def test_scenario_keys_and_dispatch():
    ex = build_experiment(Scenario.load("ums2_paper", ["plant.engine=mujoco",
                                                       "plant.mujoco.friction=contact"]))
    assert isinstance(ex.plant, Plant) and ex.plant.path == ex.plant.engine == "mujoco"
    assert not ex.plant.explicit and ex.plant.timestep == pytest.approx(0.0003125)
    assert ex.plant.model_check_error < 1e-9
    with pytest.raises(ScenarioError, match=r"plant.engine must be one of \['rigid', 'mujoco'\]"):
        build_experiment(Scenario.load("ums2_paper", ["plant.engine=bullet"]))
    with pytest.raises(ScenarioError, match=r"unknown key 'plant\.mujoco\.stiffness'"):
        Scenario.load("ums2_paper", ["plant.mujoco.stiffness=1e6"])
    with pytest.raises(ScenarioError, match="must divide sample_time"):
        build_experiment(Scenario.load("ums2_paper", ["plant.engine=mujoco",
                                                      "plant.mujoco.timestep=0.0004"]))


def test_cli_errors_are_one_line(capsys):
    code = main(["run", "ums2_paper", "--set", "plant.engine=mujoco",
                 "--set", "plant.mujoco.cone=round"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "\n" not in err and "cone must be one of" in err


def _agree(rigid, mj):
    """The engines agree: max |e_p| within 10 %, rms e_f within 25 % or 0.05 N."""
    a, b = rigid.summary(), mj.summary()
    assert abs(b["max_abs_position_error"] - a["max_abs_position_error"]) <= \
        0.10 * a["max_abs_position_error"]
    assert abs(b["rms_force_error"] - a["rms_force_error"]) <= \
        max(0.25 * a["rms_force_error"], 0.05)
    assert not b["contact_lost"]
    return a, b


def test_short_closed_loop_agrees_with_the_rigid_plant(tmp_path):
    """ums2_paper for 0.3 s on both engines; the files have the same keys."""
    runs = {}
    for engine in ("rigid", "mujoco"):
        sc = Scenario.load("ums2_paper", [f"plant.engine={engine}", "duration=0.3"])
        runs[engine] = simulate(build_experiment(sc), analyse=False)
    a, b = _agree(runs["rigid"], runs["mujoco"])
    assert set(a) == set(b) and set(SUMMARY_KEYS) <= set(b)
    arrays = runs["mujoco"].arrays
    assert set(ARRAY_KEYS) <= set(arrays) and set(arrays) == set(runs["rigid"].arrays)
    assert 0.0 < float(arrays["penetration"].max()) < 1e-4  # below 0.1 mm at f_d = 40 N
    assert float(runs["rigid"].arrays["penetration"].max()) == 0.0
    out = runs["mujoco"].save(tmp_path / "run")
    assert json.loads((out / "summary.json").read_text())["contact_lost"] is False
    html = tmp_path / "mujoco.html"
    assert main(["view", str(out), "--html", str(html)]) == 0  # the viewer draws it
    assert html.stat().st_size > 0


# kinova_plane too: its lift-offs were MuJoCo's J̇ v omission. The [approach] scenarios
# have MuJoCo runs of their own (tests/scenarios/test_approach_runs.py), and so do the
# freeform ones (a 33 s raster and an implicit surface with no MuJoCo geom:
# tests/scenarios/test_freeform_scenarios.py).
BUILTINS = [n for n in builtin_names()
            if not n.endswith("_approach") and n not in ("panda_freeform", "ur5_implicit")]
# MuJoCo has its own stiff contact: a scenario's compliant [plant.contact] (the realistic
# ones' light walls) is replaced by the rigid contact on both engines, so that they are
# compared on the same world.
_RIGID = ['plant.contact={kind="rigid"}']
_ON_MUJOCO = {"rigid": _RIGID, "mujoco": _RIGID}


@pytest.mark.slow
@pytest.mark.parametrize("name", BUILTINS)
def test_every_builtin_scenario_agrees_on_mujoco(name):
    runs = {engine: simulate(build_experiment(Scenario.load(
        name, [f"plant.engine={engine}", *_ON_MUJOCO[engine]])), analyse=False)
        for engine in ("rigid", "mujoco")}
    _agree(runs["rigid"], runs["mujoco"])
    assert float(runs["mujoco"].arrays["penetration"].max()) < 1e-4


def test_a_compliant_wall_on_mujoco_is_refused_not_ignored():
    from vsc_force.scenarios.experiment import build_experiment
    from vsc_force.scenarios.schema import Scenario

    with pytest.raises(ScenarioError) as err:
        build_experiment(Scenario.load("ums2_realistic", ["plant.engine=mujoco"]))
    assert "plant.contact.kind" in str(err.value) and "rigid" in str(err.value)
