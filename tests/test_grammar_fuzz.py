"""Property tests of the front end on mutated real MAD-X files.

Oracles: the property itself (``parse`` returns statements or raises MadxSyntaxError,
never another exception, and finishes), and lark: on every mutated text the fast front
end gives exactly the statements of a plain ``Lark.parse``, or an error at the same line
and column.
"""

from __future__ import annotations

import signal
from pathlib import Path

import pytest

pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402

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
