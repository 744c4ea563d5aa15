"""Campaigns over the uncertainty box: sweep, tune and frontier.

``vsc-force sweep`` (:func:`sweep`), ``vsc-force tune`` (:func:`tune`) and
``vsc-force frontier`` (:func:`frontier`).
"""

from .campaign import Campaign, sweep
from .frontier import Frontier, frontier
from .tuning import Tuning, tune

__all__ = ["Campaign", "Frontier", "Tuning", "frontier", "sweep", "tune"]
