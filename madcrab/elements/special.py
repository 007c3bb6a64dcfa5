"""Special elements: ELSEPARATOR, MATRIX, SROTATION, XROTATION, YROTATION, TRANSLATION,
CHANGEREF, NLLENS, WIRE.

Those whose MAD-X map is written in MAD-X's ``(x, px, y, py, t, pt)`` are converted with
``S = diag(1, 1, 1, 1, beta0, 1/beta0)`` (:func:`~madcrab.elements._core.from_madx_map`)
and tracked as the affine map ``x -> S (kick + R S^-1 x)``.
"""

from __future__ import annotations

import math
import warnings
from typing import ClassVar

import numpy as np

from ..beam import Beam
from ..errors import MadcrabWarning
from ..symplectic import (
    J6,
    delta_paired_z_row,
    symplectify_cayley,
    symplectify_first_order,
)
from ._core import (
    CSTEP,
    MapElement,
    ThinIdentity,
    beta_ratio,
    drift_factor,
    eye_maps,
    from_madx_map,
    rotate_coords,
    rotation_maps,
)
from ._steps import (
    SEPARATOR,
    from_probe,
    ops_kernel,
    rotation_op,
    separator_functions,
    to_probe,
)
from .base import register
from .drift import _FieldFree, drift_maps_about, drift_track

_MATRIX: dict[str, object] = {}
for _i in range(1, 7):
    _MATRIX[f"kick{_i}"] = 0.0
    for _j in range(1, 7):
        _MATRIX[f"rm{_i}{_j}"] = 1.0 if _i == _j else 0.0
        for _k in range(1, 7):
            _MATRIX[f"tm{_i}{_j}{_k}"] = 0.0
#: ``tm111 .. tm666`` in the order of ``TM[i, j, k]`` (row major)
_TM_NAMES = tuple(k for k in _MATRIX if k.startswith("tm"))


class _AffineMadx(MapElement):
    """An element given as MAD-X's ``kick + R x`` in ``(x, px, y, py, t, pt)``."""

    def madx_map(self, beam: Beam, delta: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """``(kick (6,), R (6, 6))`` in MAD-X's coordinates."""
        raise NotImplementedError

    map_options: ClassVar[tuple[str, ...]] = ("madx_chromatic",)

    @staticmethod
    def _conformal(delta: np.ndarray) -> np.ndarray:
        """``T = diag(1, 1/P, 1, 1/P, 1, 1/P)``, ``P = 1 + delta``, shape ``(n, 6)``:
        MAD-X's map at ``deltap`` is a map in the probe's ``x' = px / P``."""
        p = 1.0 + np.asarray(delta).reshape(-1)
        t = np.ones((p.size, 6), dtype=np.result_type(p, float))
        t[:, 1::2] = 1.0 / p[:, None]
        return t

    @classmethod
    def _in_probe_momenta(cls, r: np.ndarray, beam: Beam, delta: float | complex) -> np.ndarray:
        """madcrab's map of MAD-X's ``R`` (``(6, 6)``, MAD-X's coordinates) applied in the
        probe's coordinates at ``delta``: ``T^-1 S R S^-1 T`` (``T`` :meth:`_conformal`,
        ``S`` :func:`~madcrab.elements._core.madx_scales` of the probe's velocity
        ``beta_s``: MAD-X's ``pt`` at ``deltap`` is the probe's, measured on a separator
        at ``deltap = 2e-3``: its ``RE(1,6)`` ``beta_s`` times the derivative in the
        probe's ``delta``; with ``beta0`` 4.4e-4 off at 2 GeV)."""
        t = cls._conformal(np.array([delta]))[0]
        # the probe's velocity (the real part: a complex-step derivative in the
        # particle's delta keeps the probe)
        d = float(np.real(delta))
        beta_s = beam.beta if d == 0.0 else float(beam.beta / beta_ratio(beam, d))
        return from_madx_map(r, beta_s) * t[None, :] / t[:, None]

    @classmethod
    def _maps(cls, elems, beam, delta, orbits, madx_chromatic=True):
        # affine in MAD-X's sense. MAD-X's TWISS at deltap applies R in the probe's
        # momenta px / (1 + deltap): T^-1 R T in madcrab's (measured in MAD-X 5.09: a
        # MATRIX's R12 at deltap = 1e-3 is RM12, not RM12 (1 + deltap)); its tracking
        # applies R to the canonical momenta (as track does): madx_chromatic=False
        out = np.empty((len(elems), 6, 6))
        for i, e in enumerate(elems):
            _, r = e.madx_map(beam, 0.0)
            out[i] = cls._in_probe_momenta(r, beam, float(delta[i]) if madx_chromatic
                                           else 0.0)
        return out

    def track(self, coords: np.ndarray, beam: Beam) -> None:
        """The affine map, with the first-order conversion of ``(z, delta)``."""
        madx_affine_track(*self.madx_map(beam, 0.0), coords, beam)

    def _second_order(self) -> np.ndarray | None:
        """MAD-X's second-order terms ``TM[i, j, k]`` ``(6, 6, 6)`` of the TWISS orbit
        (MAD-X's coordinates), or None (an affine map)."""
        return None

    def orbit_step(self, coords: np.ndarray, beam: Beam, fixed_momentum: bool = True) -> None:
        """MAD-X TWISS's orbit through the map (tmtrak: ``kick + R X`` plus the
        second-order terms of :meth:`_second_order`, ``TM X X``, about the entrance
        ``X``). At fixed momentum ``X`` is the orbit in MAD-X's coordinates of the
        probe at the orbit's ``delta`` (MAD-X's TWISS at ``deltap``, twiss.f90:
        ``px / (1 + deltap)``, ``pt = 0``, so the ``R_i6`` do not move it; a ``pt``
        after the map changes ``delta`` by ``P pt / beta0``,
        :func:`~madcrab.elements._steps.to_probe`); in a 6-D search (MAD-X's maps
        those of the command's ``deltap = 0``) the orbit's canonical MAD-X coordinates,
        as :meth:`track`."""
        madx_affine_track(*self.madx_map(beam, 0.0), coords, beam,
                          probe=coords[5] if fixed_momentum else None,
                          tm=self._second_order())


def madx_affine_track(kick: np.ndarray, r: np.ndarray, coords: np.ndarray, beam: Beam,
                      probe: np.ndarray | float | None = None,
                      tm: np.ndarray | None = None) -> None:
    """MAD-X's affine map ``X -> kick + R X`` in ``(x, px, y, py, t, pt)`` on particles
    ``coords`` ``(6, n)`` in madcrab's coordinates, in place, ``(t, pt)`` converted to
    first order: one map, ``kick (6,)`` and ``r (6, 6)``, for all of them, or one per
    particle, ``kick (n, 6)`` and ``r (n, 6, 6)``.

    ``probe``: ``X`` in MAD-X's coordinates of the probe particle at ``delta = probe``
    (a number or one per particle, :func:`~madcrab.elements._steps.to_probe`; MAD-X's
    TWISS at ``deltap``); None: of the reference particle (the canonical momenta,
    :func:`~madcrab.elements._core.madx_scales`; MAD-X's TRACK). ``tm``: second-order
    terms ``TM[i, j, k]`` ``(6, 6, 6)`` added as ``TM X X`` (MAD-X's tmtrak)."""
    p = 0.0 if probe is None else probe
    x = np.stack(to_probe(*coords, beam.beta, p))
    if np.ndim(r) == 3:
        out = np.asarray(kick).T + np.einsum("kij,jk->ik", r, x)
    else:
        out = np.asarray(kick)[:, None] + r @ x
    if tm is not None and np.any(tm):
        out += np.einsum("ijk,jn,kn->in", tm, x, x)
    coords[:] = np.stack(from_probe(*out, beam.beta, p))


@register
class ElSeparator(_AffineMadx):
    """MAD-X ELSEPARATOR: field ``ex``, ``ey`` [MV/m], ``tilt`` (tmsep/spbody: a
    vertical electric field of ``hypot(ex, ey)`` in a frame turned by
    ``tilt - atan2(ex, ey)``). Kick ``E q / (p0 c)`` includes the charge sign."""

    keyword = "elseparator"
    parameters: ClassVar[dict[str, object]] = {"ex": 0.0, "ey": 0.0, "tilt": 0.0,
                                               "ex_l": 0.0, "ey_l": 0.0}
    map_params: ClassVar[tuple[str, ...]] = ("ex", "ey", "tilt")
    orbit_dependent = True   # the map about an orbit (see _maps)
    madx_dz_ddelta_feed_down = True
    cuttable = True          # MAD-X's tmsep at the slice length
    map_options: ClassVar[tuple[str, ...]] = ("madx_chromatic",)

    @classmethod
    def _maps(cls, elems, beam, delta, orbits, madx_chromatic: bool = True):
        """MAD-X's tmsep at ``deltap``: kick ``E / (p0 c (1 + delta))`` and a map in
        ``x' = px / (1 + delta)``, carried to ``px`` by ``T^-1 R T`` with the conformal
        ``T = diag(1, 1/P, 1, 1/P, 1, 1/P)`` (keeps it symplectic). Without the
        ``1/(1 + delta)`` of the drift part LEP's 40 separators moved its ``dq1`` by
        +0.8 from MAD-X.

        About an orbit ``X`` (``madx_chromatic``, TWISS's map): MAD-X's ``RE + 2 TE X``
        (tmtrak), ``TE`` the second-order terms of spbody (:meth:`_madx_te`), all its
        rows and columns. ``madx_chromatic=False``: the Jacobian of :meth:`track`, whose
        transverse map ``A(delta) X`` is affine at each ``delta``: its ``delta`` column
        gets ``b = dA/ddelta X`` (``-l px / P^2`` from the drift part, the field's in
        ``y``), the ``z`` row the terms that keep the map symplectic, ``-A^T J b``, and
        ``d(M_z X)/ddelta``."""
        out = np.empty((len(elems), 6, 6))
        for i, e in enumerate(elems):
            d = float(delta[i]) if orbits is None else float(orbits[i, 5])
            moving = orbits is not None and bool(np.any(orbits[i, :4]))
            if moving and madx_chromatic:
                _, r = e._tmsep(beam, np.array([d]))
                x = orbits[i, :4] * cls._conformal(np.array([d]))[0, :4]  # MAD-X's
                r = r[0] + 2.0 * e._madx_te(beam, d)[:, :, :4] @ x
                out[i] = symplectify_first_order(cls._in_probe_momenta(r[None], beam, d))[0]
                continue
            m = e._map_at(beam, d)
            if moving:
                x = np.asarray(orbits[i, :4], dtype=float)
                dm = e._map_at(beam, d + 1j * CSTEP).imag / CSTEP   # dM/ddelta
                b = dm[:4, :4] @ x
                m[:4, 5] += b
                m[4, :4] += delta_paired_z_row(m[:4, :4], b)
                m[4, 5] += dm[4, :4] @ x
            out[i] = m
        return out

    def _madx_te(self, beam: Beam, delta: float) -> np.ndarray:
        """MAD-X's second-order terms of the separator at ``deltap = delta`` (spbody,
        twiss.f90; turned by tmtilt): ``TE[i, j, k]`` ``(6, 6, 6)``, symmetric in ``j,
        k``, in MAD-X's ``(x, x', y, y', t, pt)`` of the probe, in the lab frame; zero
        for ``l = 0``. With ``k = E q / (p0 c (1 + delta))``, ``C, S, D`` of
        :func:`~madcrab.elements._steps.separator_functions`, ``sh = k S`` and the
        probe's ``beta``, ``gamma``: the drift's ``-l/(2 beta)`` terms, the field's in
        ``y`` (``l (3 sh/gamma^2 + k l C) / (2 beta^3)`` and its partner with ``C``,
        ``sh`` exchanged, times powers of ``k``) and the cross terms ``l sh / (2 beta)``,
        ``l C / (2 beta)``."""
        t = np.zeros((6, 6, 6))
        el = float(self.l)
        if el == 0.0:
            return t
        beta = float(beam.beta / beta_ratio(beam, np.array(delta)))
        igam2 = 1.0 - beta * beta
        k0, closed = self._strength(beam)
        k = k0 / (1.0 + delta)
        kl = k * el
        ch, _, _ = separator_functions(k, el, closed)
        sh = separator_functions(k, el, closed)[1] * k
        b3 = 2.0 * beta**3
        # MAD-X's 1-based (i, j, k), j <= k, as spbody writes them
        f = el / (2.0 * beta)
        terms = {(1, 2, 3): -f * k, (1, 2, 6): -f}
        f = el * (3.0 * sh * igam2 + kl * ch) / b3
        terms |= {(3, 3, 3): f * k * k, (3, 3, 6): f * k, (3, 6, 6): f}
        f = el * (3.0 * ch * igam2 + kl * sh) / b3
        terms |= {(4, 3, 3): f * k**3, (4, 3, 6): f * k * k, (4, 6, 6): f * k,
                  (5, 3, 3): -f * k * k, (5, 3, 6): -f * k, (5, 6, 6): -f}
        f = el * sh / (2.0 * beta)
        terms |= {(3, 2, 2): f, (3, 4, 4): f, (4, 3, 4): -f * k * k, (4, 4, 6): -f * k,
                  (5, 3, 4): f * k, (5, 4, 6): f}
        f = el * ch / (2.0 * beta)
        terms |= {(3, 3, 4): -f * k, (3, 4, 6): -f, (4, 2, 2): f * k, (4, 4, 4): f * k,
                  (5, 2, 2): -f, (5, 4, 4): -f}
        for (a, b, c), v in terms.items():
            t[a - 1, b - 1, c - 1] = t[a - 1, c - 1, b - 1] = v
        tilt = self._field()[1]
        if tilt:
            from ._bend2 import rotate_te
            t = rotate_te(t[None], rotation_maps(np.array([tilt])),
                          rotation_maps(np.array([-tilt])))[0]
        return t

    def _transverse_te(self, beam: Beam, delta: float = 0.0) -> np.ndarray:
        """:meth:`_madx_te` at ``delta``, transverse (``i, j, k < 4``), in madcrab's
        ``px = P x'`` (``P = 1 + delta``): the terms MAD-X's TWISS orbit (tmtrak) adds,
        ``T X X`` about the entrance orbit ``X``."""
        key = (beam.mass, beam.energy, beam.charge, float(delta), self._param_key())
        cache = self.__dict__.get("_te_cache")
        if cache is not None and cache[0] == key:
            return cache[1]
        c = self._conformal(np.array([delta]))[0, :4]   # MAD-X's X = c X_madcrab
        t = self._madx_te(beam, delta)[:4, :4, :4] / c[:, None, None] * c[None, :, None] \
            * c[None, None, :]
        self._te_cache = (key, t)
        return t

    def _map_at(self, beam: Beam, delta: float | complex) -> np.ndarray:
        """The map of :meth:`_maps` about the off-momentum reference orbit at ``delta``
        (complex for complex-step derivatives). MAD-X's ``t`` at ``deltap`` takes the
        velocity slip about its probe's ``beta_s``, madcrab's ``z`` about ``beta0``: the
        ``dz/ddelta`` gets ``l f (1 - beta_s/beta0)`` (``f``:
        :func:`~madcrab.elements._core.drift_factor`; what
        :func:`~madcrab.optics.twiss.madx_dz_corrections` takes back for MAD-X's
        ``RE(5,6)``), so that the map is the Jacobian of :meth:`track`."""
        _, r = self._tmsep(beam, np.array([delta]))
        m = self._in_probe_momenta(r[0], beam, delta)
        d = float(np.real(delta))
        if d != 0.0 and self.length:
            beta_s = float(beam.beta / beta_ratio(beam, d))
            m[4, 5] += self.length * float(drift_factor(beam, d)) * (1.0 - beta_s / beam.beta)
        return m

    def _field(self) -> tuple[float, float]:
        ex, ey = float(self.ex), float(self.ey)
        tilt = float(self.tilt)
        if ex != 0.0:
            tilt = tilt - math.atan2(ex, ey)
        return math.hypot(ex, ey), tilt

    def centre_orbit_tilt(self) -> float:
        """The field's frame, ``tilt - atan2(ex, ey)`` (tmsep returns at the centre
        before turning the orbit back)."""
        return self._field()[1]

    def _strength(self, beam: Beam) -> tuple[float, float]:
        """``(k0, closed)``: ``E q / (p0 c)`` [1/m] and the branch of
        :func:`~madcrab.elements._steps.separator_functions` (1 for ``|k0 l| > 0.05``)."""
        k0 = self._field()[0] * 1e-3 * beam.charge / beam.pc
        return k0, 1.0 if abs(k0 * float(self.l)) > 0.05 else 0.0

    def _tmsep(self, beam: Beam, delta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """MAD-X's tmsep at each ``delta`` (shape ``(n,)``): ``(kick (n, 6), R (n, 6,
        6))`` in MAD-X's ``(x, x', y, y', t, pt)`` of the off-momentum particle. The
        kick ``E q / (p0 c (1 + delta) beta(delta))`` and the energy change across the
        field use the velocity ``beta(delta)`` of that particle, as tmsep at deltap."""
        delta = np.asarray(delta).reshape(-1)
        dtype = np.result_type(delta, float)   # complex for complex-step derivatives
        delta = delta.astype(dtype)
        n = delta.size
        el = float(self.l)
        ek = np.zeros((n, 6), dtype=dtype)
        r = eye_maps(n).astype(dtype)
        if el == 0.0:
            return ek, r
        _, tilt = self._field()
        beta = beam.beta / beta_ratio(beam, delta)
        k0, closed = self._strength(beam)
        ekick = k0 / (1.0 + delta)
        ekl = ekick * el
        ch, sy, dy = separator_functions(ekick, el, closed)
        sh = sy * ekick
        ek[:, 2] = dy * ekick / beta
        ek[:, 3] = sy * ekick / beta
        r[:, 0, 1] = el
        r[:, 2, 2] = ch - ekl * sh / beta**2
        r[:, 2, 3] = sy
        r[:, 2, 5] = (dy - el * sy / beta**2) * ekick
        r[:, 3, 2] = (sh - ekl * ch / beta**2) * ekick
        r[:, 3, 3] = ch
        r[:, 3, 5] = sh - ekl * ch / beta**2
        r[:, 4, 2] = -r[:, 3, 5]
        r[:, 4, 3] = -dy * ekick
        r[:, 4, 5] = -(sy - el * ch / beta**2)
        if tilt:
            rot = rotation_maps(np.array([tilt]))[0]
            rinv = rotation_maps(np.array([-tilt]))[0]
            r = rinv @ r @ rot
            ek = ek @ rinv.T
        return ek, r

    def madx_map(self, beam: Beam, delta: float = 0.0):
        """MAD-X's tmsep at ``deltap = delta``: ``(kick (6,), R (6, 6))``."""
        ek, r = self._tmsep(beam, np.array([float(delta)]))
        return ek[0], r[0]

    track_is_kernel = True

    def track(self, coords: np.ndarray, beam: Beam) -> None:
        """Each particle through tmsep at its own ``delta`` (:meth:`kernel`)."""
        self.kernel(beam)(coords)

    orbit_ops_on_momentum = True

    def orbit_step(self, coords: np.ndarray, beam: Beam, fixed_momentum: bool = True) -> None:
        """MAD-X TWISS's orbit (tmsep, then tmtrak): :meth:`track` (``kick + RE X`` at
        the orbit's ``delta``) plus the transverse second-order terms ``T X X`` about
        the entrance orbit ``X`` (:meth:`_transverse_te`, where ``max |X| > 1e-7``),
        at each orbit's ``delta`` at fixed momentum, on momentum in a 6-D search
        (MAD-X's maps are the command's ``deltap`` there)."""
        x0 = coords[:4].copy()
        self.track(coords, beam)
        if float(self.l) == 0.0:
            return
        deltas = coords[5] if fixed_momentum else np.zeros(coords.shape[1])
        for d in np.unique(deltas):
            cols = (deltas == d) & (np.abs(x0).max(axis=0) > 1e-7)
            if d != 0.0:   # _orbit_affine's map: no threshold
                cols = deltas == d
            if np.any(cols):
                x = x0[:, cols]
                coords[:4, cols] += np.einsum("ijk,jn,kn->in",
                                              self._transverse_te(beam, float(d)), x, x)

    def orbit_ops(self, beam: Beam) -> tuple[list, np.ndarray | None]:
        """:meth:`orbit_step` on momentum as a compiled orbit search runs it: the
        operations of :meth:`kernel` and the transverse second-order terms; at fixed
        momentum off it, :meth:`_orbit_affine`."""
        ops = self.kernel(beam).ops
        if float(self.l) == 0.0:
            return ops, None
        return ops, self._transverse_te(beam)

    @classmethod
    def _orbit_affine(cls, elems, beam: Beam, delta: float):
        """:meth:`orbit_step` at fixed ``delta`` for a compiled orbit (see
        :attr:`~madcrab.elements.base.Element.orbit_ops_on_momentum`): the transverse
        ``E (n, 4)``, ``A (n, 4, 4)`` of tmsep's ``kick + RE X`` at ``deltap = delta``
        and ``T (n, 4, 4, 4)`` (:meth:`_transverse_te`), in madcrab's coordinates."""
        n = len(elems)
        e, a, t = np.zeros((n, 4)), np.zeros((n, 4, 4)), np.zeros((n, 4, 4, 4))
        c = cls._conformal(np.array([delta]))[0, :4]
        for i, el in enumerate(elems):
            ek, r = el._tmsep(beam, np.array([delta]))
            e[i] = ek[0, :4] / c
            a[i] = r[0, :4, :4] / c[:, None] * c[None, :]
            t[i] = el._transverse_te(beam, delta)
        return e, a, t

    def kernel(self, beam: Beam, *, crab_linear: bool = False):
        """Each particle through tmsep at its own ``delta``: the affine map of
        :meth:`linear_map` at that ``delta`` about the off-momentum reference orbit
        ``(0, 0, 0, 0, 0, delta)``, plus that orbit's own exit: the kick ``T^-1 S
        k(delta)`` (``E q L / (p0 c (1 + delta) beta(delta))`` in ``py``) and the
        path-length slip of a drift ``z += l (1 - beta0/beta(delta))`` (with the field's
        own z-delta term of the map at ``delta = 0``, to first order). So the Jacobian
        of ``track`` at ``delta`` is ``linear_map(beam, delta)`` in its first five
        columns, and its ``delta`` column is the exact derivative of the exit orbit
        (the map's converts MAD-X's ``pt`` with ``beta0``, as every MAD-X map here:
        the two differ by ``delta / gamma0^2`` relative). One
        :data:`~madcrab.elements._steps.SEPARATOR` operation in the field's frame
        (:func:`~madcrab.elements._steps.separator_step`), between rotations."""
        el = float(self.l)
        if el == 0.0:
            return ops_kernel()
        _, tilt = self._field()
        k0, closed = self._strength(beam)
        _, r0 = self._tmsep(beam, np.zeros(1))
        field_r56 = r0[0, 4, 5] * beam.beta**2 - el * float(drift_factor(beam, 0.0))
        step = (SEPARATOR, (el, k0, beam.beta, 1.0 / (beam.beta * beam.gamma) ** 2,
                            field_r56, closed))
        if not tilt:
            return ops_kernel(step)
        return ops_kernel(rotation_op(tilt), step, rotation_op(-tilt))


def matrix_symplecticity(r: np.ndarray) -> float:
    """``max |R^T J R - J|`` of a 6x6 matrix (in either coordinate system)."""
    return float(np.abs(r.T @ J6 @ r - J6).max())


@register
class Matrix(_AffineMadx):
    """MAD-X MATRIX: ``kick1..kick6``, ``rm11..rm66`` and ``tm111..tm666`` in MAD-X's
    ``(x, px, y, py, t, pt)``; ``l`` only advances ``s`` (a straight piece in the
    survey, no path length or velocity slip of its own).

    MAD-X's TWISS (tmarb, then tmtrak, twiss.f90) takes the map as given about the
    entrance orbit ``X`` (MAD-X's coordinates of the probe at ``deltap``): the orbit
    leaves as ``EK + RM X + TM X X``, and the linear map of the optics is
    ``RE = RM + 2 TM . X`` (``RE[i, k] += 2 TM[i, k, l] X[l]``), made symplectic by
    ``tmsymp`` (the Cayley transform, :func:`~madcrab.symplectic.symplectify_cayley`)
    under MAD-X's default ``option, sympl`` (:attr:`sympl`; a non-symplectic ``RM``
    then has another dispersion, ``RE16`` filled from ``RM52``, ``RM61`` ...).
    madcrab's TWISS map (map option ``madx_chromatic``, :meth:`twiss_map`) and orbit
    (:meth:`orbit_step`) are those. :meth:`track` (MAD-X's TRACK) is the affine map
    ``kick + RM x`` on the canonical momenta, linear; ``madx_chromatic=False`` gives
    its Jacobian. A non-symplectic ``RM`` is kept there, with a warning giving
    ``max |R^T J R - J|``."""

    keyword = "matrix"
    parameters: ClassVar[dict[str, object]] = {**_MATRIX, "sympl": True}
    map_params: ClassVar[tuple[str, ...]] = (*_MATRIX, "sympl")
    map_options: ClassVar[tuple[str, ...]] = ("madx_chromatic", "probe_delta")
    orbit_dependent = True   # through its second-order terms TM
    _warned_key: tuple | None = None
    _tm_cache: tuple | None = None

    def rm(self) -> np.ndarray:
        """The 6x6 ``RM`` as given (MAD-X coordinates)."""
        return np.array([[float(getattr(self, f"rm{i}{j}")) for j in range(1, 7)]
                         for i in range(1, 7)])

    def tm(self) -> np.ndarray:
        """The ``(6, 6, 6)`` second-order terms ``TM[i, j, k]`` as given (MAD-X
        coordinates, not symmetrised: MAD-X's tmtrak contracts the last index with the
        orbit for the map)."""
        key = tuple(float(getattr(self, k)) for k in _TM_NAMES)
        if self._tm_cache is not None and self._tm_cache[0] == key:
            return self._tm_cache[1]
        t = np.array(key).reshape(6, 6, 6)
        self._tm_cache = (key, t)
        return t

    def madx_map(self, beam: Beam, delta: float = 0.0):
        r = self.rm()
        key = tuple(r.ravel())
        if key != self._warned_key:
            self._warned_key = key
            err = matrix_symplecticity(r)
            if err > 1e-10:
                what = ("TWISS, as MAD-X's (option sympl), uses its symplectified form, "
                        "tracking") if self.sympl else "madcrab"
                warnings.warn(f"MATRIX {self.name}: RM is not symplectic, "
                              f"max|R^T J R - J| = {err:.3g} ({what} uses it as given)",
                              MadcrabWarning, stacklevel=4)
        ek = np.array([float(getattr(self, f"kick{i}")) for i in range(1, 7)])
        return ek, r

    @property
    def changes_momentum(self) -> bool:
        """True when the ``pt`` row of the TWISS map can differ from the identity's:
        ``RM6j != 0`` for ``j < 6`` or ``RM66 != 1`` (MAD-X's m66sta tolerance 1e-12),
        or a ``TM6jk`` (about an orbit)."""
        row = [float(getattr(self, f"rm6{j}")) for j in range(1, 7)]
        row[5] -= 1.0
        return max(abs(v) for v in row) > 1e-12 or bool(np.any(self.tm()[5]))

    def _second_order(self) -> np.ndarray | None:
        """:meth:`tm` (the orbit of MAD-X's TWISS, tmtrak)."""
        return self.tm()

    def twiss_map(self, beam: Beam, x: np.ndarray | None = None) -> np.ndarray:
        """MAD-X TWISS's ``RE`` (6x6, MAD-X's coordinates) about the entrance orbit
        ``x`` (6, MAD-X's coordinates; None: on the axis): ``RM + 2 TM . x``, through
        ``tmsymp`` when :attr:`sympl` is set."""
        _, r = self.madx_map(beam)
        if x is not None and np.any(x):
            r = r + 2.0 * self.tm() @ x
        return symplectify_cayley(r) if self.sympl else r

    @classmethod
    def _maps(cls, elems, beam, delta, orbits, madx_chromatic=True, probe_delta=None):
        """``madx_chromatic``: :meth:`twiss_map` about the orbit, in MAD-X's coordinates
        of the probe at ``probe_delta`` (None: at the orbit's own ``delta``), applied in
        the probe's momenta (MAD-X's TWISS at ``deltap``, see :class:`_AffineMadx`);
        else the Jacobian of :meth:`track` (``RM``)."""
        if not madx_chromatic:
            return super()._maps(elems, beam, delta, orbits, madx_chromatic=False)
        out = np.empty((len(elems), 6, 6))
        for i, e in enumerate(elems):
            d = float(delta[i]) if orbits is None else float(orbits[i, 5])
            probe = d if probe_delta is None else float(probe_delta)
            x = None if orbits is None else np.array(to_probe(
                *np.asarray(orbits[i], dtype=float), beam.beta, probe))
            out[i] = cls._in_probe_momenta(e.twiss_map(beam, x), beam, probe)
        return out

@register
class SRotation(MapElement):
    """MAD-X SROTATION: rotation of the transverse frame by ``angle`` [rad] about ``s``
    (``x' = x cos + y sin``, tmsrot)."""

    keyword = "srotation"
    parameters: ClassVar[dict[str, object]] = {"angle": 0.0}
    map_params: ClassVar[tuple[str, ...]] = ("angle",)

    @property
    def length(self) -> float:
        """Thin."""
        return 0.0

    @classmethod
    def _maps(cls, elems, beam, delta, orbits):
        return rotation_maps(np.array([float(e.angle) for e in elems]))

    def track(self, coords: np.ndarray, beam: Beam) -> None:
        """Rotate the frame."""
        rotate_coords(coords, float(self.angle))


class _AxisRotation(_AffineMadx):
    """MAD-X XROTATION / YROTATION: a thin rotation of the frame by ``angle`` [rad]
    about a transverse axis; MAD-X's linear map (tmxrot, tmyrot) acts on the other
    plane (``_plane``: 2 for y, 0 for x), with tmyrot using ``-angle`` (``_sign``)."""

    parameters: ClassVar[dict[str, object]] = {"angle": 0.0}
    map_params: ClassVar[tuple[str, ...]] = ("angle",)
    #: at ``BV = -1`` MAD-X 5.09 turns the rotation the other way (measured with cpymad:
    #: a 1e-4 rotation left the orbit off by 3e-3 m unflipped; tests/test_madx_physics.py)
    bv_attributes: ClassVar[tuple[str, ...]] = ("angle",)
    _plane: ClassVar[int] = 2
    _sign: ClassVar[float] = 1.0

    @property
    def length(self) -> float:
        """Thin."""
        return 0.0

    def madx_map(self, beam: Beam, delta: float = 0.0):
        a = self._sign * float(self.angle)
        ek = np.zeros(6)
        r = np.eye(6)
        if a == 0.0:
            return ek, r
        i = self._plane
        ca, sa, ta = math.cos(a), math.sin(a), math.tan(a)
        ek[i + 1] = sa
        r[i, i] = 1.0 / ca
        r[i + 1, i + 1] = ca
        r[i + 1, 5] = sa / beam.beta
        r[4, i] = -ta / beam.beta
        return ek, r


@register
class XRotation(_AxisRotation):
    """MAD-X XROTATION (rotation about the x axis, ``angle`` [rad]; tmxrot, linear)."""

    keyword = "xrotation"


@register
class YRotation(_AxisRotation):
    """MAD-X YROTATION (rotation about the y axis, ``angle`` [rad]; tmyrot uses
    ``-angle``, linear)."""

    keyword = "yrotation"
    _plane = 0
    _sign = -1.0


@register
class Translation(ThinIdentity, MapElement):
    """MAD-X TRANSLATION: shifts the frame by ``dx``, ``dy``, ``ds`` [m] (tmtrans:
    ``x -= dx``, ``y -= dy``, ``z -= ds``) and moves the particles through a drift of
    length ``ds`` (measured in MAD-X 5.09: ``R12 = R34 = ds``, ``R56 = ds / (beta0
    gamma0)^2``, ``x += px ds``), ``s`` not advanced: its map is that drift's."""

    keyword = "translation"
    parameters: ClassVar[dict[str, object]] = {"dx": 0.0, "dy": 0.0, "ds": 0.0}
    map_params: ClassVar[tuple[str, ...]] = ("ds",)
    orbit_dependent = True

    @classmethod
    def _maps(cls, elems, beam, delta, orbits):
        return drift_maps_about(np.array([float(e.ds) for e in elems]), beam, delta, orbits)

    def track(self, coords: np.ndarray, beam: Beam) -> None:
        """Shift the coordinates, and the drift of length ``ds``."""
        coords[0] -= float(self.dx)
        coords[2] -= float(self.dy)
        drift_track(coords, float(self.ds), beam)
        coords[4] -= float(self.ds)


class _Inert(_FieldFree):
    """Elements MAD-X's TWISS treats as a drift (or a marker); warns when given a
    non-zero strength."""

    strength_params: ClassVar[tuple[str, ...]] = ()
    orbit_dependent = True

    def __init__(self, name: str, keyword: str | None = None, parent: str | None = None,
                 **params: object):
        super().__init__(name, keyword=keyword, parent=parent, **params)
        for k in self.strength_params:
            v = getattr(self, k)
            vals = v if isinstance(v, (list, tuple)) else [v]
            if any(float(x) for x in vals):
                warnings.warn(f"{self.name}: {self.keyword.upper()} is treated as a drift "
                              f"by madcrab; its {k.upper()} is ignored", MadcrabWarning,
                              stacklevel=2)
                break



@register
class ChangeRef(_Inert):
    """MAD-X CHANGEREF (MAD-X's TWISS: 'not implemented', identity)."""

    keyword = "changeref"
    parameters: ClassVar[dict[str, object]] = {"patch_ang": [0.0, 0.0, 0.0],
                                               "patch_trans": [0.0, 0.0, 0.0]}
    strength_params = ("patch_ang", "patch_trans")


@register
class Wire(_Inert):
    """MAD-X WIRE: a drift here (MAD-X's tmwire kicks with the wire current)."""

    keyword = "wire"
    parameters: ClassVar[dict[str, object]] = {"current": [0.0], "l_int": [0.0],
                                               "l_phy": [0.0], "xma": [0.0], "yma": [0.0]}
    strength_params = ("current",)

    def centre_pieces(self) -> None:
        """None: MAD-X's TWISS, CENTRE calls tmwire with the whole length (it takes no
        slice length), so the centre row of a WIRE is its exit row."""
        return None


@register
class NLLens(MapElement):
    """MAD-X NLLENS (thin elliptic lens, ``knll`` [m], ``cnll`` [m]): MAD-X's TWISS map
    is the thin quadrupole ``R21 = -2 knll/cnll^2``, ``R43 = +2 knll/cnll^2``; tracked
    linearly here (the nonlinear kick is not modelled)."""

    keyword = "nllens"
    parameters: ClassVar[dict[str, object]] = {"knll": 0.0, "cnll": 0.0}
    map_params: ClassVar[tuple[str, ...]] = ("knll", "cnll")

    @property
    def length(self) -> float:
        """Thin."""
        return 0.0

    @classmethod
    def _maps(cls, elems, beam, delta, orbits):
        m = eye_maps(len(elems))
        for i, e in enumerate(elems):
            c = float(e.cnll)
            k1 = float(e.knll) / c / c if c else 0.0
            m[i, 1, 0] = -2.0 * k1
            m[i, 3, 2] = 2.0 * k1
        return m

    def track(self, coords: np.ndarray, beam: Beam) -> None:
        """Linear thin lens."""
        m = self.linear_map(beam)
        coords[1] += m[1, 0] * coords[0]
        coords[3] += m[3, 2] * coords[2]
