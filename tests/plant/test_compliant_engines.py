"""The compliant plant's two engines: compiled against numpy, energy, a spring that never pulls.

The numpy engine (plant/backends/compliant.py: CompliantReference) is the reference that
tests/plant/test_compliant.py holds to closed forms; the compiled one
(kernels/compliant_stage.py) must give the same dynamics, states and events to round-off
on every surface kind, with m = 2, friction and a disturbance.
"""

from __future__ import annotations

import importlib.util

import numpy as np
import pinocchio as pin
import pytest
from support.cases import SURFACE_KINDS, surfaces_through

from vsc_force import Plane, Robot
from vsc_force.exceptions import InvalidInput
from vsc_force.kernels.jit import NO_JIT_VARIABLE
from vsc_force.model.disturbances import CallableDisturbance, SineDisturbance
from vsc_force.plant.compliant import CompliantPlant
from vsc_force.plant.front import Plant

needs_numba = pytest.mark.skipif(importlib.util.find_spec("numba") is None,
                                 reason="numba is not installed")
TOL = 1e-10
DT = 1.25e-3


@pytest.fixture(autouse=True)
def _jit_allowed(monkeypatch):
    monkeypatch.delenv(NO_JIT_VARIABLE, raising=False)


def _pair(robot, frame, surfaces, k, c, **kw):
    rigid = Plant(robot, frame, surfaces, **kw)
    fast, slow = CompliantPlant(rigid, k, c, jit=True), CompliantPlant(rigid, k, c, jit=False)
    assert fast.path == "compiled" and slow.path == "numpy" and slow.jit_reason == "jit=False"
    return fast, slow


def _close(a, b, tol=TOL):
    a, b = np.asarray(a, float), np.asarray(b, float)
    scale = max(1.0, float(np.max(np.abs(b), initial=0.0)))
    return a.shape == b.shape and float(np.max(np.abs(a - b), initial=0.0)) <= tol * scale


def _same_dynamics(fast, slow, t, q, v, tau):
    f, s = fast.dynamics(t, q, v, tau), slow.dynamics(t, q, v, tau)
    for name in ("a", "lam", "F", "phi", "phi_dot", "phi_ddot", "residual"):
        assert _close(getattr(f, name), getattr(s, name)), (name, getattr(f, name),
                                                           getattr(s, name))
    assert np.array_equal(f.active, s.active)
    # The loop's unchecked reading (sample) gives the same F, Φ, λ and pushing set.
    for plant, full in ((fast, f), (slow, s)):
        got = plant.sample(t, np.asarray(q, float), np.asarray(v, float),
                           np.asarray(tau, float))
        for name in ("F", "phi", "lam"):
            assert _close(getattr(got, name), getattr(full, name)), name
        assert np.array_equal(np.asarray(got.active, bool), full.active)
    return s


def _run_both(fast, slow, q, v, tau, samples, substeps=4):
    fast.reset(q)
    slow.reset(q)
    # Each sample from the same state: a stiff spring and the friction regularization
    # amplify round-off over a run (∂q̈/∂q ~ k/m ≈ 2e5 1/s² on the UR5's tool).
    qs, vs = q, v
    for k in range(samples):
        qf, vf = fast.advance(k * DT, qs, vs, tau, DT, substeps)
        qs, vs = slow.advance(k * DT, qs, vs, tau, DT, substeps)
        assert _close(qf, qs) and _close(vf, vs), (k, qf - qs, vf - vs)
    assert [(e.kind, e.constraint) for e in fast.events] == \
        [(e.kind, e.constraint) for e in slow.events]
    assert np.allclose([e.time for e in fast.events], [e.time for e in slow.events],
                       rtol=0, atol=1e-12)
    assert np.array_equal(fast.active, slow.active)
    return qs, vs


@pytest.fixture(scope="module")
def ur5():
    return Robot.load("ur5")


@needs_numba
@pytest.mark.parametrize("kind", SURFACE_KINDS)
@pytest.mark.parametrize("mu", [0.0, 0.4])
def test_engines_agree_on_every_surface_kind(ur5, kind, mu):
    """A UR5 tool pushed 30 N into each surface (sliding, with friction and a sine)."""
    rng = np.random.default_rng(_seed(kind, mu))
    q0 = pin.integrate(ur5.model, ur5.neutral(), 0.4 * rng.normal(size=ur5.nv))
    terms = ur5.terms(q0, np.zeros(ur5.nv), "tool0")
    surfaces, _ = surfaces_through(terms.p, kind, rng)
    normals = np.array([s.gradient(terms.p) for s in surfaces])   # ∇φ: into the material
    tau = terms.g + terms.J.T @ (normals.T @ np.full(len(normals), 30.0))
    dist = SineDisturbance(amplitude=np.full(ur5.nv, 0.5), frequency=3.0)
    fast, slow = _pair(ur5, "tool0", surfaces, 2e5, 400.0, friction=mu, disturbance=dist)
    v0 = 0.005 * rng.normal(size=ur5.nv)
    q, v = _run_both(fast, slow, q0, v0, tau, 40)
    assert np.all(slow.penetration(q) > 1e-5)                 # it is pressed in
    dyn = _same_dynamics(fast, slow, 40 * DT, q, v, tau)
    assert np.all(dyn.lam > 0.0) and np.linalg.norm(dyn.F) > 10.0
    # A state beside the surfaces: no force on either engine.
    q_out = pin.integrate(ur5.model, q0, -0.05 * np.linalg.pinv(terms.J) @ normals.sum(0))
    free = _same_dynamics(fast, slow, 0.0, q_out, v0, tau)
    if kind != "two-planes" or np.all(free.phi < 0):
        assert not np.any(free.F)


def _seed(kind, mu) -> int:
    return sum(map(ord, kind)) + int(10 * mu)


@needs_numba
@pytest.mark.parametrize("mu", [0.0, 0.3])
def test_engines_agree_in_a_corner_with_bounces_m2(mu):
    """The UMS-2 thrown into a corner of two walls (m = 2): touch-downs, lift-offs."""
    robot = Robot.load("ums2", gravity=(0.0, -9.8, 0.0))
    walls = [Plane([0.0, 0.0, 0.0], [1.0, -0.3, 0.0]), Plane([0.0, 0.0, 0.0], [0.2, 1.0, 0.0])]
    fast, slow = _pair(robot, "tool", walls, 1e5, 50.0, friction=mu,
                       disturbance=CallableDisturbance(lambda t: np.array([2.0, np.sin(t)]), 2))
    q0, v0 = np.array([-0.01, -0.01]), np.array([0.3, 0.5])   # outside both, moving in
    _run_both(fast, slow, q0, v0, np.array([220.0, 30.0]), 200, substeps=2)
    kinds = {(e.kind, e.constraint) for e in slow.events}
    assert {("touch-down", 0), ("touch-down", 1)} <= kinds and len(slow.events) >= 4


def _ums2_plant(k, c, jit, surfaces=None):
    robot = Robot.load("ums2", gravity=(0.0, 0.0, 0.0))
    wall = surfaces or [Plane([0.0, 0.0, 0.0], [1.0, -0.3, 0.0])]
    return CompliantPlant(Plant(robot, "tool", wall), k, c, jit=jit)


@pytest.mark.parametrize("jit", [pytest.param(True, marks=needs_numba), False])
def test_energy_is_conserved_to_fourth_order_while_pressed(jit):
    """No gravity, friction or damping, a constant push: E = ½vᵀMv + ½kd² - τᵀq is constant.

    The tool stays pressed in (no kink of the force law), so the drift of RK4 must fall
    by about 2⁴ = 16 when h halves.
    """
    k = 1e5
    plant = _ums2_plant(k, 0.0, jit)
    n = np.array([1.0, -0.3]) / np.linalg.norm([1.0, -0.3])
    tau = np.array([-0.3, 1.0]) / np.linalg.norm([1.0, -0.3]) * 50.0   # Jᵀ(50 N n): p = [q2, q1]
    d_eq = 50.0 / k                                           # the static penetration
    q0 = d_eq * np.array([n[1], n[0]])                        # p = d_eq n, q = [p_y, p_x]
    v0 = np.array([0.2, 0.06]) + 0.01 * np.array([n[1], n[0]])  # sliding, 1 cm/s in

    def drift(substeps):
        q, v = q0.copy(), v0.copy()
        plant.reset(q)
        e0, worst = plant.energy(q, v) - tau @ q, 0.0
        for j in range(80):                                   # 0.1 s: 1.6 periods
            q, v = plant.advance(j * DT, q, v, tau, DT, substeps)
            assert plant.penetration(q)[0] > 0.0
            worst = max(worst, abs(plant.energy(q, v) - tau @ q - e0))
        return worst / abs(e0)

    coarse, fine = drift(2), drift(4)
    assert coarse < 1e-5
    assert coarse / fine > 10.0                                # order 4: 16


@pytest.mark.parametrize("jit", [pytest.param(True, marks=needs_numba), False])
def test_damping_dissipates_and_the_spring_never_pulls(jit):
    """A damped bounce: E never grows, ends lower; λ ≥ 0 even where k d + c ḋ < 0."""
    k, c = 1e5, 1500.0                                         # 0.75 of critical on 10 kg
    plant = _ums2_plant(k, c, jit, [Plane([0.0, 0.0, 0.0], [1.0, 0.0, 0.0])])
    q, v = np.array([0.0, -0.005]), np.array([0.0, 0.5])       # 5 mm off, moving in
    plant.reset(q)
    energies, pulls_prevented = [plant.energy(q, v)], 0
    for j in range(120):
        q, v = plant.advance(j * DT, q, v, np.zeros(2), DT, 4)
        energies.append(plant.energy(q, v))
        dyn = plant.dynamics((j + 1) * DT, q, v, np.zeros(2))
        d = plant.penetration(q)[0]
        assert dyn.lam[0] >= 0.0 and dyn.F[0] >= 0.0
        if d > 0.0 and k * d + c * v[1] < 0.0:
            pulls_prevented += 1
            assert dyn.F[0] == 0.0 and not dyn.active[0]
    assert pulls_prevented > 0                                 # the case was reached
    assert np.all(np.diff(energies) <= 1e-12 * energies[0])
    assert energies[-1] < 0.5 * energies[0]
    assert [e.kind for e in plant.events] == ["touch-down", "lift-off"]


@needs_numba
def test_jit_true_without_a_compiled_form_is_an_error_and_none_falls_back():
    robot = Robot.load("ums2")
    rigid = Plant(robot, "tool", [Plane([0.0, 0.0, 0.0], [1.0, 0.0, 0.0])])

    class Odd(Plane):                 # redefines φ without a kernel record
        def value(self, p):
            return super().value(p)

    odd = Plant(robot, "tool", [Odd([0.0, 0.0, 0.0], [1.0, 0.0, 0.0])])
    assert CompliantPlant(rigid, 1e5, 0.0).path == "compiled"
    fallback = CompliantPlant(odd, 1e5, 0.0)
    assert fallback.path == "numpy" and "Odd" in fallback.jit_reason
    with pytest.raises(InvalidInput, match="compiled compliant plant is unavailable"):
        CompliantPlant(odd, 1e5, 0.0, jit=True)
    with pytest.raises(InvalidInput, match="jit must be"):
        CompliantPlant(rigid, 1e5, 0.0, jit="yes")


def test_environment_variable_selects_the_numpy_engine(monkeypatch):
    monkeypatch.setenv(NO_JIT_VARIABLE, "1")
    plant = _ums2_plant(1e5, 0.0, None)
    assert plant.path == "numpy" and NO_JIT_VARIABLE in plant.jit_reason


@pytest.mark.parametrize("jit", [pytest.param(True, marks=needs_numba), False])
def test_copies_have_their_own_engine(jit):
    """A pickled or deep-copied plant runs on its own buffers, with the same results."""
    import copy
    import pickle

    plant = _ums2_plant(1e5, 200.0, jit)
    q, v, tau = np.array([0.0, 1e-4]), np.array([0.1, 0.2]), np.array([0.0, 20.0])
    plant.reset(q)
    ref = plant.advance(0.0, q, v, tau, DT, 4)
    for twin in (copy.deepcopy(plant), pickle.loads(pickle.dumps(plant))):
        assert twin.path == plant.path
        if jit:
            assert twin._engine.kernel.ptrs[-4] != plant._engine.kernel.ptrs[-4]  # own fw
        twin.reset(q)
        out = twin.advance(0.0, q, v, tau, DT, 4)
        assert np.array_equal(out[0], ref[0]) and np.array_equal(out[1], ref[1])
    assert np.array_equal(plant.advance(0.0, q, v, tau, DT, 4)[1], ref[1])
