"""Twiss: linear optics along a lattice, as MAD-X's ``TWISS`` (4-D) or from the 6-D map.

``twiss(lattice)`` returns a :class:`pandas.DataFrame` with one row per element of the
lattice, at its exit, with MAD-X's column names and units:

- ``betx alfx mux bety alfy muy``: for a coupled lattice these are the Edwards-Teng
  normal-mode functions exactly as MAD-X's TWISS computes them (Edwards & Teng 1973, in
  MAD-X's form: the coupling matrix ``R`` of ``twcpin``/``twcptk``, columns
  ``r11 r12 r21 r22``); uncoupled they are the usual Courant-Snyder functions.
  ``mux muy`` are in units of 2 pi.
- ``dx dpx dy dpy``: MAD-X's dispersion, derivatives with respect to ``PT``
  (= the derivative with respect to ``delta`` divided by ``beta0``). At ``deltap``
  MAD-X's probe of momentum ``p0 (1 + deltap)`` is the reference: the derivatives are
  in its ``PT`` (``(1 + deltap) / beta_s`` times those in ``delta``, ``beta_s`` its
  velocity), carried by the maps about the off-momentum closed orbit
  (:func:`_rescale_momenta`); ``alfa`` is then MAD-X's
  (:func:`madx_momentum_compaction`).
- ``x px y py``: the closed orbit (4-D: at fixed ``delta = deltap``).
- ``t pt``: MAD-X's longitudinal orbit coordinates, ``t = -c dt`` [m] (path length and
  time of flight relative to MAD-X's probe particle at ``deltap``, with its ``l
  dtbyds``) and ``pt = dE/(p0 c)`` (0 in 4-D; about a 6-D orbit with RF, ``t = z/beta0``
  and ``pt`` the orbit's energy offset); see :func:`orbit_t_pt`.

``DataFrame.attrs`` holds the summary: ``q1 q2 dq1 dq2 alfa gammatr length deltap``
(``dq1 dq2`` as MAD-X's ``TWISS, CHROM``: ``dQ/dPT`` by a forward difference of the tunes
over ``1e-6`` in ``deltap``, with the off-momentum closed orbit through the sextupoles),
and ``qs`` for a ring with RF (from the 6-D one-turn map).

``method="6d"`` gives the normal-mode optics of the 6-D one-turn map instead
(``beta11 beta22 beta33 alfa11 alfa22 alfa33 mu1 mu2 mu3``, see
:mod:`madcrab.optics.normal_modes`).
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pandas as pd

from ..beam import Beam
from ..elements._core import fixed_parameters, linear_maps
from ..elements.misalign import node_frame_shifts, step_each_frame_change
from ..errors import LostParticleError, MadcrabError, MadcrabWarning, UnstableLatticeError
from ..lattice import Lattice
from ..symplectic import J4, adjugate2, det2, symplectify_cayley
from ..tracking.orbit import orbit_plan
from .closed_orbit import (
    closed_orbit_4d,
    closed_orbit_6d,
    has_active_rf,
    has_momentum_focusing,
    track_orbit,
)
from .maps import cumulative_maps, element_maps
from .normal_modes import eigenmodes, normal_mode_optics, synchrotron_tune

#: a 6-D closed-orbit ``delta`` below this is taken as zero (the 4-D orbit is used)
DELTA_6D_FLOOR = 1e-10

#: MAD-X's step in ``deltap`` for ``TWISS, CHROM`` (``DQ_DELTAP`` in MAD-X's source).
CHROM_STEP = 1e-6

COLUMNS_4D = ("name", "keyword", "s", "l", "betx", "alfx", "mux", "bety", "alfy", "muy",
              "dx", "dpx", "dy", "dpy", "x", "px", "y", "py", "t", "pt")
COLUMNS_6D = ("name", "keyword", "s", "l", "beta11", "beta22", "beta33", "alfa11",
              "alfa22", "alfa33", "mu1", "mu2", "mu3", "x", "px", "y", "py", "z", "delta")

def _inv2(m: np.ndarray) -> np.ndarray:
    return adjugate2(m) / det2(m)[..., None, None]


# --------------------------------------------------------------------------- periodic
def edwards_teng_periodic(m: np.ndarray, deltap: float = 0.0) -> dict[str, object]:
    """Periodic Edwards-Teng functions of a one-turn map, as MAD-X's ``twcpin``.

    Parameters
    ----------
    m : array (6, 6) or (4, 4)
        One-turn map; only the transverse 4x4 block is used.
    deltap : float
        Only for the error message.

    Returns
    -------
    dict
        ``r0`` (2x2 coupling matrix), ``betx alfx bety alfy cosmux cosmuy``.

    Raises
    ------
    UnstableLatticeError
        Names the unstable plane (mode) and its ``cos mu``, as MAD-X reports.
    """
    a, b, c, d = m[0:2, 0:2], m[0:2, 2:4], m[2:4, 0:2], m[2:4, 2:4]
    aux = c + adjugate2(b)
    det = float(det2(aux))
    dtr = 0.5 * (np.trace(a) - np.trace(d))
    arg = det + dtr * dtr
    if arg < 0.0:
        raise UnstableLatticeError(
            f"both modes are unstable for delta(p)/p = {deltap:.6g}: linear coupling too "
            f"strong (det|C + B^+| + ((trA - trD)/2)^2 = {arg:.6g} < 0)",
            plane="xy", value=arg)
    if arg == 0.0:
        r0 = np.eye(2)
    else:
        den = -(dtr + math.copysign(math.sqrt(arg), dtr))
        r0 = aux / den
    e = a - b @ r0
    f = d + r0 @ b
    out: dict[str, object] = {"r0": r0}
    cos_mu = {"x": 0.5 * float(e.trace()), "y": 0.5 * float(f.trace())}
    bad = tuple(p for p, c in cos_mu.items() if not abs(c) < 1.0)
    if bad:
        # every unstable plane is named, as the 6-D eigen-mode solver does
        p, q = bad[0], "y" if bad[0] == "x" else "x"
        what = " and ".join(f"{'horizontal' if b == 'x' else 'vertical'} plane (mode "
                            f"{1 if b == 'x' else 2})" for b in bad)
        err = UnstableLatticeError(
            f"{what} {'is' if len(bad) == 1 else 'are'} unstable for delta(p)/p = "
            f"{deltap:.6g}: cos mu{p} = {cos_mu[p]:.9g} (|cos mu| must be < 1; "
            f"cos mu{q} = {cos_mu[q]:.9g})", plane=p, value=cos_mu[p], planes=bad)
        err.cos_mu = {b: cos_mu[b] for b in bad}
        raise err
    for plane, blk in (("x", e), ("y", f)):
        cosmu = 0.5 * (blk[0, 0] + blk[1, 1])
        out[f"cosmu{plane}"] = cosmu
        sin2 = -blk[0, 1] * blk[1, 0] - 0.25 * (blk[0, 0] - blk[1, 1]) ** 2
        if sin2 < 0.0:
            sin2 = 1e-8  # MAD-X's guard (eps)
        sinmu = math.copysign(math.sqrt(sin2), blk[0, 1])
        out[f"bet{plane}"] = blk[0, 1] / sinmu
        out[f"alf{plane}"] = (blk[0, 0] - blk[1, 1]) / (2.0 * sinmu)
    return out


def periodic_dispersion(m: np.ndarray) -> np.ndarray:
    """Periodic 4-D dispersion ``dX/ddelta`` (x, px, y, py) of a one-turn map:
    ``(1 - M4) D = M[0:4, 5]`` (MAD-X's ``twdisp``, here per ``delta``)."""
    try:
        return np.linalg.solve(np.eye(4) - m[:4, :4], m[:4, 5])
    except np.linalg.LinAlgError:
        raise UnstableLatticeError("no periodic dispersion: 1 - M4 is singular "
                                   "(integer tune)", plane="x") from None


# --------------------------------------------------------------------------- propagation
def propagate_edwards_teng(cum: np.ndarray, init: dict[str, float],
                           r0: np.ndarray, independent: bool = False) -> dict[str, np.ndarray]:
    """Edwards-Teng functions at each element exit from the cumulative maps.

    The mode-1 subspace ``{(u, -R u)}`` and the mode-2 subspace ``{(R^+ v, v)}`` are
    carried by the maps, so the transfer of mode 1 from the start is
    ``E = A - B R0`` and of mode 2 ``F = D + C R0^+`` (blocks of the cumulative map), and
    ``R = -(C - D R0) E^-1``: MAD-X's ``twcptk`` recursion in closed form (without its
    mode flips, which only strongly coupled lattices need).

    ``independent``: each map ``cum[k]`` carries its own start, ``init`` values
    ``(n,)`` and ``r0`` ``(n, 2, 2)`` (one step of ``twcptk`` each, the phase added to
    the start's without unwrapping across rows: the optics inside elements).
    """
    a, b = cum[:, 0:2, 0:2], cum[:, 0:2, 2:4]
    c, d = cum[:, 2:4, 0:2], cum[:, 2:4, 2:4]
    e = a - b @ r0
    f = d + c @ adjugate2(r0)
    dete = det2(e)
    out: dict[str, np.ndarray] = {}
    for plane, blk in (("x", e), ("y", f)):
        bet0, alf0 = init[f"bet{plane}"], init[f"alf{plane}"]
        tb = blk[:, 0, 0] * bet0 - blk[:, 0, 1] * alf0
        ta = blk[:, 1, 0] * bet0 - blk[:, 1, 1] * alf0
        # MAD-X divides both modes by det(E) (= det(F) for symplectic maps)
        out[f"bet{plane}"] = (tb * tb + blk[:, 0, 1] ** 2) / (dete * bet0)
        out[f"alf{plane}"] = -(ta * tb + blk[:, 0, 1] * blk[:, 1, 1]) / (dete * bet0)
        phase = np.arctan2(blk[:, 0, 1], tb)
        if not independent:
            phase = np.unwrap(np.concatenate([[0.0], phase]))[1:]
        out[f"mu{plane}"] = phase / (2 * np.pi) + init.get(f"mu{plane}", 0.0)
    r = -(c - d @ r0) @ _inv2(e)
    for i in range(2):
        for j in range(2):
            out[f"r{i + 1}{j + 1}"] = r[:, i, j]
    return out


def madx_dispersion_maps(maps: np.ndarray) -> np.ndarray:
    """Element maps as MAD-X's TWISS uses them for the dispersion: after each element
    it resets the dispersion vector to ``(D, 0, 1)``, so the ``z`` column and the
    ``delta`` row of each map drop out (RF cavities, crab cavities, MATRIX ``RM_i5``)."""
    p = maps.copy()
    p[:, 0:4, 4] = 0.0
    p[:, 5, :] = 0.0
    p[:, 5, 5] = 1.0
    return p


def madx_propagation_maps(maps: np.ndarray, cum: np.ndarray) -> np.ndarray:
    """Cumulative maps as MAD-X's TWISS propagates the optics: products of the maps of
    :func:`madx_dispersion_maps` (the transverse blocks and the delta column of every
    element), ``cum`` itself when no element couples ``z`` into the transverse plane
    or changes ``delta``."""
    p = madx_dispersion_maps(maps)
    if np.array_equal(p, maps):
        return cum
    return cumulative_maps(p)


#: an element whose transverse 4x4 block is farther than this from symplectic (``max
#: |A^T J4 A - J4|``: a MATRIX that couples ``t``, ``pt`` into ``x``, ``y`` both ways) is
#: carried by a step of its own (:func:`madx_edwards_teng`)
STEP_ALONE_TOL = 1e-10


def madx_edwards_teng(maps: np.ndarray, cum: np.ndarray, init: dict[str, float],
                      r0: np.ndarray) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """The Edwards-Teng functions at each element exit as MAD-X's TWISS carries them
    (``twcptk``, one element after the other, twiss.f90) from the element maps
    ``maps`` (their cumulative products ``cum``), and the cumulative maps of
    :func:`madx_propagation_maps` (which carry the dispersion).

    Where the transverse 4x4 blocks are symplectic, the closed form of
    :func:`propagate_edwards_teng` is MAD-X's recursion; an element whose block is not
    (a MATRIX whose ``t``, ``pt`` rows and columns couple to ``x``, ``y``: its 6x6 map
    is symplectic, its 4x4 block is not) is one step of ``twcptk`` on its own: the
    second mode is carried by its ``F = D + C R^+`` and both modes are divided by
    ``det E`` (``twcptk_twiss``), which no product of the blocks reproduces (measured,
    MAD-X 5.09: ``bety`` after a 6-D coupled MATRIX and a drift, 11.4142 against 11.4197
    from the closed form over both)."""
    pcum = madx_propagation_maps(maps, cum)
    p = madx_dispersion_maps(maps)
    a4 = p[:, :4, :4]
    err = np.abs(np.swapaxes(a4, -1, -2) @ J4 @ a4 - J4).max(axis=(1, 2))
    alone = np.flatnonzero(err > STEP_ALONE_TOL)
    if not len(alone):
        return propagate_edwards_teng(pcum, init, r0), pcum
    edges = sorted({0, len(p), *alone.tolist(), *(alone + 1).tolist()})
    state, r = dict(init), np.asarray(r0, dtype=float)
    parts: list[dict[str, np.ndarray]] = []
    for begin, end in zip(edges[:-1], edges[1:], strict=True):
        part = propagate_edwards_teng(cumulative_maps(p[begin:end]), state, r)
        parts.append(part)
        state = {k: float(part[k][-1]) for k in ("betx", "alfx", "mux", "bety", "alfy",
                                                 "muy")}
        r = np.array([[part["r11"][-1], part["r12"][-1]],
                      [part["r21"][-1], part["r22"][-1]]])
    return {k: np.concatenate([q[k] for q in parts]) for k in parts[0]}, pcum


# --------------------------------------------------------------------------- helpers
def _ring_default(ring: bool | None, init: dict) -> bool:
    if ring is not None:
        return bool(ring)
    return not ("betx" in init or "bety" in init)


def _crab_cavities_on(lattice: Lattice) -> list[str]:
    return [e.name for e in lattice.elements if e.is_active_crab_cavity]


def _beta_at(lattice: Lattice, deltap: float) -> float:
    """Relativistic beta of a particle at momentum offset ``deltap``."""
    beam = lattice.beam
    bg = beam.beta * beam.gamma * (1.0 + deltap)
    return bg / math.sqrt(1.0 + bg * bg)


def madx_dz_corrections(lattice: Lattice, deltap: float,
                        maps: np.ndarray | None = None) -> np.ndarray:
    """What each element's MAD-X ``RE(5,6)`` at ``deltap`` adds to madcrab's: ``beta_s^2
    RE(5,6) = M56 + c`` with ``M`` the element's map in the probe's coordinates
    (:func:`_rescale_momenta`; MAD-X's ``t = z / beta_s`` and ``pt = beta_s delta_s``
    otherwise, measured on single elements of every family against MAD-X 5.09).

    ``c = (1 + deltap) f l (beta_s / beta0 - 1) - [feed-down]``: madcrab's ``z`` takes
    the velocity slip ``l (1 - beta0/beta)`` about ``beta0`` (``f``:
    :func:`~madcrab.elements._core.drift_factor`; none for MATRIX), MAD-X's ``t`` about
    the probe's ``beta_s`` (a drift's ``RE(5,6) = l / (beta_s gamma_s)^2``); and about
    an orbit MAD-X's ``RE(5,6)`` is the one on the axis except in the families with
    ``madx_dz_ddelta_feed_down`` (bends, separators), so madcrab's orbit part of
    ``M56`` (its path terms) is taken off the others.

    Parameters
    ----------
    lattice : Lattice
    deltap : float
        The probe's momentum offset; zeros when it is 0.
    maps : array (n, 6, 6), optional
        The element maps about the TWISS orbit in the probe's coordinates; without
        them, the maps on the axis (no feed-down part).

    Returns
    -------
    array (n,)
        ``c`` per element [m].
    """
    elems = lattice.elements
    if deltap == 0.0:
        return np.zeros(len(elems))
    from ..elements._core import drift_factor

    beam = lattice.beam
    beta_s = _beta_at(lattice, deltap)
    length = np.array([0.0 if e.keyword in _NO_SLIP else e.length for e in elems])
    c = length * ((1.0 + deltap) * float(drift_factor(beam, deltap))
                  * (beta_s / beam.beta - 1.0))
    if maps is not None:
        axis = _rescale_momenta(element_maps(lattice, delta=deltap), deltap)[:, 4, 5]
        none = np.array([not getattr(e, "madx_dz_ddelta_feed_down", False)
                         for e in elems])
        c = c - np.where(none, maps[:, 4, 5] - axis, 0.0)
    return c


def madx_momentum_compaction(lattice: Lattice, one_turn: np.ndarray, disp: np.ndarray,
                             deltap: float, dz: float = 0.0) -> float:
    """MAD-X's momentum compaction ``alfa`` [1] of a one-turn map at ``deltap``.

    MAD-X (twiss.f90 ``tw_summ`` about the TWISS orbit; mad_beam.c ``adjust_probe``
    about the axis, its probe's ``alfa``): ``alfa = 1/gamma_s^2 - beta_s^2 sd / C``,
    ``sd = RT(5,6) + RT(5,1:4) D(1:4)`` in the ``(t, pt)`` of its probe at ``deltap``
    (``beta_s``, ``gamma_s`` the probe's). In the probe's coordinates of madcrab
    (:func:`_rescale_momenta`) ``beta_s^2 sd = M56 + dz + M5j D_j``, ``dz`` the sum of
    the elements' :func:`madx_dz_corrections`.

    Parameters
    ----------
    lattice : Lattice
        Gives the beam and the circumference ``C`` [m].
    one_turn : array (6, 6)
        The one-turn map in the probe's coordinates at ``deltap``.
    disp : array (4,)
        The dispersion ``(x, px, y, py)`` per the probe's ``delta_s`` [m, 1] at the
        map's start (MAD-X: the TWISS dispersion at the end; the periodic one).
    deltap : float
        The probe's momentum offset.
    dz : float
        The sum of :func:`madx_dz_corrections` [m] (0 on momentum).

    Returns
    -------
    float
        ``alfa``; on momentum ``1/gamma0^2 - (M56 + M5j D_j) / C``.
    """
    circ = lattice.length
    beta_s = _beta_at(lattice, deltap)
    if deltap == 0.0:
        path = (one_turn[4, 5] + one_turn[4, :4] @ disp) / circ
        return 1.0 / (1.0 / math.sqrt(1.0 - beta_s * beta_s)) ** 2 - path
    path = (one_turn[4, 5] + dz + one_turn[4, :4] @ disp) / circ
    return (1.0 - beta_s * beta_s) - path


def _probe_beta(lattice: Lattice, deltap: float) -> float:
    """The velocity of MAD-X's probe at ``deltap`` (:func:`_beta_at`), the beam's own
    ``beta`` on momentum (for ``RMATRIX``'s ``(t, pt)``)."""
    return _beta_at(lattice, deltap) if deltap != 0.0 else lattice.beam.beta


def madx_dtbyds(lattice: Lattice, deltap: float, ring: bool = True) -> float:
    """MAD-X's ``DTBYDS`` of its probe particle at ``deltap`` (``adjust_probe``): the
    ``t`` per metre [1] that every thick element's map adds as ``ek(5) = l dtbyds``.

    ``dtbyds = deltap tmp / beta_s`` with ``tmp = -beta_s^2 ds / C = alfa - 1/gamma_s^2``,
    ``ds = R56 + R5j D_j`` of the one-turn map about the axis at ``deltap`` (MAD-X's
    ``tmrefe``: no orbit, no kicks; a misaligned element's frame changes in its map,
    which is about the axis, not about the orbit they make: ``tmfrst`` without ``ftrk``)
    with its periodic dispersion, ``beta_s`` the
    velocity at ``deltap``, ``alfa`` the probe's momentum compaction
    (:func:`madx_momentum_compaction`). Zero on momentum. For a line (``ring=False``)
    MAD-X takes ``D = 0`` there (measured, MAD-X 5.09: the initial ``dx`` of the TWISS
    command is not used).
    """
    if deltap == 0.0:
        return 0.0
    beta_s = _beta_at(lattice, deltap)
    # MAD-X's tmrefe: the misaligned elements' maps about the axis, not about the orbit
    # their frame changes make (measured: a line through an sbend of angle 0.02 with
    # dx = 2e-4 at deltap = -3e-3 had its t 7.5e-10 m per metre off MAD-X's with them)
    m = _rescale_momenta(cumulative_maps(element_maps(
        lattice, delta=deltap, frames_move_orbit=False))[-1], deltap)
    d = periodic_dispersion(m) if ring else np.zeros(4)
    dz = float(madx_dz_corrections(lattice, deltap).sum())
    tmp = madx_momentum_compaction(lattice, m, d, deltap, dz) - (1.0 - beta_s * beta_s)
    return deltap * tmp / beta_s


#: families without the drift's velocity slip ``l (1 - beta0/beta)`` and without MAD-X's
#: ``l dtbyds`` (an affine map given by the user: MAD-X's tmarb)
_NO_SLIP = frozenset({"matrix"})


def _no_reference_bend(multipole) -> bool:
    """A MULTIPOLE without ``knl[0]``, ``ksl[0]``: its thin kick has no path-length
    terms (``Delta z = -knl[0] x + ksl[0] y``)."""
    return all(not v or not float(v[0]) for v in (multipole.knl, multipole.ksl))


def _no_path_on_axis(e) -> bool:
    """True when a particle on the axis at ``delta = 0`` stays there through ``e``
    (no dipole field off the reference curvature, no misalignment), so that its
    path length is the reference's (a shortcut of :func:`orbit_t_pt`)."""
    from .closed_orbit import _MISALIGNMENTS

    extra = getattr(e, "extra", {}) or {}
    if any(float(extra.get(k, 0.0) or 0.0) for k in _MISALIGNMENTS):
        return False
    if e.keyword in ("quadrupole", "sextupole", "octupole", "solenoid"):
        return True
    if e.keyword == "multipole":
        return _no_reference_bend(e)
    if e.keyword in ("sbend", "rbend"):
        # k0 = 0 means the field of the curvature angle / l
        return float(e.k0) == 0.0
    return False


def orbit_t_steps(lattice: Lattice, entrance: np.ndarray, deltap: float,
                  dtbyds: float, fixed_momentum: bool = True) -> np.ndarray:
    """MAD-X's ``t`` gained by the orbit in each element (see :func:`orbit_t_pt`).

    Parameters
    ----------
    lattice : Lattice
        The elements (a ring, or pieces of one: their order does not matter).
    entrance : array (n, 6)
        The orbit at each element's entrance, ``px, py`` normalised to ``p0``.
    deltap : float
        The probe's momentum offset.
    dtbyds : float
        MAD-X's ``dtbyds`` (:func:`madx_dtbyds`).
    fixed_momentum : bool
        The orbit is a 4-D one at fixed momentum (its ``delta`` the probe's); False: a
        line's or a 6-D orbit, whose ``delta`` is a coordinate about the probe (the
        elements' :meth:`~madcrab.elements.base.Element.orbit_step` as it was tracked).

    Returns
    -------
    array (n,)
        ``Delta t`` [m] per element.
    """
    from ..elements._core import beta_slip
    from .closed_orbit import _is_linear_on_axis

    beam = lattice.beam
    elems = lattice.elements
    beta_s = _beta_at(lattice, deltap)
    slip = float(beta_slip(beam, np.float64(deltap)))   # 1 - beta0/beta_s, 0 at deltap = 0
    dt = np.zeros(len(elems))
    # a misaligned node: the element's own step from the orbit its entrance frame change
    # makes, and the z of both frame changes (``shifted``: the z they add)
    shifts = node_frame_shifts(lattice)
    shifted = np.zeros(len(elems))
    stepped = _stepped_by_plan(lattice, entrance)
    if shifts:
        entrance = entrance.copy()
        nodes = list(shifts)
        c = np.ascontiguousarray(entrance[nodes].T)
        step_each_frame_change([shifts[i][0] for i in nodes], c, beam, fixed_momentum)
        shifted[nodes] = c[4] - entrance[nodes, 4]
        entrance[nodes] = c.T
    # drifts (most elements of a ring) at once: drift_track's z, whose transverse path
    # -l (px^2 + py^2) / (2 P^2) is MAD-X's TE(5, 2, 2) ... exactly
    drift_len = [e.drift_length() if _is_linear_on_axis(e) and i not in shifts else None
                 for i, e in enumerate(elems)]
    is_drift = np.array([v is not None for v in drift_len], dtype=bool)
    if np.any(is_drift):
        o = entrance[is_drift]
        length = np.array([v for v in drift_len if v is not None])
        p = 1.0 + o[:, 5]
        dz = (length * beta_slip(beam, o[:, 5])
              - length * (o[:, 1] ** 2 + o[:, 3] ** 2) / (2.0 * p * p))
        dt[is_drift] = length * dtbyds + (dz - length * slip) / beta_s
    # the other elements: their orbit columns (bends: the orbit, mirrored and on the
    # axis: the quadratic part of the linear body's z, which MAD-X's second-order map
    # replaces by its own), stepped together for all elements of equal parameters
    groups: dict[int, list[tuple[int, int, int]]] = {}   # (element, column, columns)
    # by the first element that acts alike in its own frame (a misaligned node's frame
    # changes are made node by node, before and after)
    alike = lattice.alike(misaligned_apart=False).tolist()
    cols: list[np.ndarray] = []
    ncols = 0
    for i, e in enumerate(elems):
        if is_drift[i]:
            continue
        x0 = entrance[i]
        if e.keyword == "multipole" and e.length == 0.0 and _no_reference_bend(e) \
                and i not in shifts:
            continue                    # a thin kick without knl[0], ksl[0]: no path
        if not np.any(x0[:4]) and x0[5] == 0.0 and deltap == 0.0 and _no_path_on_axis(e) \
                and i not in shifts:
            continue                    # on the axis at p0, no kick: no path length
        bend = e.keyword in ("sbend", "rbend") and e.length != 0.0 and np.any(x0[:4])
        c = np.repeat(x0[:, None], 3 if bend else 1, axis=1)
        if bend:
            c[:4, 1] = -x0[:4]
            c[:4, 2] = 0.0
        groups.setdefault(alike[i], []).append((i, ncols, c.shape[1]))
        cols.append(c)
        ncols += c.shape[1]
    if not cols:
        return dt + shifted / beta_s
    moved = np.concatenate(cols, axis=1)
    for members in groups.values():
        if stepped is not None:   # the compiled plan's steps, the misaligned nodes apart
            for i, j, k in members:
                if i not in shifts:
                    moved[:, j:j + k] = stepped[i + 1, :, :k]
            members = [m for m in members if m[0] in shifts]
            if not members:
                continue
        idx = np.concatenate([np.arange(j, j + k) for _, j, k in members])
        c = np.ascontiguousarray(moved[:, idx])
        elems[members[0][0]].orbit_step(c, beam, fixed_momentum)   # equal parameters
        moved[:, idx] = c
    if shifts:   # the exit frame changes of the misaligned nodes that were stepped
        column = {i: j for members in groups.values() for i, j, _ in members}
        nodes = [i for i in shifts if i in column]
        c = np.ascontiguousarray(moved[:, [column[i] for i in nodes]])
        z0 = c[4].copy()
        step_each_frame_change([shifts[i][1] for i in nodes], c, beam, fixed_momentum)
        shifted[nodes] += c[4] - z0
    for members in groups.values():
        path = None                     # the bends' path terms, equal for the group
        for i, j, k in members:
            e, x0 = elems[i], entrance[i]
            dz = moved[4, j] - x0[4] + shifted[i]
            if k == 3:
                if path is None:
                    path = e.path_second_order(beam)
                quad = 0.5 * (moved[4, j] + moved[4, j + 1]) - moved[4, j + 2]
                dz += x0[:4] @ path @ x0[:4] - quad
            if e.keyword in _NO_SLIP:
                dt[i] = dz / beta_s
            else:
                dt[i] = e.length * dtbyds + (dz - e.length * slip) / beta_s
    return dt


def _stepped_by_plan(lattice: Lattice, entrance: np.ndarray) -> np.ndarray | None:
    """:func:`orbit_t_steps`' element steps by the lattice's compiled orbit plan
    (:meth:`~madcrab.tracking.orbit.OrbitPlan.step_each`), or None where there is none
    or the orbit's ``delta`` changes along the lattice (a line with RF): ``(n + 1, 6,
    3)``, ``[i + 1]`` element ``i``'s exit from its entrance ``entrance[i]``, from it
    mirrored and from it on the axis (``x, px, y, py`` zero)."""
    plan = orbit_plan(lattice)
    if plan is None or np.any(entrance[:, 5] != entrance[0, 5]):
        return None
    inp = np.repeat(entrance[:, :, None], 3, axis=2)
    inp[:, :4, 1] *= -1.0
    inp[:, :4, 2] = 0.0
    return plan.step_each(lattice, inp)


def orbit_t_pt(lattice: Lattice, entrance: np.ndarray, deltap: float,
               t0: float = 0.0, ring: bool = True,
               fixed_momentum: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """MAD-X's ``t`` and ``pt`` of the TWISS orbit at each element's exit.

    MAD-X moves its orbit vector ``(x, px, y, py, t, pt)`` through each element with the
    element's second-order map (``tmtrak``: ``ek + RE X + TE X X``), about its probe
    particle at ``deltap``: in 4-D its ``pt`` stays 0 (the momentum offset is in the
    probe, not in the orbit) and ``t`` collects the orbit's path length,
    ``t = -c dt`` [m] relative to the probe (which moves on the design orbit at its
    velocity ``beta_s``), plus ``l dtbyds`` per thick element (:func:`madx_dtbyds`).
    Here each element's own :meth:`orbit_step` moves the orbit (with ``z``), so that
    ``Delta t = l dtbyds + (Delta z - l (1 - beta0/beta_s)) / beta_s`` (``z`` is conjugate
    to ``delta``: its path-length terms have no ``beta0/beta`` factor), and bends add
    MAD-X's second-order path terms beyond their linear body
    (:meth:`~madcrab.elements.SBend.path_second_order`).

    About a 6-D orbit (``deltap = 0``, ``delta`` changed by the RF) ``t = z / beta0``
    and ``pt = E / (p0 c) - 1 / beta0`` of the orbit's ``delta``.

    Parameters
    ----------
    lattice : Lattice
    entrance : array (n + 1, 6)
        The orbit ``(x, px, y, py, z, delta)`` at each element's entrance (last row: the
        end), ``px, py`` normalised to ``p0``.
    deltap : float
        The probe's momentum offset (4-D ``deltap``; 0 about a 6-D orbit).
    t0 : float
        ``t`` at the start [m].
    ring : bool
        A ring (``dtbyds`` with the periodic dispersion) or a line.
    fixed_momentum : bool
        A 4-D orbit at fixed momentum; False: a line's or a 6-D orbit (see
        :func:`orbit_t_steps`).

    Returns
    -------
    (t, pt) : arrays (n,)
        ``t`` [m] (MAD-X's sign: ``t > 0`` ahead of the probe) and ``pt = dE / (p0 c)``.
    """
    beam = lattice.beam
    dt = orbit_t_steps(lattice, entrance[:-1], deltap, madx_dtbyds(lattice, deltap, ring),
                       fixed_momentum)
    t = t0 + np.cumsum(dt)
    return t, pt_of_delta(entrance[1:, 5], deltap, beam)


def pt_of_delta(delta: np.ndarray, deltap: float, beam: Beam) -> np.ndarray:
    """MAD-X's ``pt = (E(delta) - E(deltap)) / (p0 c)`` of orbits at momentum offset
    ``delta``, relative to the probe at ``deltap`` (0 at fixed momentum), written
    without the cancellation of ``E - E0``; :func:`delta_of_pt` is its inverse."""
    bg0 = beam.beta * beam.gamma

    def energy(v):
        return np.sqrt((1.0 + v) ** 2 + 1.0 / (bg0 * bg0))

    d = np.asarray(delta, dtype=float)
    return (d - deltap) * (2.0 + d + deltap) / (energy(d) + energy(deltap))


def delta_of_pt(pt: np.ndarray, deltap: float, beam: Beam) -> np.ndarray:
    """``delta = (p - p0) / p0`` of orbits whose MAD-X ``pt`` (energy offset over
    ``p0 c``, about the probe at ``deltap``) is ``pt``: the inverse of
    :func:`orbit_t_pt`'s ``pt = (E(delta) - E(deltap)) / (p0 c)``; ``deltap`` exactly
    where ``pt = 0`` (4-D). ``beam`` gives ``beta0 gamma0``."""
    bg0 = beam.beta * beam.gamma
    e_s = math.sqrt((1.0 + deltap) ** 2 + 1.0 / (bg0 * bg0))
    pt = np.asarray(pt, dtype=float)
    return np.where(pt == 0.0, deltap, np.sqrt((pt + e_s) ** 2 - 1.0 / (bg0 * bg0)) - 1.0)


def _line_orbit(lattice: Lattice, start: np.ndarray) -> np.ndarray:
    """The orbit of a line from ``start`` (6 coordinates), at every element entrance and
    the end, ``(n + 1, 6)``: tracked in 6-D, as MAD-X's TWISS of a line moves its orbit
    (``tmtrak``, all six coordinates), so that a cavity off its zero crossing changes
    the orbit's momentum for the elements after it. (A ring's 4-D orbit is closed at
    fixed momentum instead: ``closed_orbit_4d``.) Where the momentum stays the start's,
    the orbit steps are those at fixed momentum (:func:`_orbit_at_fixed_momentum`):
    MAD-X's maps at its probe's ``deltap`` (the ring's 4-D orbit model; the 6-D
    tracking of the bends and edges is the physical particle's; measured on a line of
    tilted bends with edges at ``deltap = 3e-3``: the orbit 2e-6 m off MAD-X's before,
    2e-12 m after)."""
    return track_orbit(lattice, start,
                       fixed_momentum=_orbit_at_fixed_momentum(lattice))


def _orbit_at_fixed_momentum(lattice: Lattice) -> bool:
    """A TWISS orbit that is not a ring's 4-D closed orbit (a line's, or the orbit
    through the pieces of a CENTRE row) is moved at fixed momentum, by
    MAD-X's maps at its probe's momentum, whenever no element can change the momentum
    (no active RF or crab cavity, RF multipole or MATRIX that changes ``pt``:
    :attr:`~madcrab.elements.base.Element.kicks_momentum`; see :func:`_line_orbit`), on
    momentum too: a line through bends with a dipole field
    error (``k0 != angle / l``) and a 1 mm orbit had ``x`` 1.8e-9 m off MAD-X's at
    ``deltap = 0`` tracked as a particle, 2e-13 m at fixed momentum (and its CHROM,
    whose second TWISS at ``1e-6`` is at fixed momentum, ``dq1`` 1.9e-4 off)."""
    return not any(e.kicks_momentum for e in lattice.elements)


def _base_frame(lattice: Lattice) -> pd.DataFrame:
    def compute():
        elems = lattice.elements
        return {"name": [e.name for e in elems],
                "keyword": [getattr(e, "madx_keyword", e.keyword) for e in elems],
                "s": lattice.s, "l": np.array([e.length for e in elems], dtype=float)}
    return pd.DataFrame(lattice.derived("twiss base columns", compute))


def _tunes_from_maps(maps: np.ndarray, deltap: float) -> tuple[float, float]:
    """Full tunes (phase advance over the lattice / 2 pi) from element maps."""
    cum = cumulative_maps(maps)
    per = edwards_teng_periodic(symplectify_cayley(cum[-1]), deltap)
    opt, _ = madx_edwards_teng(maps, cum, per, per["r0"])
    return float(opt["mux"][-1]), float(opt["muy"][-1])


# --------------------------------------------------------------------------- public API
def twiss(lattice: Lattice, method: str = "4d", deltap: float = 0.0, chrom: bool = True,
          ring: bool | None = None, centre: bool = False, rmatrix: bool = False,
          **init: float) -> pd.DataFrame:
    """Linear optics of a ring (periodic solution) or a line (initial conditions).

    Parameters
    ----------
    lattice : Lattice
    method : {"4d", "6d"}
        ``"4d"``: MAD-X's TWISS (fixed momentum, RF only through the one-turn map);
        ``"6d"``: normal-mode optics of the 6-D one-turn map (needs active RF).
    deltap : float
        Momentum offset dp/p0 of the 4-D optics: one number (MAD-X's ``DELTAP = a:b:c``,
        one TWISS per offset of a range, is one call per offset here; a range or a
        list is refused).
    chrom : bool
        Compute ``dq1 dq2`` as MAD-X's ``TWISS, CHROM`` (one more closed orbit).
    ring : bool, optional
        Periodic solution; default: a ring unless ``betx``/``bety`` are given.
    centre : bool
        As MAD-X's ``TWISS, CENTRE``: the 4-D optics and orbit at the middle of each
        element by each family's own rule (MAD-X 5.09's element routines with
        ``fcentre``: a kicker's half kick, a cavity's kick, a bend without its exit
        edge, see :func:`centre_table`), ``s`` at the middle.
    rmatrix : bool
        Add ``re11 ... re66``, the cumulative map in MAD-X's ``(x, px, y, py, t, pt)``
        (MAD-X's ``TWISS, RMATRIX``; 4-D only).
    **init : float
        Initial conditions of a line, MAD-X's names and units: ``betx alfx mux bety alfy
        muy`` (m, 1, 2 pi), ``dx dpx dy dpy`` (per ``PT``, as MAD-X), ``x px y py`` (m, rad),
        ``t`` (m, MAD-X's ``t`` of the orbit at the start).

    Returns
    -------
    pandas.DataFrame
        One row per element at its exit (see the module docstring for the columns),
        summary in ``.attrs``.

    Raises
    ------
    UnstableLatticeError
        No periodic solution (names the plane and ``cos mu``), or no closed orbit.
    MadcrabError
        Bad arguments.
    """
    try:
        deltap = float(deltap)
    except (TypeError, ValueError):
        raise MadcrabError(
            f"twiss: deltap is one momentum offset (a number), not {deltap!r}; MAD-X's "
            "TWISS, DELTAP=a:b:c (a range) makes one TWISS per offset: call twiss once "
            "per offset, e.g. [twiss(lattice, deltap=d) for d in (1e-3, 2e-3, 3e-3)]"
        ) from None
    known = {"betx", "alfx", "mux", "bety", "alfy", "muy", "dx", "dpx", "dy", "dpy",
             "x", "px", "y", "py", "t"}
    unknown = set(init) - known
    if unknown:
        raise MadcrabError(f"twiss: unknown initial condition(s) {sorted(unknown)}; "
                           f"known: {sorted(known)}")
    method = method.lower()
    if method not in ("4d", "6d"):
        raise MadcrabError(f"twiss: method must be '4d' or '6d', not {method!r}")
    is_ring = _ring_default(ring, init)
    if method == "6d" and not is_ring:
        raise MadcrabError("twiss(method='6d') is for rings (periodic 6-D map)")
    # the element parameters are fixed during one twiss: what the element maps compute
    # from them alone is shared by the maps about every orbit and momentum
    with fixed_parameters():
        if method == "6d":
            return _twiss_6d(lattice)
        table, cum, dz = _twiss_4d(lattice, deltap, chrom, is_ring, init)
        add_strength_columns(table, lattice)
        if rmatrix:   # the optics' own cumulative maps, about the orbit twiss found
            _set_re_columns(table, cum, _probe_beta(lattice, deltap), is_ring, dz)
        return centre_table(table, lattice) if centre else table


def _twiss_4d(lattice: Lattice, deltap: float, chrom: bool, is_ring: bool,
              init: dict) -> tuple[pd.DataFrame, np.ndarray, np.ndarray]:
    """The 4-D table, the cumulative maps of the optics (the probe's coordinates) and
    the elements' :func:`madx_dz_corrections` (zeros on momentum)."""
    crabs = _crab_cavities_on(lattice)
    if crabs:
        warnings.warn(
            f"twiss(method='4d'): crab cavities are on ({', '.join(crabs[:3])}"
            f"{', ...' if len(crabs) > 3 else ''}); the 4-D dispersion is not periodic "
            "and means little. Use madcrab.dispersion (crab dispersion zeta, momentum "
            "dispersion eta) and twiss(method='6d') for the 6-D optics.",
            MadcrabWarning, stacklevel=3)
    if getattr(lattice.beam, "radiate", False):
        warnings.warn(
            "the beam has RADIATE on: MAD-X's TWISS finds the closed orbit with the "
            "radiation energy loss (a tapered orbit); madcrab's twiss ignores radiation",
            MadcrabWarning, stacklevel=3)
    beta_p = _beta_at(lattice, deltap)
    if is_ring:
        deltas = [deltap, deltap + CHROM_STEP] if chrom else [deltap]
        guess = co6 = None
        if deltap == 0.0 and has_momentum_focusing(lattice):
            # MAD-X's TWISS (tmclor) finds the closed orbit in 6-D when a cavity is on
            # (or a MATRIX changes pt: the one-turn map is not static, m66sta):
            # a lag moves it in z to the RF zero crossing, the path length of a
            # transverse orbit (kickers) gives it z and delta != 0; the optics are
            # linearised about that orbit
            co6 = _closed_orbit_6d_checked(lattice)
            guess = np.repeat(co6.start[:, None], len(deltas), axis=1)
            if abs(co6.start[5]) < DELTA_6D_FLOOR:
                # no momentum offset beyond the 6-D search's round-off: the 4-D orbit
                # at delta = 0 (with the 6-D z) is the same orbit, closed more precisely
                # (FCC-ee: a 6-D delta of round-off size moves alfy by 1e-5 at alfy = 3143)
                co6 = None
        orbits: list = []
        if co6 is None or chrom:
            # the 4-D orbits at fixed momentum: the optics without RF, and the
            # chromaticity (MAD-X's without its RF double count, see the README)
            try:
                orbits = closed_orbit_4d(
                    lattice, np.array(deltas), guess=guess,
                    check=lambda m, d: edwards_teng_periodic(symplectify_cayley(m), d))
            except LostParticleError:
                # an unstable ring loses the orbit particle: say why, if that is the cause
                ref = cumulative_maps(element_maps(lattice, delta=deltap))[-1]
                edwards_teng_periodic(symplectify_cayley(ref), deltap)
                raise
        co = orbits[0] if co6 is None else co6
    else:
        if "betx" not in init or "bety" not in init:
            raise MadcrabError("twiss of a line needs both betx and bety (> 0)")
        # MAD-X's px, py at deltap are per its probe's momentum p0 (1 + deltap)
        p = 1.0 + deltap
        start = np.array([init.get("x", 0.0), init.get("px", 0.0) * p, init.get("y", 0.0),
                          init.get("py", 0.0) * p, lattice.beam.beta * init.get("t", 0.0),
                          deltap])
        from .closed_orbit import ClosedOrbit
        co = ClosedOrbit(start, _line_orbit(lattice, start), 0.0, 0)
    # a line's orbit and a 6-D one change delta along the lattice about MAD-X's probe
    # at the command's deltap (a ring's 4-D orbits are each their own probe)
    probe = None if is_ring and co6 is None else deltap
    maps = co.maps if co.maps is not None else element_maps(
        lattice, orbits=co.entrance[:-1], probe_delta=probe)
    if deltap != 0.0:
        maps = _rescale_momenta(maps, deltap)
    cum = cumulative_maps(maps)
    dz = madx_dz_corrections(lattice, deltap, maps)
    if is_ring:
        # MAD-X's twcpin works on the symplectified one-turn map
        ms = symplectify_cayley(cum[-1])
        per = edwards_teng_periodic(ms, deltap)
        r0 = per["r0"]
        d0 = periodic_dispersion(ms)
        start_opt = {k: per[k] for k in ("betx", "alfx", "bety", "alfy")}
    else:
        for k in ("betx", "bety"):
            if not float(init[k]) > 0.0:
                raise MadcrabError(f"twiss of a line: {k} must be > 0, got {init[k]!r}")
        r0 = np.zeros((2, 2))
        start_opt = {k: float(init.get(k, 0.0)) for k in ("betx", "alfx", "bety", "alfy",
                                                          "mux", "muy")}
        # MAD-X's dx, dpx are per PT: per delta they are beta times larger
        d0 = beta_p * np.array([float(init.get(k, 0.0)) for k in ("dx", "dpx", "dy",
                                                                   "dpy")])
    # the periodic solution comes from the full one-turn map, the propagation from the
    # elements' transverse blocks (MAD-X: not exactly periodic with RF, PS Booster)
    opt, pcum = madx_edwards_teng(maps, cum, start_opt, r0)
    disp = (pcum @ np.concatenate([d0, [0.0, 1.0]]))[:, :4] / beta_p
    df = _base_frame(lattice)
    for col in ("betx", "alfx", "mux", "bety", "alfy", "muy"):
        df[col] = opt[col]
    for i, col in enumerate(("dx", "dpx", "dy", "dpy")):
        df[col] = disp[:, i]
    exit_orbit = co.entrance[1:]
    scale = [1.0, 1.0 / (1.0 + deltap), 1.0, 1.0 / (1.0 + deltap)]
    for i, col in enumerate(("x", "px", "y", "py")):
        df[col] = exit_orbit[:, i] * scale[i]
    # MAD-X's t, pt of the orbit (4-D: pt = 0 about the probe at deltap)
    df["t"], df["pt"] = orbit_t_pt(lattice, co.entrance, deltap,
                                   t0=float(co.start[4]) / lattice.beam.beta, ring=is_ring,
                                   fixed_momentum=probe is None or (
                                       not is_ring
                                       and _orbit_at_fixed_momentum(lattice)))
    for col in ("r11", "r12", "r21", "r22"):
        df[col] = opt[col]

    length = lattice.length
    q1, q2 = float(opt["mux"][-1]), float(opt["muy"][-1])
    attrs: dict[str, object] = {
        "type": "twiss", "method": "4d", "ring": is_ring, "sequence": lattice.name,
        "particle": lattice.beam.particle, "energy": lattice.beam.energy,
        "pc": lattice.beam.pc, "gamma": lattice.beam.gamma, "mass": lattice.beam.mass,
        "charge": lattice.beam.charge, "length": length, "deltap": deltap,
        "q1": q1, "q2": q2, "dq1": float("nan"), "dq2": float("nan"),
        "coupled": bool(np.any(cum[-1][0:2, 2:4]) or np.any(cum[-1][2:4, 0:2])),
        "betxmax": float(df["betx"].max()), "betymax": float(df["bety"].max()),
        "dxmax": float(df["dx"].abs().max()), "dymax": float(df["dy"].abs().max()),
        "xcomax": float(df["x"].abs().max()), "ycomax": float(df["y"].abs().max()),
        "parametrisation": "Edwards-Teng (MAD-X TWISS)",
    }
    if is_ring:
        # momentum compaction as MAD-X: alfa = 1/gamma^2 - (M56 + M5,1:4 D)/C, at the
        # dispersion of the last element (per delta: M56 here is dz/ddelta)
        m = cum[-1]
        alfa = madx_momentum_compaction(lattice, m, disp[-1] * beta_p, deltap,
                                        float(dz.sum()))
        attrs["alfa"] = alfa
        # MAD-X: -sqrt(-1/alfa) below zero, 0 for alfa = 0
        attrs["gammatr"] = (math.copysign(math.sqrt(1.0 / abs(alfa)), alfa)
                            if alfa != 0 else 0.0)
        if has_active_rf(lattice):
            try:
                _, tunes = eigenmodes(m)
                attrs["qs"] = synchrotron_tune(tunes[2])
            except UnstableLatticeError:
                attrs["qs"] = float("nan")
        if chrom:
            q1p, q2p = _off_momentum_tunes(lattice, orbits[1], deltap + CHROM_STEP)
            # about the 6-D orbit (delta != 0 there) the tunes at fixed momentum are the
            # reference of the difference, not the optics' tunes
            q1c, q2c = ((q1, q2) if co6 is None else
                        _off_momentum_tunes(lattice, orbits[0], deltap))
            dq = _tune_difference(q1p, q1c), _tune_difference(q2p, q2c)
            # MAD-X reports dQ/dPT: dPT = beta ddelta
            attrs["dq1"] = dq[0] / CHROM_STEP / beta_p
            attrs["dq2"] = dq[1] / CHROM_STEP / beta_p
    elif chrom:
        start = co.start.copy()
        start[5] = deltap + CHROM_STEP
        # MAD-X's px, py of the start are per the probe's momentum at deltap + step
        # (on momentum too: the CHROM probe is at 1e-6)
        start[[1, 3]] *= (1.0 + deltap + CHROM_STEP) / (1.0 + deltap)
        orb = _line_orbit(lattice, start)   # MAD-X's second TWISS, at its probe's momentum
        mp = element_maps(lattice, orbits=orb[:-1], probe_delta=deltap + CHROM_STEP)
        mp = _rescale_momenta(mp, deltap + CHROM_STEP)
        op, _ = madx_edwards_teng(mp, cumulative_maps(mp), start_opt, np.zeros((2, 2)))
        attrs["dq1"] = (float(op["mux"][-1]) - q1) / CHROM_STEP / beta_p
        attrs["dq2"] = (float(op["muy"][-1]) - q2) / CHROM_STEP / beta_p
    df.attrs.update(attrs)
    return df, cum, dz


def _closed_orbit_6d_checked(lattice: Lattice):
    """The 6-D closed orbit for the twiss; an unstable ring is reported as such."""
    try:
        return closed_orbit_6d(lattice)
    except (LostParticleError, UnstableLatticeError):
        ref = cumulative_maps(element_maps(lattice))[-1]
        edwards_teng_periodic(symplectify_cayley(ref), 0.0)
        raise


def _off_momentum_tunes(lattice: Lattice, co, delta: float) -> tuple[float, float]:
    maps = co.maps if co.maps is not None else element_maps(lattice,
                                                             orbits=co.entrance[:-1])
    maps = _rescale_momenta(maps, delta)
    return _tunes_from_maps(maps, delta)


def _tune_difference(qa: float, qb: float) -> float:
    """``qa - qb`` with integer jumps of the fractional tune folded back."""
    d = qa - qb
    return d - round(d)


def _rescale_momenta(maps: np.ndarray, deltap: float) -> np.ndarray:
    """Maps in the coordinates of MAD-X's probe at ``deltap``, which MAD-X's TWISS makes
    the reference (``adjust_probe``; its maps: strengths over ``1 + deltap``, pt = 0):
    transverse momenta and the momentum offset normalised to the probe's momentum,
    ``px / (1 + deltap)``, ``py / (1 + deltap)``, ``delta_s = (delta - deltap) / (1 +
    deltap)``, ``z`` unchanged (``T M T^-1``, ``T = diag(1, 1/P, 1, 1/P, 1, 1/P)``,
    ``P = 1 + deltap``: a multiple of a symplectic matrix, so the map stays
    symplectic). The ``delta`` column so becomes ``(1 + deltap)`` times the derivative
    in ``delta``: MAD-X's dispersion ``dX/dPT`` at ``deltap`` is the derivative in the
    probe's ``delta_s`` over its velocity ``beta_s`` (measured against MAD-X 5.09's RE
    of each element about an orbit at ``deltap``: ``S^-1 T M T^-1 S`` with ``S =
    diag(1, 1, 1, 1, beta_s, 1/beta_s)``, to 1e-10 outside bends).

    Parameters
    ----------
    maps : array (..., 6, 6)
        madcrab's maps at ``delta = deltap`` (momenta per ``p0``).
    deltap : float
        The probe's momentum offset.

    Returns
    -------
    array (..., 6, 6)
        The same array when ``deltap = 0``.
    """
    if deltap == 0.0:
        return maps
    q = 1.0 / (1.0 + deltap)
    s = np.array([1.0, q, 1.0, q, 1.0, q])
    return maps * s[:, None] / s[None, :]


def _twiss_6d(lattice: Lattice) -> pd.DataFrame:
    co = closed_orbit_6d(lattice)
    maps = element_maps(lattice, orbits=co.entrance[:-1])
    cum = cumulative_maps(maps)
    modes, tunes = eigenmodes(cum[-1])
    opt = normal_mode_optics(cum, modes)
    df = _base_frame(lattice)
    for col in COLUMNS_6D[4:13]:
        df[col] = opt[col]
    for col in ("beta12", "beta21", "beta13", "beta31", "beta23", "beta32"):
        df[col] = opt[col]
    for i, col in enumerate(("x", "px", "y", "py", "z", "delta")):
        df[col] = co.entrance[1:, i]
    q1 = float(opt["mu1"][-1])
    q2 = float(opt["mu2"][-1])
    df.attrs.update({
        "type": "twiss", "method": "6d", "ring": True, "sequence": lattice.name,
        "particle": lattice.beam.particle, "energy": lattice.beam.energy,
        "pc": lattice.beam.pc, "gamma": lattice.beam.gamma, "mass": lattice.beam.mass,
        "charge": lattice.beam.charge, "length": lattice.length,
        "q1": q1, "q2": q2, "qs": synchrotron_tune(tunes[2]),
        "q1_fractional": float(tunes[0]), "q2_fractional": float(tunes[1]),
        "parametrisation": "6-D normal modes (PTC_TWISS beta_jk, v^H J v = i)",
    })
    return df


# --------------------------------------------------------------------------- table extras
#: MAD-X's TWISS strength columns (integrated strengths of each element)
STRENGTH_COLUMNS = ("angle", "k0l", "k1l", "k2l", "k3l", "k1sl", "tilt")


#: the frame rotations, whose ``angle`` MAD-X's TWISS table shows
_ROTATIONS = frozenset({"srotation", "xrotation", "yrotation"})


def element_strengths(e, bv: float = 1.0) -> dict[str, float]:
    """One element's MAD-X TWISS strength columns ``angle k0l k1l k2l k3l k1sl tilt``.

    Thick magnets ``k_n l`` (SBEND/RBEND: ``k0l = k0 l``, 0 when ``k0`` is not set, as
    MAD-X); thin MULTIPOLEs ``knl[n]``, ``ksl[1]`` (``angle``: its ANGLE attribute, not
    ``knl[0]``); SROTATION, XROTATION, YROTATION their ``angle``; the rest 0 (``tilt``
    where the element has one).

    ``bv`` is the beam's ``BV``: MAD-X's table (``complete_twiss_table``) multiplies
    every column but ``tilt`` by the node's ``bv`` (measured with MAD-X 5.09 at
    ``BV = -1``: ``angle``, ``k0l`` ... ``k1sl`` of bends, quadrupoles, sextupoles,
    octupoles, multipoles and the rotations' ``angle`` change sign). An element whose
    own ``bv`` is not 1 keeps its values (madcrab's node rule, ``Element.seen_by``)."""
    if bv != 1.0 and getattr(e, "bv", 1.0) == 1.0:
        out = element_strengths(e)
        for c in STRENGTH_COLUMNS:
            if c != "tilt":
                out[c] = bv * out[c]
        return out
    out = dict.fromkeys(STRENGTH_COLUMNS, 0.0)
    kw = e.keyword
    length = e.length

    def f(name: str) -> float:
        try:
            return float(getattr(e, name, 0.0) or 0.0)
        except (TypeError, ValueError):
            return 0.0

    out["tilt"] = f("tilt")
    if out["tilt"] == 0.0 and "tilt" not in e.parameters:
        # a monitor's or an instrument's TILT (kept, not physics) is in MAD-X's column
        try:
            out["tilt"] = float(e.extra.get("tilt", 0.0) or 0.0)
        except (TypeError, ValueError):
            pass
    if kw in ("sbend", "rbend"):
        out["angle"] = f("angle")
        out["k0l"] = f("k0") * length
        out["k1l"] = f("k1") * length
        out["k2l"] = f("k2") * length
        out["k3l"] = f("k3") * length
        out["k1sl"] = f("k1s") * length
    elif kw == "quadrupole":
        out["k1l"], out["k1sl"] = f("k1") * length, f("k1s") * length
    elif kw == "sextupole":
        out["k2l"] = f("k2") * length
    elif kw == "octupole":
        out["k3l"] = f("k3") * length
    elif kw == "multipole":
        knl = [float(v) for v in (e.knl or [])] + [0.0] * 4
        ksl = [float(v) for v in (e.ksl or [])] + [0.0] * 4
        try:
            out["angle"] = float(e.extra.get("angle", 0.0) or 0.0)
        except (TypeError, ValueError):
            out["angle"] = 0.0
        out["k0l"], out["k1l"], out["k2l"], out["k3l"] = knl[:4]
        out["k1sl"] = ksl[1]
    elif kw in _ROTATIONS:
        out["angle"] = f("angle")
    return out


def add_strength_columns(table: pd.DataFrame, lattice: Lattice) -> pd.DataFrame:
    """Add MAD-X's strength columns (:data:`STRENGTH_COLUMNS`) to a twiss table."""
    def compute():
        # elements that act alike (Lattice.alike) have equal strengths: once each
        firsts, which = np.unique(lattice.alike(misaligned_apart=False),
                                  return_inverse=True)
        bv = float(getattr(lattice.beam, "bv", 1.0))
        rows = [element_strengths(lattice.elements[i], bv) for i in firsts.tolist()]
        return {c: np.array([r[c] for r in rows], dtype=float)[which]
                for c in STRENGTH_COLUMNS}
    for c, v in lattice.derived("twiss strength columns", compute).items():
        table[c] = v.copy()
    return table


def add_re_columns(table: pd.DataFrame, lattice: Lattice, deltap: float = 0.0) -> pd.DataFrame:
    """Add ``re11 ... re66`` as MAD-X's ``TWISS, RMATRIX``, in MAD-X's
    ``(x, px, y, py, t, pt)``, linearised about the table's ``x px y py pt`` orbit (``z
    = 0``: cavities at the reference phase; :func:`twiss` with ``rmatrix=True`` takes
    the orbit it found, ``z`` included): for a ring the one-turn map at each element's
    exit ``C_i M C_i^-1`` (``C_i`` the map from the start), for a line the map from the
    start ``C_i``."""
    is_ring = bool(table.attrs.get("ring", True))
    exits = table[["x", "px", "y", "py", "pt"]].to_numpy(dtype=float)
    entrance = np.zeros((len(table), 5))
    entrance[1:] = exits[:-1]
    if len(table):   # a ring's last exit; a line's first element is its start marker
        entrance[0] = exits[-1] if is_ring else exits[0]
    p = 1.0 + deltap   # the table's px, py are per p0 (1 + deltap), as MAD-X's
    orbit = np.zeros((len(lattice.elements), 6))
    orbit[:, :4] = entrance[:, :4] * np.array([1.0, p, 1.0, p])
    orbit[:, 5] = delta_of_pt(entrance[:, 4], deltap, lattice.beam)
    # MAD-X's maps at deltap: momenta per the probe's momentum (as the table's optics;
    # a line's orbit has its delta about the probe at deltap)
    maps = _rescale_momenta(element_maps(lattice, orbits=orbit,
                                         probe_delta=None if is_ring else deltap), deltap)
    return _set_re_columns(table, cumulative_maps(maps), _probe_beta(lattice, deltap),
                           is_ring, madx_dz_corrections(lattice, deltap, maps))


def _set_re_columns(table: pd.DataFrame, cum: np.ndarray, beta_s: float,
                    is_ring: bool, dz: np.ndarray | None = None) -> pd.DataFrame:
    """The ``re..`` columns of :func:`add_re_columns` from the cumulative maps ``cum``
    (in the probe's coordinates, :func:`_rescale_momenta`): MAD-X's ``(t, pt)`` about
    the probe at ``deltap`` (``beta_s`` its velocity), ``RE(5,6)`` with the elements'
    :func:`madx_dz_corrections` ``dz`` (a line: those up to the row; a ring's one-turn
    maps: all)."""
    from ..elements import to_madx_map

    if is_ring:
        cum = cum @ cum[-1] @ np.linalg.inv(cum)
    rm = to_madx_map(cum, beta_s)
    if dz is not None and np.any(dz):
        rm[:, 4, 5] += (np.full(len(dz), dz.sum()) if is_ring else np.cumsum(dz)) / beta_s**2
    for i in range(6):
        for j in range(6):
            table[f"re{i + 1}{j + 1}"] = rm[:, i, j]
    return table


#: the optics columns carried inside the elements (MAD-X's names)
_INSIDE_COLUMNS = ("betx", "alfx", "mux", "bety", "alfy", "muy", "dx", "dpx", "dy", "dpy",
                   "x", "px", "y", "py")


def _optics_through(table: pd.DataFrame, lattice: Lattice, rows: list[int],
                    pieces: list[list], centre: bool = False) -> dict[str, np.ndarray]:
    """The optics, orbit and ``t`` after ``pieces[k]`` (elements applied in order from
    the entrance of element ``rows[k]``, inside its own frame when it is misaligned),
    from the table row before it, as MAD-X's TWISS carries them through an element:

    - the orbit ``(x, px, y, py, t, pt)`` by the pieces' own orbit steps (MAD-X's
      ``tmtrak`` in each element routine), after the entrance frame change
      (``tmali1``) of a misaligned element; with ``centre``, turned into the tilted
      frame where MAD-X leaves it at the centre (:meth:`~madcrab.elements.base.Element.
      centre_orbit_tilt`);
    - the maps of the pieces about that orbit (the frame change first), multiplied into
      one map per row, in the probe's momenta at ``deltap``; its ``z`` column and
      ``delta`` row dropped (MAD-X resets its dispersion vector to ``(D, 0, 1)`` at the
      ends of an element, :func:`madx_dispersion_maps`), the dispersion carried by it;
    - the Edwards-Teng functions (with the coupling matrix ``r11 .. r22`` of the row
      before) by one step of MAD-X's ``twcptk`` (:func:`propagate_edwards_teng`).
    """
    beam = lattice.beam
    deltap = float(table.attrs.get("deltap", 0.0))
    is_ring = bool(table.attrs.get("ring", True))
    beta_p = _beta_at(lattice, deltap)
    p = 1.0 + deltap
    n = len(rows)
    rows_a = np.asarray(rows, dtype=int)
    before = np.where(rows_a > 0, rows_a - 1, len(table) - 1 if is_ring else 0)
    cols = [*_INSIDE_COLUMNS, "r11", "r12", "r21", "r22"]
    prev = {c: table[c].to_numpy(dtype=float)[before] if c in table else np.zeros(n)
            for c in cols}
    if is_ring:   # the start of a ring: its end with the phases at 0
        for c in ("mux", "muy"):
            prev[c] = np.where(rows_a > 0, prev[c], 0.0)
    pt = table["pt"].to_numpy(dtype=float)[before] if "pt" in table else np.zeros(n)
    # the pieces of each row, with the entrance frame change of a misaligned element
    shifts = node_frame_shifts(lattice)
    chains = [([shifts[i][0]] if i in shifts else []) + list(parts)
              for i, parts in zip(rows, pieces, strict=True)]
    # the orbit through the pieces, madcrab's coordinates (px per p0), from z = beta0 t
    # (the phase of a cavity's kick is MAD-X's: t is the orbit's, about a 6-D orbit,
    # where cavities kick it), level by level (the k-th piece of every row), equal
    # pieces stepped together
    t_prev = (table["t"].to_numpy(dtype=float)[before] if "t" in table else np.zeros(n))
    starts = np.stack([prev["x"], prev["px"] * p, prev["y"], prev["py"] * p,
                       beam.beta * t_prev, delta_of_pt(pt, deltap, beam) * np.ones(n)],
                      axis=1)
    from ..elements.base import physics_keys
    from ..elements.misalign import FrameShift

    coords = np.ascontiguousarray(starts.T)
    fixed = _orbit_at_fixed_momentum(lattice)
    frame_t = np.zeros(n)                 # the z the entrance frame changes add
    flat: list = []
    owner: list[np.ndarray] = []          # the row of each piece of flat
    entrance: list[np.ndarray] = []       # the orbit each piece enters with
    for level in range(max(len(ch) for ch in chains)):
        ks = np.array([k for k, ch in enumerate(chains) if len(ch) > level])
        here = [chains[k][level] for k in ks]
        entrance.append(coords[:, ks].T.copy())
        groups: dict[object, list[int]] = {}
        for k, piece, key in zip(ks.tolist(), here, physics_keys(here), strict=True):
            # a frame change's matrix is not among its parameters
            group = id(piece) if isinstance(piece, FrameShift) else (key, piece.bv)
            groups.setdefault(group, []).append(k)
        for members in groups.values():
            sub = coords[:, members]
            first = chains[members[0]][level]
            if isinstance(first, FrameShift):   # its t: its z change (no length)
                frame_t[members] += -sub[4]
            first.orbit_step(sub, beam, fixed_momentum=fixed)
            if isinstance(first, FrameShift):
                frame_t[members] += sub[4]
            coords[:, members] = sub
        flat += here
        owner.append(ks)
    inside = coords.T
    # one map per row, about the orbit each piece enters with
    opts = getattr(lattice, "options", {})
    maps = linear_maps(flat, beam, 0.0, np.concatenate(entrance), **opts)
    m = np.repeat(np.eye(6)[None], n, axis=0)
    j = 0
    for ks in owner:
        m[ks] = maps[j:j + len(ks)] @ m[ks]
        j += len(ks)
    m = madx_dispersion_maps(_rescale_momenta(m, deltap))
    init = {k: prev[k] for k in ("betx", "alfx", "mux", "bety", "alfy", "muy")}
    r0 = np.stack([prev["r11"], prev["r12"], prev["r21"], prev["r22"]], axis=1)
    out = propagate_edwards_teng(m, init, r0.reshape(n, 2, 2), independent=True)
    d0 = np.stack([prev["dx"], prev["dpx"], prev["dy"], prev["dpy"],
                   np.zeros(n), np.ones(n) / beta_p], axis=1) * beta_p
    disp = np.einsum("kij,kj->ki", m, d0)[:, :4] / beta_p
    for i, c in enumerate(("dx", "dpx", "dy", "dpy")):
        out[c] = disp[:, i]
    orbit = inside[:, :4] * np.array([1.0, 1.0 / p, 1.0, 1.0 / p])
    if centre:
        tilt = np.array([lattice.elements[i].seen_by(beam).centre_orbit_tilt()
                         for i in rows])
        c, s = np.cos(tilt), np.sin(tilt)
        for a in (0, 1):
            u, v = orbit[:, a].copy(), orbit[:, a + 2].copy()
            orbit[:, a], orbit[:, a + 2] = c * u + s * v, c * v - s * u
    for i, c in enumerate(("x", "px", "y", "py")):
        out[c] = orbit[:, i]
    out["pt"] = pt_of_delta(inside[:, 5], deltap, beam)   # after a cavity's kick
    if "t" in table:
        # t: the row before's, plus the pieces' steps (a ring's first element: its
        # exit's less the whole element's)
        dtbyds = madx_dtbyds(lattice, deltap, is_ring)
        body = np.array([not isinstance(e, FrameShift) for e in flat])
        steps = orbit_t_steps(Lattice([e for e, b in zip(flat, body, strict=True) if b],
                                      beam), np.concatenate(entrance)[body], deltap, dtbyds)
        t_prev = t_prev + frame_t / beta_p
        if rows_a[0] == 0:
            t_prev[0] = table["t"].to_numpy(dtype=float)[0] - orbit_t_steps(
                Lattice(lattice.elements[:1], beam), starts[:1], deltap, dtbyds)[0]
        np.add.at(t_prev, np.concatenate(owner)[body], steps)
        out["t"] = t_prev
    return out


def optics_inside(table: pd.DataFrame, lattice: Lattice,
                  fractions: np.ndarray | list[float] | None = None,
                  step: float | None = None, max_points: int = 8,
                  s_range: tuple[float, float] | None = None) -> pd.DataFrame:
    """4-D optics at points inside the thick elements, from a :func:`twiss` table.

    The optics and orbit at the element entrance (the previous row) are carried by the
    element cut at each point (:meth:`~madcrab.elements.base.Element.entrance_pieces`:
    the same element made shorter, a bend without its exit edge, the thin kicks of
    kickers, octupoles and cavities where they act), its maps taken about the orbit
    it enters with, as MAD-X's TWISS carries them through an element: the
    Edwards-Teng functions with the coupling matrix ``r11 .. r22`` (as the table's), the
    dispersion, the orbit by the part's own orbit step.

    Parameters
    ----------
    table : DataFrame
        A 4-D twiss table of ``lattice``.
    lattice : Lattice
    fractions : sequence of float, optional
        Points as fractions of each element's length (``[0.5]``: the middles; MAD-X's
        ``TWISS, CENTRE`` is :func:`centre_table`).
    step : float, optional
        Instead of ``fractions``: points every ``step`` metres inside each element, at
        most ``max_points`` per element.
    max_points : int
    s_range : (float, float), optional
        Only the elements that overlap this range of ``s`` [m].

    Returns
    -------
    DataFrame
        ``name keyword s l betx alfx mux bety alfy muy dx dpx dy dpy x px y py`` at each
        point inside (rows in ``s`` order, element ends excluded unless a fraction is 1),
        ``index`` the element's row in ``table``, ``fraction``.
    """
    columns = ["name", "keyword", "s", "l", *_INSIDE_COLUMNS, "index", "fraction"]
    s_vals = table["s"].to_numpy()
    points: list[tuple[int, float]] = []
    parts: list[list] = []
    for i, e in enumerate(lattice.elements):
        if s_range is not None and not (s_vals[i] >= s_range[0]
                                        and s_vals[i] - e.length <= s_range[1]):
            continue
        fr = fractions
        if step is not None:
            n = min(int(e.length // step), max_points)
            fr = (np.arange(1, n + 1) / (n + 1)) if n else []
        for f in (fr if fr is not None else []):
            here = e.seen_by(lattice.beam).entrance_pieces(float(f))
            if here is not None:
                points.append((i, float(f)))
                parts.append(here)
    if not parts:
        return pd.DataFrame([], columns=columns)
    got = _optics_through(table, lattice, [i for i, _ in points], parts)
    elems = lattice.elements
    out = pd.DataFrame({
        "name": [elems[i].name for i, _ in points],
        "keyword": [getattr(elems[i], "madx_keyword", elems[i].keyword) for i, _ in points],
        "s": [s_vals[i] - elems[i].length * (1.0 - f) for i, f in points],
        "l": [elems[i].length for i, _ in points],
        **{c: got[c] for c in _INSIDE_COLUMNS},
        "index": [i for i, _ in points], "fraction": [f for _, f in points]})
    return out[columns]


def centre_table(table: pd.DataFrame, lattice: Lattice) -> pd.DataFrame:
    """MAD-X's ``TWISS, CENTRE``: each row at its element's centre instead of its exit.

    MAD-X (twiss.f90, ``twcpgo``) calls each element routine once more with
    ``fcentre`` and half the length (``tmmap(..., .true., el/2)``), from the optics and
    orbit at the entrance (after a misaligned element's entrance frame change), and
    prints what that gives; the rule of each family is its
    :meth:`~madcrab.elements.base.Element.centre_pieces` (a kicker: half its kick, then
    half its length of drift; an octupole: half its kick, half its drift; a bend: half
    its body after the entrance edge and fringe; an RF cavity: half its drift, then its
    kick; a crab cavity: a quarter of drift, its kick, a quarter; quadrupoles,
    sextupoles, separators, solenoids, drifts: the element at half length) and
    :meth:`~madcrab.elements.base.Element.centre_orbit_tilt` (the orbit of a tilted
    quadrupole, sextupole or separator in its own frame). Rows of the elements MAD-X
    does not cut (thin elements, MATRIX, WIRE) keep their exit values (misaligned:
    the values after the entrance frame change and the whole element, before the exit
    one); ``s`` is the centre's for every row. The optics, orbit ``x px y py t pt``
    (``pt`` after a cavity's kick) and ``r11 .. r22`` as :func:`_optics_through`
    carries them (the Edwards-Teng functions of a coupled ring included).
    """
    rows, pieces = [], []
    shifts = node_frame_shifts(lattice)
    for i, e in enumerate(lattice.elements):
        view = e.seen_by(lattice.beam)
        parts = view.centre_pieces()
        if parts is None and i in shifts:
            # not cut, but misaligned: MAD-X's centre row is after the entrance frame
            # change and the whole element, before the exit frame change
            parts = [view._part()]
        if parts is not None:
            rows.append(i)
            pieces.append(parts)
    out = table.copy()
    out.attrs = dict(table.attrs)
    if rows:
        got = _optics_through(table, lattice, rows, pieces, centre=True)
        for c, v in got.items():
            col = out[c].to_numpy(dtype=float).copy()
            col[rows] = v
            out[c] = col
    thick = out["l"].to_numpy() > 0
    s_mid = table["s"].to_numpy() - 0.5 * table["l"].to_numpy()
    out.loc[thick, "s"] = s_mid[thick]
    out.attrs["centre"] = True
    return out
