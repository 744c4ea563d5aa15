"""Arms on uncertain surfaces: the built-in arm scenarios, the default Ψ, the surface
motion keys, and one-line errors for bad arm input.

The four built-in arm scenarios run through ``vsc-force run`` for their full duration
(about 3-7 s of simulation each) and must meet the acceptance of docs/arms.md: contact
kept, the tool on the true surface (|Φ| ≤ 1e-6), after reaching every Ψ error ≤ 2 mm and
an rms force error ≤ 5 % of the mean desired force.
"""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest

from vsc_force import Plane, Scenario, Sphere, SurfaceStack, build_experiment
from vsc_force.cli import main
from vsc_force.exceptions import InvalidCoordinates, InvalidSurface
from vsc_force.model.coordinates import ConstraintCoordinates
from vsc_force.model.default_psi import default_coordinates
from vsc_force.model.surfaces import rotation_about, surface_from_spec
from vsc_force.model.trajectories import Circle
from vsc_force.scenarios.schema import builtin_names

ARMS = ("panda_tilted_plane", "ur5_sphere", "kinova_plane", "panda_groove")
NV = {"panda_tilted_plane": 7, "ur5_sphere": 6, "kinova_plane": 6, "panda_groove": 7}
M = {"panda_tilted_plane": 1, "ur5_sphere": 1, "kinova_plane": 1, "panda_groove": 2}
# Limits after reaching: max |e_p| [m] and rms e_f [N], about 1.3x and 1.4x the values
# measured with `vsc-force run NAME` (in the comments: max |e_p| mm, rms e_f N).
LIMITS = {
    "panda_tilted_plane": (1.0e-3, 0.075),   # 0.751 mm, 0.0522 N
    "ur5_sphere": (1.0e-3, 0.17),            # 0.770 mm, 0.118 N
    "kinova_plane": (1.0e-3, 0.24),          # 0.749 mm, 0.172 N
    "panda_groove": (1.25e-3, 0.115),        # 0.953 mm, 0.0819 N
}


def fails(capsys, *argv) -> str:
    code = main(list(argv))
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert err.startswith("vsc-force: error: ") and "\n" not in err, err
    return err


class _Runs(dict):
    """``vsc-force run NAME`` (full duration) on first use: (summary.json, its folder)."""

    def __init__(self, factory):
        super().__init__()
        self.factory = factory

    def __missing__(self, name):
        folder = self.factory.mktemp(name)
        assert main(["run", name, "--quiet", "--out", str(folder)]) == 0
        self[name] = (json.loads((folder / "summary.json").read_text()), folder)
        return self[name]


@pytest.fixture(scope="module")
def summaries(tmp_path_factory):
    """The arm scenarios' full runs, each made once when a test first asks for it."""
    return _Runs(tmp_path_factory)


# CI runs the Panda's and the Kinova's full runs; the UR5's and the groove's (12-23 s
# each) run under -m slow.
_CI_ARMS = [n if n in ("panda_tilted_plane", "kinova_plane") else
            pytest.param(n, marks=pytest.mark.slow) for n in ARMS]


@pytest.fixture(scope="module")
def experiments():
    return {name: build_experiment(Scenario.load(name)) for name in ARMS}


# ---------------------------------------------------------------------------- scenarios
def test_arm_scenarios_are_built_in():
    assert set(ARMS) <= set(builtin_names())


@pytest.mark.parametrize("name", _CI_ARMS)
def test_arm_scenario_meets_acceptance(summaries, name):
    s, _ = summaries[name]
    assert s["sample_time"] == pytest.approx(0.00125)
    assert s["contact_lost"] is False
    assert not [e for e in s["events"] if e.get("kind") == "lift-off"]
    assert s["max_constraint_residual"] <= 1e-6
    assert s["reaching_time"] is not None
    max_e_p, rms_e_f = LIMITS[name]
    assert s["max_abs_position_error_after_reaching"] <= max_e_p
    assert s["rms_force_error_after_reaching"] <= rms_e_f
    assert s["rms_force_error_after_reaching"] <= 0.05 * s["mean_desired_force"]  # docs/arms.md
    assert s["min_force"] > 0.0
    # The plant is uncertain: the computed gamma of Eq. (20) is nonzero and below 1.
    assert 0.0 < s["bounds_computed"]["gamma"] < 1.0
    assert s["gamma_ok"] is True


@pytest.mark.parametrize("name", _CI_ARMS)
def test_arm_result_arrays(summaries, name):
    _, folder = summaries[name]
    with np.load(folder / "result.npz") as npz:
        assert npz["e_p"].shape[1] == NV[name] - M[name]
        assert npz["f"].shape[1] == M[name]
        assert np.all(np.isfinite(npz["tau"]))


# CI checks the Panda's report; the other arms' (about 8 s each) run under -m slow.
@pytest.mark.parametrize("name", [n if n == "panda_tilted_plane" else
                                  pytest.param(n, marks=pytest.mark.slow) for n in ARMS])
def test_arm_check_reports_bounds(tmp_path, capsys, name):
    path = tmp_path / "check.json"
    assert main(["check", name, "--json", str(path)]) == 0
    out = capsys.readouterr().out
    assert "Eq. (20)" in out and "Theorem 2" in out and "worst condition number" in out
    d = json.loads(path.read_text())
    computed = d["bounds_computed"]
    for key in ("delta_M", "delta_C", "delta_g", "delta_B", "delta_F", "gamma"):
        assert np.isfinite(computed[key]) and computed[key] >= 0.0
    assert 0.0 < computed["gamma"] < 1.0 and d["gamma_ok"]
    assert d["bounds_configured"] is None          # computed from [uncertainty]
    assert d["analysis"]["world_samples"] > 2
    assert len(d["coordinates"]) == NV[name]
    assert d["analysis"]["worst_condition"] < 1e3
    assert not d["warnings"]
    assert d["contact_certificate"]["c6"] is not None


def test_vsc_beats_nominal_on_kinova(tmp_path):
    out = {}
    for kind in ("vsc", "nominal"):
        folder = tmp_path / kind
        assert main(["run", "kinova_plane", "--quiet", "--out", str(folder), "--set",
                     f"controller.kind={kind}", "--set", "duration=1.5"]) == 0
        out[kind] = json.loads((folder / "summary.json").read_text())
    assert out["nominal"]["max_abs_position_error"] > 5 * out["vsc"]["max_abs_position_error"]
    assert out["nominal"]["rms_force_error"] > out["vsc"]["rms_force_error"]


def test_condition_warning_names_where(capsys):
    assert main(["check", "panda_groove", "--set", "analysis.warn_condition=5"]) == 0
    out = capsys.readouterr().out
    line = next(x for x in out.splitlines() if x.startswith("warning: J_q is close"))
    assert "worst condition number" in line and "t = " in line and "contact point" in line


# ---------------------------------------------------------------------------- default Ψ
def test_default_psi_of_the_panda(experiments):
    ex = experiments["panda_tilted_plane"]
    labels = ex.coordinates_hat.labels()
    assert labels[0] == "phi_0"
    assert labels[1:3] == ["position along [1.0, 0.0, 0.0]", "position along [0.0, 1.0, 0.0]"]
    assert [lab.split(" x ")[1] for lab in labels[3:6]] == [
        "roll of contact frame", "pitch of contact frame", "yaw of contact frame"]
    assert labels[6].endswith("joint panda_joint1")
    # The RPY reference is the tool's start orientation: the angles start at zero.
    st = ex.coordinates_hat.evaluate(ex.q0, np.zeros(7))
    assert np.allclose(st.r[3:6], 0.0, atol=1e-9)
    # Inertia scaling: every Ψ component has the same effective inertia at the guess.
    q_guess = ex.robot_hat.configuration(ex.scenario.data["initial"]["q"])
    st = ex.coordinates_hat.evaluate(q_guess, np.zeros(7))
    m_eff = 1.0 / np.diag(st.Jq @ np.linalg.solve(st.terms.M, st.Jq.T))
    assert np.allclose(m_eff[3:], np.mean(m_eff[1:3]), rtol=0.02)


def test_default_psi_of_the_groove_runs_along_the_edge(experiments):
    ex = experiments["panda_groove"]
    psi = ex.coordinates_hat.psi
    assert len(psi) == 5
    assert np.allclose(psi[0].direction, [1.0, 0.0, 0.0])
    assert [c.kind for c in psi] == ["position", "rpy", "rpy", "rpy", "joint"]


def test_default_psi_without_redundancy(experiments):
    for name in ("ur5_sphere", "kinova_plane"):
        kinds = [c.kind for c in experiments[name].coordinates_hat.psi]
        assert kinds == ["position", "position", "rpy", "rpy", "rpy"], name
    kinova = experiments["kinova_plane"].robot
    assert (kinova.nq, kinova.nv) == (9, 6)


def test_default_psi_options(panda):
    q = panda.configuration({"panda_joint2": -0.25, "panda_joint4": -2.2,
                             "panda_joint6": 1.95, "panda_joint7": 0.785, "panda_joint3": -0.1})
    table = SurfaceStack([Plane([0.4, 0.0, 0.38], [0.0, 0.0, -1.0])])
    psi = default_coordinates(panda, "panda_hand_tcp", table, q, tangent=[1.0, 1.0, 0.3],
                              redundant_joints=["panda_joint3"], scaling="none")
    assert np.allclose(psi[0].direction, np.array([1.0, 1.0, 0.0]) / np.sqrt(2))
    # (t1, t2, outward normal) is right-handed: the outward normal is +z.
    assert np.allclose(np.cross(psi[0].direction, psi[1].direction), [0.0, 0.0, 1.0])
    assert psi[-1].joint == "panda_joint3" and all(c.scale == 1.0 for c in psi)
    coords = ConstraintCoordinates(panda, "panda_hand_tcp", table, psi)
    assert coords.condition_number(coords.evaluate(q, np.zeros(7))) < 1e3
    with pytest.raises(InvalidCoordinates, match="valid scalings"):
        default_coordinates(panda, "panda_hand_tcp", table, q, scaling="metric")
    with pytest.raises(InvalidCoordinates, match="along the surface normal"):
        default_coordinates(panda, "panda_hand_tcp", table, q, tangent=[0.0, 0.0, 2.0])


def test_scaled_component_matches_finite_differences(panda):
    q = panda.configuration({"panda_joint2": -0.25, "panda_joint4": -2.2,
                             "panda_joint6": 1.95, "panda_joint7": 0.785})
    table = SurfaceStack([Plane([0.4, 0.0, 0.38], [0.0, 0.0, -1.0])])
    psi = default_coordinates(panda, "panda_hand_tcp", table, q)
    coords = ConstraintCoordinates(panda, "panda_hand_tcp", table, psi)
    rng = np.random.default_rng(3)
    v = rng.normal(size=7)
    st = coords.evaluate(q, v)
    h = 1e-6
    r_plus = coords.value(panda.integrate(q, h * v))
    r_minus = coords.value(panda.integrate(q, -h * v))
    assert np.allclose((r_plus - r_minus) / (2 * h), st.r_dot, atol=1e-6)
    dJ = (coords.evaluate(panda.integrate(q, h * v), v).Jq
          - coords.evaluate(panda.integrate(q, -h * v), v).Jq) / (2 * h)
    assert np.allclose(dJ, st.dJq, atol=1e-5)


def test_default_psi_needs_six_joints(capsys):
    err = fails(capsys, "check", "ums2_paper", "--set", "controller.coordinates=default")
    assert "nv >= 6" in err and "nv = 2" in err


# ---------------------------------------------------------------------------- surfaces
def test_tilt_and_shift_keys():
    tilted = surface_from_spec({"kind": "plane", "point": [0.0, 0.0, 0.0],
                                "normal": [0.0, 0.0, -2.0], "tilt": 8.0,
                                "tilt_axis": [1.0, 0.0, 0.0]})
    assert np.allclose(tilted.normal, 2.0 * np.array([0.0, np.sin(np.radians(8)),
                                                      -np.cos(np.radians(8))]))
    shifted = surface_from_spec({"kind": "plane", "point": [0.0, 0.0, 0.0],
                                 "normal": [0.0, 0.0, -2.0], "shift": 0.01})
    assert np.allclose(shifted.point, [0.0, 0.0, -0.01])
    ball = surface_from_spec({"kind": "sphere", "center": [1.0, 0.0, 0.0], "radius": 0.3,
                              "shift": [0.0, 0.01, 0.0], "tilt": 30.0})
    assert isinstance(ball, Sphere) and np.allclose(ball.center, [1.0, 0.01, 0.0])
    tube = surface_from_spec({"kind": "cylinder", "point": [0, 0, 0], "axis": [1, 0, 0],
                              "radius": 0.1, "tilt": 90.0, "tilt_axis": [0, 0, 1],
                              "shift": 0.5, "shift_direction": [0, 2, 0]})
    assert np.allclose(tube.axis, [0.0, 1.0, 0.0]) and np.allclose(tube.point, [0, 0.5, 0])
    R = rotation_about([0.0, 1.0, 0.0], 5.0)
    assert np.allclose(R @ R.T, np.eye(3)) and np.isclose(np.linalg.det(R), 1.0)
    with pytest.raises(InvalidSurface, match="shift_direction"):
        surface_from_spec({"kind": "plane", "point": [0, 0, 0], "normal": [0, 0, 1],
                           "shift": [0, 0, 1.0], "shift_direction": [1, 0, 0]})
    with pytest.raises(InvalidSurface, match="tilt_axis"):
        surface_from_spec({"kind": "plane", "point": [0, 0, 0], "normal": [0, 0, 1],
                           "tilt": 3.0, "tilt_axis": [0, 0, 0]})
    with pytest.raises(InvalidSurface, match="valid keys"):
        surface_from_spec({"kind": "plane", "point": [0, 0, 0], "normal": [0, 0, 1],
                           "tlit": 3.0})


def test_uncertain_tilt_without_a_plant_tilt_defaults_to_zero():
    sc = Scenario.load("kinova_plane", ["plant.surfaces.0.tilt=0.0",
                                        "uncertainty.surfaces.0.shift=[-0.005, 0.005]"])
    ex = build_experiment(sc)
    assert "surfaces.0.shift=-0.005" in " ".join(w.label for w in ex.worlds)


def test_tilt_makes_gamma_about_tan_of_the_angle(experiments):
    gamma = experiments["panda_tilted_plane"].bounds_report().bounds.gamma
    assert gamma == pytest.approx(np.tan(np.radians(8.0)), rel=0.05)


# ---------------------------------------------------------------------------- trajectories
def test_circle_ramp_starts_at_rest_and_matches_differences():
    c = Circle(0.0, radius=0.05, period=4.0, ramp=1.0, dim=6)
    x0, dx0, _ = c(0.0)
    assert np.allclose(x0[:2], [0.05, 0.0]) and np.allclose(dx0, 0.0)
    h = 1e-6
    for t in (0.3, 0.999, 1.0, 2.7):
        _, dx, ddx = c(t)
        assert np.allclose((c(t + h)[0] - c(t - h)[0]) / (2 * h), dx, atol=1e-7)
        assert np.allclose((c(t + h)[1] - c(t - h)[1]) / (2 * h), ddx, atol=1e-6)
    assert np.linalg.norm(c(2.0)[1][:2]) == pytest.approx(0.05 * 2 * np.pi / 4.0)


def test_origin_start_trajectories_begin_at_the_start(experiments):
    for name, ex in experiments.items():
        st = ex.coordinates.evaluate(ex.q0, ex.v0, check=False)
        assert np.allclose(ex.position_trajectory(0.0)[0], st.r[ex.m:], atol=1e-9), name
        assert np.allclose(st.r[: ex.m], 0.0, atol=1e-9), name        # on the true surface
        assert np.allclose(ex.v0, 0.0, atol=1e-12), name              # at rest


def test_csv_stroke_is_interpolated(experiments):
    traj = experiments["kinova_plane"].position_trajectory
    start = traj(0.0)[0]
    assert traj(3.5)[0][0] - start[0] == pytest.approx(-0.15, abs=1e-6)
    assert traj(1.75)[0][0] - start[0] == pytest.approx(-0.075, abs=1e-4)


# ---------------------------------------------------------------------------- bad input
def test_unknown_joint_in_initial_q(capsys):
    err = fails(capsys, "check", "panda_tilted_plane", "--set", "initial.q.panda_joint9=0.3")
    assert "initial.q" in err and "'panda_joint9'" in err
    assert "'panda_joint1'" in err and "'panda_joint7'" in err


def test_unknown_contact_frame(capsys):
    err = fails(capsys, "run", "ur5_sphere", "--set", "robot.contact_frame=tcp")
    assert "robot.contact_frame" in err and "unknown frame 'tcp'" in err and "'tool0'" in err


def test_wrong_number_of_psi_components(capsys):
    err = fails(capsys, "check", "panda_tilted_plane", "--set",
                'controller.coordinates=[{kind = "joint", joint = "panda_joint1"}]')
    assert "controller.coordinates" in err
    assert "nv - m = 7 - 1 = 6" in err and "nv = 7" in err and "got 1" in err


def test_wrong_number_of_redundant_joints(capsys):
    err = fails(capsys, "check", "panda_groove", "--set",
                'controller.redundant_joints=["panda_joint1", "panda_joint3"]')
    assert "nv - 6 = 1" in err and "got 2" in err


def test_default_psi_options_need_the_default(capsys):
    err = fails(capsys, "check", "ums2_paper", "--set", "controller.tangent=[1.0, 0.0, 0.0]")
    assert "controller.tangent" in err and "default Psi" in err


def test_unprojectable_initial_guess(capsys):
    err = fails(capsys, "check", "panda_tilted_plane", "--set",
                "plant.surfaces.0.point=[0.477, 0.0, -0.8]")
    assert "initial.q" in err and "cannot be projected onto the true surface" in err
    assert "starts 1.1" in err and "still" in err and "m away" in err


def test_parallel_surfaces_at_the_contact(capsys):
    err = fails(capsys, "check", "panda_groove", "--set",
                "controller.surfaces.1.normal=[0.0, 0.70710678, -0.70710678]")
    assert "controller.surfaces" in err and "parallel at the contact point" in err
    err = fails(capsys, "run", "panda_groove", "--set",
                "plant.surfaces.1.normal=[0.0, 0.70710678, -0.70710678]", "--set",
                "plant.surfaces.1.tilt=-2.5")
    assert "plant.surfaces" in err and "parallel" in err


def test_parallel_surfaces_in_the_uncertainty_box(capsys):
    err = fails(capsys, "check", "panda_groove", "--set",
                "plant.surfaces.1.normal=[0.0, 0.70710678, -0.70710678]")
    assert "uncertainty (world sample" in err and "parallel" in err


def test_csv_with_wrong_columns(tmp_path, capsys):
    table = tmp_path / "stroke.csv"
    table.write_text("t,x\n0,0\n1,0.1\n2,0.1\n")
    err = fails(capsys, "check", "kinova_plane", "--set",
                f'trajectory.position.path="{table}"')
    assert "trajectory.position" in err and "needs time plus 5 column(s)" in err
    assert "['t', 'x']" in err


def test_force_trajectory_must_be_absolute(capsys):
    err = fails(capsys, "check", "ur5_sphere", "--set", "trajectory.force.origin=start")
    assert "trajectory.force.origin" in err


def test_rpy_reference_avoids_wrapping(panda):
    # The Panda's tool points down (roll = ±π): without a reference roll wraps, with the
    # default Ψ's reference it starts at 0.
    q = panda.configuration({"panda_joint2": -0.25, "panda_joint4": -2.2,
                             "panda_joint6": 1.95, "panda_joint7": 0.785})
    R = panda.frame_placement(q, "panda_hand_tcp").rotation
    assert abs(abs(pin.rpy.matrixToRpy(R)[0]) - np.pi) < 0.05
    table = SurfaceStack([Plane([0.4, 0.0, 0.38], [0.0, 0.0, -1.0])])
    coords = ConstraintCoordinates(panda, "panda_hand_tcp", table,
                                   default_coordinates(panda, "panda_hand_tcp", table, q))
    assert np.allclose(coords.value(q)[3:6], 0.0, atol=1e-12)


@pytest.mark.slow  # about 24 s (the UR5's bounds); the hardening tests load a URDF path too
def test_robot_from_a_urdf_path(capsys):
    from pathlib import Path

    from example_robot_data.robots_loader import getModelPath

    urdf = Path(getModelPath("ur_description/urdf/ur5_robot.urdf")) / (
        "ur_description/urdf/ur5_robot.urdf")
    assert urdf.is_file()
    assert main(["check", "ur5_sphere", "--set", f'robot.model="{urdf}"']) == 0
    assert "Eq. (20)" in capsys.readouterr().out
