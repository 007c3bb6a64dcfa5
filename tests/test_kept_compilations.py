"""What the fast front end compiles, kept across processes (``madcrab.madx._kept``).

Oracles: Python's own compilers. A kept regular expression must be the pattern
``re.compile`` makes (same attributes, same matches on generated text), a kept code
object the one ``compile`` makes; and the front end must parse the corpus to the same
statements as lark with a kept file, without one, and from a damaged one.
"""

from __future__ import annotations

import contextlib
import re
import sys
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from madcrab.madx import _kept
from madcrab.madx import parser as P
from madcrab.madx._front_fast import FastFrontEnd
from madcrab.madx._kept import KeptCompilations

CORPUS = Path(__file__).parent / "data" / "madx-corpus" / "files"
LHC_SEQ = CORPUS / "xt_lhc_2024/test_data/lhc_2024/lhc.seq"

# --------------------------------------------------------------- regular expressions
_ATOMS = st.sampled_from(["a", "b", "B", "\\.", ".", "[a-c]", "[^b]", "\\d", "\\w", "\\s",
                          "x", " ", "[ \t]", "\\n", "$", "^", "\\b"])


def _regex_trees():
    def wrap(children):
        return st.one_of(
            st.lists(children, min_size=1, max_size=3).map("".join),
            st.lists(children, min_size=2, max_size=3).map("|".join).map(
                lambda s: f"(?:{s})"),
            st.tuples(children, st.sampled_from(["*", "+", "?", "*?", "+?", "*+", "++",
                                                 "{1,2}", "{2}"])).map(
                lambda t: f"(?:{t[0]}){t[1]}"),
            children.map(lambda s: f"({s})"),
            children.map(lambda s: f"(?>{s})"),
            children.map(lambda s: f"(?!{s})"),
            children.map(lambda s: f"(?={s})"),
            children.map(lambda s: f"(?i:{s})"),
        )
    return st.recursive(_ATOMS, wrap, max_leaves=6)


@st.composite
def _named(draw):
    """A pattern with named groups and maybe a global inline flag."""
    parts = draw(st.lists(_regex_trees(), min_size=1, max_size=3))
    body = "".join(f"(?P<g{i}>{p})" if draw(st.booleans()) else p
                   for i, p in enumerate(parts))
    return draw(st.sampled_from(["", "(?s)", "(?m)"])) + body


_FLAGS = st.sampled_from([0, re.IGNORECASE, re.IGNORECASE | re.ASCII, re.ASCII,
                          re.DOTALL, re.MULTILINE])


def _same_pattern(a: re.Pattern, b: re.Pattern, texts) -> None:
    assert (a.pattern, a.flags, a.groups, a.groupindex) == \
        (b.pattern, b.flags, b.groups, b.groupindex)
    for text in texts:
        for pos in range(len(text) + 1):
            ma, mb = a.match(text, pos), b.match(text, pos)
            assert (ma and (ma.span(), ma.groups(), ma.lastindex, ma.lastgroup)) == \
                (mb and (mb.span(), mb.groups(), mb.lastindex, mb.lastgroup))
        assert a.findall(text) == b.findall(text)


@settings(max_examples=80, deadline=None)
@given(pattern=_named(), flags=_FLAGS,
       texts=st.lists(st.text(alphabet="abBx. \t\n0_", max_size=12), min_size=1,
                      max_size=4))
def test_kept_regular_expression_is_what_re_compile_makes(tmp_path_factory, pattern, flags,
                                                          texts):
    """Compiled here, then read back from the file by a second store (a new process)."""
    try:
        expected = re.compile(pattern, flags)
    except re.error:
        with pytest.raises(re.error):
            KeptCompilations(None).regex(pattern, flags)
        return
    path = tmp_path_factory.mktemp("kept")
    first = KeptCompilations(path)
    _same_pattern(first.regex(pattern, flags), expected, texts)
    first.save()
    second = KeptCompilations(path)
    assert second.has_regex(pattern, flags)
    _same_pattern(second.regex(pattern, flags), expected, texts)
    assert (second.hits, second.misses) == (1, 0)


def test_kept_entries_are_keyed_by_their_flags_and_text(tmp_path):
    path = tmp_path
    first = KeptCompilations(path)
    first.regex("ab", 0)
    first.code("x = 1\n", "<one>")
    first.save()
    second = KeptCompilations(path)
    assert second.regex("ab", re.IGNORECASE).match("AB")  # not the case-blind one's
    assert second.code("x = 2\n", "<one>").co_consts != first.code("x = 1\n", "<one>").co_consts
    assert second.code("x = 1\n", "<two>").co_filename == "<two>"
    assert second.hits == 0 and second.misses == 3


# ------------------------------------------------------------------------ functions
def test_kept_code_object_is_what_compile_makes(tmp_path):
    source = "def build(m, line):\n    v = m.groups()\n    return [v[0], line, 2.5]\n"
    path = tmp_path
    first = KeptCompilations(path)
    assert first.code(source, "<madcrab matcher>") == compile(source, "<madcrab matcher>",
                                                               "exec")
    first.save()
    second = KeptCompilations(path)
    code = second.code(source, "<madcrab matcher>")
    assert code == compile(source, "<madcrab matcher>", "exec")
    assert (second.hits, second.misses) == (1, 0)


# ----------------------------------------------------------- the folder and its faults
def _damage(folder: Path) -> None:
    for entry in folder.iterdir():
        entry.write_bytes(b"\x00 not marshal")


def test_a_damaged_entry_is_compiled_again(tmp_path):
    first = KeptCompilations(tmp_path)
    first.regex("a+", 0)
    first.code("y = 3\n", "<f>")
    first.save()
    _damage(tmp_path)
    second = KeptCompilations(tmp_path)
    assert second.regex("a+", 0).match("aaa").end() == 3
    assert second.code("y = 3\n", "<f>") == compile("y = 3\n", "<f>", "exec")
    assert (second.hits, second.misses) == (0, 2)
    second.save()   # written again, right
    third = KeptCompilations(tmp_path)
    third.regex("a+", 0)
    assert (third.hits, third.misses) == (1, 0)


def test_another_python_build_has_a_folder_of_its_own(monkeypatch, tmp_path):
    """The engine (bytecode magic, regular-expression engine, version) names the folder,
    and a new folder removes those of other builds of the same Python."""
    monkeypatch.setattr(_kept, "__file__", str(tmp_path / "_kept.py"))
    monkeypatch.setattr(sys, "pycache_prefix", None)
    mine = _kept.default_path()
    assert mine.is_dir() and mine.parent == tmp_path / "__pycache__"
    monkeypatch.setattr(sys, "pycache_prefix", str(tmp_path / "prefix"))  # read-only trees
    assert str(_kept.default_path()).startswith(str(tmp_path / "prefix"))
    monkeypatch.setattr(sys, "pycache_prefix", None)   # (the folder of mine is kept)
    monkeypatch.setattr(_kept, "_ENGINE", _kept._ENGINE[:-1] + ("3.99.0 (another)",))
    other = _kept.default_path()
    assert other != mine and other.is_dir() and not mine.exists()


def test_saving_keeps_what_another_process_saved_meanwhile(tmp_path):
    mine, theirs = KeptCompilations(tmp_path), KeptCompilations(tmp_path)
    mine.regex("mine", 0)
    theirs.regex("theirs", 0)
    theirs.save()
    mine.save()
    after = KeptCompilations(tmp_path)
    assert after.has_regex("mine", 0) and after.has_regex("theirs", 0)


def test_the_folder_keeps_the_last_used_entries(tmp_path, monkeypatch):
    """Past MAX_ENTRIES a saving process removes the least recently used: reading an
    entry renews it."""
    import os

    monkeypatch.setattr(_kept, "MAX_ENTRIES", 4)
    for i, word in enumerate(["a", "b", "c", "d", "e"]):
        kept = KeptCompilations(tmp_path)
        kept.regex(word, 0)
        kept._pruned = True   # no pruning yet
        kept.save()
        entry = tmp_path / _kept._key("re", word, 0)
        os.utime(entry, ns=(i * 10**9, i * 10**9))  # a, b, ... from old to new
    KeptCompilations(tmp_path).regex("a", 0)   # read: "a" is the newest now
    kept = KeptCompilations(tmp_path)
    kept.regex("f", 0)
    kept.save()                                # 6 > 4: down to 3, the newest
    after = KeptCompilations(tmp_path)
    assert [w for w in "abcdef" if after.has_regex(w, 0)] == ["a", "e", "f"]


def test_keeping_is_off_with_the_switch(monkeypatch):
    monkeypatch.setenv("MADCRAB_KEEP_COMPILED", "0")
    assert _kept.default_path() is None
    monkeypatch.setenv("MADCRAB_KEEP_COMPILED", "1")
    assert _kept.default_path().name.startswith("front-end-")


def test_an_unwritable_folder_keeps_in_this_process_only(tmp_path):
    kept = KeptCompilations(tmp_path / "no such folder")
    kept.regex("a", 0)
    kept.save()  # no error
    assert kept.has_regex("a", 0)


# --------------------------------------------------------------- the front end with it
@contextlib.contextmanager
def _front_end(kept: KeptCompilations):
    """The process's front end replaced by a new one with ``kept`` (same transformer)."""
    transformer, old = P._build()
    fresh = FastFrontEnd(P._lark_parser(P._engines["grammar"], transformer),
                         transformer.on_end_token, transformer, kept)
    P._engines["fast"] = fresh
    try:
        yield fresh
    finally:
        P._engines["fast"] = old


def _corpus_text() -> str:
    """The LHC sequence's first 300 kB: many shapes, most of them often."""
    text = LHC_SEQ.read_text()
    return text[:text.find(";\n", 300_000) + 2]


def test_front_end_with_kept_compilations_parses_as_lark(tmp_path):
    text = _corpus_text()
    lark = P._parse(text, "lhc.seq", "lark")
    path = tmp_path
    with _front_end(KeptCompilations(path)) as first:
        assert P._parse(text, "lhc.seq", "fast") == lark
    assert first.kept.misses > 20 and first.kept.hits == 0 and first.matchers
    with _front_end(KeptCompilations(path)) as second:
        assert P._parse(text, "lhc.seq", "fast") == lark
    # everything from the file; the matchers taken sooner (at _MATCH_AFTER_KEPT)
    assert second.kept.misses == 0 and second.kept.hits >= first.kept.misses
    assert set(second.matchers) >= {k for k, m in first.matchers.items() if m is not None}
    _damage(path)
    with _front_end(KeptCompilations(path)) as damaged:
        assert P._parse(text, "lhc.seq", "fast") == lark
    assert damaged.kept.hits == 0
