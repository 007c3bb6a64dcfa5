"""The MAD-X front end: grammar/madx.lark + madcrab.madx.parser.

Oracles: hand-written ASTs from the MAD-X syntax (MAD-X user guide conventions), live
MAD-X (cpymad) for the value of number literals and operator precedence, the real corpus
files (every one must parse), and lark itself: the fast front end must give exactly what
a plain ``Lark.parse`` of the same grammar gives.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import pytest

from madcrab.errors import MadxError, MadxFileError, MadxSyntaxError
from madcrab.madx import parser as P
from madcrab.madx.ast import (
    Arg,
    Array,
    Assign,
    Attr,
    AttrAssign,
    BinOp,
    Call,
    Command,
    If,
    Ignored,
    LineDef,
    LineItem,
    MacroCall,
    MacroDef,
    Neg,
    Var,
    While,
)
from madcrab.madx.parser import parse, parse_file

CORPUS = Path(__file__).parent / "data" / "madx-corpus" / "files"
CORPUS_FILES = sorted(p for p in CORPUS.rglob("*") if p.is_file())
LHC_SEQ = CORPUS / "xt_lhc_2024/test_data/lhc_2024/lhc.seq"
HLLHC_SEQ = CORPUS / "xt_hllhc15_crab/test_data/hllhc15_thick/lhc.seq"
BIG = {LHC_SEQ, HLLHC_SEQ}


def nopos(x):
    """A copy of a statement / expression tree with every ``pos`` (and body_pos) None."""
    if isinstance(x, list):
        return [nopos(v) for v in x]
    if isinstance(x, tuple):
        return tuple(nopos(v) for v in x)
    if dataclasses.is_dataclass(x):
        changes = {}
        for f in dataclasses.fields(x):
            v = getattr(x, f.name)
            changes[f.name] = None if f.name in ("pos", "body_pos") else nopos(v)
        return type(x)(**changes)
    return x


def one(text):
    statements = nopos(parse(text))
    assert len(statements) == 1, statements
    return statements[0]


def expr(text):
    """The expression of ``x = <text>;``."""
    st = one(f"x = {text};")
    assert isinstance(st, Assign)
    return st.value


def V(name):
    return Var(name)


def A(name, value, deferred=False, text=None):
    return Arg(name, value, deferred, text)


# --------------------------------------------------------------------------- lexical
def test_comments_of_three_kinds_and_statements_across_lines():
    text = """
    ! a comment; with a semicolon
    a = 1; // another; one
    /* a block
       comment; over lines */ b
      = 2 ;
    """
    assert nopos(parse(text)) == [Assign("a", 1.0, False), Assign("b", 2.0, False)]


def test_names_and_keywords_are_case_insensitive_strings_keep_case():
    st = one('QF.A1: QUADRUPOLE, L=1, Apertype="Circle";')
    assert st == Command("qf.a1", "quadrupole",
                         [A("l", 1.0, text="1"), A("apertype", "Circle", text="Circle")])
    assert one("IF (A > 1) { B = 2; }") == If([(BinOp(">", V("a"), 1.0),
                                                 [Assign("b", 2.0, False)])])


@pytest.mark.parametrize("name", ["$start", "mb.a8r1.b1", "_x", "a$b", "e.ds.r5.b1",
                                  ".x", "beam%lhcb1"])
def test_names_with_dots_dollars_and_percent(name):
    assert expr(name) == V(name)


def test_ampersand_continuation_is_accepted():
    assert expr("1 + &\n 2") == BinOp("+", 1.0, 2.0)


def test_single_and_double_quoted_strings():
    assert one("system, 'ls -l';") == Command(None, "system", [A(None, "ls -l", text="ls -l")])
    assert expr('f("A b")') == Call("f", ["A b"])
    # a string is not an expression MAD-X assigns (enter_variable): "NOT updated"
    assert "NOT updated" in one('x = "A b";').message


# -------------------------------------------------------------------------- numbers
NUMBERS = ["1", "1.", ".5", "2.5e3", "1e-3", "1E+2", "1.d-3", "1.0D0", "7.25e-05"]


@pytest.mark.parametrize("text", NUMBERS)
def test_number_literals_are_floats(text):
    v = expr(text)
    assert type(v) is float
    assert v == float(text.lower().replace("d", "e"))


def _value(e, env):
    """Evaluate a tree of numbers, variables and + - * / ^ (test helper)."""
    if type(e) is float:
        return e
    if isinstance(e, Var):
        return env[e.name]
    if isinstance(e, Neg):
        return -_value(e.operand, env)
    ops = {"+": float.__add__, "-": float.__sub__, "*": float.__mul__,
           "/": float.__truediv__, "^": float.__pow__}
    return ops[e.op](float(_value(e.left, env)), float(_value(e.right, env)))


PRECEDENCE = ["-2^2", "2^3^2", "10/2/5", "2-3-4", "2*3+4*5", "-(2+3)*4", "-a*b+a",
              "1.d-3*4", ".5e1-1", "1.5e\n-3", "a^(-1)*b",
              "(a+b)/(a-b)/2", "+a-b", "2^(-1)", "-a^b^2"]
# MAD-X refuses a sign after an operator ("illegal expression"): so does madcrab.
REJECTED = ["2^-1", "2+-3", "+2*-3", "a*-b", "a*-b^2", "a--b"]


def test_values_and_precedence_agree_with_madx(tmp_path):
    """Oracle: live MAD-X evaluates the same expressions, read from a file as madcrab reads
    files (MAD-X joins the lines of a file: ``1.5e`` / ``-3`` is 0.0015)."""
    cpymad = pytest.importorskip("cpymad.madx")
    m = cpymad.Madx(stdout=False)
    try:
        m.input("a = 3; b = 5;")
        env = {"a": 3.0, "b": 5.0}
        for i, text in enumerate(PRECEDENCE):
            path = tmp_path / f"r{i}.madx"
            path.write_text(f"r{i} = {text};\n")
            m.call(file=str(path))
            want = m.globals[f"r{i}"]
            got = _value(expr(text), env)
            assert math.isclose(got, want, rel_tol=1e-15), (text, got, want)
        for i, text in enumerate(REJECTED):
            m.input(f"bad{i} = {text};")
            assert f"bad{i}" not in m.globals, text
            # MAD-X: "illegal expression, expression NOT updated" (enter_variable)
            (st,) = parse(f"bad{i} = {text};")
            assert isinstance(st, Ignored) and "NOT updated" in st.message, text
            with pytest.raises(MadxSyntaxError):
                parse(f"q: marker, at = {text};")
    finally:
        m.quit()


# ------------------------------------------------------------------------ expressions
def test_expression_trees():
    assert expr("a + b*c^2") == BinOp("+", V("a"), BinOp("*", V("b"), BinOp("^", V("c"), 2.0)))
    assert expr("-a^2") == Neg(BinOp("^", V("a"), 2.0))
    assert expr("+a") == V("a")
    assert expr("-3") == -3.0
    assert expr("sqrt(x)/2") == BinOp("/", Call("sqrt", [V("x")]), 2.0)
    assert expr("table(twiss, ip1, betx)") == Call("table", [V("twiss"), V("ip1"), V("betx")])
    assert expr("ranf()") == Call("ranf", [])
    assert expr("qf->k1 * 2") == BinOp("*", Attr("qf", "k1"), 2.0)
    assert expr("beam%lhcb1->energy") == Attr("beam%lhcb1", "energy")
    assert expr("{0, k1l, -a}") == Array([0.0, V("k1l"), Neg(V("a"))])
    assert expr("2^3^2") == BinOp("^", BinOp("^", 2.0, 3.0), 2.0)
    assert expr("-a*b") == Neg(BinOp("*", V("a"), V("b")))
    assert expr("{}") == Array([])


def test_conditions():
    c = one("if (a < 1 && b >= 2 || c <> d) { x = 1; }").branches[0][0]
    assert c == BinOp("||", BinOp("&&", BinOp("<", V("a"), 1.0), BinOp(">=", V("b"), 2.0)),
                      BinOp("<>", V("c"), V("d")))
    for op in ["<", ">", "<=", ">=", "==", "<>"]:
        assert one(f"while (a {op} 2) {{ a = a + 1; }}").cond == BinOp(op, V("a"), 2.0)


# ------------------------------------------------------------------------- statements
def test_assignments_and_qualifiers():
    assert one("a = 1;") == Assign("a", 1.0, False)
    assert one("a := b;") == Assign("a", V("b"), True)
    assert one("const a = 2;") == Assign("a", 2.0, False, ("const",))
    assert one("REAL CONST a = 2;") == Assign("a", 2.0, False, ("real", "const"))
    assert one("int n = 3;") == Assign("n", 3.0, False, ("int",))
    assert one("shared b := a;") == Assign("b", V("a"), True, ("shared",))


def test_attribute_assignment():
    assert one("qf->k1 := kqf;") == AttrAssign("qf", "k1", V("kqf"), True)
    assert one("BEAM%LHCB1->ENERGY = 450;") == AttrAssign("beam%lhcb1", "energy", 450.0, False)


def test_element_definition_inheritance_update_and_placement():
    assert one("qf: quadrupole, l=1, k1:=kqf;") == Command(
        "qf", "quadrupole", [A("l", 1.0, text="1"), A("k1", V("kqf"), True, "kqf")])
    assert one("qf1: qf, k1:=kqf1;") == Command("qf1", "qf",
                                                [A("k1", V("kqf1"), True, "kqf1")])
    assert one("qf, k1=0.2;") == Command(None, "qf", [A("k1", 0.2, text="0.2")])
    assert one("mq.1: mq, at = 1.5 + d, from = ip1;") == Command(
        "mq.1", "mq", [A("at", BinOp("+", 1.5, V("d")), text="1.5 + d"),
                       A("from", V("ip1"), text="ip1")])
    assert one("m: marker;") == Command("m", "marker", [])
    assert one("endsequence;") == Command(None, "endsequence", [])
    assert one("shared qd: quadrupole;") == Command("qd", "quadrupole", [], ("shared",))
    assert one("qd: shared quadrupole;") == Command("qd", "quadrupole", [], ("shared",))


def test_commands_flags_and_positional_values():
    assert one("twiss, chrom, -rbarc;") == Command(
        None, "twiss", [A("chrom", True, text="chrom"), A("rbarc", False, text="-rbarc")])
    assert one("value, a+b, c;") == Command(
        None, "value", [A(None, BinOp("+", V("a"), V("b")), text="a+b"), A("c", True, text="c")])
    assert one("return;") == Command(None, "return", [])
    assert one("stop;") == Command(None, "stop", [])
    assert one("exit;") == Command(None, "exit", [])
    assert one('system, "rm -rf x";') == Command(None, "system",
                                                 [A(None, "rm -rf x", text="rm -rf x")])
    # MAD-X accepts an empty argument
    assert one("q: quadrupole, l=1,, k1=2;") == Command(
        "q", "quadrupole", [A("l", 1.0, text="1"), A("k1", 2.0, text="2")])


def test_argument_values_that_are_not_expressions_keep_their_text():
    st = one('call, file="Dir/X.madx";')
    assert st.args == [A("file", "Dir/X.madx", text="Dir/X.madx")]
    assert one("call, file=lhc.seq;").args == [A("file", V("lhc.seq"), text="lhc.seq")]
    assert one("use, sequence=lhcb1, range=#s/#e;").args[1] == A(
        "range", BinOp("/", V("#s"), V("#e")), text="#s/#e")
    assert one("twiss, range=IP1/IP5;").args[0] == A(
        "range", BinOp("/", V("ip1"), V("ip5")), text="IP1/IP5")
    assert one(r'select, flag=error, pattern="^MB\.";').args[1] == A(
        "pattern", r"^MB\.", text=r"^MB\.")
    assert one("select, flag=seqedit, class=quadrupole;").args[1] == A(
        "class", V("quadrupole"), text="quadrupole")
    st = one("select, flag=twiss, column=name, s, betx, range=#s/#e;")
    assert st.args[1] == A("column", ["name", "s", "betx"], text="name,s,betx")
    assert st.args[2].name == "range"
    assert one("twiss, deltap=-0.001:0.001:0.0005;").args[0] == A(
        "deltap", None, text="-0.001:0.001:0.0005")
    assert one("constraint, expr= a = b;").args[0] == A("expr", None, text="a = b")
    # comments inside a value's text are dropped
    assert one("q: quadrupole, l=1 ! one metre\n ;").args[0].text == "1"


def test_argument_text_cut_when_read_pickles_and_compares_as_text():
    """The front end keeps an argument's text as its span of the file until it is read
    (Arg.written): read, pickled (the parse cache) or copied, it is the text as written,
    and the pickle does not carry the file."""
    import copy
    import pickle

    filler = "! " + "x" * 100_000 + "\n"
    st = parse(filler + "q: quadrupole, l = 2*a /* two a */, k1 := -kq & \n , at=3;")[0]
    lazy = st.args[0]
    assert type(lazy.written) is tuple  # not cut yet
    restored = pickle.loads(pickle.dumps(st))
    assert len(pickle.dumps(st)) < 2000
    assert restored.args[0].written == "2*a" and restored == st
    assert copy.deepcopy(st) == st and copy.copy(lazy) == lazy
    assert [a.text for a in st.args] == ["2*a", "-kq", "3"]
    assert lazy.written == "2*a"  # cut once
    assert "text='2*a'" in repr(lazy)
    assert lazy == Arg("l", lazy.value, False, "2*a", lazy.pos)
    assert lazy != Arg("l", lazy.value, False, "2 * a", lazy.pos)


def test_line_definitions():
    st = one("l1: line = (a, 2*b, -c, (d, e), f(x), 3*(g, -h), -2*i);")
    assert st == LineDef("l1", (), [
        LineItem("a"),
        LineItem("b", repeat=2),
        LineItem("c", reflect=True),
        LineItem(None, items=[LineItem("d"), LineItem("e")]),
        LineItem("f", args=[LineItem("x")]),
        LineItem(None, items=[LineItem("g"), LineItem("h", reflect=True)], repeat=3),
        LineItem("i", repeat=2, reflect=True),
    ])
    assert one("cell(p1, P2): LINE = (p1, d, P2);") == LineDef(
        "cell", ("p1", "p2"), [LineItem("p1"), LineItem("d"), LineItem("p2")])


def test_if_elseif_else_and_while():
    st = one("if (a == 1) { b = 1; } elseif (a > 1) { b = 2; c = 3 } else { b = 0; };")
    assert st == If([
        (BinOp("==", V("a"), 1.0), [Assign("b", 1.0, False)]),
        (BinOp(">", V("a"), 1.0), [Assign("b", 2.0, False), Assign("c", 3.0, False)]),
        (None, [Assign("b", 0.0, False)]),
    ])
    st = one("while (n < 3) { n = n + 1; value, n; }")
    assert st == While(BinOp("<", V("n"), 3.0), [
        Assign("n", BinOp("+", V("n"), 1.0), False),
        Command(None, "value", [A("n", True, text="n")])])
    # nested blocks and the LHC's first statement
    st = one("if (version>=50401){option,-rbarc;};")
    assert st == If([(BinOp(">=", V("version"), 50401.0),
                      [Command(None, "option", [A("rbarc", False, text="-rbarc")])])])


def test_macro_definitions_keep_the_exact_body():
    body = "\n  use, sequence=lhcBIM; { nested; } ! }\n  twiss, file=\"{x}\";\n"
    st = one(f"select(NIR, BIM): macro = {{{body}}};")
    # MAD-X stores the body as get_stmt read it: without its comments
    assert st == MacroDef("select", ("nir", "bim"), body.replace("! }", "   "))
    assert one("m: MACRO { a = 1; }") == MacroDef("m", (), " a = 1; ")


def test_only_macro_definitions_are_taken_as_raw_text():
    assert one("my.macro = {1, 2};") == Assign("my.macro", Array([1.0, 2.0]), False)
    assert one("x: /* c */ macro = {};") == MacroDef("x", (), "")
    assert one('t: macro = { s = "}"; }') == MacroDef("t", (), ' s = "}"; ')


def test_macro_definition_positions():
    st = parse("\n  mk(x): macro = {\n a;}", "f.madx")[0]
    assert st.pos == ("f.madx", 2, 3)
    assert st.body_pos == ("f.madx", 2, 19)


def test_macro_calls():
    assert one("exec, mk(IR5, $sec1, 1.5);") == MacroCall("mk", ["IR5", "$sec1", "1.5"])
    assert one("exec mk;") == MacroCall("mk", [])
    assert one("EXEC, Mk();") == MacroCall("mk", [])


# -------------------------------------------------------------------------- positions
def test_positions_of_statements_and_names():
    text = "a = 1;\n  qf: quadrupole,\n    k1 := kqf * sqrt(b->l);\n"
    a, qf = parse(text, "lat.madx")
    assert a.pos == ("lat.madx", 1, 1)
    assert qf.pos == ("lat.madx", 2, 3)
    k1 = qf.args[0]
    assert k1.pos == ("lat.madx", 3, 5)
    assert k1.value.left.pos == ("lat.madx", 3, 11)  # kqf
    assert k1.value.right.pos == ("lat.madx", 3, 17)  # sqrt
    assert k1.value.right.args[0].pos == ("lat.madx", 3, 22)  # b->l
    assert parse("\tx = y;", "t")[0].value.pos == ("t", 1, 6)


# ------------------------------------------------------------------------------ errors
BAD = [
    # (text, line, column, words in the message)
    # (an assignment whose value is no expression is MAD-X's "NOT updated", a warning:
    # test_madx_rules.py; an unclosed comment or quote drops input: ditto)
    ("a = 1;\nq: marker, at = (2 + 3;\n", 2, 23, ["')'", "unbalanced"]),
    ("q: marker, at = (2 + 3));\n", 1, 24, ["')'", "no matching"]),
    ("q1: quadrupole, l=1 q2: quadrupole, l=2;\n", 1, 21, ["'q2'", "missing ';'"]),
    # (a string closed on a later line is one string, as MAD-X reads it)
    ('call, file="abc\nd\n', 1, 12, ["unclosed string"]),
    ("q: marker, at = 1 @ 2;\n", 1, 19, ["unexpected character '@'"]),
    ("if (a > 1) {\n b = 2;\n", 1, 12, ["unclosed '{'"]),
    ("m: macro = {\n b = 2;\n", 1, 12, ["unclosed '{'", "macro"]),
    ("a = 1", 1, 5, ["missing ';'"]),
    ("s: sequence, l=10;\n q1: quadrupole, at=;\n", 2, 21, ["';'", "expression"]),
    ("l: line = (a, b;\n", 1, 16, ["';'", "')'"]),
    ("q: marker, at = 2 ** 3;\n", 1, 20, ["'*'", "expression"]),
]


@pytest.mark.parametrize("text,line,column,words", BAD)
@pytest.mark.parametrize("engine", ["fast", "lark"])
def test_malformed_input_gives_a_syntax_error_at_the_right_place(text, line, column, words,
                                                                  engine):
    with pytest.raises(MadxSyntaxError) as info:
        P._parse(text, "bad.madx", engine)
    err = info.value
    assert (err.file, err.line, err.column) == ("bad.madx", line, column)
    message = str(err)
    for w in words:
        assert w in message, message
    # the source line and a caret under the column
    src_line = text.split("\n")[line - 1]
    lines = message.split("\n")
    assert lines[1].strip() == src_line.strip()
    assert lines[2].index("^") - lines[1].index(src_line.strip()[:1]) == \
        column - 1 - (len(src_line) - len(src_line.lstrip()))
    assert "Token" not in message and "__ANON" not in message  # no lark internals


def test_error_messages_are_in_madx_terms():
    with pytest.raises(MadxSyntaxError) as info:
        parse("q: quadrupole, l=1 2;")
    assert "found the number 2 where an operator, ';', ',', '=' or ':' was expected" \
        in str(info.value)


def test_non_text_input_and_missing_file():
    with pytest.raises(MadxSyntaxError):
        parse(None)  # type: ignore[arg-type]
    with pytest.raises(MadxFileError):
        parse_file(CORPUS / "no_such_file.madx")
    assert issubclass(MadxSyntaxError, MadxError)


# ----------------------------------------------------------------------------- corpus
@pytest.mark.parametrize("path", [pytest.param(p, marks=pytest.mark.slow) if p in BIG else p
                                  for p in CORPUS_FILES], ids=lambda p: p.name)
def test_every_corpus_file_parses(path):
    statements = parse_file(path)
    assert statements
    assert all(getattr(s, "pos", None) and s.pos[0] == str(path) for s in statements)


def _statement_boundary_slice(text, size):
    """The first ``size`` characters or so of ``text``, cut after a line ending in ';'."""
    cut = text.find(";\n", size)
    return text if cut < 0 else text[:cut + 2]


#: files above this size [bytes] are compared in the slow suite only (each takes ~1 s)
QUICK_SIZE = 200_000


@pytest.mark.parametrize("path", [
    pytest.param(p, marks=pytest.mark.slow) if p.stat().st_size > QUICK_SIZE else p
    for p in CORPUS_FILES], ids=lambda p: p.name)
def test_fast_front_end_equals_plain_lark(path):
    """Oracle: lark's own ``Lark.parse`` with the same grammar and transformer."""
    text = path.read_text()
    if path in BIG:  # the full comparison is test_fast_equals_lark_on_the_lhc (slow)
        text = _statement_boundary_slice(text, 250_000)
    assert P._parse(text, str(path), "fast") == P._parse(text, str(path), "lark")


@pytest.mark.slow
def test_fast_equals_lark_on_the_lhc():
    text = LHC_SEQ.read_text()
    assert P._parse(text, "lhc.seq", "fast") == P._parse(text, "lhc.seq", "lark")


def test_corpus_constructs_seen_by_the_interpreter():
    """What the LHC sequence file starts with, and what its placements look like."""
    statements = parse_file(LHC_SEQ)
    first = nopos(statements[0])
    assert first == If([(BinOp(">=", V("version"), 50401.0),
                         [Command(None, "option", [A("rbarc", False, text="-rbarc")])])])
    placements = [s for s in statements if isinstance(s, Command) and s.label == "mb.a8r1.b1"]
    assert len(placements) == 1
    names = [a.name for a in placements[0].args]
    assert names[0] == "at" and "from" in names


def test_grammar_file_is_found():
    assert P.grammar_path().is_file()
    assert P.grammar_path().name == "madx.lark"


def _automaton(lark_parser) -> tuple:
    """lark's LALR automaton with its states numbered in a canonical order (breadth
    first from the start state, tokens sorted): lark numbers them differently in every
    process. Each state: its actions, (token, "shift", state) or (token, "reduce",
    rule); and the terminals with their patterns and priorities."""
    table = lark_parser.parser.parser.parser.parse_table
    number = {table.start_states["start"]: 0}
    order = [table.start_states["start"]]
    states = []
    for state in order:
        actions = []
        for token, (action, arg) in sorted(table.states[state].items()):
            if action.name == "Shift":
                if arg not in number:
                    number[arg] = len(order)
                    order.append(arg)
                actions.append((token, "shift", number[arg]))
            else:
                actions.append((token, "reduce", str(arg), arg.options.keep_all_tokens,
                                arg.options.expand1, arg.alias))
        states.append(tuple(actions))
    terminals = sorted((t.name, t.pattern.type, t.pattern.value, tuple(sorted(t.pattern.flags)),
                        t.priority)
                       for t in lark_parser.terminals)
    return (tuple(states), number[table.end_states["start"]], tuple(terminals),
            sorted(lark_parser.lexer_conf.ignore))


def test_shipped_lalr_tables_are_the_grammars():
    """Oracle: lark computing the tables of the grammar now. The process reads the
    shipped ones (``madx_lalr.pickle``) when their key is this grammar's; they must be
    the same automaton."""
    import io
    import pickle

    from lark import Lark

    grammar = P.grammar_path().read_text()
    shipped = pickle.loads(P.tables_path().read_bytes())
    assert shipped["key"] == P._tables_key(grammar), (
        "grammar/madx_lalr.pickle is not the grammar's: run python -c \"from "
        "madcrab.madx.parser import write_lalr_tables as w; w()\"")
    read = Lark.__new__(Lark)._load(io.BytesIO(shipped["lark"]))
    computed = Lark(grammar, **P._LARK_OPTIONS)
    assert _automaton(read) == _automaton(computed)
    # and the front end is made from them, not from a fallback
    assert P._lark_parser(grammar, P._ToAst()).source_path == "<deserialized>"


def test_empty_and_comment_only_texts():
    assert parse("") == []
    assert parse("  ! nothing\n/* at all */\n// here\n;;") == []
    # MAD-X (get_stmt) keeps a `//` after a `/* */` on the same line as text
    (st,) = parse("/* at all */ // here\n;;")
    assert isinstance(st, Ignored) and "not recognised" in st.message


def test_windows_line_endings():
    a, b = parse("a = 1;\r\nb = 2;\r\n", "w")
    assert b.pos == ("w", 2, 1)


def test_garbage_characters_give_syntax_errors():
    for text in ["a = 1;\x00", "q: quadrupole, l=1 € 2;", "\\", "q: marker, at=1.2.3;", "`"]:
        with pytest.raises(MadxSyntaxError):
            parse(text)


def test_collector_state_is_restored():
    import gc
    assert gc.isenabled()
    parse("a = 1;")
    assert gc.isenabled()
    with pytest.raises(MadxSyntaxError):
        parse("q: marker, at = ;")
    assert gc.isenabled()


def _macro_bodies(path):
    return {s.name: s for s in parse_file(path) if isinstance(s, MacroDef)}


def test_hllhc_macro_bodies():
    """The macros the HL-LHC recipe executes parse; the others parse or raise a
    MadxSyntaxError at the right file (free-text plot titles, ``set, format=28.16g``)."""
    d = CORPUS / "xt_hllhc15_crab/test_data/hllhc15_thick"
    macros = {}
    for name in ["macro.madx", "hllhc_sequence.madx"]:
        macros.update(_macro_bodies(d / name))
    executed = ["install_ir15_cmn", "install_ir15_b12", "newel_ir15_b12", "crab_install",
                "crab_make_tkicker", "crab_remove", "crab_make_cc", "crab_install_cc",
                "install_mbh", "enable_sext", "disable_sext"]
    for name in executed:
        parse(macros[name].body, macros[name].pos[0])
    failures = 0
    for m in macros.values():
        try:
            parse(m.body, m.pos[0])
        except MadxSyntaxError as err:
            failures += 1
            assert err.file == m.pos[0]
    assert failures <= 14
