"""Weak-strong beam-beam: strong beam, Hirata boost, synchro-beam element, radiation.

The paper's Sec. weak-strong as reusable tracker plug-ins (objects with
``track(coords, beam, alive)`` and ``monitor_values()``):

- :class:`StrongBeam`: rigid sliced Gaussian bunch, crabbed centroid, hourglass;
- :class:`BeamBeam`: the 6-D weak-strong interaction (boost, synchro-beam mapping,
  Bassetti-Erskine kicks, luminosity);
- :class:`RadiationDamping`: lumped radiation damping and quantum excitation.

``theta_c`` is always the HALF crossing angle.
"""

from __future__ import annotations

from .boost import boost, inverse_boost
from .interaction import BeamBeam, revolution_frequency
from .radiation import (
    RadiationDamping,
    matched_gaussian,
    normal_mode_matrix,
    uncoupled_normal_mode_matrix,
)
from .strong_beam import StrongBeam, crabbed_centroid, equal_charge_slices

__all__ = ["BeamBeam", "RadiationDamping", "StrongBeam", "boost", "crabbed_centroid",
           "equal_charge_slices", "inverse_boost", "matched_gaussian", "normal_mode_matrix",
           "revolution_frequency", "uncoupled_normal_mode_matrix"]
