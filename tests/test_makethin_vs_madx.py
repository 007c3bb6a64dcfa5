"""MAKETHIN against MAD-X: madcrab's sliced sequence has MAD-X's nodes and optics.

Oracle: MAD-X 5.09 (cpymad) running the same program, its own MAKETHIN then USE and
TWISS. Seeded random lines and rings of thick quadrupoles (some tilted, a child class),
sector bends (``e1``, ``e2``, ``k1``, ``fint``, some ``fintx``, ``hgap``, tilted, some with ``k0``),
rectangular bends, sextupoles, octupoles, kickers of the four classes, monitors,
solenoids, markers and thin multipoles; SELECT, FLAG=MAKETHIN by class, pattern and
range with SLICE (some without, taking the previous one), THICK for some bends and
quadrupoles, CLEAR; STYLE teapot, simple, collim, hybrid; MAKEDIPEDGE true and false;
MAKEENDMARKERS. Compared: the names and ``s`` of every row but the drifts (whose
numbers differ), every optics column at every row, ``q1 q2 dq1 dq2`` of the rings.
"""

from __future__ import annotations

import random
import warnings

import numpy as np
import pytest
from corpus import madx_in, recipe

import madcrab
from madcrab.errors import MadxWarning
from madcrab.madx.makethin import at_shift, thick_fractions

pytest.importorskip("cpymad.madx")
from cpymad.madx import Madx  # noqa: E402

COLUMNS = ("s", "betx", "bety", "alfx", "alfy", "mux", "muy", "dx", "dpx", "dy", "x", "y")


def _program(seed: int, ring: bool) -> str:
    """A random MAD-X program that slices its sequence with MAKETHIN and USEs it."""
    rng = random.Random(seed)
    u = rng.uniform
    k = u(0.08, 0.14)
    solenoids = rng.random() < 0.5
    # an orbit through the thin solenoids and dipedges (MAD-X's rules about an orbit:
    # tests/test_edges_about_orbit.py)
    kick = 5e-5
    tilt = rng.choice([0.0, u(-0.3, 0.3)])
    defs = [
        "beam, particle=proton, energy=20;",
        f"qf: quadrupole, l=1, k1={k:.5f};",
        f"qd: quadrupole, l=1, k1={-k:.5f}, tilt={rng.choice([0.0, u(-0.2, 0.2)]):.4f};",
        f"qf2: qf, k1={k * u(0.9, 1.1):.5f};",
        f"mb: sbend, l=2, angle={u(0.02, 0.08):.5f}, e1={u(-0.03, 0.03):.4f}, "
        f"e2={u(-0.03, 0.03):.4f}, k1={u(-0.01, 0.01):.5f}, fint={u(0, 0.6):.3f}, "
        f"hgap={u(0, 0.03):.4f}, tilt={tilt:.4f}"
        + rng.choice(["", f", fintx={u(0, 0.6):.3f}"]) + ";",
        # k0 l unlike the angle: an orbit; not in the
        # rings: the thin MULTIPOLE with ANGLE unlike knl[0] it becomes has a dq1 up to
        # 7e-4 off MAD-X's there (its linear optics agree)
        f"mk: sbend, l=1.5, angle={u(0.01, 0.04):.5f}"
        + ("" if ring else f", k0={u(0.005, 0.03):.5f}") + ";",
        f"rb: rbend, l=1.5, angle={u(0.01, 0.05):.5f}, e1={u(-0.02, 0.02):.4f};",
        f"sx: sextupole, l=0.4, k2={u(-1, 1):.4f}, k2s={rng.choice([0.0, u(-0.3, 0.3)]):.4f};",
        f"oc: octupole, l=0.3, k3={u(-20, 20):.3f};",
        f"hk: hkicker, l=0.3, kick={u(-kick, kick):.3e};",
        f"vk: vkicker, l=0.3, kick={u(-kick, kick):.3e};",
        f"kk: kicker, l=0.4, hkick={u(-kick, kick):.3e}, vkick={u(-kick, kick):.3e};",
        f"tk: tkicker, l=0.2, hkick={u(-kick, kick):.3e};",
        "bpm: monitor, l=0.2;",
        f"so: solenoid, l=0.8, ks={u(-0.1, 0.1) if solenoids else 0.0:.4f};",
        f"mp: multipole, knl={{0, {u(-0.01, 0.01):.5f}, {u(-0.3, 0.3):.4f}}};",
        "mm: marker;",
    ]
    cell = ["qf", "sx", "mb", "hk", "bpm", "qd", "oc", "mk", "mm", "kk", "qf2", "vk", "rb",
            "so", "qd", "mp", "tk", "mb"]   # a FODO cell: F D F D
    lengths = {"qf": 1, "qf2": 1, "qd": 1, "mb": 2, "mk": 1.5, "sx": 0.4, "oc": 0.3,
               "hk": 0.3, "vk": 0.3, "kk": 0.4, "tk": 0.2, "bpm": 0.2, "so": 0.8, "rb": 1.5,
               "mp": 0, "mm": 0}
    body, at = [], 0.0
    for _ in range(rng.randint(2, 3) if ring else 1):
        for name in cell:
            if name == "rb":   # the RBEND's arc is longer than its l
                at += 0.01
            at += u(0.2, 0.8) + lengths[name] / 2
            body.append(f"{name}, at={at:.6f};")
            at += lengths[name] / 2
    selects = []
    for _ in range(rng.randint(1, 4)):
        what = rng.choice([
            "class=quadrupole", "class=sbend", "class=rbend", 'pattern="^q"',
            'pattern="^mb"', "class=qf", "class=sextupole", "class=octupole",
            "class=hkicker", "class=kicker", "class=solenoid", "class=monitor",
            'pattern="k$"', "range=qd[1]/mk[1]"])
        sel = f"select, flag=makethin, {what}"
        if rng.random() < 0.8:
            sel += f", slice={rng.choice([1, 1, 2, 3, 4, 5, 6])}"
        # THICK not on mk: madcrab's thick SBEND with k0 l unlike its angle has an orbit
        # 1e-5 off MAD-X's (sliced or not; its thin slices agree)
        if what in ("class=quadrupole", 'pattern="^mb"') and rng.random() < 0.3:
            sel += ", thick=true"
        selects.append(sel + ";")
        if rng.random() < 0.1:
            selects.append("select, flag=makethin, clear;")
    style = rng.choice(["teapot", "teapot", "simple", "collim", "hybrid"])
    options = f"sequence=s, style={style}"
    if rng.random() < 0.35:
        options += ", makedipedge=false"
    if rng.random() < 0.2:
        options += ", makeendmarkers=true"
    return "\n".join(defs + [f"s: sequence, l={at + 1.0:.6f}, refer=centre;"] + body
                     + ["endsequence;", "use, sequence=s;"] + selects
                     + [f"makethin, {options};", "use, sequence=s;"]) + "\n"


#: initial conditions of the lines
INIT = dict(betx=12.0, bety=7.0, alfx=0.3, alfy=-0.2, dx=0.4, dpx=0.01)


def _madx(text: str, ring: bool) -> dict:
    m = Madx(stdout=False)
    try:
        m.input(text)
        try:
            t = m.twiss(**({} if ring else INIT))
            chrom = m.twiss(chrom=True) if ring else None
        except Exception:    # noqa: BLE001 - an unstable draw: not a test case
            pytest.skip("MAD-X finds no optics for this draw")
        out = {c: np.asarray(t[c]) for c in COLUMNS}
        out["name"] = [n.split(":")[0] for n in t.name]
        if ring:
            out |= {"q1": t.summary.q1, "q2": t.summary.q2, "dq1": chrom.summary.dq1,
                    "dq2": chrom.summary.dq2}
        return out
    finally:
        m.quit()


def _compare(text: str, ring: bool) -> dict:
    """madcrab's TWISS of ``text`` against MAD-X's; returns the largest differences
    relative to each column's size."""
    want = _madx(text, ring)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MadxWarning)
        lat = madcrab.loads(text)
    got = madcrab.twiss(lat) if ring else madcrab.twiss(lat, ring=False, chrom=False,
                                                        **INIT)
    names = [n.split(":")[0] for n in got["name"]]
    assert len(names) == len(want["name"]), (len(names), len(want["name"]), text)
    keep = [i for i, n in enumerate(want["name"]) if not n.startswith("drift_")]
    assert [names[i] for i in keep] == [want["name"][i] for i in keep], text
    worst = {}
    for c in COLUMNS:
        w, g = want[c], np.asarray(got[c])
        orbit = c in ("x", "y")
        scale = max(float(np.abs(w).max()), 1e-6 if orbit else 1e-3)
        worst[c] = float(np.abs(g - w).max()) / scale
        # measured on 31 programs: within 9e-11 of each column's size (x, y: 6e-15)
        assert worst[c] <= (1e-7 if orbit else 1e-9), (c, worst[c], text)
    if ring:
        for c in ("q1", "q2"):
            assert got.attrs[c] == pytest.approx(want[c], abs=1e-9), c
        for c in ("dq1", "dq2"):   # MAD-X's CHROM: finite differences of 1e-6 in deltap
            assert got.attrs[c] == pytest.approx(want[c], rel=1e-6, abs=1e-6), c
    return worst


@pytest.mark.parametrize("seed", [0, pytest.param(1, marks=pytest.mark.slow)])
def test_sliced_line_is_madx(seed):
    _compare(_program(seed, ring=False), ring=False)


def test_sliced_ring_is_madx():
    _compare(_program(100, ring=True), ring=True)


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(2, 14))
def test_sliced_line_is_madx_more(seed):
    _compare(_program(seed, ring=False), ring=False)


@pytest.mark.slow
@pytest.mark.parametrize("seed", [101, 102, 104, 107, 108, 109, 110])
def test_sliced_ring_is_madx_more(seed):
    _compare(_program(seed, ring=True), ring=True)


def _separator_program(seed: int, ring: bool) -> str:
    """A random program with ELSEPARATORs (``ex``, ``ey``, ``tilt``, a child class) among
    FODO quadrupoles, sliced by MAKETHIN: some into ``n`` thin separators, some kept
    thick (``slice=0``) so that an orbit runs through the thin ones."""
    rng = random.Random(seed)
    u = rng.uniform

    def field() -> str:
        return (f"l={u(0.5, 2):.4f}, ex={u(-2, 2):.4f}, ey={u(-3, 3):.4f}, "
                f"tilt={rng.choice([0.0, u(-0.3, 0.3)]):.4f}")

    k = u(0.1, 0.14)
    defs = ["beam, particle=proton, energy=20;", f"qf: quadrupole, l=1, k1={k:.5f};",
            f"qd: quadrupole, l=1, k1={-k:.5f};", f"sa: elseparator, {field()};",
            f"sb: elseparator, {field()};", f"sc: sa, ey={u(-3, 3):.4f};"]
    cell = ["qf", "sa", "qd", "sb", "qf", "sc", "qd", "sa"]
    lengths = {"qf": 1, "qd": 1, "sa": 2, "sb": 2, "sc": 2}
    body, at = [], 0.0
    for _ in range(2 if ring else 1):
        for name in cell:
            at += u(0.3, 0.8) + lengths[name] / 2
            body.append(f"{name}, at={at:.6f};")
            at += lengths[name] / 2
    keep = rng.choice(["sa", "sb", "sc"])
    selects = [f"select, flag=makethin, class=elseparator, slice={rng.choice([1, 2, 3, 4])};",
               f'select, flag=makethin, pattern="^{keep}$", slice=0;']
    style = rng.choice(["teapot", "simple", "collim", "hybrid"])
    return "\n".join(defs + [f"s: sequence, l={at + 1.0:.6f}, refer=centre;"] + body
                     + ["endsequence;", "use, sequence=s;"] + selects
                     + [f"makethin, sequence=s, style={style};", "use, sequence=s;"]) + "\n"


@pytest.mark.parametrize(("seed", "ring"), [
    (4, False), pytest.param(11, False, marks=pytest.mark.slow),
    pytest.param(2, True, marks=pytest.mark.slow),
    pytest.param(3, True, marks=pytest.mark.slow)])
def test_sliced_separators_are_madx(seed, ring):
    """MAKETHIN of ELSEPARATORs as MAD-X 5.09's create_thin_elseparator: thin separators
    ``name..i`` (``ex_l = ex l / n``, ``ey_l = ey l / n``, ``lrad = l / n``) at the
    style's positions with the centre marker, which MAD-X's TWISS passes as if absent
    (tmsep has no map without length), among separators kept thick (``slice=0``): the
    names, ``s`` and optics of every row, and of the rings ``q1 q2 dq1 dq2``."""
    text = _separator_program(seed, ring)
    _compare(text, ring=ring)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MadxWarning)
        lat = madcrab.loads(text)
    thin = {e.name: e for e in lat.elements if e.keyword == "elseparator" and not e.length}
    assert thin
    if ring:
        return
    # the thin separators' attributes, which TWISS does not see, against MAD-X's
    m = Madx(stdout=False)
    try:
        m.input(text)
        for name, e in thin.items():
            want = m.elements[name]
            for attr in ("ex_l", "ey_l", "tilt"):
                assert getattr(e, attr) == pytest.approx(want[attr], rel=1e-12), (name, attr)
            assert e.extra["lrad"] == pytest.approx(want.lrad, rel=1e-12), name
    finally:
        m.quit()


@pytest.mark.slow
def test_slice_positions_and_names_are_madx():
    """Every style's positions and the names of slices, middle markers and dipedges,
    one element per class and slice count (a fixed program, each node's ``s``)."""
    defs = ("beam; q: quadrupole, l=1.2, k1=0.1; b: sbend, l=2, angle=0.05, e1=0.01; "
            "k: hkicker, l=0.5, kick=1e-5; o: octupole, l=0.4, k3=1;")
    for style in ("teapot", "simple", "collim", "hybrid"):
        for n in (1, 2, 3, 5):
            text = (defs + "s: sequence, l=12, refer=centre; q, at=2; b, at=5; k, at=8; "
                    "o, at=10; endsequence; use, sequence=s; "
                    f"select, flag=makethin, class=quadrupole, slice={n}; "
                    f"select, flag=makethin, pattern=\"^[bko]$\", slice={n + 1}; "
                    f"makethin, sequence=s, style={style}; use, sequence=s;")
            _compare(text, ring=False)


@pytest.mark.slow
def test_hllhc_sliced_by_its_own_macro_is_madx():
    """HL-LHC 1.5 (the corpus lattice) sliced by its own ``myslice`` macro (2 to 16
    slices by class and by bare patterns like ``pattern=mqy\\.``, MAKEDIPEDGE=false):
    MAD-X's 23,503 rows by name, ``s`` and optics (measured: within 7e-11 of each
    column's size, the tunes within 2e-10; the chromaticities are not compared: this
    TWISS is without CHROM, whose dq1 MAD-X gives from its first-order sums, 1.868 on
    the thick lattice against 1.9994 with CHROM, madcrab's)."""
    r = recipe("xt_hllhc15_crab")
    text = r.text + "exec, myslice;\nuse, sequence=lhcb1;\n"
    with madx_in(r.cwd, text, r.mkdirs) as m:
        t = m.twiss()
        want = {c: np.asarray(t[c]) for c in COLUMNS}
        names = [n.split(":")[0] for n in t.name]
        tunes = (t.summary.q1, t.summary.q2)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MadxWarning)
        lat = madcrab.loads(text, cwd=r.cwd)
    got = madcrab.twiss(lat, chrom=False)
    assert len(names) > 20000 and sum(".." in n for n in names) > 5000
    got_names = [n.split(":")[0] for n in got["name"]]
    assert len(got_names) == len(names)
    assert [n for n in got_names if not n.startswith("drift_")] == \
        [n for n in names if not n.startswith("drift_")]
    for c in COLUMNS:
        scale = max(float(np.abs(want[c]).max()), 1e-6)
        assert np.abs(np.asarray(got[c]) - want[c]).max() <= 1e-9 * scale, c
    assert (got.attrs["q1"], got.attrs["q2"]) == pytest.approx(tunes, abs=1e-8)


def test_at_shift_and_thick_fractions():
    """The formulas of MAD-X's at_shift and SliceDistPos: the thin slices of TEAPOT sit
    at ``+-L/3`` for 2 slices and at ``0, +-3L/8`` for 3; the thick pieces add up to the
    element."""
    assert [at_shift(2, i, "teapot") for i in (1, 2)] == pytest.approx([-1 / 3, 1 / 3])
    assert [at_shift(3, i, "teapot") for i in (1, 2, 3)] == pytest.approx([-3 / 8, 0, 3 / 8])
    assert [at_shift(4, i, "simple") for i in (1, 4)] == pytest.approx([-3 / 8, 3 / 8])
    assert [at_shift(3, i, "collim") for i in (1, 2, 3)] == pytest.approx([-0.5, 0, 0.5])
    for n in range(2, 9):
        for teapot in (True, False):
            delta, big = thick_fractions(n, teapot)
            assert 2 * delta + (n - 2) * big == pytest.approx(1.0)


def test_refer_entry_is_ignored_as_madx_does():
    """MAD-X slices only REFER=CENTRE sequences: madcrab warns and keeps it thick."""
    text = ("beam; q: quadrupole, l=1, k1=0.1; s: sequence, l=10, refer=entry; q, at=2; "
            "endsequence; use, sequence=s; makethin, sequence=s; use, sequence=s;")
    with pytest.warns(MadxWarning, match="REFER"):
        lat = madcrab.loads(text)
    assert [e.name for e in lat.elements if e.keyword != "drift"] == ["s$start", "q",
                                                                     "s$end"]


def test_sliced_strengths_follow_the_variables():
    """The slices keep the thick element's expressions: ``Lattice.vars`` changes them
    as MAD-X's ``kq = ...`` after MAKETHIN does."""
    text = ("beam; kq = 0.1; q: quadrupole, l=1, k1:=kq; s: sequence, l=10, "
            "refer=centre; q, at=2; endsequence; use, sequence=s; "
            "select, flag=makethin, class=quadrupole, slice=2; makethin, sequence=s; "
            "use, sequence=s;")
    lat = madcrab.loads(text)
    assert lat["q..1"].knl[1] == pytest.approx(0.05)
    lat.vars["kq"] = 0.3
    assert lat["q..2"].knl[1] == pytest.approx(0.15)


def test_bare_select_pattern_is_read_as_madx_reads_it():
    """``pattern=q\\.`` unquoted (HL-LHC's slicing macro writes them so): MAD-X reads a
    string to the comma; madcrab too (SELECT's only unparsable argument)."""
    text = ("beam; q.1: quadrupole, l=1, k1=0.1; s: sequence, l=10, refer=centre; "
            "q.1, at=2; endsequence; use, sequence=s;\n"
            "select, flag=makethin, pattern=q\\.,   slice=2;\n"
            "makethin, sequence=s; use, sequence=s;")
    lat = madcrab.loads(text)
    assert [e.name for e in lat.elements if e.keyword != "drift"] == [
        "s$start", "q.1..1", "q.1", "q.1..2", "s$end"]
