"""Property tests of the front end on mutated real MAD-X files.

Oracles: the property itself (``parse`` returns statements or raises MadxSyntaxError,
never another exception, and finishes), and lark: on every mutated text the fast front
end gives exactly the statements of a plain ``Lark.parse``, or an error at the same line
and column.
"""

from __future__ import annotations

import re
import signal
from pathlib import Path

import pytest

pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from madcrab.errors import MadxSyntaxError  # noqa: E402
from madcrab.madx import parser as P  # noqa: E402
from tests.mutations import mutated_texts  # noqa: E402

FILES = Path(__file__).parent / "data" / "madx-corpus" / "files"
SOURCES = [
    "xt_pimms/test_data/pimms/PIMMS.seq",
    "xt_elena/test_data/elena/elena.seq",
    "xt_h6_line/test_data/h6_experimental_line/h6fm04.seq",
    "xt_psb_injection/test_data/psb_injection/psb_injection.seq",
    "xt_lep/test_data/lep/lep98_cv20.madx",
    "xt_sls/test_data/sls/sls.madx",
    "xt_lhc_2024/test_data/lhc_2024/lhc.seq",
    "xt_hllhc15_crab/test_data/hllhc15_thick/macro.madx",
    "xt_hllhc15_crab/test_data/hllhc15_thick/hllhc_sequence.madx",
    "xt_hllhc15_crab/test_data/hllhc15_thick/opt_round_150_1500.madx",
]
TEXTS = [(FILES / s).read_text(errors="replace") for s in SOURCES]


class _Hang(Exception):
    pass


def _alarm(signum, frame):
    raise _Hang()


def _outcome(text, engine):
    """``("ok", statements)`` or ``("error", line, column)``; anything else fails."""
    try:
        return ("ok", P._parse(text, "mutated.madx", engine))
    except MadxSyntaxError as err:
        assert str(err)  # the message can be formatted
        return ("error", err.line, err.column)


@settings(max_examples=150, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(mutated_texts(TEXTS, max_slice=3000))
def test_mutated_files_parse_or_raise_syntax_errors_like_lark(text):
    old = signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(10)
    try:
        fast = _outcome(text, "fast")
        lark = _outcome(text, "lark")
    except _Hang:
        pytest.fail("parse did not finish within 10 s")
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
    assert fast == lark


# -- whole-statement matchers (``_front_fast._add_matcher``) ---------------------------
# A shape met often is matched by one regular expression per statement. Each text below
# writes one statement shape 40 times with spellings of the same tokens (the matcher is
# made at the 32nd and parses the ones after it), then statements where some slots have
# spellings the scanner splits otherwise: ``: =`` (one token) against ``:`` ``=``, ``//``
# (a comment) against ``/``, ``->`` against ``-``, a keyword spelled as a name, a number
# or ``:=`` over two lines, non-ASCII characters.
_SAME = {  # spellings of the same token(s)
    "name": ["mq.a1", "A", "x1", "e5", ".x", "$v", "k%1", "_q", "#n", "ifx", "line.1",
             "Constant"],
    "defer": [":=", ": =", ":\t="],
    "number": ["1.5", "1", ".5", "1e5", "1E-3", "1d2", "2.", "1e"],
    "value": ["a", "b.c", "Q1"],
    "sep": ["", " ", "\t", "  "],
}
_OTHER = {  # other tokens, or the same tokens over two lines
    "name": ["if", "Line", "const", "REAL", "int", "while", "macro", "exec", "shared",
             "elseif", "else", "\u017f", "\u212a"],
    "defer": ["=", ":", ":\n=", "=="],
    "number": ["3e+", "1e\n5", "0x", "1.5.5", "-1"],
    "value": ["-1", "a->b", "a -> b", "a- >b", "a/b", "a//b", "a/ *b", "a/*c*/b", "a&&b",
              "a&\nb", "a==b", "a<>b", "(1)", "'s'", '"s"', "a->b->c", "{1, 2}", "{1; 2}",
              "{", "}", "{}", "x}; y = {1"],
    "sep": [" ! c\n", "\n", "/*c*/", " &\n"],
}
_SHAPES = [
    "{name}{sep}{defer}{sep}{number}{sep};",
    "{name}{sep}:{sep}{name}{sep},{sep}at{sep}={sep}{number}{sep},{sep}from{sep}={sep}"
    "{name};",
    "{name}{sep},{sep}{name}{sep}{defer}{sep}{value}{sep},{sep}k1{sep}={sep}{number};",
    "{name}{sep}:{sep}{name}{sep},{sep}l{sep}={sep}{number}{sep}+{sep}({sep}{number}"
    "{sep}-{sep}{name}{sep}){sep}*{sep}{value};",
    # braces inside the statement (a list attribute): the matcher keeps their depth
    "{name}{sep},{sep}knl{sep}{defer}{sep}{{sep}{number}{sep},{sep}{value}{sep}}{sep},"
    "{sep}k1{sep}={sep}{number};",
]


@st.composite
def _one_shape_texts(draw):
    """One of ``_SHAPES``: 40 statements of the same tokens, and 1-20 statements with
    one slot spelt otherwise (``_OTHER``)."""
    shape = draw(st.sampled_from(_SHAPES))
    slots = re.findall(r"\{(\w+)\}", shape)

    def statement(other):
        kinds = iter(range(len(slots)))

        def slot(match):
            if next(kinds) == other:
                return draw(st.sampled_from(_OTHER[match.group(1)]))
            return draw(st.sampled_from(_SAME[match.group(1)]))
        return re.sub(r"\{(\w+)\}", slot, shape)

    same = "\n".join(statement(None) for _ in range(40)) + "\n"
    others = [statement(draw(st.integers(0, len(slots) - 1)))
              for _ in range(draw(st.integers(1, 20)))]
    return same, others


@settings(max_examples=20, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(_one_shape_texts())
def test_statement_matchers_tokenize_like_lark(texts):
    """After the 40 statements, the front end (one per process) has a matcher of their
    shape: they are followed by each other statement on its own (an error in one would
    hide the next), then by all of them (20 examples; 40 more in the slow suite)."""
    _matchers_tokenize_like_lark(texts)


@pytest.mark.slow
@settings(max_examples=40, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(_one_shape_texts())
def test_statement_matchers_tokenize_like_lark_more(texts):
    """:func:`test_statement_matchers_tokenize_like_lark` on 40 more examples."""
    _matchers_tokenize_like_lark(texts)


def _matchers_tokenize_like_lark(texts) -> None:
    same, others = texts
    assert _outcome(same, "fast") == _outcome(same, "lark")
    for other in others:
        text = same + other + "\n"
        assert _outcome(text, "fast") == _outcome(text, "lark"), other
    text = same + "\n".join(others) + "\n"
    assert _outcome(text, "fast") == _outcome(text, "lark")
