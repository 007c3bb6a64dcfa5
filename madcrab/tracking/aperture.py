"""Apertures: the tracker's circle (default radius 1 m, after every step) and the
elements' own MAD-X ``APERTYPE`` / ``APERTURE`` / ``APER_OFFSET``.

Supported MAD-X types (``APERTURE`` values in m, ``APER_OFFSET = {dx, dy}`` the centre):

- ``circle`` ``{r}``: ``u^2 + v^2 <= r^2``;
- ``ellipse`` ``{a, b}``: ``(u/a)^2 + (v/b)^2 <= 1``;
- ``rectangle`` ``{a, b}``: ``|u| <= a``, ``|v| <= b`` (half widths);
- ``rectellipse`` (and ``lhcscreen``) ``{a, b, c, d}``: the rectangle ``a, b`` and the
  ellipse ``c, d`` both,

with ``u = x - dx``, ``v = y - dy``. Each is stored as one row
``(1, hx, hy, 1/ex^2, 1/ey^2, dx, dy)`` (rectangle half widths, inverse squared
ellipse semi-axes; ``inf`` and 0 where unused) and tested by the single formula of
:func:`inside`, the same function on arrays (NumPy path) and, compiled, per particle.
As in MAD-X, an ``APERTURE`` of zeros means no aperture of the element's own. Checked
at the element's entrance, as MAD-X 5.09's TRACK does (measured: a particle inside at
the entrance of a 2 m collimator and outside at its exit is not lost there), in element
mode (segment mode has the circle only). Other MAD-X
types (``racetrack``, ``octagon``, ...) are not modelled: a :class:`MadcrabWarning` says
so and the element keeps the circle.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from ..errors import MadcrabError, MadcrabWarning

#: number of values of each supported APERTYPE
APERTYPES = {"circle": 1, "ellipse": 2, "rectangle": 2, "rectellipse": 4, "lhcscreen": 4}
#: the row of an element without an aperture of its own
NO_APERTURE = np.zeros(7)


def inside(x, y, a2, ap):
    """True where ``(x, y)`` is within the tracker's circle ``x^2 + y^2 <= a2`` and the
    element aperture row ``ap`` (module docstring); False for non-finite ``x`` or
    ``y``. Works on arrays and, compiled by numba, on numbers."""
    r = x * x
    r += y * y
    ok = r <= a2
    if ap[0] != 0.0:
        u = x - ap[5]
        v = y - ap[6]
        ok = ok & (abs(u) <= ap[1]) & (abs(v) <= ap[2]) & (
            u * u * ap[3] + v * v * ap[4] <= 1.0)
    return ok


def element_aperture(e) -> np.ndarray:
    """The aperture row of element ``e`` from its ``apertype``, ``aperture`` and
    ``aper_offset`` (:data:`NO_APERTURE` without one).

    Raises
    ------
    MadcrabError
        Too few ``APERTURE`` values for the type, or a negative or non-finite one.
    """
    kind = e.extra.get("apertype")
    vals = e.extra.get("aperture")
    if kind is None or vals is None:
        return NO_APERTURE
    kind = str(kind).strip().strip('"').lower()
    vals = list(vals) if isinstance(vals, (list, tuple)) else [vals]
    try:
        vals = [float(v) for v in vals]
    except (TypeError, ValueError):
        raise MadcrabError(f"{e.name}: APERTURE = {vals!r} must be numbers") from None
    if not any(vals):
        return NO_APERTURE
    if kind not in APERTYPES:
        warnings.warn(f"{e.name}: APERTYPE = {kind} is not modelled by madcrab's tracker "
                      f"(supported: {', '.join(APERTYPES)}); only the tracker's circle "
                      "is checked there", MadcrabWarning, stacklevel=2)
        return NO_APERTURE
    need = APERTYPES[kind]
    if len(vals) < need:
        raise MadcrabError(f"{e.name}: APERTYPE = {kind} needs {need} APERTURE values, got "
                           f"{len(vals)} ({vals})")
    vals = vals[:need]
    if not all(math.isfinite(v) and v > 0 for v in vals):
        raise MadcrabError(f"{e.name}: APERTURE of {kind} must be > 0 m, got {vals}")
    off = e.extra.get("aper_offset") or [0.0, 0.0]
    off = list(off) if isinstance(off, (list, tuple)) else [off]
    dx, dy = (float(v) for v in (off + [0.0, 0.0])[:2])
    inf = math.inf
    if kind == "circle":
        hx, hy, ex, ey = inf, inf, vals[0], vals[0]
    elif kind == "ellipse":
        hx, hy, ex, ey = inf, inf, vals[0], vals[1]
    elif kind == "rectangle":
        hx, hy, ex, ey = vals[0], vals[1], inf, inf
    else:
        hx, hy, ex, ey = vals
    return np.array([1.0, hx, hy, 1.0 / ex**2, 1.0 / ey**2, dx, dy])
