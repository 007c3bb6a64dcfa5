"""Element families: symplecticity of every map, parameter defaults, ``accepts``,
warnings (oracles: the symplectic condition ``M^T J M = J``; MAD-X's documented
defaults; the finite-difference Jacobian of each element's own ``track``)."""

from __future__ import annotations

import math
import warnings
import zlib
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from madcrab.beam import Beam
from madcrab.elements import ELEMENT_TYPES, element_class, linear_maps
from madcrab.elements._core import beta_ratio
from madcrab.errors import MadcrabWarning

J = np.kron(np.eye(3), np.array([[0.0, 1.0], [-1.0, 0.0]]))

BEAMS = [Beam.from_madx({"particle": "proton", "energy": 1.2}),
         Beam.from_madx({"particle": "electron", "energy": 18.0}),
         Beam.from_madx({"particle": "proton", "energy": 7000.0})]


def random_params(keyword: str, rng: np.random.Generator) -> dict:
    """Random-but-physical attributes of one element family (MAD-X names and units)."""
    u = rng.uniform
    tilt = u(-1, 1) if rng.random() < 0.5 else 0.0
    if keyword in ("drift", "monitor", "hmonitor", "vmonitor", "instrument", "placeholder",
                   "collimator", "rcollimator", "ecollimator", "blmonitor", "twcavity",
                   "changeref", "wire"):
        return {"l": u(0, 5)}
    if keyword in ("marker", "beambeam"):
        return {}
    if keyword == "quadrupole":
        return {"l": u(0.1, 3), "k1": u(-1, 1), "k1s": u(-0.3, 0.3) * (rng.random() < .5),
                "tilt": tilt}
    if keyword in ("sextupole", "octupole"):
        o = 2 if keyword == "sextupole" else 3
        return {"l": u(0.1, 1), f"k{o}": u(-20, 20), f"k{o}s": u(-5, 5), "tilt": tilt}
    if keyword in ("sbend", "rbend"):
        p = {"l": u(0.5, 5), "angle": u(-0.3, 0.3), "k1": u(-0.2, 0.2), "e1": u(-.2, .2),
             "e2": u(-.2, .2), "fint": u(0, 0.7), "hgap": u(0, 0.05), "tilt": tilt}
        if rng.random() < 0.3:
            p["fintx"] = u(0, 0.7)
        if rng.random() < 0.3:
            p["k0"] = p["angle"] / p["l"] * u(0.9, 1.1)
        return p
    if keyword == "dipedge":
        return {"h": u(-0.2, 0.2), "e1": u(-.3, .3), "fint": u(0, .7), "hgap": u(0, .05),
                "tilt": tilt}
    if keyword == "multipole":
        n = int(rng.integers(1, 5))
        p = {"knl": list(u(-0.1, 0.1, n)), "ksl": list(u(-0.1, 0.1, n)), "tilt": tilt}
        if rng.random() < 0.3:
            p["lrad"] = u(0.5, 2)
        return p
    if keyword in ("kicker", "tkicker"):
        return {"l": u(0, 1), "hkick": u(-1e-3, 1e-3), "vkick": u(-1e-3, 1e-3), "tilt": tilt}
    if keyword in ("hkicker", "vkicker"):
        return {"l": u(0, 1), "kick": u(-1e-3, 1e-3)}
    if keyword == "solenoid":
        if rng.random() < 0.3:
            return {"l": 0.0, "ks": u(-1, 1), "ksi": u(-0.5, 0.5)}
        return {"l": u(0.2, 3), "ks": u(-1, 1)}
    if keyword == "rfcavity":
        return {"l": u(0, 2) * (rng.random() < .5), "volt": u(0.1, 10), "freq": u(50, 800),
                "lag": u(0, 1)}
    if keyword == "crabcavity":
        return {"l": u(0, 1) * (rng.random() < .5), "volt": u(0.1, 10), "freq": u(50, 800),
                "lag": u(0, 1), "tilt": tilt}
    if keyword == "rfmultipole":
        return {"volt": u(0, 2), "freq": u(50, 800), "lag": u(0, 1),
                "knl": list(u(-0.05, 0.05, 2)), "ksl": list(u(-0.05, 0.05, 2)),
                "pnl": list(u(0, 1, 2)), "psl": list(u(0, 1, 2)), "tilt": tilt}
    if keyword == "elseparator":
        return {"l": u(0.5, 3), "ex": u(-3, 3), "ey": u(-3, 3), "tilt": tilt}
    if keyword in ("srotation", "xrotation", "yrotation"):
        return {"angle": u(-0.01, 0.01) if keyword != "srotation" else u(-3, 3)}
    if keyword == "translation":
        return {"dx": u(-1e-3, 1e-3), "dy": u(-1e-3, 1e-3), "ds": u(-1e-3, 1e-3)}
    if keyword == "matrix":
        from scipy.linalg import expm
        s = rng.normal(size=(6, 6)) * 0.3
        r = expm(J @ (s + s.T))
        p = {f"rm{i + 1}{j + 1}": float(r[i, j]) for i in range(6) for j in range(6)}
        p.update({f"kick{i}": u(-1e-4, 1e-4) for i in range(1, 7)})
        return p
    if keyword == "nllens":
        return {"knll": u(-1e-4, 1e-4), "cnll": u(0.005, 0.02)}
    raise KeyError(keyword)


# Every map, XROTATION/YROTATION included (MAD-X's tmxrot: R33 = 1/cos, R44 = cos, with
# the matching t-y and py-pt terms, is symplectic for any angle), to 1e-12.
KEYWORDS = sorted(ELEMENT_TYPES)


def make(keyword: str, params: dict):
    return element_class(keyword)(f"t_{keyword}", keyword=keyword, **params)


def symplectic_error(m: np.ndarray, jform: np.ndarray = J) -> float:
    return float(np.abs(m.T @ jform @ m - jform).max() / max(1.0, np.abs(m).max() ** 2))


@pytest.mark.parametrize("keyword", KEYWORDS)
def test_every_map_is_symplectic(keyword):
    rng = np.random.default_rng(zlib.crc32(keyword.encode()))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MadcrabWarning)
        for trial in range(20):
            el = make(keyword, random_params(keyword, rng))
            beam = BEAMS[trial % len(BEAMS)]
            m = el.linear_map(beam)
            assert m.shape == (6, 6) and np.all(np.isfinite(m))
            err = symplectic_error(m)
            assert err < 1e-12, (keyword, el, err)


@pytest.mark.parametrize("madx_chromatic", [False, True])
@pytest.mark.parametrize("keyword", ["drift", "quadrupole", "sbend", "rbend", "solenoid",
                                     "multipole", "sextupole", "octupole", "dipedge",
                                     "kicker"])
def test_off_momentum_maps_about_orbits_are_symplectic(keyword, madx_chromatic):
    """``z`` is the canonical conjugate of ``delta`` (the transverse path length is not
    scaled by ``beta0/beta``), so maps off momentum and about any orbit are symplectic in
    ``(x, px, y, py, z, delta)``; MAD-X's truncated bend/sextupole maps are corrected."""
    rng = np.random.default_rng(7)
    for trial in range(10):
        el = make(keyword, random_params(keyword, rng))
        beam = BEAMS[trial % len(BEAMS)]
        d = rng.uniform(-0.01, 0.01)
        opt = {"madx_chromatic": madx_chromatic}
        assert symplectic_error(el.linear_map(beam, delta=d, **opt)) < 1e-12
        orbit = np.r_[rng.normal(0, 2e-3, 5), d]
        assert symplectic_error(el.linear_map(beam, orbit=orbit, **opt)) < 1e-12, (el, orbit)


@settings(max_examples=60, deadline=None)
@given(l=st.floats(0.01, 10), k1=st.floats(-2, 2), angle=st.floats(-0.5, 0.5),
       e1=st.floats(-0.4, 0.4), e2=st.floats(-0.4, 0.4), fint=st.floats(0, 1),
       hgap=st.floats(0, 0.1), tilt=st.floats(-3.2, 3.2))
def test_bend_symplectic_property(l, k1, angle, e1, e2, fint, hgap, tilt):
    el = make("sbend", {"l": l, "k1": k1, "angle": angle, "e1": e1, "e2": e2,
                        "fint": fint, "hgap": hgap, "tilt": tilt})
    assert symplectic_error(el.linear_map(BEAMS[0])) < 1e-12


def test_non_symplectic_matrix_warns_with_size():
    el = make("matrix", {"rm12": 2.0, "rm21": 0.5})   # det of the x block = 0
    with pytest.warns(MadcrabWarning, match=r"not symplectic, max\|R\^T J R - J\| = 1"):
        # the Jacobian of track keeps RM as given (TWISS's map is its symplectified
        # form, as MAD-X's: tests/test_matrix_vs_madx.py)
        m = el.linear_map(BEAMS[0], madx_chromatic=False)
    assert m[0, 1] == 2.0


def test_symplectic_matrix_does_not_warn():
    rng = np.random.default_rng(3)
    el = make("matrix", random_params("matrix", rng))
    with warnings.catch_warnings():
        warnings.simplefilter("error", MadcrabWarning)
        el.linear_map(BEAMS[0])


def test_matrix_is_converted_not_reinterpreted():
    """RM56 [m] in (t, pt) becomes RM56 beta0^2 in (z, delta); RM65 becomes RM65/beta0^2."""
    b = BEAMS[0]
    el = make("matrix", {"rm56": 0.3, "rm65": 0.0})
    assert el.linear_map(b)[4, 5] == pytest.approx(0.3 * b.beta**2, rel=1e-15)


# ------------------------------------------------------------------ Jacobian of track
def jacobian_of_track(el, beam, x0: np.ndarray, h: float = 1e-6) -> np.ndarray:
    """Central finite differences (a fourth-order stencil) of ``track`` at ``x0``."""
    n = 6
    cols = []
    for j in range(n):
        pts = []
        for s in (-2, -1, 1, 2):
            c = np.array(x0, dtype=float)[:, None].copy()
            c[j, 0] += s * h
            el.track(c, beam)
            pts.append(c[:, 0])
        cols.append((pts[0] - 8 * pts[1] + 8 * pts[2] - pts[3]) / (12 * h))
    return np.array(cols).T


@pytest.mark.parametrize("keyword", KEYWORDS)
@pytest.mark.parametrize("delta", [0.0, 2e-3])
def test_map_is_jacobian_of_track(keyword, delta):
    """Independent check of map against kick: the finite-difference Jacobian of
    ``track`` about the (off-momentum) reference orbit equals ``linear_map`` (bends off
    momentum: with madcrab's exact model, which is what they track)."""
    rng = np.random.default_rng(zlib.crc32(f"{keyword}:{delta!r}".encode()))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MadcrabWarning)
        for trial in range(4):
            el = make(keyword, random_params(keyword, rng))
            beam = BEAMS[trial % len(BEAMS)]
            x0 = np.zeros(6)
            x0[5] = delta
            if keyword in ("rfcavity", "crabcavity", "rfmultipole"):
                x0[4] = rng.uniform(-0.05, 0.05)   # off-crest
            jac = jacobian_of_track(el, beam, x0)
            m = el.linear_map(beam, orbit=x0, madx_chromatic=False)
            if keyword == "elseparator" and delta:
                # tmsep at deltap is read in MAD-X's probe's (t, pt) (its beta(delta)):
                # the delta column is the derivative of the tracked orbit; the z row's
                # transverse part, MAD-X's t about the probe (the time of flight in the
                # field at beta(delta)), is beta(delta)/beta0 times the tracked z's
                ratio = 1.0 / float(beta_ratio(beam, np.array(delta)))
                scale = max(1.0, np.abs(m).max())
                assert np.abs(ratio * jac[4, :4] - m[4, :4]).max() < 1e-7 * scale
                jac[4, :4] = m[4, :4]
            err = np.abs(jac - m).max() / max(1.0, np.abs(m).max())
            assert err < 1e-7, (keyword, el, jac - m)


@pytest.mark.parametrize("keyword", ["multipole", "quadrupole", "kicker", "drift",
                                     "crabcavity", "dipedge", "solenoid", "rfmultipole"])
def test_map_is_jacobian_of_track_about_an_orbit(keyword):
    """About a transverse orbit (transverse rows for the thick bodies). Bends are left
    out on purpose: about an orbit their map carries MAD-X's second-order feed-down
    (tested against MAD-X), which their linear tracking does not."""
    rng = np.random.default_rng(11)
    for trial in range(4):
        el = make(keyword, random_params(keyword, rng))
        beam = BEAMS[trial % len(BEAMS)]
        x0 = np.array([1e-3, -2e-4, -5e-4, 3e-4, 0.01, 1e-3])
        jac = jacobian_of_track(el, beam, x0)
        m = el.linear_map(beam, orbit=x0, madx_chromatic=False)
        rows = slice(0, 4) if keyword in ("quadrupole", "sbend", "solenoid") else slice(0, 6)
        err = np.abs(jac[rows] - m[rows]).max() / max(1.0, np.abs(m).max())
        assert err < 1e-7, (keyword, jac - m)


def test_sextupole_feed_down_is_local_gradient():
    """About an orbit (x0, y0) a sextupole acts, to first order in ``k2 l``, as the
    quadrupole of gradient ``k1 + i k1s = k2 (x0 + i y0)``: compared with an explicit
    thick quadrupole (agreement to ``(k1 l^2)^2``) and with the Jacobian of the sliced
    tracking (to the slicing error)."""
    beam = BEAMS[0]
    x0, y0 = 2e-3, -1e-3
    el = make("sextupole", {"l": 0.5, "k2": 4.0})
    g = 4.0 * complex(x0, y0)
    orbit = np.array([x0, 0, y0, 0, 0, 0])
    m = el.linear_map(beam, orbit=orbit)
    q = make("quadrupole", {"l": 0.5, "k1": g.real, "k1s": g.imag}).linear_map(beam)
    assert np.abs(m[:4, :4] - q[:4, :4]).max() < abs(g) ** 2 * 0.5**4
    jac = jacobian_of_track(el, beam, orbit, h=1e-7)
    assert np.abs(jac[:4, :4] - m[:4, :4]).max() < abs(g) * 0.5**3 / 24 * 1.5


# ------------------------------------------------------------------ parameters
def test_defaults_are_madx_defaults():
    q = make("quadrupole", {"l": 1.0})
    assert (q.k1, q.k1s, q.tilt) == (0.0, 0.0, 0.0)
    b = make("sbend", {"l": 1.0, "angle": 0.1})
    assert b.fintx < 0 and b.fint == 0.0 and b.hgap == 0.0 and b.k0 == 0.0
    r = make("rbend", {"l": 1.0, "angle": 0.1})
    assert r.rbarc is True
    m = make("multipole", {})
    assert m.knl == [0.0] and m.ksl == [0.0]
    mat = make("matrix", {})
    assert mat.rm11 == 1.0 and mat.rm12 == 0.0 and mat.kick3 == 0.0
    c = make("crabcavity", {"volt": 1.0, "freq": 400.0})
    assert c.lag == 0.0 and c.harmon == 0.0
    rf = make("rfcavity", {})
    assert (rf.volt, rf.lag, rf.freq, rf.harmon) == (0.0, 0.0, 0.0, 0.0)
    # a list default is copied, not shared between elements
    m.knl.append(1.0)
    assert make("multipole", {}).knl == [0.0]


def test_accepts_and_extra():
    # what a class accepts is MAD-X's dictionary (madcrab.madx.dictionary); RBEND's
    # ``rbarc`` is madcrab's parameter (from OPTION, RBARC), which MAD-X 5.09 refuses
    # in an RBEND statement ("illegal keyword: rbarc", measured)
    from madcrab.madx.dictionary import element_keywords

    q = element_keywords("quadrupole")
    assert "k1" in q and "tilt" in q and "apertype" in q
    assert "k2" not in q and "angle" not in q
    assert "fintx" in element_keywords("sbend")
    assert "rbarc" in element_class("rbend").parameters
    assert "rbarc" not in element_keywords("rbend")
    assert element_class("hkicker") is element_class("kicker")
    assert element_class("HMONITOR") is element_class("monitor")
    assert element_class("ecollimator") is element_class("collimator")
    assert element_class("nonsense") is None
    el = make("quadrupole", {"l": 1.0, "apertype": "circle", "k1": 0.1})
    assert el.extra == {"apertype": "circle"}
    assert all(isinstance(k, str) for k in element_class("matrix").parameters)


def test_every_family_lists_its_parameters():
    for kw, cls in ELEMENT_TYPES.items():
        assert cls.keyword == kw or kw in cls.aliases
        assert isinstance(cls.parameters, dict)


def test_rbend_length_is_arc():
    r = make("rbend", {"l": 2.0, "angle": 0.4})
    assert r.length == pytest.approx(2.0 * 0.2 / math.sin(0.2), rel=1e-15)
    r.set("rbarc", False)
    assert r.length == 2.0


def test_cache_follows_attribute_changes():
    q = make("quadrupole", {"l": 1.0, "k1": 0.1})
    m1 = q.linear_map(BEAMS[0])
    q.set("k1", 0.2)
    m2 = q.linear_map(BEAMS[0])
    assert m1[1, 0] != m2[1, 0]
    q.k1 = 0.1
    assert np.array_equal(q.linear_map(BEAMS[0]), m1)
    m1[0, 0] = 99.0   # the cache hands out copies
    assert q.linear_map(BEAMS[0])[0, 0] != 99.0


def test_batch_equals_single():
    rng = np.random.default_rng(5)
    els = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MadcrabWarning)
        for kw in KEYWORDS:
            for _ in range(3):
                els.append(make(kw, random_params(kw, rng)))
    rng.shuffle(els)
    beam = BEAMS[1]
    for delta in (0.0, 1e-3):
        batch = linear_maps(els, beam, delta)
        single = np.array([e.linear_map(beam, delta) for e in els])
        assert np.abs(batch - single).max() < 1e-15
    orbits = rng.normal(size=(len(els), 6)) * 1e-4
    batch = linear_maps(els, beam, orbits=orbits)
    single = np.array([e.linear_map(beam, orbit=o) for e, o in zip(els, orbits, strict=True)])
    assert np.abs(batch - single).max() < 1e-14


def test_crab_harmon_without_freq_warns():
    with pytest.warns(MadcrabWarning, match="ignores HARMON"):
        c = make("crabcavity", {"volt": 1.0, "harmon": 35640, "lag": 0.0})
    assert c.kick_strength(BEAMS[0])[0] == 0.0
    with warnings.catch_warnings():
        warnings.simplefilter("error", MadcrabWarning)
        make("crabcavity", {"volt": 1.0, "freq": 400.0, "harmon": 35640})


def test_inert_elements_warn_on_strength():
    with pytest.warns(MadcrabWarning, match="WIRE is treated as a drift"):
        make("wire", {"l": 1.0, "current": [100.0]})
    with pytest.warns(MadcrabWarning, match="TWCAVITY"):
        make("twcavity", {"l": 1.0, "volt": 1.0, "freq": 3000.0})


def test_sbend_k1s_warns():
    el = make("sbend", {"l": 1.0, "angle": 0.1, "k1s": 0.1})
    with pytest.warns(MadcrabWarning, match="K1S"):
        el.linear_map(BEAMS[0])


def test_bad_attribute_values_raise_madx_element_error():
    from madcrab.errors import MadxElementError, MadxError
    with pytest.raises(MadxElementError, match=r"qf->k1 must be a number"):
        element_class("quadrupole")("qf", l=1.0, k1="strong")
    with pytest.raises(MadxError, match=r"m1->knl"):
        element_class("multipole")("m1", knl=[0.1, None])
    q = element_class("quadrupole")("qf", l=1.0, k1=1)
    assert isinstance(q.k1, float)
    r = element_class("rbend")("b", l=1.0, angle=0.1, rbarc=0.0)
    assert r.rbarc is False
    m = element_class("multipole")("m", knl=0.01)
    assert m.knl == [0.01]
    # strings stay strings where MAD-X has strings (kept as extra attributes)
    assert element_class("quadrupole")("q", apertype="circle").extra["apertype"] == "circle"


def test_madx_chromatic_bend_is_symplectic():
    """MAD-X's off-momentum bend model (first order in delta), made symplectic."""
    rng = np.random.default_rng(9)
    for trial in range(10):
        el = make("sbend", random_params("sbend", rng))
        beam = BEAMS[trial % len(BEAMS)]
        assert symplectic_error(el.linear_map(beam, delta=1e-3)) < 1e-12


@settings(max_examples=40, deadline=None)
@given(keyword=st.sampled_from(sorted(ELEMENT_TYPES)), volt=st.sampled_from([0.0, 3.0]),
       lag=st.sampled_from([0.0, 0.5, 0.25, 0.1]), freq=st.sampled_from([0.0, 400.0]))
def test_cavity_predicates_match_the_maps_and_the_tracking(keyword, volt, lag, freq):
    """``is_active_cavity``, ``is_crab_cavity``, ``is_active_crab_cavity`` and
    ``kicks_reference`` (what the optics asks) agree with what the element does: an
    active cavity focuses in ``z`` (``r65 != 0``), an active crab cavity gives ``px`` a
    ``z`` dependence (``r25 != 0``), and the reference particle's ``delta`` changes when
    the cavity kicks it."""
    cls = ELEMENT_TYPES[keyword]
    params = {k: v for k, v in (("volt", volt), ("lag", lag), ("freq", freq))
              if k in cls.parameters}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        e = cls("e", **params)
    if keyword in ("rfcavity", "crabcavity") and not freq:
        return  # no wave number: no linear signature to compare with
    m = e.linear_map(BEAMS[0])
    assert e.is_active_cavity == (keyword == "rfcavity" and abs(m[5, 4]) > 0)
    assert e.is_active_crab_cavity == (keyword == "crabcavity" and abs(m[1, 4]) > 0)
    assert e.is_crab_cavity == (keyword == "crabcavity")
    c = np.zeros((6, 1))
    if keyword in ("rfcavity", "crabcavity", "drift", "marker"):
        e.track(c, BEAMS[0])
        assert e.kicks_reference == (keyword == "rfcavity" and abs(c[5, 0]) > 1e-12)


def test_map_options_travel_with_the_call_and_the_lattice():
    """``madx_chromatic`` is an option of the call or of ``Lattice.options`` (no class
    state): a pickled lattice (what a Dask worker receives) computes the same maps as
    the lattice in the caller, and each element's own ``linear_map`` agrees."""
    import pickle

    from madcrab.elements._core import map_options
    from madcrab.errors import MadcrabError
    from madcrab.lattice import Lattice
    from madcrab.optics.maps import element_maps

    rng = np.random.default_rng(3)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MadcrabWarning)
        elems = [make(k, random_params(k, rng)) for k in ("sbend", "dipedge", "quadrupole")]
    lat = Lattice(elems, BEAMS[1])
    madx = element_maps(lat, delta=2e-3)
    exact = element_maps(lat, delta=2e-3, madx_chromatic=False)
    assert np.abs(madx[:2] - exact[:2]).max() > 1e-9       # the option matters for bends
    np.testing.assert_array_equal(madx[2], exact[2])       # and not for a quadrupole
    lat.options["madx_chromatic"] = False
    remote = pickle.loads(pickle.dumps(lat))
    np.testing.assert_array_equal(element_maps(remote, delta=2e-3), exact)
    for e, m in zip(elems, exact, strict=True):
        np.testing.assert_array_equal(e.linear_map(BEAMS[1], 2e-3, madx_chromatic=False), m)
    with pytest.raises(MadcrabError, match="unknown map option"):
        map_options(madx_chromatc=False)


# ------------------------------------------------------------------ series (exact oracle)
def _taylor(u: Fraction, first: int, terms: int = 25) -> Fraction:
    """``sum_n u^n / (2n + first)!`` in exact rational arithmetic."""
    return sum((u**n / math.factorial(2 * n + first) for n in range(terms)), Fraction(0))


def test_focus_series_is_the_taylor_series():
    """The series of ``focus_functions`` below ``|k l^2| = 1e-2`` against the Taylor
    series of cos, sin, (1 - cos), (x - sin) to 25 terms in exact rational arithmetic
    (``u = k l^2``; ``C = sum (-u)^n/(2n)!``, ``S = l sum (-u)^n/(2n+1)!``, ``D = l^2 sum
    (-u)^n/(2n+2)!``, ``F = l^3 sum (-u)^n/(2n+3)!``), near the switch where every term
    of madcrab's series counts (the u^4 term of F is 1e-11 of it there)."""
    from madcrab.elements._core import focus_functions
    length = 1.7
    for u in (-9.9e-3, -5e-3, -1e-3, 1e-4, 2e-3, 7e-3, 9.9e-3):
        k = u / length**2
        got = focus_functions(np.array([k]), np.array([length]))
        uq, lq = Fraction(k) * Fraction(length) ** 2, Fraction(length)
        want = [_taylor(-uq, 0), lq * _taylor(-uq, 1), lq**2 * _taylor(-uq, 2),
                lq**3 * _taylor(-uq, 3)]
        for g, w in zip(got, want, strict=True):
            assert abs(float(g[0]) - float(w)) <= 4e-16 * abs(float(w)), (u, g, float(w))


def test_elseparator_series_is_the_taylor_series():
    """Below ``|E l| = 0.05`` (E the kick per metre) ELSEPARATOR's tmsep uses series of
    cosh, sinh/E, (cosh - 1)/E^2: against their Taylor series to 25 terms in exact
    rational arithmetic, just below the switch where their last terms count."""
    beam = BEAMS[0]
    length = 2.0
    for ekl in (0.049, 0.03, 0.01):
        field = ekl / length * beam.pc / (1e-3 * beam.charge)   # MV/m
        el = make("elseparator", {"l": length, "ey": field})
        ek, r = el.madx_map(beam, 0.0)
        ekick = ekl / length
        u = Fraction(ekl) ** 2
        lq = Fraction(length)
        ch, sy, dy = _taylor(u, 0), lq * _taylor(u, 1), lq**2 * _taylor(u, 2)
        assert r[3, 3] == pytest.approx(float(ch), rel=4e-16, abs=0)
        assert r[2, 3] == pytest.approx(float(sy), rel=4e-16, abs=0)
        assert ek[2] * beam.beta / ekick == pytest.approx(float(dy), rel=1e-15, abs=0)


def test_physics_key_ignores_only_bookkeeping():
    """Elements that differ only in placement and labels share a physics key (their
    orbit steps are computed together, e.g. for the t column); a strength, the length,
    a misalignment or a fringe switch gives another key."""
    sbend = element_class("sbend")

    def bend(**kw):
        return sbend("b", **{"l": 2.0, "angle": 0.01, "k1": 0.1, **kw})

    ref = bend(at=1.0, slot_id=3, polarity=1).physics_key()
    assert bend(at=7.0, slot_id=9, polarity=-1, mech_sep=0.2).physics_key() == ref
    for change in ({"k1": 0.11}, {"l": 2.1}, {"dx": 1e-3}, {"kill_ent_fringe": True},
                   {"e1": 0.005}):
        assert bend(at=1.0, **change).physics_key() != ref, change
    assert element_class("rbend")("b", l=2.0, angle=0.01, k1=0.1).physics_key() != ref


# ------------------------------------------------- ELSEPARATOR: one step, both engines
def _separator_by_madx_maps(e, coords: np.ndarray, beam) -> np.ndarray:
    """The oracle of the separator's step: each particle through MAD-X's tmsep map at
    its own ``delta`` (``_tmsep``, which the MAD-X map tests check), carried to
    ``(x, px, ...)`` by ``S T^-1`` (``S = diag(1, 1, 1, 1, beta0, 1/beta0)``, ``T``
    conformal), plus the reference orbit's own slip ``l (1 - beta0/beta) + r56 delta``."""
    from madcrab.elements._core import drift_factor, madx_scales

    d = coords[5].copy()
    ek, r = e._tmsep(beam, d)
    st = madx_scales(beam.beta)[None, :] / e._conformal(d)
    dev = coords.T.copy()
    dev[:, 5] = 0.0
    out = st * (ek + np.einsum("nij,nj->ni", r, dev / st))
    _, r0 = e._tmsep(beam, np.zeros(1))
    el = float(e.l)
    field_r56 = r0[0, 4, 5] * beam.beta**2 - el * float(drift_factor(beam, 0.0))
    out[:, 4] += el * (1.0 - beta_ratio(beam, d)) + field_r56 * d
    out[:, 5] = d
    return out.T


@settings(max_examples=120, deadline=None)
@given(ex=st.floats(-80, 80), ey=st.floats(-80, 80), tilt=st.floats(-3, 3),
       length=st.floats(0.1, 6), beam=st.sampled_from(range(len(BEAMS))),
       low_energy=st.booleans(), seed=st.integers(0, 2**31))
def test_separator_step_is_tmsep_at_each_particles_delta(ex, ey, tilt, length, beam,
                                                        low_energy, seed):
    """ELSEPARATOR's one SEPARATOR operation, in NumPy and in the compiled tracking
    engine, against MAD-X's tmsep map at each particle's ``delta`` (fields up to 80
    MV/m; a 10 MeV proton takes the closed-form branch, ``|k l| > 0.05``)."""
    from madcrab.tracking import _jit

    b = (Beam.from_madx({"particle": "proton", "pc": 0.01}) if low_energy
         else BEAMS[beam])
    e = make("elseparator", {"l": length, "ex": ex, "ey": ey, "tilt": tilt})
    rng = np.random.default_rng(seed)
    c = rng.normal(size=(6, 7)) * np.array([1e-3, 1e-4, 1e-3, 1e-4, 1e-2, 1e-3])[:, None]
    c[5, 0] = 0.0
    expected = _separator_by_madx_maps(e, c.copy(), b)
    got = c.copy()
    e.track(got, b)
    # 4e-13 of each coordinate's size (the two sum the same terms in other orders:
    # hypothesis found 1.03e-13 in y, ey = 34 MV/m), and in z the rounding of
    # l (1 - beta0/beta) (the two compute beta0/beta in different orders: ~1e-16 each)
    tol = 4e-13 * np.abs(expected).max(axis=1, keepdims=True) + 1e-15 * length
    assert np.all(np.abs(got - expected) <= tol)
    if _jit.AVAILABLE:
        compiled = np.ascontiguousarray(c.copy())
        _jit.Program([e.kernel(b)], [0]).run(compiled, np.inf)
        assert np.all(np.abs(compiled - expected) <= tol)
