"""Whether the compiled paths may be used: numba installed and not switched off.

``numba`` is the optional extra ``fast`` (``pip install "vsc-force[fast]"``). Without it,
or with the environment variable ``VSC_FORCE_NO_JIT=1``, every controller uses the numpy
path of :meth:`vsc_force.controller.VscController.step` and every plant the numpy path
of :class:`vsc_force.plant.Plant`. numba is imported only when a controller or a plant
asks, so that ``import vsc_force`` stays quick.
"""

from __future__ import annotations

import importlib.util
import os

NO_JIT_VARIABLE = "VSC_FORCE_NO_JIT"
"""Environment variable that, set to anything but ``""``, ``"0"``, ``"false"`` or
``"no"``, turns the compiled controller step and plant off (read whenever one is built)."""


def jit_disabled_by_environment() -> bool:
    """Whether ``VSC_FORCE_NO_JIT`` asks for the numpy path."""
    value = os.environ.get(NO_JIT_VARIABLE, "").strip().lower()
    return value not in ("", "0", "false", "no")


def jit_available() -> tuple[bool, str]:
    """(True, "") when the compiled paths can be used, else (False, the reason)."""
    if jit_disabled_by_environment():
        return False, f"{NO_JIT_VARIABLE} is set"
    try:
        found = importlib.util.find_spec("numba") is not None
    except (ImportError, ValueError):
        found = False
    if not found:
        return False, 'numba is not installed (pip install "vsc-force[fast]")'
    return True, ""
