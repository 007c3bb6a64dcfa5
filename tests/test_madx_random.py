"""MAD-X's random functions: ``ranf()``, ``gauss()``, ``tgauss(cut)`` and ``EOPTION,
SEED`` give MAD-X's numbers in every immediate expression.

Oracle: MAD-X 5.09 (cpymad), one fresh process per program (its stream starts at its
seed then), on seeded random programs: assignments, WHILE loops and IF conditions that
draw, element attributes, positions in a sequence, EOPTION seeds (negative, fractional,
above 1e9). Every variable and element attribute is compared exactly. (MAD-X does not
compare ``ranf()`` or ``gauss()`` in an IF condition, and stops at two of them there,
"stack underflow": the conditions draw with ``tgauss``.)
"""

from __future__ import annotations

import random
import warnings

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import madcrab
from madcrab.errors import MadxWarning
from madcrab.madx.interpreter import Interpreter
from madcrab.madx.rng import MadxRandom

pytest.importorskip("cpymad.madx")
from cpymad.madx import Madx  # noqa: E402

_DRAWS = ["ranf()", "gauss()", "tgauss({c})"]


def _program(seed: int) -> tuple[str, list[str], list[tuple[str, str]]]:
    """A program drawing random numbers in immediate expressions, the variables and the
    element attributes it sets."""
    rng = random.Random(seed)
    lines, names, attrs = [], [], []

    def draw() -> str:
        d = rng.choice(_DRAWS).format(c=rng.choice(["0", "-1", "0.3", "1.5", "3"]))
        forms = ["{}", "2*{} - 1", "1e-3*{}", "{} + {}", "({} + {})"]
        return rng.choice(forms).format(d, d)

    for i in range(rng.randint(3, 12)):
        kind = rng.random()
        if kind < 0.45:
            names.append(f"v{i}")
            lines.append(f"v{i} = {draw()};")
        elif kind < 0.6:
            names += [f"w{i}", f"n{i}"]
            lines.append(f"w{i} = 0; n{i} = 0; while (n{i} < {rng.randint(1, 30)}) "
                         f"{{ w{i} = w{i} + {draw()}; n{i} = n{i} + 1; }}")
        elif kind < 0.7:
            names.append(f"c{i}")
            cut = rng.choice(["0.5", "1", "2"])   # (ranf() and gauss(): see below)
            lines.append(f"if ({rng.choice(['', '2*'])}tgauss({cut}) > 0.2) {{ c{i} = 1; }} "
                         f"else {{ c{i} = {draw()}; }}")
        elif kind < 0.8:
            value = rng.choice(["1234", "-77", "5.9", "2000000001", "123456789", "0"])
            lines.append(f"eoption, seed = {value};")
        else:
            lines.append(f"q{i}: quadrupole, l = 0.5 + ranf(), k1 = {draw()}, "
                         f"tilt = {draw()};")
            attrs += [(f"q{i}", "l"), (f"q{i}", "k1"), (f"q{i}", "tilt")]
    lines.append("m0: marker;")
    lines.append("s: sequence, l = 20; m0, at = 5 + ranf(); endsequence;")
    names.append("last")
    lines.append(f"last = {draw()};")
    lines.append("beam; use, sequence = s;")
    return "\n".join(lines) + "\n", names, attrs


@settings(max_examples=4, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_immediate_random_expressions_are_madx_numbers(seed):
    _check_program(seed)


@pytest.mark.slow
@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_immediate_random_expressions_are_madx_numbers_more(seed):
    _check_program(seed)


def _check_program(seed: int) -> None:
    text, names, attrs = _program(seed)
    m = Madx(stdout=False)
    try:
        m.input(text)
        expected = {n: m.globals[n] for n in names}
        expected_attrs = {(e, a): float(m.elements[e][a]) for e, a in attrs}
        expected_at = float(m.sequence["s"].expanded_elements["m0"].position)
    finally:
        m.quit()
    interp = Interpreter()
    with warnings.catch_warnings():
        warnings.simplefilter("error", MadxWarning)   # nothing to warn about here
        interp.run_text(text, "<random program>")
    for n in names:
        assert interp.ev.lookup(n) == expected[n], (n, text)
    for (e, a), v in expected_attrs.items():
        assert float(interp.attr_value(e, a, None)) == v, (e, a, text)
    table = interp.lattice("s").table()
    assert float(table.loc[table["name"] == "m0", "s"].iloc[0]) == pytest.approx(
        expected_at, abs=1e-12)


def test_stream_restarts_as_madx_at_a_seed():
    """``seed`` restarts the stream: the same numbers again; MAD-X's ``|seed| mod 1e9``."""
    r = MadxRandom()
    first = [r.ranf() for _ in range(120)]   # past one refill of the 55-number table
    r.seed(123456789)
    assert [r.ranf() for _ in range(120)] == first
    r.seed(-5)
    a = [r.gauss() for _ in range(5)]
    r.seed(1_000_000_005)
    assert [r.gauss() for _ in range(5)] == a
    assert all(0.0 <= x < 1.0 for x in first)
    assert r.tgauss(0.0) == 0.0 and r.tgauss(-2.0) == 0.0


@pytest.mark.parametrize("text, where", [
    ("a := 1 + 1e-3*gauss();", "deferred expression"),
    ("q: quadrupole, l = 1, k1 := 0.1*ranf();", "deferred expression"),
    ("q: quadrupole, l = 1; q->k1 := tgauss(2);", "deferred expression"),
    ("value, gauss();", "skipped command VALUE"),
    ("emit, deltap := 1e-4*gauss();", "skipped command EMIT"),
    ("if (ranf() > 0.5) { c = 1; }", "IF or WHILE condition"),
])
def test_draws_madcrab_cannot_follow_are_warned(text, where):
    """Where MAD-X draws a number of times madcrab does not know (a deferred expression
    is drawn again at every evaluation, a skipped command evaluates its arguments), the
    numbers after it differ from MAD-X's: warned, once."""
    with pytest.warns(MadxWarning, match=where) as got:
        madcrab.loads(text + "\n" + text + "\nb = ranf();\ns: sequence, l = 1; endsequence;")
    assert sum(where in str(w.message) for w in got) == 1


def test_a_condition_draws_as_madx_does():
    """MAD-X 5.09 draws ``ranf()`` in an IF condition (the numbers after it are the next
    ones) but does not compare it (its branch is not the number's: warned, see above);
    ``tgauss(cut)``, with its argument, is compared."""
    text = ("if (ranf() > 2) { c = 1; } a = ranf();\n"
            "if (tgauss(3) > 10) { c = 1; } else { d = 1; } b = ranf();\n")
    m = Madx(stdout=False)
    try:
        m.input(text)
        expected = [m.globals[k] for k in ("a", "b", "d")]
    finally:
        m.quit()
    with pytest.warns(MadxWarning, match="IF or WHILE condition"):
        lat = madcrab.loads(text + "s: sequence, l = 1; endsequence;")
    assert [lat.vars[k] for k in ("a", "b", "d")] == expected


def test_tgauss_takes_one_cut():
    with pytest.raises(madcrab.MadxError, match="tgauss"):
        madcrab.loads("a = tgauss();")
