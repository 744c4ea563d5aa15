"""MuJoCo agreeing with the rigid plant, with the realistic sensor (benchmarks/mujoco_contact.py).

Both friction modes meet it: ``"explicit"``, and MuJoCo's own friction (``"contact"``) with
the elliptic cone's correction (``plant.mujoco.cone_correction``, the default), which takes
the separating term of MuJoCo's convex cone out of a sliding contact's normal reference
(docs/mujoco.md). Without the correction the sliding tool hops and the controller, reading
the hops through its range clamp and hold, pushes several times too hard: a test keeps that
failure visible. ``ums2_paper_reaching`` fails the e_p criterion on every engine (the rigid
plant too): its strict xfail says why.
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

REACHING = pytest.mark.xfail(strict=True, reason=(
    "measured: 'after reaching' starts at the first sample with |s| <= Delta (0.116 s), "
    "where e_p is still 47 mm (s holds de_p/dt); |e_p| <= 2 mm from 0.2625 s on. The rigid "
    "plant, the explicit mode and the contact mode all give 47.4-47.5 mm; docs/mujoco.md"))


def test_explicit_friction_meets_the_acceptance_with_the_realistic_sensor():
    """ums2_paper for 0.25 s: the sensor's filter fed by every MuJoCo step, no hops."""
    r = bench.run("ums2_paper", duration=0.25, friction="explicit")
    assert r["ok"], r
    assert r["lift_offs"] == 0 and r["max_force_mean_dev"] < 0.05


def test_contact_friction_meets_the_acceptance_short():
    """ums2_paper for 0.25 s with MuJoCo's own (corrected) friction."""
    r = bench.run("ums2_paper", duration=0.25, friction="contact")
    assert r["ok"], r
    assert r["lift_offs"] == 0 and r["max_force_mean_dev"] < 0.05


def test_uncorrected_contact_friction_fails_the_acceptance():
    """MuJoCo's cone as it is: the hops make the controller push several times f_d."""
    r = bench.run("ums2_paper", duration=0.25, friction="contact",
                  extra=("plant.mujoco.cone_correction=false",))
    assert not r["ok"] and not r["ok_force"], r
    assert r["lift_offs"] > 50 and r["max_force_mean_dev"] > 1.0


@pytest.mark.slow
@pytest.mark.parametrize("name", [
    pytest.param(n, marks=REACHING) if n == "ums2_paper_reaching" else n
    for n in builtin_names() if not n.endswith("_approach")
    and n not in ("panda_freeform", "ur5_implicit")])  # their own MuJoCo test
def test_contact_friction_meets_the_acceptance(name):
    r = bench.run(name)
    assert r["ok"], r
