"""The weak-strong beam-beam element: boost, synchro-beam mapping, Bassetti-Erskine kicks.

For each weak particle (coordinates ``(x, px, y, py, z, delta)``, ``z > 0`` ahead) the
element

1. boosts into the head-on frame (Hirata, :mod:`madcrab.beambeam.boost`; ``theta_c`` is
   the HALF crossing angle);
2. meets the strong slices one by one, head first (Hirata's synchro-beam mapping): slice
   ``i`` at ``z*_i`` is met at the collision point ``S = (z* - z*_i) / 2``; the particle
   is drifted to ``S``, kicked there by the field of the slice's Gaussian (sizes
   transported from the IP to ``S``: hourglass), and drifted back, which is
   ``x -= S Fx``, ``px += Fx`` (same in y) and the energy change

       d delta = (1/2) (Gx dSig11/dS + Gy dSig33/dS)
                 + (1/2) [Fx (px + Fx/2 - px_i) + Fy (py + Fy/2 - py_i)]

   with ``F = K E(x_bar, y_bar; Sigma(S))``, ``G = K dphi/dSigma`` (see
   :func:`madcrab.fields.gaussian_field_and_size_derivatives`) and the strength
   ``K = N_i q_s q_w e / (2 pi eps0 p0c)`` (``= 2 N_i r_e / (beta0 gamma)`` for
   electrons on protons, with its sign: attractive for opposite charges);
3. boosts back.

This is the map of xfields' ``BeamBeamBiGaussian3D`` for an uncoupled strong beam
(``Sigma_13 = Sigma_14 = Sigma_23 = Sigma_24 = 0``), written independently in numpy;
tests compare the two particle by particle. Step 2 is the pure function
:func:`slice_kick`: the NumPy path applies it to arrays, the compiled engine
(:mod:`madcrab.beambeam._jit`, numba, the default when installed) to one particle at a
time over threads.

Luminosity: while kicking, the element sums the overlap ``N_i rho_i(x_bar, y_bar)`` of
every weak particle with every slice at its collision point (the soft-Gaussian
luminosity of xfields), and reports ``luminosity = f_rev * kbunch * w * sum`` [m^-2 s^-1]
with ``w = npart / n`` the weak particles per macro-particle.
"""

from __future__ import annotations

import math

import numpy as np

from ..beam import CLIGHT, EPSILON0, QELECT, Beam
from ..errors import MadcrabError
from ..fields import gaussian_field_and_size_derivatives
from .boost import boost, inverse_boost
from .strong_beam import StrongBeam

ENGINES = ("auto", "numba", "numpy")

#: Particles per block of the NumPy path (bounds the temporaries of the slice loop;
#: measured: no speed difference between 4096 and one block of 1e5 particles).
_CHUNK = 16384


class BeamBeam:
    """Weak-strong 6-D beam-beam interaction (a tracker plug-in element).

    Parameters
    ----------
    strong_beam : StrongBeam
        The rigid opposing bunch and its slices.
    theta_c : float
        HALF crossing angle [rad] (Table EIC-CDR: 25 mrad full, so 12.5e-3).
    alpha : float
        Crossing plane [rad]: 0 horizontal (default), pi/2 vertical.
    n_slices : int, optional
        Re-slice the strong beam into this many slices (default: the strong beam's own).
    revolution_frequency : float, optional
        [Hz]; with it :meth:`monitor_values` reports the luminosity in m^-2 s^-1.
        Without it the luminosity column is per crossing [m^-2].
    weak_population : float, optional
        Weak particles per bunch; default ``beam.npart`` of the tracked beam. Each
        macro-particle stands for ``weak_population / n`` of them, ``n`` the largest
        number of particles the element has been given (lost ones count as lost).
    n_bunches : int, optional
        Colliding bunch pairs; default ``beam.kbunch``.
    luminosity : bool
        Accumulate the luminosity (a few per cent of the element's time). With the kicks
        on it includes the pinch (the weak particles are focused during the crossing:
        +13% for the EIC bunches without hourglass).
    kicks : bool
        If False the particles are not changed: a pure luminosity monitor of the
        geometry (crossing, crabbing, hourglass).
    engine : {"auto", "numba", "numpy"}
        ``"numba"``: the compiled per-particle kernel (:mod:`madcrab.beambeam._jit`, the
        same pure functions as the NumPy path, equal to it to ~1e-15 relative);
        ``"numpy"``: whole-array operations (the reference); ``"auto"`` (default): numba
        when it is installed and the coordinates are NumPy arrays.
    threads : int, optional
        Threads of the compiled kernel (particles are split between them; the result
        does not depend on the number). Default: numba's setting (``NUMBA_NUM_THREADS``,
        the number of cores).

    Notes
    -----
    The element works on the alive particles of ``coords`` in place; ``beam`` gives the
    weak beam's charge and reference momentum.
    """

    def __init__(self, strong_beam: StrongBeam, theta_c: float, alpha: float = 0.0,
                 n_slices: int | None = None, revolution_frequency: float | None = None,
                 weak_population: float | None = None, n_bunches: int | None = None,
                 luminosity: bool = True, kicks: bool = True, engine: str = "auto",
                 threads: int | None = None):
        if not isinstance(strong_beam, StrongBeam):
            raise MadcrabError("BeamBeam needs a madcrab.beambeam.StrongBeam, "
                               f"got {type(strong_beam).__name__}")
        if not (abs(theta_c) < math.pi / 2):
            raise MadcrabError(f"BeamBeam: the half crossing angle theta_c = {theta_c!r} rad "
                               "must be below pi/2 in magnitude")
        if n_slices is not None and int(n_slices) != strong_beam.n_slices:
            from dataclasses import replace
            strong_beam = replace(strong_beam, n_slices=int(n_slices), sigma_x=None,
                                  sigma_y=None)  # the emittances carry the sizes
        if engine not in ENGINES:
            raise MadcrabError(f"BeamBeam: engine must be one of {ENGINES}, got {engine!r}")
        if threads is not None and not (isinstance(threads, (int, np.integer))
                                        and not isinstance(threads, bool) and threads >= 1):
            raise MadcrabError(f"BeamBeam: threads must be a positive integer, got {threads!r}")
        self.engine = engine
        self.threads = None if threads is None else int(threads)
        self.strong_beam = strong_beam
        self.theta_c = float(theta_c)
        self.alpha = float(alpha)
        self.revolution_frequency = revolution_frequency
        self.weak_population = weak_population
        self.n_bunches = n_bunches
        self.luminosity = bool(luminosity)
        self.kicks = bool(kicks)
        self._last_overlap: float | None = None
        self._sizes_star = (math.nan, math.nan)
        self._n_macro = 0
        self._last_weight: float = 0.0
        self._slices_star()

    @property
    def n_slices(self) -> int:
        return self.strong_beam.n_slices

    def _slices_star(self) -> None:
        """Slice centroids and second moments in the head-on frame (xfields' rules:
        ``x* = x + tan(phi) z``, ``z* = z / cos(phi)``, ``Sigma_12* = Sigma_12 / cos(phi)``,
        ``Sigma_22* = Sigma_22 / cos^2(phi)``; the slices have ``px = py = delta = 0``)."""
        sb = self.strong_beam
        phi = self.theta_c
        c = math.cos(phi)
        z = sb.slice_z
        x_lab = sb.slice_x_lab(phi)
        ca, sa = math.cos(self.alpha), math.sin(self.alpha)
        # A vertical crossing tilts the slice in y; the crab model acts in the crossing plane.
        crossing = x_lab + math.tan(phi) * z
        self.slice_x_star = ca * crossing
        self.slice_y_star = sa * crossing
        self.slice_z_star = z / c
        self.slice_n = sb.slice_population
        sig = sb.sigma_matrix_ip()
        self.sig11, self.sig33 = sig["Sigma_11"], sig["Sigma_33"]
        self.sig12, self.sig34 = sig["Sigma_12"] / c, sig["Sigma_34"] / c
        self.sig22, self.sig44 = sig["Sigma_22"] / c**2, sig["Sigma_44"] / c**2
        ones = np.ones(len(z))
        # one row per slice: the arguments of slice_kick after the particle's coordinates
        # (the strength k without k_unit) and the population (the compiled kernel's input)
        self._table = np.ascontiguousarray(np.column_stack([
            self.slice_x_star * ones, self.slice_y_star * ones, self.slice_z_star * ones,
            self.sig11 * ones, self.sig12 * ones, self.sig22 * ones, self.sig33 * ones,
            self.sig34 * ones, self.sig44 * ones, np.asarray(self.slice_n, float) * ones]))

    def strength(self, beam: Beam) -> float:
        """``q_s q_w e / (2 pi eps0 p0c)`` [m]: multiply by a slice's population and the
        reduced field [1/m] of :mod:`madcrab.fields` to get the kick in ``px``."""
        return (self.strong_beam.charge * beam.charge * QELECT
                / (2.0 * math.pi * EPSILON0 * beam.p0c_ev))

    def track(self, coords: np.ndarray, beam: Beam, alive: np.ndarray | None = None) -> None:
        """Apply the interaction to ``coords`` (6, n) in place (alive particles only)."""
        if coords.ndim != 2 or coords.shape[0] != 6:
            raise MadcrabError(f"BeamBeam.track needs coordinates of shape (6, n), "
                               f"got {coords.shape}")
        # macro-particles of the bunch: the most this element has seen (a tracker passes
        # only the alive particles), so that lost particles lower the luminosity
        self._n_macro = max(self._n_macro, coords.shape[1])
        n_total = self._n_macro
        if alive is None:
            part = coords
        else:
            idx = np.flatnonzero(alive)
            part = coords[:, idx]
        if part.shape[1] == 0:
            self._last_overlap = 0.0
            return
        if not self.kicks:
            part = part.copy()
        k_unit = self.strength(beam)
        overlap = 0.0
        self._moments = np.zeros(5)
        n = part.shape[1]
        if self._use_compiled(part):
            from . import _jit
            work = part if part.flags.c_contiguous else np.ascontiguousarray(part)
            overlap = _jit.crossing(work, self.theta_c, self.alpha, self._table, k_unit,
                                    self._moments, self.threads)
            if work is not part:
                part[...] = work
        else:
            for a in range(0, n, _CHUNK):
                overlap += self._kick(part[:, a:a + _CHUNK], k_unit)
        m = self._moments
        self._sizes_star = tuple(float(np.sqrt(max(m[j + 1] / m[0] - (m[j] / m[0]) ** 2, 0.0)))
                                 for j in (1, 3))
        if alive is not None and self.kicks:
            coords[:, idx] = part
        npart = self.weak_population if self.weak_population is not None else beam.npart
        self._last_overlap = overlap
        self._last_weight = (npart / n_total) if npart else 1.0 / n_total
        self._last_bunches = self.n_bunches if self.n_bunches is not None else beam.kbunch

    def _use_compiled(self, part) -> bool:
        if self.engine == "numpy" or not self.kicks:
            return False
        from . import _jit
        ok = (_jit.AVAILABLE and isinstance(part, np.ndarray) and part.dtype == np.float64)
        if self.engine == "numba" and not ok:
            raise MadcrabError("BeamBeam(engine='numba') needs numba and float64 NumPy "
                               f"coordinates (numba available: {_jit.AVAILABLE}, "
                               f"coordinates: {type(part).__name__} {part.dtype})")
        return ok

    def _kick(self, part: np.ndarray, k_unit: float) -> float:
        """Boost, synchro-beam kicks of all slices, inverse boost; returns
        ``sum_particles sum_slices N_i rho_i`` [m^-2] (0 without luminosity)."""
        boost(part, self.theta_c, self.alpha)
        x, px, y, py, z, delta = part
        self._moments += np.array([x.size, x.sum(), (x * x).sum(), y.sum(), (y * y).sum()])
        lumi = 0.0
        for i in range(self.n_slices):
            n_i = self.slice_n[i]
            if n_i == 0:
                continue
            if not self.kicks:
                s = 0.5 * (z - self.slice_z_star[i])
                sig11 = self.sig11 + s * (2.0 * self.sig12 + self.sig22 * s)
                sig33 = self.sig33 + s * (2.0 * self.sig34 + self.sig44 * s)
                xb = x + px * s - self.slice_x_star[i]
                yb = y + py * s - self.slice_y_star[i]
                sx = np.sqrt(sig11)
                sy = np.sqrt(sig33)
                lumi += n_i * float(np.sum(np.exp(-0.5 * (xb * xb / sig11 + yb * yb / sig33))
                                           / (2.0 * math.pi * sx * sy)))
                continue
            t = self._table[i]
            out = slice_kick(x, px, y, py, z, delta, t[0], t[1], t[2], t[3], t[4], t[5],
                             t[6], t[7], t[8], k_unit * n_i)
            x[:], px[:], y[:], py[:], delta[:] = out[:5]
            if self.luminosity:
                lumi += n_i * float(out[5].sum())
        inverse_boost(part, self.theta_c, self.alpha)
        return lumi

    def luminosity_per_crossing(self) -> float:
        """Luminosity of the last crossing [m^-2] (weak particles per macro-particle times
        the summed overlap)."""
        if self._last_overlap is None:
            raise MadcrabError("BeamBeam: no crossing tracked yet")
        return self._last_weight * self._last_overlap

    def monitor_values(self) -> dict[str, float]:
        """Of the last crossing: ``luminosity`` (m^-2 s^-1 with a revolution frequency,
        times the number of bunches; m^-2 per crossing without) and the weak beam's RMS
        sizes in the head-on frame before the kicks, ``sigma_x_star``, ``sigma_y_star``
        [m] (the betatron sizes: the crab tilt is boosted away)."""
        if self._last_overlap is None:
            return {}
        out = {"sigma_x_star": self._sizes_star[0], "sigma_y_star": self._sizes_star[1]}
        if self.luminosity:
            lum = self.luminosity_per_crossing()
            if self.revolution_frequency:
                lum *= self.revolution_frequency * max(int(self._last_bunches or 1), 1)
            out["luminosity"] = lum
        return out


    def to_xfields(self):
        """The same interaction as xfields' ``BeamBeamBiGaussian3D`` (the peer of the
        tests, benchmarks and examples): the same slices (populations, ``z``, accelerator
        frame centroids ``x_lab`` of :meth:`StrongBeam.slice_x_lab`, second moments at
        the IP), the same half angle ``phi = theta_c`` and crossing plane ``alpha``.
        xfields keeps the older CODATA 2014 ``e`` and ``eps0``; ``scale_strength``
        corrects its strength to madcrab's constants. The xfields element tracks
        ``xpart.Particles`` (``zeta`` = madcrab's ``z``); no luminosity.

        Raises
        ------
        MadcrabError
            If xfields is not installed.
        """
        try:
            import xfields as xf
        except ImportError as err:  # pragma: no cover - depends on the environment
            raise MadcrabError("BeamBeam.to_xfields needs xfields "
                               "(pip install xfields)") from err
        sb = self.strong_beam
        sig = sb.sigma_matrix_ip()
        x_lab = sb.slice_x_lab(self.theta_c)  # in the crossing plane
        xfields_e, xfields_eps0 = 1.60217662e-19, 8.854187817620e-12  # CODATA 2014
        return xf.BeamBeamBiGaussian3D(
            phi=self.theta_c, alpha=self.alpha, other_beam_q0=sb.charge,
            slices_other_beam_num_particles=sb.slice_population,
            slices_other_beam_zeta_center=sb.slice_z,
            slices_other_beam_x_center=math.cos(self.alpha) * x_lab,
            slices_other_beam_y_center=math.sin(self.alpha) * x_lab,
            **{f"slices_other_beam_{k}": v for k, v in sig.items()},
            scale_strength=(QELECT / EPSILON0) / (xfields_e / xfields_eps0))

def _field_g_rho(x, y, sx, sy):
    """``Ex, Ey, Gx, Gy, rho`` of :mod:`madcrab.fields` on arrays (the compiled kernel
    binds this name to the per-point :func:`madcrab.fields._field_point`)."""
    return gaussian_field_and_size_derivatives(x, y, sx, sy, with_density=True)


def slice_kick(x, px, y, py, z, delta, xs, ys, zs, s11, s12, s22, s33, s34, s44, k):
    """One slice of the synchro-beam map (module docstring, step 2), a pure function of
    arrays or scalars (the NumPy path and the compiled kernel run this source).

    ``xs, ys, zs``: the slice's centroid in the head-on frame; ``s11 .. s44``: its
    second moments at the IP (``Sigma_11, 12, 22, 33, 34, 44``); ``k = K N_i`` [m].
    Returns the new ``x, px, y, py, delta`` and the slice's normalised density at the
    collision point ``rho`` [m^-2] (``z`` does not change).
    """
    s = 0.5 * (z - zs)
    sig11 = s11 + s * (2.0 * s12 + s22 * s)
    sig33 = s33 + s * (2.0 * s34 + s44 * s)
    ds_sig11 = 2.0 * (s12 + s22 * s)
    ds_sig33 = 2.0 * (s34 + s44 * s)
    xb = x + px * s - xs
    yb = y + py * s - ys
    ex, ey, gx, gy, rho = _field_g_rho(xb, yb, np.sqrt(sig11), np.sqrt(sig33))
    fx = k * ex
    fy = k * ey
    dd = 0.5 * k * (gx * ds_sig11 + gy * ds_sig33) + 0.5 * (
        fx * (px + 0.5 * fx) + fy * (py + 0.5 * fy))
    return x - s * fx, px + fx, y - s * fy, py + fy, delta + dd, rho


def revolution_frequency(circumference: float, beam: Beam) -> float:
    """``beta0 c / C`` [Hz]."""
    if not circumference > 0:
        raise MadcrabError(f"circumference must be > 0, got {circumference!r} m")
    return beam.beta * CLIGHT / circumference
