"""Element linear maps against live MAD-X (cpymad): one element in a line,
``twiss, betx=1, bety=1, rmatrix``; MAD-X's ``re11..re66`` at the element's exit,
converted from ``(x, px, y, py, t, pt)`` to ``(x, px, y, py, z, delta)`` with
``S R S^-1``, ``S = diag(1, 1, 1, 1, beta0, 1/beta0)`` (oracle: MAD-X 5.09's TWISS).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from corpus import madx, madx_elements, recipe

cpymad = pytest.importorskip("cpymad.madx")

from madcrab.beam import Beam  # noqa: E402
from madcrab.elements import element_class, from_madx_map  # noqa: E402

BEAMS = {
    "p2": ("proton", 2.0),          # beta0 = 0.883: r56 and RF depend on beta0
    "p7000": ("proton", 7000.0),
    "e0.01": ("electron", 0.01),    # beta0 = 0.9987
    "e18": ("electron", 18.0),
}


def madx_value(v) -> str:
    if isinstance(v, (list, tuple)):
        return "{" + ", ".join(repr(float(x)) for x in v) + "}"
    if isinstance(v, bool):
        return "true" if v else "false"
    return repr(float(v))


_SESSIONS: dict = {}
_COUNT = [0]


def _session(beam: str, pre: str):
    """One MAD-X process per (beam, options): starting MAD-X dominates the run time."""
    key = (beam, pre)
    if key not in _SESSIONS:
        particle, energy = BEAMS[beam]
        m = cpymad.Madx(stdout=False)
        m.input(f"beam, particle={particle}, energy={energy}; {pre}")
        _SESSIONS[key] = m
    return _SESSIONS[key]


def madx_element_map(keyword: str, params: dict, beam: str, deltap: float = 0.0,
                     pre: str = "", orbit: dict | None = None):
    """``(RE, exit orbit (x, px, y, py, t, pt), beta0, madx)`` of one element in MAD-X."""
    m = _session(beam, pre)
    _COUNT[0] += 1
    name, seq = f"el{_COUNT[0]}", f"seq{_COUNT[0]}"
    attrs = ", ".join(f"{k}={madx_value(v)}" for k, v in params.items())
    length = float(params.get("l", 0.0))
    m.input(f"""
        {name}: {keyword}{', ' + attrs if attrs else ''};
        {seq}: sequence, l={length + 0.1!r}, refer=entry;
        {name}, at=0;
        endsequence;
        use, sequence={seq};
    """)
    kw = {"betx": 1, "bety": 1, "rmatrix": True}
    if deltap:
        kw["deltap"] = repr(float(deltap))
    for k, v in (orbit or {}).items():
        kw[k] = repr(float(v))
    m.twiss(**kw)
    df = m.table.twiss.dframe()
    row = [i for i, n in enumerate(df.name) if n.split(":")[0] == name][0]
    re = np.array([[df[f"re{i}{j}"].iloc[row] for j in range(1, 7)] for i in range(1, 7)])
    orb = np.array([df[c].iloc[row] for c in ("x", "px", "y", "py", "t", "pt")])
    beta0 = float(m.sequence[seq].beam.beta)
    m.elements_name = name  # for the tests that read the element back
    return re, orb, beta0, m


def ours(keyword: str, params: dict, beam: str):
    particle, energy = BEAMS[beam]
    b = Beam.from_madx({"particle": particle, "energy": energy})
    cls = element_class(keyword)
    return cls("el", keyword=keyword, **params), b


def relerr(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.abs(a - b).max() / max(1.0, np.abs(b).max()))


# (id, keyword, params, beams); parameters random-but-physical, fixed for reproducibility
rng = np.random.default_rng(20261215)
CASES = [
    ("drift", "drift", {"l": 3.7}, list(BEAMS)),
    ("quad_f", "quadrupole", {"l": 1.3, "k1": 0.71}, list(BEAMS)),
    ("quad_d", "quadrupole", {"l": 0.8, "k1": -0.45}, ["p2", "e18"]),
    ("quad_weak", "quadrupole", {"l": 0.5, "k1": 1e-7}, ["p2"]),
    ("quad_tilt", "quadrupole", {"l": 1.1, "k1": 0.3, "tilt": 0.37}, ["p2", "e18"]),
    ("quad_skew", "quadrupole", {"l": 1.1, "k1": 0.2, "k1s": -0.15}, ["p2", "e18"]),
    ("quad_skew_tilt", "quadrupole", {"l": 0.71, "k1": -0.23, "k1s": -0.046, "tilt": -0.19},
     ["p2", "e18"]),
    ("sext", "sextupole", {"l": 0.4, "k2": 3.0}, ["p2"]),
    ("oct", "octupole", {"l": 0.4, "k3": 30.0}, ["p2"]),
    ("sbend", "sbend", {"l": 2.5, "angle": 0.21}, list(BEAMS)),
    ("sbend_k1", "sbend", {"l": 2.5, "angle": 0.21, "k1": -0.12}, ["p2", "e18"]),
    ("sbend_full", "sbend", {"l": 1.9, "angle": -0.17, "k1": 0.08, "e1": 0.05,
                             "e2": -0.07, "fint": 0.5, "hgap": 0.03}, list(BEAMS)),
    ("sbend_fintx", "sbend", {"l": 1.9, "angle": 0.17, "e1": 0.1, "e2": 0.12, "fint": 0.5,
                              "fintx": 0.2, "hgap": 0.03}, ["p2"]),
    ("sbend_fintx0", "sbend", {"l": 1.9, "angle": 0.17, "e1": 0.1, "e2": 0.12,
                               "fint": 0.5, "fintx": 0.0, "hgap": 0.03}, ["p2"]),
    ("sbend_tilt", "sbend", {"l": 2.0, "angle": 0.1, "k1": 0.05, "e1": 0.02,
                             "tilt": 0.4, "fint": 0.4, "hgap": 0.02}, ["p2", "e18"]),
    ("sbend_vert", "sbend", {"l": 2.0, "angle": 0.3, "tilt": math.pi / 2}, ["p2"]),
    ("rbend", "rbend", {"l": 2.0, "angle": 0.15, "k1": 0.02, "fint": 0.5,
                        "hgap": 0.025}, ["p2", "e18"]),
    ("rbend_e", "rbend", {"l": 2.0, "angle": 0.15, "e1": 0.01, "e2": -0.02}, ["p2"]),
    ("dipedge", "dipedge", {"h": 0.1, "e1": 0.08, "fint": 0.5, "hgap": 0.03}, ["p2"]),
    ("dipedge_tilt", "dipedge", {"h": 0.1, "e1": 0.08, "fint": 0.5, "hgap": 0.03,
                                 "tilt": 0.3}, ["p2"]),
    ("solenoid", "solenoid", {"l": 1.7, "ks": 0.61}, ["p2", "e0.01", "e18"]),
    ("solenoid_thin", "solenoid", {"l": 0.0, "ks": 0.3, "ksi": 0.21}, ["p2"]),
    # lrad > 0: MAD-X's definition sets ks = ksi / lrad (a given ks is replaced), its map
    # then focuses with ks; madcrab's element takes ks as given (the MAD-X reader makes
    # the definition's ks: tests/test_other_labs.py), so ks here is MAD-X's ksi / lrad;
    # lrad <= 0: ks as given
    ("solenoid_thin_lrad", "solenoid", {"l": 0.0, "ks": 0.21 / 0.4, "ksi": 0.21, "lrad": 0.4},
     ["p2"]),
    ("solenoid_thin_lrad_ks", "solenoid", {"l": 0.0, "ks": 0.13 / 0.1, "ksi": 0.13,
                                           "lrad": 0.1}, ["p2", "e18"]),
    ("solenoid_thin_lrad_neg", "solenoid", {"l": 0.0, "ks": 0.3, "ksi": 0.21, "lrad": -2.0},
     ["p2"]),
    ("mult_q", "multipole", {"knl": [0.0, 0.05], "ksl": [0.0, 0.01]}, ["p2"]),
    ("mult_dip", "multipole", {"knl": [0.003, 0.05]}, ["p2", "e0.01"]),
    ("mult_skewdip", "multipole", {"knl": [0.0], "ksl": [0.002, 0.01]}, ["p2"]),
    ("mult_tilt", "multipole", {"knl": [0.002, 0.04, 1.0], "tilt": 0.3}, ["p2"]),
    ("mult_lrad", "multipole", {"knl": [0.01, 0.0], "lrad": 1.5}, ["p2"]),
    ("srot", "srotation", {"angle": 0.31}, ["p2"]),
    ("xrot", "xrotation", {"angle": 0.002}, ["p2"]),
    ("yrot", "yrotation", {"angle": 0.002}, ["p2"]),
    ("rf", "rfcavity", {"l": 0.0, "volt": 3.0, "freq": 400.0, "lag": 0.5}, list(BEAMS)),
    ("rf_thick", "rfcavity", {"l": 1.2, "volt": 5.0, "freq": 200.0, "lag": 0.0},
     ["p2", "e0.01"]),
    ("crab", "crabcavity", {"l": 0.0, "volt": 2.0, "freq": 400.0, "lag": 0.0}, list(BEAMS)),
    ("crab_thick", "crabcavity", {"l": 0.6, "volt": 2.0, "freq": 400.0, "lag": 0.0},
     ["p2"]),
    ("crab_tilt", "crabcavity", {"l": 0.0, "volt": 2.0, "freq": 400.0, "lag": 0.0,
                                 "tilt": 0.5}, ["p2"]),
    ("elsep", "elseparator", {"l": 2.0, "ey": 60.0}, ["p2"]),
    ("elsep_e", "elseparator", {"l": 2.0, "ey": 3.0}, ["e0.01"]),
    ("elsep_x", "elseparator", {"l": 2.0, "ex": 40.0, "ey": 20.0}, ["p2"]),
    ("monitor", "monitor", {"l": 0.3}, ["p2"]),
    ("instrument", "instrument", {"l": 0.3}, ["p2"]),
    ("rcoll", "rcollimator", {"l": 0.5}, ["p2"]),
    ("marker", "marker", {}, ["p2"]),
    ("nllens", "nllens", {"knll": 1e-4, "cnll": 0.01}, ["p2"]),
    # a TRANSLATION moves the particles through a drift of length ds (s not advanced)
    ("translation_ds", "translation", {"dx": 1e-3, "ds": 0.4}, ["p2", "e18"]),
    ("translation_ds_neg", "translation", {"ds": -0.3}, ["p2"]),
    ("rfmult", "rfmultipole", {"volt": 1.0, "freq": 400.0, "lag": 0.1,
                               "knl": [0.0, 0.02], "pnl": [0.0, 0.1]}, ["p2"]),
]
# a random symplectic MATRIX (exp of a Hamiltonian matrix) with kicks
_J = np.kron(np.eye(3), np.array([[0.0, 1.0], [-1.0, 0.0]]))
_s = rng.normal(size=(6, 6)) * 0.3
_R = __import__("scipy.linalg", fromlist=["expm"]).expm(_J @ (_s + _s.T))
_mat = {f"rm{i + 1}{j + 1}": float(_R[i, j]) for i in range(6) for j in range(6)}
_mat.update({f"kick{i}": 1e-4 * i for i in range(1, 7)})
CASES.append(("matrix", "matrix", _mat, ["p2", "e18"]))

PARAMS = [pytest.param(kw, p, b, id=f"{cid}-{b}") for cid, kw, p, bs in CASES for b in bs]


@pytest.mark.parametrize(("keyword", "params", "beam"), PARAMS)
def test_map_matches_madx(keyword, params, beam):
    re, _, beta0, _ = madx_element_map(keyword, params, beam)
    el, b = ours(keyword, params, beam)
    assert abs(b.beta - beta0) < 1e-15
    expected = from_madx_map(re, beta0)
    got = el.linear_map(b)
    assert relerr(got, expected) < 1e-12, (got - expected)


@pytest.mark.parametrize("keyword, params", [
    ("kicker", {"l": 0.7, "hkick": 2e-4, "vkick": -3e-4}),
    ("kicker", {"l": 0.0, "hkick": 2e-4, "vkick": -3e-4, "tilt": 0.4}),
    ("hkicker", {"l": 0.5, "kick": 3e-4}),
    ("vkicker", {"l": 0.5, "kick": -3e-4}),
    ("tkicker", {"l": 0.0, "hkick": 1e-4, "vkick": 1e-4}),
    ("matrix", {"kick1": 1e-4, "kick2": -2e-4, "kick5": 3e-4, "rm12": 1.0}),
    ("translation", {"dx": 1e-3, "dy": -2e-3, "ds": 0.0}),
    ("translation", {"dx": 1e-3, "dy": -2e-3, "ds": 0.3}),
    ("xrotation", {"angle": 2e-3}),
    ("yrotation", {"angle": 2e-3}),
    ("elseparator", {"l": 2.0, "ey": 60.0}),
])
def test_kick_orbit_matches_madx(keyword, params):
    """Kickers change the orbit, not the map: compare MAD-X's exit orbit with ``track``
    (and the map, which MAD-X takes about that orbit)."""
    re, orb, beta0, _ = madx_element_map(keyword, params, "p2")
    el, b = ours(keyword, params, "p2")
    c = np.zeros((6, 1))
    el.track(c, b)
    expected = orb * np.array([1, 1, 1, 1, beta0, 1 / beta0])
    assert np.abs(c[:, 0] - expected).max() < 1e-15 + 1e-12 * np.abs(expected).max()
    got = el.linear_map(b)
    expected = from_madx_map(re, beta0)
    # MAD-X's second-order drift has no (px^2 delta) term: its r56 about a kicked orbit
    # lacks 1.5 l px^2 (third order); madcrab's map is the exact Jacobian of its drift.
    px2 = (c[1, 0] ** 2 + c[3, 0] ** 2)
    r56_gap = 1.5 * float(params.get("l", 0.0)) * px2 * 1.01
    assert abs(got[4, 5] - expected[4, 5]) <= r56_gap + 1e-15
    got[4, 5] = expected[4, 5]
    assert relerr(got, expected) < 1e-12


def test_fintx_default_is_fint_in_madx():
    """MAD-X: FINTX not given means FINTX = FINT (its dictionary default is -1)."""
    params = {"l": 1.9, "angle": 0.17, "e1": 0.1, "e2": 0.12, "fint": 0.5, "hgap": 0.03}
    re_default, _, beta0, m = madx_element_map("sbend", params, "p2")
    assert m.elements[m.elements_name].fintx < 0
    re_same, *_ = madx_element_map("sbend", {**params, "fintx": 0.5}, "p2")
    re_zero, *_ = madx_element_map("sbend", {**params, "fintx": 0.0}, "p2")
    assert np.allclose(re_default, re_same, rtol=0, atol=1e-15)
    assert abs(re_default[3, 2] - re_zero[3, 2]) > 1e-4
    el, b = ours("sbend", params, "p2")
    assert el.fintx < 0
    assert relerr(el.linear_map(b), from_madx_map(re_default, beta0)) < 1e-12


@pytest.mark.parametrize("rbarc", [True, False])
def test_rbend_length_and_map_with_rbarc(rbarc):
    """RBEND: with option rbarc (default) MAD-X turns the chord into the arc length."""
    params = {"l": 2.0, "angle": 0.3, "k1": 0.02}
    pre = "" if rbarc else "option, -rbarc;"
    re, _, beta0, m = madx_element_map("rbend", params, "p2", pre=pre)
    df = m.table.twiss.dframe()
    l_madx = float(df.l[[n.split(":")[0] == m.elements_name for n in df.name]].iloc[0])
    el, b = ours("rbend", {**params, "rbarc": rbarc}, "p2")
    assert abs(el.length - l_madx) < 1e-14
    if rbarc:
        assert abs(l_madx - 2.0 * 0.15 / math.sin(0.15)) < 1e-14
    assert relerr(el.linear_map(b), from_madx_map(re, beta0)) < 1e-12


def test_sbend_k1s_is_ignored_by_madx_twiss():
    """A MAD-X quirk: tmbend does not pass K1S to the body map."""
    base = {"l": 2.0, "angle": 0.1, "k1": 0.05}
    re0, *_ = madx_element_map("sbend", base, "p2")
    re1, *_ = madx_element_map("sbend", {**base, "k1s": 0.07}, "p2")
    assert np.abs(re0 - re1).max() == 0.0


def test_madx_bend_series_is_truncated():
    """A MAD-X quirk measured here: for ``|K l^2| < 1e-2`` tmsect switches to truncated
    series; at ``K l^2 = 2.5e-3`` its ``R12`` is off the exact ``sin(sqrt(K) l)/sqrt(K)``
    by 3.7e-11 (relative 1.9e-11). madcrab keeps the exact value (so its maps stay
    symplectic to 1e-15); the difference is far below every optics tolerance."""
    params = {"l": 2.0, "angle": 0.05}
    re, _, beta0, _ = madx_element_map("sbend", params, "p2")
    k = 0.025**2
    exact = math.sin(math.sqrt(k) * 2.0) / math.sqrt(k)
    el, b = ours("sbend", params, "p2")
    assert abs(el.linear_map(b)[0, 1] - exact) < 1e-15
    assert 1e-12 < abs(re[0, 1] - exact) < 1e-10


@pytest.mark.parametrize(("keyword", "params"), [
    ("drift", {"l": 3.7}),
    ("quadrupole", {"l": 1.3, "k1": 0.71}),
    ("quadrupole", {"l": 1.1, "k1": 0.3, "tilt": 0.37}),
    ("quadrupole", {"l": 0.71, "k1": -0.23, "k1s": -0.046, "tilt": -0.19}),
    ("solenoid", {"l": 1.7, "ks": 0.61}),
    ("multipole", {"knl": [0.0, 0.05, 0.3], "ksl": [0.0, 0.01]}),
    ("sextupole", {"l": 0.4, "k2": 3.0}),
    ("elseparator", {"l": 4.0}),                    # LEP's separators (off: a drift)
    ("elseparator", {"l": 2.0, "ex": 40.0, "ey": 20.0}),
    # MAD-X's RM at deltap is in the probe's momenta (was R12 (1 + deltap) off)
    ("matrix", {k: v for k, v in _mat.items() if k.startswith("rm")}),
])
@pytest.mark.parametrize("deltap", [1e-3, -4e-3])
def test_off_momentum_transverse_map_matches_madx(keyword, params, deltap):
    """``twiss, deltap=`` in MAD-X keeps pt = 0 and scales strengths by 1/(1+deltap):
    its transverse RE is the map in ``x' = px/(1+delta)``. madcrab's map at ``delta`` in
    ``px`` (normalised to p0) is the same up to ``T = diag(1, 1/P, 1, 1/P)``:
    ``M = T^-1 R T`` (exact). MAD-X's r56 stays the on-momentum one (not compared)."""
    re, orb, beta0, _ = madx_element_map(keyword, params, "p2", deltap=deltap)
    assert orb[5] == 0.0
    el, b = ours(keyword, params, "p2")
    p = 1.0 + deltap
    t = np.diag([1.0, 1 / p, 1.0, 1 / p])
    expected = np.linalg.inv(t) @ re[:4, :4] @ t
    got = el.linear_map(b, delta=deltap)[:4, :4]
    assert relerr(got, expected) < 1e-12


@pytest.mark.parametrize(("keyword", "params"), [
    ("sbend", {"l": 2.5, "angle": 0.21, "k1": -0.1}),
    ("sbend", {"l": 1.0, "angle": 0.5, "e1": 0.25, "e2": 0.25, "fint": 0.5, "hgap": 0.02}),
    ("sbend", {"l": 1.0, "angle": 0.5, "e1": 0.25, "e2": -0.1, "tilt": 0.3, "k2": 2.0,
               "h2": 0.3}),
    ("rbend", {"l": 2.0, "angle": 0.15, "k1": 0.02}),
    ("dipedge", {"h": 0.2, "e1": 0.3, "fint": 0.5, "hgap": 0.02}),
])
def test_off_momentum_bend_matches_madx(keyword, params):
    """Off momentum MAD-X's bend is its own model (map option ``madx_chromatic``): tmsect at
    ``k1/(1+deltap)`` with first-order dipole-error terms, edges whose ``x'`` kick does
    not scale with ``1/(1+deltap)``, and the exit fringe's second-order terms fed by the
    body's off-momentum orbit (tmcat1). Reproduced to second order in ``deltap``
    (measured 1.2e-9 at 1e-3, 1.2e-11 at 1e-4; the exact linearisation differs from
    MAD-X at first order: 4e-5 at 1e-3, i.e. 50% of ELENA's chromaticity)."""
    for deltap, tol in ((1e-3, 3e-8), (-1e-4, 3e-10)):
        re, _, beta0, _ = madx_element_map(keyword, params, "p2", deltap=deltap)
        el, b = ours(keyword, params, "p2")
        p = 1.0 + deltap
        t = np.diag([1.0, 1 / p, 1.0, 1 / p])
        expected = np.linalg.inv(t) @ re[:4, :4] @ t
        assert relerr(el.linear_map(b, delta=deltap)[:4, :4], expected) < tol


def test_rf_frequency_from_harmon_as_madx():
    """FREQ = 0 with HARMON: MAD-X uses ``harmon * beta0 c / L`` (L: sequence length)."""
    m = _session("p2", "")
    m.input("""
        rfh: rfcavity, l=0, volt=3, harmon=4, lag=0.1;
        seqh: sequence, l=100, refer=entry; rfh, at=10; endsequence;
        use, sequence=seqh;
    """)
    m.twiss(betx=1, bety=1, rmatrix=True)
    df = m.table.twiss.dframe()
    row = [i for i, n in enumerate(df.name) if n.split(":")[0] == "rfh"][0]
    def rmat(r):
        return np.array([[df[f"re{i}{j}"].iloc[r] for j in range(1, 7)] for i in range(1, 7)])
    re = rmat(row) @ np.linalg.inv(rmat(row - 1))   # the cavity alone
    el, b = ours("rfcavity", {"l": 0.0, "volt": 3.0, "harmon": 4.0, "lag": 0.1}, "p2")
    el.circumference = 100.0
    assert el.freq_mhz(b) == pytest.approx(float(m.elements["rfh"].freq), rel=1e-14)
    assert relerr(el.linear_map(b), from_madx_map(re, b.beta)) < 1e-12


# ------------------------------------------------------------------ whole corpus lines
def _elements_from_madx(m, df, beam):
    """madcrab elements built from MAD-X's evaluated element attributes, row by row of
    MAD-X's twiss table (implicit drifts from its ``l`` column)."""
    out = []
    # every element in two calls to MAD-X (m.elements[base] makes four, ``in`` two more)
    found = madx_elements(m, {n.split(":")[0] for n, kw in zip(df.name, df.keyword,
                                                              strict=True) if kw != "drift"})
    for name, kw, length in zip(df.name, df.keyword, df.l, strict=True):
        base = name.split(":")[0]
        cls = element_class(kw)
        if kw == "drift" or base not in found:
            out.append(element_class("drift")(base, l=float(length)))
            continue
        me = found[base]
        params = {"l": float(me.l)}
        for k in cls.parameters:
            if k in me:
                v = me[k]
                params[k] = list(v) if isinstance(v, (list, tuple)) else v
        if kw == "multipole" and "lrad" in me:
            params["lrad"] = float(me.lrad)
        e = cls(base, keyword=kw, **params)
        if kw == "rfcavity":
            e.circumference = float(df.s.iloc[-1])
        out.append(e)
    return out


@pytest.mark.parametrize("name", [
    "xt_elena", "xt_psb_injection", "xt_pimms",
    pytest.param("xt_sls", marks=pytest.mark.slow),
    pytest.param("at_esrf_ebs", marks=pytest.mark.slow),
    pytest.param("xt_sps_thick", marks=pytest.mark.slow),
    pytest.param("xt_lhc_2024", marks=pytest.mark.slow),
])
def test_corpus_line_maps_match_madx(name):
    """Real machines: madcrab's element maps, built from MAD-X's evaluated attributes and
    taken about MAD-X's closed orbit (LHC: crossing bumps of 8 mm), multiplied along the
    ring, equal MAD-X's cumulative RE at every element (relative to the size of the
    map), and their one-turn map has MAD-X's tunes."""
    from madcrab.elements import linear_maps
    seq = recipe(name).sequence
    with madx(name) as m:   # the manifest's recipe, MAD-X quit at the end
        m.twiss()
        q1, q2 = float(m.table.summ.q1[0]), float(m.table.summ.q2[0])
        d0 = m.table.twiss.dframe()
        co = {k: repr(float(d0[k].iloc[0])) for k in ("x", "px", "y", "py", "t", "pt")}
        # the same optics as a line from the closed orbit: RE is then cumulative from 1
        m.twiss(rmatrix=True, betx=10, bety=10, **co)
        df = m.table.twiss.dframe()
        bm = m.sequence[seq].beam
        beam = Beam.from_madx({"particle": bm.particle, "mass": bm.mass, "charge": bm.charge,
                               "energy": bm.energy})
        els = _elements_from_madx(m, df, beam)
        for e in els:
            if e.keyword == "rbend":
                e.rbarc = bool(m.options.rbarc)
        s = np.array([1, 1, 1, 1, beam.beta, 1 / beam.beta])
        orbit = df[["x", "px", "y", "py", "t", "pt"]].to_numpy() * s
        start = np.array([float(co[k]) for k in ("x", "px", "y", "py", "t", "pt")]) * s
        maps = linear_maps(els, beam, orbits=np.vstack([start, orbit[:-1]]))
        re = np.stack([np.stack([df[f"re{a}{b}"].to_numpy() for b in range(1, 7)], axis=-1)
                       for a in range(1, 7)], axis=-2)
        ref = from_madx_map(re, beam.beta)
        cum = np.eye(6)
        worst = 0.0
        for i in range(len(els)):
            cum = maps[i] @ cum
            worst = max(worst, relerr(cum[:4], ref[i][:4]))
        assert worst < 1e-8, worst

    def tune(mm, k):
        return math.acos(0.5 * np.trace(mm[k:k + 2, k:k + 2])) / (2 * math.pi)
    # MAD-X's q1/q2 and the traces of our one-turn map's transverse blocks (with RF on,
    # synchro-betatron coupling moves these by ~1e-9 from MAD-X's 4-D tunes)
    assert abs(tune(cum, 0) - min(q1 % 1, 1 - q1 % 1)) < 1e-8
    assert abs(tune(cum, 2) - min(q2 % 1, 1 - q2 % 1)) < 1e-8


@pytest.mark.parametrize("beam", ["p2", "e18"])
def test_thick_crab_off_crest_madx_quirk(beam):
    """A MAD-X quirk measured here: for a thick CRABCAVITY whose kick on the reference is
    not zero (``lag`` not 0 or 0.5), tmcrab linearises *both* half drifts about the
    orbit after the kick (the first one through tmtrak of the already-kicked orbit),
    while physically the first half drift sees ``px = 0``. madcrab linearises each half
    about the orbit where it acts; MAD-X equals madcrab's pieces composed the MAD-X way
    to 1.3e-9 (third-order terms of the drifts), and differs from madcrab's by one half
    drift's ``-l/2 px`` (2e-4 in R16 for 2 MV, 2 GeV protons, lag 0.1)."""
    p = {"l": 0.6, "volt": 2.0, "freq": 400.0, "lag": 0.1}
    re, orb, beta0, _ = madx_element_map("crabcavity", p, beam)
    el, b = ours("crabcavity", p, beam)
    thin, _ = ours("crabcavity", {**p, "l": 0.0}, beam)
    half, _ = ours("drift", {"l": 0.3}, beam)
    px_k = orb[1]
    d_k = half.linear_map(b, orbit=np.array([0.0, px_k, 0, 0, 0, 0]))
    madx_way = d_k @ thin.linear_map(b) @ d_k
    expected = from_madx_map(re, beta0)
    assert relerr(madx_way[:4], expected[:4]) < 1e-8
    gap = np.abs(el.linear_map(b)[0, 5] - expected[0, 5])
    assert gap == pytest.approx(0.3 * abs(px_k), rel=1e-5)


@pytest.mark.parametrize(("keyword", "params"), [
    ("rbend", {"l": 9.45, "angle": -0.0015325}),                  # LHC's D1 (MBX)
    ("sbend", {"l": 2.0, "angle": 0.2, "k1": 0.05, "e1": 0.1, "e2": -0.05, "fint": 0.5,
               "hgap": 0.03, "k2": 0.5, "tilt": 0.2}),
])
def test_bend_orbit_tracking_matches_madx(keyword, params):
    """Off axis MAD-X's TWISS tracks the orbit through a bend with its second-order
    map (tmtrak); madcrab's ``track`` adds the same transverse terms, so that closed
    orbits through separation dipoles at a crossing orbit are MAD-X's (without them:
    7e-10 m per LHC D1 at x = 6 mm, 1e-8 m on the LHC's closed orbit)."""
    start = {"x": 6e-3, "px": 8e-5, "y": -1.6e-3, "py": -1.6e-5}
    _, orb, beta0, _ = madx_element_map(keyword, params, "p7000", orbit=start)
    el, b = ours(keyword, params, "p7000")
    c = np.array([[start["x"]], [start["px"]], [start["y"]], [start["py"]], [0.0], [0.0]])
    el.track(c, b)
    scale = np.abs(orb[:4]).max()
    assert np.abs(c[:4, 0] - orb[:4]).max() < 1e-13 * scale + 1e-18


@pytest.mark.parametrize("deltap", [2e-3, -4e-3])
@pytest.mark.parametrize("beam", ["p2", "e0.01"])
def test_separator_tracking_off_momentum_matches_madx(deltap, beam):
    """ELSEPARATOR tracks each particle through tmsep at its own ``delta``: the exit
    orbit of MAD-X's ``twiss, deltap=`` (in ``x' = px / (1 + deltap)``, from orbit 0)
    against ``track`` of a particle with that ``delta`` (oracle: MAD-X 5.09). The kick
    ``E q l / (p0 c (1 + delta) beta(delta))`` moves by ``-delta (1 + 1/gamma0^2)``
    relative, which an on-momentum kick would miss by far more than the tolerance."""
    params = ({"l": 2.0, "ex": 40.0, "ey": 20.0} if beam == "p2"
              else {"l": 2.0, "ex": 1.0, "ey": 3.0, "tilt": 0.3})
    _, orb, _, _ = madx_element_map("elseparator", params, beam, deltap=deltap)
    el, b = ours("elseparator", params, beam)
    c = np.zeros((6, 2))
    c[5, 0] = deltap
    el.track(c, b)
    p = 1.0 + deltap
    expected = orb[:4] * np.array([1.0, p, 1.0, p])
    scale = np.abs(expected).max()
    assert np.abs(c[:4, 0] - expected).max() < 1e-12 * scale
    assert np.abs(c[:4, 1] - expected).max() > 1e3 * 1e-12 * scale   # delta is seen


@pytest.mark.parametrize("beam", ["p2", "e18"])
@pytest.mark.parametrize("params", [
    {"l": 2.0, "angle": 0.2, "k1": 0.05},
    {"l": 2.0, "angle": 0.2, "k1": 0.05, "e1": 0.1, "e2": -0.05, "k2": 0.5},
])
def test_bend_map_about_a_transverse_orbit_matches_madx(params, beam):
    """About a transverse orbit MAD-X's TWISS takes a bend's map with its second-order
    terms (tmtrak: ``R + 2 T . X``), the z row included (``T5jk``, the path length);
    madcrab's whole 6x6 map about the same orbit agrees to 1e-12 (measured 3e-14)."""
    start = {"x": 1e-3, "px": 2e-4, "y": -5e-4, "py": 1e-4}
    re, _, beta0, _ = madx_element_map("sbend", params, beam, orbit=start)
    el, b = ours("sbend", params, beam)
    got = el.linear_map(b, orbit=np.array([1e-3, 2e-4, -5e-4, 1e-4, 0.0, 0.0]))
    assert relerr(got, from_madx_map(re, beta0)) < 1e-12


@pytest.mark.parametrize(("keyword", "params"), [
    ("quadrupole", {"l": 1.0, "k1": 0.3, "k1s": 0.1, "ktap": 0.1}),
    ("sextupole", {"l": 0.4, "k2": 3.0, "k2s": -1.0, "ktap": -0.1}),
    ("octupole", {"l": 0.4, "k3": 30.0, "ktap": 0.1}),
    ("multipole", {"knl": [0.001, 0.1, 0.5], "ksl": [0.0, 0.02], "ktap": 0.1}),
])
def test_magnet_ktap_matches_madx(keyword, params):
    """KTAP of a magnet scales all its strengths by ``1 + ktap`` (MAD-X 5.09): the map
    and the TWISS orbit about a 3 mm orbit (an octupole without KTAP read was off by
    9e-9 m there)."""
    orbit = {"x": 0.003, "y": -0.002, "px": 1e-4}
    re, orb, beta0, _ = madx_element_map(keyword, params, "p2", orbit=orbit)
    el, b = ours(keyword, params, "p2")
    c = np.zeros((6, 1))
    c[[0, 2, 1], 0] = orbit["x"], orbit["y"], orbit["px"]
    el.orbit_step(c, b)
    assert np.abs(c[:4, 0] - orb[:4]).max() < 1e-15


@pytest.mark.parametrize(("keyword", "params"), [
    ("sbend", {"l": 2.5, "angle": 0.21, "k1": -0.12, "ktap": 0.3}),
    ("sbend", {"l": 2.5, "angle": 0.21, "k0": 0.1, "k1": -0.12, "k2": 0.4, "e1": 0.05,
               "e2": -0.03, "hgap": 0.02, "fint": 0.5, "ktap": -0.02}),
    ("sbend", {"l": 1.5, "angle": -0.05, "tilt": 0.3, "k1": 0.2, "ktap": 0.01}),
    ("rbend", {"l": 2.0, "angle": 0.1, "e1": 0.02, "k1": 0.05, "ktap": 0.05}),
])
def test_bend_ktap_matches_madx(keyword, params):
    """KTAP (tapering) of a bend against MAD-X 5.09's TWISS: a dipole field error
    ``ktap * angle`` in the body (the element makes its own orbit: x = -83 mm at the
    exit in the first case), edges, ``k1`` and ``k2`` unchanged. The orbit is TWISS's
    (``orbit_step``: MAD-X's first-order dipole error) and its transverse map MAD-X's
    tmsect with the dipole error, made symplectic as MAD-X's RE is (Cayley, tmsymp). The
    delta column and z row agree to first order in the error ``dh l``. Found by the
    mutation run (the sign of ``1 + KTAP`` was not seen by any test)."""
    re, orb, beta0, _ = madx_element_map(keyword, params, "p2")
    el, b = ours(keyword, params, "p2")
    c = np.zeros((6, 1))
    el.orbit_step(c, b)
    assert np.abs(c[:4, 0] - orb[:4]).max() < 1e-12
    mine, ref = el.linear_map(b), from_madx_map(re, beta0)
    assert relerr(mine[:4, :4], ref[:4, :4]) < 1e-12
    length, h, k0 = el._geometry()[:3]
    assert np.abs(mine - ref).max() <= ((k0 - h) * length) ** 2


@pytest.mark.parametrize(("keyword", "params"), [
    ("xrotation", {}), ("yrotation", {}), ("srotation", {}), ("translation", {}),
    ("elseparator", {"l": 1.0}), ("kicker", {}), ("hkicker", {"l": 0.5}), ("vkicker", {}),
    ("multipole", {}), ("matrix", {}), ("crabcavity", {"l": 0.0}), ("rfcavity", {"l": 0.4}),
    ("sextupole", {"l": 0.3}), ("solenoid", {"l": 1.0}),
])
def test_default_attributes_match_madx(keyword, params):
    """An element given without its strengths: madcrab's defaults are MAD-X's (an
    XROTATION without ANGLE does nothing, a TRANSLATION without DX does not shift, ...):
    the length, the map and the exit orbit from orbit 0 against MAD-X's."""
    re, orb, beta0, m = madx_element_map(keyword, params, "p2")
    el, b = ours(keyword, params, "p2")
    assert el.length == float(m.elements[m.elements_name].l)   # thin ones are thin
    c = np.zeros((6, 1))
    el.track(c, b)
    assert np.abs(c[:, 0] - orb * np.array([1, 1, 1, 1, beta0, 1 / beta0])).max() < 1e-15
    assert relerr(el.linear_map(b), from_madx_map(re, beta0)) < 1e-12


@pytest.mark.parametrize("seed", range(8))
def test_separator_map_about_an_orbit_matches_madx(seed):
    """An ELSEPARATOR's map about a transverse orbit (LEP's pretzel orbit through its
    separators): MAD-X takes it as ``RE + 2 TE X``. Its ``delta`` column and ``z`` row
    change with the orbit (the drift part's ``-l px / P^2``, the field's terms in
    ``y``): madcrab's ``dA/ddelta X`` agrees to 1e-7 (measured 5e-8; before, 1e-3
    apart at a 1 mm, 1 mrad orbit), the symplectic ``z`` row to 1e-5 (measured 1.7e-6;
    before 1e-3). The transverse block: MAD-X's second-order field terms (a particle
    off axis in the field has another energy there) that madcrab's affine model at
    fixed ``delta`` has not, up to 7e-5 at these orbits and fields (measured): checked
    to 3e-4; the ``z`` row, tied to that block by symplecticity, differs by as much
    times the ``delta`` column."""
    rng = np.random.default_rng(seed)
    params = {"l": float(rng.uniform(0.5, 3)), "ex": float(rng.uniform(-30, 30)),
              "ey": float(rng.uniform(-30, 30)), "tilt": float(rng.uniform(-1, 1))}
    orbit = {c: float(rng.uniform(-1e-3, 1e-3)) for c in ("x", "px", "y", "py")}
    beam = ("p2", "e18")[seed % 2]
    re, _, beta0, _ = madx_element_map("elseparator", params, beam, orbit=orbit)
    el, b = ours("elseparator", params, beam)
    got = el.linear_map(b, orbit=np.array([*orbit.values(), 0.0, 0.0]))
    expected = from_madx_map(re, beta0)
    d = np.abs(got - expected)
    assert d[:5, 5].max() < 1e-7 and d[4, :4].max() < 1e-5, d
    assert d[:4, :4].max() < 3e-4, d


def test_matrix_tracks_on_canonical_momenta_as_madx_track():
    """MAD-X itself treats a MATRIX off momentum two ways: TWISS at ``deltap`` applies
    RM in the probe's momenta (``test_off_momentum_transverse_map_matches_madx``),
    TRACK to the canonical ones: a particle at ``pt = 1e-2`` leaves with ``px = RM21 x
    + RM22 px`` (measured, MAD-X 5.09). madcrab's ``track`` does as TRACK, and its map
    with ``madx_chromatic=False`` is that tracking's Jacobian."""
    rm = {"rm11": 1.1, "rm12": 0.5, "rm21": -0.1, "rm33": 1.0, "rm44": 1.0, "rm55": 1.0,
          "rm66": 1.0}
    rm["rm22"] = (1.0 + rm["rm12"] * rm["rm21"]) / rm["rm11"]   # det = 1: symplectic
    m = cpymad.Madx(stdout=False)
    try:
        m.input("beam, particle=proton, pc=10;\n"
                f"x1: matrix, {', '.join(f'{k}={v!r}' for k, v in rm.items())};\n"
                "ln: sequence, l=1, refer=entry; x1, at=0; endsequence; use, sequence=ln;\n"
                "track, onepass, onetable; start, x=1e-3, px=2e-4, pt=1e-2;\n"
                "run, turns=1; endtrack;")
        px_madx = float(m.table["trackone"].px[-1])
    finally:
        m.quit()
    assert px_madx == pytest.approx(rm["rm21"] * 1e-3 + rm["rm22"] * 2e-4, rel=1e-12)
    el, b = ours("matrix", rm, "p2")
    c = np.zeros((6, 1))
    c[0, 0], c[1, 0], c[5, 0] = 1e-3, 2e-4, 0.01   # any delta: px_out does not see it
    el.track(c, b)
    assert c[1, 0] == pytest.approx(px_madx, rel=1e-12)
