"""Matrix mathematics of crab and momentum dispersion (paper Sec. II), numpy only.

Oracles: the paper's explicit matrices and closed forms (Eqs. M-zeta-eta,
propagationAlongSection, propagationAlongCavity) against the general invariant-subspace
rule; one-turn maps built as ``M(zeta, eta) U M^-1`` with a known block-diagonal ``U``
(so the closed-orbit answer is known independently of the code); eigen-mode method
against Edwards-Teng (Sagan & Rubin).
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sl
from helpers import random_symplectic, rotation

from madcrab.errors import MadcrabError, UnstableLatticeError
from madcrab.optics.dispersion import (
    closed_orbit_dispersion,
    crab_dispersion_matrix,
    decoupled_map,
    decoupling_matrix,
    is_cavity_like,
    is_dispersing_section,
    momentum_dispersion_matrix,
    propagate_dispersion,
    propagate_dispersion_along,
    propagate_through_cavity,
    propagate_through_dispersing_section,
)
from madcrab.symplectic import J4, J6, symplecticity_error

RNG_SEED = 20261215


def random_section(rng: np.random.Generator) -> np.ndarray:
    """Eq. RwithoutCavities with the symplectic condition Eq. ...SymplecticCondition."""
    rd = random_symplectic(rng, 4)
    d = rng.normal(size=4) * 0.5
    r = np.eye(6)
    r[:4, :4] = rd
    r[:4, 5] = d
    r[4, :4] = d @ J4 @ rd
    r[4, 5] = rng.normal()
    return r


def random_cavity(rng: np.random.Generator) -> np.ndarray:
    """Eq. Rcavities with A = R_c^T J C (Eq. RcavitiesSymplecticCondition)."""
    rc = random_symplectic(rng, 4)
    c = rng.normal(size=4) * 0.5
    r = np.eye(6)
    r[:4, :4] = rc
    r[:4, 4] = c
    r[5, :4] = rc.T @ J4 @ c
    r[5, 4] = rng.normal()
    return r


def rel(a, b) -> float:
    a, b = np.asarray(a), np.asarray(b)
    return float(np.abs(a - b).max() / max(1.0, np.abs(b).max()))


# --------------------------------------------------------------------------- matrices
def test_decoupling_matrix_is_papers_explicit_form_and_symplectic():
    rng = np.random.default_rng(RNG_SEED)
    for _ in range(20):
        zeta, eta = rng.normal(size=4), rng.normal(size=4)
        m = decoupling_matrix(zeta, eta)
        jz, je = J4 @ zeta, J4 @ eta
        expected = np.zeros((6, 6))
        expected[:4, :4] = np.eye(4) - np.outer(zeta, je)
        expected[:4, 4] = zeta
        expected[:4, 5] = eta
        expected[4, :4] = -je
        expected[4, 4] = 1.0
        expected[5, :4] = jz
        expected[5, 5] = 1.0 + jz @ eta
        assert np.allclose(m, expected, rtol=0, atol=1e-14)
        assert symplecticity_error(m) < 1e-14
        assert symplecticity_error(crab_dispersion_matrix(zeta)) < 1e-15
        assert symplecticity_error(momentum_dispersion_matrix(eta)) < 1e-15


def test_crab_matrices_compose_additively():
    """The property used for Eq. headOnCollisionCondition holds for parallel zeta (the
    paper's case); in general the product has an extra r65 = (J zeta1) . zeta2."""
    rng = np.random.default_rng(RNG_SEED + 1)
    z1 = rng.normal(size=4)
    z2 = 0.37 * z1
    assert np.allclose(crab_dispersion_matrix(z1) @ crab_dispersion_matrix(z2),
                       crab_dispersion_matrix(z1 + z2), atol=1e-14)
    z2 = rng.normal(size=4)
    extra = np.zeros((6, 6))
    extra[5, 4] = (J4 @ z1) @ z2
    assert np.allclose(crab_dispersion_matrix(z1) @ crab_dispersion_matrix(z2),
                       crab_dispersion_matrix(z1 + z2) + extra, atol=1e-14)


def test_head_on_condition_lorentz_boost_cancels_ip_crab_dispersion():
    # Eq. lorentzBoost is M_zeta with zeta = (theta_c, 0, 0, 0): L M(zeta*, 0) = 1.
    theta_c = 12.5e-3
    boost = crab_dispersion_matrix([theta_c, 0.0, 0.0, 0.0])
    assert np.allclose(boost @ decoupling_matrix([-theta_c, 0, 0, 0], np.zeros(4)),
                       np.eye(6), atol=1e-16)


def test_two_component_vectors_mean_the_x_plane():
    m2 = decoupling_matrix([1e-3, 2e-4], [0.5, 0.1])
    m4 = decoupling_matrix([1e-3, 2e-4, 0, 0], [0.5, 0.1, 0, 0])
    assert np.array_equal(m2, m4)
    with pytest.raises(MadcrabError, match="4 components"):
        decoupling_matrix([1.0, 2.0, 3.0], np.zeros(4))


# --------------------------------------------------------------------------- propagation
@pytest.mark.parametrize("kind", ["section", "cavity"])
def test_closed_forms_equal_general_rule(kind):
    """Eqs. propagationAlongSection / propagationAlongCavity == invariant-subspace rule,
    to 1e-12 relative, on 300 random symplectic maps of that form.

    Draws where the decoupling is nearly singular (denominator ``r55_bar = 1 + B.zeta1``,
    resp. ``1 + (J zeta1).eta1 + A.eta1``, below 0.05: ``|zeta2|`` in the thousands) are
    skipped: both forms lose digits there by cancellation, as any method must."""
    rng = np.random.default_rng(RNG_SEED + (kind == "cavity"))
    make = random_section if kind == "section" else random_cavity
    closed = (propagate_through_dispersing_section if kind == "section"
              else propagate_through_cavity)
    detect = is_dispersing_section if kind == "section" else is_cavity_like
    worst, skipped = 0.0, 0
    for _ in range(300):
        r = make(rng)
        assert symplecticity_error(r) < 1e-13
        assert detect(r)
        z1, e1 = rng.normal(size=4) * 0.3, rng.normal(size=4) * 0.3
        if kind == "section":
            den = 1.0 + r[4, :4] @ z1
        else:
            den = 1.0 + (J4 @ z1) @ e1 + r[5, :4] @ e1
        if abs(den) < 0.05:
            skipped += 1
            continue
        a = closed(r, z1, e1, return_block=True)
        b = propagate_dispersion(r, z1, e1, return_block=True)
        worst = max(worst, *(rel(x, y) for x, y in zip(a, b, strict=True)))
    assert skipped < 15
    assert worst < 1e-12, worst


def test_structure_detection_excludes_general_maps():
    rng = np.random.default_rng(RNG_SEED + 2)
    r = random_symplectic(rng, 6)
    assert not is_dispersing_section(r) and not is_cavity_like(r)
    assert is_dispersing_section(np.eye(6)) and is_cavity_like(np.eye(6))
    # Stack input gives a boolean per map.
    stack = np.stack([random_section(rng), random_cavity(rng), r])
    assert list(is_dispersing_section(stack)) == [True, False, False]
    assert list(is_cavity_like(stack)) == [False, True, False]
    # round-off in the entries that must vanish (a product of maps leaves 1e-17's) is
    # still the structure; a real entry (1e-10) is not
    sec = random_section(rng)
    for eps, want in ((3e-17, True), (1e-10, False)):
        noisy = sec.copy()
        noisy[0, 4] += eps
        noisy[5, 1] -= eps
        assert bool(is_dispersing_section(noisy)) is want, eps


def test_propagated_map_is_block_diagonal():
    """Eq. r1-4c5-6: M2^-1 R M1 has no transverse-longitudinal blocks (1e-12 relative)."""
    rng = np.random.default_rng(RNG_SEED + 3)
    worst = 0.0
    for _ in range(200):
        r = random_symplectic(rng, 6)
        z1, e1 = rng.normal(size=4) * 0.3, rng.normal(size=4) * 0.3
        z2, e2, blk = propagate_dispersion(r, z1, e1, return_block=True)
        rbar = decoupled_map(r, z1, e1, z2, e2)
        off = max(np.abs(rbar[:4, 4:]).max(), np.abs(rbar[4:, :4]).max())
        worst = max(worst, off / np.abs(rbar).max())
        assert np.allclose(rbar[4:, 4:], blk, atol=1e-12 * np.abs(rbar).max())
        assert symplecticity_error(rbar) < 1e-11
    assert worst < 1e-12, worst


def test_general_rule_is_vectorised_and_composes():
    rng = np.random.default_rng(RNG_SEED + 4)
    maps = np.stack([random_symplectic(rng, 6) for _ in range(5)])
    z1, e1 = rng.normal(size=4) * 0.2, rng.normal(size=4) * 0.2
    zs, es = propagate_dispersion(maps, np.tile(z1, (5, 1)), np.tile(e1, (5, 1)))
    for i in range(5):
        z, e = propagate_dispersion(maps[i], z1, e1)
        assert rel(zs[i], z) < 1e-14 and rel(es[i], e) < 1e-14
    # element by element == through the product map
    z_el, e_el, _, kind = propagate_dispersion_along(maps, z1, e1)
    total = maps[4] @ maps[3] @ maps[2] @ maps[1] @ maps[0]
    z_tot, e_tot = propagate_dispersion(total, z1, e1)
    assert rel(z_el[-1], z_tot) < 1e-11 and rel(e_el[-1], e_tot) < 1e-11
    assert set(kind) == {"general"}


def test_zero_crab_dispersion_reduces_to_ordinary_dispersion():
    # Text after Eq. propagationAlongSection: zeta1 = 0 -> eta2 = R_d eta1 + D.
    rng = np.random.default_rng(RNG_SEED + 5)
    r = random_section(rng)
    e1 = rng.normal(size=4)
    z2, e2 = propagate_through_dispersing_section(r, np.zeros(4), e1)
    assert np.allclose(z2, 0.0) and np.allclose(e2, r[:4, :4] @ e1 + r[:4, 5], atol=1e-14)
    # and after a cavity with eta1 = 0: zeta2 = R_c zeta1 + C
    c = random_cavity(rng)
    z1 = rng.normal(size=4)
    z2, e2 = propagate_through_cavity(c, z1, np.zeros(4))
    assert np.allclose(e2, 0.0) and np.allclose(z2, c[:4, :4] @ z1 + c[:4, 4], atol=1e-14)


# --------------------------------------------------------------------------- closed orbit
def one_turn(zeta, eta, nu_x, nu_y, nu_z, bx=3.0, by=2.0, bz=36.4, coupling=None):
    """``M(zeta, eta) U M^-1`` with U block diagonal: the closed orbit is (zeta, eta)."""
    u = sl.block_diag(rotation(2 * np.pi * nu_x, bx), rotation(2 * np.pi * nu_y, by),
                      rotation(2 * np.pi * nu_z, bz))
    if coupling is not None:
        u[:4, :4] = coupling @ u[:4, :4] @ np.linalg.inv(coupling)
    m = decoupling_matrix(zeta, eta)
    return m @ u @ np.linalg.inv(m)


@pytest.mark.parametrize("nu_x", [0.02, 0.05, 0.065, 0.073, 0.08, 0.15, 0.3, 0.45])
def test_eigen_and_edwards_teng_agree_on_both_sides_of_nu_z(nu_x):
    """nu_x below and above nu_z = 0.069: agreement to 1e-10 and with the known answer."""
    rng = np.random.default_rng(RNG_SEED + int(nu_x * 1000))
    zeta = np.r_[rng.normal(size=2) * 0.05, 0, 0]
    eta = np.r_[rng.normal(size=2) * 0.5, 0, 0]
    r = one_turn(zeta, eta, nu_x, 0.17, 0.069)
    a = closed_orbit_dispersion(r, "eigen")
    b = closed_orbit_dispersion(r, "edwards-teng")
    assert rel(a.zeta, b.zeta) < 1e-10 and rel(a.eta, b.eta) < 1e-10
    assert rel(a.zeta, zeta) < 1e-11 and rel(a.eta, eta) < 1e-11
    assert np.allclose(a.tunes, [nu_x, 0.17, 0.069], atol=1e-12)
    assert np.allclose(b.tunes, [nu_x, 0.17, 0.069], atol=1e-12)
    assert 0.0 < b.g <= 1.0 + 1e-15 or b.g >= 1.0  # g is real
    assert np.isclose(b.g**2 + np.linalg.det(b.W), 1.0)  # Eq. gWRelation
    # the decoupled map is the constructed U: its longitudinal block is known
    for d in (a, b):
        assert d.rbar_zz.shape == (2, 2)
        assert np.allclose(d.rbar_zz, rotation(2 * np.pi * 0.069, 36.4), rtol=0, atol=1e-9)


def test_papers_W_sign_fails_below_the_resonance_as_physics_md_says():
    """Without Sagan & Rubin's -sgn(cos mu_x - cos mu_z) the paper's W gives the wrong
    closed orbit for cos mu_x > cos mu_z (nu_x < nu_z) and the right one above."""
    def paper_w(r4):
        m, n = r4[:2, 2:], r4[2:, :2]
        h = m + np.array([[n[1, 1], -n[0, 1]], [-n[1, 0], n[0, 0]]])
        dl = 0.5 * (np.trace(r4[:2, :2]) - np.trace(r4[2:, 2:]))
        disc = dl**2 + np.linalg.det(h)
        g = np.sqrt(0.5 + 0.5 * np.sqrt(dl**2 / disc))
        w = h / (2 * g * np.sqrt(disc))
        return (w @ np.diag([1 / g, g]))[:, 0]

    zeta = np.array([0.01, -0.002, 0, 0])
    eta = np.array([0.3, 0.05, 0, 0])
    ix = [0, 1, 4, 5]
    for nu_x, right in ((0.05, False), (0.12, True)):
        r = one_turn(zeta, eta, nu_x, 0.17, 0.069)
        z_paper = paper_w(r[np.ix_(ix, ix)])
        assert np.allclose(z_paper, zeta[:2], atol=1e-12) is right


def test_eigen_method_handles_x_y_coupling_and_edwards_teng_refuses_it():
    rng = np.random.default_rng(RNG_SEED + 6)
    zeta = rng.normal(size=4) * 0.02
    eta = rng.normal(size=4) * 0.3
    r = one_turn(zeta, eta, 0.23, 0.17, 0.069, coupling=random_symplectic(rng, 4, 0.2))
    a = closed_orbit_dispersion(r, "eigen")
    assert rel(a.zeta, zeta) < 1e-11 and rel(a.eta, eta) < 1e-11
    rbar = decoupled_map(r, a.zeta, a.eta, a.zeta, a.eta)
    assert max(np.abs(rbar[:4, 4:]).max(), np.abs(rbar[4:, :4]).max()) < 1e-12
    with pytest.raises(MadcrabError, match="vertical plane is coupled"):
        closed_orbit_dispersion(r, "edwards-teng")


def test_small_synchrotron_tune_with_large_crab_dispersion():
    # A horizontal eigenvector with a large delta component must not be taken for the
    # longitudinal mode (docs/physics.md, mode identification by symplectic norm).
    zeta = np.array([-0.0125, 0.0, 0, 0])
    eta = np.array([0.8, 0.3, 0, 0])
    r = one_turn(zeta, eta, 0.08, 0.06, 0.005, bx=0.5, bz=400.0)
    a = closed_orbit_dispersion(r, "eigen")
    assert rel(a.zeta, zeta) < 1e-10 and rel(a.eta, eta) < 1e-10
    assert np.isclose(a.tunes[2], 0.005) and np.isclose(a.tunes[0], 0.08)


def test_unstable_one_turn_maps_raise_naming_the_mode():
    # Longitudinal: no RF (z-delta block is a drift: lambda = 1, 1).
    r = sl.block_diag(rotation(1.0, 3.0), rotation(2.0, 2.0), [[1.0, -0.5], [0.0, 1.0]])
    with pytest.raises(UnstableLatticeError, match="longitudinal") as info:
        closed_orbit_dispersion(r)
    assert info.value.plane == "z"
    with pytest.raises(UnstableLatticeError, match="longitudinal"):
        closed_orbit_dispersion(r, "edwards-teng")
    # Horizontal: hyperbolic x block (|lambda| != 1).
    hyper = np.array([[np.cosh(0.3), np.sinh(0.3)], [np.sinh(0.3), np.cosh(0.3)]])
    r = sl.block_diag(hyper, rotation(2.0, 2.0), rotation(0.4, 30.0))
    with pytest.raises(UnstableLatticeError, match="horizontal") as info:
        closed_orbit_dispersion(r)
    assert "1.349858808" in str(info.value)  # e^0.3, the eigenvalue off the unit circle
    with pytest.raises(UnstableLatticeError, match="horizontal"):
        closed_orbit_dispersion(r, "edwards-teng")


def test_edwards_teng_stability_criterion():
    """A strong x-z sum-resonance coupling: (cos mu_x - cos mu_z)^2 + det H <= 0."""
    mux, muz = 2 * np.pi * 0.3, 2 * np.pi * 0.7  # cos mu_x = cos mu_z: on the resonance
    r4 = np.zeros((4, 4))
    r4[:2, :2] = rotation(mux, 1.0)
    r4[2:, 2:] = rotation(muz, 1.0)
    k = np.eye(4)
    k[1, 2] = k[3, 0] = 0.05  # a thin crab-like kick with k_zeta = 0.05
    r = np.eye(6)
    r[np.ix_([0, 1, 4, 5], [0, 1, 4, 5])] = r4 @ k
    assert symplecticity_error(r) < 1e-15
    with pytest.raises(UnstableLatticeError):
        closed_orbit_dispersion(r, "edwards-teng")
    with pytest.raises(UnstableLatticeError):
        closed_orbit_dispersion(r, "eigen")


def test_bad_input_is_a_madcrab_error():
    with pytest.raises(MadcrabError, match="6x6"):
        propagate_dispersion(np.eye(4), np.zeros(4), np.zeros(4))
    with pytest.raises(MadcrabError, match="unknown method"):
        closed_orbit_dispersion(np.eye(6), method="pt")
    assert J6.shape == (6, 6)
