"""The robot and the world it touches, as the paper writes them.

Pinocchio terms, surfaces Φ(x), constraint coordinates r = [Φ; Ψ], forces (Eqs. 3-4),
the transformed dynamics (Eq. 10), trajectories and disturbances.
"""

from . import freeform, paths  # noqa: F401  register the freeform surface and coverage path kinds
