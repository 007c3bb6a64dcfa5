"""Element rules of MAD-X 5.09's TWISS that madcrab follows, against live MAD-X (cpymad)
on hypothesis-generated lines and rings.

- Thin MULTIPOLE (tmmult, twiss.f90): TWISS moves its orbit otherwise than TRACK. A
  tilted multipole's dipole kick (``knl[0] - angle`` with ``ANGLE``, EFCOMP's ``DKN(0)``,
  ``DKS(0)``) keeps its magnitude along ``knl[0] + i ksl[0]`` turned by the tilt (of
  ``-tilt`` without them), and the orbit's path length is ``-knl[0] x - ksl[0] y``.
  Before madcrab followed TRACK there: a ring with one tilted multipole whose ``knl[0]``
  and ``angle`` differ had ``betx`` 7e-3 and ``dq1`` 1e-2 off MAD-X's. Left out of the
  draws: an untilted ``ANGLE`` with ``LRAD`` and ``ksl[0]``, where tmmult reads a
  variable it never set (``ani``: 5e-312 in a line of its own, ``bety`` 2e-3 off in a
  ring).
- Thick SBEND whose ``K0 L`` is not its ``ANGLE`` (with ``k1``, edges, fringe fields,
  tilt) in the same rings: its orbit is MAD-X's (measured 1e-12 m at mm orbits; no
  1e-5 relative difference).
- ELSEPARATOR about an orbit (tmsep, spbody, tmtrak): the map ``RE + 2 TE X`` and the
  orbit with ``T X X``; before, the transverse map about a 1 mm orbit was up to 9e-5
  off MAD-X's (30 MV/m) and separator rings' betas 5e-8.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, assume, example, given, settings
from hypothesis import strategies as st

import madcrab
from madcrab.elements._core import from_madx_map
from madcrab.symplectic import symplectic_form

cpymad = pytest.importorskip("cpymad.madx")
from corpus import madx_twiss_of  # noqa: E402

#: the columns compared along a line (absolute; betas relative)
LINE_COLUMNS = ("x", "px", "y", "py", "t", "betx", "bety", "alfx", "alfy", "dx", "dpx",
                "dy", "dpy")
#: ring tolerances (betas relative, orbit [m, rad], dispersion [m], tunes, chromaticity),
#: about ten times the largest deviations measured on 46 multipole and 25 separator
#: rings drawn at random (orbits to 14 cm): 1.2e-9 in beta, 4e-12 m, 5e-9 m in ``dy``,
#: 6e-11 in the tunes, 7e-7 in ``dq1``
#: (betas and dq: a separator ring with sextupoles drew bety 1.5e-8 and dq2 3.5e-6 off
#: MAD-X, the separators' second-order terms of the path length not being modelled)
RING_TOL = {"betx": 3e-8, "bety": 3e-8, "x": 1e-10, "px": 1e-10, "y": 1e-10, "py": 1e-10,
            "dx": 1e-7, "dy": 1e-7, "q1": 1e-9, "q2": 1e-9, "dq1": 6e-6, "dq2": 6e-6}

#: no shrinking (a failing draw is printed as drawn; shrinking runs MAD-X for minutes)
QUICK = settings(max_examples=2, deadline=None, derandomize=True,
                 suppress_health_check=[HealthCheck.too_slow],
                 phases=[Phase.explicit, Phase.reuse, Phase.generate])
MORE = settings(QUICK, max_examples=12)


def _num(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.floats(lo, hi, allow_nan=False).map(lambda v: float(f"{v:.6g}"))


def _signed(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.tuples(st.sampled_from((-1.0, 1.0)), _num(lo, hi)).map(lambda t: t[0] * t[1])


def _list(values) -> str:
    return "{" + ", ".join(repr(float(v)) for v in values) + "}"


@st.composite
def multipole(draw, name: str, residual: float = 2e-4) -> str:
    """A thin MULTIPOLE: ``ANGLE`` or not; with it ``knl[0]`` the angle plus a residual
    of either sign (so that ``knl[0]`` and ``knl[0] - angle`` differ in sign half the
    time), or 0 with a small angle; ``ksl[0]``, gradients, ``LRAD``, ``TILT``."""
    angle = draw(st.sampled_from((0.0, 1.0))) * draw(_signed(0.005, 0.03))
    r = draw(_signed(1e-5, residual))
    if angle and draw(st.booleans()):
        knl0 = angle + r
    elif angle:
        angle, knl0 = r, 0.0
    else:
        knl0 = draw(_signed(0.0, 0.03))
    tilt = draw(st.sampled_from((0.0, 1.0))) * draw(_signed(0.05, 0.4))
    lrad = draw(st.sampled_from((0.0, 1.0))) * draw(_num(0.2, 1.5))
    ksl0 = draw(st.sampled_from((0.0, 1.0))) * draw(_signed(0.0, 0.005))
    if angle and lrad and not tilt:
        ksl0 = 0.0    # tmmult's undefined ani (see the module docstring)
    knl = [knl0, draw(_signed(0.0, 0.01)), draw(_signed(0.0, 0.5))]
    ksl = [ksl0, draw(_signed(0.0, 0.005)), 0.0]
    attrs = [f"knl={_list(knl)}", f"ksl={_list(ksl)}", f"lrad={lrad!r}", f"tilt={tilt!r}"]
    if angle:
        attrs.append(f"angle={angle!r}")
    return f"{name}: multipole, {', '.join(attrs)};"


@st.composite
def bend(draw, name: str) -> str:
    """A thick SBEND, some with ``K0`` off ``ANGLE / L`` (up to 1e-3 relative), ``k1``,
    edges, fringe fields and tilt."""
    length = draw(_num(0.8, 2.0))
    angle = draw(_signed(0.01, 0.06))
    attrs = [f"l={length!r}", f"angle={angle!r}"]
    if draw(st.booleans()):
        attrs.append(f"k0={angle / length * (1 + draw(_signed(1e-5, 1e-3)))!r}")
    if draw(st.booleans()):
        attrs += [f"e1={draw(_signed(0.0, 0.05))!r}", f"e2={draw(_signed(0.0, 0.05))!r}"]
    if draw(st.booleans()):
        attrs.append(f"k1={draw(_signed(0.0, 0.03))!r}")
    if draw(st.booleans()):
        attrs += [f"hgap={draw(_num(0.0, 0.04))!r}", f"fint={draw(_num(0.0, 0.6))!r}"]
    if draw(st.booleans()):
        attrs.append(f"tilt={draw(_signed(0.0, 0.3))!r}")
    return f"{name}: sbend, {', '.join(attrs)};"


@st.composite
def separator(draw, name: str, field: float = 3.0) -> str:
    """A thick ELSEPARATOR: ``ex``, ``ey`` [MV/m] and ``tilt``."""
    return (f"{name}: elseparator, l={draw(_num(0.5, 2.0))!r}, "
            f"ex={draw(_signed(0.0, field))!r}, ey={draw(_signed(0.0, field))!r}, "
            f"tilt={draw(st.sampled_from((0.0, 1.0))) * draw(_signed(0.0, 0.4))!r};")


def _kicker(draw) -> str:
    return (f"kk: kicker, hkick={draw(_signed(2e-5, 1e-4))!r}, "
            f"vkick={draw(_signed(2e-5, 1e-4))!r};")


@st.composite
def multipole_ring(draw) -> str:
    """A two-cell FODO ring with bends, thin multipoles, sextupoles and a kicker (an
    orbit through every element), ``BV`` +1 or -1."""
    defs = [f"qf: quadrupole, l=0.5, k1={draw(_num(0.15, 0.3))!r};",
            f"qd: quadrupole, l=0.5, k1={-draw(_num(0.15, 0.3))!r};",
            draw(bend("b1")), draw(bend("b2")), draw(multipole("m1")),
            draw(multipole("m2")), draw(multipole("m3")),
            f"sx: sextupole, l=0.3, k2={draw(_signed(0.0, 2.0))!r};", _kicker(draw)]
    places = ("qf, at=0; b1, at=2; m1, at=5; sx, at=6; qd, at=10; b2, at=13; m2, at=17; "
              "qf, at=20; kk, at=23; b1, at=25; m3, at=28; qd, at=30; sx, at=33; "
              "b2, at=35;")
    bv = draw(st.sampled_from((1, -1)))
    return ("\n".join(defs) + f"\nring: sequence, l=40, refer=entry;\n{places}\n"
            f"endsequence;\nbeam, particle=proton, pc=10, bv={bv};\nuse, sequence=ring;\n")


@st.composite
def separator_ring(draw) -> str:
    """A two-cell FODO ring with tilted separators, sextupoles and a kicker."""
    defs = [f"qf: quadrupole, l=0.5, k1={draw(_num(0.15, 0.3))!r};",
            f"qd: quadrupole, l=0.5, k1={-draw(_num(0.15, 0.3))!r};",
            draw(separator("s1")), draw(separator("s2")), draw(separator("s3")),
            f"sx: sextupole, l=0.3, k2={draw(_signed(0.0, 2.0))!r};", _kicker(draw)]
    places = ("qf, at=0; s1, at=2; sx, at=6; qd, at=10; s2, at=13; qf, at=20; kk, at=23; "
              "s3, at=26; qd, at=30; sx, at=33; s1, at=35;")
    particle = draw(st.sampled_from(("proton, pc=10", "electron, pc=2")))
    return ("\n".join(defs) + f"\nring: sequence, l=40, refer=entry;\n{places}\n"
            f"endsequence;\nbeam, particle={particle};\nuse, sequence=ring;\n")


@st.composite
def multipole_line(draw) -> str:
    """Thin multipoles in a line (larger residual kicks than in a ring), some with
    EFCOMP's dipole errors ``DKN(0)``, ``DKS(0)``."""
    defs = [draw(multipole(f"m{i}", residual=3e-3)) for i in range(4)]
    places = "; ".join(f"m{i}, at={1.0 + 2.0 * i}" for i in range(4))
    errors = ""
    if draw(st.booleans()):
        errors = (f'select, flag=error, pattern="^m[{draw(st.sampled_from(("02", "13")))}]";\n'
                  f"efcomp, dkn={{{draw(_signed(0.0, 2e-3))!r}}}, "
                  f"dks={{{draw(_signed(0.0, 2e-3))!r}}};\n")
    bv = draw(st.sampled_from((1, -1)))
    return (f"beam, particle=proton, pc=10, bv={bv};\n" + "\n".join(defs)
            + f"\nln: sequence, l=9, refer=entry;\n{places};\nendsequence;\n"
            f"use, sequence=ln;\n{errors}")


# ------------------------------------------------------------------ the two codes
def _madcrab(text: str):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", madcrab.MadxWarning)
        warnings.simplefilter("ignore", madcrab.MadcrabWarning)
        return madcrab.loads(text)


def ring_deviations(text: str) -> dict[str, float] | None:
    """Largest deviations of madcrab's TWISS (CHROM) from MAD-X's on ring ``text``;
    None when MAD-X finds no optics."""
    mx = madx_twiss_of(text, ("betx", "bety", "x", "px", "y", "py", "dx", "dy"),
                       chrom=True, tolerance=1e-15)
    if mx is None:
        return None
    want, summ = mx
    got = madcrab.twiss(_madcrab(text))
    dev = {c: float(np.max(np.abs(got[c].to_numpy() / want[c] - 1))) for c in ("betx",
                                                                               "bety")}
    for c in ("x", "px", "y", "py", "dx", "dy"):
        dev[c] = float(np.max(np.abs(got[c].to_numpy() - want[c])))
    for k in summ:
        dev[k] = abs(got.attrs[k] - summ[k])
    dev["orbit"] = float(np.max(np.abs(want["x"])) + np.max(np.abs(want["y"])))
    return dev


def assert_ring_agrees(text: str) -> None:
    dev = ring_deviations(text)
    assume(dev is not None)
    assert dev["orbit"] > 1e-5   # the orbit is real
    bad = {k: v for k, v in dev.items() if k in RING_TOL and not v <= RING_TOL[k]}
    assert not bad, f"madcrab vs MAD-X: {bad}\n{text}"


#: a line's initial conditions: an orbit through every element
LINE_INIT = dict(betx=10.0, bety=12.0, alfx=0.5, alfy=-0.3, dx=0.3, dpx=0.01, dy=0.02,
                 dpy=0.001, x=1e-3, px=-2e-4, y=-1.5e-3, py=3e-4)


@pytest.fixture(scope="module")
def session():
    """One MAD-X for the lines of this module (each example its own sequence and beam:
    :func:`in_session`); a MAD-X start costs 0.7 s, a line's TWISS 5 ms."""
    m = cpymad.Madx(stdout=False)
    yield m, [0]
    m.quit()


def in_session(session, text: str):
    """Run line program ``text`` (sequence ``ln``, its BEAM first) in the shared MAD-X
    as a sequence of its own with its own BEAM; returns ``(madx, sequence name)``."""
    m, count = session
    count[0] += 1
    name = f"ln{count[0]}"
    text = (text.replace("ln: sequence", f"{name}: sequence")
            .replace("use, sequence=ln;", f"use, sequence={name};")
            .replace("beam, ", f"beam, sequence={name}, ", 1))
    m.input("select, flag=error, clear;\n" + text)
    return m, name


def assert_line_agrees(session, text: str) -> None:
    """Every column of :data:`LINE_COLUMNS` at every row within 1e-12 (betas relative,
    the others absolute)."""
    m, _ = in_session(session, text)
    tw = m.twiss(**LINE_INIT)
    want = {c: np.asarray(tw[c]) for c in LINE_COLUMNS}
    got = madcrab.twiss(_madcrab(text), ring=False, chrom=False, **LINE_INIT)
    for c in LINE_COLUMNS:
        g = got[c].to_numpy()
        d = np.abs(g / want[c] - 1) if c.startswith("bet") else np.abs(g - want[c])
        assert d.max() < 1e-12, (c, float(d.max()), text)


# ------------------------------------------------------------------ multipoles
#: a tilted multipole whose angle's residual kick has the other sign than knl[0] (TWISS
#: flips it), one of ANGLE alone (TWISS: |angle| turned by the tilt) and EFCOMP's dipole
#: errors on tilted ones
_TILTED_RULES = """beam, particle=proton, pc=10, bv=1;
m0: multipole, knl={0.002, 0.01}, ksl={0.001}, angle=0.0025, tilt=0.3;
m1: multipole, knl={0.0}, angle=0.002, tilt=-0.2, lrad=0.5;
m2: multipole, knl={0.0, 0.0, 0.3}, ksl={0.002}, tilt=0.25;
m3: multipole, knl={0.003}, ksl={-0.001}, tilt=0.1;
ln: sequence, l=9, refer=entry;
m0, at=1.0; m1, at=3.0; m2, at=5.0; m3, at=7.0;
endsequence;
use, sequence=ln;
select, flag=error, pattern="^m[23]";
efcomp, dkn={-0.0015}, dks={0.001};
"""


@QUICK
@given(multipole_line())
@example(_TILTED_RULES)
def test_thin_multipoles_in_a_line_vs_madx(session, text):
    """Orbit (``t`` included), optics and dispersion after tilted, skew and ``ANGLE``
    multipoles, some with EFCOMP's dipole errors, at ``BV`` +1 and -1."""
    assert_line_agrees(session, text)


@pytest.mark.slow
@MORE
@given(multipole_line())
def test_thin_multipoles_in_a_line_vs_madx_more(session, text):
    assert_line_agrees(session, text)


@settings(QUICK, max_examples=1)
@given(multipole_ring())
def test_multipole_and_bend_rings_vs_madx(text):
    """Rings with thin multipoles (``ANGLE`` unlike ``knl[0]``, ``ksl[0]``, tilt,
    ``LRAD``) and thick bends whose ``K0 L`` is not their ``ANGLE``: orbit, betas,
    dispersion, tunes and ``dq1 dq2`` (MAD-X's CHROM) are MAD-X's."""
    assert_ring_agrees(text)


@pytest.mark.slow
@settings(MORE, max_examples=7)
@given(multipole_ring())
def test_multipole_and_bend_rings_vs_madx_more(text):
    assert_ring_agrees(text)


# ------------------------------------------------------------------ separators
@pytest.mark.slow
@settings(MORE, max_examples=6)
@given(separator_ring())
def test_separator_rings_vs_madx(text):
    """Rings with tilted ELSEPARATORs and an orbit through them (proton and electron
    beams): MAD-X's TWISS."""
    assert_ring_agrees(text)


@settings(QUICK, max_examples=3)
@given(separator("sp", field=30.0), st.tuples(*[_signed(0.0, 1e-3)] * 4))
def test_separator_map_and_exit_orbit_about_an_orbit_vs_madx(session, definition,
                                                             orbit):
    """One strong ELSEPARATOR (to 30 MV/m) entered on a 1 mm, 1 mrad orbit: its map is
    MAD-X's RE (``RMATRIX``) and its exit orbit MAD-X's, to 1e-12; the map is
    symplectic."""
    text = (f"beam, particle=proton, pc=2;\n{definition}\n"
            "ln: sequence, l=3, refer=entry; sp, at=0; endsequence;\nuse, sequence=ln;\n")
    init = dict(zip(("x", "px", "y", "py"), orbit, strict=True))
    m, name = in_session(session, text)
    tw = m.twiss(betx=1, bety=1, rmatrix=True, **init)
    row = [n.split(":")[0] for n in tw.name].index("sp")
    re = np.array([[tw[f"re{i}{j}"][row] for j in range(1, 7)] for i in range(1, 7)])
    exit_orbit = np.array([tw[c][row] for c in ("x", "px", "y", "py")])
    beta0 = float(m.sequence[name].beam.beta)
    lat = _madcrab(text)
    el = lat["sp"]
    x0 = np.array([*orbit, 0.0, 0.0])
    got = el.linear_map(lat.beam, orbit=x0)
    assert np.abs(got - from_madx_map(re, beta0)).max() < 1e-12
    j = symplectic_form(6)
    assert np.abs(got.T @ j @ got - j).max() < 1e-12
    c = x0[:, None].copy()
    el.orbit_step(c, lat.beam)
    assert np.abs(c[:4, 0] - exit_orbit).max() < 1e-12


SEPARATOR_LINE = """beam, particle=proton, pc=2;
qf: quadrupole, l=0.5, k1=0.2;
qd: quadrupole, l=0.5, k1=-0.2;
s1: elseparator, l=1.5, ex=10, ey=-20, tilt=0.2;
s2: elseparator, l=1.0, ey=25;
ln: sequence, l=12, refer=entry;
qf, at=0; s1, at=1; qd, at=4; s2, at=6; qf, at=9; s1, at=10;
endsequence;
use, sequence=ln;
"""


@pytest.mark.parametrize("fixed", [True, False])
def test_compiled_orbit_through_separators_is_orbit_step(fixed):
    """The compiled orbit engine (its operations, second-order terms on momentum and
    :meth:`~madcrab.elements.ElSeparator._orbit_affine` at fixed momentum off it) moves
    orbits through separators as their :meth:`orbit_step` (NumPy), to 1e-15 (oracle:
    the NumPy engine, checked against MAD-X above)."""
    from madcrab.tracking.orbit import track_orbit
    lat = _madcrab(SEPARATOR_LINE)
    start = np.array([[1e-3, -1e-3, 5e-4], [2e-4, 1e-4, -3e-4], [-1e-3, 8e-4, 2e-4],
                      [3e-4, -2e-4, 1e-4], [0.0, 0.0, 0.0], [0.0, 1e-3, -2e-3]])
    a = track_orbit(lat, start, fixed_momentum=fixed, engine="numba")
    b = track_orbit(lat, start, fixed_momentum=fixed, engine="numpy")
    assert np.abs(a - b)[:, :4].max() < 1e-15
