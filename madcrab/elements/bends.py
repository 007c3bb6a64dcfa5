"""Dipoles: SBEND, RBEND (as MAD-X converts it) and the thin DIPEDGE.

The body is MAD-X's tmsect (sector bend with gradient), the edges MAD-X's tmfrng:
``Delta px = h tan(e) x``, ``Delta py = -h tan(psi) y`` with the fringe-field
correction ``psi = e - 2 h hgap fint sec(e) (1 + sin^2 e)``.
"""

from __future__ import annotations

import math
import warnings
from typing import ClassVar

import numpy as np

from ..beam import Beam
from ..errors import MadcrabWarning
from ..symplectic import delta_paired_z_row, symplectify_cayley, symplectify_first_order
from ._core import (
    MapElement,
    batch_memo,
    eye_maps,
    rotate_coords,
    rotation_maps,
    thick_body_kernel,
    thick_linear_maps,
    thick_linear_track,
)
from ._core import tilted as _tilted
from ._steps import EDGE, ops_kernel, rotation_op
from .base import register

_BEND_PARAMS: dict[str, object] = {
    "angle": 0.0, "tilt": 0.0, "k0": 0.0, "k0s": 0.0, "k1": 0.0, "k1s": 0.0, "k2": 0.0,
    "k2s": 0.0, "k3": 0.0, "k3s": 0.0, "e1": 0.0, "e2": 0.0, "h1": 0.0, "h2": 0.0,
    "fint": 0.0, "fintx": -1.0, "hgap": 0.0, "ktap": 0.0,
}


def edge_angle_psi(h_k, e, hgap, fint):
    """MAD-X's vertical edge angle with the fringe-field correction (tmfrng, SLAC-75):
    ``psi = e - 2 h hgap fint sec(e) (1 + sin(e)^2)``."""
    corr = 2.0 * h_k * hgap * fint
    return e - corr / np.cos(e) * (1.0 + np.sin(e) ** 2)


def edge_maps(h_k, e, hgap, fint) -> np.ndarray:
    """Thin edge maps ``(n, 6, 6)``: ``R21 = h tan(e)``, ``R43 = -h tan(psi)``."""
    h_k = np.asarray(h_k, dtype=float)
    m = eye_maps(h_k.size)
    m[:, 1, 0] = h_k * np.tan(e)
    m[:, 3, 2] = -h_k * np.tan(edge_angle_psi(h_k, e, hgap, fint))
    return m


def edge_ops(h_k: float, e: float, hgap: float, fint: float) -> list:
    """The thin edge kick as operations (:func:`madcrab.elements._steps.edge_step`):
    ``px += h tan(e) x``, ``py -= h tan(psi) y`` (linear, independent of ``delta``
    since ``px`` is normalised to ``p0``); none when ``h_k = 0``."""
    if h_k == 0.0:
        return []
    psi = float(edge_angle_psi(h_k, e, hgap, fint))
    return [(EDGE, (h_k * math.tan(e), h_k * math.tan(psi)))]


def edge_track(coords: np.ndarray, h_k: float, e: float, hgap: float, fint: float) -> None:
    """Thin edge kick of particles ``(6, n)`` in place (:func:`edge_ops`)."""
    ops = edge_ops(h_k, e, hgap, fint)
    if ops:
        ops_kernel(*ops)(coords)


#: MAD-X's second-order bend maps by (beam, class, parameters, killed fringes): a memo
#: of :meth:`SBend._second_order` (pure function of its key)
_TE_SHARED: dict = {}


def _bv_signs(elems) -> np.ndarray:
    """Sign of the edges' curvature and angle in their second-order terms (tmfrng) for
    bends seen by a beam with ``BV = -1`` (:meth:`~madcrab.elements.Element.seen_by`).

    MAD-X 5.09's edges with ``BV = -1``, measured against it (linear optics, orbit
    feed-down, chromaticity; the view has angle, ``k0``, ``k1``, ``k2``, ``e1``, ``e2``
    of the opposite sign): without ``K0`` the edges are those of the bend as written
    (curvature ``angle/l`` and ``e1``, ``e2`` unchanged; an RBEND's ``e + angle/2``
    becomes ``e - angle/2``), with the beam's ``k1``; with ``K0`` given the edges see the
    field ``-k0`` at the unchanged angles ``e1``, ``e2`` (an RBEND's half angle is
    ``-angle/2``). Returns ``-1`` where the edge terms take the view's curvature and
    angle with the opposite sign, else ``1``."""
    return np.array([float(e.bv) if float(e.k0) == 0.0 else 1.0 for e in elems])


@register
class SBend(MapElement):
    """MAD-X SBEND: ``angle`` [rad] over the arc length ``l``, ``k0`` (field, default
    ``angle/l``), ``k1``, ``e1``, ``e2``, ``h1``, ``h2``, ``fint``, ``fintx`` (negative,
    the default, means "same as fint", as MAD-X), ``hgap`` [m], ``tilt``.

    About a non-zero transverse orbit the map gets MAD-X's second-order feed-down
    ``2 TE . X`` (tmsect with ``k2``, tmfrng with ``h1``, ``h2``), so that the optics
    about a crossing-angle orbit are MAD-X's; tracking adds the same transverse
    second-order terms to the exact linear body (as MAD-X's TWISS orbit, tmtrak), so
    that the map is the Jacobian of ``track`` and closed orbits are MAD-X's.

    MAD-X's TWISS ignores ``k1s`` on a bend (tmbend does not pass it to tmsect);
    madcrab does the same and warns. ``h1``, ``h2`` are second order only.
    Off momentum: exact linearisation of the expanded Hamiltonian (see
    :func:`~madcrab.elements._core.thick_linear_maps`), edges independent of ``delta``.
    """

    keyword = "sbend"
    parameters: ClassVar[dict[str, object]] = dict(_BEND_PARAMS)
    map_params: ClassVar[tuple[str, ...]] = (
        "angle", "tilt", "k0", "k1", "k1s", "k2", "e1", "e2", "h1", "h2", "fint", "fintx",
        "hgap", "ktap")
    #: MAD-X's tmbend: angle, field, gradients change sign with BV (the edges: _bv_signs)
    bv_attributes: ClassVar[tuple[str, ...]] = ("angle", "k0", "k1", "k1s", "k2", "e1",
                                                "e2")
    orbit_dependent = True
    madx_dz_ddelta_feed_down = True
    #: ``madx_chromatic`` (see :data:`~madcrab.elements._core.MAP_OPTIONS`): off momentum,
    #: MAD-X's TWISS model of the transverse map, or madcrab's exact linearisation
    map_options: ClassVar[tuple[str, ...]] = ("madx_chromatic",)
    _warned_k1s = False

    def _edge_angles(self) -> tuple[float, float]:
        """``(e1, e2)`` of the edge maps (with ``BV = -1``, see :func:`_bv_signs`)."""
        sg = self.bv if float(self.k0) != 0.0 else 1.0
        return sg * float(self.e1), sg * float(self.e2)

    def _kill(self) -> tuple[bool, bool]:
        return (bool(self.extra.get("kill_ent_fringe", False)),
                bool(self.extra.get("kill_exi_fringe", False)))

    def _geometry(self):
        """``(l, h, k0, k1, fintx, hk)`` as MAD-X's tmbend uses them: ``k0`` the body's
        dipole field, ``hk`` the field the edges see (``k0`` as given, else ``h``).

        KTAP (tapering) of a bend is, in MAD-X, a dipole field error
        ``ktap * angle`` (integrated; measured in MAD-X 5.09: identical to EFCOMP's
        ``dkn(0)``, whether or not ``k0`` is given): the body's field becomes
        ``hk + ktap angle / l``, the edges and ``k1``, ``k2`` are unchanged."""
        length = self.length
        a = float(self.angle)
        h = a / length if length else 0.0
        hk = float(self.k0) if float(self.k0) != 0.0 else h
        k0 = hk + float(self.ktap) * h
        k1 = float(self.k1)
        fintx = float(self.fintx)
        if fintx < 0:
            fintx = float(self.fint)
        if self.k1s and not self._warned_k1s:
            warnings.warn(f"{self.name}: K1S on a bend is ignored (as by MAD-X's TWISS)",
                          MadcrabWarning, stacklevel=3)
            self._warned_k1s = True
        return length, h, k0, k1, fintx, hk

    def entrance_part(self, fraction: float) -> SBend | None:
        """The bend from its entrance to ``fraction`` of its length: MAD-X's tmbend
        with the slice length ``dl`` (and with ``fcentre``, TWISS, CENTRE): the body of
        that length at the same curvature (``angle`` scaled, ``k0 k1 k2`` kept), the
        entrance edge and fringe (``e1 h1 fint hgap``), the exit edge and fringe
        dropped. An RBEND's part is the sector bend MAD-X makes of it (``e1 +
        angle/2`` of the whole bend, over the arc length)."""
        if not self.length:
            return None
        sector = SBend(self.name, **{k: getattr(self, k) for k in SBend.parameters})
        sector.extra = self.extra
        sector.bv = self.bv   # the part of a beam-direction view is one itself
        # the entrance edge the whole bend's maps see (_edge_angles of the part: the same)
        e1 = self._edge_angles()[0] * (self.bv if float(self.k0) != 0.0 else 1.0)
        part = sector._part(l=self.length * fraction, angle=float(self.angle) * fraction,
                            e1=e1, e2=0.0, h2=0.0)
        part.extra["kill_exi_fringe"] = True
        return part

    def _has_field_error(self) -> bool:
        """Body field ``k0`` different from the curvature ``h`` (``K0`` or ``KTAP``)."""
        length, h, k0 = self._geometry()[:3]
        return length != 0.0 and k0 != h

    @classmethod
    def _parameters(cls, elems) -> tuple:
        """``(geometry (n, 6), edge angles (n, 2), attributes, killed fringes (n, 2), BV
        signs)`` of a batch (remembered within
        :func:`~madcrab.elements._core.fixed_parameters`)."""
        def compute():
            n = len(elems)
            return (np.array([e._geometry() for e in elems]).reshape(n, 6),
                    np.array([e._edge_angles() for e in elems]).reshape(n, 2),
                    cls._gather(elems, ("tilt", "k2", "hgap", "fint", "h2")),
                    np.array([e._kill() for e in elems]).reshape(n, 2), _bv_signs(elems))
        return batch_memo((cls, "parameters"), elems, compute)

    @classmethod
    def _maps(cls, elems, beam, delta, orbits, madx_chromatic: bool = True):
        n = len(elems)
        geo, e12, p, kill, bv = cls._parameters(elems)
        length, h, k0, k1, fintx, hk = geo.T
        tilt = p["tilt"]
        ent = edge_maps(np.where(kill[:, 0], 0.0, hk), e12[:, 0], p["hgap"], p["fint"])
        exi = edge_maps(np.where(kill[:, 1], 0.0, hk), e12[:, 1], p["hgap"], fintx)
        # off momentum, or on momentum with a dipole field error (k0 != h, KTAP): MAD-X's
        # map, whose "effect of dipole error" dh is of first order only (on momentum the
        # body without the error, then tmsect's delta column and dz/ddelta with the
        # error's first-order terms)
        on = np.asarray(delta, dtype=float) == 0.0
        error_only = on & (k0 != h) if madx_chromatic else np.zeros(n, dtype=bool)
        body = thick_linear_maps(length, h, np.where(error_only, h, k0), k1, beam, delta)
        m = exi @ body @ ent
        off = ~on | (k0 != h)
        if madx_chromatic and np.any(off):
            m[off] = cls._madx_off_momentum(m[off], length[off], h[off], k0[off], hk[off],
                                            k1[off],
                                            p["k2"][off], e12[off], p["hgap"][off],
                                            p["fint"][off], fintx[off], kill[off], beam,
                                            np.asarray(delta, dtype=float)[off], p["h2"][off],
                                            bv[off])
        m = _tilted(m, tilt)
        fix = off if madx_chromatic else np.zeros(n, dtype=bool)
        if orbits is not None:
            moving = np.any(orbits[:, :4] != 0.0, axis=1) & (length != 0.0)
            if np.any(moving):
                m[moving] += cls._orbit_feed_down(
                    [e for e, mv in zip(elems, moving, strict=True) if mv], beam,
                    orbits[moving])
                fix = fix | moving
        fix = fix & ~error_only
        if np.any(fix):
            # MAD-X's truncated maps are symplectic to first order only
            m[fix] = symplectify_first_order(m[fix])
        if np.any(error_only):
            # measured: MAD-X's RE of a bend with a dipole error is its truncated map
            # made symplectic by tmsymp (the transverse 4x4 agrees to 1e-16)
            m[error_only] = symplectify_cayley(m[error_only])
        zero_len = length == 0.0
        if np.any(zero_len):
            m[zero_len] = np.eye(6)
        return m

    @staticmethod
    def _madx_off_momentum(m, length, h, k0, hk, k1, k2, e12, hgap, fint, fintx, kill, beam,
                           delta, h2, bv=1.0) -> np.ndarray:
        """Off momentum, MAD-X's TWISS model of the bend (option ``madx_chromatic``): its
        transverse 4x4, delta column and ``dz/ddelta`` (:meth:`_madx_transverse`),
        carried from MAD-X's probe at ``deltap = delta`` (``x' = px/(1+delta)``, the
        probe's ``delta_s = (delta - deltap)/(1 + deltap)``) to madcrab's ``px``,
        ``delta``; the z row follows from symplecticity in ``(z, delta)``. On momentum
        (a bend with a dipole error, ``m`` that of the bend without it) the delta column
        and ``dz/ddelta`` get the error's first-order terms.

        Off momentum MAD-X's ``RE(1:2, 6)`` is tmsect's ``(h D + dh (2 h t166 - t1), h
        S + dh (2 h t266 - t2)) / beta_s`` at ``k1/(1+delta)`` (``dh = (k0 - h - h
        delta) / (1 + delta)``, first order), through the exit fringe about the body's
        orbit, and its ``RE(5, 6)`` ``l / (beta_s gamma_s)^2 - (h^2 F + dh h ((2 t566 +
        t5) + F / gamma_s^2)) / beta_s^2``: in madcrab's ``z`` (the velocity slip about
        ``beta0``, :func:`~madcrab.elements._core.drift_factor`) ``dz/ddelta = l
        slip(delta) - (h^2 F + dh h (2 t566 + t5 + F / gamma_s^2)) / (1 + delta)``.
        (Measured against MAD-X 5.09's RE of single bends at ``deltap = 2e-3, -5e-3``:
        ``RE(1:2, 6)`` to 1e-15 relative, where the exact linearisation differed by up
        to 7.5e-4 for a bend of 0.5 rad with edges.)"""
        from ._core import drift_factor

        on = delta == 0.0
        p = 1.0 + delta
        bg = beam.beta * beam.gamma * p
        gamma_s = np.sqrt(1.0 + bg * bg)            # the probe's (beam.gamma on momentum)
        got = SBend._madx_transverse(length, h, k0, hk, k1, k2, e12, hgap, fint, fintx,
                                     kill, delta, h2, bv,
                                     gamma=np.where(on, beam.gamma, gamma_s))
        out = m.copy()
        if np.any(on):
            out[on, :4, 5] = got[2][on]
            out[on, 4, 5] += got[3][on]
        n = len(length)
        t = np.stack([np.ones(n), 1 / p, np.ones(n), 1 / p], axis=1)
        off = ~on
        if np.any(off):
            # the probe's delta column (per delta_s, in x') to madcrab's (per delta, px)
            out[off, :4, 5] = got[2][off] / t[off] / p[off, None]
            body = got[3][off] - (h[off] ** 2) * got[4][off]
            out[off, 4, 5] = (length[off] * drift_factor(beam, delta[off])
                              + body / p[off])
        a = got[1] * t[:, None, :] / t[:, :, None]          # T^-1 A T
        out[:, :4, :4] = a
        out[:, 4, :4] = delta_paired_z_row(a, out[:, :4, 5])
        return out

    @staticmethod
    def _madx_transverse(length, h, k0, hk, k1, k2, e12, hgap, fint, fintx, kill, delta, h2,
                         bv=1.0, gamma: float | np.ndarray | None = None) -> tuple:
        """MAD-X's TWISS bend at ``deltap = delta`` (tmbend), transverse part, untilted,
        in MAD-X's ``x' = px/(1+delta)``: the zero-order orbit ``E`` ``(n, 4)`` and the
        4x4 ``A`` of entrance edge, body (tmsect at ``k1/(1+delta)`` with the
        first-order "effect of dipole error" ``dh = (k0 - h - h delta)/(1+delta)``),
        exit edge (edges ``Delta x' = h tan(e) x`` independent of ``delta``). MAD-X
        (tmcat1) feeds the body's off-momentum exit orbit ``-dh (D, S)`` into the exit
        fringe's second-order terms (even for ``e2 = 0``: its curvature term).

        Given ``gamma`` (the probe's, per bend) also: the transverse rows of MAD-X's
        delta column times ``beta`` ``(n, 4)`` (tmsect's ``h D``, ``h S`` and its
        "effect of dipole error" ``dh (2 h t166 - t1)``, ``dh (2 h t266 - t2)``, through
        the exit fringe), the dipole error's change of ``dz/ddelta`` ``(n,)``
        (``-dh h (2 t566 + t5 + F / gamma^2)``) and tmsect's ``F`` ``(n,)``; on momentum
        in madcrab's ``delta``, ``z``, off momentum per the probe's ``delta_s``."""
        from ._bend2 import fringe_te, madx_body_kick, madx_offmomentum_transverse, sector_te
        body = madx_offmomentum_transverse(length, h, k0, k1, k2, delta)
        hk_ent = np.where(kill[:, 0], 0.0, hk)
        hk_exi = np.where(kill[:, 1], 0.0, hk)
        fe = edge_maps(hk_ent, e12[:, 0], hgap, fint)[:, :4, :4]
        fx = edge_maps(hk_exi, e12[:, 1], hgap, fintx)[:, :4, :4]
        p = 1.0 + delta
        dh = (k0 - h - h * delta) / p
        tc = sector_te(length, h, k1 / p, k2 / p, 1.0, 1.0, return_coeffs=True)
        ea = madx_body_kick(length, h, k0, k1, k2, delta)
        t_exi = fringe_te(bv * hk_exi, k1 / p, bv * e12[:, 1], h2, -1.0)[:, :4, :4, :4]
        es = np.einsum("nisk,ns->nik", t_exi, ea)
        a = (fx + 2.0 * es) @ body @ fe
        e = np.einsum("nij,nj->ni", fx + es, ea)
        if gamma is None:
            return e, a
        col = np.zeros((len(length), 4))
        col[:, 0] = h * tc["dx"] + dh * (2.0 * h * tc["t166"] - tc["t1"])
        col[:, 1] = h * tc["sx"] + dh * (2.0 * h * tc["t266"] - tc["t2"])
        dz = -dh * h * (2.0 * tc["t566"] + tc["t5"] + tc["fx"] / gamma**2)
        return e, a, np.einsum("nij,nj->ni", fx + 2.0 * es, col), dz, tc["fx"]

    @classmethod
    def _orbit_feed_down(cls, elems, beam, orbits) -> np.ndarray:
        """``2 TE . X`` of the transverse orbit ``X``: MAD-X's second-order bend map
        (fringe, tmsect body with ``k2``, fringe; tilted), as its TWISS adds it (tmtrak),
        at the orbit's momentum ``delta = orbits[:, 5]`` (MAD-X's TE at ``deltap``);
        in madcrab's coordinates."""
        t = cls._shared_second_order(elems, beam, orbits[:, 5])
        return 2.0 * (t[..., :4] @ orbits[:, None, :4, None])[..., 0]

    def _te_key(self, beam: Beam, delta: float = 0.0) -> tuple:
        return (beam.mass, beam.energy, beam.charge, float(delta), self._param_key())

    def _transverse_te(self, beam: Beam, delta: float = 0.0) -> np.ndarray:
        """MAD-X's second-order terms ``T[i, j, k]``, ``i, j, k < 4``, at momentum
        offset ``delta`` (cached)."""
        key = self._te_key(beam, delta)
        cache = getattr(self, "_te_cache", None)
        if cache is not None and cache[0] == key:
            return cache[1]
        t = type(self)._shared_second_order([self], beam, np.array([float(delta)]))
        t = t[0][:4, :4, :4].copy()
        self._te_cache = (key, t)
        return t

    def path_second_order(self, beam: Beam) -> np.ndarray:
        """MAD-X's second-order terms of the path length, ``T[4, j, k]`` (``j, k < 4``,
        madcrab's coordinates: ``z`` and ``(x, px, y, py)``, on momentum): the ``z`` the
        TWISS orbit gets beyond the linear body of :meth:`track` (for instance the
        curvature times the second-order ``x`` that the edges' and the body's own
        second-order terms make inside the magnet). Used for MAD-X's ``t`` column.
        With ``BEAM, BV = -1`` the bend as that beam sees it (:meth:`seen_by`)."""
        e = self.seen_by(beam)
        return type(e)._shared_second_order([e], beam)[0][4, :4, :4]

    @classmethod
    def _shared_second_order(cls, elems, beam, delta=None) -> np.ndarray:
        """:meth:`_second_order` of ``elems`` (at momentum offsets ``delta``, default
        0), computed once per distinct bend (class, parameters, killed fringes, beam,
        ``delta``) and shared: a ring has a few bend types but hundreds of bends, and
        the first orbit search needs them all."""
        n = len(elems)
        delta = np.zeros(n) if delta is None else np.broadcast_to(
            np.asarray(delta, dtype=float), (n,))
        bkey = (beam.mass, beam.energy, beam.charge)
        keys = [(bkey, type(e), e._param_key(), e._kill(), float(e.bv), float(d))
                for e, d in zip(elems, delta, strict=True)]
        missing: dict = {}
        for e, k in zip(elems, keys, strict=True):
            if k not in _TE_SHARED and k not in missing:
                missing[k] = e
        if missing:
            if len(_TE_SHARED) + len(missing) > 100_000:
                _TE_SHARED.clear()
            new = cls._second_order(list(missing.values()), beam,
                                    np.array([k[-1] for k in missing]))
            for k, t in zip(missing, new, strict=True):
                _TE_SHARED[k] = t
        return np.stack([_TE_SHARED[k] for k in keys])

    @classmethod
    def _second_order(cls, elems, beam, delta=None) -> np.ndarray:
        """MAD-X's second-order bend map ``TE`` ``(n, 6, 6, 6)`` in madcrab's
        coordinates, at momentum offsets ``delta`` (default 0) as MAD-X's TWISS at
        ``deltap`` takes it (tmbend): gradients ``k1/(1+delta)``, ``k2/(1+delta)`` in
        the body (tmsect) and the fringes (tmfrng), edges and curvature unchanged, in
        MAD-X's ``x' = px/(1+delta)`` and its probe's ``delta_s = (delta - deltap) / (1 +
        deltap)``; carried to ``px`` and ``delta``."""
        from ._bend2 import (
            compose2,
            fringe_te,
            madx_body_kick,
            madx_offmomentum_body,
            rotate_te,
            sector_te,
        )
        n = len(elems)
        delta = np.zeros(n) if delta is None else np.asarray(delta, dtype=float)
        p = 1.0 + delta
        geo = np.array([e._geometry() for e in elems]).reshape(n, 6)
        length, h, k0, k1, fintx, hk = geo.T
        e12 = np.array([e._edge_angles() for e in elems]).reshape(n, 2)
        g = cls._gather(elems, ("tilt", "k2", "hgap", "fint", "h1", "h2"))
        kill = np.array([e._kill() for e in elems]).reshape(n, 2)
        # MAD-X's probe at deltap = delta (its beta_s, gamma_s; the beam's on momentum):
        # momenta per its momentum, MAD-X's (t, pt) about it, S^-1 M S with S = diag(1,
        # p, 1, p, beta_s, p / beta_s) (the probe's delta_s = (delta - deltap) / p)
        bg = beam.beta * beam.gamma * p
        on = delta == 0.0
        beta_s = np.where(on, beam.beta, bg / np.sqrt(1.0 + bg * bg))
        gamma_s = np.where(on, beam.gamma, np.sqrt(1.0 + bg * bg))
        sc = np.ones((n, 6))
        sc[:, 1] = sc[:, 3] = p
        sc[:, 4] = beta_s
        sc[:, 5] = p / beta_s
        body = thick_linear_maps(length, h, k0, k1, beam, delta)
        body = body / sc[:, :, None] * sc[:, None, :]
        # where tmsect's dh = (k0 - h - h delta) / (1 + delta) is not 0 (off momentum, a
        # dipole field error) MAD-X composes with its own first-order body (dh terms)
        dh = ~on | (k0 != h)
        if np.any(dh):
            body[dh] = madx_offmomentum_body(length[dh], h[dh], k0[dh], k1[dh],
                                             g["k2"][dh], delta[dh], beta_s[dh],
                                             gamma_s[dh])
        ent = edge_maps(np.where(kill[:, 0], 0.0, hk), e12[:, 0], g["hgap"], g["fint"])
        exi = edge_maps(np.where(kill[:, 1], 0.0, hk), e12[:, 1], g["hgap"], fintx)
        bv = _bv_signs(elems)
        sk1 = k1 / p
        t_ent = fringe_te(bv * np.where(kill[:, 0], 0.0, hk), sk1, bv * e12[:, 0], g["h1"],
                          1.0)
        t_exi = fringe_te(bv * np.where(kill[:, 1], 0.0, hk), sk1, bv * e12[:, 1], g["h2"],
                          -1.0)
        t_body = sector_te(length, h, sk1, g["k2"] / p, beta_s, gamma_s)
        r, t = compose2(ent, t_ent, body, t_body)
        if np.any(dh):
            # and its tmcat1 feeds the body's orbit EA into the exit fringe: T = (R_exi
            # + 2 T_exi . EA) T_a + T_exi (R_a, R_a)
            ea = np.zeros((n, 6))
            ea[dh, :4] = madx_body_kick(length[dh], h[dh], k0[dh], k1[dh], g["k2"][dh],
                                        delta[dh])
            exi = exi + 2.0 * np.einsum("nisk,ns->nik", t_exi, ea)
        r, t = compose2(r, t, exi, t_exi)
        tilted = g["tilt"] != 0.0        # most bends: skip the rotation
        if np.any(tilted):
            tt = g["tilt"][tilted]
            t[tilted] = rotate_te(t[tilted], rotation_maps(tt), rotation_maps(-tt))
        return (t * sc[:, :, None, None] / sc[:, None, :, None]
                / sc[:, None, None, :])

    def track(self, coords: np.ndarray, beam: Beam) -> None:
        """Edges (thin, linear) and the exact linear body at each particle's ``delta``,
        in the tilted frame."""
        length, h, k0, k1, fintx, hk = self._geometry()
        if length == 0.0:
            return
        e1, e2 = self._edge_angles()
        kill_ent, kill_exi = self._kill()
        tilt = float(self.tilt)
        x0 = coords[:4].copy()
        rotate_coords(coords, tilt)
        if not kill_ent:
            edge_track(coords, hk, e1, float(self.hgap), float(self.fint))
        thick_linear_track(coords, length, h, k0, k1, beam)
        if not kill_exi:
            edge_track(coords, hk, e2, float(self.hgap), fintx)
        rotate_coords(coords, -tilt)
        if np.abs(x0).max() > 1e-7:
            # MAD-X's TWISS orbit (tmtrak) has the transverse second-order terms; the
            # body above is linear in x, y (exact in delta). Without them the LHC's
            # orbit through D1/D2 (x = 6 mm) is 7e-10 m off MAD-X's per magnet; below
            # 1e-7 they are < 1e-14 |T| (skipped: most bends, for speed)
            t = self._transverse_te(beam)
            coords[:4] += np.einsum("ijk,jn,kn->in", t, x0, x0)


    @classmethod
    def _orbit_prepare(cls, elems, beam) -> None:
        """Before the :meth:`orbit_ops` of many bends (an orbit plan): their second-order
        terms (:meth:`_transverse_te`) computed in one batch (each distinct bend once)."""
        bends = [e for e in elems if e._geometry()[0] != 0.0]
        for e, t in zip(bends, cls._shared_second_order(bends, beam), strict=True):
            e._te_cache = (e._te_key(beam), t[:4, :4, :4].copy())

    orbit_ops_on_momentum = True

    @property
    def orbit_affine_on_momentum(self) -> bool:
        """A field other than the curvature (``K0``, ``KTAP``): at fixed momentum the
        orbit is MAD-X's map (:meth:`_orbit_affine`, its first-order dipole error) on
        momentum too, as :meth:`orbit_step` takes it."""
        return self._has_field_error()

    def orbit_ops(self, beam: Beam) -> tuple[list, np.ndarray | None]:
        """:meth:`orbit_step` on momentum (:meth:`track`) as a compiled orbit search runs
        it: the operations of :meth:`kernel` and the transverse second-order terms
        (:meth:`_transverse_te`); at fixed momentum, with a field error, the transverse
        orbit is then :meth:`_orbit_affine`'s (:attr:`orbit_affine_on_momentum`)."""
        ops = getattr(self.kernel(beam), "ops", [])
        if self._geometry()[0] == 0.0:
            return ops, None
        return ops, self._transverse_te(beam)

    def orbit_step(self, coords: np.ndarray, beam: Beam, fixed_momentum: bool = True) -> None:
        """MAD-X TWISS's orbit through the bend at ``deltap = delta`` (tmbend, then
        tmtrak): ``X -> E + A X + T X X`` with the off-momentum zero-order orbit ``E``
        and 4x4 ``A`` of :meth:`_madx_transverse` and the second-order ``T`` at that
        ``delta``, so that the orbit moves with ``delta`` as the maps of :meth:`_maps`
        say (the exact linear body of :meth:`track` leaves out the cross terms of
        ``k2`` and the orbit with the body's off-momentum orbit). On momentum, for
        ``z`` and ``delta``, and in a 6-D search (``fixed_momentum=False``: MAD-X's
        maps are those of the command's ``deltap`` there, the orbit's ``delta`` is a
        coordinate) it is :meth:`track`."""
        deltas = coords[5]
        madx = deltas != 0.0
        if self._has_field_error():   # MAD-X's orbit on momentum too (dh = k0 - h)
            madx = np.ones_like(madx)
        if not fixed_momentum or self.length == 0.0 or not np.any(madx):
            self.track(coords, beam)
            return
        x0 = coords[:4].copy()
        self.track(coords, beam)        # z, delta and the on-momentum columns
        for d in np.unique(deltas[madx]):
            cols = deltas == d
            e, a, t = self._madx_orbit_map(beam, float(d))
            x = x0[:, cols]
            coords[:4, cols] = e[:, None] + a @ x + np.einsum("ijk,jn,kn->in", t, x, x)

    def _madx_orbit_map(self, beam: Beam, delta: float):
        """``(E, A, T)`` of :meth:`orbit_step` at ``delta``, in madcrab's coordinates
        and the lab frame (cached per ``delta``)."""
        key = (beam.mass, beam.energy, beam.charge, delta, self._param_key())
        cache = getattr(self, "_orbit_map_cache", None)
        if cache is not None and cache[0] == key:
            return cache[1]
        e, a, _ = type(self)._madx_orbit_maps([self], beam, delta, with_te=False)
        got = (e[0], a[0], self._transverse_te(beam, delta))
        self._orbit_map_cache = (key, got)
        return got

    @classmethod
    def _orbit_affine(cls, elems, beam: Beam, delta: float):
        """:meth:`orbit_step` off momentum for a compiled orbit (see
        :attr:`~madcrab.elements.base.Element.orbit_ops_on_momentum`)."""
        return cls._madx_orbit_maps(elems, beam, delta)

    @classmethod
    def _madx_orbit_maps(cls, elems, beam: Beam, delta: float, with_te: bool = True):
        """:meth:`_madx_orbit_map` of many bends at one ``delta``: ``E (n, 4), A (n, 4,
        4)`` and (``with_te``) ``T (n, 4, 4, 4)``."""
        geo, e12, p, kill, bv = cls._parameters(elems)
        length, h, k0, k1, fintx, hk = geo.T
        n = len(elems)
        e, a = SBend._madx_transverse(length, h, k0, hk, k1, p["k2"], e12, p["hgap"],
                                      p["fint"], fintx, kill, np.full(n, float(delta)),
                                      p["h2"], bv)
        s = np.array([1.0, 1.0 + delta, 1.0, 1.0 + delta])
        e = e * s
        a = a * s[:, None] / s[None, :]
        tilted = p["tilt"] != 0.0
        if np.any(tilted):
            r = rotation_maps(p["tilt"][tilted])[:, :4, :4]
            rt = np.swapaxes(r, 1, 2)
            a[tilted] = rt @ a[tilted] @ r
            e[tilted] = (rt @ e[tilted][..., None])[..., 0]
        t = None
        if with_te:
            t = cls._shared_second_order(elems, beam, np.full(n, float(delta)))[
                :, :4, :4, :4]
        return e, a, t

    def kernel(self, beam: Beam, *, crab_linear: bool = False):
        """The symplectic part of :meth:`track`: thin linear edges and the body of the
        expanded Hamiltonian ``H = px^2/(2P) + (h k0 + k1) x^2/2 - (P h - k0) x - k1 y^2/2
        + ...`` (linear in ``x, y``, exact in ``delta``), solved exactly
        (:func:`~madcrab.elements._core.thick_body_kernel`), in the tilted frame. The
        transverse second-order terms :meth:`track` adds for MAD-X's TWISS orbit are
        left out (they are not a symplectic map)."""
        length, h, k0, k1, fintx, hk = self._geometry()
        if length == 0.0:
            return lambda coords: None
        e1, e2 = self._edge_angles()
        kill_ent, kill_exi = self._kill()
        tilt = float(self.tilt)
        body = thick_body_kernel(length, h, k0, k1, beam)
        hgap, fint = float(self.hgap), float(self.fint)
        ops = [rotation_op(tilt)] if tilt else []
        if not kill_ent:
            ops += edge_ops(hk, e1, hgap, fint)
        ops += body.ops
        if not kill_exi:
            ops += edge_ops(hk, e2, hgap, fintx)
        if tilt:
            ops.append(rotation_op(-tilt))
        return ops_kernel(*ops)


@register
class RBend(SBend):
    """MAD-X RBEND, converted as MAD-X does: a sector bend with ``e1 + angle/2``,
    ``e2 + angle/2``; with ``rbarc`` (MAD-X's default ``option, rbarc``) the given ``l``
    is the chord and the arc length is ``l * (angle/2) / sin(angle/2)``.

    With ``BEAM, BV = -1`` (measured in MAD-X 5.09): with ``rbarc`` the edges are
    ``-e1 + angle/2`` while the curvature is ``-angle/l`` (MAD-X adds the half angle to
    the sector bend it makes of the RBEND before the beam's sign is applied); without
    ``rbarc`` the RBEND of angle ``-angle`` (edges ``-e1 - angle/2``, second-order
    edge terms included). madcrab does the same."""

    keyword = "rbend"
    parameters: ClassVar[dict[str, object]] = {**_BEND_PARAMS, "rbarc": True}
    map_params: ClassVar[tuple[str, ...]] = (*SBend.map_params, "rbarc")

    @property
    def length(self) -> float:
        """Arc length [m] (the path length that sets ``s``)."""
        a = float(self.angle)
        if self.rbarc and a != 0.0:
            return float(self.l) * 0.5 * a / math.sin(0.5 * a)
        return float(self.l)

    def _edge_angles(self) -> tuple[float, float]:
        a = float(self.angle)
        e1, e2 = super()._edge_angles()
        half = 0.5 * a * (self.bv if float(self.k0) == 0.0 else 1.0)
        return e1 + half, e2 + half


@register
class DipEdge(MapElement):
    """MAD-X DIPEDGE: thin edge of curvature ``h`` [1/m], angle ``e1``, fringe ``fint``,
    ``hgap`` [m], ``tilt`` (tmdpdg).

    MAD-X's TWISS takes the edge as tmfrng's first-order map only (tmdpdg calls it
    without second-order terms, ``sk1 = h1 = 0``, and tilts it), so about an orbit the
    map is the same linear kick; madcrab does the same. Off momentum, at ``deltap =
    delta``, MAD-X's kick ``Delta x' = h tan(e) x`` in ``x' = px/(1+delta)`` is not
    divided by ``1 + delta``: in madcrab's ``px`` it is ``(1 + delta) h tan(e) x``,
    in the map (option ``madx_chromatic``) and in MAD-X's TWISS orbit at fixed momentum
    (:meth:`orbit_step`); the physical edge of :meth:`track` (a 6-D orbit, tracking)
    kicks ``px`` by ``h tan(e) x`` at any ``delta``. Measured in MAD-X 5.09: a ring
    sliced by MAKETHIN with an 8 mm orbit and sextupoles had ``dq1``, ``dq2`` 8e-5,
    1.1e-4 off MAD-X's with the orbit taken through the edges by :meth:`track`."""

    keyword = "dipedge"
    parameters: ClassVar[dict[str, object]] = {"h": 0.0, "e1": 0.0, "fint": 0.0,
                                               "hgap": 0.0, "tilt": 0.0}
    map_params: ClassVar[tuple[str, ...]] = ("h", "e1", "fint", "hgap", "tilt")
    map_options: ClassVar[tuple[str, ...]] = ("madx_chromatic",)

    @property
    def length(self) -> float:
        """A DIPEDGE is thin."""
        return 0.0

    @classmethod
    def _maps(cls, elems, beam, delta, orbits, madx_chromatic: bool = True):
        p = cls._gather(elems, ("h", "e1", "fint", "hgap", "tilt"))
        m = edge_maps(p["h"], p["e1"], p["hgap"], p["fint"])
        if madx_chromatic:
            # MAD-X: the x' kick h tan(e) x does not scale with 1/(1+delta)
            pfac = 1.0 + np.asarray(delta, dtype=float)
            m[:, 1, 0] *= pfac
            m[:, 3, 2] *= pfac
        return _tilted(m, p["tilt"])

    def track(self, coords: np.ndarray, beam: Beam) -> None:
        """Thin linear edge kick in the tilted frame."""
        ops_kernel(*self.orbit_ops(beam)[0])(coords)

    orbit_ops_on_momentum = True

    def orbit_ops(self, beam: Beam) -> tuple[list, None]:
        """:meth:`track` as operations (the edge kick of :func:`edge_ops` in the tilted
        frame), which is :meth:`orbit_step` on momentum; off momentum the compiled
        orbit takes :meth:`_orbit_affine`."""
        tilt = float(self.tilt)
        ops = edge_ops(float(self.h), float(self.e1), float(self.hgap), float(self.fint))
        if tilt and ops:
            ops = [rotation_op(tilt), *ops, rotation_op(-tilt)]
        return ops, None

    @classmethod
    def _orbit_affine(cls, elems, beam: Beam, delta: float):
        """MAD-X's TWISS orbit through the edges at fixed ``delta`` (tmdpdg, tmtrak):
        ``X -> A X`` with ``A`` the transverse map of :meth:`_maps` at ``delta``
        (``E = 0``, ``T = 0``)."""
        n = len(elems)
        a = cls._maps(elems, beam, np.full(n, float(delta)), None)[:, :4, :4]
        return np.zeros((n, 4)), a, np.zeros((n, 4, 4, 4))

    def orbit_step(self, coords: np.ndarray, beam: Beam, fixed_momentum: bool = True) -> None:
        """MAD-X TWISS's orbit through the edge: at fixed momentum (a 4-D search at
        ``deltap = delta``) :meth:`_orbit_affine`, in a 6-D search :meth:`track`."""
        if not fixed_momentum:
            self.track(coords, beam)
            return
        for d in np.unique(coords[5]):
            cols = coords[5] == d
            a = type(self)._orbit_affine([self], beam, float(d))[1][0]
            coords[:4, cols] = a @ coords[:4, cols]
