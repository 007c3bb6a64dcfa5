"""MAD-X physics that madcrab must follow, against live MAD-X (cpymad): ``BEAM, BV = -1``.

``BV = -1`` (LHC beam 2) changes the sign of the magnetic strengths, kicks and bend
angles as MAD-X's element routines see them, with MAD-X 5.09's own rules for the bend
edges (with and without ``K0``, RBEND with and without ``rbarc``) and the RF phase.
The differential test writes random small rings (quadrupoles, sector and rectangular
bends with edges, gradients and sextupole components, kickers, thin multipoles,
sextupoles, octupoles, solenoids) with a closed orbit through all of them, and compares
madcrab's TWISS with MAD-X's at ``BV = -1``. A ring MAD-X finds unstable is not counted.
"""

from __future__ import annotations

import re
import warnings

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, Phase, assume, given, settings
from hypothesis import strategies as st

import madcrab

cpymad = pytest.importorskip("cpymad.madx")
from corpus import madx_twiss_of  # noqa: E402

#: each test runs MAD-X and madcrab on small rings (about 20 s of CPU for the module)
pytestmark = pytest.mark.slow

#: tolerances as the corpus Twiss test (betas relative, the rest absolute)
BETA_TOL, ALFA_TOL, DISP_TOL, ORBIT_TOL, TUNE_TOL, CHROM_TOL = (1e-6, 1e-6, 1e-6, 1e-9,
                                                                1e-7, 1e-3)


#: MAD-X's columns these tests compare
MADX_COLUMNS = ("betx", "bety", "alfx", "alfy", "mux", "muy", "dx", "dpx", "dy", "dpy",
                "x", "px", "y", "py", "r11", "r12", "r21", "r22", "t", "pt")


def madx_twiss(text: str) -> tuple[pd.DataFrame, dict[str, float]] | None:
    """MAD-X's TWISS, CHROM of ``text`` (orbit to 1e-15) as a table and its summary;
    None when TWISS fails."""
    mx = madx_twiss_of(text, MADX_COLUMNS, chrom=True, tolerance=1e-15)
    return None if mx is None else (pd.DataFrame(mx[0]), mx[1])


def madcrab_twiss(text: str):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", madcrab.MadxWarning)
        warnings.simplefilter("ignore", madcrab.MadcrabWarning)
        lat = madcrab.loads(text)
        return lat, madcrab.twiss(lat)


def compare(text: str) -> dict[str, float] | None:
    """Largest deviations of madcrab's TWISS from MAD-X's; None when MAD-X fails."""
    mx = madx_twiss(text)
    if mx is None:
        return None
    df, summ = mx
    try:
        lat, tw = madcrab_twiss(text)
    except madcrab.UnstableLatticeError:
        return {"madcrab_unstable": 1.0}
    assert len(tw) == len(df)
    dev = {c: float(np.max(np.abs(tw[c].to_numpy() / df[c].to_numpy() - 1)))
           for c in ("betx", "bety")}
    for c in ("alfx", "alfy", "dx", "dpx", "dy", "dpy", "x", "px", "y", "py"):
        dev[c] = float(np.max(np.abs(tw[c].to_numpy() - df[c].to_numpy())))
    for k in ("q1", "q2", "dq1", "dq2"):
        dev[k] = abs(tw.attrs[k] - summ[k])
    dev["orbit_size"] = float(np.max(np.abs(df["x"])) + np.max(np.abs(df["y"])))
    return dev


def assert_agrees(dev: dict[str, float], text: str) -> None:
    tol = {"betx": BETA_TOL, "bety": BETA_TOL, "alfx": ALFA_TOL, "alfy": ALFA_TOL,
           "dx": DISP_TOL, "dpx": DISP_TOL, "dy": DISP_TOL, "dpy": DISP_TOL,
           "x": ORBIT_TOL, "px": ORBIT_TOL, "y": ORBIT_TOL, "py": ORBIT_TOL,
           "q1": TUNE_TOL, "q2": TUNE_TOL, "dq1": CHROM_TOL, "dq2": CHROM_TOL,
           "madcrab_unstable": 0.0}
    bad = {k: v for k, v in dev.items() if k in tol and not v <= tol[k]}
    assert not bad, f"madcrab vs MAD-X: {bad}\n{text}"


# --------------------------------------------------------------------------- generator
def _num(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.floats(lo, hi, allow_nan=False).map(lambda v: float(f"{v:.6g}"))


def _signed(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.tuples(st.sampled_from((-1.0, 1.0)), _num(lo, hi)).map(lambda t: t[0] * t[1])


@st.composite
def bend(draw, name: str, field_errors: bool = True) -> str:
    """A random SBEND or RBEND; ``field_errors``: its ``K0`` (if given) off its curvature
    and a ``KTAP`` may be drawn (without: ``K0`` only on an SBEND, equal to it)."""
    kind = draw(st.sampled_from(("sbend", "rbend")))
    length = draw(_num(0.5, 2.0))
    angle = draw(_signed(0.005, 0.08))
    attrs = [f"l={length}", f"angle={angle}"]
    if draw(st.booleans()):
        attrs += [f"e1={draw(_signed(0.0, 0.05))}", f"e2={draw(_signed(0.0, 0.05))}"]
    if draw(st.booleans()):
        attrs.append(f"k1={draw(_signed(0.0, 0.02))}")
    if draw(st.booleans()):
        attrs.append(f"k2={draw(_signed(0.0, 0.3))}")
    if draw(st.booleans()):
        attrs += [f"hgap={draw(_num(0.0, 0.04))}", f"fint={draw(_num(0.0, 0.6))}"]
    if not field_errors:
        if draw(st.booleans()) and kind == "sbend":
            attrs.append(f"k0={angle / length!r}")    # the field of the bend, given
    else:
        if draw(st.booleans()):   # the field of the bend given, with a field error
            attrs.append(f"k0={angle / length * (1 + draw(_signed(0.0, 2e-3)))!r}")
        if draw(st.booleans()):
            attrs.append(f"ktap={draw(_signed(0.0, 3e-3))}")  # tapering: a dipole error
    if draw(st.booleans()):
        attrs.append(f"tilt={draw(_signed(0.0, 0.3))}")
    return f"{name}: {kind}, {', '.join(attrs)};"


@st.composite
def insert(draw, name: str) -> str:
    kind = draw(st.sampled_from(("kicker", "hkicker", "vkicker", "multipole", "sextupole",
                                 "octupole", "quadrupole", "solenoid")))
    if kind == "kicker":
        body = f"kicker, hkick={draw(_signed(0, 3e-4))}, vkick={draw(_signed(0, 3e-4))}"
    elif kind in ("hkicker", "vkicker"):
        body = f"{kind}, kick={draw(_signed(0, 3e-4))}"
    elif kind == "multipole":
        knl = [draw(_signed(0, 2e-4)), draw(_signed(0, 0.02)), draw(_signed(0, 0.5))]
        ksl = [0.0, draw(_signed(0, 0.01)), draw(_signed(0, 0.2))]
        body = (f"multipole, knl={{{', '.join(map(str, knl))}}}, "
                f"ksl={{{', '.join(map(str, ksl))}}}")
    elif kind == "sextupole":
        body = f"sextupole, l=0.3, k2={draw(_signed(0, 2.0))}, k2s={draw(_signed(0, 1.0))}"
    elif kind == "octupole":
        body = f"octupole, l=0.3, k3={draw(_signed(0, 50.0))}, k3s={draw(_signed(0, 20))}"
    elif kind == "quadrupole":
        body = (f"quadrupole, l=0.3, k1={draw(_signed(0, 0.02))}, "
                f"k1s={draw(_signed(0, 0.01))}")
    else:
        body = f"solenoid, l=0.5, ks={draw(_signed(0, 0.1))}"
    return f"{name}: {body};"


@st.composite
def ring_bv_minus(draw) -> str:
    """A random two-cell ring seen by a proton beam with ``BV = -1``."""
    kf = draw(_num(0.15, 0.3))
    kd = -draw(_num(0.15, 0.3))
    defs = [f"qf: quadrupole, l=0.5, k1={kf};", f"qd: quadrupole, l=0.5, k1={kd};",
            draw(bend("b1")), draw(bend("b2")), draw(insert("i1")), draw(insert("i2")),
            draw(insert("i3")),
            # always an orbit: it goes through every element off axis
            f"kk: kicker, hkick={draw(_signed(5e-5, 2e-4))}, "
            f"vkick={draw(_signed(5e-5, 2e-4))};"]
    places = ("qf, at=0; b1, at=2; i1, at=6; qd, at=10; b2, at=13; i2, at=17; "
              "qf, at=20; kk, at=23; b1, at=25; qd, at=30; i3, at=33; b2, at=35;")
    rbarc = "" if draw(st.booleans()) else "option, rbarc=false;\n"
    return (rbarc + "\n".join(defs) + f"\nring: sequence, l=40, refer=entry;\n{places}\n"
            "endsequence;\nbeam, particle=proton, pc=10, bv=-1;\nuse, sequence=ring;\n")


# no shrinking (a failure shrank for 80 s in CI): the failing ring is printed as drawn.
# Measured on 100 random (not derandomized) rings at BV = -1 and the 8 fixed ones:
# dq1/dq2 within 3e-6 (was 1e-3..0.13 at mm-cm orbits before MAD-X's TE at deltap for
# sextupoles and bends and the bend's off-momentum orbit), orbit 9e-12 m, dx 1.5e-9
# (a 12 cm orbit; the 4-D orbit search no longer stops short on a stale Jacobian)
@settings(max_examples=8, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow],
          phases=[Phase.explicit, Phase.reuse, Phase.generate])
@given(ring_bv_minus())
def test_bv_minus_one_twiss_vs_madx_generated(text):
    """Random rings with an orbit through bends, kickers, multipoles, sextupoles, ...:
    madcrab's TWISS at ``BEAM, BV = -1`` is MAD-X's, chromaticity about the orbit
    included (MAD-X's ``TWISS, CHROM``: the closed orbit and the second-order maps at
    ``deltap + 1e-6``)."""
    dev = compare(text)
    assume(dev is not None)
    assert dev["orbit_size"] > 1e-6  # the orbit is real
    assert_agrees(dev, text)


#: drawn by the generator below: coupled, MAD-X's q2 = 0.5063, stable in MAD-X only for
#: kqd in about [-0.1826, -0.182]
NEAR_HALF_INTEGER_RING = """option, rbarc=false;
qf: quadrupole, l=0.5, k1=0.25;
qd: quadrupole, l=0.5, k1=-0.182358;
b1: sbend, l=1.27551, angle=-0.07905, e1=-0.0332189, e2=-0.0383428, k1=0.0160628,
    k0=-0.061975209916033586;
b2: rbend, l=1.54186, angle=0.0266848, k2=-0.0328661, ktap=0.00132833, tilt=-0.115611;
i1: hkicker, kick=-0.000116485;
i2: sextupole, l=0.3, k2=1.80002, k2s=-0.376856;
i3: sextupole, l=0.3, k2=-1.1, k2s=-0.814276;
kk: kicker, hkick=8.27295e-05, vkick=0.000175482;
ring: sequence, l=40, refer=entry;
qf, at=0; b1, at=2; i1, at=6; qd, at=10; b2, at=13; i2, at=17; qf, at=20; kk, at=23;
b1, at=25; qd, at=30; i3, at=33; b2, at=35;
endsequence;
beam, particle=proton, pc=10, bv=-1;
use, sequence=ring;
"""


def test_coupled_ring_near_half_integer_vs_madx():
    """The closed-orbit search tests the stability of each new Jacobian, but a Jacobian
    about a Newton iterate is not the ring's: here the first ones fail the test while
    the ring about its orbit is stable (MAD-X: q2 = 0.50626). madcrab reported it
    unstable (cos mu_y = -1.0008) until such a failure was kept for a search that
    fails, not raised."""
    dev = compare(NEAR_HALF_INTEGER_RING)
    assert "madcrab_unstable" not in dev
    assert_agrees(dev, NEAR_HALF_INTEGER_RING)


TAPERED_RING = """qf: quadrupole, l=0.5, k1=0.2;
qd: quadrupole, l=0.5, k1=-0.2;
b1: sbend, l=2, angle=0.05, k1=0.01, e1=0.02, e2=-0.01, hgap=0.02, fint=0.5, ktap={t1};
b2: rbend, l=1.5, angle=-0.04, k2=0.2, ktap={t2};
b3: sbend, l=1.5, angle=0.03, k0=0.0201, tilt=0.1;
ring: sequence, l=40, refer=entry;
qf, at=0; b1, at=2; qd, at=10; b2, at=13; qf, at=20; b3, at=25; qd, at=30; b1, at=35;
endsequence;
beam, particle=proton, pc=10, bv={bv};
use, sequence=ring;
"""


@pytest.mark.parametrize("bv", [1, -1])
def test_tapered_bends_twiss_vs_madx(bv):
    """KTAP of a bend is a dipole field error ``ktap * angle`` (MAD-X 5.09), and a bend
    whose ``k0`` is not its ``angle / l`` has one too: they make a closed orbit, which
    madcrab's TWISS follows as MAD-X's does (tmsect's first-order "effect of dipole
    error"), with the optics and chromaticity about it."""
    dev = compare(TAPERED_RING.format(t1=2e-3, t2=-3e-3, bv=bv))
    assert dev["orbit_size"] > 1e-4   # the errors make the orbit
    assert_agrees(dev, TAPERED_RING)


SEXTUPOLE_RING = """qf: quadrupole, l=0.5, k1=0.2;
qd: quadrupole, l=0.5, k1=-0.2;
sx: sextupole, l=0.3, k2=2.0, k2s=0.5, tilt=0.1;
kk: kicker, hkick={kick}, vkick={kick};
ring: sequence, l=40, refer=entry;
qf, at=0; sx, at=6; qd, at=10; qf, at=20; kk, at=23; qd, at=30;
endsequence;
beam, particle=proton, pc=10, bv={bv};
use, sequence=ring;
"""


@pytest.mark.parametrize("bv", [1, -1])
def test_thick_sextupole_orbit_vs_madx(bv):
    """MAD-X's TWISS moves the closed orbit through a thick sextupole with its
    second-order map (``sxbody``, ``tmtrak``); madcrab's :meth:`Sextupole.orbit_step`
    does the same. With drift-kick-drift the orbit was off by 2e-7 m at this 25 mm
    orbit (third order in the orbit); measured now: 2.3e-11 m, betas 5.4e-11."""
    dev = compare(SEXTUPOLE_RING.format(kick=8e-4, bv=bv))
    assert dev["orbit_size"] > 0.02
    assert max(dev["x"], dev["y"], dev["px"], dev["py"]) < 1e-10  # 4x the measured
    assert max(dev["betx"], dev["bety"]) < 1e-9


CHROM_RING = """qf: quadrupole, l=0.5, k1=0.2;
qd: quadrupole, l=0.5, k1=-0.2;
x: {element};
kk: kicker, hkick=8e-4, vkick=8e-4;
ring: sequence, l=40, refer=entry;
qf, at=0; x, at=6; qd, at=10; qf, at=20; kk, at=23; qd, at=30;
endsequence;
beam, particle=proton, pc=10, bv={bv};
use, sequence=ring;
"""


@pytest.mark.parametrize("bv", [1, -1])
@pytest.mark.parametrize("element,tol", [
    ("sextupole, l=0.3, k2=2.0, k2s=0.5, tilt=0.1", 1e-8),
    ("sbend, l=2, angle=0.05, k2=0.3", 5e-5),
    ("sbend, l=2, angle=0.05, k1=0.01, k2=0.3, e1=0.02, e2=0.03", 5e-5),
    ("rbend, l=2, angle=0.05, k2=0.3, tilt=0.1", 5e-5),
])
def test_chromaticity_about_an_orbit_vs_madx(element, tol, bv):
    """MAD-X's ``TWISS, CHROM`` about a 25 mm closed orbit: the tunes at ``deltap +
    1e-6`` come from the second-order maps at that ``deltap`` (tmsext, tmbend: ``k2 /
    (1+deltap)`` in ``x' = px/(1+deltap)``) about the orbit there, which moves through
    the bend by MAD-X's off-momentum map (``E + A X + T X X``). Measured: sextupole
    1e-9, bends <= 1.1e-5 (before: 2e-5 and 3e-4..1.8e-3)."""
    dev = compare(CHROM_RING.format(element=element, bv=bv))
    assert dev is not None and dev["orbit_size"] > 0.02
    assert max(dev["dq1"], dev["dq2"]) < tol
    assert max(dev["x"], dev["y"]) < 1e-10


FIXED = """{option}
qf: quadrupole, l=0.5, k1=0.2;
qd: quadrupole, l=0.5, k1=-0.2;
x: {element};
k: kicker, hkick=2e-4, vkick=2e-3;
ring: sequence, l=40, refer=entry;
qf, at=0; qd, at=10; x, at=17; qf, at=20; k, at=25; qd, at=30;
endsequence;
beam, particle=proton, pc=10, bv=-1;
use, sequence=ring;
"""


@pytest.mark.parametrize("element,option", [
    ("sbend, l=2, angle=0.05, e1=0.01, e2=0.02, k1=0.01, k2=0.1, fint=0.5, hgap=0.03", ""),
    ("sbend, l=2, angle=0.05, k0=0.025, e1=0.01, e2=0.02, k1=0.01, k2=0.1", ""),
    ("rbend, l=2, angle=0.05, e1=0.01, k1=0.01, k2=0.1", ""),
    ("rbend, l=2, angle=0.05, e1=0.01, k1=0.01, k2=0.1", "option, rbarc=false;"),
    ("rbend, l=2, angle=0.05, k0=0.025, e1=0.01, k1=0.01", "option, rbarc=false;"),
    # MAD-X turns XROTATION / YROTATION the other way at BV = -1 (unflipped: the orbit
    # was off by 3e-3 m)
    ("xrotation, angle=1e-4", ""),
    ("yrotation, angle=-1e-4", ""),
    ("sbend, l=2, angle=0.05, k1=0.01, e1=0.02, e2=0.01, h1=0.3, h2=-0.2, fint=0.5, "
     "hgap=0.03", ""),
])
def test_bv_minus_one_element_rules_vs_madx(element, option):
    """The edge rules of MAD-X 5.09's bends at BV = -1 (with and without K0, RBEND with
    and without rbarc), with an orbit through the bend."""
    text = FIXED.format(element=element, option=option)
    dev = compare(text)
    assert dev is not None
    assert_agrees(dev, text)


@pytest.mark.parametrize("element", [
    "srotation, angle=0.02",
    "matrix, l=0.5, rm11=1, rm12=0.5, rm22=1, rm33=1, rm34=0.5, rm44=1, rm55=1, rm66=1, "
    "kick1=1e-4, kick2=-2e-5, kick3=-1e-4, kick4=3e-5",
])
def test_bv_minus_one_orbit_through_srotation_and_matrix(element):
    """MAD-X does not turn SROTATION or a MATRIX's kicks at BV = -1, nor does madcrab:
    the orbit through them agrees (measured 4e-18 m). (The optics are not compared on
    this ring: its quadrupoles make trA = trD of the one-turn map, where the sign that
    picks MAD-X's Edwards-Teng branch (twcpin) is round-off, see
    test_srotation_coupled_optics_vs_madx; a MATRIX differs off momentum.)"""
    dev = compare(FIXED.format(element=element, option=""))
    assert dev is not None and dev["orbit_size"] > 1e-4
    assert max(dev["x"], dev["px"], dev["y"], dev["py"]) < 1e-12


def test_bv_is_plus_or_minus_one():
    from madcrab.beam import Beam
    assert Beam.from_madx({"bv": -1}).bv == -1.0
    with pytest.raises(madcrab.MadxError, match="BV = 2"):
        Beam.from_madx({"bv": 2})


# --------------------------------------------------------------------------- BEAMBEAM
BB_RING = """
qf: quadrupole, l=0.5, k1=0.2;
qd: quadrupole, l=0.5, k1=-0.2;
{defs}
ring: sequence, l=40, refer=entry;
qf, at=0; bb1, at=5; qd, at=10; bb2, at=15; qf, at=20; bb3, at=25; qd, at=30; bb4, at=35;
endsequence;
beam, particle=proton, pc=10, {beam};
use, sequence=ring;
"""

BB_CASES = {
    # round, flat (x), flat (y), offset (coupling), opposite charge, element npart
    "round_flat_offset": (
        "bb1: beambeam, sigx=1e-3, sigy=1e-3;\n"
        "bb2: beambeam, sigx=2e-3, sigy=0.5e-3;\n"
        "bb3: beambeam, sigx=0.4e-3, sigy=1.5e-3, xma=0.5e-3, yma=-0.7e-3;\n"
        "bb4: beambeam, sigx=1e-3, sigy=1e-3, xma=1.5e-3, yma=1e-3, charge=-1;",
        "npart=2e11"),
    "npart_from_bcurrent": (
        "bb1: beambeam, sigx=1e-3, sigy=0.8e-3;\n"
        "bb2: beambeam, sigx=1e-3, sigy=1e-3, npart=5e10;\n"
        "bb3: beambeam, sigx=0.3e-3, sigy=0.6e-3, xma=2e-3;\n"
        "bb4: beambeam, sigx=1e-3, sigy=1e-3, bbdir=1, npart=3e13;",
        "bcurrent=0.02"),
    "electron_opposite_charge": (
        "bb1: beambeam, sigx=1e-4, sigy=1e-4, charge=1;\n"
        "bb2: beambeam, sigx=3e-4, sigy=0.2e-4, charge=1, xma=1e-4;\n"
        "bb3: beambeam, sigx=1e-4, sigy=2e-4;\n"
        "bb4: beambeam, sigx=2e-4, sigy=1e-4, yma=1e-4, bbdir=0;",
        "npart=2e8"),
}


@pytest.mark.parametrize("case", sorted(BB_CASES))
def test_beambeam_lenses_twiss_vs_madx(case):
    """Rings with several BEAMBEAM lenses (round, flat both ways, offset ``xma/yma``,
    both charge signs, BBDIR, the element's NPART and the beam's, NPART from BCURRENT and
    the ring length): madcrab's tunes and optics are MAD-X's TWISS."""
    defs, beam = BB_CASES[case]
    text = BB_RING.format(defs=defs, beam=beam)
    if case.startswith("electron"):
        text = text.replace("particle=proton, pc=10", "particle=electron, pc=2")
    mx = madx_twiss(text)
    assert mx is not None
    df, summ = mx
    lat, tw = madcrab_twiss(text)
    # the lenses made markers (without the lenses' attributes: MAD-X's MARKER has no
    # SIGX, it stops, "illegal keyword", as madcrab now does)
    without = madcrab_twiss(re.sub(r"beambeam,[^;]*;", "marker;", text))[1]
    # the lenses matter: tune shifts far above the tolerance
    shift = max(abs(tw.attrs["q1"] - without.attrs["q1"]),
                abs(tw.attrs["q2"] - without.attrs["q2"]))
    assert shift > 1e-3, shift
    dev = {c: float(np.max(np.abs(tw[c].to_numpy() / df[c].to_numpy() - 1)))
           for c in ("betx", "bety")}
    for c in ("alfx", "alfy", "r11", "r12", "r21", "r22"):
        dev[c] = float(np.max(np.abs(tw[c].to_numpy() - df[c].to_numpy())))
    dev["q1"] = abs(tw.attrs["q1"] - summ["q1"])
    dev["q2"] = abs(tw.attrs["q2"] - summ["q2"])
    tol = {"betx": BETA_TOL, "bety": BETA_TOL, "q1": TUNE_TOL, "q2": TUNE_TOL}
    bad = {k: v for k, v in dev.items() if not v <= tol.get(k, ALFA_TOL)}
    assert not bad, f"{case}: {bad} (tune shift of the lenses {shift:.3g})"


# --------------------------------------------------------------------------- RF on
def _rf_ring_with_orbit(tmp_path):
    """``lattices/fodo_ring.seq`` with its monitors made thin kickers (an orbit whose
    path length moves the 6-D orbit in z and delta), the crab cavity on, the RF lag off
    the zero crossing."""
    from pathlib import Path

    src = (Path(__file__).parent.parent / "lattices" / "fodo_ring.seq").read_text()
    assert "bpm: monitor;" in src
    (tmp_path / "fodo_ring.seq").write_text(
        src.replace("bpm: monitor;", "bpm: kicker, hkick=1e-5, vkick=-1e-5;"))
    return ('call, file="fodo_ring.seq";\nv_crab = 0.5;\nlag_rf = 0.45;\n'
            'use, sequence=fodo_ring;\n')


def test_twiss_with_active_rf_about_the_6d_orbit_vs_madx(tmp_path, monkeypatch):
    """RF and crab cavities on and a kicker orbit: MAD-X's TWISS finds the closed orbit
    in 6-D (t0, pt0 != 0) and takes the optics about it; so does madcrab's
    (measured before: betx off by 4.0e-4, Q by 1.6e-5, x by 1.1e-4 m; now 1.1e-7,
    1.2e-8, 8e-9 m). The 4-D dispersion is compared loosely: with a crab cavity on it
    is not periodic (twiss warns), and differs by 3.1e-5 m. Chromaticity is not
    compared here (with a kicker orbit MAD-X's and madcrab's differ even without RF)."""
    text = _rf_ring_with_orbit(tmp_path)
    monkeypatch.chdir(tmp_path)
    mx = madx_twiss(text)
    assert mx is not None
    df, summ = mx
    t0, pt0 = float(df["t"].iloc[0]), float(df["pt"].iloc[0])
    assert abs(t0) > 1e-3 and abs(pt0) > 1e-6      # MAD-X's orbit is 6-D
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", madcrab.MadxWarning)
        warnings.simplefilter("ignore", madcrab.MadcrabWarning)
        lat = madcrab.loads(text)
        tw = madcrab.twiss(lat)
    from madcrab.optics.closed_orbit import closed_orbit_6d
    co = closed_orbit_6d(lat)
    assert abs(co.start[5] * lat.beam.beta - pt0) < 1e-9   # delta = pt / beta0
    assert abs(co.start[4] / lat.beam.beta - t0) < 1e-8    # z = beta0 t
    for c in ("betx", "bety"):
        assert np.max(np.abs(tw[c].to_numpy() / df[c].to_numpy() - 1)) < BETA_TOL, c
    for c in ("alfx", "alfy", "mux", "muy"):
        assert np.max(np.abs(tw[c].to_numpy() - df[c].to_numpy())) < ALFA_TOL, c
    for c in ("x", "px", "y", "py"):
        assert np.max(np.abs(tw[c].to_numpy() - df[c].to_numpy())) < 2e-8, c
    for c in ("dx", "dpx", "dy", "dpy"):
        assert np.max(np.abs(tw[c].to_numpy() - df[c].to_numpy())) < 1e-4, c
    # the 6-D orbit's t (3.2e-4 m of path length and RF slip along the ring) and pt
    # (changed by the cavities) along the ring: measured 2.6e-9 m and 1.7e-10
    assert np.ptp(df["t"].to_numpy()) > 1e-4 and np.ptp(df["pt"].to_numpy()) > 1e-7
    assert np.max(np.abs(tw["t"].to_numpy() - df["t"].to_numpy())) < 1e-8
    assert np.max(np.abs(tw["pt"].to_numpy() - df["pt"].to_numpy())) < 1e-9
    assert abs(tw.attrs["q1"] - summ["q1"]) < TUNE_TOL
    assert abs(tw.attrs["q2"] - summ["q2"]) < TUNE_TOL


SROT_RING = """qf: quadrupole, l=0.5, k1=0.2;
qd: quadrupole, l=0.5, k1=-0.23;
x: srotation, angle={angle};
k: kicker, hkick=2e-4, vkick=1e-4;
ring: sequence, l=40, refer=entry;
qf, at=0; qd, at=10; x, at=17; qf, at=20; k, at=25; qd, at=30;
endsequence;
beam, particle=proton, pc=10, bv={bv};
use, sequence=ring;
"""


@pytest.mark.parametrize("bv", [1, -1])
@pytest.mark.parametrize("angle", [0.02, 0.3])
def test_srotation_coupled_optics_vs_madx(angle, bv):
    """Coupled-ring TWISS through an SROTATION is MAD-X's (Edwards-Teng, twcpin and
    twcptk), with an orbit, at both BV signs. The 2.5e-3 in beta measured before on a
    ring with qf = -qd came from that ring's trA = trD: the sign of (trA - trD)/2 that
    picks the branch of twcpin's coupling matrix is then round-off in MAD-X as in
    madcrab (both branches are valid; the tunes come out exchanged). Measured here:
    betas 1e-13, tunes 1e-15."""
    dev = compare(SROT_RING.format(angle=angle, bv=bv))
    assert dev is not None and dev["orbit_size"] > 1e-4
    assert max(dev["betx"], dev["bety"], dev["alfx"], dev["alfy"]) < 1e-9
    assert max(dev["q1"], dev["q2"]) < 1e-10
    assert max(dev["x"], dev["y"]) < 1e-12


RFMULT_RING = """qf: quadrupole, l=0.5, k1=0.2;
qd: quadrupole, l=0.5, k1=-0.2;
b: sbend, l=2, angle=0.1;
x: rfmultipole, volt=1, freq=400, lag=0, knl={{0.0, 0.01, 0.5}}, ksl={{0.0, 0.005}},
   pnl={{0.0, 0.1}};
ring: sequence, l=40, refer=entry;
qf, at=0; b, at=3; x, at=6; qd, at=10; qf, at=20; b, at=25; qd, at=30;
endsequence;
beam, particle=proton, pc=10, bv={bv};
use, sequence=ring;
"""


@pytest.mark.parametrize("bv", [1, -1])
def test_rfmultipole_with_volt_vs_madx(bv):
    """An RFMULTIPOLE with VOLT (lag 0: no kick on the reference) in a ring: TWISS is
    MAD-X's at both BV signs (measured 2e-15 in beta). At BV = -1 MAD-X's tmrfmult
    conjugates the map of the reversed fields with P = diag(-1, 1, 1, -1, -1, 1): a
    normal quadrupole keeps its sign (flipped like a magnet's, beta was off by 2e-4,
    the 0.18 of an earlier ring), see RFMultipole._apply_bv. Not compared: with a lag
    that kicks the reference, or with a transverse orbit (its path length moves the
    phase), MAD-X 5.09's 4-D TWISS is no closed orbit (x from 0 to 4.9 mm over the
    turn, pt = 5.9e-5 after the element) or fails; nor the chromaticity: MAD-X's two
    give dq1 = 13.49 (``TWISS, CHROM``) and 0.888 (its chromatic functions) on this
    ring, madcrab 0.823 (with the quadrupole alone: -4.85, -0.3608 and -0.3607)."""
    text = RFMULT_RING.format(bv=bv)
    dev = compare(text)
    assert dev is not None
    assert max(dev["betx"], dev["bety"], dev["alfx"], dev["alfy"]) < 1e-12
    assert max(dev["q1"], dev["q2"]) < 1e-12


@pytest.mark.parametrize("knl0, angle, lrad, tilt", [
    (0.002, 0.003, 0.0, 0.0), (-0.001, 0.002, 0.5, 0.0),
    pytest.param(0.0, 0.003, 0.0, 0.0, marks=pytest.mark.slow),
    pytest.param(0.003, 0.0, 0.0, 0.0, marks=pytest.mark.slow),
    pytest.param(0.002, 0.002, 0.5, 0.0, marks=pytest.mark.slow),
    # tilted: a residual along knl[0]'s direction (MAD-X's TWISS keeps its magnitude only)
    (0.003, 0.001, 0.4, -0.3), pytest.param(0.003, 0.001, 0.0, 0.2, marks=pytest.mark.slow)])
def test_thin_multipole_angle_is_the_reference_bend_vs_madx(knl0, angle, lrad, tilt):
    """MULTIPOLE, ANGLE (MAD-X 5.09 tmmult): the reference bend; ``knl[0]`` the field, so
    a particle gets ``-(knl[0] - angle)``, the momentum and path terms follow ``knl[0]``,
    the weak focusing with LRAD is ``angle knl[0] / lrad``. Orbit, dispersion and the
    RMATRIX after it, against MAD-X's TWISS of a line."""
    text = (f"beam, particle=proton, energy=10;\nmp: multipole, knl={{{knl0}, 0.01}}, "
            f"angle={angle}, lrad={lrad}, tilt={tilt};\nlin: sequence, l=2; mp, at=1; "
            "endsequence;\nuse, sequence=lin;\n")
    init = dict(betx=10, bety=10, x=1e-3, dx=0.5)
    m = cpymad.Madx(stdout=False)
    try:
        m.input(text)
        w = m.twiss(rmatrix=True, **init)
        want = {c: float(w[c][-1]) for c in ("x", "px", "t", "dx", "dpx", "betx", "alfx",
                                             "re16", "re21", "re26", "re51")}
    finally:
        m.quit()
    g = madcrab.twiss(madcrab.loads(text), ring=False, chrom=False, rmatrix=True, **init)
    for c, v in want.items():
        assert float(g[c].iloc[-1]) == pytest.approx(v, rel=1e-9, abs=1e-15), c
