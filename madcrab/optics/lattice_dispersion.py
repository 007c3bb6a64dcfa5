"""``dispersion(lattice)``: crab dispersion ``zeta`` and momentum dispersion ``eta`` along a
lattice, about its closed orbit (default) or the design orbit.

The 6-D mathematics (decoupling matrices, propagation, closed-orbit solution) is in
:mod:`madcrab.optics.dispersion`; the maps about the closed orbit come from
:class:`madcrab.optics.ring_maps.RingMaps`.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from ..elements._core import fixed_parameters
from ..errors import MadcrabError
from .dispersion import (
    DISPERSION_COLUMNS,
    _vec4,
    closed_orbit_dispersion,
    propagate_dispersion_along,
)
from .ring_maps import ORBIT_COLUMNS, RingMaps

__all__ = ["DISPERSION_COLUMNS", "dispersion"]


def dispersion(lattice, mode: str = "closed", method: str = "eigen", start: str | None = None,
               zeta0: object = None, eta0: object = None,
               closed_forms: bool = True, orbit: str = "closed") -> pd.DataFrame:
    """Crab dispersion ``zeta`` and momentum dispersion ``eta`` along a lattice.

    Definitions: paper Eq. (3) definitionOfCrabDispersion, ``zeta = dX/dzbar``, ``eta =
    dX/ddeltabar`` in the decoupled coordinates of ``M(zeta, eta) = M_zeta M_eta`` (Eq.
    (7) M-zeta-eta). Xsuite's 6-D ``dx_zeta`` is ``zeta_x``; its ``dx`` is ``k_x`` with
    ``eta = k / (1 - (J zeta) . k)`` (docs/physics.md).

    Parameters
    ----------
    lattice : madcrab.Lattice
    mode : {"closed", "open"}
        ``"closed"``: periodic solution from the one-turn map at the entrance of
        ``start`` (default: the first element), then propagated around the ring.
        ``"open"``: propagate ``zeta0``, ``eta0`` given at the entrance of ``start``
        to the end of the lattice (a transfer line, or an IR from a crab cavity on).
    method : {"eigen", "edwards-teng"}
        Closed-orbit method (``mode="closed"`` only).
    start : str, optional
        Element name (``"name:n"`` for its n-th occurrence).
    zeta0, eta0 : arrays of 4 (or 2), optional
        Open-mode initial values (default zero).
    closed_forms : bool
        Use the paper's closed forms (Eqs. (17) propagationAlongSection, (23)
        propagationAlongCavity) where an element's map has that form.
    orbit : {"closed", "design"}
        ``"closed"`` (default, ring mode): every element linearised about the ring's
        closed orbit (6-D with an RF cavity on, as ``twiss(method="6d")``; 4-D at
        ``delta = 0`` without); ``"design"``: about ``x = 0`` (the paper's idealised
        models; misses the dispersion a closed-orbit distortion makes in sextupoles).
        Open mode always uses the design orbit.

    Returns
    -------
    pandas.DataFrame
        One row per element at its exit: ``name keyword s`` [m], ``zeta_x zeta_px zeta_y
        zeta_py`` [1, 1/m], ``eta_x eta_px eta_y eta_py`` [m, 1], ``r55_bar r56_bar
        r65_bar r66_bar`` (the element's decoupled longitudinal map, Eq. (11) Rbar;
        ``r56_bar`` in m, ``r65_bar`` in 1/m) and the orbit the maps were linearised
        about, ``x px y py z delta`` [m, rad, m, rad, m, 1]. ``attrs``: ``mode``,
        ``method``, ``start``, ``zeta0``, ``eta0``, ``orbit`` (what the maps are
        linearised about, in words), ``orbit_max`` (max |coordinate| along the ring);
        closed mode also ``q1 q2 qs`` (fractional eigen-mode tunes; ``qs`` the
        longitudinal one's distance from an integer, ``mode3_tune`` its raw value in
        ``[0, 1)``), and ``g``, ``W`` for Edwards-Teng.
    """
    # the element parameters are fixed meanwhile (see madcrab.optics.twiss.twiss)
    with fixed_parameters():
        return _dispersion(lattice, mode, method, start, zeta0, eta0, closed_forms, orbit)


def _dispersion(lattice, mode: str, method: str, start: str | None, zeta0: object,
                eta0: object, closed_forms: bool, orbit: str) -> pd.DataFrame:
    if mode not in ("closed", "open"):
        raise MadcrabError(f"unknown mode {mode!r}: use 'closed' or 'open'")
    if orbit not in ("closed", "design"):
        raise MadcrabError(f"unknown orbit {orbit!r}: use 'closed' or 'design'")
    elements = list(lattice.elements)
    if not elements:
        raise MadcrabError("the lattice has no elements")
    i0 = 0
    if start is not None:
        try:
            i0 = lattice.index(start)
        except KeyError as exc:
            raise MadcrabError(f"start element {start!r} not found in lattice "
                               f"{getattr(lattice, 'name', '')!r}") from exc
    ring = RingMaps(lattice, orbit=orbit if mode == "closed" else "design")
    maps = ring.maps()
    n = len(elements)
    attrs: dict[str, object] = {"mode": mode, "method": method if mode == "closed" else "open",
                                "start": elements[i0].name, "orbit": ring.orbit_kind()}
    if mode == "closed":
        order = np.r_[i0:n, 0:i0]
        co = closed_orbit_dispersion(ring.one_turn(i0), method=method)
        z0, e0 = co.zeta, co.eta
        # qs as the distance of the longitudinal tune from an integer: the sense of
        # rotation in (z, delta) follows the sign of the slip factor.
        qz = float(np.mod(co.tunes[2], 1.0))
        attrs.update({"q1": float(co.tunes[0]), "q2": float(co.tunes[1]),
                      "qs": min(qz, 1.0 - qz), "mode3_tune": qz})
        if co.g is not None:
            attrs.update({"g": co.g, "W": co.W.tolist()})
    else:
        order = np.arange(i0, n)
        z0 = _vec4(zeta0, "zeta0")
        e0 = _vec4(eta0, "eta0")
    attrs.update({"zeta0": np.asarray(z0).tolist(), "eta0": np.asarray(e0).tolist(),
                  "orbit_max": ring.orbit().max_abs.tolist()})
    zeta, eta, block, _ = propagate_dispersion_along(maps[order], z0, e0,
                                                     closed_forms=closed_forms)
    s = np.asarray(lattice.s, dtype=float)
    rows = np.sort(order) if mode == "closed" else order
    inv = np.empty(n, dtype=int)
    inv[order] = np.arange(len(order))
    pick = inv[rows]
    table = pd.DataFrame({
        "name": [elements[i].name for i in rows],
        "keyword": [elements[i].keyword for i in rows],
        "s": s[rows],
    })
    values = np.concatenate([zeta[pick], eta[pick], block[pick].reshape(-1, 4)], axis=1)
    for j, col in enumerate(DISPERSION_COLUMNS):
        table[col] = values[:, j]
    exit_orbit = ring.orbit().entrance[1:]
    for j, col in enumerate(ORBIT_COLUMNS):
        table[col] = exit_orbit[rows, j]
    table.attrs.update(attrs)
    return table
