"""The frame an element carries the reference orbit into, as MAD-X's ``suelem`` and
``sumtrx`` (survey.f90) give it: the one rule that SURVEY
(:func:`madcrab.optics.survey.survey`) and a misaligned element's exit frame change
(:func:`madcrab.elements.misalign.exit_frame`, MAD-X's ``tmali2``) both follow.

An element moves the local frame ``(x, y, s)`` by ``V <- V + W v_e``, ``W <- W w_e``:

- a bend (SBEND, RBEND: arc length ``l``, ``angle``, ``tilt`` psi):
  ``v_e = (dx cos psi, dx sin psi, l sin(a)/a)``, ``dx = l (cos a - 1)/a``, and ``w_e``
  the rotation by ``a`` about the axis turned by ``psi``;
- a thin MULTIPOLE: the rotation of its ``angle`` (default ``knl[0]``, MAD-X issue 872),
  no displacement;
- XROTATION, YROTATION, SROTATION: rotations of the frame about ``x``, ``y``, ``s``;
  TRANSLATION: ``v_e = (dx, dy, ds)``;
- every other element: a straight line of length ``l``.
"""

from __future__ import annotations

import math

import numpy as np


def survey_rotation(theta, phi, psi) -> np.ndarray:
    """MAD-X's ``sumtrx(theta, phi, psi)``: the frame rotation ``W = Ry(theta) Rx(-phi)
    Rz(psi)`` of the survey angles [rad], in ``(x, y, s)``: ``(3, 3)``, or ``(..., 3,
    3)`` for arrays of angles."""
    ct, cp, cs = np.cos(theta), np.cos(phi), np.cos(psi)
    st, sp, ss = np.sin(theta), np.sin(phi), np.sin(psi)
    rows = [[ct * cs - st * sp * ss, -ct * ss - st * sp * cs, st * cp],
            [cp * ss, cp * cs, sp],
            [-st * cs - ct * sp * ss, st * ss - ct * sp * cs, ct * cp]]
    return np.stack([np.stack(np.broadcast_arrays(*row), axis=-1) for row in rows], axis=-2)


def bend_rotation(angle: float, tilt: float) -> np.ndarray:
    """``w_e`` of a bend by ``angle`` [rad] in the plane turned by ``tilt`` [rad]."""
    c, s = math.cos(angle), math.sin(angle)
    cp, sp = math.cos(tilt), math.sin(tilt)
    return np.array([[c * cp * cp + sp * sp, (c - 1.0) * cp * sp, -s * cp],
                     [(c - 1.0) * cp * sp, c * sp * sp + cp * cp, -s * sp],
                     [s * cp, s * sp, c]])


#: the frame axis (x, y, s) about which MAD-X's rotation elements turn the frame
ROTATION_AXIS = {"xrotation": 0, "yrotation": 1, "srotation": 2}


def axis_rotation(axis: int, angle: float) -> np.ndarray:
    """Right-handed rotation by ``angle`` [rad] about frame axis ``axis`` (0 x, 1 y, 2 s):
    the ``w_e`` of MAD-X's XROTATION, YROTATION and SROTATION."""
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


def element_frame(e) -> tuple[np.ndarray, np.ndarray | None, float, float]:
    """``(v_e, w_e or None for the identity, angle, tilt)`` of element ``e`` (``suelem``,
    see the module docstring); ``angle`` is the bend angle MAD-X's SURVEY writes in its
    ``angle`` column (a multipole's ``hypot(knl[0], ksl[0])``), ``tilt`` its ``tilt``
    column (an SROTATION's angle)."""
    kw = e.keyword
    length = float(e.length)
    tilt = _float(getattr(e, "tilt", 0.0))
    v = np.array([0.0, 0.0, length])
    if kw in ("sbend", "rbend"):
        a = _float(e.angle)
        if abs(a) >= 1e-13:
            dx, ds = length * (math.cos(a) - 1.0) / a, length * math.sin(a) / a
        else:
            dx, ds = 0.0, length
        v = np.array([dx * math.cos(tilt), dx * math.sin(tilt), ds])
        return v, bend_rotation(a, tilt), a, tilt
    if kw == "multipole":
        knl = list(e.knl or [0.0])
        ksl = list(e.ksl or [0.0])
        a = _float(e.angle) or _float(knl[0])
        return v, bend_rotation(a, tilt), math.hypot(_float(knl[0]), _float(ksl[0])), tilt
    if kw in ROTATION_AXIS:
        a = _float(e.angle)
        return v, axis_rotation(ROTATION_AXIS[kw], a), 0.0, a if kw == "srotation" else tilt
    if kw == "translation":
        return np.array([_float(e.dx), _float(e.dy), _float(e.ds)]), None, 0.0, tilt
    return v, None, 0.0, tilt
