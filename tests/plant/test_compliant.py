"""The compliant contact plant: energy, static penetration, the rigid limit.

The closed-form tests run on both engines (``jit``: compiled, numpy).
"""

from __future__ import annotations

import importlib.util

import numpy as np
import pytest

from vsc_force import Plane, Robot, Sphere
from vsc_force.exceptions import ScenarioError
from vsc_force.plant.compliant import CompliantPlant, contact_plant
from vsc_force.plant.front import Plant


def _ums2(gravity=(0.0, 0.0, 0.0)):
    return Robot.load("ums2", gravity=gravity)


@pytest.fixture(params=[pytest.param(True, marks=pytest.mark.skipif(
    importlib.util.find_spec("numba") is None, reason="numba is not installed")), False],
    ids=["compiled", "numpy"])
def jit(request, monkeypatch):
    monkeypatch.delenv("VSC_FORCE_NO_JIT", raising=False)
    return request.param


def _plant(surfaces, k, c, friction=0.0, gravity=(0.0, 0.0, 0.0), jit=None, **kw):
    rigid = Plant(_ums2(gravity), "tool", surfaces, friction=friction, **kw)
    return rigid, CompliantPlant(rigid, k, c, jit=jit)


@pytest.mark.parametrize("surface, x0", [(Plane([0.0, 0.0, 0.0], [1.0, -0.3, 0.0]), -0.02),
                                         (Sphere([0.6, 0.0, 0.0], 0.5, side="outside"), 0.08)])
def test_undamped_frictionless_bounce_conserves_energy(surface, x0, jit):
    """Energy is conserved to integrator accuracy: the drift is small and falls with h."""
    _, plant = _plant([surface], 1e5, 0.0, jit=jit)

    def drift(substeps):
        q = np.array([0.0, x0])      # tool at (x0, 0), 2 cm from the surface
        plant.reset(q)
        v = np.array([0.05, 0.6])    # moving into it
        e0, worst, pen = plant.energy(q, v), 0.0, 0.0
        for k in range(150):         # 0.15 s: in, through the bounce and out
            q, v = plant.advance(k * 1e-3, q, v, np.zeros(2), 1e-3, substeps)
            pen = max(pen, plant.penetration(q)[0])
            worst = max(worst, abs(plant.energy(q, v) - e0) / e0)
        assert pen > 1e-3            # it did bounce
        assert [e.kind for e in plant.events] == ["touch-down", "lift-off"]
        return worst

    coarse, fine = drift(4), drift(16)
    assert coarse < 5e-5
    assert fine < coarse / 2      # the force switches on at d = 0: a kink limits the order


def _settle(plant, q, tau, steps=500, dt=1e-3):
    v = np.zeros(2)
    for k in range(steps):
        q, v = plant.advance(k * dt, q, v, tau, dt, 2)
    return q, v


def test_static_penetration_is_force_over_stiffness_one_and_two_surfaces(jit):
    k, N = 2e5, 30.0
    n = np.array([1.0, -0.3, 0.0]) / np.linalg.norm([1.0, -0.3, 0.0])
    _, plant = _plant([Plane([0.0, 0.0, 0.0], [1.0, -0.3, 0.0])], k, 2000.0, jit=jit)
    q0 = np.array([0.0, 0.0])
    # The UMS-2's tool Jacobian is constant: p = [q2, q1, 0].
    J = np.array([[0.0, 1.0], [1.0, 0.0], [0.0, 0.0]])
    q, v = _settle(plant, q0, J.T @ (N * n))
    assert np.abs(v).max() < 1e-6
    assert plant.penetration(q)[0] == pytest.approx(N / k, rel=1e-6)
    dyn = plant.dynamics(0.0, q, v, J.T @ (N * n))
    assert np.linalg.norm(dyn.F) == pytest.approx(N, rel=1e-6)
    # A corner of two walls (m = 2): x = 0 and y = 0, pushed with 30 N and 10 N.
    _, corner = _plant([Plane([0.0, 0.0, 0.0], [1.0, 0.0, 0.0]),
                        Plane([0.0, 0.0, 0.0], [0.0, 1.0, 0.0])], k, 2000.0, jit=jit)
    q, _ = _settle(corner, q0, J.T @ np.array([30.0, 10.0, 0.0]))
    assert corner.penetration(q) == pytest.approx([30.0 / k, 10.0 / k], rel=1e-6)


def test_tends_to_the_rigid_plant_as_stiffness_grows():
    """Sliding on the paper's wall with friction under a constant push: p(t) → rigid."""
    wall = [Plane([0.0, 0.0, 0.0], [1.0, -0.3, 0.0])]
    g = (0.0, -9.8, 0.0)
    tau = np.array([200.0 + 40.0, 30.0])      # lift against gravity and up, push the wall
    rigid = Plant(_ums2(g), "tool", wall, friction=0.2)
    q0, v0 = np.zeros(2), np.zeros(2)
    dt, n = 1.25e-3, 160

    def path(plant):
        q, v, out = q0.copy(), v0.copy(), []
        for k in range(n):
            q, v = plant.advance(k * dt, q, v, tau, dt, 8)
            out.append(q.copy())
        return np.array(out)

    ref = path(rigid)
    errors = []
    for k in (1e5, 1e6, 1e7):
        c = 2.0 * np.sqrt(k * 10.0)            # critical damping of the 10 kg arm
        errors.append(np.max(np.abs(path(CompliantPlant(rigid, k, c)) - ref)))
    assert errors[2] < errors[1] < errors[0]
    assert errors[2] < 2e-4


def test_dynamics_fields_and_never_pulls(jit):
    _, plant = _plant([Plane([0.0, 0.0, 0.0], [1.0, 0.0, 0.0])], 1e5, 1e4, jit=jit)
    q = np.array([0.0, 1e-4])                 # 0.1 mm in
    pulling = plant.dynamics(0.0, q, np.array([0.0, -1.0]), np.zeros(2), T=[1.0, 0, 0])
    assert pulling.F.tolist() == [0.0, 0.0, 0.0] and pulling.f.tolist() == [0.0]
    pushing = plant.dynamics(0.0, q, np.zeros(2), np.zeros(2), T=[1.0, 0, 0])
    assert pushing.f[0] == pytest.approx(10.0) and pushing.active.tolist() == [True]
    assert pushing.a[1] == pytest.approx(-10.0 / 10.0)   # the wall pushes the 10 kg arm back
    assert plant.m == 1 and plant.nq == plant.nv == 2
    assert plant.path == ("compiled" if jit else "numpy")


@pytest.mark.parametrize("spec, key", [
    ({"kind": "compliant", "stiffness": -1.0}, "plant.contact.stiffness"),
    ({"kind": "compliant", "stiffness": 1e5, "damping": float("nan")}, "plant.contact.damping"),
    ({"kind": "compliant"}, "plant.contact.stiffness"),
    ({"kind": "soft", "stiffness": 1.0}, "plant.contact.kind"),
    ({"kind": "rigid", "stiffness": 1.0}, "stiffness"),
])
def test_bad_contact_tables_are_named(spec, key):
    rigid = Plant(_ums2(), "tool", [Plane([0.0, 0.0, 0.0], [1.0, 0.0, 0.0])])
    with pytest.raises(ScenarioError, match=key.replace(".", r"\.")):
        contact_plant(spec, rigid)
    assert contact_plant({"kind": "rigid"}, rigid) is rigid

