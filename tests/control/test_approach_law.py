"""The free-space law, its reference profiles and the bumpless switch (vsc_force.control.approach).

Profiles against closed forms and finite differences; the switch's torque jump against its
bound at states with Φ̂̇ ≠ 0, and a switch without the transferred ∫e_f against the same
bound (it must break it, so the test can fail).
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from vsc_force.control.approach import (
    ApproachLaw,
    NormalProfile,
    SettleForce,
    SettlePosition,
    approach_from_spec,
    smoothstep,
    switch_to_contact,
)
from vsc_force.exceptions import ScenarioError
from vsc_force.model.trajectories import trajectory_from_spec
from vsc_force.scenarios.experiment import build_experiment
from vsc_force.scenarios.schema import Scenario

SPEC = {"speed": 0.05, "contact_threshold": 5.0, "max_distance": 0.1, "start_distance": 0.05}


def _fd(fun, t, h=1e-6):
    return (np.asarray(fun(t + h)) - np.asarray(fun(t - h))) / (2 * h)


def test_profile_closed_form_and_derivatives():
    p = NormalProfile(0.05, 0.1, 0.1)
    assert p.end == pytest.approx(2 * 0.1 + (0.1 - 0.005) / 0.05)
    assert p(0.0) == (0.0, 0.0, 0.0)
    assert p(p.end + 1.0) == (0.1, 0.0, 0.0)
    assert p(0.1)[0] == pytest.approx(0.5 * 0.05 * 0.1)          # ∫σ = 1/2 over the ramp
    assert p(1.0) == pytest.approx((0.0025 + 0.05 * 0.9, 0.05, 0.0))
    for t in np.linspace(0.003, p.end - 0.003, 97):
        _, v, a = p(float(t))
        assert v == pytest.approx(_fd(lambda x: p(x)[0], t), abs=1e-8)
        assert a == pytest.approx(_fd(lambda x: p(x)[1], t), abs=1e-5)
        assert 0.0 <= v <= 0.05 + 1e-12
    assert p(p.end - 1e-9)[0] == pytest.approx(0.1, abs=1e-9)


def test_smoothstep():
    for x in np.linspace(0.01, 0.99, 21):
        _, ds, dds = smoothstep(x)
        assert ds == pytest.approx(_fd(lambda u: smoothstep(u)[0], x), rel=1e-6)
        assert dds == pytest.approx(_fd(lambda u: smoothstep(u)[1], x), rel=1e-5, abs=1e-7)
    assert smoothstep(-1.0) == (0.0, 0.0, 0.0) and smoothstep(2.0) == (1.0, 0.0, 0.0)


def test_settle_force_ends_on_task_and_unwinds_the_integral():
    task = trajectory_from_spec({"kind": "cosine", "offset": [30.0], "amplitude": [10.0],
                                 "omega": math.pi}, 1, "trajectory")
    f0, i0 = np.array([90.0]), np.array([-0.5])
    s = SettleForce(task, f0, 0.2, i0, 0.025)
    assert s(0.0)[0] == pytest.approx(f0)
    for t in (0.2, 0.5, 1.3):
        assert s(t)[0] == pytest.approx(task(t)[0])
    # ∫₀^T_u (f_d^s - [f_0 + (f_d - f_0) σ]) dτ = I_0: the transferred integral comes out.
    ts = np.linspace(0.0, 0.025, 4001)
    extra = [s(t)[0][0] - (f0[0] + (task(t)[0][0] - f0[0]) * smoothstep(t / 0.2)[0])
             for t in ts]
    assert np.trapezoid(extra, ts) == pytest.approx(i0[0], rel=1e-6)
    for t in (0.004, 0.013, 0.11):
        assert s(t)[1] == pytest.approx(_fd(lambda x: s(x)[0], t), rel=1e-5)
        assert s(t)[2] == pytest.approx(_fd(lambda x: s(x)[1], t), rel=1e-4)


def test_settle_position_starts_at_rest():
    task = trajectory_from_spec({"kind": "cosine", "offset": [0.3], "amplitude": [-0.3],
                                 "omega": math.pi / 2}, 1, "trajectory")
    assert task(0.0)[2][0] != 0.0  # the task starts with an acceleration
    p = SettlePosition(task, np.array([0.01]), 0.2)
    assert p(0.0)[0] == pytest.approx([0.01]) and p(0.0)[1] == 0 and p(0.0)[2] == 0
    for t in (0.2, 1.0):
        assert p(t)[0] == pytest.approx(task(t)[0] + 0.01 - task(0.0)[0])
    for t in (0.05, 0.15):
        assert p(t)[1] == pytest.approx(_fd(lambda x: p(x)[0], t), rel=1e-6)
        assert p(t)[2] == pytest.approx(_fd(lambda x: p(x)[1], t), rel=1e-5)


@pytest.mark.parametrize("bad, words", [
    ({"speeed": 1.0}, "unknown key 'speeed'"),
    ({"speed": -0.05}, "approach.speed"),
    ({"speed": float("nan")}, "approach.speed"),
    ({"settle": 0.0}, "approach.settle"),
    ({"confirm_samples": 1.5}, "approach.confirm_samples"),
    ({"max_distance": 0.001}, "shorter than the ramps"),
    ({"contact_threshold": "high"}, "approach.contact_threshold"),
])
def test_spec_errors_name_the_key(bad, words):
    with pytest.raises(ScenarioError, match=re.escape(words)) as err:
        approach_from_spec({**SPEC, **bad})
    assert "\n" not in str(err.value)


def test_spec_missing_key():
    with pytest.raises(ScenarioError, match=r"approach\.speed: missing"):
        approach_from_spec({k: v for k, v in SPEC.items() if k != "speed"})


def _switch_case(name, kind="vsc"):
    # Three time samples of Remark 1's bounds (41 by default): the bounds set ε, not the
    # switch's algebra, and the Panda's full computation takes ~50 s.
    sc = Scenario.load(name, ['plant.contact={kind="rigid"}', f"controller.kind={kind}",
                              "analysis.time_samples=3"])
    ex = build_experiment(sc)
    law = ApproachLaw(ex.law, ex.approach.spec, ex.approach.q_start)
    return ex, law


@pytest.mark.parametrize("name, kind", [
    ("panda_approach", "vsc"),  # ~10 s: the one switch with Ĉ ≠ 0 (a non-zero bound) in CI
    ("ums2_approach", "vsc"),
    pytest.param("panda_approach", "nominal", marks=pytest.mark.slow)])
def test_switch_is_bumpless_within_its_bound(name, kind):
    ex, law = _switch_case(name, kind)
    rng = np.random.default_rng(3)
    q = ex.approach.q_start
    nv = ex.robot.nv
    jumps = []
    for _ in range(4):
        v = rng.normal(scale=0.05, size=nv)           # Φ̂̇ ≠ 0: the bound is not zero
        f = np.array([rng.uniform(5.0, 60.0)])
        t = float(rng.uniform(0.0, law.profile.end))
        tau_app = law.step(t, q, v, f)
        sw = switch_to_contact(law, f, None)
        tau = sw.controller.step(0.0, q, v, f)
        jump = float(np.linalg.norm(tau - tau_app))
        assert jump <= sw.bound * (1 + 1e-6) + 1e-9 * np.linalg.norm(tau)
        assert sw.controller.log.f_d == pytest.approx(sw.force_start)
        jumps.append((jump, sw.bound, float(np.linalg.norm(tau_app))))
        # Without the transferred ∫e_f (s_f = 0) the jump breaks the bound.
        naive = switch_to_contact(law, f, None)
        naive.controller.set_integral(np.zeros(1))
        naive_jump = float(np.linalg.norm(naive.controller.step(0.0, q, v, f) - tau_app))
        assert naive_jump > 10 * sw.bound + 1e-6
    if name == "ums2_approach":  # Ĉ = 0 on the Cartesian UMS-2: the switch is exact
        assert max(b for _, b, _ in jumps) == 0.0


def test_approach_law_holds_psi_and_tracks_the_normal_speed():
    ex, law = _switch_case("ums2_approach")
    q = ex.approach.q_start
    st = ex.controller.coordinates.evaluate(q, np.zeros(2), check=False)
    assert st.r[0] == pytest.approx(-0.05)               # 5 cm outside the estimated wall
    assert law.psi_hold == pytest.approx(st.r[1:])
    # At the reference velocity and Ψ held, s = 0.
    _, speed, _ = law.profile(1.0)
    v = np.linalg.solve(st.Jq, np.array([speed * law.w[0], 0.0]))
    law.step(1.0, q, v, np.zeros(1))
    assert np.abs(law.log.s).max() < 1e-12
    assert law.travel(st.r[:1] + 0.02) == pytest.approx(0.02)
