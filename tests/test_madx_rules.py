"""MAD-X's reading rules, one small file each, read by live MAD-X and by madcrab.

Oracle: MAD-X 5.09 (cpymad): the variables, element attributes and expanded sequence of
each file are compared as in ``test_madx_differential.py`` (the C function of MAD-X that
makes the rule is named). The files are written here for the purpose. The last tests
check madcrab's own messages (no MAD-X needed).
"""

from __future__ import annotations

import warnings

import pytest
from madx_programs import Program
from test_madx_differential import MadxRunner, compare, madcrab_result

import madcrab
from madcrab.errors import MadxElementError, MadxSyntaxError, MadxWarning

pytest.importorskip("cpymad.madx")

SEQ = "rs: sequence, l=10; m0: marker, at=1; endsequence;\n"

#: name -> (text, variables, {element: attributes}, sequence or line to expand
#: [, variables that neither MAD-X nor madcrab may define])
RULES = {
    # pre_split (mad_parse.c): the first comma before any `=` is dropped
    "first comma optional": (
        'qf: quadrupole l=1, k1=0.1;\nqd: quadrupole, l=1, k1=-0.1;\noption rbarc=false;\n'
        'title "A lattice";\nrs: sequence l=10; qf at=3; xf, : qd, at=6.5; endsequence;\n',
        [], {"qf": ["l", "k1"], "qd": ["l", "k1"], "xf": ["l", "k1"]}, "rs"),
    # pre_split: `:` and `=` are two tokens, `: =` is `:=` (also in make_line)
    "colon blank equal": (
        "a : = 3;\nb = a;\na = 4;\nq1: quadrupole, l : = a/4;\nd1: drift, l=1;\n"
        "ln : LINE : = (d1, q1);\nln2: line := (ln, d1);\n",
        ["a", "b"], {"q1": ["l"]}, "ln2"),
    # cmd_match (mad_cmd.c): real/int/const/shared start a declaration only
    "qualifiers as names": (
        "x = real + 1;\nINT : INSTRUMENT, L=0.5;\nreal const qc = 2;\ny = int;\n" + SEQ,
        ["x", "qc", "y"], {"int": ["l"]}, "rs"),
    # get_stmt (mad_cmd.c) and supp_lt (mad_str.c): lines are joined without a blank
    "statement over lines, number broken": (
        "q: quadrupole,\n   l=\n 1,\n k1 = 1.5e\n-3;\nab = 4;\nx = a\nb;\n" + SEQ,
        ["ab", "x"], {"q": ["l", "k1"]}, "rs"),
    # get_stmt: an incomplete last statement of a file is not read
    "incomplete last statement": (SEQ + "x = 1;\ny = 2;\nx = 3 ! no end", ["x", "y"], {},
                                  "rs"),
    "incomplete return": (SEQ + "x = 1;\nreturn", ["x"], {}, "rs"),
    # a skipped command is read to its `;`, whatever its arguments
    "skipped command free text": (
        "select, flag=twiss, pattern=MB\\.;\nset, format=28.16g;\n"
        'select, flag=twiss, column=name,s,betx; /* ; */ x = 2; ! ; \n' + SEQ,
        ["x"], {}, "rs"),
    # process (mad_eval.c): in a sequence, a sequence name wins over an element's
    "sequence before element": (
        "inner: marker;\ninner: sequence, l=2; m1: marker, at=1; endsequence;\n"
        "outer: sequence, l=10; inner, at=5; endsequence;\n", [], {}, "outer"),
    # enter_variable (mad_var.c): a constant is defined once (names differ between the
    # files: one MAD-X process reads them all)
    "constant defined once": (
        "const kc = 1;\nconst kc = 2;\nkc = 3;\nreal const kd = kc + 1;\nkd := 7;\n"
        + SEQ, ["kc", "kd"], {}, "rs"),
    # enter_variable (mad_var.c): MAD-X's predefined constants are constants too, a file
    # cannot redefine them (RHIC's file writes PI:=3.1415926535898), `true` and `false`
    # are no constants
    "predefined constants stay": (
        "PI:=3.1415926535898;\nka = pi;\ntwopi = 6;\nclight = 3e8;\nemass := 0.5e-3;\n"
        "real version = 1;\nkb = twopi + clight + emass + version + degrad + pmass;\n"
        "pq: quadrupole, l := 2*pi/3, k1 := pi/100;\n"
        + SEQ.replace("m0: marker, at=1", "pq, at=5"),
        ["ka", "kb"], {"pq": ["l", "k1"]}, "rs"),
    # enter_variable (mad_var.c): a value that is no expression is "NOT updated" (also
    # two statements fused by a missing `;`, the lines joined by get_stmt)
    "illegal expression not updated": (
        'fa = 1;\nfa = 2\nfb = 3;\nfc = 4;\nfd = 2 ** 3;\nfe = "text";\nff = (1 + 2));\n'
        "fg = 5;\n" + SEQ, ["fa", "fc", "fg"], {}, "rs", ["fb", "fd", "fe", "ff"]),
    # pro_input (mad_eval.c): no ';' outside quotes in the rest of the input buffer (it
    # ends with the first line ending in ';'): the rest is dropped
    "unclosed quote drops the buffer": (
        'ua = 1;\nub = 2\ntitle, "open;\nuc = 3;\nud = 4; title, "x"; ue = 5;\n' + SEQ,
        ["ua", "uc", "ud", "ue"], {}, "rs", ["ub"]),
    # get_stmt / supp_lt: lines are joined without a blank, also between two words that
    # would be two tokens apart (`const` / `jk = 1` defines `constjk`)
    "line break joins two words": (
        "const\njk = 1;\nja = 1\n5 + 1;\njm = 2; jn = jm\n* 3;\njp = j\nm;\n" + SEQ,
        ["constjk", "ja", "jm", "jn", "jp"], {}, "rs", ["jk"]),
    # pre_split (mad_parse.c): `a->b` is one token only without blanks; `a -> b` is the
    # token `->`, a minus in an expression, "statement not recognised" as a statement
    "arrow with blanks": (
        "aq: quadrupole, l=1, k1=0.1;\naq -> k1 = 0.2;\nax = aq -> k1;\nay = aq->k1;\n"
        "az = 1 + aq -> l;\naw = aq-> k1;\nav = aq->l + 2;\n"
        + SEQ.replace("m0: marker", "aq"),
        ["ax", "ay", "az", "av"], {"aq": ["k1", "l"]}, "rs", ["aw"]),
    # pre_split / polish_expr / polish_value (mad_parse.c, mad_eval.c): `a ->b` (a blank
    # before `->` only) is a minus with no right operand, evaluated on MAD-X's stack (an
    # operator short of operands takes 0): `x = a ->b` is `-a`; followed by an operator
    # or operand, or by a comma in a function's arguments, it is illegal ("NOT updated")
    "arrow with a blank before only": (
        "da = 3; db = 2; dq: quadrupole, l=1, k1 = da ->db;\ndx1 = da ->db;\n"
        "dx2 = 10 + 2*da ->db;\ndx3 = 1 + (da ->db);\ndx4 = (da ->db) * 2;\n"
        "dx5 = 5 - (da ->db);\ndx6 = -da ->db ;\ndx7 := da ->dq;\ndx8 = 1 ->db;\n"
        "dx9 = max(da ->db, 1);\ndy1 = da ->db * 2;\ndy2 = da ->db + 1;\nda = 4;\n"
        + SEQ.replace("m0: marker", "dq"),
        ["da", "db", "dx1", "dx2", "dx3", "dx4", "dx5", "dx6", "dx7", "dx8"],
        {"dq": ["k1"]}, "rs", ["dx9", "dy1", "dy2"]),
    # get_stmt: MAD-X's comment rules after a `/* */` (a `!` or `//` then is text, only
    # the first `/* */` of a line is removed, `/*` and `*/` found regardless of quotes,
    # a `/*` never closed drops the input buffer at the end of the file)
    "comments after a closed comment": (
        "ca = 1; /* c */ cb = 2; ! c\ncc = 3;\ncd = 4; /* c */ ce = 5; /* d */ cf = 6;\n"
        "cg = 7; /* c\n more */ ch = 8; /* e */ ci = 9;\nck = 10; ! x\n"
        'title, "a/*b"; cl = 11; /* z */ cm = 12;\ncn = 13; /* a ! b */ co = 14;\n'
        "cp = 15; /* a // b */ cq = 16;\n" + SEQ + "cr = 17;\ncs = 18; /* a ! // b */ ct = 19;",
        ["ca", "cb", "cd", "ce", "cg", "ch", "ck", "cn", "co", "cp", "cq", "cr"], {}, "rs",
        ["cc", "cf", "ci", "cl", "cm", "cs", "ct"]),
    # get_stmt + logic_expr: a `!` or `//` after a `/* */` is text; in a condition it
    # makes its comparison illegal ("illegal if construct set false"), after the `)`
    # it is nothing
    "comment mark as text in a condition": (
        "gx = 2; gq = 0; gw = 0;\n/* c */ if (gx > 1 ! y) { ga = 1; } else { ga = 2; }\n"
        "/* c */ while (gw < 3 // y) { gw = gw + 1; }\n"
        "/* c */ if (gq < 1 || gq > 5 ! y) { gb = 1; } else { gb = 2; }\n"
        "/* c */ if (gx < 1 || gx > 5 ! y) { gc = 1; } else { gc = 2; }\n"
        "/* c */ if (gx > 1 ! y && gq < 1) { gd = 1; } else { gd = 2; }\n"
        "/* c */ if (gx > 1) ! y\n{ ge = 1; } else { ge = 2; }\n" + SEQ,
        ["gx", "gq", "gw", "ga", "gb", "gc", "gd", "ge"], {}, "rs"),
    # get_stmt + make_line: in a LINE's list the mark separates two members; after the
    # list it is "statement not recognised" and the names after it are members too
    "comment mark as text in a line": (
        "la: marker; lb: marker; lc: drift, l=1;\n/* c */ l1: line=(la, lc, lb ! la, lc);\n"
        "/* c */ l2: line=(la, lc, lb) ! la, lb;\n/* c */ l3: line=(l1, lc // l2);\n",
        [], {}, "l3"),
    # logic_expr, simple_logic_expr (mad_eval.c): a comparison inside its own parentheses
    # is no simple logical expression (invalid: false); `&&`/`||` split first
    "parenthesised conditions": (
        "pa = 0; pb = 0; pc = 0; pd = 0; pe = 0;\nif ((1 < 2)) { pa = 1; } else { pa = 2; }\n"
        "if ((1 < 2) && 2 < 3) { pb = 1; } else { pb = 2; }\n"
        "if (1 < 2 && (2 < 3)) { pc = 1; } else { pc = 2; }\n"
        "if (((1 < 2) || (2 > 3))) { pd = 1; } else { pd = 2; }\n"
        "if ((1+1) < 3) { pe = 1; } else { pe = 2; }\n"
        "pn = 0; while ((pn < 3)) { pn = pn + 1; }\n"
        "pm = 0; while (pm < 3 && (1 < 2)) { pm = pm + 1; }\n" + SEQ,
        ["pa", "pb", "pc", "pd", "pe", "pn", "pm"], {}, "rs"),
    # expand_line (mad_seq.c): a LINE's tokens other than names, brackets and `n*` are
    # dropped, so `+`, `/` and blanks separate members as `,` does (ALS's file)
    "line members without commas": (
        "na: marker; nb: drift, l=1; nc: quadrupole, l=1, k1=0.1; ns: line=(na, nc);\n"
        "n1: line=(na+nb+2*nc, ,, -(nb+nc));\nn2: line=(n1 2*ns nb/nc -ns,);\n",
        [], {}, "n2"),
    # expand_line (mad_seq.c): of a LINE's tokens only those that start with a letter stay
    # (a number that is no count is dropped, no message); the simple repetition `n*` copies
    # the one token after it (`n*-x` copies the `-`: -x once; `n*m*x` copies m: x m times);
    # a bracket is inverted when the token before it is `-` (`--x` is `-x`, `-(-x)` is x)
    "line numbers and counts": (
        "lma: marker; lmb: drift, l=1; lmc: quadrupole, l=1, k1=0.1; lmd: marker;\n"
        "lms: line=(lma, lmb, lmc);\nlm1: line=(lmb, 3, lmc, 2.5 lmd, 7, -4, 2*-5);\n"
        "lm2: line=(2*-lms, lmd, 2*3*lms, --lms, -(-lms), 2*-lmc, 3*-(lmd, -(lms, lmd)));\n"
        "lm3: line=(lm1, -2*lms, 2.5*lmd, lm2);\n", [], {}, "lm3"),
    # decode_par, string case (mad_cmdpar.c): a string value ends at the next parameter
    # name, so the comma after a quoted string may be missing (`TYPE="H20"E1:=0`)
    "string value then the next argument": (
        'qa = 0.5;\nsb: sbend, l=2, angle=0.01, type="H20"e1:=0.003, fint=0.5;\n'
        "sq: quadrupole, l=1, type='D20'k1:=qa, tilt=0.1;\nqa = 0.7;\n"
        + SEQ.replace("m0: marker, at=1", "sb, at=2; sq, at=6"),
        ["qa"], {"sb": ["e1", "fint", "angle"], "sq": ["k1", "tilt"]}, "rs"),
    # enter_variable -> set_sub_variable (mad_var.c): `obj->attr := expr` stores the
    # value of expr now, as `=` does (the random stream then stays MAD-X's)
    "arrow assignment is evaluated at once": (
        "wa = 0.1; wq: quadrupole, l=1; wq->k1 := wa; wq->tilt := ranf();\n"
        "wa = 0.3; wb = ranf();\n" + SEQ.replace("m0: marker", "wq"),
        ["wa", "wb"], {"wq": ["k1", "tilt"]}, "rs"),
    # comparisons in conditions (mad_eval.c, polish_expr): <= is not <
    "comparisons": (
        "ca = 0; cb = 0; cc = 0; cd = 0;\nif (1 <= 1) { ca = 1; }\nif (2 >= 2) { cb = 1; }\n"
        "if (1 <> 1) { cc = 1; } elseif (1 == 1 && 2 < 3 || 0) { cc = 2; }\n"
        "cn = 0; while (cn <= 3) { cn = cn + 1; }\nif (cn > 4) { cd = 1; } else { cd = 2; }\n"
        + SEQ, ["ca", "cb", "cc", "cd", "cn"], {}, "rs"),
}


@pytest.fixture(scope="module")
def runner():
    r = MadxRunner()
    yield r
    if r.m is not None:
        r.m.quit()


def _read_alike(runner, path, prog: Program) -> dict:
    """Program ``prog`` written to ``path``, read by MAD-X (which must accept it) and by
    madcrab: the same variables, attributes and expansion (:func:`compare`); MAD-X's
    results."""
    path.write_text(prog.text)
    want = runner.run(str(path), prog)
    assert want is not None, "MAD-X refused the file"
    assert compare(want, madcrab_result(str(path), prog, path.parent)) == []
    return want


@pytest.mark.parametrize("name", list(RULES))
def test_rule_as_madx_reads_it(name, runner, tmp_path):
    text, variables, elements, expand, *absent = RULES[name]
    absent = absent[0] if absent else []
    prog = Program(text, variables + absent, elements, expand)
    want = _read_alike(runner, tmp_path / "rule.madx", prog)
    assert set(want["vars"]) == set(variables)  # the absent ones too: compare() checks


STRING_OVER_LINES = ('sq: quadrupole, l=1, apertype="rect\nangle", k1 = 0.2;\n'
                     'sm: marker, apertype="circ   \n\n   le", mech_sep = 3;\n'
                     'sx = 1; title, "a long\n  title"; sy = 2;\n'
                     "rs: sequence, l=10; sq, at=2; sm, at=5; endsequence;\n")


def test_string_continued_on_the_next_line(runner, tmp_path):
    """get_stmt / supp_lt (mad_cmd.c, mad_str.c): a string left open at the end of a
    line goes on on the next, the lines joined without their end blanks (``"rect`` /
    ``angle"`` is ``"rectangle"``); the statements around it are read."""
    prog = Program(STRING_OVER_LINES, ["sx", "sy"], {"sq": ["k1", "l"], "sm": ["mech_sep"]},
                   "rs")
    path = tmp_path / "strings.madx"
    _read_alike(runner, path, prog)
    apertypes = {e: runner.m.elements[e].apertype for e in ("sq", "sm")}
    assert apertypes == {"sq": "rectangle", "sm": "circle"}
    lat = madcrab.load(path)
    assert {e.name: e.extra.get("apertype", getattr(e, "apertype", None))
            for e in lat.elements if e.name in apertypes} == apertypes


#: unquoted string values of several words, each with the numbers set after it
WORDS = ('sw1: quadrupole, l=1, k1=0.1, type=high gradient;\n'
         'sw2: quadrupole, l=1, type=a b, c, tilt=0.1, k1=0.2;\n'
         'sw3: quadrupole, l=1, k1=0.1, type=Mixed Case k1=0.3;\n'
         'sw4: sextupole, l=1, type=A-b C, k2=0.5;\n'
         'sw5: quadrupole, l=1, type = x.y  z$1  2.5, k1=-0.1, tilt=0.2;\n'
         "rs: sequence, l=10; sw1, at=1; sw2, at=3; sw3, at=5; sw4, at=7; sw5, at=9;\n"
         "endsequence;\n")


def test_unquoted_words_of_a_string_value(runner, tmp_path):
    """decode_par, string case (mad_cmdpar.c): an unquoted string value of several words
    is the words joined without blanks (lower-cased, the commas between them kept), up
    to the next parameter, comma or not; madcrab read the second word as a syntax error."""
    prog = Program(WORDS, [], {"sw1": ["k1"], "sw2": ["k1", "tilt"], "sw3": ["k1"],
                               "sw4": ["k2"], "sw5": ["k1", "tilt"]}, "rs")
    path = tmp_path / "words.madx"
    _read_alike(runner, path, prog)
    names = ("sw1", "sw2", "sw3", "sw4", "sw5")
    types = {e: runner.m.elements[e].type for e in names}
    assert types["sw2"] == "ab,c"   # MAD-X's own value, for the record
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MadxWarning)
        lat = madcrab.load(path)
    assert {e.name: e.extra.get("type") for e in lat.elements if e.name in names} == types


@pytest.mark.parametrize("statement", [
    "/* c */ q2: quadrupole, l=1 ! x, k1=0.1;",
    "/* c */ q3: quadrupole, l=1, k1=0.3 // x;",
    "qa: quadrupole, l=1;\n/* c */ qa, k1 = 0.2 ! x;",
    "qb: quadrupole, l=1;\n/* c */ q5: qb, k1 = 0.2 ! x;",
    "qc: quadrupole, l=1;\nrs: sequence, l=10;\n/* c */ qc, at=2 ! x;\nendsequence;",
    "/* c */ option, echo ! x;",
])
def test_comment_mark_as_text_in_an_element_statement_stops_madx(statement, runner,
                                                                 tmp_path):
    """get_stmt + decode_par: a `!` or `//` read as text inside an element's
    definition, update or placement (or an OPTION) lands in a parameter's value: MAD-X
    5.09 stops ("illegal format near: k1"); madcrab raises MadxSyntaxError there."""
    text = statement + "\nzz = 1;\n" + SEQ
    path = tmp_path / "mark.madx"
    path.write_text(text)
    assert runner.run(str(path), Program(text, ["zz"], {}, "rs")) is None
    with pytest.raises(MadxSyntaxError, match="where MAD-X 5.09 stops"):
        madcrab.load(path)


#: el_par_value (mad_elem.c): MAD-X stops at a bend of zero length and at a marker of
#: nonzero length, when it is defined, placed in a sequence or expanded by USE; the
#: RHIC file's ``MARKER, L:=0`` and zero-length thick quadrupoles are read. name ->
#: (statements before the sequence, element placed, statements after it, whether MAD-X
#: stops, what madcrab's error names)
LENGTH_RULES = {
    "bend without length": ("b: sbend, angle=0.1;", "b", "", True, "bend with zero length: b"),
    "class of zero length": ("mb: sbend;\nb: mb, l=2, angle=0.1;", "b", "", True,
                             "bend with zero length: mb"),
    "length set to 0 before the sequence": ("ll := 1;\nb: sbend, l:=ll, angle=0.1;\nll = 0;",
                                            "b", "", True, "bend with zero length: b"),
    "length set to 0 after the sequence": ("ll := 1;\nb: rbend, l:=ll, angle=0.1;", "b",
                                           "ll = 0;", True, "bend with zero length: b"),
    "marker given a length": ("mk: marker;\nmk, l=0.2;", "mk", "", True,
                              "marker with nonzero length: mk"),
    "marker of a tiny length": ("mk: marker, l=1e-30;", "mk", "", True,
                                "marker with nonzero length: mk"),
    "marker length through ->": ("mk: marker;\nmk->l = 0.3;", "mk", "", True,
                                 "marker with nonzero length: mk"),
    "marker l := 0": ("ll := 0;\nmk: marker, l:=ll;", "mk", "", False, None),
    "bend of a tiny length": ("b: sbend, l=1e-30, angle=0;", "b", "", False, None),
    "zero-length thick quadrupole": ("lm := 0;\nq: quadrupole, l:=lm, k1:=0.2, k1s:=0.1;",
                                     "q", "", False, None),
}
LENGTH_QUICK = ("length set to 0 after the sequence", "marker l := 0")


@pytest.mark.parametrize("case", [c if c in LENGTH_QUICK else
                                  pytest.param(c, marks=pytest.mark.slow)
                                  for c in LENGTH_RULES])
def test_bend_and_marker_lengths_as_madx_checks_them(case, runner, tmp_path):
    """Oracle: MAD-X 5.09 stops on the file, or reads it (and then its expanded
    sequence equals madcrab's); madcrab raises MadxElementError where MAD-X stops
    (it built a bend without length and a marker with one)."""
    before, element, after, stops, message = LENGTH_RULES[case]
    text = (f"{before}\nrs: sequence, l=10;\n{element}, at=5;\nendsequence;\n{after}\n")
    path = tmp_path / "lengths.madx"
    path.write_text(text)
    want = runner.run(str(path), Program(text, [], {}, "rs"))
    assert (want is None) == stops
    if stops:
        with pytest.raises(MadxElementError, match=message):
            madcrab.load(path)
    else:
        got = madcrab_result(str(path), Program(text, [], {}, "rs"), tmp_path)
        assert compare(want, got) == []


# --------------------------------------------------------------------- messages
def test_missing_comma_is_not_called_a_missing_semicolon():
    with pytest.raises(MadxSyntaxError, match="missing ','"):
        madcrab.loads("qf: quadrupole, l=1 k1=0.1;")
    with pytest.raises(MadxSyntaxError, match="missing ';'"):
        madcrab.loads("q1: quadrupole, l=1 q2: quadrupole, l=2;")


def test_binary_file_is_not_a_text_file(tmp_path):
    p = tmp_path / "b.madx"
    p.write_bytes(bytes(range(256)) * 4)
    with pytest.raises(MadxSyntaxError) as info:
        madcrab.load(p)
    assert "not a text file" in str(info.value)
    assert len(str(info.value)) < 200  # the binary is not echoed


def test_empty_file_is_named(tmp_path):
    p = tmp_path / "empty.madx"
    p.write_text("")
    with pytest.warns(MadxWarning, match="empty.madx is empty"), \
            pytest.raises(madcrab.MadxError, match="empty.madx"):
        madcrab.load(p)


def test_no_beam_names_madx_default():
    with pytest.warns(MadxWarning, match="positron, energy=1 GeV"):
        madcrab.loads(SEQ)


def test_table_value_warning_names_the_reader():
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        madcrab.loads("beam; x = table(twiss, ip1, betx); q: quadrupole, l=1, "
                      "k1 := bsave->betx;\n" + SEQ.replace("m0: marker", "q"))
    text = "\n".join(str(w.message) for w in rec)
    assert "table()" in text and "read by x" in text
    assert "bsave->betx" in text and "read by q->k1" in text
