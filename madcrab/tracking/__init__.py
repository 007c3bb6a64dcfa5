"""Tracking: particles, the element tracker (a per-lattice plan of kernels), monitors,
Parquet streaming and checkpoints (the core, below optics), and the segment model and
matched beams (:mod:`~madcrab.tracking.segments`, :mod:`~madcrab.tracking.matched`,
which use the optics and sit above it; imported on first use).
"""

from __future__ import annotations

from .particles import Particles
from .tracker import Tracker

__all__ = ["Particles", "Tracker", "matched_beam"]


def __getattr__(name: str):
    if name == "matched_beam":
        from .matched import matched_beam
        return matched_beam
    raise AttributeError(f"module 'madcrab.tracking' has no attribute {name!r}")
