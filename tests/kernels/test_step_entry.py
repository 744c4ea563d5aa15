"""The controller step's one compiled call (kernels/step_entry.py) against the kernel it wraps.

The entry reads Pinocchio's buffers by address and checks the sample itself; the torque,
the log and the force integral must be bit for bit those of ``step_kernels.vsc_step``
called with the buffers as arrays, and a refused sample must change nothing.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from vsc_force.exceptions import InvalidInput
from vsc_force.kernels.jit import jit_available

pytestmark = pytest.mark.skipif(not jit_available()[0], reason="numba unavailable")


@pytest.fixture(scope="module")
def panda_case(tmp_path_factory):
    from vsc_force.bench import load_case

    case = load_case("panda", tmp_path_factory.mktemp("bench"), n_states=24)
    assert case.experiment.controller.path == "compiled"
    return case


def _pinocchio(fast, q, v):
    pin.crba(fast._model, fast._data, q)
    pin.computeGeneralizedGravity(fast._model, fast._data, q)
    pin.computeCoriolisMatrix(fast._model, fast._data, q, v)


def test_entry_matches_the_kernel_bit_for_bit(panda_case):
    from vsc_force.kernels import step_entry, step_kernels

    fast = panda_case.experiment.controller._fast
    fast.reset()
    W_entry = fast._W
    W_kernel = W_entry.copy()
    for t, q, v, f, _ in panda_case.states:
        _pinocchio(fast, q, v)
        assert step_entry.vsc_step_at(t, q, v, f, fast._views) == 0  # W_entry is fast._W
        assert step_kernels.vsc_step(t, q, v, f, fast._M, fast._C, fast._g, fast._J,
                                     fast._dJ, fast._rots, fast._trans, fast._ipar,
                                     fast._fpar, W_kernel) == 0
        assert np.array_equal(W_entry, W_kernel)


def test_refusals_change_nothing(panda_case):
    from vsc_force.kernels import step_entry

    controller = panda_case.experiment.controller
    controller.reset()
    t, q, v, f, _ = panda_case.states[3]
    controller.step(t, q, v, f)
    W = controller._fast._W.copy()
    with pytest.raises(InvalidInput, match="before the last sample"):
        controller.step(t - 1e-3, q, v, f)
    with pytest.raises(InvalidInput, match="m = 1"):
        controller.step(t, q, v, np.zeros(2))
    with pytest.raises(InvalidInput):
        controller.step(t, q, v * np.nan, f)
    with pytest.raises(InvalidInput):
        controller.step(float("inf"), q, v, f)
    assert np.array_equal(W, controller._fast._W)
    fast = controller._fast
    assert step_entry.vsc_step_at(t, q, v, np.zeros(2), fast._views) == \
        step_entry.STATUS_BAD_SHAPE
    assert step_entry.vsc_step_at(t - 1.0, q, v, f, fast._views) == \
        step_entry.STATUS_BACKWARDS
    # Lists and integer times still work (converted once), with the same torque.
    tau = controller.step(t + 1e-3, q, v, f)
    controller.reset()
    controller.step(t, q, v, f)
    assert np.array_equal(controller.step(t + 1e-3, list(q), list(v), list(f)), tau)


def test_a_compiled_step_refuses_to_be_copied(panda_case):
    """Its address table would point into the original's buffers."""
    import copy
    import pickle

    fast = panda_case.experiment.controller._fast
    for attempt in (copy.copy, copy.deepcopy, pickle.dumps):
        with pytest.raises(TypeError, match="cannot be copied"):
            attempt(fast)


def test_view_table_names_what_it_needs():
    from vsc_force.kernels import step_entry

    with pytest.raises(ValueError, match="13 arrays"):
        step_entry.view_table([np.zeros(3)])
