"""Robustness campaigns over the uncertainty box (``vsc-force sweep``, :func:`sweep`)."""

from .campaign import Campaign, sweep

__all__ = ["Campaign", "sweep"]
