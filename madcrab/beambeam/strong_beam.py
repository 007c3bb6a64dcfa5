"""The strong beam of a weak-strong simulation: a rigid bunch cut into Gaussian slices.

Paper Sec. weak-strong: the ion (proton) bunch is rigid; each longitudinal slice is a
2-D Gaussian in ``x-y``; its horizontal centroid in the head-on (boosted) frame is

    x_i(z) = -theta_c [ (4/3) sin(k z) / k - (1/3) sin(2 k z) / (2 k) - z ]     (paper Eq.
    of the ion centroid, second-harmonic crab; ``k = 2 pi f / c`` of the ion crabs)

with ``theta_c`` the HALF crossing angle. Slice sizes follow the strong beam's own beta
functions through the collision (hourglass): at the IP the slice has
``Sigma_11 = eps_x beta*_x``, ``Sigma_22 = eps_x / beta*_x`` (a waist), and the
interaction element transports them to each collision point (as xfields'
``BeamBeamBiGaussian3D`` does).

Coordinates of the strong slices are given in the strong beam's own accelerator frame at
the IP, in the weak beam's sign conventions (``z > 0`` ahead): a slice at ``z_i`` has its
centroid at ``x_lab = x_star(z_i) - tan(theta_c) z_i``, so that the Hirata boost
(``x* = x + tan(theta_c) z``) puts it at ``x_star(z_i)``. Without crab cavities
(``crab="off"``) the strong bunch is straight in the lab, ``x* = tan(theta_c) z``: the
separation at a collision point ``S`` away from the IP is the crossing's ``2 S theta_c``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy.special import ndtri

from ..beam import CLIGHT
from ..errors import MadcrabError

CRAB_MODELS = ("ideal", "harmonic2", "single", "off")


def crabbed_centroid(z: np.ndarray, theta_c: float, k: float, model: str = "harmonic2"
                     ) -> np.ndarray:
    """Horizontal centroid ``x*(z)`` [m] of a crabbed bunch in the head-on frame.

    Parameters
    ----------
    z : array
        Longitudinal position in the bunch [m], ``z > 0`` ahead.
    theta_c : float
        HALF crossing angle [rad].
    k : float
        Crab wave number ``2 pi f / c`` [1/m] of the fundamental crab frequency ``f``.
    model : str
        ``"harmonic2"``: fundamental plus second harmonic, the paper's
        ``-theta_c [4/3 sin(kz)/k - 1/3 sin(2kz)/(2k) - z]`` (flat to ``O(z^5)``);
        ``"single"``: one harmonic, ``-theta_c [sin(kz)/k - z]``; ``"ideal"``: 0 (linear
        crab); ``"off"``: no crab cavities, ``tan(theta_c) z``.
    """
    z = np.asarray(z, dtype=float)
    if model == "ideal":
        return np.zeros_like(z)
    if model == "off":
        return math.tan(theta_c) * z
    if k <= 0:
        raise MadcrabError(f"the crab model {model!r} needs a crab frequency > 0 "
                           f"(wave number k = {k:g} 1/m)")
    if model == "single":
        return -theta_c * (np.sin(k * z) / k - z)
    if model == "harmonic2":
        return -theta_c * (4.0 / 3.0 * np.sin(k * z) / k
                           - 1.0 / 3.0 * np.sin(2.0 * k * z) / (2.0 * k) - z)
    raise MadcrabError(f"unknown crab model {model!r}; use one of {CRAB_MODELS} "
                       "or a function x_star(z)")


def equal_charge_slices(n: int, sigma_z: float) -> tuple[np.ndarray, np.ndarray]:
    """Cut a Gaussian bunch ``N(0, sigma_z)`` into ``n`` slices of equal charge.

    Returns
    -------
    z : array (n,)
        Centroid of each slice [m] (the mean of ``z`` within its bin:
        ``sigma_z n (phi(a) - phi(b))`` for the bin ``[a, b]`` in units of ``sigma_z``),
        ordered head first (descending ``z``).
    fraction : array (n,)
        Share of the bunch population in each slice (``1/n``).
    """
    if n < 1:
        raise MadcrabError(f"need at least one slice, got n_slices = {n}")
    edges = ndtri(np.linspace(0.0, 1.0, n + 1))  # -inf .. inf, in units of sigma_z
    pdf = np.exp(-0.5 * edges**2) / math.sqrt(2 * math.pi)
    pdf[~np.isfinite(edges)] = 0.0
    z = sigma_z * n * (pdf[:-1] - pdf[1:])
    return z[::-1].copy(), np.full(n, 1.0 / n)


def equal_width_slices(n: int, sigma_z: float, n_sigma: float = 3.0
                       ) -> tuple[np.ndarray, np.ndarray]:
    """``n`` slices of equal width over ``+-n_sigma sigma_z``; each slice carries the
    charge of its bin (the tails beyond ``n_sigma`` go to the end slices) and sits at its
    bin's charge centroid. Head first."""
    from scipy.special import ndtr

    edges = np.linspace(-n_sigma, n_sigma, n + 1)
    edges[0], edges[-1] = -np.inf, np.inf
    cdf = ndtr(edges)
    pdf = np.exp(-0.5 * edges**2) / math.sqrt(2 * math.pi)
    pdf[~np.isfinite(edges)] = 0.0
    frac = np.diff(cdf)
    z = sigma_z * (pdf[:-1] - pdf[1:]) / frac
    return z[::-1].copy(), frac[::-1].copy()


@dataclass
class StrongBeam:
    """A rigid strong bunch, cut into 2-D Gaussian slices.

    Parameters
    ----------
    population : float
        Particles per bunch (Table EIC-CDR: 0.6881e11 protons).
    sigma_z : float
        RMS bunch length [m].
    beta_x, beta_y : float
        The strong beam's beta functions at the IP [m] (a waist: ``alpha = 0``).
    emit_x, emit_y : float, optional
        Geometric RMS emittances [m]. Give these or ``sigma_x``, ``sigma_y``.
    sigma_x, sigma_y : float, optional
        RMS sizes at the IP [m] (then ``emit = sigma^2 / beta``).
    charge : float
        Charge of one strong-beam particle [e] (+1 for protons).
    n_slices : int
        Number of slices (default 11).
    slicing : str
        ``"equal_charge"`` (default) or ``"equal_width"`` (over +-3 sigma_z).
    crab : str or callable
        Centroid model in the head-on frame, see :func:`crabbed_centroid`
        (``"harmonic2"`` is the paper's), or a function ``x_star(z) -> x`` [m].
    crab_frequency : float
        Fundamental crab frequency of the strong ring [Hz] (Table EIC-CDR: 200 MHz).
    hourglass : bool
        If False the slice sizes are those at the IP at every collision point.
    """

    population: float
    sigma_z: float
    beta_x: float
    beta_y: float
    emit_x: float | None = None
    emit_y: float | None = None
    sigma_x: float | None = None
    sigma_y: float | None = None
    charge: float = 1.0
    n_slices: int = 11
    slicing: str = "equal_charge"
    crab: str | Callable[[np.ndarray], np.ndarray] = "harmonic2"
    crab_frequency: float = 200e6
    hourglass: bool = True
    _z: np.ndarray = field(init=False, repr=False)
    _fraction: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        for name in ("population", "sigma_z", "beta_x", "beta_y"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise MadcrabError(f"StrongBeam: {name} must be positive and finite, got {v!r}")
        for plane in ("x", "y"):
            emit, sig = getattr(self, f"emit_{plane}"), getattr(self, f"sigma_{plane}")
            beta = getattr(self, f"beta_{plane}")
            if (emit is None) == (sig is None):
                raise MadcrabError(f"StrongBeam: give exactly one of emit_{plane} and "
                                   f"sigma_{plane} (got {emit!r}, {sig!r})")
            if emit is None:
                emit = sig**2 / beta
            if not (emit > 0):
                raise MadcrabError(f"StrongBeam: emittance in {plane} must be > 0, got {emit!r}")
            setattr(self, f"emit_{plane}", float(emit))
            setattr(self, f"sigma_{plane}", math.sqrt(emit * beta))
        if self.slicing == "equal_charge":
            self._z, self._fraction = equal_charge_slices(int(self.n_slices), self.sigma_z)
        elif self.slicing == "equal_width":
            self._z, self._fraction = equal_width_slices(int(self.n_slices), self.sigma_z)
        else:
            raise MadcrabError(f"StrongBeam: unknown slicing {self.slicing!r} "
                               "(use 'equal_charge' or 'equal_width')")
        if not callable(self.crab) and self.crab not in CRAB_MODELS:
            raise MadcrabError(f"StrongBeam: unknown crab model {self.crab!r}; use one of "
                               f"{CRAB_MODELS} or a function x_star(z)")

    @property
    def crab_wavenumber(self) -> float:
        """``k = 2 pi f / c`` [1/m] of the strong beam's fundamental crab frequency."""
        return 2.0 * math.pi * self.crab_frequency / CLIGHT

    @property
    def slice_z(self) -> np.ndarray:
        """Slice centroids [m] in the strong beam's frame, head first."""
        return self._z.copy()

    @property
    def slice_population(self) -> np.ndarray:
        """Particles in each slice."""
        return self.population * self._fraction

    def x_star(self, z: np.ndarray, theta_c: float) -> np.ndarray:
        """Horizontal centroid [m] in the head-on frame at position ``z`` in the bunch."""
        if callable(self.crab):
            return np.asarray(self.crab(np.asarray(z, dtype=float)), dtype=float)
        return crabbed_centroid(z, theta_c, self.crab_wavenumber, self.crab)

    def slice_x_lab(self, theta_c: float) -> np.ndarray:
        """Slice centroids in ``x`` [m] in the accelerator frame at the IP:
        ``x*(z_i) - tan(theta_c) z_i`` (so that the Hirata boost gives ``x*``)."""
        return self.x_star(self._z, theta_c) - math.tan(theta_c) * self._z

    def sigma_matrix_ip(self) -> dict[str, float]:
        """Transverse second moments of every slice at the IP in the accelerator frame:
        ``Sigma_11, 12, 22, 33, 34, 44`` [m^2, m, 1] (uncoupled, waist at the IP; with
        ``hourglass=False`` the divergences are 0 so the sizes do not change)."""
        div = 1.0 if self.hourglass else 0.0
        return {"Sigma_11": self.emit_x * self.beta_x, "Sigma_12": 0.0,
                "Sigma_22": div * self.emit_x / self.beta_x,
                "Sigma_33": self.emit_y * self.beta_y, "Sigma_34": 0.0,
                "Sigma_44": div * self.emit_y / self.beta_y}
