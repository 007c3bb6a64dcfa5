"""Closed-form beam-beam figures: luminosity of Gaussian bunches, Piwinski factor, xi.

These are the analytic references the tracking results are compared with; the element
:class:`madcrab.beambeam.BeamBeam` measures the luminosity from the particles.
"""

from __future__ import annotations

import math

import numpy as np

from ..beam import EPSILON0, QELECT


def head_on_luminosity(n1: float, n2: float, frequency: float, sigma_x1: float,
                       sigma_y1: float, sigma_x2: float, sigma_y2: float) -> float:
    """``L = N1 N2 f / (2 pi Sx Sy)``, ``Sx = sqrt(sigma_x1^2 + sigma_x2^2)`` [m^-2 s^-1]
    (``frequency`` = revolution frequency times colliding bunches; no hourglass)."""
    sx = math.hypot(sigma_x1, sigma_x2)
    sy = math.hypot(sigma_y1, sigma_y2)
    return n1 * n2 * frequency / (2.0 * math.pi * sx * sy)


def piwinski_factor(theta_c: float, sigma_z1: float, sigma_z2: float, sigma_x1: float,
                    sigma_x2: float) -> float:
    """Geometric luminosity reduction of an uncrabbed crossing with HALF angle
    ``theta_c``: ``1 / sqrt(1 + tan^2(theta_c) (sz1^2 + sz2^2) / (sx1^2 + sx2^2))``
    (no hourglass)."""
    phi2 = math.tan(theta_c) ** 2 * (sigma_z1**2 + sigma_z2**2) / (sigma_x1**2 + sigma_x2**2)
    return 1.0 / math.sqrt(1.0 + phi2)


def hourglass_luminosity(n1: float, n2: float, frequency: float,
                         emit1: tuple[float, float], beta1: tuple[float, float],
                         emit2: tuple[float, float], beta2: tuple[float, float],
                         sigma_z1: float, sigma_z2: float, n_points: int = 64) -> float:
    """Head-on luminosity of two Gaussian bunches with waists at the IP [m^-2 s^-1].

    Particles at ``z1``, ``z2`` meet at ``S = (z1 - z2) / 2``, distributed as
    ``N(0, (sz1^2 + sz2^2) / 4)``; there the sizes are ``sigma^2 (1 + S^2 / beta*^2)``:
    ``L = N1 N2 f E_S[1 / (2 pi Sx(S) Sy(S))]`` by Gauss-Hermite quadrature."""
    t, wts = np.polynomial.hermite_e.hermegauss(n_points)
    s = t * 0.5 * math.hypot(sigma_z1, sigma_z2)

    def var(e, b):
        return e * b * (1.0 + (s / b) ** 2)

    sx = np.sqrt(var(emit1[0], beta1[0]) + var(emit2[0], beta2[0]))
    sy = np.sqrt(var(emit1[1], beta1[1]) + var(emit2[1], beta2[1]))
    mean = float(np.sum(wts / (2.0 * math.pi * sx * sy)) / math.sqrt(2.0 * math.pi))
    return n1 * n2 * frequency * mean


def beam_beam_parameter(n_strong: float, charge_product: float, p0c_ev: float,
                        beta_weak: float, sigma_u: float, sigma_v: float) -> float:
    """Beam-beam parameter of the weak beam in plane ``u`` [1]:
    ``xi_u = N |q_s q_w| e beta*_u / (8 pi^2 eps0 p0c sigma_u (sigma_u + sigma_v))`` in
    magnitude (``= N r_e beta* / (2 pi gamma sigma_u (sigma_u + sigma_v))`` for
    electrons), ``sigma`` the strong beam's sizes at the IP: the thin-lens focusing
    ``1/f = 4 pi xi / beta*`` of the paper's Eq. linearBB."""
    k = abs(charge_product) * QELECT / (2.0 * math.pi * EPSILON0 * p0c_ev)
    return n_strong * k * beta_weak / (4.0 * math.pi * sigma_u * (sigma_u + sigma_v))
