"""Property test: mutated real corpus files make madcrab.loads return a Lattice or raise a
MadxError, never another exception, and never hang.

Oracle: the property itself (every failure is a MadxError subclass); inputs are real
corpus files with random edits (deleted, inserted, duplicated or swapped text).
"""

from __future__ import annotations

import signal
import warnings
from pathlib import Path

import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

import madcrab  # noqa: E402

FILES = Path(__file__).parent / "data" / "madx-corpus" / "files"
SOURCES = [
    FILES / "xt_pimms/test_data/pimms/PIMMS.seq",
    FILES / "xt_elena/test_data/elena/elena.seq",
    FILES / "xt_h6_line/test_data/h6_experimental_line/h6fm04.seq",
    FILES / "xt_psb_injection/test_data/psb_injection/psb_injection.seq",
]
TEXTS = [p.read_text(errors="replace") for p in SOURCES]
TOKENS = [";", ",", "(", ")", "{", "}", "=", ":=", ":", '"', "&", "-", "!", "/*", "*/",
          "//", "->", "at=", "from=", "l=", "sequence", "endsequence", "line", "macro",
          "exec", "if", "while", "call, file=", "1e400", "0", "-", "^", "*", "/", "q",
          "\n", " ", "#", "$", "%", "@", "'", "seqedit", "install", "cycle", "use"]

#: Larger real files, used in slices by the shared mutation helper.
BIG = [
    FILES / "xt_lhc_2024/test_data/lhc_2024/lhc.seq",
    FILES / "xt_hllhc15_crab/test_data/hllhc15_thick/macro.madx",
    FILES / "xt_hllhc15_crab/test_data/hllhc15_thick/hllhc_sequence.madx",
    FILES / "xt_lep/test_data/lep/lep98_cv20.madx",
]

try:  # the shared helper of the parser's property test, when it exists
    from tests.mutations import mutated_texts
except ImportError:  # pragma: no cover
    mutated_texts = None


@st.composite
def mutated_text(draw) -> str:
    text = draw(st.sampled_from(TEXTS))
    n_edits = draw(st.integers(1, 6))
    for _ in range(n_edits):
        kind = draw(st.sampled_from(["delete", "insert", "duplicate", "swap", "truncate"]))
        n = len(text)
        i = draw(st.integers(0, max(n - 1, 0)))
        if kind == "delete":
            j = min(n, i + draw(st.integers(1, 40)))
            text = text[:i] + text[j:]
        elif kind == "insert":
            tok = draw(st.sampled_from(TOKENS))
            text = text[:i] + tok + text[i:]
        elif kind == "duplicate":
            j = min(n, i + draw(st.integers(1, 200)))
            text = text[:j] + text[i:j] + text[j:]
        elif kind == "swap":
            lines = text.split("\n")
            a = draw(st.integers(0, len(lines) - 1))
            b = draw(st.integers(0, len(lines) - 1))
            lines[a], lines[b] = lines[b], lines[a]
            text = "\n".join(lines)
        else:
            text = text[:i]
    return text


class _Hang(Exception):
    pass


def _alarm(signum, frame):
    raise _Hang()


def _strategy():
    own = mutated_text()
    if mutated_texts is None:
        return own
    texts = TEXTS + [p.read_text(errors="replace") for p in BIG]
    return st.one_of(own, mutated_texts(texts, max_slice=6000, max_edits=6))


@settings(max_examples=120, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(_strategy())
def test_mutated_files_raise_only_madx_errors(text):
    old = signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(20)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                madcrab.loads(text, cwd=FILES, filename="mutated.madx")
            except madcrab.MadxError:
                pass
    except _Hang:
        pytest.fail("madcrab.loads did not finish within 20 s")
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


@pytest.mark.parametrize("text", [
    "l1: line = (1000000000*a);\na: marker;\nuse, period=l1;\n",
    "m(x): macro = { exec, m(x); };\nexec, m(1);\n",
    "x = 10^1000;\ny = (-8)^(1/3);\nz = {1,2} + 1;\n",
    "q: quadrupole, l={1,2};\ns: sequence, l=5;\nq, at=1;\nendsequence;\n",
    'call, file=".";\n',
    "s: sequence, l=5;\nq: quadrupole, l=1, at=2, from=q;\nendsequence;\n",
])
def test_nasty_inputs(text):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            madcrab.loads(text, cwd=FILES)
        except madcrab.MadxError:
            pass
