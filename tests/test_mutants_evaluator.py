"""MAD-X expressions against independent oracles, fast enough for mutation testing.

The MAD-X comparisons (``tests/test_load.py``, the parser's differential tests) are the
reference; these tests need no MAD-X session and check what a mistake in
``madcrab/madx/evaluator.py`` would change:

- the symbolic constants against CODATA (``scipy.constants``), not against the table
  they are typed in;
- the functions against Python's ``math`` on random arguments;
- random arithmetic expressions (fully parenthesised, so precedence does not enter)
  against Python's own arithmetic; MAD-X's precedence of ``^`` and unary minus by the
  answers of MAD-X 5.09 itself (``-2^2 = -4``; ``2^3^2 = 64``: MAD-X takes ``^`` left to
  right), which test_load.py also compares with a live MAD-X;
- every comparison operator in ``if`` and ``while`` conditions, on equal, smaller and
  larger operands (``<=`` taken as ``<`` changes ``if (1 <= 1)``).
"""

from __future__ import annotations

import math
import operator
import warnings

import pytest
import scipy.constants as sc
from hypothesis import given, settings
from hypothesis import strategies as st

import madcrab
from madcrab.errors import MadxWarning


def value(expr: str, pre: str = "") -> float:
    """``zz = expr;`` evaluated by madcrab."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MadxWarning)
        lat = madcrab.loads(f"{pre}\nzz = {expr};\ns: sequence, l=1;\nendsequence;\n")
    return lat.vars["zz"]


GEV = 1e-9 / sc.e   # J -> GeV


def _mc2(name: str) -> float:
    return sc.physical_constants[name][0] * sc.c ** 2 * GEV


#: MAD-X's constants from CODATA (MAD-X 5.09 uses CODATA 2018; 2022 moved the masses by
#: < 2e-9 relative, so 1e-8 tells a mistake from a CODATA revision).
CODATA = {
    "pi": math.pi, "twopi": 2 * math.pi, "degrad": 180 / math.pi, "raddeg": math.pi / 180,
    "e": math.e, "amu0": 4e-7 * math.pi, "clight": sc.c, "qelect": sc.e,
    "hbar": sc.hbar / sc.e * 1e-9,                                  # GeV s
    "emass": _mc2("electron mass"), "pmass": _mc2("proton mass"),
    "nmass": _mc2("neutron mass"), "mumass": _mc2("muon mass"),
    "umass": _mc2("atomic mass constant"),
    "erad": sc.physical_constants["classical electron radius"][0],
    "prad": sc.physical_constants["classical electron radius"][0]
    * sc.physical_constants["electron mass"][0] / sc.physical_constants["proton mass"][0],
    "true": 1.0, "false": 0.0,
}


@pytest.mark.parametrize("name", sorted(CODATA))
def test_constants_are_codata(name):
    assert value(name) == pytest.approx(CODATA[name], rel=1e-8, abs=0)


ARGS = st.floats(-3, 3, allow_nan=False).filter(lambda x: abs(x - round(x)) > 1e-6)
POSITIVE = st.floats(1e-3, 50, allow_nan=False)

FUNCTIONS_1 = {
    "exp": math.exp, "sin": math.sin, "cos": math.cos, "tan": math.tan, "atan": math.atan,
    "sinh": math.sinh, "cosh": math.cosh, "tanh": math.tanh, "asinh": math.asinh,
    "abs": abs, "erf": math.erf, "erfc": math.erfc, "floor": math.floor,
    "ceil": math.ceil, "trunc": math.trunc,
    "frac": lambda x: math.fmod(x, 1.0), "sinc": lambda x: math.sin(x) / x,
}
FUNCTIONS_POS = {"sqrt": math.sqrt, "log": math.log, "log10": math.log10,
                 "acosh": lambda x: math.acosh(1 + x)}


@settings(max_examples=15, deadline=None)
@given(x=ARGS)
def test_functions_match_math(x):
    for name, f in FUNCTIONS_1.items():
        assert value(f"{name}({x!r})") == pytest.approx(f(x), rel=1e-14, abs=1e-300), name
    assert value(f"asin({x / 4!r})") == pytest.approx(math.asin(x / 4), rel=1e-14)
    assert value(f"acos({x / 4!r})") == pytest.approx(math.acos(x / 4), rel=1e-14)
    assert value(f"atanh({x / 4!r})") == pytest.approx(math.atanh(x / 4), rel=1e-14)
    assert value(f"atan2({x!r}, 0.7)") == pytest.approx(math.atan2(x, 0.7), rel=1e-14)
    assert value(f"max({x!r}, 0.5)") == max(x, 0.5)
    assert value(f"min({x!r}, 0.5)") == min(x, 0.5)
    assert value(f"mod({x!r}, 0.7)") == pytest.approx(math.fmod(x, 0.7), rel=1e-12)


@settings(max_examples=15, deadline=None)
@given(x=POSITIVE)
def test_functions_of_positive_arguments_match_math(x):
    for name, f in FUNCTIONS_POS.items():
        arg = 1 + x if name == "acosh" else x
        assert value(f"{name}({arg!r})") == pytest.approx(f(x), rel=1e-14), name


def test_functions_at_the_edges():
    """``sinc(0) = 1``; log and sqrt outside their domain as C's libm in MAD-X."""
    assert value("sinc(0)") == 1.0
    assert value("log(0)") == -math.inf and value("log10(0)") == -math.inf
    assert math.isnan(value("log(-1)")) and math.isnan(value("log10(-1)"))
    assert math.isnan(value("sqrt(-1)"))
    assert value("sqrt(0)") == 0.0


@st.composite
def arithmetic(draw, depth: int = 0):
    """``(madx_text, python_value)`` of a random fully parenthesised expression."""
    if depth >= 3 or draw(st.booleans()):
        v = draw(st.floats(-9, 9, allow_nan=False).map(lambda f: round(f, 3)))
        return (f"({v!r})", v)
    a_text, a = draw(arithmetic(depth + 1))
    b_text, b = draw(arithmetic(depth + 1))
    op = draw(st.sampled_from("+-*/"))
    if op == "/" and abs(b) < 1e-3:
        op = "*"
    py = {"+": operator.add, "-": operator.sub, "*": operator.mul, "/": operator.truediv}
    return (f"({a_text} {op} {b_text})", py[op](a, b))


@settings(max_examples=30, deadline=None)
@given(arithmetic())
def test_arithmetic_matches_python(case):
    text, want = case
    assert value(text) == pytest.approx(want, rel=1e-12, abs=1e-12)


def test_precedence_as_madx():
    """MAD-X 5.09's own answers (read from cpymad; test_load.py compares live)."""
    assert value("2^3^2") == 64.0
    assert value("-2^2") == -4.0
    assert value("2*3^2") == 18.0
    assert value("1 + 2*3 - 4/2") == 5.0
    assert value("3 - (-2)") == 5.0
    assert value("-(-3)") == 3.0
    assert value("4*(-1)") == -4.0


OPS = {"<": operator.lt, ">": operator.gt, "<=": operator.le, ">=": operator.ge,
       "==": operator.eq, "<>": operator.ne}   # ("!" starts a comment in MAD-X)


@pytest.mark.parametrize("op", sorted(OPS))
def test_comparisons_in_if(op):
    for a, b in ((1, 1), (1, 2), (2, 1), (-1.5, -1.5), (0.1, 0.3)):
        got = value("t", pre=f"if ({a} {op} {b}) {{ t = 1; }} else {{ t = 0; }}")
        assert got == float(OPS[op](a, b)), (a, op, b)


@pytest.mark.parametrize(("cond", "want"), [("n < 5", 5), ("n <= 5", 6), ("n > -3", 0),
                                            ("n <> 4", 4), ("n >= 5", 0)])
def test_comparisons_in_while(cond, want):
    """``n`` counts up from 0 while the condition holds (``n > -3`` and ``n >= 5``:
    never / counts down are avoided: the loop body is ``n = n + 1``)."""
    if cond == "n > -3":
        got = value("n", pre="n = 0; m = 0; while (m > -3) { m = m - 1; }")
        assert got == 0 and value("m", pre="m = 0; while (m > -3) { m = m - 1; }") == -3
        return
    got = value("n", pre=f"n = 0; while ({cond}) {{ n = n + 1; }}")
    assert got == want


def test_logical_operators_in_if():
    for a, b in ((0, 0), (0, 1), (1, 0), (1, 1)):
        both = value("t", pre=f"if ({a} == 1 && {b} == 1) {{ t = 1; }} else {{ t = 0; }}")
        either = value("t", pre=f"if ({a} == 1 || {b} == 1) {{ t = 1; }} else {{ t = 0; }}")
        assert both == float(a == 1 and b == 1) and either == float(a == 1 or b == 1)


def test_deferred_expression_follows_its_inputs():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MadxWarning)
        lat = madcrab.loads("b = 3; a := b * 2 + c; c = 1;\ns: sequence, l=1;\nendsequence;\n")
    assert lat.vars["a"] == 7.0
    lat.vars["b"] = 10.0
    assert lat.vars["a"] == 21.0


def test_exist_tells_defined_from_undefined():
    """MAD-X's ``exist(name)``: 1 for a variable set by ``=`` or ``:=``, 0 otherwise."""
    assert value("exist(b)", pre="b = 2;") == 1.0
    assert value("exist(d)", pre="d := b + 1;") == 1.0
    assert value("exist(nothing_here)") == 0.0


def test_power_of_zero_to_a_negative_exponent_is_infinite():
    """MAD-X 5.09 (C's pow): ``0^(-1) = inf``; Python would raise."""
    assert value("0^(-1)") == math.inf


def test_random_functions_have_the_stated_distributions():
    """MAD-X's generator (its numbers themselves: ``tests/test_madx_random.py``):
    ``ranf`` uniform in [0, 1), ``gauss`` standard normal, ``tgauss(c)`` normal cut at
    ``|g| <= c``."""
    n = 400
    body = "".join(f"u{i} = ranf(); g{i} = gauss(); t{i} = tgauss(1.5);\n" for i in range(n))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MadxWarning)
        lat = madcrab.loads(body + "s: sequence, l=1;\nendsequence;\n")
    u = [lat.vars[f"u{i}"] for i in range(n)]
    g = [lat.vars[f"g{i}"] for i in range(n)]
    t = [lat.vars[f"t{i}"] for i in range(n)]
    assert all(0 <= x < 1 for x in u) and abs(sum(u) / n - 0.5) < 0.05
    mean = sum(g) / n
    assert abs(mean) < 0.2 and abs(sum((x - mean) ** 2 for x in g) / n - 1) < 0.25
    assert all(abs(x) <= 1.5 for x in t) and abs(sum(t) / n) < 0.2
    assert max(abs(x) for x in t) > 1.0


def test_table_function_is_zero_with_a_warning():
    with pytest.warns(MadxWarning, match="table"):
        lat = madcrab.loads("zz = 5 + table(twiss, ip, betx);\ns: sequence, l=1;\nendsequence;\n")
    assert lat.vars["zz"] == 5.0
