"""Hirata's Lorentz boost into the head-on frame of a crossing (and its inverse).

K. Hirata, H. Moshammer and F. Ruggiero, Part. Accel. 40 (1993) 205; the same map as
xfields' ``boost_coordinates`` (there applied to ``pzeta``; madcrab uses ``delta``,
identical to ``O(delta^2 / gamma^2)``). Coordinates ``(x, px, y, py, z, delta)``,
``z > 0`` ahead. ``phi`` is the HALF crossing angle; ``alpha`` the crossing plane
(0: horizontal crossing, pi/2: vertical).

The boost is exactly symplectic and :func:`inverse_boost` is its exact inverse. Both work
in place on the six rows of a ``(6, n)`` array (or on six arrays).
"""

from __future__ import annotations

import math

import numpy as np


def angles(phi: float, alpha: float) -> tuple[float, float, float, float, float]:
    """``(sin phi, cos phi, tan phi, sin alpha, cos alpha)``, the constants of the maps."""
    return math.sin(phi), math.cos(phi), math.tan(phi), math.sin(alpha), math.cos(alpha)


def boost(coords: np.ndarray, phi: float, alpha: float = 0.0) -> None:
    """Accelerator frame -> head-on frame, in place on ``coords`` (6, n)."""
    out = boost_point(*coords, *angles(phi, alpha))
    for k in range(6):
        coords[k] = out[k]


def boost_point(x, px, y, py, z, d, sphi, cphi, tphi, salpha, calpha):
    """:func:`boost` of the coordinates ``x .. d`` (arrays or scalars: a pure function,
    also compiled per particle by :mod:`madcrab.beambeam._jit`); returns the six
    boosted coordinates."""
    h = d + 1.0 - np.sqrt((1.0 + d) ** 2 - px * px - py * py)
    px_st = px / cphi - h * (calpha * tphi / cphi)
    py_st = py / cphi - h * (salpha * tphi / cphi)
    d_st = d - px * (calpha * tphi) - py * (salpha * tphi) + h * (tphi * tphi)
    pz_st = np.sqrt((1.0 + d_st) ** 2 - px_st * px_st - py_st * py_st)
    hx = px_st / pz_st
    hy = py_st / pz_st
    hs = 1.0 - (d_st + 1.0) / pz_st
    x_st = (1.0 + hx * (calpha * sphi)) * x + (hx * (salpha * sphi)) * y + (calpha * tphi) * z
    y_st = (hy * (calpha * sphi)) * x + (1.0 + hy * (salpha * sphi)) * y + (salpha * tphi) * z
    z_st = (hs * (calpha * sphi)) * x + (hs * (salpha * sphi)) * y + z / cphi
    return x_st, px_st, y_st, py_st, z_st, d_st


def inverse_boost(coords: np.ndarray, phi: float, alpha: float = 0.0) -> None:
    """Head-on frame -> accelerator frame, in place (exact inverse of :func:`boost`)."""
    out = inverse_boost_point(*coords, *angles(phi, alpha))
    for k in range(6):
        coords[k] = out[k]


def inverse_boost_point(x, px, y, py, z, d, sphi, cphi, tphi, salpha, calpha):
    """:func:`inverse_boost` of ``x .. d`` (pure, arrays or scalars, like
    :func:`boost_point`)."""
    pz = np.sqrt((1.0 + d) ** 2 - px * px - py * py)
    hx = px / pz
    hy = py / pz
    hs = 1.0 - (d + 1.0) / pz
    det = 1.0 / cphi + (hx * calpha + hy * salpha - hs * sphi) * tphi
    l11 = (1.0 / cphi + salpha * tphi * (hy - hs * salpha * sphi)) / det
    l12 = (salpha * tphi * (hs * calpha * sphi - hx)) / det
    l13 = -tphi * (calpha - hx * salpha * salpha * sphi + hy * calpha * salpha * sphi) / det
    l21 = (calpha * tphi * (-hy + hs * salpha * sphi)) / det
    l22 = (1.0 / cphi + calpha * tphi * (hx - hs * calpha * sphi)) / det
    l23 = -tphi * (salpha - hy * calpha * calpha * sphi + hx * calpha * salpha * sphi) / det
    l31 = -hs * calpha * sphi / det
    l32 = -hs * salpha * sphi / det
    l33 = (1.0 + hx * calpha * sphi + hy * salpha * sphi) / det
    x_i = l11 * x + l12 * y + l13 * z
    y_i = l21 * x + l22 * y + l23 * z
    z_i = l31 * x + l32 * y + l33 * z
    h = (d + 1.0 - pz) * cphi * cphi
    px_i = px * cphi + h * calpha * tphi
    py_i = py * cphi + h * salpha * tphi
    d_i = d + px_i * calpha * tphi + py_i * salpha * tphi - h * tphi * tphi
    return x_i, px_i, y_i, py_i, z_i, d_i
