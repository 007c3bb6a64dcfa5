"""Field-free elements: DRIFT, MARKER, monitors, instruments, placeholders, collimators
and BEAMBEAM (a marker for madcrab's optics)."""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from ..beam import Beam
from ._core import MapElement, ThinIdentity, drift_factor, eye_maps
from ._steps import DRIFT, ops_kernel
from .base import register


def drift_maps(length: np.ndarray, beam: Beam, delta: np.ndarray,
               px: np.ndarray | None = None, py: np.ndarray | None = None) -> np.ndarray:
    """Linear maps of drifts of ``length`` [m] about momentum offset ``delta`` (and
    transverse momenta ``px``, ``py`` of the orbit, default 0): the Jacobian of
    :func:`drift_track`.

    Expanded (paraxial) Hamiltonian, MAD-X's TWISS model (tmdrf): ``x' = px/(1+delta)``;
    ``r56 = l / gamma0^2`` on momentum (MAD-X ``l / (beta0 gamma0)^2`` in ``(t, pt)``),
    off momentum ``l beta0 m^2 / (P^2 E)`` at ``P = p0 (1 + delta)``. About an orbit
    with ``px != 0`` the ``z`` row gets the terms MAD-X adds from its second-order map
    (``z`` conjugate to ``delta``: the transverse path length is not scaled by
    ``beta0/beta``, so the map is symplectic in ``(z, delta)`` at any ``delta``).
    """
    length = np.asarray(length, dtype=float)
    delta = np.asarray(delta, dtype=float)
    p = 1.0 + delta
    m = eye_maps(length.size)
    m[:, 0, 1] = length / p
    m[:, 2, 3] = m[:, 0, 1]
    fac = drift_factor(beam, delta)
    m[:, 4, 5] = length * fac
    if px is not None or py is not None:
        px = np.zeros_like(length) if px is None else np.asarray(px, dtype=float)
        py = np.zeros_like(length) if py is None else np.asarray(py, dtype=float)
        p2 = px * px + py * py
        m[:, 0, 5] = -length * px / p**2
        m[:, 2, 5] = -length * py / p**2
        m[:, 4, 1] = m[:, 0, 5]
        m[:, 4, 3] = m[:, 2, 5]
        m[:, 4, 5] += length * p2 / p**3
    return m


def drift_maps_about(length: np.ndarray, beam: Beam, delta: np.ndarray,
                     orbits: np.ndarray | None) -> np.ndarray:
    """:func:`drift_maps` about entrance ``orbits`` ``(n, 6)`` (their ``px``, ``py``),
    or about the reference orbit at ``delta`` when None (a family's ``_maps``)."""
    if orbits is None:
        return drift_maps(length, beam, delta)
    return drift_maps(length, beam, delta, orbits[:, 1], orbits[:, 3])


def drift_kernel(length: float, beam: Beam):
    """:func:`drift_track` of ``length`` [m] with the reference constants evaluated once:
    a function ``coords (6, n) -> None`` (in place). Expanded Hamiltonian
    ``H = (px^2 + py^2) / (2 (1 + delta)) + f(delta)``, solved exactly
    (:func:`madcrab.elements._steps.drift_step`)."""
    return ops_kernel((DRIFT, drift_parameters(float(length), beam)))


def drift_parameters(length, beam: Beam) -> tuple:
    """The parameters of :func:`madcrab.elements._steps.drift_step`:
    ``(l, beta0, 1/(beta0 gamma0)^2)`` (``length`` a float or an array)."""
    return length, beam.beta, 1.0 / (beam.beta * beam.gamma) ** 2


def drift_track(coords: np.ndarray, length: float, beam: Beam) -> None:
    """Expanded-Hamiltonian drift of particles ``(6, n)`` in place (the model of
    :func:`drift_maps`, exact in that model): ``x += l px/(1+delta)`` and
    ``z += l (1 - beta0/beta(delta)) - l (px^2+py^2)/(2 (1+delta)^2)``."""
    if length == 0.0:
        return
    drift_kernel(length, beam)(coords)


class _FieldFree(MapElement):
    """A drift of length ``l`` (zero length: identity)."""

    map_params: ClassVar[tuple[str, ...]] = ()
    orbit_dependent = True
    track_is_kernel = True
    cuttable = True   # MAD-X's tmdrf at the slice length

    @classmethod
    def _maps(cls, elems, beam, delta, orbits):
        return drift_maps_about(np.array([float(e.l) for e in elems]), beam, delta, orbits)

    def track(self, coords: np.ndarray, beam: Beam) -> None:
        """Drift of length ``l`` (see :func:`drift_track`)."""
        drift_track(coords, float(self.l), beam)

    def drift_length(self) -> float | None:
        """``l``: a field-free element is a drift."""
        return float(self.l)

    def kernel(self, beam: Beam, *, crab_linear: bool = False):
        """:func:`drift_kernel` of length ``l``."""
        return drift_kernel(float(self.l), beam)


@register
class Drift(_FieldFree):
    """MAD-X DRIFT: a field-free straight section of length ``l`` [m]."""

    keyword = "drift"
    parameters: ClassVar[dict[str, object]] = {}


@register
class Marker(ThinIdentity, _FieldFree):
    """MAD-X MARKER: zero length, identity map."""

    keyword = "marker"
    parameters: ClassVar[dict[str, object]] = {}

    orbit_dependent = False

    def track(self, coords: np.ndarray, beam: Beam) -> None:
        """Nothing happens at a marker."""

    def orbit_ops(self, beam: Beam) -> tuple[list, None]:
        """No operation."""
        return [], None

    def drift_length(self) -> float | None:
        """A marker is a drift of length 0."""
        return 0.0


@register
class Monitor(_FieldFree):
    """MAD-X MONITOR, HMONITOR, VMONITOR, INSTRUMENT, PLACEHOLDER: a drift of length ``l``."""

    keyword = "monitor"
    aliases = ("hmonitor", "vmonitor", "instrument", "placeholder", "blmonitor")
    parameters: ClassVar[dict[str, object]] = {}


@register
class Collimator(_FieldFree):
    """MAD-X COLLIMATOR, RCOLLIMATOR, ECOLLIMATOR: a drift of length ``l`` (apertures are
    kept as common attributes)."""

    keyword = "collimator"
    aliases = ("rcollimator", "ecollimator")
    parameters: ClassVar[dict[str, object]] = {"xsize": 0.0, "ysize": 0.0}

