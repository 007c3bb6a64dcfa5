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


# ------------------------------------------------------------- attributes TWISS ignores
#: how an element of each class is defined in the measuring ring (nonzero strengths, so
#: that an attribute acting on the field would show)
SILENT_BASE = {
    "drift": "l=1", "sbend": "l=1, angle=0.02, k1=0.01", "rbend": "l=1, angle=0.02, k1=0.01",
    "quadrupole": "l=1, k1=0.03", "sextupole": "l=0.5, k2=0.5", "octupole": "l=0.5, k3=2",
    "multipole": "knl={0.001, 0.02, 0.3}", "solenoid": "l=1, ks=0.05",
    "hkicker": "l=0.5, kick=1e-4", "vkicker": "l=0.5, kick=1e-4",
    "kicker": "l=0.5, hkick=1e-4, vkick=1e-4", "tkicker": "l=0.5, hkick=1e-4, vkick=1e-4",
    "crabcavity": "l=0.5, volt=0.1, freq=100", "monitor": "l=0.5", "hmonitor": "l=0.5",
    "vmonitor": "l=0.5", "instrument": "l=0.5", "placeholder": "l=0.5",
    "rcollimator": "l=0.5", "ecollimator": "l=0.5", "collimator": "l=0.5",
    "matrix": "rm11=1", "dipedge": "h=0.01, e1=0.01", "changeref": "",
    "rfmultipole": "volt=0, freq=100, knl={0, 0.01}", "wire": "l=0",
}
SILENT_RING = """qf: quadrupole, l=1, k1=0.1; qd: quadrupole, l=1, k1=-0.12;
sf: sextupole, l=0.3, k2=0.3;
e1: {cls}{base};
r: sequence, l=20; qf, at=2; sf, at=3; e1, at=7; qd, at=12; endsequence;
beam; use, sequence=r;
"""


def _silent_value(default) -> str:
    """A value that differs from MAD-X's default of the attribute."""
    if isinstance(default, bool):
        return "false" if default else "true"
    if isinstance(default, list):
        return "{0.001, 0.01, 0.1}"
    if isinstance(default, str):
        return '"x"'
    if isinstance(default, int):
        return str(default + 2)
    return "0.0137"


def test_twiss_silent_attributes_cover_the_labs_files():
    """Attributes the labs' files set that only PTC or MAKETHIN read (DIAMOND's RBEND
    ``true_rbend``, quadrupole fringe settings, a monitor's ``tilt``): madcrab keeps
    them without a warning (the slow test below measures them in MAD-X); an attribute
    MAD-X's TWISS reads and madcrab does not (KICKER ``chkick``) is still warned about."""
    import warnings

    import madcrab
    from madcrab.madx.dictionary import TWISS_SILENT_ATTRIBUTES

    assert "true_rbend" in TWISS_SILENT_ATTRIBUTES["rbend"]
    text = ("bb: rbend, l=0.9, angle=0.13, true_rbend;\nqq: quadrupole, l=1, k1=0.1, "
            "fint=0.5, hgap=0.02, exact=1;\nmm: monitor, l=0.2, tilt=0.1;\n"
            "r: sequence, l=5; bb, at=1; qq, at=3; mm, at=4.5; endsequence;\nbeam;\n")
    with warnings.catch_warnings():
        warnings.simplefilter("error", madcrab.MadxWarning)
        madcrab.loads(text)
    with pytest.warns(madcrab.MadxWarning, match="chkick"):
        madcrab.loads("hk: hkicker, chkick=1e-4;\nr: sequence, l=2; hk, at=1; endsequence;\n")


@pytest.mark.slow
@pytest.mark.parametrize("cls", sorted(SILENT_BASE))
def test_twiss_silent_attributes_do_not_change_madx_twiss(cls):
    """Oracle: MAD-X 5.09 itself. Each attribute of ``TWISS_SILENT_ATTRIBUTES``, set
    alone on the element of a small ring (``e1`` defined again with it), leaves MAD-X's
    tunes, beta, orbit and dispersion unchanged (1e-12) and its chromaticity to 1e-9
    (finite differences)."""
    import numpy as np
    from cpymad.madx import Madx

    from madcrab.madx.dictionary import TWISS_SILENT_ATTRIBUTES

    base = f", {SILENT_BASE[cls]}" if SILENT_BASE[cls] else ""
    m = Madx(stdout=False)
    try:
        m.input(SILENT_RING.format(cls=cls, base=base))

        def result(extra: str):
            m.input(f"e1: {cls}{base}{extra};\nuse, sequence=r;")
            tw = m.twiss(chrom=True)
            s = m.table.summ
            return (np.array([s.q1[0], s.q2[0], tw.betx[-1], tw.bety[-1], tw.x[-1],
                              tw.y[-1], tw.px[-1], tw.py[-1], tw.dx[-1], tw.mux[-1]]),
                    np.array([s.dq1[0], s.dq2[0]]))

        ref, ref_chrom = result("")
        defaults = m.elements[cls]
        for attr in sorted(TWISS_SILENT_ATTRIBUTES[cls]):
            got, chrom = result(f", {attr} = {_silent_value(defaults[attr])}")
            assert np.allclose(got, ref, rtol=1e-12, atol=1e-15), (cls, attr, got - ref)
            assert np.allclose(chrom, ref_chrom, rtol=0, atol=1e-9), (cls, attr)
    finally:
        m.quit()


def test_a_labelled_beta0_is_a_skipped_command():
    """``TWSS0: BETA0, BETX=...;`` (the ILC beam delivery file) stores TWISS's initial
    conditions in MAD-X (a stored command, ``beta0_list``): madcrab skips it as a
    command, it is no element (it was taken for an unknown marker-like element)."""
    import madcrab

    with pytest.warns(madcrab.MadxWarning) as got:
        lat = madcrab.loads("tw0: beta0, betx=50, alfx=-2.4;\nd: drift, l=1;\n"
                            "ln: line=(d);\nbeam;\nuse, period=ln;\n")
    messages = [str(w.message) for w in got]
    assert any("BETA0" in m and "skips" in m for m in messages), messages
    assert not any("unknown element class" in m for m in messages), messages
    assert [e.name for e in lat.elements if e.name == "tw0"] == []
