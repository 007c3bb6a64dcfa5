"""SURVEY: the global position of the reference orbit, as MAD-X's ``SURVEY`` command.

MAD-X's rule (``survey.f90``: ``suelem``, ``sumtrx``, ``suangl``): each element moves the
local frame by ``V <- V + W v_e``, ``W <- W w_e`` with

- a bend (SBEND, RBEND: arc length ``l``, ``angle``, ``tilt`` psi):
  ``v_e = (dx cos psi, dx sin psi, l sin(a)/a)``, ``dx = l (cos a - 1)/a``, and ``w_e``
  the rotation by ``a`` about the axis turned by ``psi``;
- a thin MULTIPOLE: the rotation of ``angle`` (default ``knl[0]``), no displacement;
- XROTATION, YROTATION, SROTATION: rotations of the frame; TRANSLATION: ``(dx, dy, ds)``;
- every other element: a straight line of length ``l``.

``W`` starts from ``theta0 phi0 psi0`` and ``(theta, phi, psi)`` are read back from it
after each element (``theta = atan2(W13, W33)``, ``phi = atan2(W23, hypot(W21, W22))``,
``psi = atan2(W21, W22)``, kept continuous, MAD-X's ``proxim``). ``globaltilt`` is
``psi`` at the element's entrance plus its own ``tilt``, as MAD-X writes it.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from ..errors import MadcrabError
from ..lattice import Lattice

COLUMNS = ("name", "keyword", "s", "l", "angle", "tilt", "x", "y", "z", "theta", "phi",
           "psi", "globaltilt")


def survey_rotation(theta: float, phi: float, psi: float) -> np.ndarray:
    """MAD-X's ``sumtrx``: the frame rotation ``W`` of the survey angles [rad]."""
    ct, cp, cs = math.cos(theta), math.cos(phi), math.cos(psi)
    st, sp, ss = math.sin(theta), math.sin(phi), math.sin(psi)
    return np.array([
        [ct * cs - st * sp * ss, -ct * ss - st * sp * cs, st * cp],
        [cp * ss, cp * cs, sp],
        [-st * cs - ct * sp * ss, st * ss - ct * sp * cs, ct * cp],
    ])


def _proxim(a: float, b: float) -> float:
    """``a`` shifted by multiples of 2 pi to lie closest to ``b`` (MAD-X's proxim)."""
    return a + 2.0 * math.pi * round((b - a) / (2.0 * math.pi))


def _bend_rotation(angle: float, tilt: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    cp, sp = math.cos(tilt), math.sin(tilt)
    w = np.empty((3, 3))
    w[0, 0] = c * cp * cp + sp * sp
    w[1, 0] = (c - 1.0) * cp * sp
    w[2, 0] = s * cp
    w[0, 1] = w[1, 0]
    w[1, 1] = c * sp * sp + cp * cp
    w[2, 1] = s * sp
    w[0, 2] = -w[2, 0]
    w[1, 2] = -w[2, 1]
    w[2, 2] = c
    return w


#: the frame axis (x, y, s) about which MAD-X's rotation elements turn the survey frame
_ROTATION_AXIS = {"xrotation": 0, "yrotation": 1, "srotation": 2}


def axis_rotation(axis: int, angle: float) -> np.ndarray:
    """Right-handed rotation by ``angle`` [rad] about frame axis ``axis`` (0 x, 1 y, 2 s).

    The ``w_e`` of MAD-X's XROTATION, YROTATION and SROTATION in ``suelem``."""
    i, j = ((1, 2), (2, 0), (0, 1))[axis]
    c, s = math.cos(angle), math.sin(angle)
    w = np.eye(3)
    w[i, i] = w[j, j] = c
    w[j, i], w[i, j] = s, -s
    return w


def _float(value) -> float:
    try:
        return float(value or 0.0)
    except (TypeError, ValueError):
        return 0.0


def element_displacement(e) -> tuple[np.ndarray, np.ndarray | None, float, float]:
    """``(v_e, w_e or None for the identity, angle, tilt)`` of one element (``suelem``).

    ``angle`` is the bend angle MAD-X writes in its SURVEY ``angle`` column."""
    kw = e.keyword
    length = e.length
    tilt = _float(getattr(e, "tilt", 0.0))
    v = np.array([0.0, 0.0, length])
    if kw in ("sbend", "rbend"):
        a = _float(e.angle)
        if abs(a) >= 1e-13:
            dx = length * (math.cos(a) - 1.0) / a
            ds = length * math.sin(a) / a
        else:
            dx, ds = 0.0, length
        v = np.array([dx * math.cos(tilt), dx * math.sin(tilt), ds])
        return v, _bend_rotation(a, tilt), a, tilt
    if kw == "multipole":
        knl = list(e.knl or [0.0])
        ksl = list(e.ksl or [0.0])
        a = _float(e.extra.get("angle", 0.0)) or _float(knl[0])
        shown = math.hypot(_float(knl[0]), _float(ksl[0]))
        return v, _bend_rotation(a, tilt), shown, tilt
    if kw in _ROTATION_AXIS:
        a = _float(e.angle)
        return v, axis_rotation(_ROTATION_AXIS[kw], a), 0.0, a if kw == "srotation" else tilt
    if kw == "translation":
        return np.array([_float(e.dx), _float(e.dy), _float(e.ds)]), None, 0.0, tilt
    return v, None, 0.0, tilt


def survey(lattice: Lattice, x0: float = 0.0, y0: float = 0.0, z0: float = 0.0,
           theta0: float = 0.0, phi0: float = 0.0, psi0: float = 0.0) -> pd.DataFrame:
    """Global coordinates of the reference orbit at each element's exit, as MAD-X's
    ``SURVEY, x0=..., theta0=...`` (rule in the module docstring).

    Parameters
    ----------
    lattice : Lattice
    x0, y0, z0 : float
        Start position [m] (MAD-X's global frame: ``z`` along the initial direction for
        ``theta0 = 0``, ``y`` up).
    theta0, phi0, psi0 : float
        Start azimuth, elevation and roll [rad].

    Raises
    ------
    MadcrabError
        Not a Lattice, or a start value that is not a finite number.

    Returns
    -------
    pandas.DataFrame
        MAD-X's SURVEY columns ``name keyword s l angle tilt x y z theta phi psi
        globaltilt`` (m, rad), one row per element at its exit; ``attrs``: ``type``
        ``"survey"``, ``sequence``, ``length``, the start values.
    """
    if not isinstance(lattice, Lattice):
        raise MadcrabError(f"survey needs a madcrab Lattice, got {type(lattice).__name__}")
    start = dict(x0=x0, y0=y0, z0=z0, theta0=theta0, phi0=phi0, psi0=psi0)
    bad = {k: v for k, v in start.items()
           if not isinstance(v, (int, float, np.integer, np.floating)) or not np.isfinite(v)}
    if bad:
        raise MadcrabError(f"survey: start values must be finite numbers, got {bad}")
    v = np.array([x0, y0, z0], dtype=float)
    w = survey_rotation(theta0, phi0, psi0)
    theta, phi, psi = float(theta0), float(phi0), float(psi0)
    n = len(lattice.elements)
    out = np.empty((n, 10))
    s = 0.0
    for i, e in enumerate(lattice.elements):
        ve, we, angle, tilt = element_displacement(e)
        v = v + w @ ve
        if we is not None:
            w = w @ we
        s += e.length
        globaltilt = psi + tilt  # MAD-X: psi at the entrance
        phi = math.atan2(w[1, 2], math.hypot(w[1, 0], w[1, 1]))
        theta = _proxim(math.atan2(w[0, 2], w[2, 2]), theta)
        psi = _proxim(math.atan2(w[1, 0], w[1, 1]), psi)
        out[i] = (s, angle, tilt, v[0], v[1], v[2], theta, phi, psi, globaltilt)
    elems = lattice.elements
    df = pd.DataFrame({
        "name": [e.name for e in elems],
        "keyword": [getattr(e, "madx_keyword", e.keyword) for e in elems],
        "s": out[:, 0], "l": [e.length for e in elems], "angle": out[:, 1],
        "tilt": out[:, 2], "x": out[:, 3], "y": out[:, 4], "z": out[:, 5],
        "theta": out[:, 6], "phi": out[:, 7], "psi": out[:, 8], "globaltilt": out[:, 9],
    })
    df.attrs.update({"type": "survey", "sequence": lattice.name,
                     "length": lattice.length, "x0": x0, "y0": y0, "z0": z0,
                     "theta0": theta0, "phi0": phi0, "psi0": psi0})
    return df
