"""madcrab: MAD-X lattices, 6-D linear optics, crab and momentum dispersion, IR checks.

Coordinates are ``(x, px, y, py, z, delta)``: ``z > 0`` ahead of the reference particle,
``delta = dp/p0``. Lengths in m, angles in rad; MAD-X input units (MV, MHz, GeV) on
element attributes. Crossing angles are half angles unless a name says otherwise.
"""

from __future__ import annotations

import importlib

from ._version import __version__ as __version__
from .beam import Beam
from .errors import (
    LostParticleError,
    MadcrabError,
    MadcrabWarning,
    MadxCycleError,
    MadxElementError,
    MadxError,
    MadxFileError,
    MadxKeywordError,
    MadxNameError,
    MadxSyntaxError,
    MadxUnsupportedError,
    MadxWarning,
    SequenceError,
    UnstableLatticeError,
)
from .lattice import Lattice

# Public functions live in their layers; import them on first use so that
# ``import madcrab`` stays fast.
_LAZY = {
    "load": "madcrab.madx.api",
    "loads": "madcrab.madx.api",
    "twiss": "madcrab.optics.twiss",
    "write_tfs": "madcrab.optics.tfs",
    "read_tfs": "madcrab.optics.tfs",
    "survey": "madcrab.optics.survey",
    "to_xtrack": "madcrab.export.xtrack",
    "one_turn_map": "madcrab.optics.maps",
    "transfer_maps": "madcrab.optics.maps",
    "dispersion": "madcrab.optics.lattice_dispersion",
    "RingMaps": "madcrab.optics.ring_maps",
    "decoupling_matrix": "madcrab.optics.dispersion",
    "decoupled_map": "madcrab.optics.dispersion",
    "check_ir": "madcrab.ir.check",
    "IRReport": "madcrab.ir.report",
    "IRCheckError": "madcrab.errors",
    "StrongBeam": "madcrab.beambeam",
    "BeamBeam": "madcrab.beambeam",
    "RadiationDamping": "madcrab.beambeam",
    "Particles": "madcrab.tracking",
    "Tracker": "madcrab.tracking",
    "matched_beam": "madcrab.tracking",
}
#: subpackages reached as attributes (``madcrab.scan(...)`` is callable: see madcrab.scan)
_SUBPACKAGES = {"scan"}


def __getattr__(name: str):
    if name in _SUBPACKAGES:
        return importlib.import_module(f"madcrab.{name}")
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'madcrab' has no attribute {name!r}")
    return getattr(importlib.import_module(module), name)


def __dir__() -> list[str]:
    """The public API (lazy exports included), so that ``dir(madcrab)`` and
    ``help(madcrab)`` list it."""
    return sorted(set(__all__) | {"__version__"})


__all__ = [
    "Beam", "Lattice", "LostParticleError", "MadcrabError", "MadcrabWarning",
    "MadxCycleError", "MadxElementError", "MadxError", "MadxFileError", "MadxKeywordError",
    "MadxNameError", "MadxSyntaxError", "MadxUnsupportedError", "MadxWarning",
    "SequenceError",
    "UnstableLatticeError", *_LAZY, *_SUBPACKAGES,
]
