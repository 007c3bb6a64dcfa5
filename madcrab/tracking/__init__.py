"""Tracking: particles, the element tracker (a per-lattice plan of kernels), monitors,
Parquet streaming and checkpoints (the core, below optics), and the segment model and
matched beams (:mod:`~madcrab.tracking.segments`, :mod:`~madcrab.tracking.matched`,
which use the optics and sit above it; imported on first use).

The names below are imported on first use: the optics import this package for the
closed-orbit engine (:mod:`~madcrab.tracking.orbit`) alone.
"""

from __future__ import annotations

__all__ = ["Particles", "Tracker", "matched_beam"]

_LAZY = {"Particles": ".particles", "Tracker": ".tracker", "matched_beam": ".matched"}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name], __name__), name)
    raise AttributeError(f"module 'madcrab.tracking' has no attribute {name!r}")
