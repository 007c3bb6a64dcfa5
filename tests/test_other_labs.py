"""MAD-X rules met in other labs' files (the lattices of MAD-X's own test suite: ALS,
CLEAR, DIAMOND, LEIR, Petra, the ILC beam delivery lines, ...), each written here as a
small program and run by live MAD-X 5.09 (cpymad) and madcrab.

The reading rules (LINE members without commas, a string value without its comma,
``obj->attr :=``) are in ``test_madx_rules.py``; this file holds what changes the optics.
"""

from __future__ import annotations

import pytest
from test_madx_physics import assert_agrees, compare

pytest.importorskip("cpymad.madx")

#: a ring of two quadrupoles (unequal, so the coupled modes are not degenerate) and the
#: solenoid ``s1``; ``{defn}`` defines it, ``{after}`` runs after the sequence
SOLENOID_RING = """
qf: quadrupole, l=1, k1=0.1; qd: quadrupole, l=1, k1=-0.12;
{defn}
r: sequence, l=20; qf, at=2; s1, at=7; qd, at=12; endsequence;
{after}
beam; use, sequence=r;
"""

#: name -> (definition, statements after the sequence). MAD-X 5.09 sets a solenoid's
#: ks (thick) or lrad (thin) when it is defined (check_set_consistent_solenoid,
#: mad_elem.c): a thick one's ks := expression keeps its value at the definition, ks is
#: ksi / l when not given; a thin one gets lrad = ksi / ks (or ks = ksi / lrad).
SOLENOIDS = {
    "thick, ks := a, a changed after": ("aa = 0.2; s1: solenoid, l=1, ks:=aa;", "aa = 0.3;"),
    "thick, ks := a in a child": ("aa = 0.1; s0: solenoid, l=1; s1: s0, ks:=aa;", "aa = 0.3;"),
    "thick, ks := a as an update": ("aa = 0.1; s1: solenoid, l=1;", "s1, ks:=aa; aa = 0.3;"),
    "thick, ksi only": ("s1: solenoid, l=2, ksi=0.4;", ""),
    "thick, ks and ksi": ("s1: solenoid, l=2, ks=0.1, ksi=0.4;", ""),
    "thick, ksi, deferred length": ("ll = 2; s1: solenoid, l:=ll, ksi=0.4;", "ll = 4;"),
    "thick, a child of ksi only": ("s0: solenoid, l=2, ksi=0.4; s1: s0, ksi=0.8;", ""),
    "thin, ks := a and ksi": ("aa = 0.1; s1: solenoid, l=0, ks:=aa, ksi=0.02;", "aa = 0.5;"),
    "thin, lrad and ksi": ("s1: solenoid, l=0, lrad=0.5, ksi=0.1;", ""),
    "thin, ks, ksi and lrad": ("s1: solenoid, l=0, ks=0.5, ksi=0.02, lrad=0.5;", ""),
    "thin, ksi changed after": ("s1: solenoid, l=0, ks=0.1, ksi=0.02;", "s1, ksi=0.04;"),
    "thin, negative ks": ("s1: solenoid, l=0, ks=-0.3, ksi=0.02;", ""),
    "thin, lrad and ksi, ks changed after": ("s1: solenoid, l=0, lrad=0.5, ksi=0.1;",
                                             "s1, ks=0.5;"),
}
#: the cases of the quick subset (each runs MAD-X: about 1 s); the others are slow
QUICK = ("thick, ks := a, a changed after", "thin, lrad and ksi, ks changed after")


@pytest.mark.parametrize("case", [c if c in QUICK else pytest.param(c, marks=pytest.mark.slow)
                                  for c in SOLENOIDS])
def test_solenoid_as_madx_defines_it(case):
    """Tunes, chromaticities, Twiss and orbit of the ring as MAD-X's (its tolerances)."""
    defn, after = SOLENOIDS[case]
    text = SOLENOID_RING.format(defn=defn, after=after)
    dev = compare(text)
    assert dev is not None, "MAD-X's TWISS failed"
    assert_agrees(dev, text)
