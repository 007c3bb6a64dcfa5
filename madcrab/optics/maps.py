"""Transfer maps of a lattice: element maps, cumulative maps and one-turn maps.

All maps are 6x6 in ``(x, px, y, py, z, delta)`` (see ``docs/physics.md``) and are handled as
``(n, 6, 6)`` arrays: the element maps come from the element classes (batched per element
family by :func:`madcrab.elements._core.linear_maps`), the cumulative
products are a log-depth parallel prefix product, so a 13,000-element ring is a few
batched matrix products rather than a Python loop.
"""

from __future__ import annotations

import numpy as np

from ..elements._core import from_madx_map, linear_maps, map_options
from ..elements.misalign import FrameShift, node_frame_shifts
from ..elements.special import madx_affine_track
from ..errors import MadcrabError
from ..lattice import Lattice


def element_maps(lattice: Lattice, delta: float = 0.0,
                 orbits: np.ndarray | None = None, *, frames_move_orbit: bool = True,
                 **options: object) -> np.ndarray:
    """Linear map of every element, ``(n, 6, 6)``.

    Parameters
    ----------
    lattice : Lattice
    delta : float
        Momentum offset dp/p0 about which to linearise (ignored where ``orbits`` is given).
    orbits : array (n, 6), optional
        Entrance orbit of each element; ``orbits[:, 5]`` is then the ``delta`` used.
    frames_move_orbit : bool
        A misaligned element's map is taken about the orbit its entrance frame change
        makes (MAD-X's TWISS); False: about the orbit it enters with (MAD-X's ``tmrefe``,
        the maps of its probe's ``dtbyds``: ``tmfrst`` without tracking the orbit,
        measured in MAD-X 5.09, see :func:`~madcrab.optics.twiss.madx_dtbyds`).
    **options
        Map options (:data:`madcrab.elements._core.MAP_OPTIONS`, e.g.
        ``madx_chromatic=False``); they override ``lattice.options``.
    """
    elements = lattice.elements
    n = len(elements)
    if n == 0:
        raise MadcrabError(f"lattice {lattice.name!r} has no elements")
    if orbits is not None:
        orbits = np.asarray(orbits, dtype=float)
        if orbits.shape != (n, 6):
            raise MadcrabError(f"orbits must have shape ({n}, 6), got {orbits.shape}")
    opts = {**getattr(lattice, "options", {}), **options}
    maps = linear_maps(elements, lattice.beam, delta, orbits, **opts)
    shifts = node_frame_shifts(lattice)
    if shifts:
        _misaligned_maps(lattice, maps, shifts, delta, orbits, opts, frames_move_orbit)
    return maps


def _misaligned_maps(lattice: Lattice, maps: np.ndarray, shifts: dict, delta: float,
                     orbits: np.ndarray | None, opts: dict, move: bool = True) -> None:
    """The maps of the misaligned nodes in ``maps``, replaced by MAD-X's ``X M E``: the
    entrance frame change ``E`` (tmali1), the element's map ``M`` about the orbit
    ``E`` makes, the exit one ``X`` (tmali2). The frame changes of all nodes at once,
    as :class:`~madcrab.elements.misalign.FrameShift` computes one: ``S R S^-1`` in the
    probe's momenta at the orbit's ``delta`` (MAD-X's TWISS at ``deltap``, option
    ``madx_chromatic``), the orbit moved as its TWISS orbit
    (:meth:`~madcrab.elements.special._AffineMadx.orbit_step`: in MAD-X's coordinates of
    the probe at ``probe_delta``, or at the orbit's ``delta``; ``madx_chromatic=False``:
    on the canonical momenta, as tracked; not moved without ``move``)."""
    beam = lattice.beam
    index = np.fromiter(shifts, dtype=np.int64, count=len(shifts))
    inside = np.zeros((len(index), 6))
    inside[:, 5] = delta
    if orbits is not None:
        inside[:] = orbits[index]
    entrances = [shifts[i][0].madx_map(beam) for i in index.tolist()]
    exits = [shifts[i][1].madx_map(beam) for i in index.tolist()]
    m_in = from_madx_map(np.stack([r for _, r in entrances]), beam.beta)
    m_out = from_madx_map(np.stack([r for _, r in exits]), beam.beta)
    opts = map_options(opts)
    probe = None
    if opts["madx_chromatic"]:
        probe = inside[:, 5] if opts["probe_delta"] is None else float(opts["probe_delta"])
    moved = np.ascontiguousarray(inside.T)
    if move:
        madx_affine_track(np.stack([k for k, _ in entrances]),
                          np.stack([r for _, r in entrances]), moved, beam, probe=probe)
    moved = moved.T
    if opts["madx_chromatic"]:
        t = FrameShift._conformal(moved[:, 5])
        conformal = t[:, None, :] / t[:, :, None]
        m_in, m_out = m_in * conformal, m_out * conformal
    body = linear_maps([lattice.elements[i] for i in index.tolist()], beam, delta, moved,
                       **opts)
    maps[index] = m_out @ body @ m_in


def cumulative_maps(maps: np.ndarray) -> np.ndarray:
    """Cumulative products ``C_i = M_i M_(i-1) ... M_0`` of a sequence of maps.

    Blocked prefix product: the ``n`` maps are cut into about ``sqrt(n)`` blocks of
    ``b`` maps; the running products inside all blocks are ``b`` batched products (one
    per position in the block), the block totals are chained (``n / b`` small products)
    and each block is then carried by its predecessors' product (one batched product).
    That is about ``2 n`` matrix products in ``2 sqrt(n)`` NumPy calls, against
    ``n log2 n`` for a parallel (Hillis-Steele) prefix; the order of the factors is the
    sequential one, as MAD-X's.

    Parameters
    ----------
    maps : array (n, k, k)

    Returns
    -------
    array (n, k, k)
        ``C[i]`` maps the entrance of element 0 to the exit of element ``i``.
    """
    m = np.asarray(maps, dtype=float)
    n, k = len(m), m.shape[-1]
    if n == 0:
        return m.copy()
    b = max(1, int(np.sqrt(n)))
    nb = -(-n // b)
    if nb * b != n:   # identities at the end fill the last block
        m = np.concatenate([m, np.broadcast_to(np.eye(k), (nb * b - n, k, k))])
    blocks = m.reshape(nb, b, k, k)
    c = np.empty_like(blocks)
    c[:, 0] = blocks[:, 0]
    for j in range(1, b):
        np.matmul(blocks[:, j], c[:, j - 1], out=c[:, j])
    before = np.empty((nb, k, k))   # product of all the blocks before block i
    before[0] = np.eye(k)
    for i in range(1, nb):
        before[i] = c[i - 1, -1] @ before[i - 1]
    c[1:] = c[1:] @ before[1:, None]
    return c.reshape(nb * b, k, k)[:n].copy() if nb * b != n else c.reshape(n, k, k)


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

