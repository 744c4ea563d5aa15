"""The compiled fast path of the controller step (numba, optional).

:func:`build_fast_step` gives a controller its compiled step when numba is installed
(the extra ``fast``), ``VSC_FORCE_NO_JIT`` is not set and every part of the controller is
supported (see :mod:`vsc_force.kernels.packing`); otherwise it says why not, and the
controller keeps its numpy path. Both paths are tested against the literal Eqs. (21)-(25)
of :func:`vsc_force.controller.reference_torque`.

Modules: :mod:`~vsc_force.kernels.step_kernels` (the numba kernel and its array layout),
:mod:`~vsc_force.kernels.packing` (a controller into that layout),
:mod:`~vsc_force.control.compiled` (the Pinocchio calls and the kernel call).
"""

from __future__ import annotations

import warnings

from .jit import NO_JIT_VARIABLE, jit_available, jit_disabled_by_environment

__all__ = ["NO_JIT_VARIABLE", "build_fast_step", "jit_available", "jit_disabled_by_environment"]


def build_fast_step(controller):
    """(FastStep, "") for a controller, or (None, the reason the numpy path is used).

    The first call in a process imports numba and loads the compiled kernel from numba's
    cache (or compiles it, a few seconds, the first time after an install or a change).
    """
    ok, reason = jit_available()
    if not ok:
        return None, reason
    try:
        from ..control.compiled import FastStep
        from .packing import Unsupported
    except Exception as err:  # numba present but unusable (e.g. numpy too new for it)
        reason = f"the compiled kernel could not be loaded ({type(err).__name__}: {err})"
        warnings.warn(f"vsc-force: {reason}; using the numpy controller step",
                      RuntimeWarning, stacklevel=3)
        return None, reason
    try:
        return FastStep(controller), ""
    except Unsupported as err:
        return None, f"not supported by the compiled step: {err}"
