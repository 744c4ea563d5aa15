"""Moved to :mod:`vsc_force.control.inputs` (kept for ``control/compiled.py``'s import)."""

from .inputs import raise_bad_state, raise_not_finite

__all__ = ["raise_bad_state", "raise_not_finite"]
