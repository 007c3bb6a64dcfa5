"""Semantics of madcrab.load/loads, each compared with live MAD-X (cpymad) on the same text.

Oracle: cpymad (MAD-X 5.09.03): expanded element names, ``s`` and ``l`` from a TWISS with
initial values, element attributes and variables as MAD-X evaluates them.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from helpers import quick_first

import madcrab
from madcrab import MadxWarning
from madcrab.errors import MadxError, SequenceError

cpymad = pytest.importorskip("cpymad.madx")


def madx_session(text: str):
    m = cpymad.Madx(stdout=False)
    m.input(text)
    return m


def _skip(name: str) -> bool:
    return name.startswith("drift_") or "$" in name


def madx_rows(m, seq: str):
    m.use(sequence=seq)
    tw = m.twiss(betx=1, bety=1)
    rows = [(n.split(":")[0], s, ln) for n, s, ln in zip(tw.name, tw.s, tw.l, strict=False)]
    return [r for r in rows if not _skip(r[0])]


def madcrab_rows(lat):
    tab = lat.table()
    rows = zip(tab["name"], tab["s"], tab["l"], strict=True)
    return [(n, s, ln) for n, s, ln in rows if not _skip(n)]


def assert_same_rows(lat, m, seq):
    got, want = madcrab_rows(lat), madx_rows(m, seq)
    assert [g[0] for g in got] == [w[0] for w in want]
    np.testing.assert_allclose([g[1] for g in got], [w[1] for w in want], atol=1e-9, rtol=0)
    np.testing.assert_allclose([g[2] for g in got], [w[2] for w in want], atol=1e-9, rtol=0)


def param(el, attr):
    if attr in getattr(type(el), "parameters", {}) or attr == "l":
        return getattr(el, attr)
    return el.extra.get(attr, getattr(el, attr, None))


def load_both(text: str, seq: str, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MadxWarning)
        lat = madcrab.loads(text + f"\nbeam;\nuse, sequence={seq};\n", **kw)
    m = madx_session(text + "\nbeam;\n")
    return lat, m


# ---------------------------------------------------------------------- expressions
EXPRESSIONS = ["2^3^2", "-2^2", "floor(-1.5)", "ceil(1.2)", "round(2.5)", "round(-2.5)",
               "frac(-1.7)", "sinc(0.5)", "erf(0.3)", "sqrt(2)*exp(1)/log(3)+log10(7)",
               "sin(1)+cos(2)+tan(0.3)+asin(0.2)+acos(0.1)+atan(3)",
               "sinh(1)+cosh(0.5)+tanh(2)+abs(-3)", "pi+twopi+degrad+raddeg+e",
               "clight*qelect/hbar", "emass+pmass+nmass+mumass+umass", "erad+prad+amu0",
               "version", "1e3*2.5e-2", "1/0", "3 - (-2)", "4*(-1)"]


@pytest.fixture(scope="module")
def madx_expressions() -> list[float]:
    """MAD-X's values of :data:`EXPRESSIONS`, ``zz<i> = expr;`` in one session (the
    same values as one session each, measured)."""
    m = madx_session("\n".join(f"zz{i} = {e};" for i, e in enumerate(EXPRESSIONS)))
    return [m.globals[f"zz{i}"] for i in range(len(EXPRESSIONS))]


@pytest.mark.parametrize("i", range(len(EXPRESSIONS)), ids=EXPRESSIONS)
def test_expression_matches_madx(i, madx_expressions):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MadxWarning)
        lat = madcrab.loads(f"zz = {EXPRESSIONS[i]};\ns: sequence, l=1;\nendsequence;\n")
    assert lat.vars["zz"] == pytest.approx(madx_expressions[i], rel=1e-15, abs=1e-300)


def test_undefined_variable_warns_and_is_zero():
    text = "a = b + 1;\ns: sequence, l=1;\nendsequence;\n"
    with pytest.warns(MadxWarning, match=r"<string>:1:.*'b'"):
        lat = madcrab.loads(text)
    assert lat.vars["a"] == madx_session(text).eval("a") == 1.0


# ---------------------------------------------------------------------- deferred
DEFERRED = """
kqf := 0.1; ll = 1; pos := 3 + dx; dx = 0;
q: quadrupole, l=ll, k1:=kqf*2;
qd: quadrupole, l=1, k1=kqf*2;
s: sequence, l=10;
q1: q, at:=pos;
q2: qd, at=7;
endsequence;
"""


def test_deferred_reevaluated_through_vars():
    lat, m = load_both(DEFERRED, "s")
    assert param(lat["q1"], "k1") == pytest.approx(0.2)
    lat.vars["kqf"] = 0.3
    m.input("kqf = 0.3;")
    assert param(lat["q1"], "k1") == pytest.approx(m.elements["q1"].k1, rel=1e-15)
    assert param(lat["q2"], "k1") == pytest.approx(m.elements["q2"].k1, rel=1e-15)  # `=`: frozen
    assert param(lat["q2"], "k1") == pytest.approx(0.2)


def test_deferred_position_moves_element():
    lat, m = load_both(DEFERRED, "s")
    lat.vars["dx"] = 1.5
    m.input("dx = 1.5;")
    assert_same_rows(lat, m, "s")
    assert lat.table().set_index("name").loc["q1", "s"] == pytest.approx(5.0)


def test_vars_string_is_a_deferred_expression():
    lat, _ = load_both(DEFERRED, "s")
    lat.vars["kqf"] = "2*ll"
    assert param(lat["q1"], "k1") == pytest.approx(4.0)
    lat.vars["ll"] = 3
    assert lat.vars["kqf"] == 6


LIFETIME = """
kqf := 0.1 * scale; scale = 1; pos = 3;
q: quadrupole, l=1, k1:=kqf;
qd: quadrupole, l=1, k1:=-q->k1;
bump(kk): macro = { kqf := kk * scale; };
s: sequence, l=10;
q1: q, at:=pos;
q2: qd, at=7;
endsequence;
exec, bump(0.2);
seqedit, sequence=s; install, element=m1, class=marker, at=5; endedit;
beam; use, sequence=s;
"""


def test_a_dropped_lattice_is_freed_when_dropped():
    """No reference cycle between a lattice and its session: with the cycle collector
    paused, dropping the last reference to a lattice (after live changes, a copy and a
    pickle) frees it, its interpreter and their definitions at once. A scan that
    reloads a lattice per point would otherwise keep each old one until a full
    collector pass over every object of the process."""
    import copy
    import gc
    import pickle
    import weakref

    was_enabled = gc.isenabled()
    gc.collect()
    gc.disable()
    try:
        lat = madcrab.loads(LIFETIME)
        lat.vars["scale"] = 2.0
        lat.vars["pos"] = 4.0
        assert lat["q2"].k1 == pytest.approx(-0.4)   # through the interpreter's q->k1
        copies = [copy.deepcopy(lat), pickle.loads(pickle.dumps(lat))]
        for other in copies:
            other.vars["scale"] = 3.0
            assert other["q2"].k1 == pytest.approx(-0.6)
        assert lat["q2"].k1 == pytest.approx(-0.4)   # each copy has its own session
        state = lat._vars._state
        alive = [weakref.ref(x) for x in (lat, state, state.interp, state.interp.ev,
                                          *copies)]
        del lat, state, copies, other
        assert [r() for r in alive] == [None] * len(alive)
    finally:
        if was_enabled:
            gc.enable()


def test_vars_of_a_dropped_lattice_still_read_and_set():
    """``Lattice.vars`` kept without its lattice: the session's variables are still
    there; setting one has no lattice left to change."""
    vars_ = madcrab.loads(LIFETIME).vars
    vars_["scale"] = 5.0
    assert vars_["kqf"] == pytest.approx(1.0)


# ---------------------------------------------------------------------- inheritance
INHERIT = """
x = 1; y := 2;
q: quadrupole, l=1, k1=x;
q1: q;
q2: q, k1:=y;
q, k1=5, l=2;
s: sequence, l=20;
qa: q, at=x+2;
qb: q2, at=y+5;
qc: q1, at=12;
endsequence;
x = 3; y = 3;
"""


def test_inheritance_copies_at_definition():
    lat, m = load_both(INHERIT, "s")
    for name in ("qa", "qb", "qc"):
        assert param(lat[name], "k1") == pytest.approx(m.elements[name].k1)
        assert lat[name].l == pytest.approx(m.elements[name].l)
    assert lat["qa"].parent == "q" and lat["qb"].parent == "q2"
    assert_same_rows(lat, m, "s")


def test_attribute_update_and_arrow():
    text = ("q: quadrupole, l=1, k1=0.1;\nq, k1=0.25;\nq->l = 2;\nkk := q->k1 * 2;\n"
            "s: sequence, l=10;\nq, at=5;\nendsequence;\n")
    lat, m = load_both(text, "s")
    assert param(lat["q"], "k1") == pytest.approx(m.elements["q"].k1)
    assert lat.vars["kk"] == pytest.approx(m.eval("kk"))
    assert_same_rows(lat, m, "s")


# ---------------------------------------------------------------------- positions
@pytest.mark.parametrize("refer", quick_first(["entry", "centre", "exit"]))
def test_refer_and_from(refer):
    text = (f"qa: quadrupole, l=2; qb: quadrupole, l=4;\n"
            f"s: sequence, l=40, refer={refer};\n"
            "a: qa, at=5;\nb: qb, at=10, from=a;\nc: qb, at=-10, from=d;\nd: qa, at=30;\n"
            "endsequence;\n")
    lat, m = load_both(text, "s")
    assert_same_rows(lat, m, "s")


@pytest.mark.parametrize("inner,outer", quick_first([("entry", "centre"), ("entry", "entry"),
                                                     ("entry, refpos=mm", "centre"),
                                                     ("centre", "exit")], 2))
def test_nested_sequences_and_refpos(inner, outer):
    text = ("q: quadrupole, l=2; m: marker;\n"
            f"sub: sequence, l=5, refer={inner};\nx1: q, at=1;\nmm: m, at=4;\nendsequence;\n"
            f"s: sequence, l=20, refer={outer};\nsub, at=10;\ny: q, at=17;\nendsequence;\n")
    lat, m = load_both(text, "s")
    assert_same_rows(lat, m, "s")
    assert "sub$start" in list(lat.table()["name"])


def test_tolerances_of_gaps_and_overlaps():
    text = ("q: quadrupole, l=1;\ns: sequence, l=10;\nq1: q, at=1;\nq2: q, at=3;\n"
            "q3: q, at=3+1+2e-7;\nq4: q, at=6.0000005+1-1e-7;\nq5: q, at=8-5e-7+1;\n"
            "m1: marker, at=9.5;\nendsequence;\n")
    lat, m = load_both(text, "s")
    assert_same_rows(lat, m, "s")
    # the same drifts as MAD-X: gaps below 1e-6 m dropped
    m.use(sequence="s")
    want = [e.name for e in m.sequence.s.expanded_elements]
    assert [e.name for e in lat.elements] == want


def test_element_placed_twice_keeps_its_name():
    text = ("q: quadrupole, l=1;\nm: marker;\ns: sequence, l=10;\nq, at=2;\nm, at=3;\n"
            "q, at=6;\nendsequence;\n")
    lat, m = load_both(text, "s")
    assert_same_rows(lat, m, "s")
    assert lat.index("q:2") > lat.index("q")


# ---------------------------------------------------------------------- lines
def test_lines_with_repetition_reflection_and_arguments():
    text = ("a: drift, l=1; b: quadrupole, l=0.5, k1=0.1; c: sbend, l=2, angle=0.01;\n"
            "mk1: marker; dr2: drift, l=0.3;\n"
            "sub: line = (a, b);\n"
            "f(x, y): line = (x, mk1, y);\n"
            "ring: line = (a, 2*b, (mk1, dr2), 2*(c, mk1), f(dr2, b), -sub, -(a, c), b);\n")
    # (MAD-X 5.09.03 drops a parenthesised group that follows a reflected member:
    # (a, -sub, (b, c)) expands to a, b, a. madcrab does not copy that.)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MadxWarning)
        lat = madcrab.loads(text + "beam;\nuse, period=ring;\n")
    m = madx_session(text + "beam;\n")
    assert_same_rows(lat, m, "ring")


# ---------------------------------------------------------------------- seqedit
SEQEDIT_BASE = ("q: quadrupole, l=1, k1=0.1;\nmk: marker;\nk: hkicker, l=0.2;\n"
                "s: sequence, l=20;\nq1: q, at=2;\nq2: q, at=6;\nm1: mk, at=9;\n"
                "q3: q, at=12;\nq4: q, at=16;\nendsequence;\n")


@pytest.mark.parametrize("edit", quick_first([
    "install, element=k1, class=k, at=4;",
    "move, element=q3, to=2, from=m1;",
    "cycle, start=m1;",
    "install, element=k2, class=k, at=1.5, from=m1;",
    "remove, element=q2;",
    "move, element=q3, by=1.5;",
    "replace, element=q4, by=k;",
    "reflect;",
    "flatten;",
], 3))
def test_seqedit(edit):
    text = SEQEDIT_BASE + f"seqedit, sequence=s;\n{edit}\nendedit;\n"
    lat, m = load_both(text, "s")
    assert_same_rows(lat, m, "s")


@pytest.mark.parametrize("edit", quick_first([
    "cycle, start=q3;",
    "reflect; cycle, start=q2; install, element=k3, class=k, at=3;",
    "reflect;",
    "cycle, start=m1;",
    "cycle, start=m1; endedit; seqedit, sequence=s; cycle, start=q3;",
    "cycle, start=m1; reflect;",
], 2))
def test_seqedit_moves_the_boundary_markers_and_copies_a_cycle_start_as_madx(edit):
    """MAD-X's ``$start``/``$end`` markers are nodes of the sequence: REFLECT puts
    ``s$end`` first, CYCLE moves both inside. CYCLE links a copy of the start element,
    ``<sequence><start>_p_``, in front of it (the last node), unless one is there
    already: for a thick start the ring holds that element twice and is longer by its
    length (MAD-X's seq_cycle; positions from the start's centre, the table's ``s`` from
    its entry). Rows compared with the markers (``test_seqedit`` leaves them out)."""
    text = SEQEDIT_BASE + f"seqedit, sequence=s;\n{edit}\nendedit;\n"
    lat, m = load_both(text, "s")
    m.use(sequence="s")
    tw = m.twiss(betx=1, bety=1)
    want = [(n.split(":")[0], s, ln) for n, s, ln in zip(tw.name, tw.s, tw.l, strict=True)
            if not n.startswith("drift_")]
    tab = lat.table()
    got = [(n, s, ln) for n, s, ln in zip(tab["name"], tab["s"], tab["l"], strict=True)
           if not n.startswith("drift_")]
    assert [g[0] for g in got] == [w[0] for w in want]
    np.testing.assert_allclose([g[1:] for g in got], [w[1:] for w in want], atol=1e-9)
    assert lat.length == pytest.approx(float(m.table.summ.length[0]), abs=1e-9)


def test_cycle_on_a_thick_element_warns_that_the_ring_grows():
    with pytest.warns(MadxWarning, match=r"CYCLE start='q3' is not a marker.*1 m longer"):
        lat = madcrab.loads(SEQEDIT_BASE + "seqedit, sequence=s; cycle, start=q3; "
                            "endedit;\nbeam;\nuse, sequence=s;\n")
    assert lat.length == pytest.approx(21.0)


@pytest.mark.parametrize("edit", quick_first([
    "seqedit, sequence=s; extract, sequence=s, from=m1, to=mk4, newname=part; endedit;",
    "extract, sequence=s, from=m1, to=mk4, newname=part;",   # MAD-X reads it outside too
    "seqedit, sequence=s; install, element=k9, class=k, at=13; endedit;\n"
    "extract, sequence=s, from=m1, to=mk4, newname=part;",
]))
def test_extract_is_madx_extract(edit):
    """EXTRACT: the nodes from FROM to TO (both kept), positions from FROM's centre,
    length TO's centre less FROM's; the source sequence is unchanged."""
    base = SEQEDIT_BASE.replace("q4: q, at=16;", "q4: q, at=16;\nmk4: mk, at=18;")
    lat, m = load_both(base + edit + "\n", "part")
    assert_same_rows(lat, m, "part")
    assert lat.sequence_length == pytest.approx(float(m.sequence.part.length), abs=1e-12)
    whole, _ = load_both(base + edit + "\n", "s")
    assert_same_rows(whole, m, "s")


@pytest.mark.parametrize(("edit", "error", "match"), [
    ("extract, sequence=s, from=m1, to=q4, newname=p;", SequenceError, "negative drift"),
    ("extract, sequence=s, from=q4, to=m1, newname=p;", MadxError, "comes before"),
    ("extract, sequence=s, from=m1, newname=p;", MadxError, "missing: TO"),
    ("extract, sequence=s, from=nope, to=m1, newname=p;", MadxError, "'nope' is not in"),
])
def test_extract_refuses_what_madx_cannot_build(edit, error, match):
    """A thick TO reaches past the new end (MAD-X: fatal negative drift); a part across
    the start, a missing argument or name are named errors."""
    with pytest.raises(error, match=match):
        madcrab.loads(SEQEDIT_BASE + edit + "\nbeam;\nuse, sequence=p;\n")


def test_seqedit_insertion_place_is_numpys_search_of_the_positions():
    """INSTALL and MOVE put a placement where numpy.searchsorted(positions, position,
    side="right") says (MAD-X's node positions during a SEQEDIT), whatever the
    positions: unsorted ones, repeats, infinities and NaN (sqrt(-1) is MAD-X's NaN)
    included (the interpreter's bisection must agree)."""
    from hypothesis import given, settings
    from hypothesis import strategies as st

    from madcrab.madx.interpreter import Interpreter
    from madcrab.madx.sequence import Placement, SeqDef

    interp = Interpreter()
    centre = st.one_of(st.sampled_from([0.0, -0.0, 1.0, 2.5, math.inf, -math.inf, math.nan]),
                       st.floats(-10, 10))

    @settings(max_examples=400, deadline=None)
    @given(st.lists(centre, max_size=12), centre, st.booleans())
    def check(centres, at, sort):
        if sort:
            centres = sorted(centres, key=lambda c: (c != c, c))
        seq = SeqDef("s", placements=[Placement(None, c, position=c, epoch=0)
                                      for c in centres])
        new = Placement(None, at, position=at, epoch=0)
        interp._insert_by_position(seq, new)
        want = int(np.searchsorted(np.asarray(centres, float), at, side="right"))
        assert [i for i, p in enumerate(seq.placements) if p is new] == [want], (centres, at)

    check()


def test_seqedit_remove_selected_class():
    text = SEQEDIT_BASE + ("seqedit, sequence=s;\nselect, flag=seqedit, class=mk;\n"
                           "remove, element=selected;\nendedit;\n")
    lat, m = load_both(text, "s")
    assert_same_rows(lat, m, "s")


# ---------------------------------------------------------------------- control flow
def test_if_elseif_else_and_while():
    text = ("n = 0; t = 0;\nwhile (n < 5) { n = n + 1; t = t + n^2; };\n"
            "if (t > 100) { r = 1; } elseif (t == 55) { r = 2; } else { r = 3; };\n"
            "if (version >= 50401) { v = 1; };\n"
            "s: sequence, l=1;\nendsequence;\n")
    lat, m = load_both(text, "s")
    for name in ("n", "t", "r", "v"):
        assert lat.vars[name] == m.eval(name)


def test_macro_exec_textual_substitution():
    text = ("mk(nm, val): macro = { nm.x = val * 2; qq_nm: quadrupole, l=1, k1=val; };\n"
            "exec, mk(ab, 3);\nexec mk(cd, 0.5);\n"
            "s: sequence, l=5;\nqq_ab, at=1;\nqq_cd, at=3;\nendsequence;\n")
    lat, m = load_both(text, "s")
    assert lat.vars["ab.x"] == m.eval("ab.x") == 6
    assert param(lat["qq_cd"], "k1") == pytest.approx(m.elements["qq_cd"].k1)
    assert_same_rows(lat, m, "s")


# ---------------------------------------------------------------------- commands
def test_system_is_never_executed(tmp_path):
    target = tmp_path / "somefile"
    text = (f'system, "touch {target}";\n'
            "s: sequence, l=1;\nendsequence;\n")
    with pytest.warns(MadxWarning, match="never executed"):
        madcrab.loads(text, cwd=tmp_path)
    assert not target.exists()
    with pytest.raises(madcrab.MadxUnsupportedError):
        madcrab.loads(text, cwd=tmp_path, strict=True)
    assert not target.exists()


def test_compute_commands_skipped_with_one_warning_each():
    text = ("s: sequence, l=1;\nendsequence;\nbeam;\nuse, sequence=s;\n"
            "twiss;\ntwiss, chrom;\nsurvey;\nvalue, 1;\n")
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        lat = madcrab.loads(text)
    msgs = [str(w.message) for w in rec if issubclass(w.category, MadxWarning)]
    assert sum("TWISS" in x for x in msgs) == 1
    assert any("<string>:5:" in x and "TWISS" in x for x in msgs)
    assert any("SURVEY" in x for x in msgs) and any("VALUE" in x for x in msgs)
    assert lat.warnings == msgs


def test_call_resolved_against_cwd(tmp_path):
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "elems.madx").write_text("q: quadrupole, l=1, k1=0.2;\n")
    (tmp_path / "main.madx").write_text(
        'call, file="sub/elems.madx";\ns: sequence, l=4;\nq, at=2;\nendsequence;\n')
    lat = madcrab.load(tmp_path / "main.madx")
    assert param(lat["q"], "k1") == pytest.approx(0.2)
    # several files read in order, as if CALLed one after the other
    (tmp_path / "strength.madx").write_text("q, k1=0.7;\n")
    lat = madcrab.load([tmp_path / "main.madx", tmp_path / "strength.madx"])
    assert param(lat["q"], "k1") == pytest.approx(0.7)


def test_return_stops_the_file(tmp_path):
    text = "a = 1;\nreturn;\na = 2;\ns: sequence, l=1;\nendsequence;\n"
    (tmp_path / "f.madx").write_text(text)
    lat = madcrab.loads('call, file="f.madx";\ns2: sequence, l=1;\nendsequence;\n',
                        cwd=tmp_path, sequence="s2")
    assert lat.vars["a"] == 1


def test_beam_per_sequence():
    text = ("s: sequence, l=1;\nendsequence;\nt: sequence, l=1;\nendsequence;\n"
            "beam, particle=proton, pc=450;\nbeam, sequence=t, particle=electron, energy=2;\n")
    lat = madcrab.loads(text, sequence="s")
    m = madx_session(text + "use, sequence=s;\nuse, sequence=t;\n")
    assert lat.beam.particle == "proton"
    assert lat.beam.energy == pytest.approx(m.sequence.s.beam.energy, rel=1e-14)
    lat_t = madcrab.loads(text, sequence="t")
    assert lat_t.beam.particle == "electron"
    assert lat_t.beam.energy == pytest.approx(m.sequence.t.beam.energy, rel=1e-14)


@pytest.mark.parametrize("option", quick_first(["", "option, -rbarc;", "option, rbarc;",
                                                "if (version >= 50401) { option, -rbarc; };"],
                                               2))
def test_rbarc_option_reaches_rbend(option):
    text = (f"{option}\nb: rbend, l=2, angle=0.3;\ns: sequence, l=5;\nb, at=2;\n"
            "q: quadrupole, l=1, at=4;\nendsequence;\n")
    lat, m = load_both(text, "s")
    assert_same_rows(lat, m, "s")  # arc length (rbarc) or l as written (-rbarc)


def test_start_end_markers_and_drift_names():
    text = "q: quadrupole, l=1;\nss: sequence, l=4;\nq, at=2;\nendsequence;\n"
    lat, m = load_both(text, "ss")
    m.use(sequence="ss")
    assert [e.name for e in lat.elements] == [e.name for e in
                                              m.sequence.ss.expanded_elements]
    assert lat.elements[0].name == "ss$start" and lat.elements[-1].name == "ss$end"
    assert math.isclose(lat.length, 4.0)


def test_cli_info(tmp_path, capsys):
    from madcrab.cli import main

    (tmp_path / "ring.madx").write_text(
        "beam, particle=proton, pc=450;\nq: quadrupole, l=1, k1=0.1;\nb: sbend, l=2, "
        "angle=0.1;\nring: sequence, l=10;\nq, at=1;\nb, at=5;\nendsequence;\n"
        "twiss;\n")
    assert main(["info", str(tmp_path / "ring.madx")]) == 0
    out = capsys.readouterr().out
    m = madx_session((tmp_path / "ring.madx").read_text().replace("twiss;", "")
                     + "use, sequence=ring;\n")
    assert "proton" in out and f"{m.sequence.ring.beam.energy:.10g}" in out
    assert "ring" in out and "10 m" in out
    assert "quadrupole" in out and "sbend" in out
    assert "TWISS" in out and "ring.madx:8:" in out
    assert main(["info", str(tmp_path / "ring.madx"), "--strict"]) == 2


def test_seqedit_select_pattern_before_seqedit_and_nested_flatten():
    text = ("q: quadrupole, l=1, k1=0.1;\nmk: marker;\n"
            "sub: sequence, l=4, refer=entry;\nqs1: q, at=0.5;\nms: mk, at=3;\nendsequence;\n"
            "s: sequence, l=30;\nq1: q, at=2;\nsub, at=8;\nq2: q, at=14;\nqx: q, at=20;\n"
            "endsequence;\n"
            'select, flag=seqedit, pattern="^q[12]";\n'
            "seqedit, sequence=s;\nflatten;\nremove, element=selected;\n"
            "install, element=mi, class=mk, at=1, from=qx;\nendedit;\n")
    lat, m = load_both(text, "s")
    assert_same_rows(lat, m, "s")
    assert "q1" not in list(lat.table()["name"])


# ---------------------------------------------------------------------- RF from HARMON
RF_RING = """
dl = 0; h = 4; pcv = 2.0;
circ := 40 + dl;
beam, particle=proton, pc:=pcv;
q: quadrupole, l=1, k1=0.05;
qd: quadrupole, l=1, k1=-0.05;
cav: rfcavity, l=0.5, volt=0.2, harmon:=h, lag=0.5;
cav2: rfcavity, l=0, volt=0.1, harmon=8, lag=0.5;
r: sequence, l:=circ;
q, at=5; qd, at=15; cav, at=20; q, at=25; qd, at=35; cav2, at=38;
endsequence;
"""


def test_rf_frequency_from_harmon_matches_madx():
    """FREQ from HARMON (``harmon beta0 c / L``) as MAD-X's TWISS sets it on the element,
    also after the ring length, the harmonic number or the beam changed."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MadxWarning)
        lat = madcrab.loads(RF_RING + "use, sequence=r;\n")
    m = madx_session(RF_RING + "use, sequence=r;\n")

    def compare():
        m.twiss()
        for name in ("cav", "cav2"):
            want = m.elements[name].freq  # MAD-X rewrites FREQ [MHz] during TWISS
            assert want > 0
            got = lat[name].freq_mhz(lat.beam)
            assert got == pytest.approx(want, rel=1e-12), name

    try:
        compare()
        # A longer ring: MAD-X needs a new USE for the expanded sequence.
        lat.vars["dl"] = 0.5
        m.input("dl = 0.5; use, sequence=r;")
        assert lat.sequence_length == pytest.approx(40.5, abs=1e-12)
        compare()
        lat.vars["h"] = 6
        m.input("h = 6;")
        compare()
        # MAD-X evaluates a BEAM's ``:=`` when the BEAM runs; madcrab when pcv changes.
        lat.vars["pcv"] = 0.5
        m.input("pcv = 0.5; beam, particle=proton, pc:=pcv;")
        compare()
    finally:
        m.quit()


# ---------------------------------------------------------------------- parse cache
def _lattice_summary(lat):
    """Everything a user sees of a lattice: rows, every element attribute, the beam."""
    tab = lat.table()
    attrs = [(e.name, type(e).__name__, repr(sorted(e.params().items())),
              repr(sorted(e.extra.items()))) for e in lat.elements]
    b = lat.beam
    return (list(tab["name"]), list(tab["keyword"]), list(tab["s"]), list(tab["l"]), attrs,
            (b.particle, b.energy, b.mass, b.charge), lat.sequence_length)


def _cache_entries(folder):
    return sorted(p for p in folder.rglob("*.pickle.z"))


def _no_file_parsing(monkeypatch):
    """Make the front end fail on any file (the recipe text itself may still parse)."""
    from madcrab.madx import parser

    real = parser.parse

    def parse(text, filename="<string>", whole_file=False):
        if filename != "<string>":
            raise AssertionError(f"{filename} was parsed, not read from the cache")
        return real(text, filename, whole_file)

    monkeypatch.setattr(parser, "parse", parse)


def test_parse_cache_warm_load_equals_cold(tmp_path, monkeypatch):
    """A corpus lattice (two files) loaded cold, then warm from the cache without
    parsing: the same lattice, the same values after a vars change."""
    from corpus import load as corpus_load

    monkeypatch.delenv("MADCRAB_CACHE", raising=False)
    plain = corpus_load("xt_sps_thick", cache=False)
    cold = corpus_load("xt_sps_thick", cache=tmp_path)
    assert len(_cache_entries(tmp_path)) == 2  # sps.seq and lhc_q20.str
    _no_file_parsing(monkeypatch)
    warm = corpus_load("xt_sps_thick", cache=tmp_path)
    assert _lattice_summary(warm) == _lattice_summary(cold) == _lattice_summary(plain)
    knob = next(k for k in ("kqf", "kqd") if k in warm.vars)
    for lat in (cold, warm):
        lat.vars[knob] = 0.0123
    assert _lattice_summary(warm) == _lattice_summary(cold)


def test_parse_cache_misses_changed_file_and_repairs_corrupt_entry(tmp_path, monkeypatch):
    monkeypatch.delenv("MADCRAB_CACHE", raising=False)
    cache = tmp_path / "cache"
    f = tmp_path / "ring.seq"
    text = ("q: quadrupole, l=1, k1={k};\nr: sequence, l=10;\nq, at=5;\nendsequence;\n"
            "beam;\nuse, sequence=r;\n")
    f.write_text(text.format(k="0.1"))
    assert madcrab.load(f, cache=cache)["q"].k1 == 0.1
    f.write_text(text.format(k="0.2"))  # same size, other content
    assert madcrab.load(f, cache=cache)["q"].k1 == 0.2
    entries = _cache_entries(cache)
    assert len(entries) == 2
    # A changed front end (grammar or parser source) gives other keys.
    from madcrab.madx import parse_cache

    monkeypatch.setattr(parse_cache, "_fingerprint", "another front end")
    assert madcrab.load(f, cache=cache)["q"].k1 == 0.2
    assert len(_cache_entries(cache)) == 3
    monkeypatch.undo()
    monkeypatch.delenv("MADCRAB_CACHE", raising=False)
    # Corrupt every entry: ignored, the file is parsed again and the entry rewritten.
    for p in _cache_entries(cache):
        p.write_bytes(p.read_bytes()[:40] + b"garbage")
    assert madcrab.load(f, cache=cache)["q"].k1 == 0.2
    _no_file_parsing(monkeypatch)
    assert madcrab.load(f, cache=cache)["q"].k1 == 0.2  # served by the rewritten entry


def test_parse_cache_is_opt_in(tmp_path, monkeypatch):
    """Off by default; ``MADCRAB_CACHE=dir`` or ``cache=True`` (XDG folder) turn it on."""
    f = tmp_path / "ring.seq"
    f.write_text("d: drift, l=2;\nr: line=(d, d);\nbeam;\nuse, sequence=r;\n")
    xdg = tmp_path / "xdg"
    monkeypatch.setenv("XDG_CACHE_HOME", str(xdg))
    monkeypatch.delenv("MADCRAB_CACHE", raising=False)
    madcrab.load(f)
    assert not xdg.exists()
    madcrab.load(f, cache=True)
    assert len(_cache_entries(xdg / "madcrab")) == 1
    env_dir = tmp_path / "env"
    monkeypatch.setenv("MADCRAB_CACHE", str(env_dir))
    madcrab.load(f, cache=False)
    assert not env_dir.exists()
    assert madcrab.load(f).length == 4.0
    assert len(_cache_entries(env_dir)) == 1


def _big_sequence(n: int) -> str:
    body = "".join(f"q{i}: quadrupole, l=0.1, k1:={'-' if i % 2 else ''}kq, at={i + 0.5};\n"
                   for i in range(n))
    return (f"kq = 0.01;\nbeam;\nring: sequence, l={n};\n{body}endsequence;\n"
            "use, sequence=ring;\n")


def test_big_load_ends_with_one_full_collection_and_restores_the_collector():
    """A load that makes many objects walks them once, with one full pass of the
    collector before it is back (a young pass after it would walk them all again); a
    collector the caller switched off stays off, without a pass."""
    import gc

    from madcrab.madx.api import _FULL_PASS_AFTER

    text = _big_sequence(_FULL_PASS_AFTER // 4)
    passes = []

    def record(phase, info):
        if phase == "start":
            passes.append(info["generation"])

    gc.collect()
    gc.callbacks.append(record)
    try:
        lat = madcrab.loads(text)
        after_load = list(passes)
        gc.disable()
        try:
            madcrab.loads(text)
            assert not gc.isenabled()
        finally:
            gc.enable()
        after_second = passes[len(after_load):]
    finally:
        gc.callbacks.remove(record)
    assert len(lat.elements) > _FULL_PASS_AFTER // 4
    assert after_load == [2]
    assert after_second == []


def test_repeated_big_loads_do_not_pile_up():
    """A lattice keeps its reader's state, which refers back to it (a cycle): a lattice
    loaded again and dropped is freed by the collector's pass at the end of the next big
    load. A load that only aged its objects (gc.freeze/unfreeze, no pass) kept every
    lattice of a scan's loop (15 loads of 6000 elements: 1.2e6 objects, 290 MB)."""
    import gc

    from madcrab.madx.api import _FULL_PASS_AFTER

    text = _big_sequence(_FULL_PASS_AFTER // 4)
    counts = []
    for _ in range(4):
        lat = madcrab.loads(text)
        counts.append(len(gc.get_objects()))
    del lat
    assert counts[-1] < counts[0] + 0.5 * (counts[0] - counts[0] // 4), counts
    assert max(counts[1:]) - min(counts[1:]) < 0.1 * counts[0], counts
