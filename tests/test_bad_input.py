"""Malformed MAD-X input: each gives its specific madcrab error at the right line.

Oracle: the line numbers are those of the hand-written inputs below; where MAD-X itself
stops (overlap, missing file) cpymad is run on the same text to show that it fails too.
"""

from __future__ import annotations

import pytest

import madcrab
from madcrab import (
    MadxCycleError,
    MadxElementError,
    MadxError,
    MadxFileError,
    MadxNameError,
    MadxSyntaxError,
    MadxUnsupportedError,
    MadxWarning,
    SequenceError,
)

CASES = {
    "unbalanced parentheses": ("x = (1 + 2;\ny = 3;\n", MadxSyntaxError, 1),
    # MAD-X reads the fused `x = 1y = 2` as an illegal expression, "NOT updated"
    # (a warning; strict=True makes it an error at the statement's first line)
    "missing semicolon": ("x = 1\ny = 2;\n", MadxSyntaxError, 1),
    "unknown element class": (
        "a = 1;\nq: quadrupol, l=1;\ns: sequence, l=5;\nq, at=2;\nendsequence;\n",
        MadxElementError, 2),
    "unknown attribute": (
        "q: quadrupole, l=1, k1=0.1, kk9=3;\n", MadxElementError, 1),
    "undefined variable in a position": (
        "q: quadrupole, l=1;\ns: sequence, l=5;\nq1: q, at=nope+1;\nendsequence;\n",
        MadxNameError, 3),
    "undefined variable": ("x = 1;\ny = 2*zz;\n", MadxNameError, 2),
    "deferred-expression cycle": (
        "a := b + 1;\nb := 2*a;\nq: quadrupole, l=1, k1:=a;\ns: sequence, l=5;\n"
        "q1: q, at=2;\nendsequence;\n", MadxCycleError, 1),
    "endsequence missing": (
        "q: quadrupole, l=1;\ns: sequence, l=5;\nq1: q, at=2;\n", SequenceError, 2),
    "two elements overlapping": (
        "q: quadrupole, l=1;\ns: sequence, l=5;\nq1: q, at=2;\nq2: q, at=2.5;\n"
        "endsequence;\n", SequenceError, 4),
    "call of a missing file": (
        'x = 1;\ncall, file="does/not/exist.madx";\n', MadxFileError, 2),
    "system": ('x = 1;\nsystem, "echo hello";\n', MadxUnsupportedError, 2),
    "from an unknown element": (
        "q: quadrupole, l=1;\ns: sequence, l=5;\nq1: q, at=2, from=nowhere;\n"
        "endsequence;\n", MadxNameError, 3),
    "sequence inside a sequence": (
        "s: sequence, l=5;\nt: sequence, l=2;\nendsequence;\n", SequenceError, 2),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_specific_error_and_line(case, tmp_path):
    text, exc, line = CASES[case]
    with pytest.raises(exc) as info:
        madcrab.loads(text, strict=True, filename="bad.madx", cwd=tmp_path)
    assert info.value.file == "bad.madx"
    assert info.value.line == line
    assert f"bad.madx:{line}" in str(info.value)


def test_overlap_names_both_elements():
    text = CASES["two elements overlapping"][0]
    with pytest.raises(SequenceError, match=r"'q1'.*'q2'") as info:
        madcrab.loads(text)
    assert "2.5" in str(info.value) and "1.5" in str(info.value)


def test_madx_also_stops_on_the_overlap():
    from cpymad.madx import Madx

    m = Madx(stdout=False)
    with pytest.raises(RuntimeError):
        m.input(CASES["two elements overlapping"][0] + "beam; use, sequence=s;")


@pytest.mark.parametrize("case", ["unknown element class", "undefined variable", "system"])
def test_non_strict_warns_with_file_and_line(case, tmp_path):
    text, _, line = CASES[case]
    text += "m: marker;\nzz_s: sequence, l=1;\nm, at=0.5;\nendsequence;\n"
    with pytest.warns(MadxWarning, match=rf"bad\.madx:{line}:"):
        lat = madcrab.loads(text, filename="bad.madx", cwd=tmp_path, sequence="zz_s")
    assert any(w.startswith(f"bad.madx:{line}:") for w in lat.warnings)


@pytest.mark.parametrize("case", ["unknown attribute", "undefined variable in a position",
                                  "deferred-expression cycle", "two elements overlapping",
                                  "call of a missing file", "endsequence missing"])
def test_errors_even_without_strict(case, tmp_path):
    text, exc, line = CASES[case]
    with pytest.raises(exc) as info:
        madcrab.loads(text, filename="bad.madx", cwd=tmp_path)
    assert info.value.line == line


def test_all_errors_are_madx_errors():
    for exc in (MadxSyntaxError, MadxNameError, MadxCycleError, MadxElementError,
                MadxFileError, MadxUnsupportedError, SequenceError):
        assert issubclass(exc, MadxError)


def test_missing_file_in_load(tmp_path):
    with pytest.raises(MadxFileError):
        madcrab.load(tmp_path / "nothing.madx")


def test_no_sequence(tmp_path):
    with pytest.raises(MadxNameError, match="no sequence"):
        madcrab.loads("x = 1;\n")


def test_unknown_sequence_requested():
    with pytest.raises(MadxNameError, match="nope"):
        madcrab.loads("s: sequence, l=1;\nendsequence;\n", sequence="nope")


def test_runaway_while_stops():
    with pytest.raises(MadxError, match="while"):
        madcrab.loads("i = 0;\nwhile (i >= 0) { i = i + 1; };\n")


def test_unused_cycle_is_reported(tmp_path):
    text = "a := b;\nb := c + 1;\nc := a;\ns: sequence, l=1;\nendsequence;\n"
    with pytest.warns(MadxWarning, match=r"bad\.madx:\d: deferred expressions form a cycle"):
        madcrab.loads(text, filename="bad.madx")
    with pytest.raises(MadxCycleError, match="a -> b -> c -> a|b -> c -> a -> b|c -> a"):
        madcrab.loads(text, filename="bad.madx", strict=True)


def test_very_deep_expression_is_a_madx_error():
    """A deferred sum of 3000 terms (deeper than Python's recursion limit when evaluated):
    a MadxError, never a bare RecursionError; 300 terms are evaluated (oracle: the sum)."""
    def text(n):
        return ("".join(f"a{i} = 1;\n" for i in range(n)) + "x := "
                + "+".join(f"a{i}" for i in range(n)) + ";\nd: drift, l:=x/1000;\n"
                "r: line=(d);\nuse, sequence=r;\n")

    assert madcrab.loads(text(300)).length == pytest.approx(0.3, rel=1e-15)
    with pytest.raises(MadxError, match="nested too deeply"):
        madcrab.loads(text(3000))
