"""Shared fixtures and helpers of the foundation tests.

Robots are loaded once per session. The helpers take finite differences along the
configuration manifold (``pin.integrate``), never ``q + h v``, so that the Kinova's
continuous joints (nq = 9, nv = 6) are handled like any other joint.

The fixtures ``plant_backend`` and ``controller_jit`` run a behavioural test once per
installed engine: every plant backend that can run here (``vsc_force.plant.backends``)
and both controller paths (numpy, and compiled when numba is installed).

A *case* is a robot, a contact frame and a recipe for Ψ. :func:`random_coordinates`
draws a random state and builds, around the contact point at that state, a surface stack
of a given kind and the matching Ψ (tangential positions + RPY angles + named joints), so
that J_q is nonsingular by construction; states with cond(J_q) > 1e6 are skipped.
"""

from __future__ import annotations

import os
import tempfile

import pytest
from hypothesis import settings
from support.cases import PANDA_FINGERS, UMS2_GRAVITY, installed_plant_backends

from vsc_force import (
    Robot,
)
from vsc_force.kernels.jit import NO_JIT_VARIABLE, jit_available

# The bounds cache of the session: fresh (never the user's), shared by its tests.
os.environ.setdefault("VSC_FORCE_CACHE", tempfile.mkdtemp(prefix="vsc-force-bounds-"))

# Hypothesis: "ci" (the default) draws the same examples on every run and machine; "dev"
# (HYPOTHESIS_PROFILE=dev) draws new random ones each run (docs/testing.md).
settings.register_profile("ci", derandomize=True, database=None, max_examples=50,
                          deadline=None, print_blob=True)
settings.register_profile("dev", max_examples=500, deadline=None, print_blob=True)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))



# ---------------------------------------------------------------------------- engines
def _controller_paths() -> list[str]:
    saved = os.environ.pop(NO_JIT_VARIABLE, None)
    try:
        return ["numpy", "compiled"] if jit_available()[0] else ["numpy"]
    finally:
        if saved is not None:
            os.environ[NO_JIT_VARIABLE] = saved


@pytest.fixture(params=installed_plant_backends())
def plant_backend(request, monkeypatch) -> str:
    """The name of each installed plant engine, in turn (pass it as ``backend=``)."""
    monkeypatch.delenv(NO_JIT_VARIABLE, raising=False)
    return request.param


@pytest.fixture(params=_controller_paths())
def controller_jit(request, monkeypatch) -> bool:
    """``jit=`` for each installed controller path in turn: False (numpy), True (compiled)."""
    monkeypatch.delenv(NO_JIT_VARIABLE, raising=False)
    return request.param == "compiled"


# ---------------------------------------------------------------------------- robots
@pytest.fixture(scope="session")
def ums2() -> Robot:
    return Robot.load("ums2", gravity=UMS2_GRAVITY)


@pytest.fixture(scope="session")
def panda() -> Robot:
    return Robot.load("panda", locked_joints=PANDA_FINGERS)


@pytest.fixture(scope="session")
def ur5() -> Robot:
    return Robot.load("ur5")


@pytest.fixture(scope="session")
def kinova() -> Robot:
    return Robot.load("kinova")
