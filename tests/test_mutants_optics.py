"""Exact properties of the optics that kill the mistakes mutation testing planted
(``benchmarks/mutation.py``): each test has an independent oracle, never a stored output.

- Edwards-Teng functions propagated along a COUPLED ring equal the periodic solution of
  the one-turn map taken at each point (``M_s = C_s M C_s^-1``): two different computations
  of the same functions. Dropping ``det(E)`` from ``betx`` (a planted mistake of the
  mutation-testing issue) breaks it, since ``det E != 1`` once x and y couple.
- Normal modes: for an uncoupled ring, the normal-mode betas, alphas and phases are the
  Twiss functions the ring was built with; the unstable mode reported is the right one.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg as sl
from helpers import rotation

from madcrab.optics.normal_modes import eigenmodes, synchrotron_tune
from madcrab.optics.twiss import edwards_teng_periodic, propagate_edwards_teng
from madcrab.symplectic import symplectic_inverse

SEED = 20261217


def normalising(beta: float, alpha: float) -> np.ndarray:
    """``B`` with ``B R(mu) B^-1`` the Twiss rotation of ``(beta, alpha)``."""
    return np.array([[math.sqrt(beta), 0.0], [-alpha / math.sqrt(beta), 1 / math.sqrt(beta)]])


def coupled_ring(rng: np.random.Generator, n: int = 12, skew: float = 0.02) -> np.ndarray:
    """``(n, 6, 6)`` element maps of a ring with tunes near (0.28, 0.17): matched arcs
    ``B_(i+1) R(mu_i) B_i^-1`` between points of random ``beta``, ``alpha``, each followed
    by a thin skew quadrupole (``px += k y``, ``py += k x``, ``|k| <= skew``)."""
    twiss = [[(rng.uniform(2, 30), rng.uniform(-1.5, 1.5)) for _ in range(2)]
             for _ in range(n)]
    twiss.append(twiss[0])
    mus = [rng.dirichlet(np.ones(n)) * 2 * math.pi * q for q in (0.28, 0.17)]
    maps = []
    for i in range(n):
        arc = np.eye(6)
        for p in range(2):
            b_in, b_out = normalising(*twiss[i][p]), normalising(*twiss[i + 1][p])
            arc[2 * p:2 * p + 2, 2 * p:2 * p + 2] = (b_out @ rotation(mus[p][i], 1.0)
                                                     @ np.linalg.inv(b_in))
        kick = np.eye(6)
        k = skew * rng.uniform(-1, 1)
        kick[1, 2] = kick[3, 0] = k
        maps.append(kick @ arc)
    return np.stack(maps)


def cumulative(maps: np.ndarray) -> np.ndarray:
    out, m = [], np.eye(6)
    for r in maps:
        m = r @ m
        out.append(m)
    return np.stack(out)


@pytest.mark.parametrize("seed", range(4))
def test_coupled_edwards_teng_propagation_equals_local_periodic_solution(seed):
    rng = np.random.default_rng(SEED + seed)
    cum = cumulative(coupled_ring(rng))
    init = edwards_teng_periodic(cum[-1])
    locals_ = [edwards_teng_periodic(c @ cum[-1] @ symplectic_inverse(c)) for c in cum]
    prop = propagate_edwards_teng(cum, init, init["r0"])
    det_e = np.linalg.det(cum[:, 0:2, 0:2] - cum[:, 0:2, 2:4] @ init["r0"])
    assert np.abs(det_e - 1).max() > 1e-3, "the draw is not coupled enough to test det(E)"
    for key in ("betx", "alfx", "bety", "alfy"):
        want = np.array([loc[key] for loc in locals_])
        np.testing.assert_allclose(prop[key], want, rtol=1e-9, atol=1e-9, err_msg=key)
    for i in range(2):
        for j in range(2):
            want = np.array([loc["r0"][i, j] for loc in locals_])
            np.testing.assert_allclose(prop[f"r{i + 1}{j + 1}"], want, atol=1e-9)
    # the phase advance over the turn is the tune of each mode: cos mu of the periodic
    # solution, and the same fraction as the eigen-tune of the one-turn map
    for plane in ("x", "y"):
        q = prop[f"mu{plane}"][-1]
        assert math.cos(2 * math.pi * q) == pytest.approx(init[f"cosmu{plane}"], abs=1e-10)


def test_coupled_edwards_teng_tunes_are_the_eigen_tunes():
    """Independent of Edwards-Teng: its ``cos mu`` of a coupled one-turn map are the
    cosines of the eigen-tunes of the map (numpy's eigenvalues)."""
    rng = np.random.default_rng(SEED + 10)
    maps = coupled_ring(rng)
    m = cumulative(maps)[-1]
    et = edwards_teng_periodic(m)
    m6 = m.copy()
    m6[4:6, 4:6] = rotation(2 * math.pi * 0.01, 10.0)  # a longitudinal mode far from both
    _, q = eigenmodes(m6)
    assert sorted([et["cosmux"], et["cosmuy"]]) == pytest.approx(
        sorted(np.cos(2 * math.pi * q[:2])), abs=1e-10)


def test_synchrotron_tune_is_the_distance_to_the_nearest_integer():
    """Either sense of rotation in (z, delta) gives the same ``Qs``."""
    for q in (0.03, 0.97, 1.03, -0.03, 0.5):
        assert synchrotron_tune(q) == pytest.approx(0.03 if q != 0.5 else 0.5, abs=1e-12)


def test_normal_mode_optics_of_an_uncoupled_ring_are_its_twiss_functions():
    """Without coupling, mode k's ``beta_kk``, ``alfa_kk`` are the periodic Twiss functions
    of plane k at every point (from each local one-turn map: ``beta = M12 / sin mu``,
    ``alpha = (M11 - M22) / (2 sin mu)``), the cross-plane betas vanish and the phase
    advance over the turn is the tune."""
    rng = np.random.default_rng(SEED + 30)
    n = 9
    twiss = [[(rng.uniform(1, 20), rng.uniform(-1, 1)) for _ in range(3)] for _ in range(n)]
    twiss.append(twiss[0])
    mus = [rng.dirichlet(np.ones(n)) * 2 * math.pi * q for q in (0.31, 0.22, 0.03)]
    maps = np.tile(np.eye(6), (n, 1, 1))
    for i in range(n):
        for k in range(3):
            maps[i, 2 * k:2 * k + 2, 2 * k:2 * k + 2] = (
                normalising(*twiss[i + 1][k]) @ rotation(mus[k][i], 1.0)
                @ np.linalg.inv(normalising(*twiss[i][k])))
    cum = cumulative(maps)
    from madcrab.optics.normal_modes import normal_mode_optics
    v, q = eigenmodes(cum[-1])
    opt = normal_mode_optics(cum, v)
    for i, c in enumerate(cum):
        local = c @ cum[-1] @ symplectic_inverse(c)
        for k in range(3):
            b = local[2 * k:2 * k + 2, 2 * k:2 * k + 2]
            sin_mu = math.sin(2 * math.pi * q[k])
            assert opt[f"beta{k + 1}{k + 1}"][i] == pytest.approx(b[0, 1] / sin_mu, rel=1e-9)
            assert opt[f"alfa{k + 1}{k + 1}"][i] == pytest.approx(
                (b[0, 0] - b[1, 1]) / (2 * sin_mu), abs=1e-9)
    for key in ("beta12", "beta21", "beta13", "beta31", "beta23", "beta32"):
        np.testing.assert_allclose(opt[key], 0.0, atol=1e-20)
    for k in range(3):
        assert opt[f"mu{k + 1}"].shape == (n,)
        # the phase advance of each element, accumulated: what the ring was built with
        np.testing.assert_allclose(opt[f"mu{k + 1}"], np.cumsum(mus[k]) / (2 * math.pi),
                                   atol=1e-10)
        assert opt[f"mu{k + 1}"][-1] == pytest.approx(q[k], abs=1e-10)


@pytest.mark.parametrize(("block", "worst"), [
    (np.diag([1.5, 1 / 1.5]), 1.5),          # symplectic, hyperbolic: the mode that grows
    (0.5 * np.eye(2), 0.5),                   # damped (not symplectic)
])
def test_unstable_mode_reported_is_the_unstable_one(block, worst):
    """The error names the unstable plane (x here: y and z are stable rotations) and gives
    the eigenvalues off the unit circle, not those of a stable mode."""
    from madcrab.errors import UnstableLatticeError
    m = sl.block_diag(block, rotation(1.0, 2.0), rotation(0.1, 30.0))
    with pytest.raises(UnstableLatticeError, match="unstable") as info:
        eigenmodes(m)
    moduli = np.abs(np.atleast_1d(info.value.value))
    assert worst == pytest.approx(moduli.max() if worst > 1 else moduli.min(), rel=1e-12)
    assert np.all(np.abs(moduli - 1) > 0.1)
    assert "horizontal" in str(info.value) and f"{worst:.6g}" in str(info.value)


def test_line_chromaticity_is_the_derivative_of_the_line_phase_advance():
    """A line's ``dq1, dq2`` (MAD-X: dQ/dPT with the initial conditions held) equal the
    central difference of the end phase advance of the same line at ``deltap = +-h``,
    computed by separate Twiss runs (agreement ~1e-5 expected: forward vs central
    difference, ``h = 1e-5``; tolerance 1e-3)."""
    import warnings

    from helpers import lattice_path

    import madcrab
    from madcrab.optics.twiss import twiss
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", madcrab.MadxWarning)
        lat = madcrab.load(lattice_path("fodo_ring.seq"))
    lat.vars["v_rf"] = 0.0
    init = {"betx": 12.0, "alfx": 0.4, "bety": 7.0, "alfy": -0.3}
    line = twiss(lat, **init)
    h = 1e-5
    plus = twiss(lat, deltap=h, chrom=False, **init)
    minus = twiss(lat, deltap=-h, chrom=False, **init)
    for q, mu in (("dq1", "mux"), ("dq2", "muy")):
        # d/dPT = d/(beta0 ddelta); beta0 = 1 - 1.5e-8 for these 3 GeV positrons
        want = (plus[mu].iloc[-1] - minus[mu].iloc[-1]) / (2 * h)
        assert line.attrs[q] == pytest.approx(want, abs=1e-3), q
        assert abs(want) > 0.1


def test_two_component_dispersions_are_the_4d_case_for_stacks_too():
    """``(x, px)``-only dispersions mean ``y = py = 0`` (the paper's 4-D case), for one
    vector and for a stack of them."""
    from helpers import random_symplectic

    from madcrab.optics.dispersion import propagate_dispersion
    rng = np.random.default_rng(SEED + 40)
    r = np.stack([random_symplectic(rng, 6, 0.2) for _ in range(3)])
    z2, e2 = rng.normal(size=(3, 2)) * 0.1, rng.normal(size=(3, 2)) * 0.1
    pad = np.zeros((3, 2))
    got = propagate_dispersion(r, z2, e2)
    want = propagate_dispersion(r, np.hstack([z2, pad]), np.hstack([e2, pad]))
    for g, w in zip(got, want, strict=True):
        np.testing.assert_allclose(g, w, atol=1e-14)
    one = propagate_dispersion(r[1], z2[1], e2[1])
    for g, w in zip(one, want, strict=True):
        np.testing.assert_allclose(g, w[1], atol=1e-14)
