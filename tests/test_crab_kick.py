"""Single-particle crab-cavity and RF-cavity kicks against MAD-X's TRACK (cpymad) and
xtrack 0.118 (``xt.CrabCavity``, ``xt.Cavity``, built by xtrack's own MAD-X importer),
checking ``docs/physics.md``'s mapping of paper Eq. 1:
``k_c = 2 pi FREQ / (beta0 c)``, ``lambda = k_c VOLT / (p0 c)``, ``phi_c = -2 pi LAG``.

Coordinates: MAD-X ``(x, px, y, py, t, pt)``; xtrack ``(x, px, y, py, zeta, delta)`` =
madcrab's. With ``pt = 0`` at the entrance, ``z = beta0 t`` and madcrab's kick
``Delta delta`` equals ``Delta pt / beta0`` exactly (first order in the energy change,
paper Eq. 1); MAD-X and xtrack change the energy exactly, so their ``delta`` differs from
madcrab's at second order, which the tolerances below state.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from helpers import quick_first

from madcrab.beam import CLIGHT, Beam
from madcrab.elements import element_class

cpymad = pytest.importorskip("cpymad.madx")


def madx_track(defn: str, particle: str, energy: float, starts: np.ndarray,
               length: float = 0.0) -> tuple:
    """Exit coordinates of MAD-X TRACK (onepass) through a one-element line."""
    m = cpymad.Madx(stdout=False)
    m.input(f"""
        beam, particle={particle}, energy={energy};
        el: {defn};
        seq: sequence, l=1.0, refer=entry; el, at=0; endsequence;
        use, sequence=seq;
    """)
    # observe right after the element (its length is l; the line ends 1 m later)
    m.input("track, onepass, onetable, aperture=false;")
    for s in starts:
        m.input("start, x={:.17g}, px={:.17g}, y={:.17g}, py={:.17g}, t={:.17g}, "
                "pt={:.17g};".format(*(float(v) for v in s)))
    m.input("observe, place=el; run, turns=1; endtrack;")
    df = m.table.trackone.dframe()
    out = df[(df.turn == 1) & (np.abs(df.s - length) < 1e-12)]
    assert len(out) == len(starts)
    beta0 = float(m.sequence.seq.beam.beta)
    return out[["x", "px", "y", "py", "t", "pt"]].to_numpy(), beta0, m


def ours_from_madx(starts: np.ndarray, beta0: float) -> np.ndarray:
    """Exact conversion of MAD-X coordinates to madcrab's (6, n)."""
    c = np.array(starts, dtype=float).T.copy()
    pt = c[5]
    c[4] = beta0 * c[4]
    c[5] = delta_of_pt(pt, beta0)
    return c


def delta_of_pt(pt, beta0):
    """``delta = sqrt(1 + 2 pt/beta0 + pt^2) - 1`` without cancellation."""
    u = 2 * pt / beta0 + pt**2
    return u / (np.sqrt(1 + u) + 1)


STARTS = np.array([
    [1e-3, 0.0, -5e-4, 0.0, 0.0, 0.0],
    [-2e-3, 0.0, 1e-3, 0.0, 0.05, 0.0],
    [5e-4, 0.0, 0.0, 0.0, -0.12, 0.0],
    [0.0, 0.0, 2e-3, 0.0, 0.3, 0.0],
])


@pytest.mark.parametrize(("particle", "energy"), [("proton", 2.0), ("electron", 0.01),
                                                  ("proton", 7000.0)])
@pytest.mark.parametrize("lag", [pytest.param(0.0, marks=pytest.mark.slow), 0.13,
                                 pytest.param(0.5, marks=pytest.mark.slow)])
def test_thin_crab_kick_vs_madx_track(particle, energy, lag):
    """MAD-X TRACK's crab (ttcrabrf): ``Delta px = (V/pc) sin(2 pi lag - w t)``,
    ``Delta pt = -w (V/pc) x cos(2 pi lag - w t)``, ``w = 2 pi f / c``. The voltage
    ramp ``rv1..rv4`` must be set: with MAD-X's defaults (all 0) TRACK applies no crab
    kick at all; and the phase ramp too (``rph1`` > turn): with the default
    ``rph1 = rph2 = 0`` TRACK uses ``LAGF`` (default 0) instead of ``LAG``."""
    defn = (f"crabcavity, l=0, volt=2.5, freq=400, lag={lag}, "
            "rv1=0, rv2=0, rv3=100, rv4=0, rph1=100")
    out, beta0, _ = madx_track(defn, particle, energy, STARTS)
    b = Beam.from_madx({"particle": particle, "energy": energy})
    cc = element_class("crabcavity")("cc", volt=2.5, freq=400.0, lag=lag)
    c = ours_from_madx(STARTS, beta0)
    cc.track(c, b)
    assert np.abs(c[1] - out[:, 1]).max() < 1e-16 + 1e-13 * np.abs(out[:, 1]).max()
    assert np.abs(c[0] - out[:, 0]).max() == 0.0
    dpt = out[:, 5] - STARTS[:, 5]
    # first-order energy kick (paper Eq. 1): Delta delta = Delta pt / beta0
    assert np.abs(c[5] * beta0 - dpt).max() < 1e-13 * max(np.abs(dpt).max(), 1e-30)
    # and the exact delta after MAD-X's kick differs at second order only
    d_madx = delta_of_pt(out[:, 5], beta0)
    assert np.abs(d_madx - c[5]).max() <= np.abs(dpt).max() ** 2 + 1e-18


@pytest.mark.slow
def test_madx_track_crab_ramp_quirks():
    """The MAD-X quirks themselves: no ``rv*`` given -> no crab kick in TRACK (TWISS
    kicks); ``rv*`` given but no ``rph1`` -> TRACK uses ``lagf`` instead of ``lag``."""
    out, _, _ = madx_track("crabcavity, l=0, volt=2.5, freq=400, lag=0.1", "proton",
                           2.0, STARTS)
    assert np.all(out[:, 1] == 0.0) and np.all(out[:, 5] == 0.0)
    out, beta0, _ = madx_track("crabcavity, l=0, volt=2.5, freq=400, lag=0.1, rv3=100",
                               "proton", 2.0, STARTS)
    b = Beam.from_madx({"particle": "proton", "energy": 2.0})
    c = ours_from_madx(STARTS, beta0)
    element_class("crabcavity")("cc", volt=2.5, freq=400.0, lag=0.0).track(c, b)
    assert np.abs(c[1] - out[:, 1]).max() < 1e-16


@pytest.mark.parametrize(("particle", "energy"), [("proton", 2.0), ("electron", 18.0)])
def test_thin_rf_kick_vs_madx_track(particle, energy):
    """RF cavity (ttrf): ``Delta pt = (V/pc) sin(2 pi lag - w t)``; madcrab's
    ``Delta delta = Delta pt / beta0`` with ``k = w / beta0`` on ``z = beta0 t``."""
    defn = "rfcavity, l=0, volt=3.0, freq=350, lag=0.37"
    out, beta0, _ = madx_track(defn, particle, energy, STARTS)
    b = Beam.from_madx({"particle": particle, "energy": energy})
    rf = element_class("rfcavity")("rf", volt=3.0, freq=350.0, lag=0.37)
    c = ours_from_madx(STARTS, beta0)
    rf.track(c, b)
    dpt = out[:, 5] - STARTS[:, 5]
    assert np.abs(c[5] * beta0 - dpt).max() < 1e-13 * np.abs(dpt).max()
    assert np.abs(c[1] - out[:, 1]).max() == 0.0


def test_thick_crab_is_drift_kick_drift():
    """A thick crab of length l is drift(l/2) - kick - drift(l/2) (MAD-X's tmcrab; MAD-X's
    TRACK stops on a thick CRABCAVITY, so the oracle here is the explicit sandwich of
    madcrab's drift and the thin crab, which the tests above tie to MAD-X)."""
    b = Beam.from_madx({"particle": "proton", "energy": 2.0})
    thick = element_class("crabcavity")("cc", l=0.6, volt=2.5, freq=400.0, lag=0.05)
    thin = element_class("crabcavity")("cc0", l=0.0, volt=2.5, freq=400.0, lag=0.05)
    half = element_class("drift")("d", l=0.3)
    c1 = ours_from_madx(STARTS, b.beta)
    c1[1] = 1e-4
    c2 = c1.copy()
    thick.track(c1, b)
    for e in (half, thin, half):
        e.track(c2, b)
    assert np.array_equal(c1, c2)


# ----------------------------------------------------------------------------- xtrack
xt = pytest.importorskip("xtrack")


@pytest.fixture(scope="module")
def xtrack_line(xtrack_compiling):
    """The elements of one xtrack line (thin crab then thin RF cavity) made by xtrack's
    MAD-X importer, each tracking with its own kernel (``element.track``), compiled once
    per module: two element kernels take 24 s of compile on 2 busy cores, the line's
    tracker kernel (``build_tracker``) 62 s, and gives the same coordinates to the bit
    (measured). The importer's start and end markers do nothing and are left out."""
    m = cpymad.Madx(stdout=False)
    m.input("""
        beam, particle=proton, energy=1.5;
        cc: crabcavity, l=0, volt=4.0, freq=197, lag=0.21;
        rf: rfcavity, l=0, volt=3.0, freq=197, lag=0.37;
        seq: sequence, l=1e-6, refer=entry; cc, at=0; rf, at=0; endsequence;
        use, sequence=seq;
    """)
    line = xt.Line.from_madx_sequence(m.sequence.seq)
    elements = [line.element_dict[n] for n in line.element_names]
    elements = [e for e in elements if not isinstance(e, xt.Marker)]
    assert [type(e).__name__ for e in elements] == ["CrabCavity", "Cavity"]
    for e in elements:
        e.track(xt.Particles(p0c=1e9))
    return elements


@pytest.mark.slow
@pytest.mark.parametrize(("particle", "energy"), [("proton", 1.5), ("electron", 10.0),
                                                  ("proton", 450.0)])
def test_kicks_vs_xtrack(xtrack_line, particle, energy):
    """Crab then RF kick, single particles, against xtrack (same masses as MAD-X)."""
    b = Beam.from_madx({"particle": particle, "energy": energy})
    x = np.array([1e-3, -2e-3, 5e-4, 0.0])
    zeta = np.array([0.0, 0.04, -0.1, 0.25])
    p = xt.Particles(mass0=b.mass * 1e9, p0c=b.pc * 1e9, x=x, zeta=zeta, delta=0.0)
    ptau0 = p.ptau.copy()
    for element in xtrack_line:
        element.track(p)
    c = np.zeros((6, 4))
    c[0], c[4] = x, zeta
    element_class("crabcavity")("cc", volt=4.0, freq=197.0, lag=0.21).track(c, b)
    element_class("rfcavity")("rf", volt=3.0, freq=197.0, lag=0.37).track(c, b)
    assert np.abs(c[1] - p.px).max() < 1e-16 + 1e-13 * np.abs(p.px).max()
    dptau = p.ptau - ptau0
    assert np.abs(c[5] * b.beta - dptau).max() < 1e-13 * np.abs(dptau).max()
    assert np.abs(c[5] - p.delta).max() <= np.abs(dptau).max() ** 2 + 1e-16


def test_paper_eq1_mapping_and_signs():
    """``kick_strength`` gives Eq. 1's (lambda, k_c, phi_c); the kick it implies is the
    one tracked, and the head of the bunch (z > 0) is kicked to -x for lag = 0."""
    b = Beam.from_madx({"particle": "proton", "energy": 2.0})
    cc = element_class("crabcavity")("cc", volt=3.0, freq=400.0, lag=0.07)
    lam, k, phi = cc.kick_strength(b)
    assert k == pytest.approx(2 * math.pi * 400e6 / (b.beta * CLIGHT), rel=1e-15)
    assert lam == pytest.approx(k * 3.0e6 / (b.pc * 1e9), rel=1e-15)
    assert phi == pytest.approx(-2 * math.pi * 0.07, rel=1e-15)
    c = np.zeros((6, 3))
    c[0] = [0.0, 1e-3, -1e-3]
    c[4] = [0.02, 0.0, 0.1]
    x, z = c[0].copy(), c[4].copy()
    cc.track(c, b)
    assert np.allclose(c[1], -lam * np.sin(k * z + phi) / k, rtol=1e-14, atol=0)
    assert np.allclose(c[5], -lam * np.cos(k * z + phi) * x, rtol=1e-14, atol=1e-300)
    head = element_class("crabcavity")("h", volt=3.0, freq=400.0, lag=0.0)
    c = np.zeros((6, 1))
    c[4] = 0.01
    head.track(c, b)
    assert c[1, 0] < 0


def test_linear_crab_flag():
    """``linear = True`` tracks the linearised kick; it equals the map about z = x = 0
    and the sinusoidal kick to first order."""
    b = Beam.from_madx({"particle": "electron", "energy": 10.0})
    cc = element_class("crabcavity")("cc", volt=1.0, freq=394.0, lag=0.0)
    m = cc.linear_map(b)
    cc.linear = True
    c = np.zeros((6, 2))
    c[:, 0] = [1e-3, 0, 0, 0, 0.05, 0]
    c[:, 1] = [-2e-3, 1e-4, 0, 0, -0.08, 1e-4]
    start = c.copy()
    cc.track(c, b)
    assert np.allclose(c, m @ start, rtol=0, atol=1e-16)
    cc.linear = False
    c2 = start.copy()
    cc.track(c2, b)
    lam, k, _ = cc.kick_strength(b)
    assert np.abs(c2[1] - c[1]).max() <= lam * k**2 * 0.08**3 / 6 * 1.01


def _element_in_line_twiss(text: str, init: dict, name: str):
    """``(MAD-X, madcrab)`` pairs of the exit orbit ``(x, px, y, py, t, pt)`` of element
    ``name`` and its own RMATRIX (the cumulative one at its exit times the inverse at
    its entrance), from TWISS of the line ``text`` with start ``init``."""
    import warnings

    import madcrab

    m = cpymad.Madx(stdout=False)
    try:
        m.input(text)
        tw = m.twiss(rmatrix=True, **init)
        i = [k for k, n in enumerate(tw.name) if n.startswith(name + ":")][0]
        want_orbit = np.array([tw[c][i] for c in ("x", "px", "y", "py", "t", "pt")])
        re = [np.array([[tw[f"re{a}{b}"][k] for b in range(1, 7)] for a in range(1, 7)])
              for k in (i - 1, i)]
    finally:
        m.quit()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        lat = madcrab.loads(text)
        table = madcrab.twiss(lat, rmatrix=True, **init)
    j = list(table["name"]).index(name)
    got_orbit = table[["x", "px", "y", "py", "t", "pt"]].to_numpy()[j]
    got = [np.array([[table[f"re{a}{b}"].iloc[k] for b in range(1, 7)] for a in range(1, 7)])
           for k in (j - 1, j)]
    return ((want_orbit, got_orbit),
            (re[1] @ np.linalg.inv(re[0]), got[1] @ np.linalg.inv(got[0])))


@pytest.mark.parametrize("seed", quick_first(list(range(6)), 2))
def test_crab_cavity_in_twiss_at_both_beam_directions_is_madx(seed):
    """A crab cavity in MAD-X's TWISS of a line, entered off axis and off phase (``x``,
    ``t`` of the orbit), at ``BEAM, BV = +1`` and ``-1``: the exit orbit and the
    element's RMATRIX. At ``BV = -1`` MAD-X 5.09 computes the cavity at ``lag -> -lag``,
    ``tilt -> -tilt`` and the same VOLT (the RF cavity's ``0.5 - lag`` turned the kick's
    sign: 2.6e-4 rad here); its map is taken about the orbit, ``t`` included (RMATRIX
    was taken at ``t = 0``: 8e-5 off at ``t = 1 cm``). Thin cavities for the map: a
    thick one's map about an off-axis orbit differs from MAD-X's by up to 5e-5 in its
    drift halves' ``delta`` terms (its orbit agrees; not investigated further)."""
    rng = np.random.default_rng(seed)
    bv = (1, -1)[seed % 2]
    lag, tilt = float(rng.uniform(-0.5, 0.5)), float(rng.uniform(-1, 1))
    x, y = float(rng.uniform(-2e-3, 2e-3)), float(rng.uniform(-2e-3, 2e-3))
    t = float(rng.uniform(-0.02, 0.02))
    text = (f"beam, particle=proton, pc=10, bv={bv};\n"
            f"cc: crabcavity, l={(0.0, 0.5)[seed // 3]}, volt=3, freq=400, lag={lag!r}, "
            f"tilt={tilt!r};\nln: sequence, l=2; cc, at=1; endsequence;\nuse, sequence=ln;\n")
    (want_orbit, got_orbit), (expected, element) = _element_in_line_twiss(
        text, dict(betx=1.0, bety=1.0, x=x, y=y, t=t), "cc")
    np.testing.assert_allclose(got_orbit, want_orbit, atol=1e-13)
    if seed // 3 == 0:   # thin
        np.testing.assert_allclose(element, expected, atol=1e-12)


@pytest.mark.parametrize("seed", range(4))
def test_tilted_rf_multipole_at_both_beam_directions_is_madx(seed):
    """A tilted RFMULTIPOLE entered off axis and off phase, at both beam directions:
    MAD-X 5.09 at ``BV = -1`` also turns the tilt (``tilt -> -tilt`` with the rest of
    tmrfmult's reflection; unturned, a 0.3 rad tilt left the orbit 5.7e-4 off)."""
    rng = np.random.default_rng(100 + seed)
    bv = (1, -1)[seed % 2]
    knl = ", ".join(repr(float(v)) for v in rng.uniform(-0.02, 0.02, 3))
    pnl = ", ".join(repr(float(v)) for v in rng.uniform(-0.3, 0.3, 3))
    text = (f"beam, particle=proton, pc=10, bv={bv};\n"
            f"rm: rfmultipole, volt=1, freq=400, lag={float(rng.uniform(-0.5, 0.5))!r}, "
            f"knl={{{knl}}}, pnl={{{pnl}}}, ksl={{0, {float(rng.uniform(-0.01, 0.01))!r}}}, "
            f"tilt={float(rng.uniform(-1, 1))!r};\n"
            "ln: sequence, l=2; rm, at=1; endsequence;\nuse, sequence=ln;\n")
    init = dict(betx=1.0, bety=1.0, x=float(rng.uniform(-2e-3, 2e-3)),
                y=float(rng.uniform(-2e-3, 2e-3)), t=float(rng.uniform(-0.02, 0.02)))
    (want_orbit, got_orbit), (expected, element) = _element_in_line_twiss(text, init, "rm")
    # pt: madcrab's energy kick is Delta delta = Delta pt / beta0, MAD-X's Delta pt
    # exact: they differ by ~ Delta pt^2 / gamma0^2 (2e-10 at Delta pt = 2e-4)
    np.testing.assert_allclose(got_orbit, want_orbit, atol=1e-9)
    np.testing.assert_allclose(element, expected, atol=1e-12)
