"""MAD-X's MATRIX element (``kick1..6``, ``rm11..rm66``, ``tm111..tm666``, ``l``) against
MAD-X 5.09's TWISS (cpymad) on hypothesis-generated lines and rings.

MAD-X's rules (twiss.f90: tmarb, tmtrak, tmsymp, twcptk; util.f90: m66sta), each
measured:

- the orbit leaves as ``EK + RM X + TM X X`` (``RM`` as given), in MAD-X's coordinates
  of the probe at ``deltap`` (``pt = 0`` for a ring's 4-D orbit: ``RM_i6`` do not move
  it, ``px`` per the probe's momentum);
- the map of the optics is ``RM + 2 TM . X`` made symplectic by tmsymp (option
  ``sympl``, on by default): a non-symplectic ``RM`` gets another dispersion (``RE16``
  from ``RM52``, ``RM61``: MAD-X 0.6029 where madcrab had ``RM16 = 1``);
- Edwards-Teng: an element whose transverse 4x4 block is not symplectic (a 6-D coupled
  MATRIX) is one step of twcptk (``bety`` 11.4142 after such a MATRIX and a drift,
  madcrab's closed form gave 11.4197);
- a ring whose MATRIX changes ``pt`` is closed in 6-D (m66sta), as with RF (``x`` 10 %
  off with kicks before);
- ``l`` advances ``s`` only: no path length, no bend in the survey.

Left out of the comparisons: ``TWISS, CHROM`` of rings whose MATRIX changes ``pt``
(MAD-X's 6-D orbit at ``deltap``, as with RF: see the README) and of lines whose MATRIX
has ``RM_i6`` (MAD-X's probe orbit at ``deltap + 1e-6`` does not see them; madcrab's
line orbit tracks ``delta`` as a coordinate).
"""

from __future__ import annotations

import re
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, assume, example, given, settings
from hypothesis import strategies as st

import madcrab
from madcrab.optics.survey import survey
from tests.helpers import random_symplectic

cpymad = pytest.importorskip("cpymad.madx")

#: no shrinking (a failing draw is printed as drawn)
QUICK = settings(max_examples=2, deadline=None, derandomize=True,
                 suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
                 phases=[Phase.explicit, Phase.reuse, Phase.generate])
MORE = settings(QUICK, max_examples=10)

#: the kinds of RM: symplectic transverse (x-y coupled), symplectic with dispersion
#: (pt kept: an arc), symplectic in 6-D (t, pt coupled both ways), not symplectic
KINDS = ("transverse", "arc", "6d", "not symplectic")
RE = tuple(f"re{i}{j}" for i in range(1, 7) for j in range(1, 7))
LINE_COLUMNS = ("betx", "bety", "alfx", "alfy", "mux", "muy", "dx", "dpx", "dy", "dpy",
                "x", "px", "y", "py", "t", "pt", "r11", "r12", "r21", "r22", *RE)
#: lines: the orbit [m, rad] (madcrab's MATRIX converts pt to first order: 1e-10 at pt =
#: 3e-5), the optics and RMATRIX (betas relative) ``LINE_TOL + PT_SCALE |pt| L`` (about
#: an orbit with ``pt != 0`` MAD-X's maps are in ``(t, pt)`` of that orbit, its drifts
#: second order in pt; madcrab converts its ``(z, delta)`` maps with the first-order
#: ``S``: up to 0.07 |pt| L measured on 100 drawn lines, in ``re56``)
LINE_ORBIT_TOL = 5e-10
LINE_TOL = 1e-8
PT_SCALE = 0.2
ORBIT = ("x", "px", "y", "py", "t", "pt")
RING_COLUMNS = ("betx", "bety", "alfx", "alfy", "dx", "dpx", "dy", "dpy", "x", "px", "y",
                "py", "r11", "r12", "r21", "r22")
#: rings (betas relative, the other optics to their largest value): about ten times the
#: largest deviations measured on 60 drawn rings (orbit 5e-13, optics 3e-11, tunes 2e-14,
#: chromaticity 2.5e-7)
RING_TOL = {"orbit": 5e-12, "optics": 3e-10, "q": 1e-12, "dq": 3e-6}
#: rings whose MATRIX changes pt, about their 6-D orbit: the orbit to ``1e-9 + 1e-3 max
#: |pt|``, the optics (betas relative, the others to their largest value) to ``1e-9 +
#: DYNAMIC_PER_PT max |pt|``: madcrab's other elements take the orbit's delta as their
#: probe's, MAD-X's bends their second-order map in pt (measured on 60 drawn rings: up to
#: 0.37 max |pt| in r12, 1.3e-4 max |pt| in x)
DYNAMIC_PER_PT = 2.0


def _num(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.floats(lo, hi, allow_nan=False).map(lambda v: float(f"{v:.6g}"))


def _signed(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.tuples(st.sampled_from((-1.0, 1.0)), _num(lo, hi)).map(lambda t: t[0] * t[1])


def random_rm(seed: int, kind: str, scale: float) -> np.ndarray:
    """A random ``RM`` of one of :data:`KINDS` (MAD-X's coordinates)."""
    rng = np.random.default_rng(seed)
    if kind == "not symplectic":
        return np.eye(6) + rng.normal(size=(6, 6)) * scale
    free = {"transverse": (4, 5), "arc": (4,), "6d": ()}[kind]
    return random_symplectic(rng, 6, scale, free=free)


@st.composite
def matrix(draw, name: str, kind: str | None = None, kicks: float = 1e-5,
           tm: bool = True, ring: bool = False) -> str:
    """A MATRIX: ``l``, ``RM`` of a drawn kind, kicks (or none), sparse ``TM`` terms (or
    none; neither symmetric nor small). ``ring``: no ``kick6``, no ``TM`` term in ``t``
    nor of the ``pt`` row (a ring's 4-D orbit: MAD-X does not close ``pt``; its ``t``
    collects the path length along the turn where madcrab's search keeps ``z`` at its
    start: 8e-11 m in ``x`` at a 0.65 mm orbit; ``TM6jk`` about an orbit make the ring
    a 6-D one, whose CHROM is not compared)."""
    kind = kind or draw(st.sampled_from(KINDS))
    seed = draw(st.integers(0, 2**31 - 1))
    rm = random_rm(seed, kind, draw(_num(0.01, 0.15)))
    attrs = [f"l={draw(st.sampled_from((0.0, 1.0))) * draw(_num(0.1, 2.0))!r}"]
    attrs += [f"rm{i + 1}{j + 1}={float(rm[i, j])!r}" for i in range(6) for j in range(6)]
    if draw(st.booleans()):
        attrs += [f"kick{i}={draw(_signed(0.0, kicks))!r}" for i in range(1, 6 if ring
                                                                         else 7)]
    if tm and draw(st.booleans()):
        rng = np.random.default_rng(seed + 1)
        where = np.argwhere(rng.random((6, 6, 6)) < 0.15) + 1
        attrs += [f"tm{i}{j}{k}={float(rng.normal()):.6g}" for i, j, k in where
                  if not (ring and (5 in (j, k) or i == 6))]
    return f"{name}: matrix, {', '.join(attrs)};"


@st.composite
def matrix_line(draw) -> str:
    """Two MATRIX elements with a quadrupole and a sextupole between them."""
    defs = [draw(matrix("mt1", kicks=2e-6)), draw(matrix("mt2", kicks=2e-6)),
            f"qq: quadrupole, l=0.5, k1={draw(_signed(0.0, 0.3))!r};",
            f"sx: sextupole, l=0.3, k2={draw(_signed(0.0, 3.0))!r};"]
    return ("beam, particle=proton, energy=2;\n" + "\n".join(defs)
            + "\nln: sequence, l=12, refer=entry;\nmt1, at=1; qq, at=4; sx, at=6; "
              "mt2, at=8;\nendsequence;\nuse, sequence=ln;\n")


def fodo_ring(mat: str, kick: bool = True) -> str:
    """A two-cell FODO ring with bends and sextupoles, a kicker, and MATRIX ``mt``."""
    kk = "kk: kicker, hkick=4e-5, vkick=-3e-5;\n" if kick else "kk: marker;\n"
    return ("beam, particle=proton, energy=2;\n"
            "qf: quadrupole, l=0.5, k1=0.25;\nqd: quadrupole, l=0.5, k1=-0.25;\n"
            "b: sbend, l=2, angle=0.1;\nsf: sextupole, l=0.2, k2=1.0;\n"
            f"sd: sextupole, l=0.2, k2=-1.5;\n{kk}{mat}\n"
            "ring: sequence, l=40;\nqf, at=1; b, at=4; sf, at=6; qd, at=11; b, at=14; "
            "sd, at=16; mt, at=18.5; qf, at=21; kk, at=22; b, at=24; qd, at=31; "
            "b, at=34;\nendsequence;\nuse, sequence=ring;\n")


@st.composite
def matrix_ring(draw, kinds=KINDS[:2], kicks: float = 2e-5) -> str:
    """:func:`fodo_ring` with a drawn MATRIX (kicks, ``TM``) near the identity."""
    return fodo_ring(draw(matrix("mt", kind=draw(st.sampled_from(kinds)), kicks=kicks,
                                 ring=True)), kick=draw(st.booleans()))


# ------------------------------------------------------------------ the two codes
def _madcrab(text: str):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", madcrab.MadxWarning)
        warnings.simplefilter("ignore", madcrab.MadcrabWarning)
        return madcrab.loads(text)


@pytest.fixture(scope="module")
def session():
    """One MAD-X for the lines of this module (each line its own sequence and beam)."""
    m = cpymad.Madx(stdout=False)
    yield m, [0]
    m.quit()


def in_session(session, text: str):
    """Run program ``text`` (one sequence, its BEAM first, USE last) in the shared MAD-X
    with its elements and sequence renamed apart from the other examples'."""
    m, count = session
    count[0] += 1
    n = count[0]
    for name in re.findall(r"^(\w+):", text, flags=re.M):
        text = re.sub(rf"\b{name}\b", f"{name}_{n}", text)
    seq = re.search(r"use, sequence=(\w+);", text).group(1)
    m.input(text.replace("beam, ", f"beam, sequence={seq}, ", 1))
    return m


#: a line's initial conditions: an orbit through every element
LINE_INIT = dict(betx=10.0, bety=12.0, alfx=0.5, alfy=-0.3, dx=0.3, dpx=0.01, dy=0.02,
                 dpy=0.001, x=2e-5, px=-4e-6, y=-3e-5, py=6e-6, t=2e-5)


def line_deviations(session, text: str) -> dict[str, float]:
    """Largest deviation of each column of :data:`LINE_COLUMNS` (betas relative), and
    ``pt_length``: the largest ``|pt|`` of MAD-X's orbit times the line's length."""
    m = in_session(session, text)
    tw = m.twiss(rmatrix=True, **LINE_INIT)
    # MAD-X's mode flips (twcptk, a strongly coupled non-symplectic RM: bety 47 against
    # 1475 without the flip) are not modelled by madcrab
    assume(float(m.table.summ["nflips"][0]) == 0.0)
    got = madcrab.twiss(_madcrab(text), ring=False, chrom=False, rmatrix=True,
                        **LINE_INIT)
    dev = {}
    for c in LINE_COLUMNS:
        want, g = np.asarray(tw[c]), got[c].to_numpy()
        dev[c] = float(np.max(np.abs(g / want - 1) if c.startswith("bet")
                              else np.abs(g - want)))
    dev["pt_length"] = float(np.max(np.abs(tw["pt"])) * tw["s"][-1])
    return dev


def assert_line_agrees(session, text: str) -> None:
    """The orbit within :data:`LINE_ORBIT_TOL`, the other columns within ``LINE_TOL +
    PT_SCALE |pt| L``."""
    dev = line_deviations(session, text)
    tol = LINE_TOL + PT_SCALE * dev.pop("pt_length")
    bad = {c: v for c, v in dev.items() if not v < (LINE_ORBIT_TOL if c in ORBIT else tol)}
    assert not bad, f"madcrab vs MAD-X: {bad} (tolerance {tol:.3g})\n{text}"


def ring_deviations(session, text: str, chrom: bool = True) -> dict[str, float] | None:
    """Largest deviations of madcrab's TWISS from MAD-X's on ring ``text`` (with CHROM:
    ``dq1 dq2`` too), and ``pt_max`` (MAD-X's largest ``|pt|`` of the orbit); None when
    MAD-X finds no optics."""
    m = in_session(session, text)
    try:
        tw = m.twiss(chrom=chrom, tolerance=1e-15)
    except cpymad.TwissFailed:
        return None
    want = {c: np.asarray(tw[c]) for c in RING_COLUMNS}
    pt_max = float(np.max(np.abs(tw["pt"])))
    keys = ("q1", "q2", "dq1", "dq2") if chrom else ("q1", "q2")
    summ = {k: float(m.table.summ[k][0]) for k in keys}
    try:
        got = madcrab.twiss(_madcrab(text), chrom=chrom)
    except madcrab.UnstableLatticeError:
        return {"unstable": 1.0}
    dev = {}
    for c in RING_COLUMNS:   # betas relative, the other optics to their largest value
        g = got[c].to_numpy()
        dev[c] = float(np.max(np.abs(g / want[c] - 1) if c.startswith("bet")
                              else np.abs(g - want[c])))
        if c not in ORBIT and not c.startswith("bet"):
            dev[c] /= max(1.0, float(np.max(np.abs(want[c]))))
    for k in summ:
        dev[k] = abs(got.attrs[k] - summ[k])
    dev["pt_max"] = pt_max
    return dev


def assert_ring_agrees(session, text: str, chrom: bool = True,
                       tol: float | None = None) -> None:
    dev = ring_deviations(session, text, chrom)
    assume(dev is not None)
    limit = {c: RING_TOL["orbit"] if c in ("x", "px", "y", "py") else RING_TOL["optics"]
             for c in RING_COLUMNS}
    limit |= {"q1": RING_TOL["q"], "q2": RING_TOL["q"], "dq1": RING_TOL["dq"],
              "dq2": RING_TOL["dq"]}
    if tol is not None:
        limit = dict.fromkeys(limit, tol)
    dev.pop("pt_max")
    bad = {k: v for k, v in dev.items() if not v <= limit.get(k, 0.0)}
    assert not bad, f"madcrab vs MAD-X: {bad}\n{text}"


# ------------------------------------------------------------------ explicit cases
def _explicit(rm: dict[str, float], extra: str = "") -> str:
    attrs = ", ".join(f"{k}={v!r}" for k, v in {"rm11": 1.0, "rm22": 1.0, "rm33": 1.0,
                                                "rm44": 1.0, "rm55": 1.0, "rm66": 1.0,
                                                **rm}.items())
    return ("beam, particle=proton, energy=2;\n"
            f"mt1: matrix, l=1.5, {attrs}{extra};\n"
            "mt2: matrix, l=0.0;\nqq: quadrupole, l=0.5, k1=0.1;\n"
            "sx: sextupole, l=0.3, k2=1.0;\n"
            "ln: sequence, l=12, refer=entry;\nmt1, at=1; qq, at=4; sx, at=6; mt2, at=8;"
            "\nendsequence;\nuse, sequence=ln;\n")


#: not symplectic, RM16 = 1: MAD-X's RE16 0.6029 (tmsymp)
_DISPERSIVE = _explicit({"rm16": 1.0, "rm26": 0.1, "rm65": 0.2, "rm15": 0.5})
#: RE16 made from RM52 and RM61 alone (RM16 = 0: MAD-X's RE16 is not)
_NO_RM16 = _explicit({"rm52": 0.4, "rm61": -0.05, "rm51": 0.02})
#: second-order terms about the orbit (asymmetric), and a kick in pt
_SECOND_ORDER = _explicit({"rm12": 1.2, "rm34": 0.8, "rm56": 0.3},
                          ", kick2=1e-5, kick6=2e-6, tm111=3.0, tm123=-2.0, tm132=0.5, "
                          "tm216=4.0, tm261=-1.0, tm355=2.0, tm512=1.5, tm611=-0.7")


@QUICK
@given(matrix_line())
@example(_DISPERSIVE)
@example(_NO_RM16)
@example(_SECOND_ORDER)
def test_matrix_line_vs_madx(session, text):
    """Orbit (``t``, ``pt`` included), Edwards-Teng functions, dispersion and RMATRIX
    after MATRIX elements of every kind (symplectic or not, with kicks and ``TM``), a
    quadrupole and a sextupole about the orbit."""
    assert_line_agrees(session, text)


@pytest.mark.slow
@MORE
@given(matrix_line())
def test_matrix_line_vs_madx_more(session, text):
    assert_line_agrees(session, text)


def test_option_sympl_false_keeps_rm(session):
    """``option, sympl=false`` (read when the lattice is built): MAD-X's TWISS map is
    RM as given (``RE16`` after the drift before it: ``RM16 + RM15 re56``), madcrab's
    too; by default both are its tmsymp."""
    text = "option, sympl=false;\n" + _DISPERSIVE
    try:
        assert_line_agrees(session, text)
        tw = in_session(session, text).twiss(rmatrix=True, betx=1, bety=1)
        given_ = float(tw["re16"][2])
        assert given_ == pytest.approx(1.0 + 0.5 * float(tw["re56"][1]), rel=1e-12)
    finally:
        session[0].input("option, sympl=true;")
    tw = in_session(session, _DISPERSIVE).twiss(rmatrix=True, betx=1, bety=1)
    assert abs(float(tw["re16"][2]) - given_) > 0.1


_ARC = fodo_ring("mt: matrix, l=1.5, rm11=1, rm12=1.5, rm22=1, rm33=1, rm34=1.5, rm44=1, "
                 "rm55=1, rm66=1, rm16=0.3, rm26=0.02, rm51=-0.02, rm52=0.3, rm56=0.1, "
                 "kick1=1e-5, kick4=-2e-5, tm116=5.0, tm211=-3.0;")


@settings(QUICK, phases=[Phase.explicit])
@given(matrix_ring())
@example(_ARC)
def test_matrix_ring_vs_madx(session, text):
    """Rings with a MATRIX that keeps ``pt`` (transverse, or with dispersion terms; kicks
    and ``TM``): closed orbit, optics, dispersion, tunes and ``dq1 dq2`` (MAD-X's CHROM:
    the orbit at ``deltap + 1e-6`` does not see ``RM_i6``, ``px`` per the probe's
    momentum) are MAD-X's."""
    assert_ring_agrees(session, text)


@pytest.mark.slow
@settings(MORE, max_examples=4)
@given(matrix_ring())
def test_matrix_ring_vs_madx_more(session, text):
    assert_ring_agrees(session, text)


_DYNAMIC = fodo_ring("mt: matrix, l=1.5, rm11=1, rm22=1, rm33=1, rm44=1, rm55=1, rm66=1, "
                     "rm15=0.01, rm61=-0.01, rm65=-0.002, rm56=0.5, "
                     "kick1=2e-5, kick2=-1e-5, kick3=1e-5;")


@pytest.mark.slow
@settings(QUICK, max_examples=3)
@given(matrix_ring(kinds=("6d",), kicks=2e-6))
@example(_DYNAMIC)
def test_ring_whose_matrix_changes_pt_vs_madx(session, text):
    """A MATRIX that changes ``pt`` makes MAD-X close the orbit in 6-D (the one-turn map
    is not static): with kicks the orbit and the optics about it are MAD-X's (before,
    madcrab's 4-D orbit was 10 % off)."""
    dev = ring_deviations(session, text, chrom=False)
    assume(dev is not None and "unstable" not in dev)
    pt = dev.pop("pt_max")
    tol = {k: 1e-9 + (1e-3 if k in ORBIT else DYNAMIC_PER_PT) * pt for k in dev}
    bad = {k: v for k, v in dev.items() if not v <= tol[k]}
    assert not bad, f"madcrab vs MAD-X (pt {pt:.2g}): {bad}\n{text}"


def test_matrix_length_is_straight_in_the_survey(session):
    """A MATRIX with ``l`` advances ``s`` and the survey along a straight line between
    two bends (MAD-X's SURVEY)."""
    text = ("beam, particle=proton, energy=2;\nb: sbend, l=1, angle=0.3;\n"
            "mt: matrix, l=1.5, rm11=1.1, rm12=2.0, rm21=0.05, rm22=1.0, rm16=0.5, "
            "kick2=1e-3;\nseq: sequence, l=6; b, at=1; mt, at=3; b, at=5; endsequence;\n"
            "use, sequence=seq;\n")
    m = in_session(session, text)
    m.input("survey;")
    want = {c: np.asarray(m.table.survey[c]) for c in ("s", "x", "z", "theta")}
    got = survey(_madcrab(text))
    for c, w in want.items():
        np.testing.assert_allclose(got[c].to_numpy(), w, atol=1e-12, err_msg=c)
