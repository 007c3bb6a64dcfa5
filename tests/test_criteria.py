"""Criteria of the paper on plain numbers.

Oracles: the paper's matrices (R_t1, R_bb, L^-1 B L, R_t2, R_t3) multiplied out with
numpy, their eigenvalues and eigenvectors, and the numbers worked out by hand in
docs/physics.md. Nothing here is the code's own output.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from madcrab import UnstableLatticeError
from madcrab.ir import criteria as c

TWO_PI = 2 * math.pi
# Table initialSize / tab:EIC-CDR (electron)
SIGMA_X, SIGMA_Z, SIGMA_D = 95e-6, 0.02, 5.5e-4
THETA_C = 12.5e-3
NU_Z = 0.069


def rot(mu: float, beta: float) -> np.ndarray:
    return np.array([[math.cos(mu), beta * math.sin(mu)],
                     [-math.sin(mu) / beta, math.cos(mu)]])


def r_t1(mu_x: float, mu_z: float, beta_star: float, sz: float, sd: float) -> np.ndarray:
    """The paper's R_t1 in (x, px, z, delta)."""
    r = np.zeros((4, 4))
    r[:2, :2] = rot(mu_x, beta_star)
    r[2:, 2:] = rot(mu_z, sz / sd)
    return r


def is_stable(m: np.ndarray) -> bool:
    return bool(np.all(np.abs(np.abs(np.linalg.eigvals(m)) - 1) < 1e-9))


def closed_orbit_zeta_x(m: np.ndarray) -> float:
    """Exact closed-orbit zeta_x of a 4x4 (x, px, z, delta) map: the invariant plane of
    the longitudinal eigen-mode (the one with most weight in z, delta), solved for x at
    delta = 0 per unit z (an independent eigenvector computation)."""
    w, v = np.linalg.eig(m)
    k = int(np.argmax(np.abs(v[2, :]) ** 2 + np.abs(v[3, :]) ** 2
                      - np.abs(v[0, :]) ** 2 - np.abs(v[1, :]) ** 2))
    basis = np.column_stack([v[:, k].real, v[:, k].imag])
    kmat = basis[:2] @ np.linalg.inv(basis[2:])
    return float(kmat[0, 0])


# ---------------------------------------------------------------------- dynamical tune
@pytest.mark.parametrize("nu_x, nu_y", [(0.08, 0.06), (0.07, 0.12)])
def test_dynamical_tune_eic_above_013(nu_x, nu_y):
    """Paper Sec. weak-strong: with xi_x = 0.09 the dynamical tune is above 0.13 at both
    working points; the oracle is the trace of R_t1 times the thin beam-beam lens."""
    beta_star = 0.55
    mu_bar, beta_bar = c.dynamical_tune_and_beta(TWO_PI * nu_x, beta_star, 0.09)
    nu_bar = c.tune_from_phase(mu_bar)
    m = rot(TWO_PI * nu_x, beta_star) @ np.array([[1, 0], [-4 * math.pi * 0.09 / beta_star, 1]])
    assert nu_bar == pytest.approx(math.acos(np.trace(m) / 2) / TWO_PI, rel=1e-12)
    assert beta_bar == pytest.approx(m[0, 1] / math.sin(mu_bar), rel=1e-12)
    assert nu_bar > 0.13
    print(f"nu_x = {nu_x}: nu_x_bar = {nu_bar:.5f}, beta*_bar = {beta_bar:.4f} m")


def test_dynamical_tune_with_dprime_matches_rbb_product():
    """With d' != 0 the paper's R_bb x-block [[1-a, a^2 f], [-1/f, 1+a]] times R_t1."""
    beta_star, beta, xi, dp = 0.55, 200.0, 0.09, 0.3
    lam = math.sqrt(beta * beta_star)
    f = beta_star / (4 * math.pi * xi)
    a = 2 * lam * THETA_C * dp / f
    mu = TWO_PI * 0.08
    m = rot(mu, beta_star) @ np.array([[1 - a, a * a * f], [-1 / f, 1 + a]])
    mu_bar, beta_bar = c.dynamical_tune_and_beta(mu, beta_star, xi, lam, THETA_C, dp)
    assert math.cos(mu_bar) == pytest.approx(np.trace(m) / 2, rel=1e-12)
    assert beta_bar * math.sin(mu_bar) == pytest.approx(m[0, 1], rel=1e-12)


def test_dynamical_tune_matches_full_4d_product_to_first_order():
    """The 4x4 one-turn map R_t1 (R_a^-1 C_a R_a)(L^-1 B L)(R_b C_b R_b^-1) with the paper's
    R_a, R_b (d, d'), C, L, B: its horizontal eigen-tune equals Eq.
    dynamicalTuneAndBeta up to the neglected O(k_eta) coupling."""
    beta_star, beta, xi = 0.55, 200.0, 0.09
    d, dp, r56 = 0.0, 0.2, 0.0
    lam = math.sqrt(beta * beta_star)
    rb = np.array([[0, lam, 0, -lam * dp], [-1 / lam, 0, 0, d / lam],
                   [dp, -d, 1, r56], [0, 0, 0, 1]])
    ra = np.array([[0, lam, 0, d], [-1 / lam, 0, 0, -dp],
                   [-d / lam, lam * dp, 1, r56], [0, 0, 0, 1]])
    lb = THETA_C / lam

    def crab(lmb):
        m = np.eye(4)
        m[1, 2] = m[3, 0] = -lmb
        return m

    f = beta_star / (4 * math.pi * xi)
    boost = np.eye(4)
    boost[0, 2], boost[3, 1] = THETA_C, -THETA_C
    bb = np.eye(4)
    bb[1, 0] = -1 / f
    lbl = np.linalg.inv(boost) @ bb @ boost
    mu = TWO_PI * 0.08
    one_turn = (r_t1(mu, TWO_PI * NU_Z, beta_star, SIGMA_Z, SIGMA_D)
                @ np.linalg.inv(ra) @ crab(lb) @ ra @ lbl @ rb @ crab(lb) @ np.linalg.inv(rb))
    tunes = np.angle(np.linalg.eigvals(one_turn)) / TWO_PI
    mu_bar, _ = c.dynamical_tune_and_beta(mu, beta_star, xi, lam, THETA_C, dp)
    nu_bar = c.tune_from_phase(mu_bar)
    assert np.min(np.abs(np.abs(tunes) - nu_bar)) < 2e-3


def test_dynamical_tune_unstable_raises():
    with pytest.raises(UnstableLatticeError, match="beam-beam"):
        c.dynamical_tune_and_beta(TWO_PI * 0.45, 0.55, 0.3)


# ---------------------------------------------------------------------- phase error
def test_allowed_phase_error_physics_md_numbers():
    """docs/physics.md: the paper's formula with its stated inputs gives about 1.37 and 1.25
    deg (not the paper's 0.80 / 0.58 deg)."""
    out = {}
    for nu_x in (0.08, 0.07):
        mu = TWO_PI * nu_x
        mu_bar, _ = c.dynamical_tune_and_beta(mu, 0.55, 0.09)
        out[nu_x] = math.degrees(c.allowed_phase_error(SIGMA_X, SIGMA_Z, THETA_C, mu,
                                                       TWO_PI * NU_Z, 0.1, mu_bar))
    assert out[0.08] == pytest.approx(1.37, abs=0.01)
    assert out[0.07] == pytest.approx(1.25, abs=0.01)
    text = c.allowed_phase_error_formula(SIGMA_X, SIGMA_Z, THETA_C, TWO_PI * 0.08,
                                         TWO_PI * NU_Z, 0.1, mu_x_bar=None)
    for piece in ("sigma_x = 9.5e-05", "sigma_z = 0.02", "theta_c = 0.0125", "factor = 0.1"):
        assert piece in text


@pytest.mark.parametrize("xi_x", [None, 0.09])
def test_allowed_phase_error_is_where_kzeta_meets_its_bound(xi_x):
    """At Psi_a = Psi_b = pi/2 - allowed, the paper's k_zeta (Eq. kzetaDef, typed here)
    sits exactly on the bound of Eq. zetaConstraintFromCrabLeakage, and with beam-beam
    (mu_x_bar from Eq. dynamicalTuneAndBeta) on that of Eq.
    zetaConstraintFromCrabLeakageBB: both keep the bare sin mu_x in the denominator
    (paper Eq. (80)), so a sin(mu_x_bar) in either one breaks the equality (|sin mu_x|
    = 0.588, |sin mu_x_bar| = 0.879 here)."""
    beta_star, mu_x, mu_z = 0.45, TWO_PI * 0.1, TWO_PI * NU_Z
    bar = None if xi_x is None else c.dynamical_tune_and_beta(mu_x, beta_star, xi_x)[0]
    if bar is not None:
        assert abs(abs(math.sin(bar)) - abs(math.sin(mu_x))) > 0.1
    dpsi = c.allowed_phase_error(SIGMA_X, SIGMA_Z, THETA_C, mu_x, mu_z, 0.1, bar)
    for sign in (1, -1):
        psi = math.pi / 2 - sign * dpsi
        k_zeta = -THETA_C * (2 / math.tan(psi)) / beta_star
        crit = c.zeta_constraint_from_crab_leakage(k_zeta, SIGMA_X, SIGMA_Z, beta_star,
                                                   mu_x, mu_z, 0.1, bar)
        assert crit.value == pytest.approx(crit.limit, rel=1e-12)


# ---------------------------------------------------------------------- stability
def test_stability_cannot_fail_below_half_integer():
    rng = np.random.default_rng(1)
    for _ in range(200):
        nx, nz = rng.uniform(0.001, 0.499, 2)
        k = rng.uniform(-1, 1)
        mu_x, mu_z = TWO_PI * nx, TWO_PI * nz
        lhs = c.stability_criterion_momentum_leakage(mu_x, mu_z, k, 0.5, SIGMA_Z, SIGMA_D)
        crit = c.stability_criterion("s", lhs, mu_x, mu_z, "Eq. stabilityCriterion")
        assert crit.verdict == c.NOT_APPLICABLE and crit.passed and "cannot fail" in crit.note


def test_crab_leakage_stability_matches_eigenvalues_of_rt3():
    """With sin mu_x sin mu_z < 0 (longitudinal rotation the other way) the crab-leakage
    criterion is a real test: it agrees with the eigenvalues of the paper's R_t3."""
    beta_star = 0.45
    mu_x, mu_z = TWO_PI * 0.07, -TWO_PI * NU_Z
    seen = set()
    for k_zeta in np.linspace(0, 0.05, 51):
        kick = np.eye(4)
        kick[1, 2] = kick[3, 0] = k_zeta
        m = r_t1(mu_x, mu_z, beta_star, SIGMA_Z, SIGMA_D) @ kick
        lhs = c.stability_criterion_crab_leakage(mu_x, mu_z, k_zeta, beta_star, SIGMA_Z, SIGMA_D)
        crit = c.stability_criterion("s", lhs, mu_x, mu_z, "Eq. stabilityCriterion")
        assert crit.verdict in (c.PASS, c.FAIL)
        if abs(lhs) > 1e-6:
            assert crit.passed == is_stable(m), k_zeta
        seen.add(crit.verdict)
    assert seen == {c.PASS, c.FAIL}


def test_momentum_leakage_stability_matches_eigenvalues_of_rt2():
    beta_star = 0.45
    mu_x, mu_z = TWO_PI * 0.07, -TWO_PI * NU_Z
    seen = set()
    for k_eta in np.linspace(0, 0.2, 41):
        kick = np.eye(4)
        kick[0, 3] = kick[2, 1] = k_eta
        m = r_t1(mu_x, mu_z, beta_star, SIGMA_Z, SIGMA_D) @ kick
        lhs = c.stability_criterion_momentum_leakage(mu_x, mu_z, k_eta, beta_star, SIGMA_Z, SIGMA_D)
        if abs(lhs) > 1e-6:
            assert (lhs > 0) == is_stable(m), k_eta
        seen.add(lhs > 0)
    assert seen == {True, False}


# ---------------------------------------------------------------------- beam-size bounds
def test_crab_constraint_equals_zeta_co_bound():
    """Eq. constraintGivenByCrab is |zeta_co,x| <= factor sigma_x/sigma_z with the paper's
    weak-coupling zeta_co,x (typed from the paper)."""
    mu_x, mu_z = TWO_PI * 0.12, TWO_PI * NU_Z
    limit = c.crab_constraint_bound(SIGMA_X, SIGMA_D, mu_x, mu_z, 0.1)
    k_eta = 2 * limit
    zeta_co = -k_eta * math.sin(mu_z) / (2 * abs(math.cos(mu_x) - math.cos(mu_z))
                                         * SIGMA_Z / SIGMA_D)
    assert abs(zeta_co) == pytest.approx(0.1 * SIGMA_X / SIGMA_Z, rel=1e-12)


def test_crab_constraint_flip_tune_matches_exact_closed_orbit():
    """d d' + r56 = 0.4 m, sizes of Table initialSize: scanning nu_x from 0.25 down towards
    nu_z, the constraint flips PASS -> FAIL where the EXACT closed-orbit zeta_co,x of the
    paper's R_t2 (eigenvector of the 4x4 map) reaches factor*sigma_x/sigma_z."""
    beta_star, factor = 0.45, 0.1
    k_eta = 2 * THETA_C * 0.4
    bound = factor * SIGMA_X / SIGMA_Z
    tunes = np.linspace(0.25, 0.075, 3501)
    verdicts, zetas = [], []
    for nu in tunes:
        mu_x, mu_z = TWO_PI * nu, TWO_PI * NU_Z
        verdicts.append(c.constraint_given_by_crab(k_eta, SIGMA_X, SIGMA_D, mu_x, mu_z,
                                                   factor).passed)
        kick = np.eye(4)
        kick[0, 3] = kick[2, 1] = k_eta
        zetas.append(abs(closed_orbit_zeta_x(r_t1(mu_x, mu_z, beta_star, SIGMA_Z, SIGMA_D)
                                             @ kick)))
    verdicts, zetas = np.array(verdicts), np.array(zetas)
    assert verdicts[0] and not verdicts[-1]
    flip = tunes[np.argmin(verdicts)]
    exact = tunes[np.argmax(zetas > bound)]
    print(f"flip tune (criterion) {flip:.5f}, exact |zeta_co,x| = bound at {exact:.5f}")
    assert flip == pytest.approx(0.1061, abs=2e-3)
    assert abs(flip - exact) < 2e-3


def test_momentum_constraint_and_allowed_product():
    mu_x, mu_z = TWO_PI * 0.25, TWO_PI * NU_Z
    allowed = c.allowed_dispersion_product(SIGMA_X, SIGMA_D, THETA_C, mu_x, mu_z, 0.1)
    k_eta = 2 * THETA_C * allowed
    crab = c.constraint_given_by_crab(k_eta, SIGMA_X, SIGMA_D, mu_x, mu_z, 0.1)
    mom = c.constraint_given_by_momentum(k_eta, SIGMA_X, SIGMA_D, 0.1)
    assert max(crab.value / crab.limit, mom.value / mom.limit) == pytest.approx(1, rel=1e-12)
    # at nu_x = 0.25 the momentum bound binds: 0.1 * 95e-6 / 5.5e-4 / 0.0125 (by hand);
    # the crab bound alone would allow 0.1 * 95e-6 * 0.9075 / (5.5e-4 * 0.4201) / 0.0125
    assert allowed == pytest.approx(1.3818, rel=1e-4)
    assert crab.limit / THETA_C == pytest.approx(2.985, rel=2e-3)
    assert mom.limit == pytest.approx(0.1 * SIGMA_X / SIGMA_D)


def test_bounds_at_sin_mu_zero_are_their_limits():
    """At sin mu = 0 exactly (integer tune) each bound is its limit: +inf (the
    numerator stays > 0 away from mu_x = mu_z), and the allowed phase error pi/2 (atan
    of +inf); just off it the formula is already beyond any k."""
    mu_z, mu_x = TWO_PI * NU_Z, TWO_PI * 0.1
    for bar in (None, TWO_PI * 0.09):
        assert c.crab_leakage_constraint_bound(SIGMA_X, SIGMA_Z, 0.45, 0.0, mu_z,
                                               mu_x_bar=bar) == math.inf
        assert c.crab_leakage_constraint_bound(SIGMA_X, SIGMA_Z, 0.45, 1e-12, mu_z,
                                               mu_x_bar=bar) > 1e6
        assert c.allowed_phase_error(SIGMA_X, SIGMA_Z, THETA_C, 0.0, mu_z,
                                     mu_x_bar=bar) == math.pi / 2
    assert c.crab_constraint_bound(SIGMA_X, SIGMA_D, mu_x, 0.0) == math.inf
    assert c.crab_constraint_bound(SIGMA_X, SIGMA_D, mu_x, 1e-12) > 1e6
    assert c.allowed_phase_error(SIGMA_X, SIGMA_Z, 0.0, mu_x, mu_z) == math.pi / 2
    assert c.allowed_dispersion_product(SIGMA_X, SIGMA_D, 0.0, mu_x, mu_z) == math.inf


def test_tune_phase_and_beam_beam_focal_length_helpers():
    """``mu = 2 pi nu`` and back (fractional), and the beam-beam focal length of Eq.
    (71) linearBB, ``f_x = beta* / (4 pi xi_x)``, with its limit +inf (no kick) at
    ``xi_x = 0``, where ``a_x`` is 0."""
    assert c.phase_from_tune(0.25) == pytest.approx(math.pi / 2, rel=1e-15)
    for nu in (0.069, 0.31, 0.92):
        assert c.tune_from_phase(c.phase_from_tune(nu + 3)) == pytest.approx(nu, abs=1e-12)
    assert c.focal_length_beam_beam(0.09, 0.45) == pytest.approx(0.45 / (4 * math.pi * 0.09))
    assert c.focal_length_beam_beam(0.0, 0.45) == math.inf
    assert c.a_x(15.0, THETA_C, 0.3, math.inf) == 0.0


def test_default_factor_is_the_papers_one_tenth():
    """Every bound and criterion defaults to the paper's 0.1 (a tenth of the beam size
    in Eqs. (56), (57), (69), (80))."""
    mu_x, mu_z, bar = TWO_PI * 0.1, TWO_PI * NU_Z, TWO_PI * 0.12
    pairs = [
        (lambda **k: c.crab_constraint_bound(SIGMA_X, SIGMA_D, mu_x, mu_z, **k)),
        (lambda **k: c.momentum_constraint_bound(SIGMA_X, SIGMA_D, **k)),
        (lambda **k: c.crab_leakage_constraint_bound(SIGMA_X, SIGMA_Z, 0.45, mu_x, mu_z,
                                                     **k)),
        (lambda **k: c.constraint_given_by_crab(1e-3, SIGMA_X, SIGMA_D, mu_x, mu_z,
                                                **k).limit),
        (lambda **k: c.constraint_given_by_momentum(1e-3, SIGMA_X, SIGMA_D, **k).limit),
        (lambda **k: c.zeta_constraint_from_crab_leakage(1e-3, SIGMA_X, SIGMA_Z, 0.45,
                                                         mu_x, mu_z, **k).limit),
        (lambda **k: c.allowed_phase_error(SIGMA_X, SIGMA_Z, THETA_C, mu_x, mu_z, **k)),
        (lambda **k: c.allowed_dispersion_product(SIGMA_X, SIGMA_D, THETA_C, mu_x, mu_z,
                                                  **k)),
    ]
    for f in pairs:
        assert f() == f(factor=0.1)
        assert f() != f(factor=0.2)
    assert "factor = 0.1" in c.allowed_phase_error_formula(SIGMA_X, SIGMA_Z, THETA_C,
                                                           mu_x, mu_z, mu_x_bar=bar)


def test_dispersion_criteria_do_not_depend_on_the_sign_of_k_eta():
    """k_eta of either sign beyond the bounds of Eqs. (56), (57) fails, within passes
    (the criteria bound |k_eta / 2|)."""
    mu_x, mu_z = TWO_PI * 0.1, TWO_PI * NU_Z
    bound = c.crab_constraint_bound(SIGMA_X, SIGMA_D, mu_x, mu_z)
    for sign in (1, -1):
        assert not c.constraint_given_by_crab(sign * 2.2 * bound, SIGMA_X, SIGMA_D, mu_x,
                                              mu_z).passed
        assert c.constraint_given_by_crab(sign * 1.8 * bound, SIGMA_X, SIGMA_D, mu_x,
                                          mu_z).passed
    bound = c.momentum_constraint_bound(SIGMA_X, SIGMA_D)
    for sign in (1, -1):
        assert not c.constraint_given_by_momentum(sign * 2.2 * bound, SIGMA_X, SIGMA_D).passed
        assert c.constraint_given_by_momentum(sign * 1.8 * bound, SIGMA_X, SIGMA_D).passed


def test_linear_beam_beam_map_is_the_boosted_thin_lens():
    """Eq. linearBB2 against madcrab's Hirata boost (``madcrab.beambeam.boost``), a thin
    lens 1/f on x* in the head-on frame and the inverse boost, differentiated at the
    reference: equal up to the boost's O(theta_c^2) terms (cos, tan of the angle)."""
    from madcrab.beambeam.boost import boost, inverse_boost

    xi, beta_star = 0.09, 0.55
    inv_f = 1 / c.focal_length_beam_beam(xi, beta_star)

    def lens(v):
        w = v.reshape(6, 1).copy()
        boost(w, THETA_C)
        w[1] -= inv_f * w[0]
        inverse_boost(w, THETA_C)
        return w[:, 0]

    h = 1e-7
    jac = np.column_stack([(lens(h * e) - lens(-h * e)) / (2 * h) for e in np.eye(6)])
    m = c.linear_beam_beam_map(xi, beta_star, THETA_C)
    # entry by entry, so that a wrong sign of the small theta_c^2 / f term shows
    assert np.all(np.abs(jac - m) <= THETA_C**2 * np.abs(m) + 1e-9)
