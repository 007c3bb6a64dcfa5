"""The electric field of a 2-D Gaussian charge distribution (ground floor).

The charge density (unit total charge per unit length) is

    rho(x, y) = exp(-x^2 / (2 sigma_x^2) - y^2 / (2 sigma_y^2)) / (2 pi sigma_x sigma_y)

and the functions here return the *reduced* field ``(Ex, Ey)`` defined by

    E_SI(x, y) = lambda / (2 pi eps0) * (Ex, Ey)

for a line charge density ``lambda`` [C/m]. So ``(Ex, Ey)`` has units 1/m and tends to
``(x, y) / r^2`` far from the beam (a line charge of unit strength); the factor
``lambda / (2 pi eps0)`` (or, for a beam-beam kick, ``2 N r_e / gamma`` and friends) is
left to the caller.

Equivalently, in the integral representation used for the checks (valid for any sizes):

    Ex = x * int_0^inf exp(-x^2/(2 sx^2 + q) - y^2/(2 sy^2 + q))
                       / ((2 sx^2 + q)^(3/2) (2 sy^2 + q)^(1/2)) dq

and the same for ``Ey`` with ``x <-> y``, ``sx <-> sy``.

Three regimes are used (all vectorised, all inputs broadcast against each other):

* ``sigma_x > sigma_y`` (flat): the Bassetti-Erskine formula with the Faddeeva function
  ``w(z) = exp(-z^2) erfc(-i z)`` (:func:`faddeeva_w`: Weideman's rational approximation,
  equal to :func:`scipy.special.wofz` to 3e-14 relative, and compilable per point); M.
  Bassetti and G. A. Erskine, CERN-ISR-TH/80-06 (1980);
* ``sigma_y > sigma_x``: the same formula with the axes swapped;
* nearly round, ``|sigma_x^2 - sigma_y^2| <= ROUND_THRESHOLD * (sigma_x^2 + sigma_y^2)``:
  the round-beam field of ``Sigma = (sigma_x^2 + sigma_y^2) / 2`` plus its first- and
  second-order corrections in ``d = (sigma_x^2 - sigma_y^2) / 2``. The neglected term is
  ``O((d / Sigma)^3)`` (a few 1e-10 relative at the threshold), so the switch is
  continuous to that level, and the Bassetti-Erskine cancellation (``1 / sqrt(d)``)
  never enters.

Everything is finite at ``r -> 0`` (the field vanishes linearly there).
"""

from __future__ import annotations

import math

import numpy as np

from madcrab.errors import MadcrabError

__all__ = ["ROUND_THRESHOLD", "faddeeva_w", "gaussian_field",
           "gaussian_field_and_size_derivatives"]

#: Relative asymmetry ``|sx^2 - sy^2| / (sx^2 + sy^2)`` below which the nearly-round
#: expansion replaces Bassetti-Erskine.
ROUND_THRESHOLD = 1e-3

_SQRT_PI = np.sqrt(np.pi)

# R^2 = (x/sx)^2 + (y/sy)^2 below which the flat field is its Taylor series to third
# order (see _flat_fields). Measured against the q-integral: the series' neglected fifth
# order ~4e-2 R^4 relative (3e-12 at the edge R = 3e-3); Bassetti-Erskine, a difference
# of two Faddeeva values near 1, loses ~5e-14 / R relative (2.5e-11 at the edge for the
# roundest flat beam, asymmetry 1e-3; 6e-9 at R = 1e-5, where the linear term ended
# before). The edge is where the two are about equal.
_CORE_R2 = 1e-5

# Series of g_k(s) = int_0^1 v^k exp(-s v) dv for s < 1 (alternating, terms <= 1; the
# truncation error after 22 terms is below 1/22! ~ 1e-21).
_N_SERIES = 22
_FACT = np.cumprod(np.r_[1.0, np.arange(1, _N_SERIES, dtype=float)])


def _weideman_coefficients(n: int) -> tuple[np.ndarray, float]:
    """Coefficients of Weideman's approximation of order ``n`` (SIAM J. Numer. Anal. 31
    (1994) 1497, his Eq. (38)-(39)): ``a`` (highest power first) and ``L``."""
    m = 2 * n
    k = np.arange(-m + 1, m)
    big_l = math.sqrt(n / math.sqrt(2.0))
    t = big_l * np.tan(k * np.pi / (2 * m))
    f = np.concatenate([[0.0], np.exp(-t * t) * (big_l * big_l + t * t)])
    a = np.real(np.fft.fft(np.fft.fftshift(f))) / (2 * m)
    return np.flipud(a[1:n + 1]).copy(), big_l


_W_N = 40
_W_A, _W_L = _weideman_coefficients(_W_N)
#: ``_W_A`` as four interleaved polynomials in ``Z^4``: ``p(Z) = (q0 + Z q1) + Z^2 (q2 +
#: Z q3)``, ``q_r(W) = sum_t c_(4t+r) W^t`` (``c_k`` the coefficient of ``Z^k``); row
#: ``i`` of ``_W_Q`` holds the coefficients of ``W^(9-i)``. Four independent Horner
#: chains of 10 terms instead of one of 40: a compiled per-point evaluation is bound by
#: the latency of the chain, so this is ~2.5x faster there, and equal to the single
#: chain to rounding (|Z| <= 1 in the upper half plane).
_W_Q = np.ascontiguousarray(_W_A[::-1].reshape(_W_N // 4, 4)[::-1])


def _weideman(u, v):
    """Weideman's rational approximation of ``w(u + i v)`` (``v >= 0``): a pure function
    of arithmetic only, applied to arrays by :func:`faddeeva_w` and compiled per point
    (numba) by :mod:`madcrab.beambeam._jit`. With ``a = L + v``,
    ``1 / (L - i z) = (a + i u) / (a^2 + u^2)`` (one real division instead of a complex
    one) and ``Z = (L - v + i u) / (L - i z)``."""
    a = _W_L + v
    inv = (a + 1j * u) * (1.0 / (a * a + u * u))
    big_z = ((_W_L - v) + 1j * u) * inv
    z2 = big_z * big_z
    z4 = z2 * z2
    q0 = z4 * 0.0 + _W_Q[0, 0]
    q1 = z4 * 0.0 + _W_Q[0, 1]
    q2 = z4 * 0.0 + _W_Q[0, 2]
    q3 = z4 * 0.0 + _W_Q[0, 3]
    for i in range(1, _W_N // 4):  # Horner in Z^4, four chains (in place on arrays)
        q0 *= z4
        q0 += _W_Q[i, 0]
        q1 *= z4
        q1 += _W_Q[i, 1]
        q2 *= z4
        q2 += _W_Q[i, 2]
        q3 *= z4
        q3 += _W_Q[i, 3]
    p = q0 + big_z * q1 + z2 * (q2 + big_z * q3)
    return (2.0 * p) * (inv * inv) + (1.0 / _SQRT_PI) * inv


def faddeeva_w(z) -> np.ndarray:
    """Faddeeva function ``w(z) = exp(-z^2) erfc(-i z)`` for ``Im z >= 0``.

    Weideman's rational approximation of order 40,
    ``w(z) = 2 p(Z) / (L - i z)^2 + 1 / (sqrt(pi) (L - i z))``, ``Z = (L + i z) / (L - i z)``,
    ``p`` a polynomial of degree 39 (Horner in ``Z^4`` on four interleaved chains, in
    place). Measured against
    :func:`scipy.special.wofz`: below 3e-14 relative over the upper half plane (tests
    sample it); on numpy arrays as fast as ``wofz`` (measured ~190 ns per point for
    both), compiled per point by numba 55 ns.

    Raises
    ------
    MadcrabError
        For ``Im z < 0`` (not needed by Bassetti-Erskine, which works in the first
        quadrant; use :func:`scipy.special.wofz` there).
    """
    z = np.asarray(z, dtype=complex)
    if np.any(z.imag < 0):
        raise MadcrabError("faddeeva_w is for Im z >= 0; got Im z = "
                           f"{float(z.imag.min()):g}")
    return _weideman(z.real, z.imag)


# The functions below up to _fields are pure: arithmetic, np.sqrt/exp/abs/copysign and
# the helpers _where and _g, so that the same source runs on arrays (here) and, compiled
# by numba with scalar helpers, per particle (madcrab.beambeam._jit).

def _where(cond, a, b):
    """``a`` where ``cond`` else ``b`` (arrays; the compiled twin is a scalar ``if``)."""
    return np.where(cond, a, b)


def _g(k: int, s):
    """``g_k(s) = int_0^1 v^k exp(-s v) dv = gamma(k+1, s) / s^(k+1)`` for ``s >= 0``.

    Power series for ``s < 1`` (no cancellation, exact at ``s = 0``); otherwise the
    closed form of the integer-order incomplete gamma function,
    ``k! / s^(k+1) (1 - exp(-s) sum_{j<=k} s^j / j!)`` (it loses at most 3 digits, at
    ``s = 1`` for ``k = 5``; ``g_k`` with ``k >= 1`` enters multiplied by the
    asymmetry ``d / Sigma <= 1e-3``).
    """
    acc = s * 0.0
    for n in range(_N_SERIES - 1, -1, -1):  # Horner in (-s)
        acc = acc * (-s) + 1.0 / (_FACT[n] * (n + k + 1))
    big = s >= 1.0
    sl = _where(big, s, 1.0)
    term = sl * 0.0 + 1.0
    tail = term
    for j in range(1, k + 1):
        term = term * sl / j
        tail = tail + term
    closed = _FACT[k] / sl ** (k + 1) * (1.0 - np.exp(-sl) * tail)
    return _where(big, closed, acc)


def _is_round(sx2, sy2):
    """The nearly-round regime: ``|sx^2 - sy^2| <= ROUND_THRESHOLD (sx^2 + sy^2)``."""
    return np.abs(sx2 - sy2) <= ROUND_THRESHOLD * (sx2 + sy2)


def _field_nearly_round(x, y, sx2, sy2):
    """Round field of ``Sigma`` plus the first two orders in ``d``.

    Writing ``2 sx^2 = 2 Sigma + 2d``, ``2 sy^2 = 2 Sigma - 2d`` in the integral
    representation of the module docstring and ``u = 1 / (2 Sigma + q)``, the integrand of
    ``Ex / x`` is ``exp(L)`` with ``dL/dd = A u^2 - 2u``, ``d2L/dd2 = 8 u^2 - 8 r^2 u^3``
    (``A = 2 (x^2 - y^2)``) at ``d = 0``; for ``Ey / y``: ``dL/dd = A u^2 + 2u``, same
    second derivative. With ``U = 1 / (2 Sigma)``, ``s = r^2 U`` and
    ``int_0^U u^k exp(-r^2 u) du = U^(k+1) g_k(s)``:

    ``P = Ex / x = U g0 + d (A U^3 g2 - 2 U^2 g1)
                   + d^2 / 2 (A^2 U^5 g4 - (4A + 8 r^2) U^4 g3 + 12 U^3 g2)``,
    ``Q = Ey / y = U g0 + d (A U^3 g2 + 2 U^2 g1)
                   + d^2 / 2 (A^2 U^5 g4 + (4A - 8 r^2) U^4 g3 + 12 U^3 g2)``.

    The neglected third order is ``O((d / Sigma)^3)``: a few 1e-10 relative for
    ``|d| / Sigma <= ROUND_THRESHOLD`` (measured: 3e-10 at the threshold).

    Returns ``Ex, Ey, Gx, Gy`` with ``Gx = (P + x dP/dx) / 2``, ``Gy = (Q + y dQ/dy) / 2``
    (see :func:`gaussian_field_and_size_derivatives`), using ``dg_k/ds = -g_(k+1)``:
    ``dP/dx = 2x [-U^2 g1 + d (4 U^3 g2 - A U^4 g3)
                  + d^2/2 ((8A + 8 r^2) U^5 g4 - A^2 U^6 g5 - 28 U^4 g3)]``,
    ``dQ/dy = 2y [-U^2 g1 + d (-4 U^3 g2 - A U^4 g3)
                  + d^2/2 ((8 r^2 - 8A) U^5 g4 - A^2 U^6 g5 - 28 U^4 g3)]``.
    """
    sig = 0.5 * (sx2 + sy2)
    d = 0.5 * (sx2 - sy2)
    u = 0.5 / sig
    r2 = x * x + y * y
    s = r2 * u
    g0 = _g(0, s)
    g1 = _g(1, s)
    g2 = _g(2, s)
    g3 = _g(3, s)
    g4 = _g(4, s)
    g5 = _g(5, s)
    a = 2.0 * (x * x - y * y)
    u2 = u * u
    u3 = u2 * u
    u4 = u2 * u2
    base = u * g0
    first_a = a * u3 * g2
    first_i = 2.0 * u2 * g1
    second_c = a * a * u4 * u * g4 + 12.0 * u3 * g2
    second_a = 4.0 * a * u4 * g3
    second_r = 8.0 * r2 * u4 * g3
    half_d2 = 0.5 * d * d
    p = base + d * (first_a - first_i) + half_d2 * (second_c - second_a - second_r)
    q = base + d * (first_a + first_i) + half_d2 * (second_c + second_a - second_r)
    common = -u2 * g1
    c2 = -a * a * u4 * u2 * g5 - 28.0 * u4 * g3
    dp = 2.0 * (common + d * (4.0 * u3 * g2 - a * u4 * g3)
                + half_d2 * ((8.0 * a + 8.0 * r2) * u4 * u * g4 + c2))
    dq = 2.0 * (common + d * (-4.0 * u3 * g2 - a * u4 * g3)
                + half_d2 * ((8.0 * r2 - 8.0 * a) * u4 * u * g4 + c2))
    return x * p, y * q, 0.5 * (p + x * x * dp), 0.5 * (q + y * y * dq)


def _field_bassetti_erskine(x, y, sx, sy):
    """Bassetti-Erskine for ``sx > sy`` (any signs of x, y); also returns the Gaussian
    factor ``exp(-x^2/(2 sx^2) - y^2/(2 sy^2))``.

    ``Ey + i Ex = sqrt(pi) / S * [w((|x| + i|y|)/S)
                  - exp(-x^2/(2 sx^2) - y^2/(2 sy^2)) w((|x| sy/sx + i |y| sx/sy)/S)]``
    with ``S = sqrt(2 (sx^2 - sy^2))``, then ``Ex`` odd in x and ``Ey`` odd in y.
    """
    ax = np.abs(x)
    ay = np.abs(y)
    inv_s = 1.0 / np.sqrt(2.0 * (sx * sx - sy * sy))
    r = sy / sx
    w1 = _weideman(ax * inv_s, ay * inv_s)
    w2 = _weideman((ax * r) * inv_s, (ay / r) * inv_s)
    expo = np.exp(-0.5 * (ax * ax / (sx * sx) + ay * ay / (sy * sy)))
    val = (_SQRT_PI * inv_s) * (w1 - expo * w2)
    return np.copysign(val.imag, x), np.copysign(val.real, y), expo


def _flat_fields(x, y, sx, sy, sx2, sy2):
    """Fields for ``sx > sy``: Bassetti-Erskine, its third-order series in the core, and the
    size derivatives from the field (exact identities, no expansion); also the Gaussian
    factor (for the density)."""
    ex, ey, expo = _field_bassetti_erskine(x, y, sx, sy)
    # Close to the centre Bassetti-Erskine is a difference of two numbers near
    # sqrt(pi)/S: use the field's Taylor series there. Expanding the q-integral's
    # exponential to first order, Ex / x = I10 - x^2 I20 - y^2 I11 and
    # Ey / y = I01 - x^2 I11 - y^2 I02 with I_mn = int (2sx^2+q)^(-m-1/2)
    # (2sy^2+q)^(-n-1/2) dq: I10 = 1/(sx S), I01 = 1/(sy S), I11 = 1/(2 sx sy S^2),
    # I20 = (2sx + sy)/(6 sx^3 S^2), I02 = (2sy + sx)/(6 sy^3 S^2), S = sx + sy (from
    # I10 and I01 by d/d(2sx^2) I_mn = -(m + 1/2) I_(m+1)n; the round beam's
    # r/(2 sigma^2) - r^3/(8 sigma^4)).
    core = (x * x / sx2 + y * y / sy2) < _CORE_R2
    ssum = sx + sy
    k = 1.0 / (ssum * ssum)
    cross = 0.5 * k / (sx * sy)
    ex = _where(core, x * (1.0 / (sx * ssum) - x * x * (k * (2.0 * sx + sy) / (6.0 * sx2 * sx))
                           - y * y * cross), ex)
    ey = _where(core, y * (1.0 / (sy * ssum) - x * x * cross
                           - y * y * (k * (2.0 * sy + sx) / (6.0 * sy2 * sy))), ey)
    # Gx = -(x Ex + y Ey + (sy/sx) e - 1) / (2 (sx^2 - sy^2)),
    # Gy = +(x Ex + y Ey + (sx/sy) e - 1) / (2 (sx^2 - sy^2))
    inv = 0.5 / (sx2 - sy2)
    xe = x * ex + y * ey - 1.0
    gx = -(xe + (sy / sx) * expo) * inv
    gy = (xe + (sx / sy) * expo) * inv
    return ex, ey, gx, gy, expo


def _density(expo, sx, sy):
    """The normalised density ``exp(...) / (2 pi sx sy)`` from the Gaussian factor."""
    return expo / (2.0 * np.pi * sx * sy)


def _field_point(x, y, sx, sy):
    """``Ex, Ey, Gx, Gy, rho`` at one point (scalars; compiled by numba for the
    per-particle beam-beam kernel): the regime of :func:`_fields` chosen by ``if``."""
    sx2 = sx * sx
    sy2 = sy * sy
    if _is_round(sx2, sy2):
        ex, ey, gx, gy = _field_nearly_round(x, y, sx2, sy2)
        expo = np.exp(-0.5 * (x * x / sx2 + y * y / sy2))
    elif sx > sy:
        ex, ey, gx, gy, expo = _flat_fields(x, y, sx, sy, sx2, sy2)
    else:
        ey, ex, gy, gx, expo = _flat_fields(y, x, sy, sx, sy2, sx2)
    return ex, ey, gx, gy, _density(expo, sx, sy)


def _fields(x, y, sigma_x, sigma_y, with_g: bool, with_density: bool = False):
    """The regimes on arrays (masks); the per-point twin is :func:`_field_point`."""
    x, y, sx, sy = np.broadcast_arrays(*(np.asarray(a, dtype=float)
                                         for a in (x, y, sigma_x, sigma_y)))
    if not (np.all(sx > 0) and np.all(sy > 0)):
        raise MadcrabError(
            f"the field of a Gaussian needs positive RMS sizes, got sigma_x in "
            f"[{sx.min():g}, {sx.max():g}] m, sigma_y in [{sy.min():g}, {sy.max():g}] m")
    shape = x.shape
    x, y, sx, sy = (a.ravel() for a in (x, y, sx, sy))
    sx2 = sx * sx
    sy2 = sy * sy
    round_ = _is_round(sx2, sy2)
    flat_x = ~round_ & (sx > sy)
    flat_y = ~round_ & ~flat_x
    if flat_x.all():  # the common case of a flat strong beam: no masking
        out = list(_flat_fields(x, y, sx, sy, sx2, sy2))
    else:
        out = [np.empty(x.shape) for _ in range(5)]
        with np.errstate(all="ignore"):
            if round_.any():
                m = round_
                res = _field_nearly_round(x[m], y[m], sx2[m], sy2[m])
                res = res + (np.exp(-0.5 * (x[m] * x[m] / sx2[m] + y[m] * y[m] / sy2[m])),)
                for o, r in zip(out, res, strict=True):
                    o[m] = r
        for m, swap in ((flat_x, False), (flat_y, True)):
            if not m.any():
                continue
            if swap:
                res = _flat_fields(y[m], x[m], sy[m], sx[m], sy2[m], sx2[m])
                res = (res[1], res[0], res[3], res[2], res[4])
            else:
                res = _flat_fields(x[m], y[m], sx[m], sy[m], sx2[m], sy2[m])
            for o, r in zip(out, res, strict=True):
                o[m] = r
    expo = out[4]
    out = out[:4] if with_g else out[:2]
    if with_density:
        out = out + [_density(expo, sx, sy)]
    return tuple(o.reshape(shape) for o in out)


def gaussian_field(x, y, sigma_x, sigma_y) -> tuple[np.ndarray, np.ndarray]:
    """Reduced electric field of a 2-D Gaussian of unit charge per unit length.

    Parameters
    ----------
    x, y : array_like
        Field point [m] relative to the centre of the distribution.
    sigma_x, sigma_y : array_like
        RMS sizes [m], positive; broadcast against ``x``, ``y``.

    Returns
    -------
    Ex, Ey : numpy.ndarray
        Field [1/m] such that ``E_SI = lambda / (2 pi eps0) * (Ex, Ey)`` for a line charge
        ``lambda`` [C/m]; ``(Ex, Ey) -> (x, y) / r^2`` for ``r >> sigma``. Shape: the
        broadcast shape of the inputs.

    Raises
    ------
    MadcrabError
        A size that is not positive (with the range of sizes given).

    Notes
    -----
    Bassetti-Erskine (Faddeeva ``wofz``) for flat beams with the axes swapped when
    ``sigma_y > sigma_x``; for ``|sx^2 - sy^2| <= ROUND_THRESHOLD (sx^2 + sy^2)`` the
    round field with its first- and second-order asymmetry corrections (continuous
    across the switch to a few 1e-10 relative). Finite (zero) at ``x = y = 0``; within
    ``(x/sx)^2 + (y/sy)^2 < 1e-5`` a flat beam's field is its Taylor series to third
    order (Bassetti-Erskine loses digits there): a few 1e-11 relative to the exact field
    everywhere outside the round regime.
    """
    return _fields(x, y, sigma_x, sigma_y, with_g=False)


def gaussian_field_and_size_derivatives(x, y, sigma_x, sigma_y, with_density: bool = False
                                        ) -> tuple[np.ndarray, ...]:
    """The reduced field and its derivatives with respect to the variances.

    With the reduced potential ``phi`` (``E = -grad phi``, normalised so that its
    far-field ``-log r`` carries no size-dependent constant),
    ``Gx = -d phi / d(sigma_x^2) = (1/2) dEx/dx`` and ``Gy = -d phi / d(sigma_y^2) =
    (1/2) dEy/dy`` (a Gaussian's potential obeys the heat equation in its variances).
    These enter the energy change of the synchro-beam map when the slice sizes vary
    through the collision (hourglass); xfields calls them ``Gx``, ``Gy`` (in SI, times
    ``1 / (2 pi eps0)``).

    Parameters and conventions as :func:`gaussian_field`.

    Returns
    -------
    Ex, Ey : numpy.ndarray [1/m]
    Gx, Gy : numpy.ndarray [1/m^2]
        For flat beams ``Gx = -(x Ex + y Ey + (sy/sx) e - 1) / (2 (sx^2 - sy^2))``,
        ``Gy = (x Ex + y Ey + (sx/sy) e - 1) / (2 (sx^2 - sy^2))`` with ``e`` the
        Gaussian factor; nearly round: the expansion of the field differentiated
        (second order in ``sx^2 - sy^2``). At the centre ``Gx = 1/(2 sx (sx + sy))``.
    rho : numpy.ndarray [1/m^2], only with ``with_density=True``
        The normalised density ``exp(-x^2/(2 sx^2) - y^2/(2 sy^2)) / (2 pi sx sy)`` at
        the same points (for luminosity; it reuses Bassetti-Erskine's Gaussian factor).
    """
    return _fields(x, y, sigma_x, sigma_y, with_g=True, with_density=with_density)
