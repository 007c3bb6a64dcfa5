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
  ``w(z) = exp(-z^2) erfc(-i z)`` (:func:`scipy.special.wofz`); M. Bassetti and G. A.
  Erskine, CERN-ISR-TH/80-06 (1980);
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

import numpy as np
from scipy.special import gammainc, wofz

from madcrab.errors import MadcrabError

__all__ = ["ROUND_THRESHOLD", "gaussian_field"]

#: Relative asymmetry ``|sx^2 - sy^2| / (sx^2 + sy^2)`` below which the nearly-round
#: expansion replaces Bassetti-Erskine.
ROUND_THRESHOLD = 1e-3

_SQRT_PI = np.sqrt(np.pi)

# (x/sx)^2 + (y/sy)^2 below which the flat field is its linear term
# (x / (sx (sx + sy)), y / (sy (sx + sy))): relative error ~ 1e-10 / 4.
_CORE_R2 = 1e-10

# Series of g_k(s) = int_0^1 v^k exp(-s v) dv for s < 1 (alternating, terms <= 1; the
# truncation error after 22 terms is below 1/22! ~ 1e-21).
_N_SERIES = 22
_FACT = np.cumprod(np.r_[1.0, np.arange(1, _N_SERIES, dtype=float)])


def _g(k: int, s: np.ndarray) -> np.ndarray:
    """``g_k(s) = int_0^1 v^k exp(-s v) dv = gamma(k+1, s) / s^(k+1)`` for ``s >= 0``.

    Power series for ``s < 1`` (no cancellation, exact at ``s = 0``), the regularised
    incomplete gamma function otherwise.
    """
    s = np.asarray(s, dtype=float)
    out = np.empty_like(s)
    small = s < 1.0
    ss = s[small]
    acc = np.zeros_like(ss)
    for n in range(_N_SERIES - 1, -1, -1):  # Horner in (-s)
        acc = acc * (-ss) + 1.0 / (_FACT[n] * (n + k + 1))
    out[small] = acc
    sl = s[~small]
    out[~small] = gammainc(k + 1, sl) * _FACT[k] / sl ** (k + 1)
    return out


def _field_nearly_round(x, y, sx2, sy2):
    """Round field of ``Sigma`` plus the first two orders in ``d``.

    Writing ``2 sx^2 = 2 Sigma + 2d``, ``2 sy^2 = 2 Sigma - 2d`` in the integral
    representation of the module docstring and ``u = 1 / (2 Sigma + q)``, the integrand of
    ``Ex / x`` is ``exp(L)`` with ``dL/dd = A u^2 - 2u``, ``d2L/dd2 = 8 u^2 - 8 r^2 u^3``
    (``A = 2 (x^2 - y^2)``) at ``d = 0``; for ``Ey / y``: ``dL/dd = A u^2 + 2u``, same
    second derivative. With ``U = 1 / (2 Sigma)``, ``s = r^2 U`` and
    ``int_0^U u^k exp(-r^2 u) du = U^(k+1) g_k(s)``:

    ``Ex / x = U g0 + d (A U^3 g2 - 2 U^2 g1)
               + d^2 / 2 (A^2 U^5 g4 - (4A + 8 r^2) U^4 g3 + 12 U^3 g2)``,
    ``Ey / y = U g0 + d (A U^3 g2 + 2 U^2 g1)
               + d^2 / 2 (A^2 U^5 g4 + (4A - 8 r^2) U^4 g3 + 12 U^3 g2)``.

    The neglected third order is ``O((d / Sigma)^3)``: a few 1e-10 relative for
    ``|d| / Sigma <= ROUND_THRESHOLD`` (measured: 3e-10 at the threshold).
    """
    sig = 0.5 * (sx2 + sy2)
    d = 0.5 * (sx2 - sy2)
    u = 0.5 / sig
    r2 = x * x + y * y
    s = r2 * u
    g0, g1, g2, g3, g4 = (_g(k, s) for k in range(5))
    a = 2.0 * (x * x - y * y)
    u2 = u * u
    base = u * g0
    first_a = a * u * u2 * g2
    first_i = 2.0 * u2 * g1
    second_c = a * a * u2 * u2 * u * g4 + 12.0 * u2 * u * g2
    second_a = 4.0 * a * u2 * u2 * g3
    second_r = 8.0 * r2 * u2 * u2 * g3
    half_d2 = 0.5 * d * d
    ex = x * (base + d * (first_a - first_i) + half_d2 * (second_c - second_a - second_r))
    ey = y * (base + d * (first_a + first_i) + half_d2 * (second_c + second_a - second_r))
    return ex, ey


def _field_bassetti_erskine(x, y, sx, sy):
    """Bassetti-Erskine for ``sx > sy`` (any signs of x, y).

    ``Ey + i Ex = sqrt(pi) / S * [w((|x| + i|y|)/S)
                  - exp(-x^2/(2 sx^2) - y^2/(2 sy^2)) w((|x| sy/sx + i |y| sx/sy)/S)]``
    with ``S = sqrt(2 (sx^2 - sy^2))``, then ``Ex`` odd in x and ``Ey`` odd in y.
    """
    ax = np.abs(x)
    ay = np.abs(y)
    big_s = np.sqrt(2.0 * (sx * sx - sy * sy))
    w1 = wofz((ax + 1j * ay) / big_s)
    w2 = wofz((ax * (sy / sx) + 1j * ay * (sx / sy)) / big_s)
    expo = np.exp(-0.5 * (ax * ax / (sx * sx) + ay * ay / (sy * sy)))
    val = (_SQRT_PI / big_s) * (w1 - expo * w2)
    return np.copysign(val.imag, x), np.copysign(val.real, y)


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

    Notes
    -----
    Bassetti-Erskine (Faddeeva ``wofz``) for flat beams with the axes swapped when
    ``sigma_y > sigma_x``; for ``|sx^2 - sy^2| <= ROUND_THRESHOLD (sx^2 + sy^2)`` the
    round field with its first- and second-order asymmetry corrections (continuous
    across the switch to a few 1e-10 relative). Finite (zero) at ``x = y = 0``; within
    ``1e-5 sigma`` of the centre a flat beam's field is its linear term (Bassetti-Erskine
    loses digits there).
    """
    x, y, sx, sy = np.broadcast_arrays(*(np.asarray(a, dtype=float)
                                         for a in (x, y, sigma_x, sigma_y)))
    if not (np.all(sx > 0) and np.all(sy > 0)):
        raise MadcrabError(
            f"gaussian_field needs positive RMS sizes, got sigma_x in "
            f"[{sx.min():g}, {sx.max():g}] m, sigma_y in [{sy.min():g}, {sy.max():g}] m")
    shape = x.shape
    x, y, sx, sy = (a.ravel() for a in (x, y, sx, sy))
    ex = np.empty(x.shape)
    ey = np.empty(x.shape)
    sx2 = sx * sx
    sy2 = sy * sy
    round_ = np.abs(sx2 - sy2) <= ROUND_THRESHOLD * (sx2 + sy2)
    flat_x = ~round_ & (sx > sy)
    flat_y = ~round_ & ~flat_x
    if round_.any():
        m = round_
        ex[m], ey[m] = _field_nearly_round(x[m], y[m], sx2[m], sy2[m])
    # Very close to the centre Bassetti-Erskine is a difference of two numbers near
    # sqrt(pi)/S: use the linear field there (its cubic correction is ~ r^2/sigma^2).
    core = (x * x / sx2 + y * y / sy2) < _CORE_R2
    flat_x_core = flat_x & core
    flat_y_core = flat_y & core
    flat_x &= ~core
    flat_y &= ~core
    if flat_x.any():
        m = flat_x
        ex[m], ey[m] = _field_bassetti_erskine(x[m], y[m], sx[m], sy[m])
    if flat_y.any():
        m = flat_y
        ey[m], ex[m] = _field_bassetti_erskine(y[m], x[m], sy[m], sx[m])
    m = flat_x_core | flat_y_core
    if m.any():
        ssum = sx[m] + sy[m]
        ex[m] = x[m] / (sx[m] * ssum)
        ey[m] = y[m] / (sy[m] * ssum)
    return ex.reshape(shape), ey.reshape(shape)
