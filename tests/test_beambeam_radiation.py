"""Lumped radiation damping and quantum excitation (madcrab.beambeam.RadiationDamping).

Tracked with the 6-D linear one-turn map of a real lattice file (crab_ir_ideal.seq with
the Table EIC-CDR electron optics, crab cavities on: the modes at the IP are x-z
coupled), no beam-beam. References: the set equilibrium, and the exact exponential of
damping without excitation.
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest

import madcrab
from madcrab.beambeam import RadiationDamping, matched_gaussian, normal_mode_matrix
from madcrab.errors import MadcrabError
from madcrab.optics.maps import one_turn_map

LATTICE = Path(__file__).resolve().parent.parent / "lattices" / "crab_ir_ideal.seq"
EMIT = (20e-9, 1.3e-9)
SIGMA_Z, SIGMA_DELTA = 0.02, 5.5e-4
THETA_C = 12.5e-3


@pytest.fixture(scope="module")
def ring_map():
    lat = madcrab.load(str(LATTICE))
    for key, value in {"beta_star": 0.55, "beta_star_y": 0.056, "on_crab": 1}.items():
        lat.vars[key] = value
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the arc MATRIX's 2e-10 non-symplecticity
        return one_turn_map(lat, at="ip")


def _track(m, rad, coords, turns, every=1):
    """Track ``turns`` turns; mode emittances after turns every-1, 2 every-1, ..."""
    hist = np.empty((turns // every, 3))
    for t in range(turns):
        coords[:] = m @ coords
        rad.track(coords)
        if (t + 1) % every == 0:
            hist[(t + 1) // every - 1] = rad.mode_emittances(coords)
    return hist


def test_converges_to_the_set_equilibrium(ring_map):
    """From a beam 1.5 times too large, after 3 horizontal damping times the mode
    emittances (averaged over the next 3: statistical error ~0.5% with 8000 particles),
    sigma_z and sigma_delta at the IP are the set values within 2% and sigma_x is the
    crabbed size sqrt(eps_x beta* + theta_c^2 sigma_z^2)."""
    tau = (200.0, 200.0, 100.0)   # scaled from Table EIC-CDR's 4000 / 4000 / 2000 turns
    rad = RadiationDamping.from_one_turn_map(ring_map, tau, *EMIT, SIGMA_Z, SIGMA_DELTA,
                                             seed=1)
    eps = np.array([*EMIT, SIGMA_Z * SIGMA_DELTA])
    coords = matched_gaussian(rad.w, 1.5 * eps, 8000, rng=2)
    hist = _track(ring_map, rad, coords, 1200, every=10)   # 6 damping times
    late = hist[-60:].mean(axis=0)                          # the last 600 turns
    np.testing.assert_allclose(late, eps, rtol=0.02)
    assert np.all(hist[-60:].min(axis=0) > 0.95 * eps)     # not below the equilibrium
    sx = np.std(coords[0])
    assert sx == pytest.approx(math.sqrt(EMIT[0] * 0.55 + (THETA_C * SIGMA_Z) ** 2), rel=0.03)
    assert np.std(coords[4]) == pytest.approx(SIGMA_Z, rel=0.03)
    assert np.std(coords[5]) == pytest.approx(SIGMA_DELTA, rel=0.03)


def test_grows_from_a_point_beam_to_the_equilibrium(ring_map):
    tau = (200.0, 200.0, 100.0)
    rad = RadiationDamping.from_one_turn_map(ring_map, tau, *EMIT, SIGMA_Z, SIGMA_DELTA,
                                             seed=3)
    coords = np.zeros((6, 8000))
    hist = _track(ring_map, rad, coords, 1200, every=10)
    eps = np.array([*EMIT, SIGMA_Z * SIGMA_DELTA])
    np.testing.assert_allclose(hist[-60:].mean(axis=0), eps, rtol=0.02)
    # expected growth eps (1 - lambda^(2t)) after one damping time: 1 - e^-2 = 0.865
    assert hist[19, 0] / eps[0] == pytest.approx(1 - math.exp(-2.0), rel=0.03)


def test_pure_damping_is_the_amplitude_exponential(ring_map):
    """Without excitation every particle's mode amplitude shrinks by exp(-t / tau): after
    tau turns the emittances are exp(-2) of the start (a deterministic map; 1e-7 allows
    for the 2e-10 non-symplecticity of the file's arc MATRIX over 80 turns)."""
    tau = (50.0, 80.0, 30.0)
    rad = RadiationDamping.from_one_turn_map(ring_map, tau, *EMIT, SIGMA_Z, SIGMA_DELTA,
                                             quantum_excitation=False)
    coords = matched_gaussian(rad.w, (1e-8, 1e-9, 1e-5), 500, rng=4)
    start = rad.mode_emittances(coords)
    hist = _track(ring_map, rad, coords, 80)
    for k in range(3):
        t = int(tau[k])
        assert hist[t - 1, k] / start[k] == pytest.approx(math.exp(-2.0), rel=1e-7)


def test_normal_mode_matrix_is_symplectic_and_normalises(ring_map):
    from madcrab.symplectic import J6

    w = normal_mode_matrix(ring_map)
    assert np.abs(w.T @ J6 @ w - J6).max() < 1e-9
    # in normal-mode coordinates the one-turn map is three rotations
    r = np.linalg.inv(w) @ ring_map @ w
    for k in range(3):
        blk = r[2 * k:2 * k + 2, 2 * k:2 * k + 2]
        np.testing.assert_allclose(blk.T @ blk, np.eye(2), atol=1e-9)
    off = r.copy()
    for k in range(3):
        off[2 * k:2 * k + 2, 2 * k:2 * k + 2] = 0
    assert np.abs(off).max() < 1e-9


def test_bad_parameters_are_reported(ring_map):
    w = normal_mode_matrix(ring_map)
    with pytest.raises(MadcrabError, match="damping times"):
        RadiationDamping(w, (4000, 0, 2000), (1e-9, 1e-9, 1e-5))
    with pytest.raises(MadcrabError, match="emittances"):
        RadiationDamping(w, (4000, 4000, 2000), (1e-9, -1e-9, 1e-5))
