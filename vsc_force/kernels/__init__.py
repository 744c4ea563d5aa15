"""The compiled (numba) layer: the only numba code of the package.

:func:`build_fast_step` gives a controller its compiled step when numba is installed
(the extra ``fast``), ``VSC_FORCE_NO_JIT`` is not set and every part of the controller has
a kernel record; otherwise it says why not, and the controller keeps its numpy path.

Modules: :mod:`~vsc_force.kernels.layout` (kind codes, record strides, named segments),
:mod:`~vsc_force.kernels.primitives` (the shared math: surface terms, small LU, contact
Jacobian, tangential velocity), :mod:`~vsc_force.kernels.step_kernels` (the controller
step) with :mod:`~vsc_force.kernels.step_entry` (its one compiled call over Pinocchio's
buffers by address) and :mod:`~vsc_force.kernels.packing` (a controller into its arrays),
:mod:`~vsc_force.kernels.plant_layout`, :mod:`~vsc_force.kernels.plant_solve` and
:mod:`~vsc_force.kernels.plant_stage` (the plant's RK4 stage), :mod:`~vsc_force.kernels.jit`
(availability, lazy compilation, the cache key). docs/architecture.md has the recipe for a new kind.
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
