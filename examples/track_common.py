"""Shared pieces of the ``examples/track_*.py`` scripts (and of
``tests/test_paper_tracking.py``): the paper's tracking without beam-beam (Sec. III).

The beam is drawn at the IP as the paper does (Eq. (58) gaussianDistribution, read with
the factor 2 on every term, see ``docs/physics.md``): uncorrelated Gaussians in the
head-on frame with the sizes of Table ``initialSize``, then taken to the accelerator
frame by the inverse of Hirata's boost (Eq. (9) lorentzBoost, half angle ``theta_c``).
The horizontal size reported is the head-on frame's (the boost applied to a copy of
the particles at the IP every turn).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from madcrab import load
from madcrab.beambeam.boost import boost, inverse_boost
from madcrab.tracking import Particles, Tracker

LATTICES = Path(__file__).resolve().parents[1] / "lattices"

#: paper Table initialSize (tracking of the dispersion leakage)
TABLE_INITIAL_SIZE = dict(sigma_x=95.0e-6, sigma_px=211.0e-6, sigma_z=0.02,
                          sigma_delta=5.5e-4, beta_star=0.45, beta_cc=222.0, f_cc=200.0,
                          theta_c=12.5e-3)


def load_lattice(name: str, **variables: float):
    """``lattices/<name>.seq`` with ``lattice.vars`` set from ``variables``."""
    lat = load(LATTICES / f"{name}.seq")
    lat = getattr(lat, "lattice", lat)
    for k, v in variables.items():
        lat.vars[k] = v
    return lat


class HeadOnMoments:
    """An ``elements_at`` hook at the IP: second moments in the head-on frame.

    Each turn it boosts a copy of the particles (Eq. (9) lorentzBoost, half angle
    ``theta_c``) and reports ``sigma_xh`` (RMS x), ``corr_xh_z``, ``corr_xh_delta``
    (correlation coefficients of x with z and delta) and ``eta_xh`` (``<x delta> /
    sigma_delta^2``, Eq. (42)) as monitor columns. The particles are not changed.
    """

    def __init__(self, theta_c: float):
        self.theta_c = float(theta_c)
        self.values: dict[str, float] = {}

    def track(self, coords: np.ndarray, beam, alive=None) -> None:
        c = coords.copy()
        boost(c, self.theta_c)
        self.values = head_on_moments(c)

    def monitor_values(self) -> dict[str, float]:
        return self.values


def head_on_moments(c: np.ndarray) -> dict[str, float]:
    """Moments of head-on-frame coordinates ``c`` (6, n) (see :class:`HeadOnMoments`)."""
    d = c - c.mean(axis=1, keepdims=True)
    cov = d @ d.T / c.shape[1]
    s = np.sqrt(np.diag(cov))
    return {"sigma_xh": float(s[0]), "corr_xh_z": float(cov[0, 4] / (s[0] * s[4])),
            "corr_xh_delta": float(cov[0, 5] / (s[0] * s[5])),
            "eta_xh": float(cov[0, 5] / cov[5, 5])}


def paper_beam_at_ip(lattice, n: int, seed: int, theta_c: float, sigma_x: float,
                     sigma_px: float, sigma_z: float, sigma_delta: float,
                     sigma_y: float = 0.0, sigma_py: float = 0.0) -> np.ndarray:
    """Coordinates (6, n) at the IP, accelerator frame: uncorrelated Gaussians in the
    head-on frame (Eq. (58) gaussianDistribution) taken back by the inverse boost."""
    rng = np.random.default_rng(seed)
    sig = np.array([sigma_x, sigma_px, sigma_y, sigma_py, sigma_z, sigma_delta])
    c = rng.standard_normal((6, n)) * sig[:, None]
    inverse_boost(c, theta_c)
    return c


def to_end_of_turn(lattice, coords: np.ndarray, at: str = "ip") -> None:
    """Track ``coords`` in place from the exit of ``at`` to the end of the lattice with
    the elements' own kernels (so that the tracker's turn 1 starts the next turn)."""
    i = lattice.index(at)
    for e in lattice.elements[i + 1:]:
        e.kernel(lattice.beam)(coords)


def track_envelope(lattice, coords_ip: np.ndarray, turns: int, theta_c: float):
    """Track a beam given at the IP for ``turns`` turns (segments mode); the monitor
    table (at the IP, one row per turn) with the head-on columns of
    :class:`HeadOnMoments`."""
    c = coords_ip.copy()
    to_end_of_turn(lattice, c)
    p = Particles.from_coords(lattice.beam, c)
    hook = HeadOnMoments(theta_c)
    tr = Tracker(lattice, mode="segments", elements_at={"ip": [hook]})
    return tr.track(p, turns)


def envelope_period(sigma: np.ndarray) -> float:
    """Period [turns] of the slow envelope oscillation of ``sigma`` (per turn): the
    peak of the (mean-removed, Hann-windowed, zero-padded) spectrum below 0.05/turn."""
    s = np.asarray(sigma, float) - np.mean(sigma)
    n = len(s)
    m = 16 * n
    spec = np.abs(np.fft.rfft(s * np.hanning(n), m))
    f = np.fft.rfftfreq(m)
    band = (f > 0.5 / n) & (f < 0.05)
    return 1.0 / f[band][np.argmax(spec[band])]


def single_pass_before_collision(lattice, n: int, seed: int, theta_c: float,
                                 sigma_z: float | None = None,
                                 sigma_delta: float | None = None) -> tuple[float, float]:
    """Paper Sec. III A, Fig. comparison: a beam without correlations at the IP (sizes
    from the BEAM command and ``beta_star``) is taken back to CCB by ``R_b^-1`` (the
    lattice's linear map CCB -> IP, inverted), kicked by CCB's sinusoidal crab kick
    (Eq. (1) pxpz, the element's kernel) and brought to the IP by ``R_b``.

    Returns ``eta_x = <x delta> / sigma_delta^2`` in the head-on frame (Eq. (42),
    boost Eq. (9)) and its standard error ``std(x - eta delta) / (sigma_delta
    sqrt(n))``.
    """
    from madcrab.optics.maps import element_maps, map_product
    beam = lattice.beam
    icc, iip = lattice.index("ccb"), lattice.index("ip")
    rb = map_product(element_maps(lattice)[icc + 1:iip + 1])
    bs, ex = lattice.vars["beta_star"], beam.ex
    sz = beam.sigt if sigma_z is None else sigma_z
    sd = beam.sige if sigma_delta is None else sigma_delta
    sig = np.array([np.sqrt(ex * bs), np.sqrt(ex / bs), 0.0, 0.0, sz, sd])
    c = np.random.default_rng(seed).standard_normal((6, n)) * sig[:, None]
    c[:] = np.linalg.solve(rb, c)
    lattice.elements[icc].kernel(beam)(c)
    c[:] = rb @ c
    boost(c, theta_c)
    d = c - c.mean(axis=1, keepdims=True)
    eta = float(d[0] @ d[5] / (d[5] @ d[5]))
    err = float(np.std(d[0] - eta * d[5]) / (np.std(d[5]) * np.sqrt(n)))
    return eta, err
