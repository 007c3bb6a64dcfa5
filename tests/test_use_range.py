"""``USE, sequence=s, range=a/b``: the lattice MAD-X's TWISS then computes, the range alone.

Oracle: MAD-X 5.09 (cpymad) on the same text. MAD-X's ``use_sequ`` keeps the range of
the USE that names a sequence (``set_range``, mad_select.c, with ``get_ex_range``'s
names: ``#s``, ``#e``, ``name[k]``, ``name`` the first one; from ``a`` past the end and
on from the start when ``b`` comes first); TWISS then runs from ``a`` to ``b`` only: the
periodic solution of the range (closed orbit, tunes, chromaticities over it), or the
line from given initial conditions, ``s`` from 0 at the entrance of ``a``. The rings are
random (hypothesis, the element strategies of ``test_madx_physics``), the ranges are
random runs of consecutive placements, wrapping around the end of the sequence.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, assume, given, settings
from hypothesis import strategies as st
from test_madx_physics import _num, _signed, assert_agrees, bend, compare, insert

import madcrab

cpymad = pytest.importorskip("cpymad.madx")

#: the placements of the ring: (element, at [m]); two cells of one qf and one qd each
PLACES = (("qf", 0), ("b1", 2), ("i1", 6), ("qd", 10), ("b2", 13), ("i2", 17), ("qf", 20),
          ("kk", 23), ("b1", 25), ("qd", 30), ("i3", 33), ("b2", 35))


def ring_text(defs: list[str], use: str) -> str:
    """The ring of ``PLACES`` with the element definitions ``defs`` and the USE ``use``."""
    places = " ".join(f"{n}, at={at};" for n, at in PLACES)
    return ("\n".join(defs) + f"\nring: sequence, l=40, refer=entry;\n{places}\n"
            f"endsequence;\nbeam, particle=proton, pc=10;\n{use}\n")


def node_name(i: int, spelling: int) -> str:
    """The ``i``-th placement as a range names it: ``name[k]``, ``name`` for the first
    of its name, or upper case (MAD-X lower-cases the range)."""
    name = PLACES[i][0]
    k = sum(1 for n, _ in PLACES[:i + 1] if n == name)
    if spelling == 1 and k == 1:
        return name
    text = f"{name}[{k}]"
    return text.upper() if spelling == 2 else text


@st.composite
def ring_with_range(draw) -> str:
    """A random ring and a USE whose range is one cell (six consecutive placements, so
    the range holds a qf and a qd), from any placement on, across the end or not."""
    kf = draw(_num(0.15, 0.3))
    kd = -draw(_num(0.15, 0.3))
    defs = [f"qf: quadrupole, l=0.5, k1={kf};", f"qd: quadrupole, l=0.5, k1={kd};",
            draw(bend("b1", field_errors=False)), draw(bend("b2", field_errors=False)),
            draw(insert("i1")), draw(insert("i2")), draw(insert("i3")),
            f"kk: kicker, hkick={draw(_signed(5e-5, 2e-4))}, "
            f"vkick={draw(_signed(5e-5, 2e-4))};"]
    first = draw(st.integers(0, len(PLACES) - 1))
    last = (first + 5) % len(PLACES)
    a, b = node_name(first, draw(st.integers(0, 2))), node_name(last, draw(st.integers(0, 2)))
    return ring_text(defs, f"use, sequence=ring, range={a}/{b};")


def madx_table(text: str, **init):
    """MAD-X's TWISS of ``text``: (names without the occurrence, s, summary length)."""
    m = cpymad.Madx(stdout=False)
    try:
        m.input(text)
        tw = m.twiss(tolerance=1e-15, **init)
        return ([n.split(":")[0] for n in tw.name], np.array(tw.s),
                float(m.table.summ.length[0]), tw.dframe().reset_index(drop=True))
    finally:
        m.quit()


def madcrab_table(text: str, **init):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", madcrab.MadxWarning)
        lat = madcrab.loads(text)
    return lat, madcrab.twiss(lat, **init)


def assert_same_nodes(text: str, **init):
    """The rows of madcrab's TWISS are MAD-X's: the same names, in order, at the same
    ``s``, and the same length; returns (MAD-X's table, madcrab's)."""
    names, s, length, mx = madx_table(text, **init)
    lat, tw = madcrab_table(text, **init)
    assert list(tw["name"]) == names, text
    np.testing.assert_allclose(tw["s"].to_numpy(), s, rtol=0, atol=1e-9)
    assert lat.length == pytest.approx(length, abs=1e-9)
    return mx, tw


FIXED_RING = ring_text(
    ["qf: quadrupole, l=0.5, k1=0.22;", "qd: quadrupole, l=0.5, k1=-0.25;",
     "b1: sbend, l=1.5, angle=0.05, k1=0.01, e1=0.02;", "b2: rbend, l=1.2, angle=-0.03;",
     "i1: sextupole, l=0.3, k2=1.5;", "i2: hkicker, kick=1e-4;",
     "i3: multipole, knl={1e-5, 0.01, 0.3};", "kk: kicker, hkick=1e-4, vkick=-5e-5;"],
    "use, sequence=ring, range=i3[1]/i2[1];")


def test_use_range_is_the_lattice_of_the_range():
    """A range across the end of the sequence (``i3`` ... ``$end``, ``$start`` ...
    ``i2``): madcrab's rows, ``s`` and length are MAD-X's, and the periodic TWISS of the
    range (orbit, tunes, chromaticities) agrees to the corpus tolerances."""
    assert_same_nodes(FIXED_RING)
    dev = compare(FIXED_RING)
    assert dev is not None and dev["orbit_size"] > 1e-7
    assert_agrees(dev, FIXED_RING)


@pytest.mark.slow
@settings(max_examples=4, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow],
          phases=[Phase.explicit, Phase.reuse, Phase.generate])
@given(ring_with_range())
def test_use_range_twiss_vs_madx_generated(text):
    """Random rings, random one-cell ranges: the periodic TWISS of the range (as many
    rows, betas, dispersion, orbit, tunes, chromaticities) is MAD-X's; a range MAD-X
    finds unstable is not counted."""
    dev = compare(text)
    assume(dev is not None and "madcrab_unstable" not in dev)
    assert_agrees(dev, text)


@pytest.mark.slow
@pytest.mark.parametrize("use", [
    "use, sequence=ring, range=#s/qd[2];", "use, sequence=ring, range=b2[2]/i1;",
    "use, sequence=ring, range=#start/qd;", "use, sequence=ring, range=drift_2[0]/qd[2];",
    "use, sequence=ring, range=drift_2/qd[2];",
])
def test_use_range_line_twiss_vs_madx(use):
    """The range from initial conditions (a line): MAD-X's rows, s and optics (an
    implicit drift is ``drift_N[0]``; ``drift_N`` is no node, the whole sequence)."""
    text = FIXED_RING.replace("use, sequence=ring, range=i3[1]/i2[1];", use)
    init = dict(betx=12.0, alfx=-1.1, bety=7.0, alfy=0.4, dx=0.3, x=1e-4, py=-2e-5)
    mx, tw = assert_same_nodes(text, **init)
    for col in ("betx", "bety"):
        np.testing.assert_allclose(tw[col].to_numpy(), mx[col].to_numpy(), rtol=1e-9)
    for col in ("dx", "x", "y", "mux", "muy"):
        np.testing.assert_allclose(tw[col].to_numpy(), mx[col].to_numpy(), rtol=0,
                                   atol=1e-9)


def test_unknown_range_name_keeps_the_sequence_and_a_plain_use_drops_the_range():
    """MAD-X (set_range / get_ex_range): a name not in the sequence is warned about
    ("illegal expand range ignored") and the whole sequence is used; a later USE that
    names the sequence without a range drops the range (use_sequ frees it)."""
    full = FIXED_RING.replace("use, sequence=ring, range=i3[1]/i2[1];",
                              "use, sequence=ring;")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", madcrab.MadxWarning)
        n_full = len(madcrab.loads(full))
    unknown = FIXED_RING.replace("i3[1]/i2[1]", "nowhere/i2[1]")
    with pytest.warns(madcrab.MadxWarning, match="illegal expand range ignored"):
        assert len(madcrab.loads(unknown)) == n_full
    dropped = FIXED_RING + "use, sequence=ring;\n"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", madcrab.MadxWarning)
        assert len(madcrab.loads(dropped)) == n_full


def test_range_lattice_keeps_its_range_when_a_variable_moves_the_elements(tmp_path):
    """A change of a variable that moves the nodes expands the sequence again: the
    lattice stays the range; its MAD-X text (the range as its own sequence) reads back
    into the same elements and optics."""
    text = FIXED_RING.replace("qd, at=10;", "qd, at:=pq;").replace(
        "ring: sequence", "pq = 10;\nring: sequence")

    def placed(lat):
        return [(e.name, round(float(s), 9)) for e, s in zip(lat.elements, lat.s, strict=True)
                if e.keyword != "drift" and "$" not in e.name]

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", madcrab.MadxWarning)
        lat = madcrab.loads(text)
        before = placed(lat)
        lat.vars["pq"] = 10.5
        after = placed(lat)
        assert [n for n, _ in after] == [n for n, _ in before]
        assert after != before   # qd[1] moved by 0.5 m
        lat.to_madx(tmp_path / "range.madx")
        again = madcrab.load(tmp_path / "range.madx")
    assert placed(again) == after
    tw, tw_again = madcrab.twiss(lat), madcrab.twiss(again)
    for k in ("q1", "q2", "dq1", "dq2"):
        assert tw_again.attrs[k] == pytest.approx(tw.attrs[k], abs=1e-9)
