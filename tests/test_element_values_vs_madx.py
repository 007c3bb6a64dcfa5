"""What ``element->attr`` reads, and MAD-X's TWISS strength columns, against MAD-X 5.09
(cpymad) on generated elements.

MAD-X rules met in the lattices of its own test suite (ALBA's ``L=B1->L/28`` of an
RBEND; TI2's SROTATION and TI8's tilted INSTRUMENT and ``BEAM, BV = -1`` in the TWISS
table):

- ``element->attr`` is ``el_par_value`` (mad_elem.c): an RBEND's ``l`` under ``option,
  rbarc`` is its arc, a bend's ``rhoinv`` and ``blen``, a MULTIPOLE's ``l = 0`` and
  ``kNl`` / ``kNsl``, an HKICKER's (VKICKER's) ``kick`` and ``hkick`` (``vkick``) standing
  for each other, an array or a string attribute read as 0;
- the strength columns of TWISS (``complete_twiss_table``): every column but ``tilt``
  times the beam's ``BV``, the rotations' ``angle``, a monitor's or instrument's ``tilt``.

Each example is run by one MAD-X process (module fixture; every name carries the
example's own prefix) and by madcrab.
"""

from __future__ import annotations

import itertools
import math
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import madcrab
from madcrab.errors import MadxWarning
from madcrab.madx.interpreter import Interpreter
from madcrab.optics.twiss import STRENGTH_COLUMNS

cpymad = pytest.importorskip("cpymad.madx")

_COUNTER = itertools.count()


@pytest.fixture(scope="module")
def madx():
    m = cpymad.Madx(stdout=False)
    yield m
    m.quit()


def _num(lo: float, hi: float):
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False).map(lambda v: round(v, 6))


#: the attributes read from every element (each class's own ones are added)
GENERIC = ("l", "rhoinv", "blen", "angle", "tilt", "k1", "kick", "type")


@st.composite
def element(draw, name: str) -> tuple[str, tuple[str, ...]]:
    """A definition of ``name`` of a random class and the attributes to read from it."""
    kind = draw(st.sampled_from(["sbend", "rbend", "rbend_tiny", "multipole", "hkicker",
                                 "vkicker", "kicker", "quadrupole", "child_rbend"]))
    length = draw(_num(0.2, 3.0))
    angle = draw(_num(-0.4, 0.4).filter(lambda a: a != 0.0))
    if kind in ("sbend", "rbend"):
        k1 = draw(_num(-0.5, 0.5))
        defn = f"{name}: {kind}, l={length}, angle={angle}, k1={k1}, e1={angle / 3:.6f};"
        return defn, ("e1", "k1", "k0")
    if kind == "rbend_tiny":   # MAD-X's arc needs |angle| > 1e-8
        tiny = draw(st.sampled_from([5e-9, -5e-9, 2e-8]))
        return f"{name}: rbend, l={length}, angle={tiny};", ()
    if kind == "child_rbend":   # the parent's length and a deferred angle
        return (f"{name}p: rbend, l={length}; {name}a = {angle};\n"
                f"{name}: {name}p, angle:={name}a;", ())
    if kind == "multipole":
        n = draw(st.integers(0, 4))
        knl = ", ".join(str(draw(_num(-1, 1))) for _ in range(n))
        ksl = ", ".join(str(draw(_num(-1, 1))) for _ in range(draw(st.integers(0, 3))))
        given_l = f", l={draw(_num(0.1, 1))}" if draw(st.booleans()) else ""   # read as 0
        return (f"{name}: multipole, lrad={length}{given_l}, knl={{{knl}}}, ksl={{{ksl}}};",
                ("lrad", "knl", "ksl", "k0l", "k1l", "k2l", "k3l", "k0sl", "k1sl", "k2sl",
                 "k10l"))
    if kind in ("hkicker", "vkicker"):
        which = draw(st.sampled_from(["kick", "hkick" if kind == "hkicker" else "vkick"]))
        return (f"{name}: {kind}, l={length}, {which}={draw(_num(-1e-3, 1e-3))};",
                ("hkick", "vkick"))
    if kind == "kicker":
        return (f"{name}: kicker, l={length}, hkick={draw(_num(-1e-3, 1e-3))};",
                ("hkick", "vkick"))
    return (f'{name}: quadrupole, l={length}, k1={draw(_num(-1, 1))}, type="T{name}";',
            ("k1s",))


@st.composite
def attribute_program(draw) -> tuple[str, list[str]]:
    """Elements, ``v = el->attr`` (at once and deferred), an update of each element
    after the reads, under a random ``option, rbarc``: the text and the variables."""
    p = f"ev{next(_COUNTER)}"
    rbarc = draw(st.booleans())
    lines = [f"option, rbarc={'true' if rbarc else 'false'};"]
    names = []
    for i in range(draw(st.integers(1, 3))):
        defn, own = draw(element(f"{p}e{i}"))
        lines.append(defn)
        for j, attr in enumerate(GENERIC + own):
            lines.append(f"{p}n{i}_{j} = {p}e{i}->{attr}; {p}d{i}_{j} := {p}e{i}->{attr};")
            names += [f"{p}n{i}_{j}", f"{p}d{i}_{j}"]
        if "bend" in defn and draw(st.booleans()):   # after the reads: the deferred
            lines.append(f"{p}e{i}, angle={draw(_num(-0.3, 0.3))};")   # ones see it
    return "\n".join(lines) + "\n", names


def _madx_values(madx, text: str, names: list[str]) -> list[float]:
    madx.input(text)
    return [float(madx.eval(n)) for n in names]


def _madcrab_values(text: str, names: list[str]) -> list[float]:
    ip = Interpreter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MadxWarning)
        ip.run_text(text, "<test>")
        return [float(ip.ev.lookup(n, None)) for n in names]


@settings(max_examples=60, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(attribute_program())
def test_element_attribute_reads_as_madx(madx, program):
    """Each ``v = el->attr`` and ``v := el->attr`` has MAD-X's value (1e-14 relative)."""
    text, names = program
    want = _madx_values(madx, text, names)
    got = _madcrab_values(text, names)
    bad = [(n, w, g) for n, w, g in zip(names, want, got, strict=True)
           if not math.isclose(w, g, rel_tol=1e-14, abs_tol=1e-15)]
    assert not bad, f"{bad[:5]}\n{text}"


def test_rbend_length_read_is_its_arc_and_follows_its_angle(madx):
    """ALBA's slicing of an RBEND (``B1in: SBEND, L=B1->L/28``, tests/share/ALBA): the
    arc ``l angle / (2 sin(angle/2))`` with the angle the RBEND has when read."""
    text = ("option, rbarc=true;\nb1r: rbend, l=1.383684, angle=0.19634960897;\nb1l = b1r->l;\n"
            "b1d := b1r->l;\nb1r, angle=0.1;\n")
    want = _madx_values(madx, text, ["b1l", "b1d"])
    assert want[0] == pytest.approx(1.383684 * 0.09817480448 / math.sin(0.09817480448),
                                    rel=1e-12)
    assert _madcrab_values(text, ["b1l", "b1d"]) == pytest.approx(want, rel=1e-15)


# --------------------------------------------------------------- TWISS strength columns
@st.composite
def column_line(draw) -> str:
    """A line of random magnets, rotations and tilted monitors / instruments at a random
    ``BV``."""
    p = f"sc{next(_COUNTER)}"
    kinds = {
        "sbend": lambda: (f"sbend, l=1, angle={draw(_num(-0.05, 0.05))}, "
                          f"k0={draw(_num(-0.05, 0.05))}, k1={draw(_num(-0.1, 0.1))}, "
                          f"k1s={draw(_num(-0.1, 0.1))}, k2={draw(_num(-1, 1))}, "
                          f"tilt={draw(_num(-0.3, 0.3))}"),
        "rbend": lambda: f"rbend, l=1, angle={draw(_num(-0.05, 0.05))}, "
                         f"k1={draw(_num(-0.1, 0.1))}",
        "quadrupole": lambda: (f"quadrupole, l=0.5, k1={draw(_num(-0.2, 0.2))}, "
                               f"k1s={draw(_num(-0.2, 0.2))}, tilt={draw(_num(-0.3, 0.3))}"),
        "sextupole": lambda: f"sextupole, l=0.3, k2={draw(_num(-2, 2))}",
        "octupole": lambda: f"octupole, l=0.3, k3={draw(_num(-5, 5))}",
        "multipole": lambda: (f"multipole, knl={{{draw(_num(-1e-3, 1e-3))}, "
                              f"{draw(_num(-0.1, 0.1))}, {draw(_num(-1, 1))}, "
                              f"{draw(_num(-5, 5))}}}, ksl={{0, {draw(_num(-0.1, 0.1))}}}"),
        "srotation": lambda: f"srotation, angle={draw(_num(-0.05, 0.05))}",
        "yrotation": lambda: f"yrotation, angle={draw(_num(-1e-3, 1e-3))}",
        "xrotation": lambda: f"xrotation, angle={draw(_num(-1e-3, 1e-3))}",
        "instrument": lambda: f"instrument, l=0.4, tilt={draw(_num(-0.3, 0.3))}",
        "monitor": lambda: f"monitor, l=0.2, tilt={draw(_num(-0.3, 0.3))}",
    }
    chosen = draw(st.lists(st.sampled_from(sorted(kinds)), min_size=2, max_size=7))
    defs, places = [], []
    for i, kind in enumerate(chosen):
        defs.append(f"{p}e{i}: {kinds[kind]()};")
        places.append(f"{p}e{i}, at={2.0 * i + 1.0};")
    bv = draw(st.sampled_from([1, -1]))
    return ("\n".join(defs) + f"\n{p}: sequence, l={2.0 * len(chosen) + 1.0};\n"
            + "\n".join(places) + f"\nendsequence;\nbeam, sequence={p}, bv={bv};\n"
            f"use, sequence={p};\n")


@settings(max_examples=30, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(column_line())
def test_strength_columns_as_madx_table(madx, text):
    """``angle k0l k1l k2l k3l k1sl tilt`` of TWISS are MAD-X's (1e-15 absolute), the
    rotations' angles and ``BV = -1`` included."""
    madx.input(text)
    ref = madx.twiss(betx=1, bety=1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MadxWarning)
        mine = madcrab.twiss(madcrab.loads(text), betx=1, bety=1, chrom=False)
    assert list(mine.name) == [str(n).split(":")[0] for n in ref.name]
    for c in STRENGTH_COLUMNS:
        dev = np.abs(mine[c].to_numpy() - np.asarray(ref[c], dtype=float))
        assert dev.max() <= 1e-15, (c, list(mine.name[dev > 1e-15]), text)
