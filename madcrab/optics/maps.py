"""Transfer maps of a lattice: element maps, cumulative maps and one-turn maps.

All maps are 6x6 in ``(x, px, y, py, z, delta)`` (see ``PHYSICS.md``) and are handled as
``(n, 6, 6)`` arrays: the element maps come from the element classes (batched per element
family when :func:`madcrab.elements._core.linear_maps` is available), the cumulative
products are a log-depth parallel prefix product, so a 13,000-element ring is a few
batched matrix products rather than a Python loop.
"""

from __future__ import annotations

import numpy as np

from ..errors import MadcrabError
from ..lattice import Lattice
from ..symplectic import symplectic_inverse


def _batch_linear_maps():
    """The element layer's batched map builder, if it offers one."""
    try:
        from ..elements._core import linear_maps
    except ImportError:  # element layer without batching: one call per element
        return None
    return linear_maps


def element_maps(lattice: Lattice, delta: float = 0.0,
                 orbits: np.ndarray | None = None) -> np.ndarray:
    """Linear map of every element, ``(n, 6, 6)``.

    Parameters
    ----------
    lattice : Lattice
    delta : float
        Momentum offset dp/p0 about which to linearise (ignored where ``orbits`` is given).
    orbits : array (n, 6), optional
        Entrance orbit of each element; ``orbits[:, 5]`` is then the ``delta`` used.
    """
    elements = lattice.elements
    n = len(elements)
    if n == 0:
        raise MadcrabError(f"lattice {lattice.name!r} has no elements")
    if orbits is not None:
        orbits = np.asarray(orbits, dtype=float)
        if orbits.shape != (n, 6):
            raise MadcrabError(f"orbits must have shape ({n}, 6), got {orbits.shape}")
    batch = _batch_linear_maps()
    if batch is not None:
        return batch(elements, lattice.beam, delta, orbits)
    out = np.empty((n, 6, 6))
    for i, e in enumerate(elements):
        orb = None if orbits is None else orbits[i]
        out[i] = e.linear_map(lattice.beam, float(delta), orb)
    return out


def cumulative_maps(maps: np.ndarray) -> np.ndarray:
    """Cumulative products ``C_i = M_i M_(i-1) ... M_0`` of a sequence of maps.

    A Hillis-Steele parallel prefix: ``ceil(log2 n)`` batched matrix products over the
    whole array instead of ``n`` small ones in Python.

    Parameters
    ----------
    maps : array (n, k, k)

    Returns
    -------
    array (n, k, k)
        ``C[i]`` maps the entrance of element 0 to the exit of element ``i``.
    """
    c = np.array(maps, dtype=float, copy=True)
    n = len(c)
    step = 1
    while step < n:
        # right-hand side is evaluated from the old values before assignment
        c[step:] = c[step:] @ c[:-step]
        step *= 2
    return c


def map_product(maps: np.ndarray) -> np.ndarray:
    """The product ``M_(n-1) ... M_1 M_0`` of a sequence of maps, by pairwise (tree)
    reduction: ``log2 n`` batched products."""
    m = np.asarray(maps, dtype=float)
    if len(m) == 0:
        raise MadcrabError("map_product of an empty sequence")
    while len(m) > 1:
        if len(m) % 2:
            # an identity in front keeps the order and makes the length even
            m = np.concatenate([np.eye(m.shape[-1])[None], m])
        m = m[1::2] @ m[0::2]
    return m[0].copy()


def transfer_maps(lattice: Lattice, delta: float = 0.0,
                  orbit: np.ndarray | None = None) -> np.ndarray:
    """Element maps of ``lattice``, ``(n, 6, 6)`` in ``(x, px, y, py, z, delta)``.

    Parameters
    ----------
    lattice : Lattice
    delta : float
        Momentum offset dp/p0 (used when ``orbit`` is None).
    orbit : array (6,) or (n, 6), optional
        Either the orbit at the start (it is tracked through the lattice to linearise
        every element about it) or the entrance orbit of every element.
    """
    if orbit is not None:
        orbit = np.asarray(orbit, dtype=float)
        if orbit.shape == (6,):
            from ..tracking.orbit import track_orbit
            orbit = track_orbit(lattice, orbit)[:-1]
    return element_maps(lattice, delta, orbit)


def one_turn_map(lattice: Lattice, at: int | str | None = None, delta: float = 0.0,
                 orbit: np.ndarray | None = None) -> np.ndarray:
    """One-turn map (6x6, ``(x, px, y, py, z, delta)``) of a ring.

    Parameters
    ----------
    lattice : Lattice
    at : int or str, optional
        Element (index or name, ``"name:2"`` for the second occurrence) at whose *exit*
        the map is taken; default: the start of the lattice.
    delta : float
        Momentum offset dp/p0 about which to linearise (on the reference orbit).
    orbit : array (6,) or (n, 6), optional
        Orbit at the start or entrance orbits (see :func:`transfer_maps`), e.g. the
        closed orbit from :mod:`madcrab.optics.closed_orbit`.
    """
    maps = transfer_maps(lattice, delta, orbit)
    if at is None:
        return map_product(maps)
    i = lattice.index(at) if isinstance(at, str) else int(at)
    n = len(maps)
    if not -n <= i < n:
        raise MadcrabError(f"element index {i} out of range for {n} elements")
    i %= n
    # the turn from the exit of element i: elements i+1..n-1, then 0..i
    order = np.concatenate([np.arange(i + 1, n), np.arange(0, i + 1)])
    return map_product(maps[order])


def one_turn_maps_along(cumulative: np.ndarray) -> np.ndarray:
    """One-turn map at the exit of every element from the cumulative maps:
    ``M_i = C_i M C_i^-1`` with ``M = C_(n-1)``, shape ``(n, 6, 6)``."""
    total = cumulative[-1]
    return cumulative @ total @ symplectic_inverse(cumulative)
