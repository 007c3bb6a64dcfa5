"""Element families: one small class each (parameters, linear map, tracking kick).

Importing this package registers every family in :data:`ELEMENT_TYPES`. Maps are 6x6
in ``(x, px, y, py, z, delta)``; :func:`linear_maps` builds those of many elements at
once (vectorised per family), :func:`from_madx_map` / :func:`to_madx_map` convert a map
from / to MAD-X's ``(x, px, y, py, t, pt)``.
"""

from ._core import from_madx_map, linear_maps, to_madx_map
from .base import ELEMENT_TYPES, Element, element_class, register
from .beambeam_lens import BeamBeam
from .bends import DipEdge, RBend, SBend
from .drift import Collimator, Drift, Marker, Monitor
from .kickers import Kicker
from .magnets import Multipole, Octupole, Quadrupole, Sextupole, Solenoid
from .rf import CrabCavity, RFCavity, RFMultipole, TWCavity
from .special import (
    ChangeRef,
    ElSeparator,
    Matrix,
    NLLens,
    SRotation,
    Translation,
    Wire,
    XRotation,
    YRotation,
)

__all__ = [
    "ELEMENT_TYPES", "BeamBeam", "ChangeRef", "Collimator",
    "CrabCavity", "DipEdge", "Drift", "ElSeparator", "Element", "Kicker", "Marker",
    "Matrix", "Monitor", "Multipole", "NLLens", "Octupole", "Quadrupole", "RBend",
    "RFCavity", "RFMultipole", "SBend", "SRotation", "Sextupole", "Solenoid",
    "TWCavity", "Translation", "Wire", "XRotation", "YRotation", "element_class",
    "from_madx_map", "linear_maps", "register", "to_madx_map",
]
