"""The field of a 2-D Gaussian (madcrab.fields) against direct numerical integration.

Two independent oracles:
* the one-dimensional integral representation (derived from the Gaussian's potential,
  no Faddeeva function), integrated by adaptive quadrature to 1e-13;
* the plain Coulomb superposition over the charge density, written in polar coordinates
  around the field point (which removes the 1/r singularity), for a few points.
"""

from __future__ import annotations

import numpy as np
import pytest
from helpers import field_by_q_integral
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import quad
from scipy.special import erfc, erfcx

from madcrab.errors import MadcrabError
from madcrab.fields import (
    _CORE_R2,
    ROUND_THRESHOLD,
    gaussian_field,
    gaussian_field_and_size_derivatives,
)


def field_by_coulomb_sum(x, y, sx, sy):
    """E(r) = int rho(r') (r - r') / |r - r'|^2 d^2r' with r' = r + t (cos phi, sin phi):
    E = -int_0^2pi dphi (cos phi, sin phi) R(phi), R(phi) = int_0^inf rho(r + t e_phi) dt.

    Along a ray rho = exp(-(A t^2 + 2 B t + C)) / (2 pi sx sy), so R is the Gaussian tail
    integral sqrt(pi / A) / 2 exp(b^2 - C) erfc(b), b = B / sqrt(A); the angle integral is
    adaptive quadrature.
    """
    def ray(phi):
        c, s = np.cos(phi), np.sin(phi)
        a = c * c / (2 * sx * sx) + s * s / (2 * sy * sy)
        bb = x * c / (2 * sx * sx) + y * s / (2 * sy * sy)
        cc = x * x / (2 * sx * sx) + y * y / (2 * sy * sy)
        b = bb / np.sqrt(a)
        tail = np.exp(-cc) * erfcx(b) if b >= 0 else np.exp(b * b - cc) * erfc(b)
        return 0.5 * np.sqrt(np.pi / a) * tail / (2 * np.pi * sx * sy)

    opts = dict(epsabs=0, epsrel=1e-12, limit=400)
    ex = -quad(lambda p: np.cos(p) * ray(p), 0, 2 * np.pi, **opts)[0]
    ey = -quad(lambda p: np.sin(p) * ray(p), 0, 2 * np.pi, **opts)[0]
    return np.array([ex, ey])


def _rel_err(got, ref):
    return np.abs(np.asarray(got) - ref).max() / np.hypot(*ref)


coord = st.floats(-8, 8, allow_nan=False)


@settings(max_examples=100, deadline=None)
@given(x=coord, y=coord, ratio=st.floats(0.02, 50.0), scale=st.sampled_from([1e-6, 1.0]))
def test_flat_and_round_field_vs_integral(x, y, ratio, scale):
    sx, sy = scale * 1.0, scale * ratio
    x, y = scale * x * max(1, ratio), scale * y * max(1, ratio)
    ref = field_by_q_integral(x, y, sx, sy)
    if np.hypot(*ref) == 0:
        return
    got = gaussian_field(x, y, sx, sy)
    # 1e-11 away from the centre; at the edge of the linear core (r = 1e-5 sigma) the
    # linear term's r^2/sigma^2 and Bassetti-Erskine's lost digits are both ~1e-10
    # (hypothesis found x = 0, y = 1e-5 sigma_y: 9.6e-11), as gaussian_field documents
    r2 = (x / sx) ** 2 + (y / sy) ** 2
    assert _rel_err(got, ref) < (2e-10 if r2 < 1e-8 else 1e-11)


@pytest.mark.parametrize("asym", [1.0001e-3, 2e-3, 1e-2, 0.3, 0.99])
@pytest.mark.parametrize("swap", [False, True])
def test_field_near_the_centre_of_a_flat_beam(asym, swap):
    """Around the core's edge R^2 = (x/sx)^2 + (y/sy)^2 = _CORE_R2, where the field
    switches from its third-order series to Bassetti-Erskine, for flat beams from the
    roundest (asymmetry just above ROUND_THRESHOLD, where Bassetti-Erskine loses most)
    to the flattest. Hypothesis found x = 0, y = 1e-5 sigma_y at asymmetry 1.95e-3 when
    the core was the linear term to R = 1e-5: 3.4e-9 off."""
    sy = 1.0
    sx = np.sqrt((1 + asym) / (1 - asym))
    if swap:
        sx, sy = sy, sx
    edge = np.sqrt(_CORE_R2)
    for big_r in (1e-7, 1e-5, 1e-4, 0.999 * edge, 1.001 * edge, 3 * edge, 1e-1):
        for theta in np.linspace(0.0, np.pi / 2, 6):
            x, y = big_r * sx * np.cos(theta), big_r * sy * np.sin(theta)
            ref = field_by_q_integral(x, y, sx, sy)
            err = _rel_err(gaussian_field(x, y, sx, sy), ref)
            assert err < 5e-11, (big_r, theta, err)


@settings(max_examples=60, deadline=None)
@given(x=coord, y=coord, asym=st.floats(-3 * ROUND_THRESHOLD, 3 * ROUND_THRESHOLD))
def test_nearly_round_field_vs_integral(x, y, asym):
    """Both sides of the round switch (|sx^2-sy^2| / (sx^2+sy^2) = asym)."""
    sy = 1.0
    sx = np.sqrt((1 + asym) / (1 - asym))
    ref = field_by_q_integral(x, y, sx, sy)
    if np.hypot(*ref) < 1e-300:
        return
    # 1e-9: the round expansion's third order (~3e-10 at the threshold); just above it
    # Bassetti-Erskine and the core's series are within 5e-11 (the test above).
    assert _rel_err(gaussian_field(x, y, sx, sy), ref) < 1e-9


@pytest.mark.parametrize("sx, sy", [(95e-6, 8.5e-6), (8.5e-6, 95e-6), (1.0, 1.0),
                                    (1.0, 1.0003), (1.0, 1.2)])
@pytest.mark.parametrize("x, y", [(0.3, 0.1), (-1.5, 2.0), (4.0, -0.5)])
def test_field_vs_coulomb_superposition(sx, sy, x, y):
    s = max(sx, sy)
    ref = field_by_coulomb_sum(x * s, y * s, sx, sy)
    assert _rel_err(gaussian_field(x * s, y * s, sx, sy), ref) < 1e-9


@pytest.mark.parametrize("x, y", [(0.7, 0.9), (3.0, 0.1), (0.01, 0.02), (-2.0, 5.0)])
def test_continuous_across_round_switch(x, y):
    t = ROUND_THRESHOLD
    sx = np.sqrt((1 + t) / (1 - t))  # exactly on the threshold for sy = 1
    below = np.array(gaussian_field(x, y, sx * (1 - 1e-12), 1.0))
    above = np.array(gaussian_field(x, y, sx * (1 + 1e-12), 1.0))
    assert np.abs(below - above).max() / np.hypot(*below) < 1e-9


@pytest.mark.parametrize("sx, sy", [(3.0, 1.0), (1.0, 3.0), (1.0, 1.0), (1.0, 1.0005)])
def test_finite_and_linear_at_origin(sx, sy):
    ex0, ey0 = gaussian_field(0.0, 0.0, sx, sy)
    assert ex0 == 0.0 and ey0 == 0.0
    # linear regime: E = (x / (sx (sx + sy)), y / (sy (sx + sy))) for r -> 0
    h = 1e-7
    ex, ey = gaussian_field(h, h, sx, sy)
    assert ex / h == pytest.approx(1 / (sx * (sx + sy)), rel=1e-6)
    assert ey / h == pytest.approx(1 / (sy * (sx + sy)), rel=1e-6)


def test_far_field_is_a_line_charge_and_symmetries():
    x, y = 3e3, -4e3
    ex, ey = gaussian_field(x, y, 2.0, 0.5)
    assert ex == pytest.approx(x / (x * x + y * y), rel=1e-6)
    assert ey == pytest.approx(y / (x * x + y * y), rel=1e-6)
    # Swapping the axes swaps the components; Ex odd in x, Ey odd in y.
    a = np.array(gaussian_field(0.3, -1.1, 2.0, 0.7))
    b = np.array(gaussian_field(-1.1, 0.3, 0.7, 2.0))
    np.testing.assert_allclose(a, b[::-1], rtol=1e-14)
    c = np.array(gaussian_field(-0.3, -1.1, 2.0, 0.7))
    np.testing.assert_allclose(c, [-a[0], a[1]], rtol=1e-14)


def test_broadcasting_over_slices():
    x = np.linspace(-3, 3, 7)
    sx = np.array([[1.0], [2.0], [1.0005]])
    ex, ey = gaussian_field(x, 0.5, sx, 1.0)
    assert ex.shape == (3, 7)
    for i in range(3):
        e1 = gaussian_field(x, 0.5, float(sx[i, 0]), 1.0)
        np.testing.assert_array_equal(ex[i], e1[0])


def test_bad_sizes_raise():
    with pytest.raises(MadcrabError, match="positive RMS sizes"):
        gaussian_field(0.1, 0.2, 0.0, 1.0)


def size_derivatives_by_q_integral(x, y, sx, sy):
    """Gx = -d phi/d(sx^2) = int_0^inf e (1/(2 a^1.5 b^.5) - x^2/(a^2.5 b^.5)) dq,
    a = 2 sx^2 + q, b = 2 sy^2 + q, e = exp(-x^2/a - y^2/b) (and x <-> y for Gy)."""
    s = max(sx, sy)
    x, y, sx, sy = x / s, y / s, sx / s, sy / s

    def integrand(q, first):
        a, b = 2 * sx * sx + q, 2 * sy * sy + q
        e = np.exp(-x * x / a - y * y / b)
        if first:
            return e * (0.5 / (a**1.5 * b**0.5) - x * x / (a**2.5 * b**0.5))
        return e * (0.5 / (a**0.5 * b**1.5) - y * y / (a**0.5 * b**2.5))

    opts = dict(epsabs=0, epsrel=1e-13, limit=500)
    return np.array([quad(integrand, 0, np.inf, args=(True,), **opts)[0],
                     quad(integrand, 0, np.inf, args=(False,), **opts)[0]]) / s**2


@settings(max_examples=60, deadline=None)
@given(x=coord, y=coord, ratio=st.one_of(st.floats(0.05, 20.0),
                                        st.floats(1 - 3 * ROUND_THRESHOLD,
                                                  1 + 3 * ROUND_THRESHOLD)))
def test_size_derivatives_vs_integral(x, y, ratio):
    sx, sy = 1.0, ratio
    x, y = x * max(1, ratio), y * max(1, ratio)
    ref = size_derivatives_by_q_integral(x, y, sx, sy)
    ex, ey, gx, gy = gaussian_field_and_size_derivatives(x, y, sx, sy)
    np.testing.assert_array_equal([ex, ey], gaussian_field(x, y, sx, sy))
    # Far out G ~ sigma^2 / r^4 is a difference of O(1 / (sx^2 - sy^2)) terms: compare
    # relative to the larger of |G| and 1e-3 of its value at the centre. Just above the
    # round switch the flat formula amplifies the field's rounding by
    # (sx^2 + sy^2) / |sx^2 - sy^2| <= 1000: 1e-8 (measured up to 2e-9 there).
    scale = max(np.abs(ref).max(), 1e-3 * 0.5 / (sx * (sx + sy)))
    assert np.abs(np.array([gx, gy]) - ref).max() / scale < 1e-8


@pytest.mark.parametrize("sx, sy", [(2.0, 0.7), (0.7, 2.0), (1.0, 1.0004)])
def test_size_derivatives_are_half_the_field_gradient(sx, sy):
    """Gx = (1/2) dEx/dx, Gy = (1/2) dEy/dy (central differences)."""
    x, y, h = 0.8, -0.5, 1e-5
    _, _, gx, gy = gaussian_field_and_size_derivatives(x, y, sx, sy)
    dex = (gaussian_field(x + h, y, sx, sy)[0] - gaussian_field(x - h, y, sx, sy)[0]) / (2 * h)
    dey = (gaussian_field(x, y + h, sx, sy)[1] - gaussian_field(x, y - h, sx, sy)[1]) / (2 * h)
    assert gx == pytest.approx(0.5 * dex, rel=1e-8)
    assert gy == pytest.approx(0.5 * dey, rel=1e-8)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31), scale=st.sampled_from([0.1, 1.0, 5.0, 50.0, 1e3]))
def test_faddeeva_matches_scipy_wofz(seed, scale):
    """madcrab's Weideman approximation against scipy's wofz (Johnson's Faddeeva package)
    in the upper half plane: 1e-13 relative (measured 3e-14)."""
    from scipy.special import wofz

    from madcrab.fields import faddeeva_w

    rng = np.random.default_rng(seed)
    z = np.abs(rng.normal(0, scale, 500)) * rng.choice([-1, 1], 500) + 1j * np.abs(
        rng.normal(0, scale, 500)) * rng.choice([1e-6, 1.0], 500)
    ref = wofz(z)
    assert np.max(np.abs(faddeeva_w(z) - ref) / np.abs(ref)) < 1e-13
    with pytest.raises(MadcrabError, match="Im z >= 0"):
        faddeeva_w(np.array([1.0 - 1.0j]))
