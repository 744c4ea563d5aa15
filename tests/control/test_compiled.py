"""The compiled controller step (vsc_force.kernels) against the literal Eqs. (21)-(25).

Every configuration is run through two controllers built alike, the compiled one and the
numpy one (``jit=False``), on the same sequence of samples; each torque must match
``reference_torque`` within 1e-10 (relative to max(1, |τ|)), and the logs must agree.
The compiled tests skip without numba; the fallback tests always run.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from support.cases import CASES, SURFACE_KINDS, coordinates_for, random_configuration
from support.vsc_reference import reference_torque

from vsc_force import (
    ConstraintCoordinates,
    Cylinder,
    ForceSelection,
    JointCoordinate,
    Plane,
    PositionCoordinate,
    Robot,
    RpyCoordinate,
    Sphere,
    SurfaceStack,
)
from vsc_force.control.bounds import RobustBounds
from vsc_force.control.controller import Gains, VscController
from vsc_force.exceptions import InvalidInput, InvalidSurface
from vsc_force.kernels.jit import NO_JIT_VARIABLE, jit_available
from vsc_force.model.chains import chain_axes, chain_start, chain_urdf
from vsc_force.model.trajectories import Circle, Constant, Cosine, MinimumJerk, Table, Trajectory

BOUNDS = RobustBounds(delta_M=2.0, delta_C=0.3, delta_g=5.0, delta_B=0.2, delta_F=3.0,
                      gamma=0.2)
KINDS = ("vsc", "nominal", "none")
TOL = 1e-10
N_SAMPLES = 8
TS = 0.00125

needs_numba = pytest.mark.skipif(not jit_available()[0],
                                 reason=f"compiled step unavailable: {jit_available()[1]}")


@pytest.fixture(autouse=True)
def _jit_allowed(monkeypatch):
    monkeypatch.delenv(NO_JIT_VARIABLE, raising=False)


# ---------------------------------------------------------------------------- helpers
def controllers(coords: ConstraintCoordinates, q0, kind="vsc", selection=None,
                position=None, force=None, boundary_layer=0.05):
    """(compiled, numpy) controllers with the same models, gains and trajectories."""
    m, nv = coords.m, coords.nv
    st = coords.evaluate(q0, np.zeros(nv), check=False)
    gains = Gains.build(m, nv, 0.2, np.linspace(10.0, 20.0, nv - m), np.linspace(4, 6, nv),
                        0.5, boundary_layer)
    position = position or Cosine(st.r[m:], 0.01, 1.3, 0.2)
    force = force or Cosine(np.full(m, 20.0), 5.0, 2.0)
    selection = selection or ForceSelection(kind="normal")
    args = (coords, selection, gains, BOUNDS, position, force, kind)
    return VscController(*args, jit=True), VscController(*args, jit=False)


def samples(robot: Robot, q0, m: int, seed: int, n: int = N_SAMPLES, spread: float = 0.03):
    """n (t, q, v, f) near q0 at the controller's sample times."""
    rng = np.random.default_rng(seed)
    return [(k * TS, robot.integrate(q0, spread * rng.normal(size=robot.nv)),
             0.4 * rng.normal(size=robot.nv), rng.uniform(5.0, 40.0, size=m))
            for k in range(n)]


def check_against_reference(fast: VscController, slow: VscController, states) -> None:
    """Both paths on the same samples: τ against the literal equations, logs alike."""
    assert fast.path == "compiled", fast.jit_reason
    assert slow.path == "numpy"
    for t, q, v, f in states:
        tau = fast.step(t, q, v, f)
        tau_np = slow.step(t, q, v, f)
        ref = reference_torque(fast, t, q, v, f, integral=fast.integral)
        scale = max(1.0, float(np.abs(ref).max()))
        assert np.max(np.abs(tau - ref)) <= TOL * scale, (t, tau, ref)
        assert np.max(np.abs(tau_np - ref)) <= TOL * scale
        assert np.allclose(fast.integral, slow.integral, rtol=1e-12, atol=1e-14)
        lf, ls = fast.log, slow.log
        for name in ("r_p", "r_pd", "e_p", "e_f", "f_d", "s", "phi_hat"):
            a, b = getattr(lf, name), getattr(ls, name)
            assert a.shape == b.shape, name
            assert np.allclose(a, b, rtol=1e-10, atol=1e-10), (name, a, b)
        assert lf.eps == pytest.approx(ls.eps, rel=1e-10, abs=1e-12)
        if fast.kind == "none":
            assert not np.any(tau)


def case_controllers(request, case, kind_surface, kind, seed):
    """Controllers for a conftest case with surfaces of a kind through p(q0)."""
    robot = request.getfixturevalue(case.robot)
    rng = np.random.default_rng(seed)
    for k in range(200):
        q0 = random_configuration(robot, 7_000 + seed * 100 + k)
        coords = coordinates_for(robot, case, q0, kind_surface, rng)
        st = coords.evaluate(q0, np.zeros(robot.nv), check=False)
        if coords.condition_number(st) < 1e4:
            break
    return robot, q0, controllers(coords, q0, kind)


# ---------------------------------------------------------------------------- the arms
# The UMS-2 has nv = 2: m = 2 would leave no Psi, so that pair is not generated.
CASE_SURFACES = [(c, s) for c in CASES for s in SURFACE_KINDS
                 if not (c.planar and s == "two-planes")]


@needs_numba
@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize(("case", "surface"), CASE_SURFACES,
                         ids=[f"{c.id}-{s}" for c, s in CASE_SURFACES])
def test_arms_match_the_literal_equations(request, case, surface, kind):
    """UMS-2, Panda, UR5, Kinova; planes, spheres, cylinders, m = 2; all three kinds."""
    seed = CASES.index(case) * 10 + SURFACE_KINDS.index(surface)
    robot, q0, (fast, slow) = case_controllers(request, case, surface, kind, seed)
    check_against_reference(fast, slow, samples(robot, q0, fast.m, seed))


@needs_numba
@pytest.mark.parametrize(("kind", "boundary_layer"),
                         [(k, 0.05) for k in KINDS] + [("vsc", 50.0)])
def test_panda_rpy_with_reference_other_frame_and_direction_selection(panda, kind,
                                                                      boundary_layer):
    """RPY relative to a reference (tool down), RPY of a second frame, T from directions.

    With Δ = 50, ‖s‖ stays inside the boundary layer (the s/Δ branch of Remark 6).
    """
    q0 = panda.configuration({"panda_joint2": 0.3, "panda_joint4": -2.0,
                              "panda_joint6": 2.2, "panda_joint7": 0.8})
    p = panda.frame_position(q0, "panda_hand_tcp")
    surfaces = SurfaceStack([Sphere(p + np.array([0.02, -0.01, -0.3]), 0.3),
                             Plane(p, [0.0, 1.0, 0.2])])
    down = [np.pi, 0.0, 0.0]
    psi = [PositionCoordinate([1.0, 0.0, 0.0], origin=p, scale=0.7),
           RpyCoordinate("roll", reference=down, scale=0.3),
           RpyCoordinate("pitch", reference=down), RpyCoordinate("yaw", reference=down),
           RpyCoordinate("yaw", frame="panda_link4", scale=0.5)]
    coords = ConstraintCoordinates(panda, "panda_hand_tcp", surfaces, psi)
    selection = ForceSelection.along([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
    fast, slow = controllers(coords, q0, kind, selection=selection,
                             boundary_layer=boundary_layer)
    check_against_reference(fast, slow, samples(panda, q0, 2, seed=3))
    inside = np.linalg.norm(fast.log.s) <= boundary_layer
    assert inside == (boundary_layer > 1.0)


@needs_numba
def test_m3_leaves_only_orientation_and_joint(panda):
    q0 = panda.configuration({"panda_joint2": 0.3, "panda_joint4": -2.0,
                              "panda_joint6": 2.2})
    p = panda.frame_position(q0, "panda_hand_tcp")
    surfaces = SurfaceStack([Plane(p, [0, 0, -1.0]), Plane(p, [1.0, 0, 0]),
                             Cylinder(p - np.array([0, 0.4, 0]), [0, 0, 1.0], 0.4)])
    psi = [RpyCoordinate(a) for a in ("roll", "pitch", "yaw")] + [
        JointCoordinate("panda_joint3")]
    fast, slow = controllers(ConstraintCoordinates(panda, "panda_hand_tcp", surfaces, psi),
                             q0)
    check_against_reference(fast, slow, samples(panda, q0, 3, seed=4, spread=0.01))


@needs_numba
@pytest.mark.parametrize("kind", KINDS)
def test_kinova_continuous_joints(kinova, kind):
    """Joint components of continuous joints (nq = 2 each): ψ = atan2(sin, cos)."""
    q0 = kinova.configuration({"j2s6s200_joint_1": -1.54, "j2s6s200_joint_2": 3.77,
                               "j2s6s200_joint_3": 0.77, "j2s6s200_joint_4": -3.11,
                               "j2s6s200_joint_5": 4.57, "j2s6s200_joint_6": 0.3})
    frame = "j2s6s200_end_effector"
    p = kinova.frame_position(q0, frame)
    psi = [PositionCoordinate([1.0, 0, 0]), PositionCoordinate([0, 1.0, 0]),
           JointCoordinate("j2s6s200_joint_4", scale=0.2),
           JointCoordinate("j2s6s200_joint_5"), JointCoordinate("j2s6s200_joint_6")]
    coords = ConstraintCoordinates(kinova, frame, [Plane(p, [0, 0, -1.0])], psi)
    fast, slow = controllers(coords, q0, kind)
    check_against_reference(fast, slow, samples(kinova, q0, 1, seed=5))


@needs_numba
@pytest.mark.parametrize("nv", [2, 4, 8, 16, 32])
def test_generated_chains(tmp_path, nv):
    path = tmp_path / f"chain{nv}.urdf"
    path.write_text(chain_urdf(nv))
    robot = Robot.load(path)
    assert robot.nv == nv and len(chain_axes(nv)) == nv
    q0 = robot.configuration(chain_start(nv))
    p = robot.frame_position(q0, "tip")
    if nv == 2:
        psi = [PositionCoordinate([1.0, 0, 0])]
        surfaces = [Sphere(p - np.array([0, 0, 0.5]), 0.5)]
    else:
        psi = [PositionCoordinate([1.0, 0, 0]), PositionCoordinate([0, 1.0, 0])]
        if nv >= 6:
            psi += [RpyCoordinate(a, reference=[np.pi, 0.2, 0.1]) for a in
                    ("roll", "pitch", "yaw")]
        psi += [JointCoordinate(f"j{i}") for i in range(2, 2 + nv - 1 - len(psi))]
        surfaces = [Plane(p, [0.1, 0, -1.0])]
    coords = ConstraintCoordinates(robot, "tip", surfaces, psi)
    fast, slow = controllers(coords, q0)
    check_against_reference(fast, slow, samples(robot, q0, 1, seed=nv, spread=0.01))


# ---------------------------------------------------------------------------- trajectories
@pytest.fixture
def stroke_table(tmp_path) -> Table:
    path = tmp_path / "stroke.csv"
    t = np.linspace(0.0, 1.0, 9)
    rows = ["t,a,b"] + [f"{x},{np.sin(3 * x)},{x ** 2}" for x in t]
    path.write_text("\n".join(rows) + "\n")
    return Table(path, dim=2)


class _Ramp(Trajectory):
    """A trajectory the kernel does not know: evaluated in Python at each step."""

    def __init__(self, start):
        self.start = np.asarray(start, dtype=float)
        self.dim = self.start.size

    def __call__(self, t):
        return self.start + 0.01 * t, np.full(self.dim, 0.01), np.zeros(self.dim)


@needs_numba
def test_trajectory_kernel_matches_python(stroke_table):
    from vsc_force.kernels import layout, step_kernels
    from vsc_force.kernels import trajectory_kernels as kernels
    from vsc_force.kernels.packing import _trajectory

    step_kernels.ensure_compiled()

    trajectories = [
        Cosine([0.1, -0.2], [0.3, 0.1], [1.0, 2.5], [0.0, 0.4]),
        Constant([1.0, 2.0, 3.0]),
        Circle([0.1, 0.2, 0.3], 0.05, 4.0, axes=(2, 0), phase=0.3, ramp=1.0),
        Circle([0.0, 0.0], 0.05, 2.0),
        MinimumJerk([0.0, 1.0], [0.5, -1.0], 2.0, t0=0.5),
        stroke_table,
        stroke_table.shifted([1.0, -1.0]).shifted([0.5, 0.5]),
        Circle([0.0, 0.0], 0.05, 2.0, ramp=0.5).shifted([0.2, 0.3]),
    ]
    times = [-0.1, 0.0, 0.125, 0.25, 0.3, 0.5, 0.77, 1.0, 1.3, 2.5, 3.0]
    for traj in trajectories:
        ints, floats = _trajectory(traj)
        assert ints[0] != layout.TRAJ_EXTERNAL
        ipar = np.array([7, *ints], dtype=np.int64)  # the record at an offset
        fpar = np.array([0.0, 0.0, *floats])
        out = np.zeros((3, traj.dim))
        for t in times:
            if t < 0 and isinstance(traj, Circle) and traj.ramp == 0:
                continue  # Circle.angle divides by the zero ramp there (ZeroDivisionError)
            kernels.trajectory(t, ipar, fpar, 1, 2, out[0], out[1], out[2])
            for got, want in zip(out, traj(t), strict=True):
                assert np.allclose(got, want, rtol=1e-12, atol=1e-12), (traj, t, got, want)


@needs_numba
def test_table_circle_minimum_jerk_and_python_trajectories_in_the_step(panda, tmp_path):
    q0 = panda.configuration({"panda_joint2": 0.3, "panda_joint4": -2.0,
                              "panda_joint6": 2.2})
    p = panda.frame_position(q0, "panda_hand_tcp")
    psi = [PositionCoordinate([1.0, 0, 0]), PositionCoordinate([0, 1.0, 0])] + [
        RpyCoordinate(a) for a in ("roll", "pitch", "yaw")] + [
        JointCoordinate("panda_joint3")]
    coords = ConstraintCoordinates(panda, "panda_hand_tcp", [Plane(p, [0, 0, -1.0])], psi)
    r0 = coords.evaluate(q0, np.zeros(7)).r[1:]
    for position in (Circle(r0, 0.05, 0.02, ramp=0.004),
                     MinimumJerk(r0, r0 + 0.01, 0.006, t0=0.002), _Ramp(r0)):
        fast, slow = controllers(coords, q0, position=position, force=Constant([15.0]))
        assert fast.path == "compiled"
        check_against_reference(fast, slow, samples(panda, q0, 1, seed=6))
    tt = np.linspace(0.0, 0.01, 6)
    values = r0 + 0.01 * np.sin(300 * tt)[:, None]
    path = tmp_path / "psi.csv"
    path.write_text("t,a,b,c,d,e,f\n" + "\n".join(
        ",".join(f"{x:.17g}" for x in (t, *row)) for t, row in zip(tt, values, strict=True)))
    fast, slow = controllers(coords, q0, position=Table(path, dim=6), force=_Ramp([15.0]))
    check_against_reference(fast, slow, samples(panda, q0, 1, seed=7, n=10))


# ---------------------------------------------------------------------------- behaviour
@needs_numba
def test_state_reset_log_and_inputs(ums2):
    coords = ConstraintCoordinates(ums2, "tool", [Plane([0, 0, 0], [1, -0.1, 0])],
                                   [PositionCoordinate([0, 1, 0])])
    fast, slow = controllers(coords, np.zeros(2), selection=ForceSelection.along([1, 0, 0]))
    assert fast.log is None
    q, v = np.array([0.1, 0.01]), np.array([0.2, -0.1])
    tau = fast.step(0.0, q, v, np.array([30.0]))
    log = fast.log
    again = fast.step(TS, q, v, np.array([35.0]))
    assert tau is not again and not np.shares_memory(tau, again)
    assert fast.log is not log and log.e_f[0] == pytest.approx(30.0 - 25.0)
    assert fast.integral[0] == pytest.approx(0.5 * TS * ((30.0 - 25.0) + fast.log.e_f[0]))
    # Lists, scalars, integers and strided arrays are converted, as by the numpy path.
    strided = np.array([[0.1, 9.0], [0.01, 9.0]])[:, 0]
    for args in ((2 * TS, [0.1, 0.01], [0.2, -0.1], 31.0),
                 (3, strided, np.array([0, 0]), [31])):
        slow.reset()
        fast.reset()
        arrays = (float(args[0]), *(np.asarray(x, dtype=float).reshape(-1) for x in args[1:]))
        assert np.allclose(fast.step(*args), slow.step(*arrays), rtol=1e-12, atol=1e-12)
    fast.reset()
    assert fast.log is None and not np.any(fast.integral)
    with pytest.raises(InvalidInput, match="m = 1"):
        fast.step(0.0, q, v, np.array([1.0, 2.0]))
    with pytest.raises(InvalidInput, match=r"q \(nq = 2\) must have length 2"):
        fast.step(0.0, np.zeros(3), v, np.array([1.0]))
    with pytest.raises(AttributeError):
        fast.kind = "nominal"


@needs_numba
def test_sphere_centre_raises_like_the_numpy_path(ums2):
    q = np.array([0.1, 0.2])
    p = ums2.frame_position(q, "tool")
    coords = ConstraintCoordinates(ums2, "tool", [Sphere(p, 0.3)],
                                   [PositionCoordinate([0, 1, 0])])
    fast, slow = controllers(coords, np.zeros(2))
    for ctrl in (fast, slow):
        with pytest.raises(InvalidSurface, match="centre"):
            ctrl.step(0.0, q, np.zeros(2), np.array([10.0]))


def test_unsupported_surface_falls_back(ums2):
    class Wall(Plane):
        pass

    coords = ConstraintCoordinates(ums2, "tool", [Wall([0, 0, 0], [1, 0, 0])],
                                   [PositionCoordinate([0, 1, 0])])
    gains = Gains.build(1, 2, 0.1, 20.0, 10.0, 1.0, 0.1)
    ctrl = VscController(coords, ForceSelection.along([1, 0, 0]), gains, BOUNDS,
                         Cosine([0.3], [-0.3], 1.0), Constant([30.0]))
    assert ctrl.path == "numpy"
    if jit_available()[0]:
        assert "Wall" in ctrl.jit_reason
        with pytest.raises(InvalidInput, match="unavailable"):
            VscController(coords, ForceSelection.along([1, 0, 0]), gains, BOUNDS,
                          Cosine([0.3], [-0.3], 1.0), Constant([30.0]), jit=True)
    q, v, f = np.array([0.1, 0.0]), np.array([0.1, 0.2]), np.array([25.0])
    tau = ctrl.step(0.0, q, v, f)
    assert np.allclose(tau, reference_torque(ctrl, 0.0, q, v, f), rtol=1e-10, atol=1e-10)


# ---------------------------------------------------------------------------- no numba
def _ums2_controller(**kwargs):
    robot = Robot.load("ums2", gravity=[0, -9.8, 0])
    coords = ConstraintCoordinates(robot, "tool", [Plane([0, 0, 0], [1, -0.1, 0])],
                                   [PositionCoordinate([0, 1, 0])])
    gains = Gains.build(1, 2, 0.1, 20.0, 10.0, 1.0, 0.1)
    return VscController(coords, ForceSelection.along([1, 0, 0]), gains, BOUNDS,
                         Cosine([0.3], [-0.3], 1.0), Cosine([30.0], [10.0], np.pi), **kwargs)


def _run_and_compare(ctrl):
    rng = np.random.default_rng(9)
    for k in range(10):
        q, v, f = rng.uniform(-0.3, 0.3, 2), rng.normal(size=2), rng.uniform(10, 50, 1)
        tau = ctrl.step(k * TS, q, v, f)
        ref = reference_torque(ctrl, k * TS, q, v, f, integral=ctrl.integral)
        assert np.max(np.abs(tau - ref)) <= TOL * max(1.0, float(np.abs(ref).max()))


def test_environment_variable_selects_the_numpy_path(monkeypatch):
    monkeypatch.setenv(NO_JIT_VARIABLE, "1")
    ctrl = _ums2_controller()
    assert ctrl.path == "numpy" and NO_JIT_VARIABLE in ctrl.jit_reason
    _run_and_compare(ctrl)
    with pytest.raises(InvalidInput, match=NO_JIT_VARIABLE):
        _ums2_controller(jit=True)
    monkeypatch.setenv(NO_JIT_VARIABLE, "0")
    assert jit_available()[1] != f"{NO_JIT_VARIABLE} is set"


def test_numba_not_importable_selects_the_numpy_path(monkeypatch):
    monkeypatch.setitem(sys.modules, "numba", None)  # what a missing package looks like
    ok, reason = jit_available()
    assert not ok and "numba is not installed" in reason
    ctrl = _ums2_controller()
    assert ctrl.path == "numpy" and "numba" in ctrl.jit_reason
    _run_and_compare(ctrl)


def test_package_imports_and_runs_without_numba():
    """A fresh interpreter where numba cannot be imported: import, simulate, no numba."""
    script = textwrap.dedent("""
        import sys
        sys.modules["numba"] = None
        import numpy as np
        import vsc_force as vf
        from vsc_force.scenarios.experiment import build_experiment
        ex = build_experiment(vf.Scenario.load("ums2_paper"))
        assert ex.controller.path == "numpy", ex.controller.jit_reason
        res = vf.simulate(ex, duration=0.01, analyse=False)
        assert np.all(np.isfinite(res.arrays["tau"]))
        print("ok", ex.controller.jit_reason)
    """)
    env = {k: v for k, v in os.environ.items() if k != NO_JIT_VARIABLE}
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         env=env, cwd=Path(__file__).parent, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith("ok numba is not installed")


@needs_numba
def test_matrix_to_rpy_matches_pinocchio():
    from vsc_force.kernels import step_kernels as kernels

    rng = np.random.default_rng(0)
    rotations = [pin.rpy.rpyToMatrix(rng.uniform(-4, 4, 3)) for _ in range(500)]
    rotations += [np.eye(3), np.diag([1.0, -1, -1]), np.diag([-1.0, -1, 1]),
                  pin.rpy.rpyToMatrix(np.array([0.3, np.pi / 2, 0.2])),
                  pin.rpy.rpyToMatrix(np.array([0.3, -np.pi / 2, -0.2]))]
    out = np.zeros(3)
    for R in rotations:
        kernels.matrix_to_rpy(np.ascontiguousarray(R), out)
        assert np.allclose(out, pin.rpy.matrixToRpy(R), atol=1e-12)


def _kept_allocations(fn, n: int):
    """Run fn(k) for k < n, keeping what it returns: the surviving allocations grouped
    by the innermost Python line that made them, {(file, line, source): (bytes, blocks)}."""
    import linecache
    import tracemalloc

    kept = [None] * n
    tracemalloc.start(25)
    before = tracemalloc.take_snapshot()
    for k in range(n):
        kept[k] = fn(k)
    after = tracemalloc.take_snapshot()
    tracemalloc.stop()
    groups: dict[tuple[str, int, str], tuple[int, int]] = {}
    for stat in after.compare_to(before, "traceback"):
        if stat.size_diff <= 0:
            continue
        frame = stat.traceback[-1] if len(stat.traceback) else None
        if frame is None or frame.filename == tracemalloc.__file__:
            continue
        source = linecache.getline(frame.filename, frame.lineno).strip()
        key = (frame.filename, frame.lineno, source)
        size, count = groups.get(key, (0, 0))
        groups[key] = (size + stat.size_diff, count + stat.count_diff)
    del kept
    return groups


@needs_numba
def test_step_allocates_only_tau(panda):
    """Per step the compiled path keeps the returned τ and nothing else of its own.

    The allowance is what n steps may leave behind, measured here: n copies of τ (numpy's
    object and buffer, whatever their size on this numpy and platform), against what
    survives n steps whose τ are all kept. Allocations made inside Pinocchio/eigenpy calls
    (lines calling ``pin.``) are theirs, not the step's.
    """
    q0 = panda.configuration({"panda_joint2": 0.3, "panda_joint4": -2.0,
                              "panda_joint6": 2.2})
    p = panda.frame_position(q0, "panda_hand_tcp")
    psi = [PositionCoordinate([1.0, 0, 0]), PositionCoordinate([0, 1.0, 0])] + [
        RpyCoordinate(a) for a in ("roll", "pitch", "yaw")] + [
        JointCoordinate("panda_joint3")]
    coords = ConstraintCoordinates(panda, "panda_hand_tcp", [Sphere(p - [0, 0, 0.3], 0.3)],
                                   psi)
    fast, slow = controllers(coords, q0)
    states = samples(panda, q0, 1, seed=11, n=60)
    for s in states[:10]:
        fast.step(*s)
        slow.step(*s)
    n = 50
    tau = fast.step(*states[10])
    allowed = _kept_allocations(lambda k: tau.copy(), n)
    size = max(v[0] for v in allowed.values())            # the copies' line
    assert size >= n * tau.nbytes
    groups = _kept_allocations(lambda k: fast.step(*states[10 + k]), n)
    ours = {key: value for key, value in groups.items()
            if "vsc_force" in key[0] and "pin." not in key[2]}
    assert len(ours) == 1, ours                           # made at one line, the step's
    (our_size, _), = ours.values()
    assert n * tau.nbytes <= our_size <= size, (ours, size)   # n τ arrays, no more
    slow_groups = _kept_allocations(lambda k: slow.step(*states[10 + k]), n)
    slow_ours = sum(v[0] for key, v in slow_groups.items() if "vsc_force" in key[0])
    assert slow_ours > size  # the numpy path keeps more (its log) than τ
