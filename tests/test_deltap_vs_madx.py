"""``twiss(deltap=...)`` against MAD-X 5.09's ``TWISS, DELTAP=...`` (cpymad, same text).

MAD-X's rule (twiss.f90, mad_beam.c): at ``deltap`` the probe particle of momentum
``p0 (1 + deltap)`` is the reference (``adjust_probe``: its ``beta_s``, ``gamma_s``;
element strengths over ``1 + deltap``, the orbit's ``pt = 0``). The closed orbit is found
at fixed momentum (tmclor), the element maps are its second-order maps about that orbit
(``RE + 2 TE . X``, tmtrak) and the dispersion is carried by them (twcptk: ``D <- RE
D``, ``D(5) = 0``, ``D(6) = 1``) from the periodic solution of the one-turn map (twcpin,
twdisp). So ``dx dpx dy dpy`` are derivatives in the probe's ``pt_s``, ``= (1 +
deltap) / beta_s`` times the derivatives in ``delta``; ``alfa`` is ``1/gamma_s^2 -
beta_s^2 (RT56 + RT5j D_j) / C`` (tw_summ), ``dq1 dq2`` are MAD-X's CHROM (tunes at
``deltap + 1e-6``) over ``beta_s``.

madcrab before (the maps in ``px / (1 + deltap)`` only, the dispersion per ``delta``
over ``beta_s``; ``alfa`` with madcrab's velocity slip; a line's start ``px`` and the
orbit inside elements those of tracked particles): on :data:`FODO` at ``deltap = 2e-3``
(``-5e-3``) ``dx`` 2.8e-3 (7.1e-3) off MAD-X's, ``re16 .. re56`` 1.1e-3 (2.8e-3),
``alfa`` 8.9e-2 (0.22) relative, a line's orbit 2.6e-6 m (6.7e-6 m) and ``betx``
2.3e-5; the SPS at 1e-3: ``dx`` 1.45e-3, ``alfa`` 5.8e-4.

Random rings (hypothesis): FODO cells of quadrupoles, sector and rectangular bends (edges,
``fint``, gradients, sextupole fields, tilts), thick sextupoles, skew quadrupoles, at
``deltap`` in [-5e-3, 5e-3], at 1 and 10 GeV/c; the orbit at ``deltap`` goes through
every element. Tolerances: what is left is MAD-X's own truncation of its bend map
(first-order ``dh`` terms; second order in ``deltap``, measured on single bends:
``RE(1,6)`` ``theta^2 deltap^2 / 4`` relative to madcrab's linearisation of the same
model), see :data:`TOL`.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from helpers import quick_first
from hypothesis import HealthCheck, Phase, assume, given, settings
from hypothesis import strategies as st
from test_madx_physics import _num, _signed, bend

import madcrab

cpymad = pytest.importorskip("cpymad.madx")
from corpus import madx_twiss_of  # noqa: E402

#: column -> the column whose largest value scales its deviation (itself, or for the
#: vertical dispersion 1e-2 of the horizontal one: a floor; ``re56`` at least
#: ``max|re51| max|re16|``), None: absolute [m]
COLUMNS = {"dx": "dx", "dpx": "dpx", "dy": "dx", "dpy": "dpx", "betx": "betx",
           "bety": "bety", "x": None, "y": None, "re16": "re16", "re26": "re26",
           "re36": "re16", "re46": "re26", "re56": "re56", "re51": "re51", "re52": "re52"}
SUMMARY = ("q1", "q2", "dq1", "dq2", "alfa", "gammatr")


@st.composite
def ring(draw) -> tuple[str, float]:
    """A random ring of ``ncell`` FODO cells with two bends each, a sextupole pair, a
    skew quadrupole or tilted bends (vertical dispersion), and a momentum offset."""
    ncell = draw(st.integers(2, 4))
    kf = draw(_num(0.28, 0.42))
    kd = -kf * draw(_num(0.9, 1.1))
    defs = [f"qf: quadrupole, l=0.5, k1={kf};", f"qd: quadrupole, l=0.5, k1={kd};",
            draw(bend("b1", field_errors=draw(st.booleans()))),
            draw(bend("b2", field_errors=False)),
            f"sf: sextupole, l=0.3, k2={draw(_num(0.0, 2.0))};",
            f"sd: sextupole, l=0.3, k2={-draw(_num(0.0, 3.0))};",
            f"sq: quadrupole, l=0.3, k1s={draw(_signed(2e-3, 0.02))};"]
    cell = 10.0
    places = []
    for c in range(ncell):
        at = c * cell
        places += [f"qf, at={at + 0.25};", f"sf, at={at + 1.0};", f"b1, at={at + 2.5};",
                   f"qd, at={at + 5.25};", f"sd, at={at + 6.0};", f"b2, at={at + 7.5};"]
        if c == 0:
            places.append(f"sq, at={at + 9.0};")
    pc = draw(st.sampled_from((1.0, 10.0)))
    deltap = draw(_signed(2e-4, 5e-3))
    text = ("\n".join(defs) + f"\nr: sequence, l={ncell * cell}, refer=centre;\n"
            + "\n".join(places) + "\nendsequence;\n"
            f"beam, particle=proton, pc={pc};\nuse, sequence=r;\n")
    return text, deltap


def madx_twiss(text: str, deltap: float, **twiss):
    """MAD-X's columns (:data:`COLUMNS`) and summary (:data:`SUMMARY`, a ring) of
    ``TWISS, DELTAP=deltap, RMATRIX`` (``twiss``: more attributes), or None when its
    TWISS fails (no closed orbit, unstable) or a ring's tune is within 0.03 of an
    integer or a half-integer (where MAD-X's truncated maps and madcrab's part most)."""
    mx = madx_twiss_of(text, COLUMNS, SUMMARY, rmatrix=True, tolerance=1e-15,
                       deltap=repr(deltap), **twiss)
    if mx is None:
        return None
    cols, summ = mx
    if "betx" not in twiss and any(min(q % 0.5, -q % 0.5) < 0.03
                                   for q in (summ["q1"], summ["q2"])):
        return None
    return cols, summ


def madcrab_twiss(text: str, **twiss):
    """madcrab's ``twiss`` of the program ``text`` (its warnings silenced)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", madcrab.MadxWarning)
        warnings.simplefilter("ignore", madcrab.MadcrabWarning)
        return madcrab.twiss(madcrab.loads(text), **twiss)


def deviations(text: str, deltap: float, **twiss) -> dict[str, float] | None:
    """madcrab's deviations from MAD-X at ``deltap`` (columns: see :data:`COLUMNS`;
    a ring's tunes and chromaticities absolute, ``alfa`` and ``sign(alfa)/gammatr^2``
    relative to ``max(|alfa|, 1e-3)``), or None when MAD-X's TWISS fails
    (:func:`madx_twiss`). ``twiss``: initial
    conditions of a line, ``centre``; a ring's TWISS has CHROM."""
    is_ring = "betx" not in twiss
    got_mx = madx_twiss(text, deltap, **({"chrom": True} if is_ring else {}), **twiss)
    if got_mx is None:
        return None
    want, summ = got_mx
    try:
        tw = madcrab_twiss(text, deltap=deltap, rmatrix=True, chrom=is_ring, **twiss)
    except madcrab.UnstableLatticeError:
        pytest.fail(f"madcrab finds the ring unstable, MAD-X does not:\n{text}")
    dev = {}
    for c, ref in COLUMNS.items():
        if twiss.get("centre") and c.startswith("re"):
            continue   # madcrab's CENTRE table has the exit's RMATRIX
        g, w = tw[c].to_numpy(dtype=float), want[c]
        assert len(g) == len(w)
        scale = 1.0 if ref is None else max(float(np.abs(w).max()),
                                            1e-2 * float(np.abs(want[ref]).max()))
        if c == "re56":   # its own scale: the path lengthening of the dispersion orbit
            scale = max(scale, float(np.abs(want["re51"]).max()
                                     * np.abs(want["re16"]).max()))
        dev[c] = float(np.abs(g - w).max()) / scale
    if is_ring:
        for k in ("q1", "q2", "dq1", "dq2"):
            dev[k] = abs(tw.attrs[k] - summ[k])
        # alfa relative to its size, at least 1e-3 (a ring near transition); gammatr
        # through sign(alfa) / gammatr^2
        scale = max(abs(summ["alfa"]), 1e-3)
        dev["alfa"] = abs(tw.attrs["alfa"] - summ["alfa"]) / scale
        g, w = tw.attrs["gammatr"], summ["gammatr"]
        dev["gammatr"] = abs(np.sign(g) / g**2 - np.sign(w) / w**2) / scale
    return dev


#: ``(floor, slope)``: the tolerance is ``floor + slope |deltap|``. Measured on 62
#: random rings (``deltap`` 2e-4 ... 5e-3, tunes 0.03 from (half-)integers; all within a
#: third of these) and :data:`FODO` (ring, line, centre at -5e-3 ... 5e-3): ``dx dpx
#: re16 re26 re51 re52`` 1.4e-7 at ``deltap = -3.9e-3`` (:data:`FODO` 3.5e-8 at 5e-3),
#: ``dy dpy re36 re46`` 1.3e-7, ``re56`` 1.8e-8 (of ``max|re51| max|re16|``), ``alfa``
#: 7.7e-8, betas 1.7e-10, orbit 1.1e-11 m, tunes 3.4e-11, ``dq1 dq2`` 6.2e-8 (MAD-X's
#: difference over 1e-6 in ``deltap``); the SPS at 1e-3: ``dx`` 1.8e-11, ``alfa``
#: 3.5e-11 (before: see the module docstring). What is left grows as ``deltap^2``:
#: MAD-X's truncated bend map (first-order ``dh``), which madcrab's symplectic model of
#: it follows to that order.
TOL: dict[str, tuple[float, float]] = {
    "disp": (2e-9, 1e-4), "vdisp": (5e-9, 3e-4), "beta": (3e-10, 1e-7),
    "orbit": (3e-12, 1e-8), "q": (1e-10, 1e-8), "dq": (2e-7, 0.0), "re56": (1e-10, 2e-5),
    "alfa": (1e-9, 5e-5)}
KIND = {"dy": "vdisp", "dpy": "vdisp", "re36": "vdisp", "re46": "vdisp",
        "betx": "beta", "bety": "beta", "x": "orbit", "y": "orbit", "re56": "re56",
        "q1": "q", "q2": "q", "dq1": "dq", "dq2": "dq", "alfa": "alfa", "gammatr": "alfa"}


def assert_agrees(dev: dict[str, float] | None, deltap: float, text: str) -> None:
    assert dev is not None, f"MAD-X's TWISS failed:\n{text}"
    bad = {}
    for k, v in dev.items():
        floor, slope = TOL[KIND.get(k, "disp")]
        if not v <= floor + slope * abs(deltap):
            bad[k] = v
    assert not bad, f"madcrab vs MAD-X at deltap = {deltap}: {bad}\n{text}"


FODO = """qf: quadrupole, l=0.5, k1=0.38;
qd: quadrupole, l=0.5, k1=-0.30;
b1: sbend, l=2.0, angle=0.08, e1=0.03, e2=-0.02, k1=0.01, hgap=0.02, fint=0.5;
b2: rbend, l=1.6, angle=0.06, k2=0.2, tilt=0.15;
sf: sextupole, l=0.3, k2=1.5;
sd: sextupole, l=0.3, k2=-2.5;
sq: quadrupole, l=0.3, k1s=0.01;
mb: multipole, knl={0.01, 0.02}, ksl={0.003};
r: sequence, l=30, refer=centre;
qf, at=0.25; sf, at=1; b1, at=2.5; qd, at=5.25; sd, at=6; b2, at=7.5; sq, at=9; mb, at=9.5;
qf, at=10.25; sf, at=11; b1, at=12.5; qd, at=15.25; sd, at=16; b2, at=17.5;
qf, at=20.25; sf, at=21; b1, at=22.5; qd, at=25.25; sd, at=26; b2, at=27.5;
endsequence;
beam, particle=proton, pc=1;
use, sequence=r;
"""


@pytest.mark.parametrize("deltap", quick_first([-5e-3, 2e-3]))
def test_fodo_ring_off_momentum_vs_madx(deltap):
    """Three FODO cells at 1 GeV/c (``beta0 = 0.73``: ``beta_s`` and ``beta0`` differ by
    0.4 ``deltap``) with edges, fringe, gradients, a tilted RBEND with a sextupole field,
    a skew quadrupole and a thin multipole with ``knl[0]``, ``ksl[0]``: the dispersion
    (``dy`` too), ``RE``, ``alfa``, ``gammatr``, tunes and chromaticities at ``deltap``
    are MAD-X's."""
    assert_agrees(deviations(FODO, deltap), deltap, FODO)


_SETTINGS = dict(deadline=None, derandomize=True, database=None,
                 suppress_health_check=[HealthCheck.too_slow],
                 phases=[Phase.explicit, Phase.generate])


@pytest.mark.slow
@settings(max_examples=4, **_SETTINGS)
@given(case=ring())
def test_random_rings_off_momentum_vs_madx(case):
    """Random rings of sector and rectangular bends (edges, fringe, gradients, sextupole
    fields, field errors, tilts), quadrupoles, sextupoles and a skew quadrupole at
    ``deltap`` in [-5e-3, 5e-3], at 1 and 10 GeV/c: madcrab's TWISS is MAD-X's."""
    text, deltap = case
    dev = deviations(text, deltap)
    assume(dev is not None)
    assert_agrees(dev, deltap, text)


@pytest.mark.slow
def test_line_and_centre_off_momentum_vs_madx():
    """A line from initial conditions with an orbit (MAD-X's ``px`` per its probe's
    momentum) and the ring's ``TWISS, CENTRE`` at ``deltap`` (the orbit inside the
    elements at the probe's momentum, as the closed orbit)."""
    init = {"betx": 12.0, "bety": 4.0, "alfx": 0.3, "dx": 1.5, "dpx": 0.1, "dy": 0.2,
            "x": 1e-3, "px": 1e-4, "y": -5e-4, "py": 2e-4}
    assert_agrees(deviations(FODO, 3e-3, **init), 3e-3, FODO)
    assert_agrees(deviations(FODO, -4e-3, centre=True), -4e-3, FODO)


@st.composite
def line_with_orbit(draw) -> tuple[str, float, dict[str, float]]:
    """A random line (the cells of :func:`ring`) from initial conditions with an orbit
    ``x px y py``, on momentum or at the ring's ``deltap``."""
    text, deltap = draw(ring())
    init = {"betx": draw(_num(3.0, 20.0)), "bety": draw(_num(3.0, 20.0)),
            "alfx": draw(_signed(0.0, 1.0)), "alfy": draw(_signed(0.0, 1.0)),
            "x": draw(_signed(1e-5, 2e-3)), "px": draw(_signed(1e-5, 1e-3)),
            "y": draw(_signed(1e-5, 2e-3)), "py": draw(_signed(1e-5, 1e-3))}
    return text, draw(st.sampled_from((0.0, deltap))), init


def line_chrom_deviations(text: str, deltap: float, init: dict[str, float]) -> dict | None:
    """``dq1 dq2`` (absolute) and the columns ``betx bety x y`` (relative to their
    largest value; the orbit absolute) of a line's ``TWISS, CHROM`` from ``init`` at
    ``deltap``, madcrab against MAD-X; None when MAD-X's TWISS fails."""
    mx = madx_twiss_of(text, ("betx", "bety", "x", "y"), ("dq1", "dq2"), chrom=True,
                       deltap=repr(deltap), **init)
    if mx is None:
        return None
    want, summ = mx
    tw = madcrab_twiss(text, deltap=deltap, chrom=True, ring=False, **init)
    dev = {k: abs(tw.attrs[k] - v) for k, v in summ.items()}
    for c, w in want.items():
        scale = 1.0 if c in ("x", "y") else float(np.abs(w).max())
        dev[c] = float(np.abs(tw[c].to_numpy(dtype=float) - w).max()) / scale
    return dev


@pytest.mark.slow
@settings(max_examples=6, **_SETTINGS)
@given(case=line_with_orbit())
def test_line_chromaticity_with_orbit_vs_madx(case):
    """A line's ``TWISS, CHROM`` with an initial orbit, on momentum and off it: MAD-X's
    second TWISS at ``deltap + 1e-6`` starts from the same ``px, py`` per its probe's
    momentum and moves the orbit at that fixed momentum (measured before: a line with
    ``px = 1.2e-3`` had ``dq1`` 6.8e-4 off MAD-X at ``deltap = 0``, 1e-10 at 2e-3;
    after, 1.1e-10 at both)."""
    text, deltap, init = case
    dev = line_chrom_deviations(text, deltap, init)
    assume(dev is not None)
    assert_agrees(dev, deltap, text)


@pytest.mark.slow
def test_sps_off_momentum_vs_madx():
    """The SPS of the corpus (thick, 20.13/20.18) at ``deltap = 1e-3``: dispersion,
    orbit, optics and summary are MAD-X's (measured: ``dx`` 1.8e-11 of its size, ``alfa``
    3.5e-11 relative; before ``dx`` 1.45e-3, ``alfa`` 5.8e-4)."""
    from corpus import load, madx, recipe

    r, deltap = recipe("xt_sps_thick"), 1e-3
    with madx(r) as m:
        t = m.twiss(chrom=True, tolerance=1e-15, deltap=repr(deltap))
        want = {c: np.asarray(t[c], dtype=float) for c in ("dx", "dpx", "betx", "bety",
                                                             "x")}
        summ = {k: float(m.table.summ[k][0]) for k in SUMMARY}
    tw = madcrab.twiss(load(r), deltap=deltap)
    dev = {c: float(np.abs(tw[c].to_numpy() - w).max())
           / (1.0 if c == "x" else float(np.abs(w).max())) for c, w in want.items()}
    dev.update({k: abs(tw.attrs[k] - v) / (abs(v) if k in ("alfa", "gammatr") else 1.0)
                for k, v in summ.items()})
    assert_agrees(dev, deltap, r.name)


#: one element of each family with a delta column off momentum (MAD-X's at ``deltap``
#: differs from the derivative of the orbit: bends' first-order ``dh`` model, a thin
#: multipole's ``knl[0] / (1 + deltap)``, a separator's map in the probe's ``pt``)
ELEMENTS = [
    ("sbend", {"l": 1.0, "angle": 0.3, "k1": 0.05, "e1": 0.1, "e2": -0.05, "fint": 0.5,
               "hgap": 0.02, "tilt": 0.2}),
    ("rbend", {"l": 1.5, "angle": 0.1, "k2": 0.5, "tilt": -0.3}),
    ("multipole", {"knl": [0.02, 0.05], "ksl": [0.01], "tilt": 0.3}),
    ("elseparator", {"l": 2.0, "ex": 30.0, "ey": -10.0}),
    ("quadrupole", {"l": 0.5, "k1": 0.3, "k1s": 0.1}),
    ("sextupole", {"l": 0.3, "k2": 2.0, "k2s": 1.0}),
    ("solenoid", {"l": 1.0, "ks": 0.3}),
]


@pytest.mark.slow
@pytest.mark.parametrize("deltap", [2e-3, -5e-3])
def test_element_delta_columns_vs_madx(deltap):
    """Each family's delta column at ``deltap`` about an orbit (MAD-X's ``RE(1:4, 6)`` of
    one element in a line, ``TWISS, DELTAP, RMATRIX``, at 2 GeV: ``beta_s`` 4e-4 off
    ``beta0`` at 2e-3) is madcrab's map in the probe's coordinates over ``beta_s``
    (measured 1.3e-6 for the 0.3 rad bend at -5e-3, MAD-X's truncation; 5.5e-8 for the
    separator at either offset, its field's second-order terms about the orbit, see
    ``test_element_maps_vs_madx.py``; 6e-10 for the others; with ``beta0`` for the
    separator's ``pt`` 4.4e-4)."""
    from test_element_maps_vs_madx import madx_element_map, ours

    from madcrab.optics.twiss import _rescale_momenta

    orbit = {"x": 2e-3, "px": 3e-4, "y": -1e-3, "py": 2e-4}
    bad = {}
    for keyword, params in ELEMENTS:
        re, _, _, _ = madx_element_map(keyword, params, "p2", deltap=deltap, orbit=orbit)
        el, beam = ours(keyword, params, "p2")
        p = 1.0 + deltap
        bg = beam.beta * beam.gamma * p
        x0 = np.array([orbit["x"], orbit["px"] * p, orbit["y"], orbit["py"] * p, 0.0,
                       deltap])
        got = _rescale_momenta(el.linear_map(beam, orbit=x0), deltap)[:4, 5]
        want = re[:4, 5] * bg / np.sqrt(1.0 + bg * bg)
        dev = float(np.abs(got - want).max() / np.abs(want).max())
        tol = (0.1 * deltap**2 if keyword.endswith("bend")
               else 2e-7 if keyword == "elseparator" else 1e-8)
        if not dev < tol:
            bad[keyword] = dev
    assert not bad, bad


def test_deltap_range_is_refused():
    """MAD-X's ``TWISS, DELTAP=a:b:c`` (one TWISS per offset of a range): madcrab's
    twiss takes one offset and says so."""
    lat = madcrab.loads(FODO)
    for bad in ("0.001:0.003:0.001", [1e-3, 2e-3]):
        with pytest.raises(madcrab.MadcrabError, match="one momentum offset"):
            madcrab.twiss(lat, deltap=bad)
