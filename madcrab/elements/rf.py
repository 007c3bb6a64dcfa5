"""RF structures: RFCAVITY, CRABCAVITY, RFMULTIPOLE, TWCAVITY.

Units as in MAD-X: ``volt`` [MV], ``freq`` [MHz], ``lag`` [2 pi]. The RF wave number in
madcrab's ``z`` is ``k = 2 pi freq / (beta0 c)`` (``docs/physics.md``).
A thick cavity of length ``l`` is drift(l/2) - kick - drift(l/2), as in MAD-X.
"""

from __future__ import annotations

import math
import warnings
from typing import ClassVar

import numpy as np

from ..beam import CLIGHT, Beam
from ..errors import MadcrabWarning
from ._core import MapElement
from ._steps import CRABKICK, RFKICK, ops_kernel, rotation_op
from .base import Element, register
from .drift import Drift, _FieldFree, drift_kernel, drift_maps, drift_track

_RF = {"volt": 0.0, "lag": 0.0, "freq": 0.0, "harmon": 0.0}


class _RFBase(MapElement):
    """Common parts: frequency, wave number, drift halves."""

    #: ring circumference [m] used to turn ``harmon`` into a frequency when ``freq`` is 0
    #: (set by whoever knows the ring: MAD-X uses ``freq = harmon beta0 c / L``)
    circumference: float | None = None

    def freq_mhz(self, beam: Beam) -> float:
        """RF frequency [MHz]: ``harmon * f_rev`` when ``harmon > 0`` and the ring length
        is known (MAD-X's TWISS then overrides ``freq``, checked on ESRF-EBS: 352.35 MHz
        from ``harmon = 992`` against ``freq = 352.20``), else ``freq``."""
        if float(self.harmon) > 0 and self.circumference:
            return float(self.harmon) * beam.beta * CLIGHT / float(self.circumference) * 1e-6
        return float(self.freq)

    def wave_number(self, beam: Beam) -> float:
        """``k = 2 pi f / (beta0 c)`` [1/m]."""
        return 2.0 * math.pi * self.freq_mhz(beam) * 1e6 / (beam.beta * CLIGHT)

    def amplitude(self, beam: Beam) -> float:
        """``V / (p0 c)``: the voltage [V] over the reference momentum [eV] (no charge
        sign, as in MAD-X)."""
        return float(self.volt) * 1e6 / beam.p0c_ev

    def _apply_bv(self, bv: float) -> None:
        """``BEAM, BV = -1``: the RF phase sees ``-z`` (MAD-X 5.09's TWISS orbit and
        maps of an RFCAVITY equal those of ``lag -> 0.5 - lag`` at the same VOLT; a
        CRABCAVITY has its own rule, :meth:`CrabCavity._apply_bv`)."""
        super()._apply_bv(bv)
        if bv == -1.0:
            self.lag = 0.5 - float(self.lag)

    def _kick_jacobian(self, beam: Beam, orbit: np.ndarray) -> np.ndarray:
        """Jacobian of the thin kick at ``orbit`` (6,)."""
        raise NotImplementedError

    def _kick(self, coords: np.ndarray, beam: Beam) -> None:
        raise NotImplementedError

    @classmethod
    def _maps(cls, elems, beam, delta, orbits):
        """drift(l/2) - kick - drift(l/2), each linearised about the orbit where it acts
        (the kick changes ``delta`` and ``px`` of the orbit seen by the second drift)."""
        out = np.empty((len(elems), 6, 6))
        for i, e in enumerate(elems):
            c = np.zeros((6, 1))
            if orbits is None:
                c[5, 0] = delta[i]
            else:
                c[:, 0] = orbits[i]
            half = np.array([0.5 * float(e.l)])
            d1 = drift_maps(half, beam, c[5], c[1], c[3])[0]
            drift_track(c, float(half[0]), beam)
            k = e._kick_jacobian(beam, c[:, 0]) if float(e.volt) else np.eye(6)
            if float(e.volt):
                e._kick(c, beam)
            d2 = drift_maps(half, beam, c[5], c[1], c[3])[0]
            out[i] = d2 @ k @ d1
        return out


@register
class RFCavity(_RFBase):
    """MAD-X RFCAVITY: ``volt`` [MV], ``lag`` [2 pi], ``freq`` [MHz] (or ``harmon``).

    Kick (MAD-X's tmrf, ``Delta pt = (V/p0c) sin(2 pi lag - k_t t)``) in madcrab's
    coordinates: ``Delta delta = V / (beta0 p0 c) sin(2 pi lag - k z)``; first order
    in the energy change, so that the map is symplectic in ``(z, delta)``. ``lag = 0.5``
    is the stable phase above transition (no radiation)."""

    keyword = "rfcavity"
    track_is_kernel = True
    parameters: ClassVar[dict[str, object]] = {
        **_RF, "n_bessel": 0.0, "no_cavity_totalpath": False, "noise": 0.0,
        "shunt": 0.0, "tfill": 0.0, "betrf": 0.0, "pg": 0.0, "ktap": 0.0}
    # circumference: the frequency follows HARMON and the ring length (set by the interpreter)
    map_params: ClassVar[tuple[str, ...]] = ("volt", "lag", "freq", "harmon", "circumference")
    orbit_dependent = True

    @property
    def is_active_cavity(self) -> bool:
        return float(self.volt) != 0.0

    @property
    def kicks_reference(self) -> bool:
        return self.is_active_cavity and abs(math.sin(2.0 * math.pi * float(self.lag))) > 1e-9

    def entrance_pieces(self, fraction: float) -> list[Element] | None:
        """A thick cavity up to ``fraction`` of its length: the drift before the kick,
        from the middle on the kick (a thin copy) and the drift after it. At 0.5 the
        kick is in: MAD-X's tmrf with ``fcentre`` (TWISS, CENTRE's ``pt`` has the
        energy gain, the second drift dropped)."""
        if not self.length:
            return None
        el = float(self.l)
        if fraction < 0.5:
            return [Drift(self.name, l=el * fraction)]
        pieces = [Drift(self.name, l=0.5 * el), self._part(l=0.0)]
        if fraction > 0.5:
            pieces.append(Drift(self.name, l=el * (fraction - 0.5)))
        return pieces

    def energy_kick(self, z: np.ndarray | float, beam: Beam) -> np.ndarray | float:
        """``Delta delta`` of a particle at ``z`` [m]."""
        a = self.amplitude(beam) / beam.beta
        return a * np.sin(2.0 * math.pi * float(self.lag) - self.wave_number(beam) * z)

    def _kick_jacobian(self, beam: Beam, orbit: np.ndarray) -> np.ndarray:
        k = self.wave_number(beam)
        a = self.amplitude(beam) / beam.beta
        m = np.eye(6)
        m[5, 4] = -a * k * math.cos(2.0 * math.pi * float(self.lag) - k * float(orbit[4]))
        return m

    def _kick(self, coords: np.ndarray, beam: Beam) -> None:
        coords[5] += self.energy_kick(coords[4], beam)

    def track(self, coords: np.ndarray, beam: Beam) -> None:
        """Drift(l/2), energy kick, drift(l/2)."""
        self.kernel(beam)(coords)

    def kick_kernel(self, beam: Beam, *, crab_linear: bool = False):
        """The thin sinusoidal energy kick alone, ``Delta delta = V/(beta0 p0 c)
        sin(2 pi lag - k z)`` (a symplectic map of ``(z, delta)``), or None at
        ``volt = 0``."""
        if not float(self.volt):
            return None
        a = self.amplitude(beam) / beam.beta
        k = self.wave_number(beam)
        ph = 2.0 * math.pi * float(self.lag)
        return ops_kernel((RFKICK, (a, ph, k)))

    def kernel(self, beam: Beam, *, crab_linear: bool = False):
        """Drift(l/2) - thin sinusoidal energy kick - drift(l/2) (expanded drifts)."""
        return _cavity_kernel(self, beam, crab_linear)


def _cavity_kernel(e: _RFBase, beam: Beam, crab_linear: bool):
    """drift(l/2), ``e.kick_kernel``, drift(l/2) as one kernel."""
    half = 0.5 * float(e.l)
    kick = e.kick_kernel(beam, crab_linear=crab_linear)
    if kick is None:
        return drift_kernel(2 * half, beam)
    if not half:
        return kick
    drift = drift_kernel(half, beam)
    return drift + kick + drift


@register
class CrabCavity(_RFBase):
    """MAD-X CRABCAVITY: ``volt`` [MV], ``freq`` [MHz], ``lag`` [2 pi], ``tilt``.

    Kick: paper Eq. (1) pxpz with ``docs/physics.md``'s mapping,
    ``Delta px = -lambda sin(k_c z + phi_c) / k_c``,
    ``Delta delta = -lambda cos(k_c z + phi_c) x``, with ``k_c = 2 pi freq / (beta0 c)``,
    ``lambda = k_c V / (p0 c)`` and ``phi_c = -2 pi lag`` (MAD-X's tmcrab:
    ``Delta px = (V/p0c) sin(2 pi lag - k t)``). ``tilt`` turns the kick plane.
    MAD-X ignores ``harmon`` on a crab cavity (its frequency is then 0: a constant kick
    ``(V/p0c) sin(2 pi lag)``); madcrab does the same and warns.

    Set :attr:`linear` to ``True`` to track the kick linearised about ``z = x = 0``
    (the map of :meth:`linear_map`).
    """

    keyword = "crabcavity"
    track_is_kernel = True
    parameters: ClassVar[dict[str, object]] = {
        **_RF, "tilt": 0.0, "rv1": 0.0, "rv2": 0.0, "rv3": 0.0, "rv4": 0.0, "rph1": 0.0,
        "rph2": 0.0, "lagf": 0.0, "n_bessel": 0.0, "no_cavity_totalpath": False}
    map_params: ClassVar[tuple[str, ...]] = ("volt", "lag", "freq", "tilt", "linear")
    orbit_dependent = True
    #: track the linearised kick instead of the sinusoidal one
    linear: bool = False

    def _apply_bv(self, bv: float) -> None:
        """``BEAM, BV = -1`` as MAD-X 5.09's TWISS: the crab cavity at ``lag -> -lag``
        and ``tilt -> -tilt``, the same VOLT (the kick seen through ``x, z``
        reversed; measured: orbits within 1e-14 at any lag, tilt and entrance ``x,
        t``, where the RF cavity's ``0.5 - lag`` turned the kick's sign)."""
        Element._apply_bv(self, bv)
        if bv == -1.0:
            self.lag = -float(self.lag)
            self.tilt = -float(self.tilt)

    def __init__(self, name: str, keyword: str | None = None, parent: str | None = None,
                 **params: object):
        super().__init__(name, keyword=keyword, parent=parent, **params)
        if float(self.harmon) and not float(self.freq):
            warnings.warn(
                f"{self.name}: MAD-X ignores HARMON on a CRABCAVITY; with FREQ = 0 the "
                "cavity gives no crab kick (only a constant kick (V/pc) sin(2 pi lag))",
                MadcrabWarning, stacklevel=2)

    is_crab_cavity = True

    @property
    def is_active_crab_cavity(self) -> bool:
        return float(self.volt) != 0.0

    entrance_pieces = RFCavity.entrance_pieces

    def centre_pieces(self) -> list[Element] | None:
        """MAD-X's TWISS, CENTRE calls tmcrab with the slice length ``l/2`` as the
        cavity's length (tmcrab has no ``fcentre``): a crab cavity of half the length,
        drift ``l/4``, the whole kick, drift ``l/4``."""
        if not self.length:
            return None
        quarter = Drift(self.name, l=0.25 * float(self.l))
        return [quarter, self._part(l=0.0), quarter]

    def freq_mhz(self, beam: Beam) -> float:
        """``freq`` [MHz]; ``harmon`` is ignored, as in MAD-X."""
        return float(self.freq)

    def kick_strength(self, beam: Beam) -> tuple[float, float, float]:
        """``(lambda [1/m], k_c [1/m], phi_c [rad])`` of paper Eq. (1) pxpz:
        ``lambda = k_c V / (p0 c)``, ``k_c = 2 pi f / (beta0 c)``, ``phi_c = -2 pi lag``."""
        k = self.wave_number(beam)
        return k * self.amplitude(beam), k, -2.0 * math.pi * float(self.lag)

    def _kick_jacobian(self, beam: Beam, orbit: np.ndarray) -> np.ndarray:
        a = self.amplitude(beam)
        k = self.wave_number(beam)
        t = float(self.tilt)
        x0 = float(orbit[0]) * math.cos(t) + float(orbit[2]) * math.sin(t)
        ph = 2.0 * math.pi * float(self.lag) - k * float(orbit[4])
        m = np.eye(6)
        if self.linear:
            ph = 2.0 * math.pi * float(self.lag)
            m[1, 4] = -a * k * math.cos(ph)
            m[5, 0] = -a * k * math.cos(ph)
        else:
            m[1, 4] = -a * k * math.cos(ph)
            m[5, 0] = -a * k * math.cos(ph)
            m[5, 4] = -a * k * k * math.sin(ph) * x0
        if t:
            from ._core import rotation_maps
            r = rotation_maps(np.array([t]))[0]
            rinv = rotation_maps(np.array([-t]))[0]
            m = rinv @ m @ r
        return m

    def _kick(self, coords: np.ndarray, beam: Beam) -> None:
        self.kick_kernel(beam, crab_linear=self.linear)(coords)

    def kick_kernel(self, beam: Beam, *, crab_linear: bool = False):
        """The thin crab kick of paper Eq. pxpz (sinusoidal),
        ``Delta px = -lambda sin(k_c z + phi_c) / k_c``,
        ``Delta delta = -lambda cos(k_c z + phi_c) x`` (a symplectic map: the kick of
        the potential ``-lambda x sin(k_c z + phi_c) / k_c``), in the frame turned by
        ``tilt``; with ``crab_linear`` its linearisation about ``z = x = 0``. None at
        ``volt = 0``."""
        if not float(self.volt):
            return None
        lam, k, phi = self.kick_strength(beam)
        a = self.amplitude(beam)
        t = float(self.tilt)
        c0, s0 = math.cos(phi), math.sin(phi)
        kick = ops_kernel((CRABKICK, (lam, k, phi, a, 1.0 if crab_linear else 0.0, c0, s0)))
        if not t:
            return kick
        return ops_kernel(rotation_op(t)) + kick + ops_kernel(rotation_op(-t))

    def track(self, coords: np.ndarray, beam: Beam) -> None:
        """Drift(l/2), crab kick (paper Eq. 1), drift(l/2); linearised when
        :attr:`linear` is set."""
        self.kernel(beam, crab_linear=self.linear)(coords)

    def kernel(self, beam: Beam, *, crab_linear: bool = False):
        """Drift(l/2) - thin crab kick (:meth:`kick_kernel`) - drift(l/2) (expanded
        drifts); ``crab_linear`` (or :attr:`linear`) tracks the linearised kick."""
        return _cavity_kernel(self, beam, crab_linear or self.linear)


@register
class RFMultipole(_RFBase):
    """MAD-X RFMULTIPOLE (thin): ``volt``, ``lag``, ``freq``, ``knl``, ``ksl``, ``pnl``,
    ``psl`` [2 pi], ``tilt`` (MAD-X's tmrfmult, in madcrab's coordinates)."""

    keyword = "rfmultipole"
    parameters: ClassVar[dict[str, object]] = {
        **_RF, "tilt": 0.0, "knl": [0.0], "ksl": [0.0], "pnl": [0.0], "psl": [0.0]}
    map_params: ClassVar[tuple[str, ...]] = ("volt", "lag", "freq", "tilt", "knl", "ksl",
                                             "pnl", "psl")
    orbit_dependent = True

    @property
    def kicks_momentum(self) -> bool:
        """An accelerating ``volt`` or any ``knl``, ``ksl`` (their time dependence kicks
        ``pt``)."""
        return float(self.volt) != 0.0 or any(
            float(v) != 0.0 for v in [*(self.knl or []), *(self.ksl or [])])

    def _apply_bv(self, bv: float) -> None:
        """``BEAM, BV = -1`` as MAD-X 5.09's tmrfmult: the map of ``-VOLT``, ``-KNL``,
        ``-KSL`` seen through ``P = diag(-1, 1, 1, -1, -1, 1)`` (``x, py, z`` reversed).
        That is the element with ``knl[n] -> (-1)^(n+1) knl[n]`` (a normal quadrupole
        keeps its sign, unlike a magnet's), ``ksl[n] -> (-1)^n ksl[n]``, ``pnl, psl,
        lag, tilt -> -pnl, -psl, -lag, -tilt`` and the same VOLT (not the cavities'
        ``0.5 - lag``; the tilt measured: a 0.3 rad tilt left the orbit 5.7e-4 off
        unturned)."""
        Element._apply_bv(self, bv)
        if bv == -1.0:
            self.knl = [(-1.0) ** (n + 1) * float(v) for n, v in enumerate(self.knl or [])]
            self.ksl = [(-1.0) ** n * float(v) for n, v in enumerate(self.ksl or [])]
            self.pnl = [-float(v) for v in (self.pnl or [])]
            self.psl = [-float(v) for v in (self.psl or [])]
            self.lag = -float(self.lag)
            self.tilt = -float(self.tilt)

    def _fields(self, k: float, z: float):
        """Complex cos- and sin-fields ``(fc, fs)`` per order at ``z``, tilted."""
        knl = [float(v) for v in (self.knl or [])]
        ksl = [float(v) for v in (self.ksl or [])]
        pnl = [float(v) for v in (self.pnl or [])]
        psl = [float(v) for v in (self.psl or [])]
        nmax = max(len(knl), len(ksl), 1)

        def get(lst, i):
            return lst[i] if i < len(lst) else 0.0
        fc = np.zeros(nmax, dtype=complex)
        fs = np.zeros(nmax, dtype=complex)
        for i in range(nmax):
            an = 2 * math.pi * get(pnl, i) - k * z
            sn = 2 * math.pi * get(psl, i) - k * z
            fc[i] = get(knl, i) * math.cos(an) + 1j * get(ksl, i) * math.cos(sn)
            fs[i] = get(knl, i) * math.sin(an) + 1j * get(ksl, i) * math.sin(sn)
        t = float(self.tilt)
        if t:
            rot = np.exp(-1j * (np.arange(nmax) + 1) * t)
            fc, fs = fc * rot, fs * rot
        return fc, fs

    @staticmethod
    def _series(f: np.ndarray, w: complex, shift: int) -> complex:
        """``sum_i f_i w^(i+shift) / (i+shift)!`` over ``i + shift >= 0``."""
        out = 0j
        for i, fi in enumerate(f):
            m = i + shift
            if m >= 0:
                out += fi * w**m / math.factorial(m)
        return out

    def _linear(self, beam: Beam, x: float, y: float, z: float) -> np.ndarray:
        k = self.wave_number(beam)
        a = self.amplitude(beam) / beam.beta
        fc, fs = self._fields(k, z)
        w = complex(x, y)
        cm1 = self._series(fc, w, -1)
        sp0 = self._series(fs, w, 0)
        cp1 = self._series(fc, w, 1)
        ph = 2 * math.pi * float(self.lag) - k * z
        m = np.eye(6)
        m[1, 0] = -cm1.real
        m[1, 2] = cm1.imag
        m[1, 4] = -k * sp0.real
        m[3, 0] = cm1.imag
        m[3, 2] = cm1.real
        m[3, 4] = k * sp0.imag
        m[5, 0] = m[1, 4]
        m[5, 2] = m[3, 4]
        m[5, 4] = -k * a * math.cos(ph) + k * k * cp1.real
        return m

    @classmethod
    def _maps(cls, elems, beam, delta, orbits):
        out = np.empty((len(elems), 6, 6))
        for i, e in enumerate(elems):
            o = np.zeros(6) if orbits is None else orbits[i]
            out[i] = e._linear(beam, float(o[0]), float(o[2]), float(o[4]))
        return out

    def track(self, coords: np.ndarray, beam: Beam) -> None:
        """Thin RF-multipole kick (particle by particle)."""
        k = self.wave_number(beam)
        a = self.amplitude(beam) / beam.beta
        for j in range(coords.shape[1]):
            x, y, z = coords[0, j], coords[2, j], coords[4, j]
            fc, fs = self._fields(k, z)
            w = complex(x, y)
            cp0 = self._series(fc, w, 0)
            sp1 = self._series(fs, w, 1)
            coords[1, j] -= cp0.real
            coords[3, j] += cp0.imag
            coords[5, j] += a * math.sin(2 * math.pi * float(self.lag) - k * z) - k * sp1.real


@register
class TWCavity(_FieldFree, _RFBase):
    """MAD-X TWCAVITY: MAD-X's TWISS treats it as a drift; so does madcrab (with a
    warning when ``volt`` is not zero)."""

    keyword = "twcavity"
    parameters: ClassVar[dict[str, object]] = {**_RF, "psi": 0.0, "delta_lag": 0.0}
    orbit_dependent = True

    def __init__(self, name: str, keyword: str | None = None, parent: str | None = None,
                 **params: object):
        super().__init__(name, keyword=keyword, parent=parent, **params)
        if float(self.volt):
            warnings.warn(f"{self.name}: TWCAVITY is treated as a drift (as MAD-X's TWISS)",
                          MadcrabWarning, stacklevel=2)


