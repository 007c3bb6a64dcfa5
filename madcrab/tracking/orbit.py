"""``track_orbit``: a few particles through the elements' ``orbit_step`` (MAD-X TWISS's
orbit: their ``track``, or the second-order map where MAD-X uses one), keeping the
orbit at every element entrance (the closed-orbit searches of :mod:`madcrab.optics`
use it; it sits in the tracking core, below optics)."""

from __future__ import annotations

import numpy as np

from ..errors import LostParticleError
from ..lattice import Lattice

#: Orbits larger than this [m or rad] count as lost (MAD-X's orbit limit is 1e1).
ORBIT_LIMIT = 1.0


def track_orbit(lattice: Lattice, start: np.ndarray, fixed_momentum: bool = False,
                fast: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """Track particles through the lattice and keep the orbit at every element entrance.

    Parameters
    ----------
    lattice : Lattice
    start : array (6,) or (6, k)
        Start coordinates ``(x, px, y, py, z, delta)`` of ``k`` particles.
    fixed_momentum : bool
        4-D mode: ``z`` and ``delta`` are restored after every element, so RF cavities
        do not change the momentum (MAD-X's 4-D TWISS holds ``deltap`` fixed).
    fast : (indices, maps), optional
        From :func:`fast_maps` (4-D mode only): these elements are applied as their
        linear maps (one map set per particle column).

    Returns
    -------
    array (n + 1, 6) or (n + 1, 6, k)
        Row ``i`` is the entrance of element ``i``; the last row is the exit of the last.

    Raises
    ------
    LostParticleError
        When the orbit exceeds :data:`ORBIT_LIMIT` or becomes NaN (naming the element).
    """
    start = np.asarray(start, dtype=float)
    single = start.ndim == 1
    coords = start.reshape(6, -1).copy()
    n = len(lattice.elements)
    out = np.empty((n + 1, 6, coords.shape[1]))
    beam = lattice.beam
    zd = coords[4:6].copy()
    lookup: dict[int, int] = {}
    if fast is not None and fixed_momentum:
        lookup = {int(i): j for j, i in enumerate(fast[0])}
        fmaps = fast[1]
        kcols = coords.shape[1]
    with np.errstate(over="ignore", invalid="ignore"):
        for i, e in enumerate(lattice.elements):
            out[i] = coords
            j = lookup.get(i)
            if j is None:
                e.orbit_step(coords, beam)
            else:
                for c in range(kcols):
                    coords[:, c] = fmaps[c, j] @ coords[:, c]
            if fixed_momentum:
                coords[4:6] = zd
    out[n] = coords
    bad = ~np.isfinite(out) | (np.abs(out[:, :4]).max(axis=1, keepdims=True) > ORBIT_LIMIT)
    if bad.any():
        i = int(np.argwhere(bad.any(axis=(1, 2)))[0, 0])
        name = lattice.elements[min(i, n - 1)].name
        raise LostParticleError(
            f"orbit search: the particle is lost at element {i} ({name!r}): "
            f"orbit {out[i, :, 0]} beyond {ORBIT_LIMIT:g} (no closed orbit?)")
    return out[:, :, 0] if single else out
