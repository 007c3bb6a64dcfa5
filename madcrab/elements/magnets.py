"""Straight magnets: QUADRUPOLE, SEXTUPOLE, OCTUPOLE, thin MULTIPOLE, SOLENOID.

Strengths are MAD-X's, normalised to the reference momentum ``p0``; a particle with
momentum offset ``delta`` feels ``k / (1 + delta)`` (in ``x' = px / (1 + delta)``).
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np

from ..beam import Beam
from ..symplectic import delta_paired_z_row, symplectify_first_order
from ._core import (
    MapElement,
    batch_memo,
    beta_slip,
    complex_step_jacobian,
    eye_maps,
    thick_body_kernel,
    thick_linear_maps,
    tilted,
)
from ._steps import (
    KICK,
    MATRIX,
    MKICK,
    MULTIPOLE,
    SXORBIT,
    drift_step,
    ops_kernel,
    rotation_op,
)
from .base import register
from .drift import Drift, drift_kernel, drift_maps, drift_parameters, drift_track


def skew_to_tilt(k: np.ndarray, ks: np.ndarray, tilt: np.ndarray, order: int):
    """MAD-X's combination of a normal strength ``k`` and a skew ``ks`` of multipole
    ``order`` (1 quadrupole, 2 sextupole, 3 octupole) into one strength and a tilt:
    ``tilt' = tilt - atan2(ks, k) / (order + 1)``, ``k' = hypot(k, ks)`` where ``ks != 0``
    (tmquad, tmsext, tmoct)."""
    k = np.asarray(k, dtype=float)
    ks = np.asarray(ks, dtype=float)
    tilt = np.asarray(tilt, dtype=float)
    has = ks != 0.0
    tilt = np.where(has, tilt - np.arctan2(ks, k) / (order + 1), tilt)
    k = np.where(has, np.hypot(k, ks), k)
    return k, tilt


def orbit_in_frame(orbits: np.ndarray | None, tilt: np.ndarray, n: int) -> np.ndarray:
    """Entrance orbits ``(n, 6)`` expressed in the tilted element frame."""
    if orbits is None:
        return np.zeros((n, 6))
    o = np.array(orbits, dtype=float, copy=True)
    c, s = np.cos(tilt), np.sin(tilt)
    for i in (0, 1):
        a, b = o[:, i].copy(), o[:, i + 2].copy()
        o[:, i] = c * a + s * b
        o[:, i + 2] = -s * a + c * b
    return o


@register
class Quadrupole(MapElement):
    """MAD-X QUADRUPOLE: ``k1`` [1/m^2] (``k1 > 0`` focuses in x for a positive
    particle), ``k1s`` skew gradient, ``tilt`` [rad].

    Map: MAD-X's qdbody (thick), in ``(x, px, y, py, z, delta)``; ``k1s`` is combined
    with ``k1`` into a tilted normal quadrupole as MAD-X does. Tracking: the exact
    solution of the same linear equations at each particle's ``delta``.
    """

    keyword = "quadrupole"
    parameters: ClassVar[dict[str, object]] = {"k1": 0.0, "k1s": 0.0, "tilt": 0.0,
                                               "ktap": 0.0}
    map_params: ClassVar[tuple[str, ...]] = ("k1", "k1s", "tilt", "ktap")
    bv_attributes: ClassVar[tuple[str, ...]] = ("k1", "k1s")
    track_is_kernel = True
    cuttable = True   # MAD-X's tmquad at the slice length

    def centre_orbit_tilt(self) -> float:
        """The quadrupole's frame, ``tilt - atan2(k1s, k1) / 2`` (tmquad)."""
        return float(skew_to_tilt(self.k1, self.k1s, self.tilt, 1)[1])

    @classmethod
    def _maps(cls, elems, beam, delta, orbits):
        def compute():
            p = cls._gather(elems, ("l", "k1", "k1s", "tilt", "ktap"))
            return (p["l"], *skew_to_tilt(p["k1"] * (1 + p["ktap"]),
                                          p["k1s"] * (1 + p["ktap"]), p["tilt"], 1))
        length, k1, tilt = batch_memo((cls, "parameters"), elems, compute)
        zero = np.zeros_like(k1)
        orb = None if orbits is None else orbit_in_frame(orbits, tilt, len(elems))
        m = thick_linear_maps(length, zero, zero, k1, beam, delta, orb)
        return tilted(m, tilt)

    def track(self, coords: np.ndarray, beam: Beam) -> None:
        """Exact linear thick quadrupole (per-particle ``delta``), in the tilted frame."""
        self.kernel(beam)(coords)

    def kernel(self, beam: Beam, *, crab_linear: bool = False):
        """Expanded Hamiltonian ``H = (px^2+py^2)/(2P) + k1 (x^2 - y^2)/2``, linear in
        ``x, y``, solved exactly at each particle's ``delta`` (``k1/P``;
        :func:`~madcrab.elements._core.thick_body_kernel`), in the tilted frame; a drift
        when ``k1 = k1s = 0``."""
        k1, k1s, tilt = float(self.k1), float(self.k1s), float(self.tilt)
        if self.ktap:
            k1, k1s = k1 * (1 + self.ktap), k1s * (1 + self.ktap)
        if k1s:
            tilt, k1 = tilt - math.atan2(k1s, k1) / 2, math.hypot(k1, k1s)
        if k1 == 0.0:
            return drift_kernel(float(self.l), beam)
        body = thick_body_kernel(float(self.l), 0.0, 0.0, k1, beam)
        if tilt == 0.0:
            return body
        return ops_kernel(rotation_op(tilt)) + body + ops_kernel(rotation_op(-tilt))


class _ThickMultipole(MapElement):
    """A thick sextupole or octupole: a drift on the reference orbit. About an orbit,
    MAD-X's TWISS maps: a sextupole is its drift plus ``2 TE . X`` of sxbody's
    second-order terms (the thick quadrupole of the local gradient along the orbit, to
    first order in ``k2 l``); an octupole is half kick, drift, half kick (tmoct), which
    is also how it is tracked. Sextupoles are tracked with ``nslice`` (2)
    drift-kick-drift slices."""

    order: ClassVar[int] = 2
    nslice: ClassVar[int] = 2
    orbit_dependent = True
    track_is_kernel = True
    cuttable = True

    def _strengths(self):
        k = getattr(self, f"k{self.order}") * (1 + getattr(self, "ktap", 0.0))
        ks = getattr(self, f"k{self.order}s") * (1 + getattr(self, "ktap", 0.0))
        return k, ks

    def _kc(self) -> complex:
        """Complex strength ``(k + i ks) e^{-i (order+1) tilt}`` in the lab frame."""
        k, ks = self._strengths()
        return complex(k, ks) * complex(np.exp(-1j * (self.order + 1) * float(self.tilt)))

    def _kick(self, coords: np.ndarray, kl: complex) -> None:
        """Thin kick of integrated complex strength ``kl`` (lab frame)."""
        w = coords[0] + 1j * coords[2]
        f = kl * w ** self.order / math.factorial(self.order)
        coords[1] -= f.real
        coords[3] += f.imag

    @staticmethod
    def _kick_jacobians(kl: np.ndarray, w: np.ndarray, order: int) -> np.ndarray:
        """Jacobians ``(n, 6, 6)`` of thin kicks of integrated complex strengths ``kl``
        (lab frame) at ``w = x + iy``."""
        g = kl * w ** (order - 1) / math.factorial(order - 1)
        m = eye_maps(len(kl))
        m[:, 1, 0] = -g.real
        m[:, 1, 2] = g.imag
        m[:, 3, 0] = g.imag
        m[:, 3, 2] = g.real
        return m

    def track(self, coords: np.ndarray, beam: Beam) -> None:
        """``nslice`` drift-kick-drift slices (kicks ``k_n l / nslice``)."""
        self.kernel(beam)(coords)

    def kernel(self, beam: Beam, *, crab_linear: bool = False):
        """Drift-kick-drift (second-order, symplectic) with ``nslice`` slices: the
        expanded drift and the thin kick ``Delta px - i Delta py = -k_n l (x + iy)^n/n!``
        (no ``1/(1+delta)`` on the kick: ``k_n`` is normalised to ``p0``)."""
        length = float(self.l)
        kc = self._kc()
        if length == 0.0 or kc == 0:
            return drift_kernel(length, beam)
        ls = length / self.nslice
        half = drift_kernel(0.5 * ls, beam).ops
        full = drift_kernel(ls, beam).ops
        kl = kc * ls / math.factorial(self.order)
        kick = [(MKICK, (float(self.order), kl.real, kl.imag))]
        ops = list(half)
        for i in range(self.nslice):
            ops += kick + (full if i < self.nslice - 1 else half)
        return ops_kernel(*ops)


@register
class Sextupole(_ThickMultipole):
    """MAD-X SEXTUPOLE: ``k2`` [1/m^3], ``k2s``, ``tilt``."""

    keyword = "sextupole"
    order = 2
    parameters: ClassVar[dict[str, object]] = {"k2": 0.0, "k2s": 0.0, "tilt": 0.0,
                                               "ktap": 0.0}
    map_params: ClassVar[tuple[str, ...]] = ("k2", "k2s", "tilt", "ktap")
    bv_attributes: ClassVar[tuple[str, ...]] = ("k2", "k2s")

    def centre_orbit_tilt(self) -> float:
        """The sextupole's frame, ``tilt - atan2(k2s, k2) / 3`` (tmsext)."""
        k, ks = self._strengths()
        return float(skew_to_tilt(k, ks, self.tilt, 2)[1])

    def orbit_step(self, coords: np.ndarray, beam: Beam, fixed_momentum: bool = True) -> None:
        """MAD-X TWISS's orbit through a thick sextupole (``sxbody``, then ``tmtrak``,
        twiss.f90): the drift and the body's second-order terms contracted with the
        entrance orbit, ``z -> R z + T z z``, with the coefficients of :meth:`_maps`
        (``s1..s4``; :func:`~madcrab.elements._steps.sextupole_orbit_step`). The
        drift-kick-drift of :meth:`track` differs from it at third order in the orbit
        (2e-7 m in the orbit of a ring with a 25 mm orbit)."""
        ops_kernel(*self.orbit_ops(beam)[0])(coords)

    def orbit_ops(self, beam: Beam) -> tuple[list, None]:
        """:meth:`orbit_step` as one :data:`~madcrab.elements._steps.SXORBIT` operation
        (the drift, and :meth:`track` where ``l`` or the strength is 0)."""
        length = float(self.l)
        kl = self._kc() * length
        if length == 0.0 or kl == 0:
            return self.kernel(beam).ops, None
        return [(SXORBIT, [*drift_parameters(length, beam), kl.real, kl.imag])], None

    @classmethod
    def _maps(cls, elems, beam, delta, orbits):
        length, kl = batch_memo((cls, "parameters"), elems, lambda: (
            np.array([float(e.l) for e in elems]),
            np.array([e._kc() * float(e.l) for e in elems])))
        if orbits is None:
            return drift_maps(length, beam, delta)
        m = drift_maps(length, beam, delta, orbits[:, 1], orbits[:, 3])
        # sxbody's second-order terms contracted with the orbit (MAD-X's tmtrak), in
        # complex form: w = x + i y, p = px + i py, s1..s4 = (k2 l / 2) (1, l/2, l^2/6,
        # l^3/24) with the complex (tilted, skew) strength
        w = orbits[:, 0] + 1j * orbits[:, 2]
        p = orbits[:, 1] + 1j * orbits[:, 3]
        el = length / (1.0 + orbits[:, 5])
        s1 = kl / 2
        s2 = s1 * el / 2
        s3 = s2 * el / 3
        s4 = s3 * el / 4
        # rows px, py (k = 2, 4): 2*(s1 w + s2 p); rows x, y: 2*(s2 w + s3 p)
        a_p = 2 * (s1 * w + s2 * p)          # rows px, py; columns x, y
        b_p = 2 * (s2 * w + 2 * s3 * p)      # rows px, py; columns px, py
        a_x = 2 * (s2 * w + s3 * p)          # rows x, y; columns x, y
        b_x = 2 * (s3 * w + 2 * s4 * p)      # rows x, y; columns px, py
        for (ra, rb, row) in ((a_x, b_x, 0), (a_p, b_p, 1)):
            # the Cauchy-Riemann pattern of a kick derived from Re/Im of an analytic f
            m[:, row, 0] += -ra.real
            m[:, row, 2] += ra.imag
            m[:, row + 2, 0] += ra.imag
            m[:, row + 2, 2] += ra.real
            m[:, row, 1] += -rb.real
            m[:, row, 3] += rb.imag
            m[:, row + 2, 1] += rb.imag
            m[:, row + 2, 3] += rb.real
        # RE + 2 TE . X is symplectic to first order in the orbit only
        moving = np.any(orbits[:, :4] != 0.0, axis=1) & (length != 0.0)
        if np.any(moving):
            m[moving] = symplectify_first_order(m[moving])
        return m


@register
class Octupole(_ThickMultipole):
    """MAD-X OCTUPOLE: ``k3`` [1/m^4], ``k3s``, ``tilt``, ``ktap`` (the strengths times
    ``1 + ktap``, as MAD-X's tmoct)."""

    keyword = "octupole"
    order = 3
    parameters: ClassVar[dict[str, object]] = {"k3": 0.0, "k3s": 0.0, "tilt": 0.0,
                                               "ktap": 0.0}
    map_params: ClassVar[tuple[str, ...]] = ("k3", "k3s", "tilt", "ktap")
    bv_attributes: ClassVar[tuple[str, ...]] = ("k3", "k3s")

    def entrance_pieces(self, fraction: float) -> list | None:
        """tmoct's half kick at the entrance (a thin MULTIPOLE of ``k3 l / 2``), the
        drift of ``fraction`` of the length, and at ``fraction = 1`` the exit's half
        kick. At 0.5: MAD-X's tmoct with ``fcentre`` (TWISS, CENTRE)."""
        if not self.length:
            return None
        k, ks = self._strengths()
        half = 0.5 * float(self.l)
        kick = Multipole(self.name, knl=[0.0, 0.0, 0.0, k * half],
                         ksl=[0.0, 0.0, 0.0, ks * half], tilt=float(self.tilt))
        kick.bv = self.bv   # the part of a beam-direction view is one itself
        drift = Drift(self.name, l=float(self.l) * fraction)
        return [kick, drift, kick] if fraction >= 1.0 else [kick, drift]

    @classmethod
    def _maps(cls, elems, beam, delta, orbits):
        length = np.array([float(e.l) for e in elems])
        if orbits is None:
            return drift_maps(length, beam, delta)
        # tmoct about the orbit, all elements at once: kick(kl/2) drift kick(kl/2), the
        # Jacobian of each part at the orbit where it acts
        half = np.array([e._kc() for e in elems]) * length / 2
        x, px, y, py, z, d = (np.array(orbits[:, i], dtype=float) for i in range(6))
        k1 = cls._kick_jacobians(half, x + 1j * y, 3)
        f = half * (x + 1j * y) ** 3 / 6
        px = px - f.real
        py = py + f.imag
        dm = drift_maps(length, beam, d, px, py)
        x, px, y, py, z, d = drift_step(x, px, y, py, z, d, drift_parameters(length, beam))
        k2 = cls._kick_jacobians(half, x + 1j * y, 3)
        return k2 @ dm @ k1

    track_is_kernel = False   # its track is tmoct's, not the kernel's slices

    def orbit_ops(self, beam: Beam) -> tuple[list, None]:
        """:meth:`track` as operations: half kick, drift, half kick."""
        kl = self._kc() * float(self.l)
        drift = drift_kernel(float(self.l), beam).ops
        if not kl:
            return drift, None
        half = kl / 2 / math.factorial(self.order)
        kick = (MKICK, (float(self.order), half.real, half.imag))
        return [kick, *drift, kick], None

    def track(self, coords: np.ndarray, beam: Beam) -> None:
        """Half kick, drift, half kick (MAD-X's tmoct)."""
        kl = self._kc() * float(self.l)
        if kl:
            self._kick(coords, kl / 2)
        drift_track(coords, float(self.l), beam)
        if kl:
            self._kick(coords, kl / 2)


def multipole_coefficients(knl, ksl, tilt: float) -> np.ndarray:
    """Complex integrated strengths ``b_n + i a_n`` (``knl[n] + i ksl[n]``, in 1/m^n)
    rotated by MAD-X's tilt rule: order ``n`` turns by ``-(n+1) tilt`` (tmmult)."""
    knl = [float(v) for v in (knl or [])]
    ksl = [float(v) for v in (ksl or [])]
    nmax = max(len(knl), len(ksl), 1)
    c = np.zeros(nmax, dtype=complex)
    c[:len(knl)] += knl
    c[:len(ksl)] += 1j * np.array(ksl)
    if tilt:
        c = c * np.exp(-1j * (np.arange(nmax) + 1) * tilt)
    return c


@register
class Multipole(MapElement):
    """MAD-X MULTIPOLE (thin): ``knl``, ``ksl`` lists (``knl[n]`` = ``K_n L`` in 1/m^n),
    ``tilt``, ``lrad``.

    ``knl[0]``, ``ksl[0]`` bend the *reference* orbit as in MAD-X (tmmult): on momentum
    they give no kick; a particle with ``delta`` gets ``Delta px = knl[0] delta``,
    ``Delta py = -ksl[0] delta``, with the path-length terms
    ``Delta z = -knl[0] x + ksl[0] y`` (``z`` conjugate to ``delta``, so symplectic).
    With ``lrad > 0`` MAD-X adds the weak focusing ``-knl[0]^2 / lrad`` (option
    ``thin_foc``, on by default).
    Higher orders kick as ``Delta px - i Delta py = -sum (knl + i ksl)(x + i y)^n / n!``.

    ``angle`` (MAD-X 5.09's tmmult, ttmult): when nonzero it is the reference bend and
    ``knl[0]`` the field, so every particle gets the residual kick
    ``Delta px = -(knl[0] - angle)`` (turned by the tilt as ``knl[0]``), while the
    momentum and path-length terms above keep ``knl[0]``; the weak focusing becomes
    ``-angle knl[0] / lrad`` (TWISS's; MAD-X's TRACK keeps ``knl[0]^2``).

    MAD-X's TWISS moves its orbit otherwise than its TRACK (tmmult, twiss.f90), and
    :meth:`orbit_step` follows it: a tilted element's dipole kick (the residual and the
    field errors) keeps its magnitude only, along the direction of ``knl[0] + i ksl[0]``
    turned by the tilt (of ``-tilt`` without them); the orbit's path length takes
    ``Delta z = -knl[0] x - ksl[0] y`` (its map, and TRACK, ``+ ksl[0] y``).
    :meth:`track` is TRACK's (ttmult): the residual signed, turned by the tilt alone.
    Where MAD-X reads a variable it never set (an untilted ``angle`` with ``lrad`` and
    ``ksl[0]``: the vertical weak focusing ``ani dipi / lrad``, ``ani`` undefined; 5e-312
    in a line of its own, anything in a ring) madcrab takes 0.

    ``dkn0``, ``dks0`` (not MAD-X attributes of MULTIPOLE: madcrab's record of EFCOMP's
    ``DKN(0)``, ``DKS(0)`` on this node, see :mod:`~madcrab.elements.field_errors`): the
    dipole field errors, a kick ``Delta px = -dkn0``, ``Delta py = +dks0`` (turned by the
    tilt) that leaves the momentum and path-length terms and the weak focusing alone, as
    MAD-X's tmmult applies them.
    """

    track_is_kernel = True

    keyword = "multipole"
    parameters: ClassVar[dict[str, object]] = {"knl": [0.0], "ksl": [0.0], "tilt": 0.0,
                                               "ktap": 0.0, "angle": 0.0, "dkn0": 0.0,
                                               "dks0": 0.0}
    map_params: ClassVar[tuple[str, ...]] = ("knl", "ksl", "tilt", "ktap", "angle", "dkn0",
                                             "dks0")
    bv_attributes: ClassVar[tuple[str, ...]] = ("knl", "ksl", "angle", "dkn0", "dks0")
    orbit_dependent = True
    #: ``madx_chromatic`` (:data:`~madcrab.elements._core.MAP_OPTIONS`): off momentum the
    #: delta column of MAD-X's TWISS at ``deltap = delta`` (tmmult: ``RE(2,6) = knl[0] /
    #: ((1 + deltap) beta)`` in its probe's ``pt``, not the derivative of its own orbit
    #: kick ``knl[0] deltap``): ``knl[0] / (1 + delta)``, ``-ksl[0] / (1 + delta)`` in
    #: madcrab's ``px, py`` per ``delta`` (the ``z`` row alike); without it the exact
    #: ``knl[0]``, ``-ksl[0]``
    map_options: ClassVar[tuple[str, ...]] = ("madx_chromatic",)

    def _coeffs(self) -> np.ndarray:
        return multipole_coefficients(self.knl, self.ksl, float(self.tilt)) * (1 + self.ktap)

    def _residual(self) -> complex:
        """The dipole kick left where ``angle`` is not ``knl[0]``: ``(knl[0] (1 + ktap) -
        angle) exp(-i tilt)`` (0 without ``angle``), plus the field errors ``(dkn0 + i
        dks0) exp(-i tilt)``."""
        a = float(self.angle)
        err = complex(float(self.dkn0), float(self.dks0))
        if a == 0.0 and not err:
            return 0j
        k0 = float((self.knl or [0.0])[0]) * (1 + float(self.ktap)) if a else 0.0
        return (k0 - a + err) * complex(math.cos(float(self.tilt)), -math.sin(float(self.tilt)))

    def _twiss_residual(self) -> complex:
        """The dipole kick of MAD-X TWISS's orbit (tmmult), as :meth:`_residual`: kick
        ``Delta px - i Delta py = -r``. Untilted, :meth:`_residual`'s; tilted, its
        magnitude along ``knl[0] + i ksl[0]`` turned by the tilt, ``|r| c0 / |c0|``
        (``c0`` the turned dipole of :meth:`_coeffs`), or ``bv |r| exp(-i tilt)`` where
        ``knl[0] = ksl[0] = 0`` (MAD-X turns the magnitude before multiplying by the
        beam's direction ``BV``, which :meth:`seen_by` has given the strengths)."""
        r = self._residual()
        if not r or not float(self.tilt):
            return r
        c0 = complex(self._coeffs()[0])
        if c0:
            return abs(r) * c0 / abs(c0)
        t = float(self.tilt)
        return float(self.bv) * abs(r) * complex(math.cos(t), -math.sin(t))

    def _focusing(self, c0: complex, lrad: float) -> tuple[float, float]:
        """``thin_foc``'s weak focusing ``(fx, fy)`` [1/m] for ``lrad > 0``: ``b0^2 /
        lrad``, ``a0^2 / lrad``; with ``angle``, MAD-X's ``anr dipr / lrad``, ``ani dipi /
        lrad`` (tmmult): untilted ``anr = angle``, ``ani = 0``, both without the beam's
        direction (``BV``); tilted, ``angle`` along the dipole's turned direction. Written
        for the element as the beam sees it (``self.bv``, ``c0`` turned)."""
        if not lrad > 0.0:
            return 0.0, 0.0
        b0, a0 = c0.real, c0.imag
        a = float(self.angle) * float(self.bv)   # MAD-X's ANGLE, before BV
        if a == 0.0:
            return b0 * b0 / lrad, a0 * a0 / lrad
        if not float(self.tilt):
            return a * b0 / lrad, 0.0
        mag = abs(c0)
        if not mag:
            return 0.0, 0.0
        return a * b0 * b0 / (mag * lrad), a * a0 * a0 / (mag * lrad)

    def _lrad(self) -> float:
        v = self.extra.get("lrad", 0.0)
        try:
            return float(v)
        except (TypeError, ValueError):
            return 0.0

    @classmethod
    def _parameters(cls, elems) -> tuple[np.ndarray, np.ndarray]:
        """Coefficients ``(n, nmax)`` (:meth:`_coeffs`) and ``lrad`` of a batch
        (remembered within :func:`~madcrab.elements._core.fixed_parameters`)."""
        def compute():
            coeffs = [e._coeffs() for e in elems]
            c = np.zeros((len(elems), max(len(c) for c in coeffs)), dtype=complex)
            for i, ci in enumerate(coeffs):
                c[i, :len(ci)] = ci
            foc = np.array([e._focusing(complex(c[i, 0]), e._lrad())
                            for i, e in enumerate(elems)]).reshape(len(elems), 2)
            return c, foc
        return batch_memo((cls, "parameters"), elems, compute)

    @classmethod
    def _maps(cls, elems, beam, delta, orbits, madx_chromatic: bool = True):
        n = len(elems)
        c, foc = cls._parameters(elems)
        nmax = c.shape[1]
        delta = np.asarray(delta, dtype=float)
        w = np.zeros(n, dtype=complex) if orbits is None else orbits[:, 0] + 1j * orbits[:, 2]
        # gradient of the kick: d(Delta px - i Delta py)/dw = -sum_{k>=1} c_k w^(k-1)/(k-1)!
        g = np.zeros(n, dtype=complex)
        for k in range(nmax - 1, 0, -1):
            g = g * w / k + c[:, k]
        b0, a0 = c[:, 0].real, c[:, 0].imag
        if madx_chromatic and np.any(delta != 0.0):
            b0, a0 = b0 / (1.0 + delta), a0 / (1.0 + delta)
        m = eye_maps(n)
        foc_x, foc_y = foc[:, 0], foc[:, 1]
        m[:, 1, 0] = -g.real - foc_x
        m[:, 1, 2] = g.imag
        m[:, 3, 0] = g.imag
        m[:, 3, 2] = g.real - foc_y
        m[:, 1, 5] = b0
        m[:, 3, 5] = -a0
        m[:, 4, 0] = -b0
        m[:, 4, 2] = a0
        return m

    def track(self, coords: np.ndarray, beam: Beam) -> None:
        """Thin kick (see the class docstring)."""
        self.kernel(beam)(coords)

    def kernel(self, beam: Beam, *, crab_linear: bool = False):
        """The thin kick of the class docstring (exact, a symplectic map), coefficients
        evaluated once; Horner's rule in ``w = x + iy``: MAD-X's TRACK (ttmult)."""
        return ops_kernel(*self._ops(self._residual()))

    def _ops(self, residual: complex) -> list:
        """The operations of the kick with the dipole kick ``residual`` (see
        :meth:`_residual`): :data:`~madcrab.elements._steps.MULTIPOLE`, then
        :data:`~madcrab.elements._steps.KICK` where ``residual`` is not 0."""
        c = self._coeffs()
        b0, a0 = float(c[0].real), float(c[0].imag)
        fx, fy = self._focusing(complex(c[0]), self._lrad())
        p = [float(len(c)), b0, a0, fx, fy]
        for v in c[1:]:
            p += [float(v.real), float(v.imag)]
        ops = [(MULTIPOLE, p)]
        if residual:
            ops.append((KICK, (-residual.real, residual.imag)))
        return ops

    def orbit_step(self, coords: np.ndarray, beam: Beam, fixed_momentum: bool = True) -> None:
        """MAD-X TWISS's orbit through the multipole (tmmult, see the class docstring:
        its tilted dipole kick and its path length in ``y``), :meth:`orbit_ops`."""
        ops_kernel(*self.orbit_ops(beam)[0])(coords)

    def orbit_ops(self, beam: Beam) -> tuple[list, None]:
        """:meth:`orbit_step` as operations: :meth:`_ops` with
        :meth:`_twiss_residual`, and where ``ksl[0]`` turned is not 0 an affine
        :data:`~madcrab.elements._steps.MATRIX` that turns the path length's ``+a0 y``
        into tmmult's ``-a0 y`` (``z -= 2 a0 y``)."""
        ops = self._ops(self._twiss_residual())
        a0 = float(self._coeffs()[0].imag)
        if a0:
            m = np.eye(6)
            m[4, 2] = -2.0 * a0
            ops.append((MATRIX, np.concatenate([m.ravel(), np.zeros(6)])))
        return ops, None


@register
class Solenoid(MapElement):
    """MAD-X SOLENOID: ``ks`` [1/m] (``B_s / (B rho)``), ``ksi`` [rad] for a thin one.

    Map: MAD-X's tmsol0 (thick) and tmsol_th (``l = 0``: uses ``ksi`` for the rotation
    and ``ks * ksi / 4`` for the focusing, as MAD-X does). ``lrad`` is not read by the
    map: MAD-X relates ``ks``, ``ksi`` and ``lrad`` once, when a solenoid is defined
    (``ks = ksi / lrad``, or ``lrad = ksi / ks``; the MAD-X reader does it, see
    ``Interpreter._solenoid_as_defined``), and its map takes ``ks`` as it then is
    (measured in MAD-X 5.09: a later ``s, ksi = ...`` or ``s, ks := ...`` changes the
    map through ``ksi`` and ``ks`` only). Off momentum: the same map in
    ``x' = px / (1 + delta)`` with ``ks / (1 + delta)``.

    About an orbit off the axis the Jacobian of :meth:`track` has a ``delta`` column
    (the kick ``ks/(1+delta)`` times the orbit changes with ``delta``; the thin
    solenoid's ``z`` row is zero, so that Jacobian is not symplectic there). MAD-X's
    thin solenoid (tmsol_th) has no ``delta`` column: its RE is
    the rotation and focusing at the command's ``deltap`` with ``RE(1:4, 6) = 0`` and
    no second-order terms, so that its TWISS dispersion does not see them (measured in
    MAD-X 5.09: ``dy`` 3e-4 m off with a 1 cm orbit). With the map option
    ``madx_chromatic`` (the default) the thin solenoid's map is MAD-X's; without it, the
    Jacobian of :meth:`track`. The thick solenoid's map is the exact Jacobian (MAD-X's tmsol0
    feeds its second-order terms about the orbit into RE)."""

    keyword = "solenoid"
    parameters: ClassVar[dict[str, object]] = {"ks": 0.0, "ksi": 0.0, "lrad": 0.0}
    map_params: ClassVar[tuple[str, ...]] = ("ks", "ksi", "lrad")
    bv_attributes: ClassVar[tuple[str, ...]] = ("ks", "ksi")
    cuttable = True   # MAD-X's tmsol at the slice length
    #: the thick map's delta column depends on the orbit (see the class docstring)
    orbit_dependent = True
    map_options: ClassVar[tuple[str, ...]] = ("madx_chromatic",)

    @staticmethod
    def _matrices(ks, ksi, lrad, el, d) -> np.ndarray:
        """Transverse 4x4 maps ``(n, 4, 4)`` in ``(x, px, y, py)`` at momentum offset
        ``d`` (real or complex): MAD-X's tmsol0 / tmsol_th in ``x' = px/P`` with
        ``ks/P``, then ``T^-1 R T`` with ``T = diag(1, 1/P, 1, 1/P)``."""
        P = 1.0 + d
        n = np.broadcast(ks, P).size
        thick = el != 0.0
        sk = ks / 2.0 / P
        skl = sk * el
        co, si = np.cos(skl), np.sin(skl)
        with np.errstate(all="ignore"):
            sibk = np.where(np.abs(skl) < 1e-5, (1 - skl**2 / 6) * el, si / sk)
        q0 = ksi / 2.0 / P
        ct, st = np.cos(q0), np.sin(q0)
        q = -(ks / 2.0) * q0
        r = np.zeros((n, 4, 4), dtype=np.result_type(P, float))
        r[:, 0, 0] = np.where(thick, co**2, ct)
        r[:, 1, 1] = r[:, 0, 0]
        r[:, 2, 2] = r[:, 0, 0]
        r[:, 3, 3] = r[:, 0, 0]
        r[:, 0, 1] = np.where(thick, co * sibk, 0.0)
        r[:, 2, 3] = r[:, 0, 1]
        r[:, 0, 2] = np.where(thick, co * si, st)
        r[:, 1, 3] = r[:, 0, 2]
        r[:, 2, 0] = -r[:, 0, 2]
        r[:, 3, 1] = -r[:, 0, 2]
        r[:, 1, 0] = np.where(thick, -sk * co * si, q * ct)
        r[:, 3, 2] = r[:, 1, 0]
        r[:, 0, 3] = np.where(thick, si * sibk, 0.0)
        r[:, 2, 1] = -r[:, 0, 3]
        r[:, 3, 0] = np.where(thick, sk * si**2, -q * st)
        r[:, 1, 2] = -r[:, 3, 0]
        ones = np.ones_like(P * 1.0) * np.ones(n)
        t = np.stack([ones, 1 / P * ones, ones, 1 / P * ones], axis=1)
        return r * t[:, None, :] / t[:, :, None]

    @classmethod
    def _transfer(cls, coords, ks, ksi, lrad, el, beam):
        """Exit coordinates: the linear solenoid at each particle's ``delta``; ``z`` gets
        ``l (1 - beta0/beta)`` and the path length of the helix."""
        d = coords[5]
        r = cls._matrices(ks, ksi, lrad, el, d)
        xt = np.einsum("nij,jn->in", r, coords[:4])
        # the kinetic transverse momentum keeps its size along the helix, so the path
        # length term int (x'^2 + y'^2)/2 ds is l |p_kin|^2 / (2 P^2) (exact)
        p = 1.0 + d
        kinx = coords[1] + 0.5 * ks * coords[2]
        kiny = coords[3] - 0.5 * ks * coords[0]
        z = coords[4] + el * beta_slip(beam, d) - 0.5 * el * (kinx**2 + kiny**2) / p**2
        return np.concatenate([xt, z[None], d[None] + 0.0 * z[None]])

    @classmethod
    def _maps(cls, elems, beam, delta, orbits, madx_chromatic: bool = True):
        p = cls._gather(elems, ("l", "ks", "ksi", "lrad"))
        n = len(elems)
        if orbits is None:
            orbits = np.zeros((n, 6))
            orbits[:, 5] = delta
        m = complex_step_jacobian(
            lambda c: cls._transfer(c, p["ks"], p["ksi"], p["lrad"], p["l"], beam), orbits)
        thin = p["l"] == 0.0
        if madx_chromatic:
            # MAD-X's tmsol_th: no delta column about the orbit (the z row that
            # symplecticity pairs with it is zero: the thin map has no path length)
            m[thin, :4, 5] = 0.0
        elif np.any(thin):
            # the kick's delta column about an orbit, with the z row that keeps the map
            # symplectic (track has no path length)
            m[thin, 4, :4] = delta_paired_z_row(m[thin, :4, :4], m[thin, :4, 5])
        return m

    def track(self, coords: np.ndarray, beam: Beam) -> None:
        """The linear solenoid at each particle's ``delta``."""
        coords[:] = self._transfer(coords, float(self.ks), float(self.ksi),
                                   float(self.lrad), float(self.l), beam).real
