"""The TWISS of a line with RF cavities against live MAD-X (cpymad).

MAD-X's TWISS of a line moves its orbit in all six coordinates (``tmtrak``): a cavity
off its zero crossing changes the orbit's ``pt``, and every element after it is
linearised about that orbit (its quadrupoles focus the orbit's momentum). A ring's 4-D
orbit is closed at fixed momentum instead. Before madcrab followed that rule for lines,
the orbit's ``pt`` stayed 0 after a cavity (1 GeV electrons through 5 MV: ``pt`` off by
5e-3, ``betx`` by 0.3 m after a few quadrupoles).

The lines are random (a seeded generator, like ``madx_programs``): drifts, quadrupoles,
sector bends, thin kickers and thin or thick cavities (0.1-5 MV, 50-800 MHz, any lag),
a start orbit, for 1 and 10 GeV electrons and 450 GeV protons.

Tolerances (measured on 40 lines): MAD-X's orbit map is truncated at second order in
the orbit, madcrab's elements are exact, so the differences grow as the orbit's ``pt``
squared: per column, ``1e-6 + 30 pt_max^2`` of the column's size (at least 1), and
``1e-9 + 30 pt_max^2`` for ``pt`` itself (measured: below a third of that); off
momentum ``10 deltap`` more for ``pt`` and the longitudinal rows of ``RE``. Beams
well below ``beta0 = 1`` are left out: madcrab's cavity kick is ``Delta delta = (V /
beta0 p0 c) sin(phi)`` (symplectic in ``z, delta``), MAD-X's the exact energy gain
``Delta pt = (V / p0 c) sin(phi)``; they differ at second order in the kick times
``1/gamma0^2`` (0.5 GeV/c protons through 1.2 MV: ``pt`` 1.7e-3 apart, relative).
"""

from __future__ import annotations

import random
import warnings

import numpy as np
import pytest

import madcrab

cpymad = pytest.importorskip("cpymad.madx")

INIT = dict(betx=3.0, bety=4.0, alfx=0.5, alfy=-0.3, dx=0.2, dpx=0.01, x=1e-4, px=2e-5,
            y=-5e-5, py=1e-5)
COLUMNS = (["x", "px", "y", "py", "betx", "bety", "alfx", "alfy", "dx", "dpx", "mux", "muy"]
           + [f"re{i}{j}" for i in range(1, 7) for j in range(1, 7)])


def line_program(seed: int, bends: bool = True) -> str:
    """A random line with cavities (MAD-X text; its sequence is ``ln``)."""
    rng = random.Random(seed)
    defs, places = [], []
    s = 0.5
    kinds = ["quadrupole", "quadrupole", "sbend", "cavity", "cavity", "drift", "kicker"]
    if not bends:
        kinds.remove("sbend")
    for i in range(rng.randint(4, 9)):
        kind, name, length = rng.choice(kinds), f"e{i}", 0.0
        if kind == "quadrupole":
            length = rng.uniform(0.2, 1.0)
            defs.append(f"{name}: quadrupole, l={length!r}, k1={rng.uniform(-1, 1)!r};")
        elif kind == "sbend":
            length = rng.uniform(0.5, 2.0)
            defs.append(f"{name}: sbend, l={length!r}, angle={rng.uniform(-0.05, 0.05)!r};")
        elif kind == "cavity":
            length = rng.choice([0.0, rng.uniform(0.1, 1.0)])
            defs.append(f"{name}: rfcavity, l={length!r}, volt={rng.uniform(0.1, 5.0)!r}, "
                        f"freq={rng.uniform(50, 800)!r}, lag={rng.uniform(0, 1)!r};")
        elif kind == "kicker":
            defs.append(f"{name}: kicker, hkick={rng.uniform(-1e-4, 1e-4)!r}, "
                        f"vkick={rng.uniform(-1e-4, 1e-4)!r};")
        else:
            length = rng.uniform(0.1, 2.0)
            defs.append(f"{name}: drift, l={length!r};")
        places.append(f"{name}, at={s + length / 2!r};")
        s += length + rng.uniform(0.1, 1.0)
    particle, pc = rng.choice([("electron", 1.0), ("electron", 10.0), ("proton", 450.0)])
    return (f"beam, particle={particle}, pc={pc!r};\n" + "\n".join(defs)
            + f"\nln: sequence, l={s + 0.5!r};\n" + "\n".join(places)
            + "\nendsequence;\nuse, sequence=ln;\n")


#: half of the lines in the quick subset, all of them in the full suite
CASES = [pytest.param(seed, deltap, marks=[pytest.mark.slow] if slow else [])
         for seed, deltap, slow in [(k, 0.0, k >= 6) for k in range(12)]
         + [(k, 1e-3, k >= 14) for k in range(12, 16)]]


@pytest.mark.parametrize(("seed", "deltap"), CASES)
def test_line_orbit_through_cavities_is_madx_twiss(seed, deltap):
    """Also off momentum (``deltap``: MAD-X's ``RMATRIX`` per the probe's momentum, as
    the optics), there without bends (madcrab's off-momentum bend is exact, MAD-X's a
    truncated map: ``re16`` 2e-5 apart after a 0.05 rad bend at ``deltap = 1e-3``)."""
    text = line_program(seed, bends=deltap == 0.0)
    m = cpymad.Madx(stdout=False)
    try:
        m.input(text)
        m.input("twiss, " + ", ".join(f"{k}={v!r}" for k, v in INIT.items())
                + f", deltap={deltap!r}, rmatrix;")
        ref = {c: np.array(m.table.twiss[c]) for c in [*COLUMNS, "pt"]}
    finally:
        m.quit()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        lat = madcrab.loads(text)
    table = madcrab.twiss(lat, rmatrix=True, deltap=deltap, **INIT)
    pt_max = float(np.abs(ref["pt"]).max())
    second_order = 30.0 * pt_max**2
    # off momentum the cavity's kick and the longitudinal rows also differ by deltap
    # times themselves (the kick's 1/beta0: the reference's in madcrab, MAD-X's per the
    # probe; measured 6e-9 in pt, 7e-6 in re65 at deltap = 1e-3)
    off = 10.0 * deltap
    assert (np.abs(table["pt"].to_numpy() - ref["pt"]).max()
            <= 1e-9 + second_order + off * pt_max)
    for c in COLUMNS:
        a, b = ref[c], table[c].to_numpy()
        scale = max(1.0, float(np.abs(a).max()))
        longitudinal = c.startswith(("re5", "re6"))
        tol = 1e-6 + second_order + (off if longitudinal else 0.0)
        assert np.abs(a - b).max() <= tol * scale, (c, seed)


def test_the_lines_have_cavities_that_change_the_orbit_momentum():
    """The generator's lines reach the rule under test: most have a cavity off its zero
    crossing, so that the orbit's pt changes (else the test could not fail)."""
    changed = 0
    for seed in range(12):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            lat = madcrab.loads(line_program(seed))
        pt = madcrab.twiss(lat, **INIT)["pt"].to_numpy()
        changed += bool(np.abs(pt).max() > 1e-6)
    assert changed >= 8


def zero_crossing_program(seed: int) -> str:
    """A random on-axis line of drifts, quadrupoles and sector bends with cavities at
    their zero crossing (``lag`` 0 or 0.5), for ultra-relativistic electrons and 450
    GeV protons (MAD-X text; its sequence is ``zc``)."""
    rng = random.Random(seed)
    defs, places = [], []
    s = 0.5
    for i in range(rng.randint(6, 12)):
        kind, name = rng.choice(["quadrupole", "sbend", "cavity", "cavity", "drift"]), f"z{i}"
        length = rng.uniform(0.2, 12.0)
        if kind == "quadrupole":
            defs.append(f"{name}: quadrupole, l={length!r}, k1={rng.uniform(-0.05, 0.05)!r};")
        elif kind == "sbend":
            defs.append(f"{name}: sbend, l={length!r}, angle={rng.uniform(-0.01, 0.01)!r};")
        elif kind == "cavity":
            length = rng.choice([0.0, 1.0])
            defs.append(f"{name}: rfcavity, l={length!r}, volt={rng.uniform(1.0, 50.0)!r}, "
                        f"freq={rng.uniform(100, 800)!r}, lag={rng.choice([0.0, 0.5])!r};")
        else:
            defs.append(f"{name}: drift, l={length!r};")
        places.append(f"{name}, at={s + length / 2!r};")
        s += length + rng.uniform(0.5, 20.0)
    particle, energy = rng.choice([("positron", 175.0), ("electron", 45.6),
                                   ("electron", 3.0), ("proton", 450.0)])
    return (f"beam, particle={particle}, energy={energy!r};\n" + "\n".join(defs)
            + f"\nzc: sequence, l={s + 0.5!r};\n" + "\n".join(places)
            + "\nendsequence;\nuse, sequence=zc;\n")


@pytest.mark.parametrize("seed", [0, 1] + [pytest.param(k, marks=pytest.mark.slow)
                                           for k in range(2, 6)])
def test_line_orbit_at_cavity_zero_crossings_is_madx(seed):
    """On the axis with cavities at their zero crossing MAD-X's orbit keeps ``t = 0``
    through drifts and bodies (their path-length slip vanishes at ``pt = 0``), so its
    ``pt`` is ``V/(p0 c) sin(2 pi lag)`` alone (1e-20): madcrab's ``t`` and ``pt`` are
    MAD-X's to 1e-20. Computing the slip as ``1 - beta0/beta`` left ``l`` times a
    rounding error in ``t`` (2.5e-15 m after 11 m at 175 GeV), which each cavity turned
    into a ``pt`` up to 6000 times MAD-X's (the FCC-ee line of MAD-X's tests: ``bety``
    1.4e-9 off)."""
    text = zero_crossing_program(seed)
    init = dict(betx=30.0, bety=20.0, alfx=0.5, alfy=-0.3)
    m = cpymad.Madx(stdout=False)
    try:
        m.input(text)
        ref = m.twiss(**init)
        want = {c: np.array(ref[c]) for c in ("t", "pt")}
    finally:
        m.quit()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        table = madcrab.twiss(madcrab.loads(text), chrom=False, **init)
    # (x: MAD-X's dispersion orbit of a pt below 1e-16, which 1 + delta cannot hold)
    for c in ("t", "pt"):
        dev = np.abs(table[c].to_numpy() - want[c]).max()
        assert dev <= 1e-20, (c, dev, text)
