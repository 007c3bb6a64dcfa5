"""Particles: a structure of arrays ``(x, px, y, py, z, delta)`` over one ``(6, n)`` array.

Coordinates are madcrab's ``(x, px, y, py, z, delta)``: ``x, y`` [m], ``px, py`` the
transverse momenta over ``p0`` [rad], ``z`` [m] with ``z > 0`` ahead of the reference
particle (Xsuite's ``zeta``), ``delta = dp/p0``. The attributes ``x ... delta`` are views
into the rows of :attr:`Particles.coords`, so kernels work on the whole array at once.
The array module is taken from the arrays (``numpy`` today; a CuPy array goes through
the same code).
"""

from __future__ import annotations

import numpy as np

from ..beam import Beam
from ..errors import MadcrabError

COORDS = ("x", "px", "y", "py", "z", "delta")


def array_module(a):
    """The array module of ``a`` (``numpy``, or ``cupy`` for a CuPy array)."""
    mod = type(a).__module__.split(".")[0]
    if mod == "cupy":  # pragma: no cover - no GPU in the test environment
        import cupy
        return cupy
    return np


class Particles:
    """Particles of one bunch, tracked in place.

    Parameters
    ----------
    beam : Beam
        The reference particle (``lattice.beam``).
    x, px, y, py, z, delta : array_like or float
        Coordinates (broadcast to a common length ``n``; ``n = 1`` if all scalar).

    Attributes
    ----------
    coords : array (6, n), float64
        The coordinates; ``x ... delta`` are views of its rows.
    alive : array (n,) of bool
    lost_turn : array (n,) of int
        Turn at which the particle was lost (-1 while alive).
    lost_element : array (n,) of int
        Index in ``lattice.elements`` of the element after which it was found beyond the
        aperture (-1 while alive).
    turn : int
        Number of turns tracked so far (a resumed run continues from it).
    """

    def __init__(self, beam: Beam, x=0.0, px=0.0, y=0.0, py=0.0, z=0.0, delta=0.0):
        if not isinstance(beam, Beam):
            raise MadcrabError(f"Particles needs a Beam (lattice.beam), got {type(beam).__name__}")
        cols = [np.asarray(v, dtype=np.float64) for v in (x, px, y, py, z, delta)]
        try:
            cols = np.broadcast_arrays(*cols)
        except ValueError:
            shapes = {k: np.shape(v) for k, v in zip(COORDS, cols, strict=True)}
            raise MadcrabError(f"Particles: coordinates of different lengths {shapes}") from None
        if cols[0].ndim > 1:
            raise MadcrabError(f"Particles: coordinates must be 1-D, got shape {cols[0].shape}")
        n = max(cols[0].size, 1)
        self.beam = beam
        self.coords = np.empty((6, n), dtype=np.float64)
        for i, c in enumerate(cols):
            self.coords[i] = c.reshape(-1) if c.size else 0.0
        bad = ~np.isfinite(self.coords)
        if bad.any():
            i, j = np.argwhere(bad)[0]
            raise MadcrabError(f"Particles: {COORDS[i]} of particle {j} is {self.coords[i, j]}")
        self.alive = np.ones(n, dtype=bool)
        self.lost_turn = np.full(n, -1, dtype=np.int64)
        self.lost_element = np.full(n, -1, dtype=np.int64)
        self.turn = 0

    @classmethod
    def from_coords(cls, beam: Beam, coords: np.ndarray) -> Particles:
        """Particles from a ``(6, n)`` array (copied)."""
        coords = np.asarray(coords, dtype=np.float64)
        if coords.ndim != 2 or coords.shape[0] != 6:
            raise MadcrabError(f"coords must have shape (6, n), got {coords.shape}")
        return cls(beam, *coords)

    def __len__(self) -> int:
        return self.coords.shape[1]

    @property
    def n(self) -> int:
        """Number of particles (alive or lost)."""
        return self.coords.shape[1]

    @property
    def n_alive(self) -> int:
        """Number of particles still alive."""
        return int(self.alive.sum())

    def copy(self) -> Particles:
        """An independent copy."""
        p = Particles.from_coords(self.beam, self.coords)
        p.alive = self.alive.copy()
        p.lost_turn = self.lost_turn.copy()
        p.lost_element = self.lost_element.copy()
        p.turn = self.turn
        return p

    def to_dataframe(self):
        """The particles as a DataFrame (columns ``x ... delta alive lost_turn
        lost_element``)."""
        import pandas as pd
        d = {k: self.coords[i] for i, k in enumerate(COORDS)}
        d.update(alive=self.alive, lost_turn=self.lost_turn, lost_element=self.lost_element)
        return pd.DataFrame(d)

    def __repr__(self) -> str:
        return f"Particles(n={self.n}, alive={self.n_alive}, turn={self.turn})"


def _coord_property(i: int, name: str):
    def get(self):
        return self.coords[i]

    def set_(self, value):
        self.coords[i] = value
    return property(get, set_, doc=f"``{name}`` of every particle (a view of ``coords[{i}]``).")


for _i, _name in enumerate(COORDS):
    setattr(Particles, _name, _coord_property(_i, _name))
