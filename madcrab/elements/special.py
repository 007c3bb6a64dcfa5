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
from ..symplectic import J6, delta_paired_z_row
from ._core import (
    CSTEP,
    MapElement,
    ThinIdentity,
    beta_ratio,
    drift_factor,
    eye_maps,
    from_madx_map,
    madx_scales,
    rotate_coords,
    rotation_maps,
)
from ._steps import SEPARATOR, ops_kernel, rotation_op, separator_functions
from .base import register
from .drift import _FieldFree, drift_maps_about, drift_track

_MATRIX: dict[str, object] = {}
for _i in range(1, 7):
    _MATRIX[f"kick{_i}"] = 0.0
    for _j in range(1, 7):
        _MATRIX[f"rm{_i}{_j}"] = 1.0 if _i == _j else 0.0
        for _k in range(1, 7):
            _MATRIX[f"tm{_i}{_j}{_k}"] = 0.0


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


def madx_affine_track(kick: np.ndarray, r: np.ndarray, coords: np.ndarray,
                      beam: Beam) -> None:
    """MAD-X's affine map ``X -> kick + R X`` in ``(x, px, y, py, t, pt)`` on particles
    ``coords`` ``(6, n)`` in madcrab's coordinates, in place, ``(t, pt)`` converted to
    first order (:func:`madx_scales`): one map, ``kick (6,)`` and ``r (6, 6)``, for all
    of them, or one per particle, ``kick (n, 6)`` and ``r (n, 6, 6)``."""
    s = madx_scales(beam.beta)
    xm = coords / s[:, None]
    if np.ndim(r) == 3:
        out = np.asarray(kick).T + np.einsum("kij,jk->ik", r, xm)
    else:
        out = np.asarray(kick)[:, None] + r @ xm
    coords[:] = out * s[:, None]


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
    map_options: ClassVar[tuple[str, ...]] = ()   # tmsep at each delta, tracked alike

    @classmethod
    def _maps(cls, elems, beam, delta, orbits):
        """MAD-X's tmsep at ``deltap``: kick ``E / (p0 c (1 + delta))`` and a map in
        ``x' = px / (1 + delta)``, carried to ``px`` by ``T^-1 R T`` with the conformal
        ``T = diag(1, 1/P, 1, 1/P, 1, 1/P)`` (keeps it symplectic). Without the
        ``1/(1 + delta)`` of the drift part LEP's 40 separators moved its ``dq1`` by
        +0.8 from MAD-X.

        About an orbit ``X`` the transverse map ``A(delta) X`` changes with ``delta``:
        its ``delta`` column gets ``b = dA/ddelta X`` (MAD-X's second-order terms, ``2 T
        X``: ``-l px / P^2`` from the drift part, the field's in ``y``), the ``z`` row the
        terms that keep the map symplectic, ``-A^T J b``, and ``d(M_z X)/ddelta``."""
        out = np.empty((len(elems), 6, 6))
        for i, e in enumerate(elems):
            d = float(delta[i]) if orbits is None else float(orbits[i, 5])
            m = e._map_at(beam, d)
            if orbits is not None and np.any(orbits[i, :4]):
                x = np.asarray(orbits[i, :4], dtype=float)
                dm = e._map_at(beam, d + 1j * CSTEP).imag / CSTEP   # dM/ddelta
                b = dm[:4, :4] @ x
                m[:4, 5] += b
                m[4, :4] += delta_paired_z_row(m[:4, :4], b)
                m[4, 5] += dm[4, :4] @ x
            out[i] = m
        return out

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
    """MAD-X MATRIX: ``rm11..rm66`` and ``kick1..kick6`` in MAD-X's
    ``(x, px, y, py, t, pt)`` (``tm`` terms are ignored: madcrab is linear here).

    Converted, not reinterpreted: ``M = S R S^-1``. MAD-X's TWISS silently changes a
    non-symplectic ``RM``; madcrab keeps it and warns with ``max |R^T J R - J|``."""

    keyword = "matrix"
    parameters: ClassVar[dict[str, object]] = dict(_MATRIX)
    map_params: ClassVar[tuple[str, ...]] = tuple(
        k for k in _MATRIX if not k.startswith("tm"))
    _warned_key: tuple | None = None

    def rm(self) -> np.ndarray:
        """The 6x6 ``RM`` as given (MAD-X coordinates)."""
        return np.array([[float(getattr(self, f"rm{i}{j}")) for j in range(1, 7)]
                         for i in range(1, 7)])

    def madx_map(self, beam: Beam, delta: float = 0.0):
        r = self.rm()
        key = tuple(r.ravel())
        if key != self._warned_key:
            self._warned_key = key
            err = matrix_symplecticity(r)
            if err > 1e-10:
                warnings.warn(f"MATRIX {self.name}: RM is not symplectic, "
                              f"max|R^T J R - J| = {err:.3g} (MAD-X's TWISS would change "
                              "it silently; madcrab uses it as given)",
                              MadcrabWarning, stacklevel=4)
        ek = np.array([float(getattr(self, f"kick{i}")) for i in range(1, 7)])
        return ek, r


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
