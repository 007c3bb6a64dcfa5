"""Weak-strong beam-beam element (madcrab.beambeam) against independent references.

- one slice's kick against direct numerical integration of the Gaussian's field;
- the boost round trip and the symplecticity of the whole element (finite differences);
- the small-amplitude tune shift from tracking (FFT) against the beam-beam parameter of
  the beam parameters (Table EIC-CDR: xi = 0.09 / 0.10), through a one-turn map of a
  real lattice file (madcrab.optics.maps.one_turn_map);
- luminosity: crabbed crossing = head-on (hourglass integral), uncrabbed = Piwinski;
- peer check with xfields' BeamBeamBiGaussian3D, particle by particle (xfields compiles
  its kernel here, minutes: run with ``MADCRAB_XFIELDS_PEER=1 pytest -m slow``).
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import pytest
from helpers import field_by_q_integral
from hypothesis import given, settings
from hypothesis import strategies as st

import madcrab
from madcrab.beam import EMASS, Beam
from madcrab.beambeam import BeamBeam, StrongBeam, boost, crabbed_centroid, inverse_boost
from madcrab.beambeam.luminosity import (
    beam_beam_parameter,
    hourglass_luminosity,
    piwinski_factor,
)
from madcrab.errors import MadcrabError
from madcrab.optics.maps import one_turn_map

LATTICES = Path(__file__).resolve().parent.parent / "lattices"
R_E = 2.8179403262e-15  # classical electron radius [m], CODATA 2018
THETA_C = 12.5e-3       # half crossing angle of Table EIC-CDR (25 mrad full)


def electrons(npart: float = 1.7203e11) -> Beam:
    return Beam(particle="electron", mass=EMASS, charge=-1.0, energy=10.0, npart=npart)


def eic_protons(**kw) -> StrongBeam:
    """The 275 GeV proton bunch of Table EIC-CDR."""
    args = dict(population=0.6881e11, sigma_z=0.06, beta_x=0.80, beta_y=0.072,
                emit_x=11.3e-9, emit_y=1.0e-9, crab="harmonic2", crab_frequency=200e6)
    args.update(kw)
    return StrongBeam(**args)


# ----------------------------------------------------------------------------- one slice
@pytest.mark.parametrize("sigma_x, sigma_y", [(95e-6, 8.5e-6), (8.5e-6, 95e-6),
                                              (30e-6, 30e-6), (30e-6, 30.01e-6)])
def test_one_slice_kick_vs_integrated_field(sigma_x, sigma_y):
    """Head-on, one slice, no hourglass, particle at the slice's z: the kick is
    -2 N r_e / (beta gamma) times the field of the unit Gaussian (numerical integral)."""
    sb = eic_protons(sigma_z=1e-3, emit_x=None, emit_y=None, sigma_x=sigma_x,
                     sigma_y=sigma_y, n_slices=1, hourglass=False, crab="off")
    bb = BeamBeam(sb, theta_c=0.0)
    beam = electrons()
    rng = np.random.default_rng(3)
    pts = rng.normal(0.0, 1.0, (2, 12)) * np.array([[sigma_x], [sigma_y]]) * 2.5
    coords = np.zeros((6, pts.shape[1]))
    coords[0], coords[2] = pts
    bb.track(coords, beam)
    k = -2.0 * sb.population * R_E / (beam.beta * beam.gamma)
    for j in range(pts.shape[1]):
        ref = k * field_by_q_integral(pts[0, j], pts[1, j], sigma_x, sigma_y)
        np.testing.assert_allclose(coords[[1, 3], j], ref, rtol=2e-9)
    np.testing.assert_array_equal(coords[[0, 2]], pts)  # S = 0: no position change


# ----------------------------------------------------------------------------- boost
@settings(max_examples=50, deadline=None)
@given(phi=st.floats(-0.1, 0.1), alpha=st.floats(0, 2 * math.pi),
       seed=st.integers(0, 2**31))
def test_boost_round_trip(phi, alpha, seed):
    rng = np.random.default_rng(seed)
    c = rng.normal(0, 1, (6, 20)) * np.array([[1e-3], [1e-4], [1e-3], [1e-4], [0.05], [1e-3]])
    c0 = c.copy()
    boost(c, phi, alpha)
    inverse_boost(c, phi, alpha)
    np.testing.assert_allclose(c, c0, rtol=0, atol=1e-15)


def _jacobian(f, x0, h):
    cols = []
    for i in range(6):
        dp = x0.copy()
        dm = x0.copy()
        dp[i] += h[i]
        dm[i] -= h[i]
        cols.append((f(dp) - f(dm)) / (2 * h[i]))
    return np.stack(cols, axis=1)


def test_element_is_symplectic():
    """The synchro-beam map with boost, hourglass and crossing is symplectic (its
    Jacobian by central differences satisfies M^T J M = J), on a few particles."""
    from madcrab.symplectic import J6

    bb = BeamBeam(eic_protons(crab="single"), theta_c=THETA_C)
    beam = electrons()
    scale = np.array([1e-4, 2e-4, 1e-5, 2e-4, 0.02, 5e-4])
    rng = np.random.default_rng(7)

    def f(v):
        c = v.reshape(6, 1).copy()
        bb.track(c, beam)
        return c[:, 0]

    for _ in range(3):
        x0 = rng.normal(0, 1, 6) * scale
        x0[0] -= THETA_C * x0[4]
        m = _jacobian(f, x0, 1e-4 * scale)
        err = m.T @ J6 @ m - J6
        # measured 2e-9 (central differences, steps 1e-4 sigma); |M - 1| ~ 1
        assert np.abs(err).max() < 2e-8, err


# ----------------------------------------------------------------------------- strong beam
def test_strong_beam_slices_and_crab_models():
    sb = eic_protons(n_slices=11)
    z = sb.slice_z
    assert np.all(np.diff(z) < 0)                         # head first
    assert sb.slice_population.sum() == pytest.approx(sb.population, rel=1e-14)
    assert z.mean() == pytest.approx(0.0, abs=1e-15)
    # equal-charge centroids: the sliced second moment tends to sigma_z^2 from below
    big = eic_protons(n_slices=2001).slice_z
    assert np.mean(big**2) == pytest.approx(sb.sigma_z**2, rel=2e-3)
    assert np.mean(z**2) < sb.sigma_z**2
    # second harmonic: flat to O(z^5); single harmonic: theta_c k^2 z^3 / 6
    k = sb.crab_wavenumber
    zz = np.array([1e-3, 2e-3])
    single = crabbed_centroid(zz, THETA_C, k, "single")
    np.testing.assert_allclose(single, THETA_C * k**2 * zz**3 / 6, rtol=1e-4)
    h2 = crabbed_centroid(zz, THETA_C, k, "harmonic2")
    assert np.all(np.abs(h2) < 1e-3 * np.abs(single))
    np.testing.assert_allclose(crabbed_centroid(zz, THETA_C, k, "off"), math.tan(THETA_C) * zz)
    # the boost maps the lab centroid to x*
    lab = sb.slice_x_lab(THETA_C)
    np.testing.assert_allclose(lab + math.tan(THETA_C) * z, sb.x_star(z, THETA_C), atol=1e-18)


def test_reslicing_keeps_the_beam():
    sb = eic_protons(n_slices=11)
    bb = BeamBeam(sb, theta_c=THETA_C, n_slices=5)
    assert bb.n_slices == 5 and sb.n_slices == 11
    assert (bb.strong_beam.sigma_x, bb.strong_beam.emit_y) == (sb.sigma_x, sb.emit_y)


def test_bad_input_is_reported():
    with pytest.raises(MadcrabError, match="exactly one of emit_x"):
        StrongBeam(population=1e11, sigma_z=0.06, beta_x=0.8, beta_y=0.07, emit_y=1e-9)
    with pytest.raises(MadcrabError, match="sigma_z must be positive"):
        eic_protons(sigma_z=-1.0)
    with pytest.raises(MadcrabError, match="unknown crab model"):
        eic_protons(crab="triple")
    with pytest.raises(MadcrabError, match="half crossing angle"):
        BeamBeam(eic_protons(), theta_c=2.0)
    with pytest.raises(MadcrabError, match="shape"):
        BeamBeam(eic_protons(), theta_c=THETA_C).track(np.zeros((4, 3)), electrons())


# ----------------------------------------------------------------------------- tune shift
def _fft_tune(signal: np.ndarray) -> float:
    """Tune of a turn-by-turn signal: the peak of its Hann-windowed FFT, refined by
    maximising the windowed Fourier amplitude |sum x_t w_t exp(-2 pi i Q t)| between the
    neighbouring bins (NAFF-like; ~1e-8 on a clean sinusoid of 1024 turns)."""
    from scipy.optimize import minimize_scalar

    n = len(signal)
    win = np.hanning(n)
    sig = (signal - signal.mean()) * win
    k = int(np.argmax(np.abs(np.fft.rfft(sig))[1:-1])) + 1
    t = np.arange(n)

    def minus_amp(q):
        return -abs(np.sum(sig * np.exp(-2j * np.pi * q * t)))

    res = minimize_scalar(minus_amp, bounds=((k - 1) / n, (k + 1) / n), method="bounded",
                          options={"xatol": 1e-10})
    return float(res.x)


def _ring(settings: dict):
    lat = madcrab.load(str(LATTICES / "crab_ir_ideal.seq"))
    for key, value in settings.items():
        lat.vars[key] = value
    return one_turn_map(lat, at="ip")


def test_small_amplitude_tune_shift_is_xi():
    """Thin strong bunch (one slice, head-on): the tune of a small-amplitude
    particle obeys cos(2 pi Q) = cos(2 pi Q0) - 2 pi xi sin(2 pi Q0) (paper Eq. linearBB,
    1/f = 4 pi xi / beta*), with xi from the beam parameters (Table EIC-CDR)."""
    q0x, q0y, bx, by = 0.08, 0.06, 0.55, 0.056
    m = _ring({"nu_x": q0x, "nu_y": q0y, "beta_star": bx, "beta_star_y": by,
               "on_crab": 0})
    # One slice: a thin lens (several slices of a bunch of length l add a thick-lens
    # correction ~ l / f to 1/f: 2e-3 already for l = 0.1 mm).
    sb = eic_protons(sigma_z=1e-6, crab="off", n_slices=1)
    bb = BeamBeam(sb, theta_c=0.0)
    beam = electrons()
    xi_x = beam_beam_parameter(sb.population, -1.0, beam.p0c_ev, bx, sb.sigma_x, sb.sigma_y)
    xi_y = beam_beam_parameter(sb.population, -1.0, beam.p0c_ev, by, sb.sigma_y, sb.sigma_x)
    assert xi_x == pytest.approx(0.09, rel=0.03) and xi_y == pytest.approx(0.10, rel=0.03)
    c = np.zeros((6, 1))
    c[0, 0], c[2, 0] = 1e-3 * sb.sigma_x, 1e-3 * sb.sigma_y
    turns = 1024
    xs = np.empty(turns)
    ys = np.empty(turns)
    for t in range(turns):
        bb.track(c, beam)
        c[:] = m @ c
        xs[t], ys[t] = c[0, 0], c[2, 0]
    for q0, xi, sig in ((q0x, xi_x, xs), (q0y, xi_y, ys)):
        expected = math.acos(math.cos(2 * math.pi * q0)
                             - 2 * math.pi * xi * math.sin(2 * math.pi * q0)) / (2 * math.pi)
        assert _fft_tune(sig) == pytest.approx(expected, abs=2e-6)


# ----------------------------------------------------------------------------- luminosity
def _weak_bunch(n, beta, emit, sigma_z, sigma_delta, crabbed, seed=11):
    rng = np.random.default_rng(seed)
    c = np.empty((6, n))
    for k, (b, e) in enumerate(zip(beta, emit, strict=True)):
        c[2 * k] = rng.normal(0, math.sqrt(e * b), n)
        c[2 * k + 1] = rng.normal(0, math.sqrt(e / b), n)
    c[4] = rng.normal(0, sigma_z, n)
    c[5] = rng.normal(0, sigma_delta, n)
    if crabbed:  # the weak ring's ideal crab: x = -theta_c z at the IP
        c[0] -= math.tan(THETA_C) * c[4]
    return c


def test_crabbed_crossing_is_head_on_with_hourglass():
    """Crab cavities in both rings (ideal weak crab, second-harmonic strong crab): the
    geometric luminosity (kicks off: no pinch) equals the head-on value with the
    hourglass (Gauss-Hermite integral of the two bunches' sizes at the collision points)
    within 1%."""
    beam = electrons()
    sb = eic_protons(n_slices=15)
    beta_e, emit_e = (0.55, 0.056), (20e-9, 1.3e-9)
    n = 100_000
    lum = {}
    for theta, crabbed in ((THETA_C, True), (0.0, False)):
        bb = BeamBeam(sb, theta_c=theta, revolution_frequency=1.0, n_bunches=1, kicks=False)
        c = _weak_bunch(n, beta_e, emit_e, 0.02, 5.5e-4, crabbed)
        bb.track(c, beam)
        lum[theta] = bb.monitor_values()["luminosity"]
    ref = hourglass_luminosity(beam.npart, sb.population, 1.0, emit_e, beta_e,
                               (sb.emit_x, sb.emit_y), (sb.beta_x, sb.beta_y), 0.02, 0.06)
    assert lum[THETA_C] == pytest.approx(ref, rel=0.01)
    assert lum[THETA_C] == pytest.approx(lum[0.0], rel=0.002)


def test_uncrabbed_crossing_loses_the_piwinski_factor():
    """No crab cavities in either ring, no hourglass (large beta*, same sizes): the
    geometric luminosity (kicks off) is the head-on value times the Piwinski factor
    (0.18 here)."""
    beam = electrons()
    big = 100.0
    sx_p, sy_p, sx_e, sy_e = 95e-6, 8.5e-6, 105e-6, 8.5e-6
    sb = StrongBeam(population=0.6881e11, sigma_z=0.06, beta_x=big, beta_y=big,
                    sigma_x=sx_p, sigma_y=sy_p, n_slices=101, crab="off")
    c = _weak_bunch(40_000, (big, big), (sx_e**2 / big, sy_e**2 / big), 0.02, 5.5e-4,
                    crabbed=False)
    bb0 = BeamBeam(sb, theta_c=0.0, revolution_frequency=1.0, n_bunches=1, kicks=False)
    bb1 = BeamBeam(sb, theta_c=THETA_C, revolution_frequency=1.0, n_bunches=1, kicks=False)
    c0 = c.copy()
    bb0.track(c0, beam)
    bb1.track(c, beam)
    ratio = bb1.monitor_values()["luminosity"] / bb0.monitor_values()["luminosity"]
    factor = piwinski_factor(THETA_C, 0.02, 0.06, sx_e, sx_p)
    assert factor == pytest.approx(0.18, abs=0.01)
    assert ratio == pytest.approx(factor, rel=0.01)


# ----------------------------------------------------------------------------- xfields peer
@pytest.mark.slow
@pytest.mark.skipif(not os.environ.get("MADCRAB_XFIELDS_PEER"),
                    reason="xfields compiles its kernel here (3-10 min on 2 shared cores, "
                    "over the slow-test budget): set MADCRAB_XFIELDS_PEER=1")
def test_kicks_agree_with_xfields(xtrack_compiling):
    """Same weak particles, same strong slices (passed to xfields in the accelerator
    frame, boosted by xfields itself) and the same half angle: after one crossing every
    coordinate's change agrees with xfields' BeamBeamBiGaussian3D to 1e-9 relative per
    particle (absolute floor 1e-15: xfields' pzeta <-> delta conversion). xfields' older
    e and eps0 (CODATA 2014) are corrected with its scale_strength."""
    pytest.importorskip("xfields")
    xp = pytest.importorskip("xpart")

    beam = electrons()
    sb = eic_protons(n_slices=11)
    rng = np.random.default_rng(1)
    n = 2000
    c0 = _weak_bunch(n, (0.55, 0.056), (20e-9, 1.3e-9), 0.02, 5.5e-4, crabbed=True,
                     seed=5)
    c0[:4] *= 3.0   # reach far into the non-linear field
    c0[0] += rng.normal(0, 50e-6, n)
    c = c0.copy()
    bb = BeamBeam(sb, theta_c=THETA_C)
    bb.track(c, beam)
    el = bb.to_xfields()
    p = xp.Particles(mass0=EMASS * 1e9, q0=-1, p0c=beam.p0c_ev, x=c0[0], px=c0[1],
                     y=c0[2], py=c0[3], zeta=c0[4], delta=c0[5])
    el.track(p)
    ref = np.array([p.x, p.px, p.y, p.py, p.zeta, p.delta])
    d_mine, d_ref = c - c0, ref - c0
    for i, name in enumerate(("x", "px", "y", "py", "z", "delta")):
        err = np.abs(d_mine[i] - d_ref[i]) - 1e-9 * np.abs(d_ref[i])
        assert np.all(err <= 1e-15), (name, float(err.max()))
    assert np.abs(d_ref[1]).max() > 1e-5   # the kicks are real


@pytest.mark.slow
@pytest.mark.skipif(not os.environ.get("MADCRAB_XFIELDS_PEER"),
                    reason="xfields compiles its kernel here: set MADCRAB_XFIELDS_PEER=1")
def test_many_turns_agree_with_xfields(xtrack_compiling):
    """The ideal EIC case (lattices/eic_ws_cdr.toml) turn by turn: the 6-D one-turn map,
    the crossing (madcrab's element or xfields' through BeamBeam.to_xfields) and the
    lumped radiation with the same random numbers. The two runs are the same dynamical
    system: after 400 turns every particle agrees to 1e-8 of the beam size (round-off
    grows by e every ~50 turns; the runs part for good after ~2000 turns, from where on
    only their statistics can be compared: examples/ws_vs_xfields.py)."""
    pytest.importorskip("xfields")
    xp = pytest.importorskip("xpart")
    import warnings

    from madcrab.beambeam import matched_gaussian
    from madcrab.beambeam.case import build, read_case
    from madcrab.beambeam.radiation import RadiationDamping

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        s = build(read_case(LATTICES / "eic_ws_cdr.toml"), seed=1)
    el = s.beambeam.to_xfields()

    def xfields_crossing(c):
        p = xp.Particles(mass0=EMASS * 1e9, q0=s.beam.charge, p0c=s.beam.p0c_ev, x=c[0],
                         px=c[1], y=c[2], py=c[3], zeta=c[4], delta=c[5])
        el.track(p)
        c[:] = np.array([p.x, p.px, p.y, p.py, p.zeta, p.delta])

    out = []
    for crossing in (lambda c: s.beambeam.track(c, s.beam), xfields_crossing,
                     lambda c: None):
        rad = RadiationDamping(s.w, s.radiation.damping_turns, s.emittances, seed=7)
        c = matched_gaussian(s.w, s.emittances, 500, rng=3)
        for _ in range(400):
            c[:] = s.one_turn_map @ c
            crossing(c)
            rad.track(c)
        out.append(c)
    size = out[1].std(axis=1)
    assert np.all(np.abs(out[0] - out[1]) <= 1e-8 * size[:, None])
    # without the crossing the particles are elsewhere: the beam-beam force is there
    assert np.abs(out[2] - out[1]).max(axis=1)[[1, 3]].min() > 0.1 * size[[1, 3]].min()


def test_blocks_do_not_change_the_result(monkeypatch):
    """The element's NumPy path works on blocks of particles (cache); any block size
    gives the same coordinates bit for bit and the same luminosity and head-on-frame
    sizes. (The compiled path has no blocks: tests/test_beambeam_jit.py.)"""
    import madcrab.beambeam.interaction as inter

    beam = electrons()
    c0 = _weak_bunch(1000, (0.55, 0.056), (20e-9, 1.3e-9), 0.02, 5.5e-4, crabbed=True)
    out = []
    for chunk in (inter._CHUNK, 7):
        monkeypatch.setattr(inter, "_CHUNK", chunk)
        bb = BeamBeam(eic_protons(), theta_c=THETA_C, revolution_frequency=1.0,
                      engine="numpy")
        c = c0.copy()
        bb.track(c, beam)
        out.append((c, bb.monitor_values()))
    np.testing.assert_array_equal(out[0][0], out[1][0])
    for key in ("luminosity", "sigma_x_star", "sigma_y_star"):
        assert out[0][1][key] == pytest.approx(out[1][1][key], rel=1e-12)


def test_lost_particles_lower_the_luminosity():
    """A tracker passes only the alive particles: with half of them gone the luminosity
    (kicks off, same particles) halves."""
    beam = electrons()
    c = _weak_bunch(2000, (0.55, 0.056), (20e-9, 1.3e-9), 0.02, 5.5e-4, crabbed=True)
    bb = BeamBeam(eic_protons(), theta_c=THETA_C, revolution_frequency=1.0, kicks=False)
    bb.track(c, beam)
    full = bb.monitor_values()["luminosity"]
    half = c[:, ::2].copy()
    bb.track(half, beam)
    ref = BeamBeam(eic_protons(), theta_c=THETA_C, revolution_frequency=1.0, kicks=False)
    ref.track(half, beam)   # the same 1000 particles as a whole bunch
    assert bb.monitor_values()["luminosity"] == pytest.approx(
        0.5 * ref.monitor_values()["luminosity"], rel=1e-12)
    assert bb.monitor_values()["luminosity"] == pytest.approx(0.5 * full, rel=0.1)
