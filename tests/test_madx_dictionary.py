"""MAD-X's dictionary and its "illegal keyword" rule (madcrab.madx.dictionary).

Oracles: MAD-X 5.09 itself. The dictionary's table is the one compiled into cpymad's
MAD-X library (its ``element_def`` and ``command_def`` strings); the rule is MAD-X
reading hypothesis-generated statements (element definitions, definitions of a user
class's child, re-statements, placements; BEAM, OPTION, EOPTION, SELECT, RESBEAM) whose
keywords are drawn from the class's own attributes, from other classes' and commands'
and from misspellings: MAD-X stops (cpymad raises) iff madcrab raises MadxKeywordError.
"""

from __future__ import annotations

import glob
import os
import warnings

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import madcrab
from madcrab.madx import dictionary, mad_dict
from madcrab.madx.interpreter import Interpreter

pytest.importorskip("cpymad.madx")

#: classes drawn: those madcrab models (bends get ``l=1``: MAD-X stops at a bend without
#: length, "bend with zero length", another rule)
CLASSES = ("quadrupole", "sextupole", "octupole", "multipole", "sbend", "rbend", "hkicker",
           "vkicker", "kicker", "tkicker", "monitor", "instrument", "placeholder", "marker",
           "drift", "rfcavity", "crabcavity", "collimator", "srotation", "xrotation",
           "yrotation", "translation", "elseparator", "matrix", "dipedge", "changeref")
#: attributes never drawn: ``l`` (a marker of nonzero length or a bend without one stops
#: MAD-X by another rule), string values MAD-X opens as files or names (``apertype``,
#: ``lfile``, ``tfile``, ``from``), the solenoid's consistency rule
NOT_DRAWN = frozenset({"l", "apertype", "lfile", "tfile", "from", "rbend_length"})
ALL_ELEMENT_WORDS = sorted({k for c in mad_dict.ELEMENTS
                            for k in dictionary.element_keywords(c)} - NOT_DRAWN)
ALL_COMMAND_WORDS = sorted({k for c in mad_dict.COMMANDS
                            for k in (dictionary.command_keywords(c) or {})} - NOT_DRAWN)


def _library() -> str:
    import cpymad

    folder = os.path.dirname(cpymad.__file__)
    return [p for p in glob.glob(os.path.join(folder, "libmadx*"))
            if p.endswith((".so", ".pyd"))][0]


def test_dictionary_is_the_one_of_the_installed_madx():
    """The generated table equals the definitions compiled into cpymad's MAD-X (every
    class and command, every attribute and its type), and it is that MAD-X's version."""
    from cpymad.madx import Madx

    with open(_library(), "rb") as f:
        elements_text, commands_text = dictionary.library_strings(f.read())
    elements = {k: v for k, (_, v) in dictionary.parse_mad_dict(elements_text).items()}
    commands = {k: v for k, (m, v) in dictionary.parse_mad_dict(commands_text).items()
                if m != "data"}
    assert {c: dictionary.element_keywords(c) for c in mad_dict.ELEMENTS} == elements
    assert {c: dictionary._commands()[c] for c in mad_dict.COMMANDS} == commands
    assert dictionary.element_keywords("quadrupole")["k1"] == "r"
    assert dictionary.element_keywords("multipole")["knl"] == "R"
    m = Madx(stdout=False)
    try:
        assert m.version.release == dictionary.MADX_VERSION
    finally:
        m.quit()


def test_kept_attributes_are_madx_attributes():
    """What madcrab keeps without a warning is MAD-X's: every attribute of
    TWISS_SILENT_ATTRIBUTES is one of its class, every COMMON_ATTRIBUTES one of some
    class; ealign's EALIGN and EFCOMP attributes are MAD-X's commands' (in order)."""
    from madcrab.madx.ealign import EALIGN_ATTRIBUTES, EFCOMP_ATTRIBUTES

    for cls, attrs in dictionary.TWISS_SILENT_ATTRIBUTES.items():
        assert attrs <= set(dictionary.element_keywords(cls)), cls
    every = {k for c in mad_dict.ELEMENTS for k in dictionary.element_keywords(c)}
    assert dictionary.COMMON_ATTRIBUTES <= every
    assert tuple(dictionary.command_keywords("ealign")) == EALIGN_ATTRIBUTES
    assert set(dictionary.command_keywords("efcomp")) == set(EFCOMP_ATTRIBUTES)


def _misspelt(word: str, k: int) -> str:
    """A misspelling of ``word``: a letter doubled, dropped or an ``x`` appended."""
    i = k % len(word)
    return [word[:i] + word[i] + word[i:], word[:i] + word[i + 1:] or "x", word + "x"][k % 3]


def _value(kind: str | None) -> str:
    """A value MAD-X reads for an attribute of type ``kind`` (None: not of the class)."""
    return {"l": "", "s": "=abc", "S": "=abc", "R": "={0.01}", "I": "={1}"}.get(kind or "r",
                                                                               "=0.01")


@st.composite
def keywords(draw, own: dict, pool: list[str]) -> list[str]:
    """1 to 3 ``keyword=value`` items: the class's own, another's, or a misspelling."""
    out = []
    for _ in range(draw(st.integers(1, 3))):
        source = draw(st.sampled_from(("own", "own", "other", "misspelt")))
        own_words = sorted(set(own) - NOT_DRAWN)
        if source == "own":
            word = draw(st.sampled_from(own_words))
        elif source == "other":
            word = draw(st.sampled_from(pool))
        else:
            word = _misspelt(draw(st.sampled_from(own_words)), draw(st.integers(0, 30)))
        out.append(word + _value(own.get(word)))
    return out


FORMS = {
    "definition": "e: {cls}{base}, {kw};",
    "child of a user class": "p: {cls}{base}; e: p, {kw};",
    "re-statement": "e: {cls}{base}; e, {kw};",
    "placement": "e: {cls}{base}; s: sequence, l=10; e, at=5, {kw}; endsequence;",
    "definition in a sequence": "s: sequence, l=10; e: {cls}{base}, at=5, {kw}; endsequence;",
}


@st.composite
def element_programs(draw) -> str:
    cls = draw(st.sampled_from(CLASSES))
    form = draw(st.sampled_from(sorted(FORMS)))
    base = ", l=1" if cls in ("sbend", "rbend") else ""
    kw = ", ".join(draw(keywords(dictionary.element_keywords(cls), ALL_ELEMENT_WORDS)))
    return FORMS[form].format(cls=cls, base=base, kw=kw)


#: commands drawn, each with the attributes it is given first and those drawn from it
COMMANDS = {
    "beam": ("beam, particle=proton, energy=7000", ("ex", "ey", "et", "sigt", "sige",
                                                    "kbunch", "npart", "bv", "radiate",
                                                    "bunched", "sequence")),
    "option": ("option", ("echo", "info", "warn", "rbarc", "thin_foc", "verbose",
                          "debug", "sympl")),
    "eoption": ("eoption", ("seed", "add")),
    "select": ("select, flag=twiss", ("class", "pattern", "range", "slice", "thick",
                                      "full", "clear", "column")),
    "resbeam": ("resbeam", ("sequence",)),
}


@st.composite
def command_programs(draw) -> str:
    name = draw(st.sampled_from(sorted(COMMANDS)))
    head, own_words = COMMANDS[name]
    definition = dictionary.command_keywords(name)
    own = {k: definition[k] for k in own_words}
    kw = draw(keywords(own, ALL_COMMAND_WORDS + ALL_ELEMENT_WORDS))
    return ", ".join([head, *kw]) + ";"


def madx_stops(text: str) -> bool:
    from cpymad.madx import Madx

    m = Madx(stdout=False)
    try:
        m.input(text)
    except RuntimeError:
        return True
    try:
        m.quit()
    except Exception:  # pragma: no cover - a MAD-X that died on its way out
        pass
    return False


def madcrab_stops(text: str) -> bool:
    ip = Interpreter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", madcrab.MadxWarning)
        try:
            ip.run_text(text, "drawn.madx")
        except madcrab.MadxKeywordError:
            return True
    return False


def _agree(text: str) -> None:
    assert madcrab_stops(text) == madx_stops(text), text


QUICK = settings(max_examples=15, deadline=None,
                 suppress_health_check=[HealthCheck.too_slow])
SLOW = settings(max_examples=150, deadline=None,
                suppress_health_check=[HealthCheck.too_slow])


@QUICK
@given(element_programs())
def test_element_statements_stop_where_madx_stops(text):
    _agree(text)


@QUICK
@given(command_programs())
def test_commands_stop_where_madx_stops(text):
    _agree(text)


@pytest.mark.slow
@SLOW
@given(element_programs())
def test_element_statements_stop_where_madx_stops_more(text):
    _agree(text)


@pytest.mark.slow
@SLOW
@given(command_programs())
def test_commands_stop_where_madx_stops_more(text):
    _agree(text)


#: statements measured by hand in MAD-X 5.09.03: (text, MAD-X stops)
MEASURED = {
    "k2 on a quadrupole": ("q: quadrupole, l=1, k2=3;", True),
    "re-statement": ("q: quadrupole, l=1; q, k2=3;", True),
    "tilt on a srotation": ("r: srotation, angle=0.1, tilt=0.2;", True),
    "beam": ("beam, foo=1;", True),
    "-> assignment": ("q: quadrupole, l=1; q->k2 = 3;", False),
    "string value swallows": ("q: quadrupole, l=1, from=x, k2=1;", False),
    "string value ends at a keyword": ("q: quadrupole, l=1, type=t, k1=1, k2=1;", True),
    "grandchild": ("mq: quadrupole, l=1; mq2: mq; q: mq2, k2=3;", True),
    "install": ("q: quadrupole, l=1; s: sequence, l=10; q, at=2; endsequence; seqedit, "
                "sequence=s; install, element=q2, class=quadrupole, at=5, k1=1; endedit;",
                True),
    "use, name": ("s: sequence, l=10; endsequence; beam; use, s;", True),
    "bare class in a sequence": ("s: sequence, l=10; quadrupole, at=2, k2=1; endsequence;",
                                 False),
    "positional value": ("q: quadrupole, l=1, 3;", True),
    "twiss": ("twiss, foo=1;", True),
    "rbarc on an rbend": ("b: rbend, l=1, angle=0.1, rbarc=1;", True),
}


@pytest.mark.parametrize("case", [c if c in ("re-statement", "string value swallows")
                                  else pytest.param(c, marks=pytest.mark.slow)
                                  for c in MEASURED])
def test_measured_statements(case):
    text, stops = MEASURED[case]
    assert madx_stops(text) == stops
    assert madcrab_stops(text) == stops


def test_the_error_names_the_place_the_line_and_the_nearest_attribute():
    text = "q: quadrupole, l=1;\nq2: q, k1=0.1,\n    kk1=3;\n"
    with pytest.raises(madcrab.MadxKeywordError) as info:
        madcrab.loads(text, filename="bad.madx")
    e = info.value
    assert (e.file, e.line, e.column, e.keyword, e.owner) == ("bad.madx", 3, 5, "kk1",
                                                               "quadrupole")
    assert e.suggestion == "k1"
    assert "    kk1=3;" in str(e) and "illegal keyword" in str(e) and "stops" in str(e)
    assert isinstance(e, madcrab.MadxElementError)


def test_an_attribute_madx_has_and_madcrab_does_not_model_is_kept_with_a_warning():
    """KICKER ``chkick`` (the orbit correction's setting, which MAD-X's TWISS reads) is
    MAD-X's: kept with a warning; a misalignment's ``dx`` on an element is kept
    silently; ``q->k2`` of a quadrupole is ignored as MAD-X ignores it."""
    seq = "\nr: sequence, l=2; hk, at=1; endsequence;\n"
    with pytest.warns(madcrab.MadxWarning, match="chkick.*does not model"):
        lat = madcrab.loads("hk: kicker, chkick=1e-4;" + seq)
    hk = next(e for e in lat.elements if e.name == "hk")
    assert hk.extra["chkick"] == 1e-4
    with pytest.warns(madcrab.MadxWarning, match="ignores"):
        lat = madcrab.loads("hk: kicker, hkick=1e-4; hk->k2 = 3;" + seq)
    assert "k2" not in next(e for e in lat.elements if e.name == "hk").extra


@pytest.mark.parametrize(("cls", "ref"), [
    ("quadrupole, l=1", "e1"), ("quadrupole, l=1", "k1"), ("quadrupole, l=1", '"e1"'),
    ("quadrupole, l=1", "e0"), ("hkicker, l=0.2", "e1"), ("sextupole, l=0.3", "k2"),
    ("marker", "e1"), ("marker", "at"),
])
def test_from_a_name_that_is_an_attribute_is_read_as_madx_reads_it(cls, ref):
    """``decode_par`` ends a string value at a word that is a keyword of the class: a
    bare FROM naming such an element is read empty, and MAD-X stops at USE; quoted, it
    is the name (measured with MAD-X 5.09.03)."""
    name = ref.strip('"')
    text = (f"c: {cls};\nmk: marker;\ns: sequence, l=20;\n{name}: mk, at=6;\n"
            f"p: c, at=7, from={ref};\nendsequence;\nbeam;\n")
    want = madx_stops(text + "use, sequence=s;\n")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", madcrab.MadxWarning)
        lat = None
        try:
            lat = madcrab.loads(text + "use, sequence=s;\n")
        except madcrab.MadxNameError as exc:
            assert "read this FROM as empty" in str(exc)
    assert (lat is None) == want
