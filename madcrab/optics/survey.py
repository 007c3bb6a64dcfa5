"""SURVEY: the global position of the reference orbit, as MAD-X's ``SURVEY`` command.

MAD-X's rule (``survey.f90``: ``suelem``, ``sumtrx``, ``suangl``): each element moves the
local frame by ``V <- V + W v_e``, ``W <- W w_e``
(:func:`madcrab.elements.geometry.element_frame`, the rule a misaligned element's exit
frame change follows too).

``W`` starts from ``theta0 phi0 psi0`` and ``(theta, phi, psi)`` are read back from it
after each element (``theta = atan2(W13, W33)``, ``phi = atan2(W23, hypot(W21, W22))``,
``psi = atan2(W21, W22)``, kept continuous, MAD-X's ``proxim``). ``globaltilt`` is
``psi`` at the element's entrance plus its own ``tilt``, as MAD-X writes it.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from ..elements.geometry import element_frame, survey_rotation
from ..errors import MadcrabError
from ..lattice import Lattice

COLUMNS = ("name", "keyword", "s", "l", "angle", "tilt", "x", "y", "z", "theta", "phi",
           "psi", "globaltilt")


def _proxim(a: float, b: float) -> float:
    """``a`` shifted by multiples of 2 pi to lie closest to ``b`` (MAD-X's proxim)."""
    return a + 2.0 * math.pi * round((b - a) / (2.0 * math.pi))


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
        ve, we, angle, tilt = element_frame(e)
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
