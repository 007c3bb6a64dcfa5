"""A ring's linear maps with its crab cavities on and off, about the orbit they see.

:class:`RingMaps` answers the questions the IR check and :func:`madcrab.dispersion` ask of
a ring: the element maps linearised about the closed orbit (crab cavities as in the
lattice, or switched off), the map of a section between two points, the one-turn map at
a point, and the closed-orbit crab dispersion ``zeta`` and momentum dispersion ``eta``
there (paper Eq. definitionOfCrabDispersion). Everything is computed once and cached.

Points. Point ``k`` is the entrance of element ``k`` (the exit of element ``k - 1``);
point ``n`` (the end of the lattice) is point ``0`` of the next turn. A section from
``p`` to ``q`` goes forward around the ring (``q < p`` wraps through the end).

Orbits (``orbit=``):

* ``"closed"`` (default): the 6-D closed orbit (:func:`closed_orbit.closed_orbit_6d`,
  the search :func:`madcrab.twiss` with ``method="6d"`` uses) when an RF cavity is on,
  else the 4-D closed orbit at ``delta = 0`` (a ring whose longitudinal focusing is a
  MATRIX element, as the paper's models). The crab-off state has its own closed orbit
  (crab cavities with ``VOLT = 0``). A lattice with an element that cannot be tracked
  (a matrix-only stand-in) is linearised about the design orbit; :attr:`orbit_kind`
  says so.
* ``"design"``: every element about the design orbit ``x = 0`` (the paper's idealised
  models; a closed-orbit distortion through sextupoles is then missed).

Sections are direct (pairwise-tree) products of the element maps; ``C_q C_p^-1`` with the
symplectic inverse of the cumulative products (:meth:`section_from_cumulative`) is the
cheap alternative for many sections: the two agree to 4e-11 relative on
``crab_ir_dispersion.seq``, 1e-11 on ``eic_like_ring.seq``, 7e-15 on
``orbit_crab_ring.seq`` (measured by ``tests/test_ring_maps.py``); the direct products are
the default.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np

from ..errors import MadcrabError
from ..lattice import Lattice
from ..symplectic import symplectic_inverse
from .closed_orbit import closed_orbit_4d, closed_orbit_6d, has_active_rf
from .dispersion import ClosedOrbitDispersion, closed_orbit_dispersion
from .maps import cumulative_maps, element_maps, map_product

__all__ = ["CRAB_KEYWORD", "ORBIT_COLUMNS", "RingMaps", "RingOrbit", "crab_off_lattice"]

#: keyword of the elements switched off for the crab-off maps
CRAB_KEYWORD = "crabcavity"
#: orbit coordinates, madcrab's (Xsuite's) names
ORBIT_COLUMNS = ("x", "px", "y", "py", "z", "delta")


@dataclass
class RingOrbit:
    """The orbit the maps are linearised about.

    Attributes
    ----------
    entrance : array (n + 1, 6)
        ``(x, px, y, py, z, delta)`` [m, rad, m, rad, m, 1] at every point (element
        entrance; the last row is the end of the lattice).
    kind : str
        ``"6-D closed orbit"``, ``"4-D closed orbit (delta = 0)"`` or ``"design orbit"``
        (with the reason when the closed orbit was asked for).
    """

    entrance: np.ndarray
    kind: str

    def at(self, point: int) -> np.ndarray:
        """The orbit at a point (6 coordinates)."""
        return self.entrance[point % (len(self.entrance) - 1)].copy()

    @property
    def max_abs(self) -> np.ndarray:
        """``max |coordinate|`` along the ring, per coordinate (6)."""
        return np.abs(self.entrance).max(axis=0)


def crab_off_lattice(lattice: Lattice) -> Lattice:
    """A copy of ``lattice`` with every crab cavity at ``VOLT = 0`` (copies of the
    cavities; the lattice itself is not touched)."""
    elements = []
    for e in lattice.elements:
        if e.keyword == CRAB_KEYWORD:
            e = copy.copy(e)
            e.volt = 0.0
            if hasattr(e, "_mcache"):
                e._mcache = None
        elements.append(e)
    return Lattice(elements, lattice.beam, name=lattice.name)


def _orbit(lattice: Lattice, orbit: str) -> RingOrbit:
    n = len(lattice.elements)
    design = np.zeros((n + 1, 6))
    if orbit == "design":
        return RingOrbit(design, "design orbit")
    try:
        if has_active_rf(lattice):
            return RingOrbit(closed_orbit_6d(lattice).entrance, "6-D closed orbit")
        co = closed_orbit_4d(lattice, 0.0)
        return RingOrbit(co.entrance, "4-D closed orbit (delta = 0, no RF cavity on)")
    except NotImplementedError as exc:
        return RingOrbit(design, f"design orbit ({exc}: no closed-orbit search)")


class RingMaps:
    """Linear maps of a ring with the crab cavities on (as in the lattice) and off.

    Parameters
    ----------
    lattice : Lattice
    orbit : {"closed", "design"}
        What the element maps are linearised about (see the module docstring).

    Every method takes ``crab=True`` (the lattice as given) or ``crab=False`` (every
    CRABCAVITY at ``VOLT = 0``, about its own closed orbit).
    """

    def __init__(self, lattice: Lattice, orbit: str = "closed"):
        if orbit not in ("closed", "design"):
            raise MadcrabError(f"orbit must be 'closed' or 'design', got {orbit!r}")
        if not lattice.elements:
            raise MadcrabError(f"lattice {lattice.name!r} has no elements")
        self.lattice = lattice
        self.orbit_mode = orbit
        self.n = len(lattice.elements)
        self._cache: dict[tuple, object] = {}

    # ------------------------------------------------------------------ per state
    def _state_lattice(self, crab: bool) -> Lattice:
        key = ("lattice", crab)
        if key not in self._cache:
            self._cache[key] = self.lattice if crab else crab_off_lattice(self.lattice)
        return self._cache[key]

    def orbit(self, crab: bool = True) -> RingOrbit:
        """The orbit of that state (cached)."""
        key = ("orbit", crab)
        if key not in self._cache:
            self._cache[key] = _orbit(self._state_lattice(crab), self.orbit_mode)
        return self._cache[key]

    def orbit_kind(self, crab: bool = True) -> str:
        """What the maps of that state are linearised about, in words."""
        return self.orbit(crab).kind

    def maps(self, crab: bool = True) -> np.ndarray:
        """Element maps ``(n, 6, 6)`` linearised about :meth:`orbit` (cached)."""
        key = ("maps", crab)
        if key not in self._cache:
            lat = self._state_lattice(crab)
            entrance = self.orbit(crab).entrance
            orbits = None if not np.any(entrance) else entrance[:-1]
            self._cache[key] = np.asarray(element_maps(lat, orbits=orbits), dtype=float)
        return self._cache[key]

    def cumulative(self, crab: bool = True) -> np.ndarray:
        """``C[k]``, the map from point 0 to point ``k``, ``(n + 1, 6, 6)`` (``C[0] = 1``)."""
        key = ("cumulative", crab)
        if key not in self._cache:
            c = np.empty((self.n + 1, 6, 6))
            c[0] = np.eye(6)
            c[1:] = cumulative_maps(self.maps(crab))
            self._cache[key] = c
        return self._cache[key]

    # ------------------------------------------------------------------ products
    def _indices(self, p: int, q: int) -> np.ndarray:
        n = self.n
        p, q = p % n, q % n
        return np.r_[p:q] if q >= p else np.r_[p:n, 0:q]

    def section(self, p: int, q: int, crab: bool = True) -> np.ndarray:
        """Map from point ``p`` to point ``q``, forward around the ring (identity when
        ``p == q``); direct product, cached."""
        key = ("section", p % self.n, q % self.n, crab)
        if key not in self._cache:
            idx = self._indices(p, q)
            self._cache[key] = (np.eye(6) if len(idx) == 0
                                else map_product(self.maps(crab)[idx]))
        return self._cache[key]

    def section_from_cumulative(self, p: int, q: int, crab: bool = True) -> np.ndarray:
        """The same map as :meth:`section` from the cumulative products,
        ``C_q C_p^-1`` (``C_q C_n C_p^-1`` across the end), symplectic inverse."""
        c = self.cumulative(crab)
        p, q = p % self.n, q % self.n
        inv_p = symplectic_inverse(c[p])
        return c[q] @ inv_p if q >= p else c[q] @ c[self.n] @ inv_p

    def one_turn(self, p: int, crab: bool = True) -> np.ndarray:
        """One-turn map at point ``p`` (cached)."""
        key = ("one_turn", p % self.n, crab)
        if key not in self._cache:
            p %= self.n
            self._cache[key] = map_product(self.maps(crab)[np.r_[p:self.n, 0:p]])
        return self._cache[key]

    def closed(self, p: int, crab: bool = True, method: str = "eigen") -> ClosedOrbitDispersion:
        """Closed-orbit ``zeta``, ``eta`` (and the tunes) at point ``p`` (cached)."""
        key = ("closed", p % self.n, crab, method)
        if key not in self._cache:
            self._cache[key] = closed_orbit_dispersion(self.one_turn(p, crab), method=method)
        return self._cache[key]
