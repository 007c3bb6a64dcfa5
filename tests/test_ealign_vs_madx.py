"""Misalignments (EALIGN, and the elements' own ``dx ... dpsi``) against MAD-X.

Oracle: MAD-X 5.09 (cpymad) on seeded random rings and lines: FODO cells of thick
quadrupoles, sector and rectangular bends (some tilted), thick sextupoles, thin
multipoles (some with a dipole ``knl[0]``, whose exit frame MAD-X turns), kickers and
solenoids; SELECT, FLAG=ERROR by pattern, class, range and FULL; EALIGN with deferred
random values (MAD-X's generator, drawn per node in MAD-X's order), fixed ones and
EOPTION, ADD; permanent misalignments on some definitions. Every TWISS column of the
orbit and the optics, the tunes and (with CHROM) the chromaticities are compared, and a
one-pass TRACK of a few particles.
"""

from __future__ import annotations

import random
import warnings

import numpy as np
import pytest
from corpus import madx_in
from helpers import quick_first, random_error_select

import madcrab
from madcrab.errors import MadcrabError, MadxWarning
from madcrab.optics.twiss import delta_of_pt

pytest.importorskip("cpymad.madx")
from cpymad.madx import Madx  # noqa: E402

COLUMNS = ("x", "px", "y", "py", "t", "betx", "bety", "alfx", "alfy", "mux", "muy", "dx",
           "dpx", "dy", "dpy")


def _ring(seed: int) -> str:
    """A random misaligned ring as a MAD-X program (a line: the same, from initial
    conditions)."""
    rng = random.Random(seed)
    u = rng.uniform
    ncell = rng.randint(2, 4)
    k = u(0.08, 0.14)
    defs = [f"beam, particle={rng.choice(['proton', 'electron'])}, energy={u(2, 20):.3f};",
            f"qf: quadrupole, l=1, k1={k:.5f};", f"qd: quadrupole, l=1, k1={-k:.5f};",
            f"mb: sbend, l=2, angle={u(0.01, 0.05):.5f}, "
            f"tilt={rng.choice([0, 0, u(-0.5, 0.5)]):.4f};",
            f"rb: rbend, l=1.5, angle={u(0.005, 0.03):.5f};",
            f"sx: sextupole, l=0.3, k2={u(-2, 2):.4f};",
            f"mp: multipole, knl={{{rng.choice([0.0, u(-2e-3, 2e-3)]):.6f}, {u(-0.02, 0.02):.5f}, "
            f"{u(-0.5, 0.5):.4f}}}, ksl={{0, {u(-0.01, 0.01):.5f}}};",
            f"kk: kicker, l=0.4, hkick={u(-1e-4, 1e-4):.3e}, vkick={u(-1e-4, 1e-4):.3e};",
            f"so: solenoid, l=0.5, ks={u(-0.05, 0.05):.4f};",
            # permanent misalignments (MAD-X 5.09: the definition's own attributes)
            f"qp: qf, dx={u(-2e-4, 2e-4):.3e}, dpsi={u(-2e-3, 2e-3):.3e};",
            f"mbp: mb, dy={u(-2e-4, 2e-4):.3e}, dtheta={u(-2e-4, 2e-4):.3e};"]
    body, at = [], 0.0
    for c in range(ncell):
        parts = [("qp" if c == 1 else "qf", 1.0), ("sx", 0.3), ("mbp" if c == 0 else "mb", 2.0),
                 ("mp", 0.0), ("kk", 0.4), ("qd", 1.0), ("rb", rng.choice([0.0, 1.5])),
                 ("so", 0.5), ("mb", 2.0)]
        for name, length in parts:
            if name == "rb" and length == 0.0:
                continue
            at += u(0.3, 1.2) + length / 2
            body.append(f"{name}, at={at:.6f};")
            at += length / 2
    total = at + 1.0
    errors = [f"eoption, seed={rng.randint(1, 10**6)};"]
    for _ in range(rng.randint(1, 3)):
        sel = random_error_select(rng, ncell, ["q", "m", "s", "k"],
                                  ["quadrupole", "sbend", "multipole", "qf", "solenoid"],
                                  kicker_range=True)
        values = []
        for att, scale in (("dx", 2e-4), ("dy", 2e-4), ("ds", 1e-3), ("dphi", 2e-4),
                           ("dtheta", 2e-4), ("dpsi", 2e-3)):
            r = rng.random()
            if r < 0.5:
                values.append(f"{att} := {scale:.1e}*gauss()")
            elif r < 0.7:
                values.append(f"{att} = {rng.uniform(-scale, scale):.3e}")
        if rng.random() < 0.3:
            errors.append("eoption, add;")
        errors += ["select, flag=error, clear;", sel,
                   "ealign, " + ", ".join(values or ["dx := 1e-4*ranf()"]) + ";"]
    return "\n".join(defs + [f"ring: sequence, l={total:.6f};"] + body
                     + ["endsequence;", "use, sequence=ring;"] + errors) + "\n"


_LINE_START = dict(betx=12.0, bety=7.0, alfx=0.3, alfy=-0.2, dx=0.4, x=1e-4)


def _madx_twiss(text: str, line: bool, deltaps: tuple[float, ...] = (0.0,)) -> list[dict]:
    """MAD-X's TWISS columns (and a ring's tunes, CHROM's chromaticities) at each of
    ``deltaps``, each in a MAD-X of its own (a second TWISS of a line in one MAD-X
    5.09 session has another ``t``: 7.7e-4 m off at the same ``deltap``); the test is
    skipped when MAD-X finds no optics at one of them."""
    init = _LINE_START if line else {}
    out = []
    for deltap in deltaps:
        at = {"deltap": repr(deltap)} if deltap else {}
        m = Madx(stdout=False)
        try:
            m.input(text)
            try:
                want = m.twiss(**at, **init)
                chrom = m.twiss(chrom=True, **at, **init) if not line else None
            except Exception:    # noqa: BLE001 - an unstable draw: not a test case
                pytest.skip("MAD-X finds no optics for this draw")
            out.append({c: np.asarray(want[c]) for c in COLUMNS} | {
                "q1": want.summary.q1, "q2": want.summary.q2,
                "dq1": chrom.summary.dq1 if chrom else None,
                "dq2": chrom.summary.dq2 if chrom else None})
        finally:
            m.quit()
    return out


def _madcrab_twiss(text: str, line: bool, deltap: float = 0.0):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MadxWarning)
        lat = madcrab.loads(text)
    assert lat.align_errors is not None and np.any(lat.align_errors)
    at = {"deltap": deltap} if deltap else {}
    if line:
        return madcrab.twiss(lat, ring=False, chrom=False, **at, **_LINE_START)
    return madcrab.twiss(lat, **at)


def _compare(text: str, line: bool) -> None:
    want = _madx_twiss(text, line)[0]
    got = _madcrab_twiss(text, line)
    for c in COLUMNS:
        w, g = want[c], np.asarray(got[c])
        assert g.shape == w.shape, c
        orbit = c in ("x", "px", "y", "py", "t")
        scale = max(float(np.abs(w).max()), 1e-6 if orbit else 1e-3)
        err = float(np.abs(g - w).max())
        # measured on 12 rings: the optics within 1.2e-10 of their size, the orbit
        # within 1.6e-8 (MAD-X's closed-orbit search stops there)
        assert err <= (1e-7 if orbit else 1e-9) * scale, (c, err, scale, text)
    if not line:
        for c in ("q1", "q2"):
            assert got.attrs[c] == pytest.approx(want[c], abs=1e-9), c
        for c in ("dq1", "dq2"):   # MAD-X's CHROM: finite differences of 1e-6 in deltap
            assert got.attrs[c] == pytest.approx(want[c], abs=1e-6), c


#: off momentum, measured on the rings and lines of :func:`_ring` (seeds 0-11, deltap =
#: +-3e-3, MAD-X 5.09; the rings stable at both) with the frame changes applied in the
#: probe's coordinates: the orbit within 7.5e-11 of its size, ``t`` within 2.5e-8 m
#: (1.8e-8 without any error), betas, alphas and phases within 1.6e-10, the dispersion
#: within 8e-9 of its size (as without errors), the tunes 5e-11, the chromaticities
#: 2.7e-9. With the frame changes on the canonical momenta (madcrab before) ring 0 at
#: -3e-3 had its orbit 6.4e-7 of its size off, ``t`` 9.2e-7 m, ``betx`` 2e-7 and ``dq1``
#: 2.8e-6; ring 4 ``dq2`` 3e-7, ring 8 its orbit 1.6e-7.
_OFF_MOMENTUM = {"orbit": 1e-9, "t": 5e-8, "optics": 1e-9, "dispersion": 2e-8,
                 "q": 1e-9, "dq": 1e-8}


def _compare_off_momentum(text: str, line: bool, deltap: float) -> None:
    """TWISS at ``deltap`` within :data:`_OFF_MOMENTUM` (a ring: MAD-X's optics stable
    at ``-deltap`` too, else not a test case: near its stability limit MAD-X's closed
    orbit converges less, 7.5e-9 of its size at 3e-3 on ring 2, unstable at -3e-3)."""
    tol = _OFF_MOMENTUM
    want = _madx_twiss(text, line, (deltap,) if line else (deltap, -deltap))[0]
    got = _madcrab_twiss(text, line, deltap)
    for c in COLUMNS:
        w, g = want[c], np.asarray(got[c])
        err = float(np.abs(g - w).max())
        if c == "t":
            assert err <= tol["t"], (c, err, text)
            continue
        orbit = c in ("x", "px", "y", "py")
        scale = max(float(np.abs(w).max()), 1e-6 if orbit else 1e-3)
        kind = "orbit" if orbit else "dispersion" if c in ("dx", "dpx", "dy", "dpy") \
            else "optics"
        assert err <= tol[kind] * scale, (c, err, scale, text)
    if not line:
        for c in ("q1", "q2"):
            assert got.attrs[c] == pytest.approx(want[c], abs=tol["q"]), c
        for c in ("dq1", "dq2"):
            assert got.attrs[c] == pytest.approx(want[c], abs=tol["dq"]), c


@pytest.mark.parametrize("seed", range(3))
def test_misaligned_ring_twiss_is_madx(seed):
    _compare(_ring(seed), line=False)


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(3, 16))
def test_misaligned_ring_twiss_is_madx_more(seed):
    _compare(_ring(seed), line=False)


@pytest.mark.parametrize("seed", [100, pytest.param(101, marks=pytest.mark.slow),
                                  pytest.param(102, marks=pytest.mark.slow)])
def test_misaligned_line_twiss_is_madx(seed):
    _compare(_ring(seed), line=True)


@pytest.mark.slow
@pytest.mark.parametrize(("seed", "deltap"), [(0, -3e-3), (4, 3e-3), (3, -3e-3), (8, 3e-3)])
def test_misaligned_ring_off_momentum_is_madx(seed, deltap):
    """MAD-X's TWISS at ``deltap``: the frame changes move its orbit in the probe's
    coordinates (``px / (1 + deltap)``, ``pt = 0``), CHROM's second TWISS at
    ``deltap + 1e-6`` too; its ``dtbyds`` from the maps about the axis."""
    _compare_off_momentum(_ring(seed), line=False, deltap=deltap)


@pytest.mark.parametrize(("seed", "deltap"), quick_first([(0, 3e-3), (2, -3e-3), (5, 3e-3)], 1))
def test_misaligned_line_off_momentum_is_madx(seed, deltap):
    _compare_off_momentum(_ring(seed), line=True, deltap=deltap)


@pytest.mark.parametrize("deltap", quick_first([0.0, -3e-3], 1))
def test_t_through_misaligned_thin_multipoles_is_madx(deltap):
    """A thin multipole without ``knl[0]``, ``ksl[0]`` has no path length of its own,
    but misaligned its frame changes still move ``t`` (by ``-ds / beta`` and back in
    ``tmali1``, ``tmali2``, with the orbit's slopes and ``dphi``, ``dtheta`` in between):
    MAD-X's ``t`` (it was left out: 1.1e-3 m off for a lone ``ds = 1e-3``)."""
    text = """beam, particle=proton, energy=2;
mq: multipole, knl={0, 0.05, 0.3}, ksl={0, 0.01};
d: drift, l=1.5;
lin: sequence, l=12; mq, at=2; mq, at=5; mq, at=8; mq, at=11; endsequence;
use, sequence=lin;
eoption, seed=11; select, flag=error, class=multipole;
ealign, dx := 2e-4*gauss(), dy := 2e-4*gauss(), ds := 1e-3*gauss(),
        dphi := 2e-4*gauss(), dtheta := 2e-4*gauss(), dpsi := 2e-3*gauss();
"""
    want = _madx_twiss(text, True, (deltap,))[0]
    got = _madcrab_twiss(text, True, deltap)
    # measured: within 5.2e-18 m (t) and 1.5e-18 (the orbit) of MAD-X's
    for c in ("x", "px", "y", "py", "t"):
        assert np.abs(np.asarray(got[c]) - want[c]).max() <= 1e-15, c


def test_one_pass_track_is_madx():
    """MAD-X TRACK, ONEPASS through a misaligned line (thick quadrupoles and bends, thin
    multipoles, kickers): each particle's end coordinates. MAD-X TRACK leaves drifts
    aligned (a drift's errors are not applied), as madcrab's tracker."""
    text = """beam, particle=proton, energy=7;
qf: quadrupole, l=1, k1=0.1; qd: quadrupole, l=1, k1=-0.1;
mb: sbend, l=2, angle=0.02; mp: multipole, knl={0.001, 0.01, 0.3}, ksl={0, 0.002};
kk: kicker, l=0, hkick=2e-5;
lin: sequence, l=30; qf, at=2; mb, at=5; mp, at=7; kk, at=8; qd, at=10; mb, at=14;
qf, at=18; mp, at=20; qd, at=25; endsequence;
use, sequence=lin;
eoption, seed=4;
select, flag=error, full;
ealign, dx := 2e-4*gauss(), dy := 2e-4*gauss(), ds := 1e-3*gauss(),
        dphi := 3e-4*gauss(), dtheta := 3e-4*gauss(), dpsi := 2e-3*gauss();
"""
    starts = [(1e-3, 0.0, -5e-4, 1e-5, 0.0, 0.0), (0.0, 2e-5, 3e-4, 0.0, 1e-3, 1e-3),
              (-2e-3, -1e-5, 0.0, 2e-5, -2e-3, -5e-4)]
    m = Madx(stdout=False)
    try:
        m.input(text)
        m.command.track(onepass=True, dump=False)
        for x, px, y, py, t, pt in starts:
            m.command.start(x=x, px=px, y=y, py=py, t=t, pt=pt)
        m.command.run(turns=1)
        m.command.endtrack()
        tab = m.table["tracksumm"]
        end = np.array([[tab[c][i] for c in ("x", "px", "y", "py", "t", "pt")]
                        for i in range(len(tab["x"])) if tab["turn"][i] == 1])
    finally:
        m.quit()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MadxWarning)
        lat = madcrab.loads(text)
    beam = lat.beam
    coords = np.array(starts, dtype=float).T

    def track(lattice):
        p = madcrab.Particles(beam, x=coords[0], px=coords[1], y=coords[2], py=coords[3],
                              z=coords[4] * beam.beta, delta=delta_of_pt(coords[5], 0.0, beam))
        madcrab.Tracker(lattice).track(p, turns=1, monitor=False)
        return np.array([p.x, p.px, p.y, p.py]).T

    got = track(lat)
    # the aligned line's tracking agrees with MAD-X's to ~1e-8 of the coordinates (its
    # thick maps): the same bound here, far below what the misalignments move
    tol = 1e-7 * np.abs(end[:, :4]).max()
    assert np.abs(got - end[:, :4]).max() <= tol, (got, end[:, :4])
    lat.align_errors = None
    assert np.abs(track(lat) - end[:, :4]).max() > 100 * tol


def test_use_discards_errors_and_clear_keeps_them():
    """A new USE discards the errors (MAD-X expands the sequence again); SELECT, CLEAR
    forgets the selection only; the ``$end`` marker is never selected; monitor errors
    (MREX ...) are warned about."""
    head = ("beam; q: quadrupole, l=1, k1=0.1; s: sequence, l=10; q, at=2; q, at=6; "
            "endsequence; use, sequence=s;\n")
    lat = madcrab.loads(head + "select, flag=error, full; ealign, dx=1e-3;"
                        "select, flag=error, clear; ealign, dy=1e-3;")
    errors = lat.align_errors
    assert errors[:, 0].tolist() == [1e-3] * (len(lat) - 1) + [0.0]   # all but $end
    assert not errors[:, 1].any()
    lat = madcrab.loads(head + "select, flag=error, full; ealign, dx=1e-3; use, sequence=s;")
    assert lat.align_errors is None
    with pytest.warns(MadxWarning, match="MREX"):
        madcrab.loads(head + "select, flag=error, full; ealign, dx=1e-3, mrex=1e-4;")
    lat = madcrab.loads(head + 'select, flag=error, range="q[2]"; ealign, dx=1e-3;')
    assert np.flatnonzero(lat.align_errors[:, 0]).tolist() == [lat.index("q:2")]


def test_errors_that_no_longer_fit_the_lattice_are_refused():
    """``align_errors`` has a row per element: after elements were added the misaligned
    nodes cannot be known, a clear error (not a wrong optics)."""
    lat = madcrab.loads("beam; q: quadrupole, l=1, k1=0.1; s: sequence, l=10; q, at=2; "
                        "endsequence; use, sequence=s; select, flag=error, full; "
                        "ealign, dx=1e-3;")
    lat.elements.append(lat.elements[1])
    with pytest.raises(MadcrabError, match="align_errors"):
        madcrab.twiss(lat, ring=False, betx=1, bety=1)


def test_written_errors_are_read_back_by_madx(tmp_path):
    """``to_madx`` writes the EALIGN errors node by node (``range = name[k]``): MAD-X
    reading the written file finds madcrab's orbit, and madcrab reading it back its own
    errors."""
    text = _ring(3)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MadxWarning)
        lat = madcrab.loads(text)
        path = tmp_path / "written.madx"
        lat.to_madx(path)
        again = madcrab.loads(path.read_text())
    assert np.array_equal(again.align_errors, lat.align_errors)
    got = madcrab.twiss(lat)
    with madx_in(tmp_path, 'call, file="written.madx";') as m:
        want = m.twiss()
        x, y = np.asarray(want["x"]), np.asarray(want["y"])
    assert np.abs(x).max() > 1e-6
    assert np.abs(np.asarray(got["x"]) - x).max() <= 1e-7 * np.abs(x).max()
    assert np.abs(np.asarray(got["y"]) - y).max() <= 1e-7 * max(np.abs(y).max(), 1e-6)


def test_xtrack_export_refuses_misalignments():
    """xtrack gets no silently aligned copy of a misaligned lattice."""
    pytest.importorskip("xtrack")
    lat = madcrab.loads("beam; q: quadrupole, l=1, k1=0.1, dy=1e-4; s: sequence, l=10; "
                        "q, at=2; endsequence;")
    with pytest.raises(MadcrabError, match="misaligned"):
        madcrab.to_xtrack(lat)


def test_centre_of_a_misaligned_quadrupole_is_madx():
    """TWISS, CENTRE inside a displaced and turned thick quadrupole: MAD-X takes the
    centre after the entrance frame change (the orbit ``x - dx`` there, not the
    aligned element's)."""
    text = """beam, particle=proton, energy=10;
qf: quadrupole, l=1, k1=0.12; qd: quadrupole, l=1, k1=-0.12; mb: sbend, l=2, angle=0.04;
ring: sequence, l=20; qf, at=1; mb, at=3.5; qd, at=6; qf, at=11; mb, at=15; qd, at=17.5;
endsequence; use, sequence=ring;
eoption, seed=7; select, flag=error, class=quadrupole;
ealign, dx := 3e-4*gauss(), dy := 2e-4*gauss(), dtheta := 1e-4*gauss();
"""
    m = Madx(stdout=False)
    try:
        m.input(text)
        want = m.twiss(centre=True)
        want = {c: np.asarray(want[c]) for c in ("x", "y", "betx", "bety", "dx")}
    finally:
        m.quit()
    lat = madcrab.loads(text)
    got = madcrab.twiss(lat, centre=True)
    quads = [i for i, e in enumerate(lat.elements) if e.keyword == "quadrupole"]
    for c, w in want.items():
        err = np.abs(np.asarray(got[c])[quads] - w[quads]).max()
        assert err <= 1e-9 * np.abs(w).max(), (c, err)


@pytest.mark.parametrize("seed", [0, pytest.param(4, marks=pytest.mark.slow)])
def test_compiled_orbit_of_a_misaligned_ring_is_numpys(seed, monkeypatch):
    """The compiled orbit engine runs a misaligned node's frame changes as affine
    operations around its own (the small rings above take the NumPy engine): the same
    orbits as the NumPy engine, at fixed momentum and in 6-D, and the same twiss."""
    from madcrab.tracking import orbit
    from madcrab.tracking.orbit import track_orbit

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MadxWarning)
        lat = madcrab.loads(_ring(seed))
    start = np.array([1e-3, 2e-5, -5e-4, 1e-5, 1e-3, 3e-4])
    for fixed in (True, False):
        a = track_orbit(lat, start, fixed_momentum=fixed, engine="numba")
        b = track_orbit(lat, start, fixed_momentum=fixed, engine="numpy")
        assert np.allclose(a, b, rtol=0, atol=1e-14), fixed
    plan = orbit.orbit_plan(lat, "numba")
    compiled = {i for kind, item in plan.parts[True] if kind == "ops" for i in item[1]}
    assert compiled & set(lat.misalignments()[0].tolist())   # not all called
    # called only where the family has no operations (a solenoid), misaligned or not:
    # the bends' second-order terms and off-momentum maps are taken in the engine too
    called = [item for kind, item in plan.parts[True] if kind == "call"]
    assert all(lat.elements[i].orbit_ops(lat.beam) is None for i in called), called
    monkeypatch.setattr(orbit, "COMPILED_MIN_ELEMENTS", 0)
    fast = madcrab.twiss(lat)
    monkeypatch.setattr(orbit, "COMPILED_MIN_ELEMENTS", 10**9)
    slow = madcrab.twiss(lat)
    for c in ("x", "px", "y", "py", "betx", "bety", "dx"):
        assert np.allclose(fast[c], slow[c], rtol=1e-10, atol=1e-15), c
