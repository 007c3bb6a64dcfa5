"""Field errors (MAD-X's EFCOMP) as MAD-X 5.09's TWISS applies them: a node with field
errors acts as a copy of its element with changed strengths.

A node's field errors are integrated multipole strengths ``dkn[j]``, ``dks[j]`` of order
``j`` (``knl`` units, 1/m^j; MAD-X's ``p_fd_err``, normal and skew interleaved). Each
element routine of TWISS (twiss.f90) reads the orders it models and ignores the others
(measured against MAD-X 5.09 with cpymad: the TWISS of the erred node equals the TWISS of
the copy below to 1e-13):

==============  ==========================================================================
QUADRUPOLE      ``k1 += dkn[1]/l``, ``k1s += dks[1]/l`` (tmquad); other orders ignored
SEXTUPOLE       ``k2 += dkn[2]/l``, ``k2s += dks[2]/l`` (tmsext)
OCTUPOLE        ``k3 += dkn[3]/l``, ``k3s += dks[3]/l`` (tmoct)
SBEND, RBEND    the dipole error ``dkn[0]/l`` adds to the body's field as KTAP does
                (``ktap += dkn[0]/angle``; tmbend's ``dh``), ``k1 += dkn[1]/l``,
                ``k2 += dkn[2]/l``, ``l`` the arc length; skew errors and orders above 2
                ignored (tmbend's ``sks`` only enters radiation)
MULTIPOLE       ``knl[j] += dkn[j]``, ``ksl[j] += dks[j]`` for ``j >= 1`` (tmmult); the
                dipole errors are a kick ``Delta px = -dkn[0]``, ``Delta py = +dks[0]``
                that, unlike ``knl[0]``, leaves the momentum and path-length terms and
                the weak focusing of ``lrad`` alone (the multipole's ``dkn0``, ``dks0``)
KICKERS         HKICKER, VKICKER, KICKER, TKICKER alike: ``Delta px += dkn[0]``,
                ``Delta py += dks[0]`` before the tilt, not divided by ``l`` (tmcorr;
                the kicker's ``dkn0``, ``dks0``): an HKICKER kicks vertically too
SOLENOID        ignored (tmsol reads no field errors)
==============  ==========================================================================

EFCOMP gives errors to MAD-X's magnets only (the elements whose definition has
``magnet = 1``: the families above and RFMULTIPOLE); madcrab does not apply an
RFMULTIPOLE's (it warns).
"""

from __future__ import annotations

import numpy as np

from ..errors import MadcrabError

#: families whose TWISS reads field errors, and the orders it reads (normal, skew)
READ_ORDERS: dict[str, tuple[tuple[int, ...], tuple[int, ...]]] = {
    "quadrupole": ((1,), (1,)),
    "sextupole": ((2,), (2,)),
    "octupole": ((3,), (3,)),
    "sbend": ((0, 1, 2), ()),
    "rbend": ((0, 1, 2), ()),
    "hkicker": ((0,), (0,)),
    "vkicker": ((0,), (0,)),
    "kicker": ((0,), (0,)),
    "tkicker": ((0,), (0,)),
    "solenoid": ((), ()),
}


def _family(element) -> str:
    kw = element.keyword
    if kw == "kicker":
        return element.madx_keyword.lower()
    return kw


def ignored_orders(element, errors: np.ndarray) -> tuple[list[int], list[int]] | None:
    """The orders ``(normal, skew)`` of ``errors`` ``(2, m)`` that are nonzero and that
    MAD-X's TWISS ignores on ``element``; None for a family madcrab does not apply field
    errors to at all (an RFMULTIPOLE)."""
    family = _family(element)
    if family == "multipole":
        return [], []
    if family not in READ_ORDERS:
        return None
    read = READ_ORDERS[family]
    return tuple([int(j) for j in np.flatnonzero(errors[p]) if j not in read[p]]
                  for p in (0, 1))


def with_field_errors(element, errors: np.ndarray):
    """A copy of ``element`` with the field errors ``errors`` ``(2, m)`` (``[0, j]``
    normal, ``[1, j]`` skew integrated strengths of order ``j``, 1/m^j) applied as MAD-X's
    TWISS applies them (the module docstring); ``element`` itself for a family that reads
    none of them."""
    family = _family(element)
    errors = np.asarray(errors, dtype=float)

    def err(p: int, j: int) -> float:
        return float(errors[p, j]) if j < errors.shape[1] else 0.0

    if family not in READ_ORDERS and family != "multipole":
        return element
    out = element.copy()
    length = float(element.length)
    if family in ("quadrupole", "sextupole", "octupole"):
        j = {"quadrupole": 1, "sextupole": 2, "octupole": 3}[family]
        if length == 0.0:   # MAD-X's thick routines return at once for l = 0
            return element
        out.set(f"k{j}", float(getattr(element, f"k{j}")) + err(0, j) / length)
        out.set(f"k{j}s", float(getattr(element, f"k{j}s")) + err(1, j) / length)
    elif family in ("sbend", "rbend"):
        if length == 0.0:
            return element
        angle = float(element.angle)
        if err(0, 0):
            if angle == 0.0:
                raise MadcrabError(f"{element.name}: a dipole field error on a bend of zero "
                                 "angle (madcrab's body field of a bend is its KTAP times "
                                 "angle/l)")
            out.set("ktap", float(element.ktap) + err(0, 0) / angle)
        out.set("k1", float(element.k1) + err(0, 1) / length)
        out.set("k2", float(element.k2) + err(0, 2) / length)
    elif family == "multipole":
        knl = [float(v) for v in (element.knl or [0.0])]
        ksl = [float(v) for v in (element.ksl or [0.0])]
        top = int(np.flatnonzero(np.any(errors[:, 1:] != 0.0, axis=0)).max() + 2) \
            if np.any(errors[:, 1:]) else 1
        knl += [0.0] * (top - len(knl))
        ksl += [0.0] * (top - len(ksl))
        for j in range(1, top):
            knl[j] += err(0, j)
            ksl[j] += err(1, j)
        out.set("knl", knl)
        out.set("ksl", ksl)
        out.set("dkn0", float(element.dkn0) + err(0, 0))
        out.set("dks0", float(element.dks0) + err(1, 0))
    elif family in ("hkicker", "vkicker", "kicker", "tkicker"):
        out.set("dkn0", float(element.dkn0) + err(0, 0))
        out.set("dks0", float(element.dks0) + err(1, 0))
    else:   # a solenoid: MAD-X's TWISS reads none
        return element
    return out


def apply_field_errors(elements: list, errors: np.ndarray) -> list:
    """``elements`` with the nodes that have field errors (``errors`` ``(n, 2, m)``,
    rows following ``elements``) replaced by :func:`with_field_errors` copies."""
    out = list(elements)
    for i in np.flatnonzero(np.any(errors != 0.0, axis=(1, 2))).tolist():
        out[i] = with_field_errors(elements[i], errors[i])
    return out
