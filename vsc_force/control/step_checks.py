"""Clear errors for a controller step whose inputs are wrong or whose torque is not finite.

The checks run only after something went wrong (a size Pinocchio refused, a non-finite
torque), so they cost nothing on a good sample.
"""

from __future__ import annotations

import numpy as np

from ..exceptions import InvalidInput, SingularJacobian


def _shape(x) -> tuple:
    return tuple(np.shape(x))


def raise_bad_state(nq: int, nv: int, q, v, err: Exception | None = None) -> None:
    """Raise InvalidInput naming the wrong length of q or v (or re-raise ``err``)."""
    if _shape(q) != (nq,):
        raise InvalidInput(f"q must have length nq = {nq}, got shape {_shape(q)}")
    if _shape(v) != (nv,):
        raise InvalidInput(f"v must have length nv = {nv}, got shape {_shape(v)}")
    if err is not None:
        raise InvalidInput(f"the controller refused the state: {err}") from err


def raise_not_finite(nq: int, nv: int, q, v, f) -> None:
    """Raise for a non-finite torque: name a non-finite input, else a singular Ĵ_q."""
    raise_bad_state(nq, nv, q, v)
    for name, x in (("q", q), ("v", v), ("the force reading f", f)):
        arr = np.asarray(x, dtype=float)
        if not np.all(np.isfinite(arr)):
            raise InvalidInput(f"{name} must be finite, got {arr.tolist()}")
    raise SingularJacobian(
        f"the controller's torque is not finite at q = {np.round(np.asarray(q), 6).tolist()}: "
        "the estimated J^_q is singular there (check the estimated surfaces and Psi, Eq. 8)",
        float("inf"))
