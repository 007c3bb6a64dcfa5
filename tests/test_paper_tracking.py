"""The paper's tracking results without beam-beam (Sec. III), as short runs.

Figures ``comparison``, ``beamSizeEvolutionInMomentumLeakage`` and
``beamSizeEvolutionInCrabLeakage``; the full-size runs and their figures are
``examples/track_comparison.py``, ``examples/track_momentum_leakage.py`` and
``examples/track_crab_leakage.py`` (the shared pieces: ``examples/track_common.py``).

Oracles: the paper's analytic results -- Eq. (40) dispersionBeforeCollision1stOrder,
Eq. (47) ketaDef (the amplitude is set by ``d d' + r56``), Eq. (68)
closedOrbitDispersionFromCrabLeakage -- and the eigen-tunes of the one-turn map
(numpy ``eigvals``) for the beat period. Tolerances are statistical, from the sample
size ``N`` (stated at each assertion), plus, where the paper's result is first order,
the size of what it neglects.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples"))
from track_common import TABLE_INITIAL_SIZE as T  # noqa: E402
from track_common import (
    envelope_period,
    load_lattice,
    paper_beam_at_ip,
    single_pass_before_collision,
    track_envelope,
)

from madcrab.optics.maps import one_turn_map  # noqa: E402


def _beam(lat, n, seed):
    return paper_beam_at_ip(lat, n, seed, T["theta_c"], T["sigma_x"], T["sigma_px"],
                            T["sigma_z"], T["sigma_delta"])


def _eigen_tunes(lat) -> np.ndarray:
    """Fractional eigen-tunes of the one-turn map at the IP (numpy, independent of the
    tracker): three values in [0, 0.5]."""
    ev = np.linalg.eigvals(one_turn_map(lat, at="ip"))
    return np.sort(np.abs(np.angle(ev[np.imag(ev) > 0])) / (2 * np.pi))


def test_fig_comparison_eta_head_on_follows_first_order_line():
    """Fig. comparison: ``eta_x = <x delta>/sigma_delta^2`` (Eq. (42), head-on frame by
    Eq. (9) lorentzBoost) of a beam taken IP -> CCB (R_b^-1), kicked by the sinusoidal
    crab kick and brought back (R_b), against ``r56`` (CCB -> IP): the analytic line
    ``theta_c (d d' + r56)`` of Eq. (40) (with ``lambda_b = theta_c / Lambda``) within
    4 standard errors of the regression slope, ``std(x - eta delta) / (sigma_delta
    sqrt(N))`` (about 1.4 mm at N = 20000); the first-order line differs from the
    exact Eq. (39) by ``O(lambda_b d) ~ 1e-3`` relative, far below that."""
    n, theta = 20000, 12.5e-3
    r56s = np.linspace(-2.0, 4.0, 7)
    measured, errors = [], []
    for k, r56 in enumerate(r56s):
        lat = load_lattice("crab_ir_dispersion", r56_ir=r56)
        assert lat.vars["d_cc"] == 1 and lat.vars["dp_cc"] == 1
        eta, err = single_pass_before_collision(lat, n, seed=10 + k, theta_c=theta)
        measured.append(eta)
        errors.append(err)
    measured, errors = np.array(measured), np.array(errors)
    line = theta * (1.0 * 1.0 + r56s)
    assert np.all(np.abs(measured - line) < 4 * errors), (measured, line, errors)
    # the slope d eta / d r56 is theta_c (the test fails if r56 did not enter)
    slope = np.polyfit(r56s, measured, 1)[0]
    assert abs(slope - theta) < 4 * errors.max() / np.std(r56s) / np.sqrt(len(r56s))


def _rms_envelope(d, dp, r56, n, turns, seed, nu_x=0.08):
    lat = load_lattice("crab_ir_dispersion", d_cc=d, dp_cc=dp, r56_ir=r56, nu_x=nu_x,
                       nu_z=0.069, beta_cc=T["beta_cc"], beta_star=T["beta_star"],
                       f_cc=T["f_cc"])
    df = track_envelope(lat, _beam(lat, n, seed), turns, T["theta_c"])
    return lat, df["sigma_xh"].to_numpy()


def test_fig_momentum_leakage_amplitude_set_by_d_dprime_plus_r56():
    """Fig. beamSizeEvolutionInMomentumLeakage, amplitude: the head-on horizontal
    envelope oscillates with an amplitude set by ``d d' + r56`` (Eq. (47) ketaDef).

    Measured: ``A = sqrt(<sigma_x^2>_turns - sigma_x0^2)`` over 300 turns at
    ``nu_x = 0.08, nu_z = 0.069``, N = 3000 particles, independent seeds (seen: A =
    2.73 sigma_x0 at ``d d' + r56 = 2``).

    - ``d' = 0`` (then ``d`` enters only at order ``lambda d ~ 1e-3``): ``(d, r56) =
      (0, 2)`` and ``(1, 2)`` agree within the statistics. The envelope is linear in
      the initial second moments, each with relative error ``sqrt(2/N) = 2.6 %``, so
      ``A^2`` has at most ``2.6 % (sigma0^2 + A^2) / A^2 = 3 %``, ``A`` 1.5 %, the
      ratio of two 2.1 %: bound 8 % (4 sigma).
    - ``d' != 0``: ``(1, 1, 1)``, ``(2, 1, 0)`` agree with ``(0, 0, 2)`` to 30 % (seen:
      +17 %, +19 %): first order only; a crab kick where the dispersion slope ``d'``
      is also changes the betatron map at the IP by ``theta_c d' sqrt(beta_cc /
      beta*) ~ 0.28`` relative (the paper's approximate R_t2 drops it).
    - ``d d' + r56 = 0``: no oscillation (``A < 0.2 sigma0``; seen 0.09); ``= 4``:
      ``A`` at least 1.6 times that of ``= 2`` (seen 1.96, the first-order scaling 2).
    """
    n, turns, s0 = 3000, 300, T["sigma_x"]

    def amp(d, dp, r56, seed):
        _, s = _rms_envelope(d, dp, r56, n, turns, seed)
        return np.sqrt(max(np.mean(s ** 2) - s0 ** 2, 0.0))

    a_0_2 = amp(0, 0, 2, 1)
    a_1_0_2 = amp(1, 0, 2, 2)
    assert abs(a_1_0_2 / a_0_2 - 1) < 0.08, (a_0_2, a_1_0_2)
    a_111 = amp(1, 1, 1, 3)
    a_210 = amp(2, 1, 0, 4)
    for a in (a_111, a_210):
        assert abs(a / a_0_2 - 1) < 0.30, (a_0_2, a_111, a_210)
    assert amp(0, 0, 0, 5) < 0.2 * s0
    assert amp(0, 0, 4, 6) > 1.6 * a_0_2


def test_fig_momentum_leakage_period_is_the_beat_of_the_tunes():
    """Fig. beamSizeEvolutionInMomentumLeakage, period: the slow envelope period (FFT
    peak below 0.05/turn of sigma_x over 600 turns, N = 2000, ``(d, d', r56) = (0, 0,
    2)``) is ``1/|nu_1 - nu_2|`` of the one-turn map's eigen-tunes within the spectral
    resolution (a quarter bin, ``P^2 / (4 * 600)`` turns), and near ``1/|nu_x - nu_z|``
    (= 90.9 turns at ``nu_x = 0.08``; within 10 %, the weak-coupling statement)."""
    turns = 600
    lat, s = _rms_envelope(0, 0, 2, 2000, turns, 7)
    period = envelope_period(s)
    nu = _eigen_tunes(lat)        # (nu_y, nu_z-like, nu_x-like)
    beat = 1.0 / abs(nu[2] - nu[1])
    assert abs(period - beat) < beat ** 2 / (4 * turns), (period, beat)
    assert abs(period * abs(0.08 - 0.069) - 1) < 0.10, period


@pytest.mark.slow
def test_fig_momentum_leakage_near_resonance_peaks_near_turn_500():
    """Near ``nu_x = 0.07, nu_z = 0.069`` (the paper's Fig.; N = 1500, 1000 turns,
    ``(d, d', r56) = (0, 0, 0.5)``, weak coupling) the envelope grows many-fold and
    first peaks at half the beat period ``1 / (2 |nu_1 - nu_2|)`` of the one-turn map's
    eigen-tunes (numpy) within 10 %; that half period is near the paper's turn 500
    (``1 / (2 |nu_x - nu_z|)``) within 15 % (the coupling moves the eigen-tunes apart:
    about 440 turns here; with ``d d' + r56 = 2`` they split to a 220-turn half period).
    The first peak is the maximum over turns below 1.5 half periods."""
    lat, s = _rms_envelope(0, 0, 0.5, 1500, 1000, 8, nu_x=0.07)
    nu = _eigen_tunes(lat)
    half = 0.5 / abs(nu[2] - nu[1])
    first = int(np.argmax(s[:int(1.5 * half)])) + 1
    assert s.max() > 5 * T["sigma_x"]
    assert abs(first / half - 1) < 0.10, (first, half)
    assert abs(half / 500 - 1) < 0.15, half


def test_fig_crab_leakage_half_degree_drives_xz_envelope():
    """Fig. beamSizeEvolutionInCrabLeakage: ``Psi_b = pi/2 + 0.5 deg`` at ``nu_x = 0.07,
    nu_z = 0.069`` (``crab_ir_phase.seq``, Table initialSize; N = 2000, 700 turns).

    - The envelope grows notably (peak > 2.5 sigma_x0); with ``dpsi_b = 0`` it stays
      within the statistics (``sigma_x`` within 4 sqrt(1/(2N)) = 6 % of sigma_x0).
    - At the peak the beam carries twice the closed-orbit crab dispersion of Eq. (68)
      (the unmatched beam lacks it at turn 0 and the deviation turns over in one beat):
      ``sigma_max^2 = sigma_x0^2 + (2 zeta_co sigma_z)^2``, to 15 % in ``sigma_max``
      (Eq. (68) is the weak-coupling approximation) -- and x is correlated with z
      (``|r_xz| > 0.8``), not with delta (``|r_xdelta| < 0.15``; the sample correlation
      of independent variables has standard error ``1/sqrt(N) = 2 %``).
    """
    n, turns = 2000, 700
    lat = load_lattice("crab_ir_phase", dpsi_b=np.radians(0.5), nu_x=0.07, nu_z=0.069)
    assert lat.vars["beta_star"] == T["beta_star"] and lat.vars["f_cc"] == T["f_cc"]
    df = track_envelope(lat, _beam(lat, n, 11), turns, T["theta_c"])
    s = df["sigma_xh"].to_numpy()
    i = int(np.argmax(s))
    # Eq. (65) kzetaDef and Eq. (68), mu = 2 pi nu
    psi_b, psi_a = np.pi / 2 + np.radians(0.5), np.pi / 2
    k_zeta = -T["theta_c"] * (1 / np.tan(psi_a) + 1 / np.tan(psi_b)) / T["beta_star"]
    mu_x, mu_z = 2 * np.pi * 0.07, 2 * np.pi * 0.069
    zeta_co = T["beta_star"] * k_zeta * np.sin(mu_x) / (2 * abs(np.cos(mu_x) - np.cos(mu_z)))
    expected = np.hypot(T["sigma_x"], 2 * zeta_co * T["sigma_z"])
    assert s[i] > 2.5 * T["sigma_x"]
    assert abs(s[i] / expected - 1) < 0.15, (s[i], expected)
    assert abs(df["corr_xh_z"].iloc[i]) > 0.8
    assert abs(df["corr_xh_delta"].iloc[i]) < 0.15

    lat0 = load_lattice("crab_ir_phase", dpsi_b=0.0, nu_x=0.07, nu_z=0.069)
    s0 = track_envelope(lat0, _beam(lat0, n, 12), turns, T["theta_c"])["sigma_xh"]
    assert np.all(np.abs(s0.to_numpy() / T["sigma_x"] - 1) < 4 / np.sqrt(2 * n))


def test_envelope_follows_one_turn_map_covariance():
    """Independent of the tracker: the second moments of the beam propagated by the
    numpy one-turn map at the IP, ``Sigma_n = M^n Sigma_0 M^nT`` (``Sigma_0`` the
    sample covariance of the very particles tracked, so no sampling error enters), give
    the head-on ``sigma_x`` of the tracked beam turn by turn, for the momentum leakage
    near resonance (``nu_x = 0.07``, ``d d' + r56 = 0.5``, 600 turns, N = 1000) and the
    crab leakage (0.5 deg). The head-on frame is the boost's Jacobian at the origin
    (complex step). What remains is the sinusoidal crab kick's curvature: relative
    ``(k_c sigma_z)^2 / 2 ~ 0.4 %`` at 200 MHz, bound 2 %."""
    from madcrab.beambeam.boost import boost

    z = np.zeros((6, 6), complex) + 1e-30j * np.eye(6)
    boost(z, T["theta_c"])
    jb = z.imag / 1e-30                       # Jacobian of the boost at the origin
    cases = [("crab_ir_dispersion", dict(d_cc=0, dp_cc=0, r56_ir=0.5, beta_cc=T["beta_cc"],
                                         beta_star=T["beta_star"], f_cc=T["f_cc"])),
             ("crab_ir_phase", dict(dpsi_b=np.radians(0.5)))]
    for name, kw in cases:
        lat = load_lattice(name, nu_x=0.07, nu_z=0.069, **kw)
        c = _beam(lat, 1000, 13)
        s = track_envelope(lat, c, 600, T["theta_c"])["sigma_xh"].to_numpy()
        m = one_turn_map(lat, at="ip")
        d = c - c.mean(axis=1, keepdims=True)
        sig = d @ d.T / c.shape[1]
        lin = np.empty(600)
        for t in range(600):
            sig = m @ sig @ m.T
            lin[t] = np.sqrt((jb @ sig @ jb.T)[0, 0])
        assert lin.max() > 3 * T["sigma_x"]          # the case does oscillate
        assert np.abs(s / lin - 1).max() < 0.02, (name, np.abs(s / lin - 1).max())
