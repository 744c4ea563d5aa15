"""The command line for a robot of one's own: pose, run --figures, one-line refusals."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from vsc_force import cli
from vsc_force.model.robot import Robot


def test_pose_prints_the_contact_frame_at_initial_q(capsys):
    assert cli.main(["pose", "panda_tilted_plane"]) == 0
    out = capsys.readouterr().out
    q = np.array([0.1, -0.25, -0.1, -2.2, 0.0, 1.95, 0.785])  # the scenario's initial.q
    robot = Robot.load("panda")
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, robot.configuration(dict(zip(
        [f"panda_joint{i}" for i in range(1, 8)], q, strict=True))))
    M = data.oMf[robot.model.getFrameId("panda_hand_tcp")]
    line = next(x for x in out.splitlines() if "position =" in x)
    got = np.array(eval(line.split("=")[1].split("#")[0]))
    assert np.allclose(got, M.translation, atol=1e-6)
    z = next(x for x in out.splitlines() if "z axis =" in x)
    assert np.allclose(eval(z.split("=")[1]), M.rotation[:, 2], atol=1e-6)


@pytest.mark.slow
def test_run_figures_writes_the_pngs(tmp_path, capsys):
    pytest.importorskip("matplotlib")
    out = tmp_path / "r"
    assert cli.main(["run", "ums2_paper", "--set", "duration=0.1", "--set",
                     "analysis.time_samples=3", "--quiet", "--figures", "--out", str(out)]) == 0
    pngs = sorted(p.name for p in out.glob("*.png"))
    assert len(pngs) == 5 and "wrote 5 figures" in capsys.readouterr().out


@pytest.mark.parametrize("argv, words", [
    (["view", "ums2_paper", "--speed", "fast"], ["vsc-force view: error:", "'fast'"]),
    (["run"], ["vsc-force run: error:", "scenario"]),
    ([], ["vsc-force: error:", "COMMAND"]),
    (["run", "ums2_paper", "--set", 'robot.locked_joints=["lift"]'],
     ["robot.locked_joints", "nv - m = 0"]),
])
def test_refusals_are_one_line_with_exit_2(capsys, argv, words):
    with pytest.raises(SystemExit) if argv in ([], ["run"]) or "--speed" in argv \
            else _NoExit() as caught:
        code = cli.main(argv)
    code = caught.value.code if hasattr(caught, "value") else code
    err = capsys.readouterr().err.strip()
    assert code == 2 and "\n" not in err and "Traceback" not in err, err
    assert all(w in err for w in words), err


class _NoExit:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


def test_a_malformed_urdf_is_one_line(tmp_path, capfd):
    bad = tmp_path / "bad.urdf"
    bad.write_text('<robot name="x"><link name="a"/><joint name="j" type="revolute">'
                   '<parent link="a"/><child link="b"/></joint></robot>')
    assert cli.main(["check", "ums2_paper", "--set", f'robot.model="{bad}"']) == 2
    err = capfd.readouterr().err.strip()
    assert "\n" not in err, err
    assert "does not specify limits" in err and err.startswith("vsc-force: error: robot.model")
