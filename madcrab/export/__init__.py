"""Hand a madcrab lattice on to other codes: :func:`to_xtrack` (xtrack, optional)."""

from .xtrack import build_tracker, to_xtrack

__all__ = ["build_tracker", "to_xtrack"]
