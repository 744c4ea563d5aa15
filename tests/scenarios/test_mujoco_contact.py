"""Issue 12's acceptance with the realistic sensor on MuJoCo (benchmarks/mujoco_contact.py).

``friction = "explicit"`` meets it; MuJoCo's own friction (``"contact"``) does not: its
convex contact lifts a sliding tool off after every contact step (docs/mujoco.md), the
controller reads the hops and pushes harder. The contact-mode tests are strict xfails with
the measured reason, so that a MuJoCo or model change that cures the hops shows up.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

pytest.importorskip("mujoco")

from vsc_force.scenarios.schema import builtin_names

_PATH = Path(__file__).resolve().parents[2] / "benchmarks" / "mujoco_contact.py"
_SPEC = importlib.util.spec_from_file_location("mujoco_contact", _PATH)
bench = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(bench)

HOPS = pytest.mark.xfail(strict=True, reason=(
    "measured: MuJoCo's own friction hops (ums2_paper: 1150 lift-offs, the 50 ms mean of "
    "the true force 5.6 times f_d); docs/mujoco.md"))


def test_explicit_friction_meets_the_acceptance_with_the_realistic_sensor():
    """ums2_paper for 0.25 s: the sensor's filter fed by every MuJoCo step, no hops."""
    r = bench.run("ums2_paper", duration=0.25, friction="explicit")
    assert r["ok"], r
    assert r["lift_offs"] == 0 and r["max_force_mean_dev"] < 0.05


@HOPS
def test_contact_friction_meets_the_acceptance_short():
    r = bench.run("ums2_paper", duration=0.25, friction="contact")
    assert r["ok"], r


@pytest.mark.slow
@pytest.mark.parametrize("name", [pytest.param(n, marks=HOPS) for n in builtin_names()
                                  if not n.endswith("_approach")])
def test_contact_friction_meets_the_acceptance(name):
    r = bench.run(name)
    assert r["ok"], r
