"""Matched Gaussian beams (above optics: uses the one-turn map and its normal modes)."""

from __future__ import annotations

import numpy as np

from ..errors import MadcrabError
from ..lattice import Lattice
from .particles import Particles


def matched_beam(lattice: Lattice, n: int, *, at: str | None = None,
                 emit_x: float | None = None, emit_y: float | None = None,
                 sigma_z: float | None = None, sigma_delta: float | None = None,
                 seed: int | None = None) -> Particles:
    """A Gaussian beam matched to the 6-D normal modes of the ring at ``at``.

    Each particle is drawn in normal-mode coordinates (a complex Gaussian amplitude per
    mode, ``<|a_k|^2> = emit_k``) and mapped with the eigenvector matrix of the one-turn
    map (:func:`madcrab.optics.normal_modes.eigenmodes`, ``v^H J v = i``):
    ``X = 2 Re sum_k a_k v_k``, so ``<X X^T> = 2 sum_k emit_k Re(v_k v_k^H)`` (for an
    uncoupled plane ``<x^2> = emit beta``).
    The closed-orbit crab (``x-z``) and momentum dispersion (``x-delta``) of the linear
    optics appear as the matching correlations.

    Parameters
    ----------
    lattice : Lattice
    n : int
        Number of particles.
    at : str, optional
        Element at whose exit the beam is matched (default: the start of the lattice).
    emit_x, emit_y : float, optional
        Mode emittances [m] (default the BEAM command's ``ex``, ``ey``).
    sigma_z, sigma_delta : float, optional
        Set the longitudinal mode emittance ``sigma_z sigma_delta`` [m] (default BEAM's
        ``sigt``, ``sige``); the ratio follows the ring's longitudinal optics.
    seed : int, optional

    The map is linear about the reference orbit (no closed-orbit offset is added).
    """
    from ..optics.maps import one_turn_map
    from ..optics.normal_modes import eigenmodes
    if n < 1:
        raise MadcrabError(f"matched_beam needs n >= 1 particles, got {n}")
    beam = lattice.beam
    ex = beam.ex if emit_x is None else float(emit_x)
    ey = beam.ey if emit_y is None else float(emit_y)
    sz = beam.sigt if sigma_z is None else float(sigma_z)
    sd = beam.sige if sigma_delta is None else float(sigma_delta)
    emits = np.array([ex, ey, sz * sd])
    if np.any(emits < 0):
        raise MadcrabError(f"emittances must be >= 0, got {emits}")
    m = one_turn_map(lattice, at=at)
    v, _ = eigenmodes(m)
    rng = np.random.default_rng(seed)
    a = (rng.normal(size=(3, n)) + 1j * rng.normal(size=(3, n))) * np.sqrt(emits / 2)[:, None]
    coords = 2.0 * np.real(v @ a)
    return Particles.from_coords(beam, coords)
