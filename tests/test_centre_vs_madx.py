"""``twiss(..., centre=True)`` against MAD-X 5.09's ``TWISS, CENTRE`` (cpymad), family by
family, on seeded random rings and lines.

Oracle: MAD-X's TWISS, CENTRE of the same MAD-X text. Each generated lattice is a FODO
ring (stable by construction) whose drifts hold thick elements of every family MAD-X
cuts at the centre (HKICKER VKICKER KICKER TKICKER, SOLENOID, ELSEPARATOR, SBEND and
RBEND with edges, fringe fields, gradient and tilt, tilted and skew QUADRUPOLEs,
SEXTUPOLE, OCTUPOLE, drift-like MONITOR INSTRUMENT COLLIMATOR) and some it does not
(MATRIX), with random lengths, strengths, tilts and positions; the kickers make an orbit
through all of them. The RF and crab cavities are in a line (given initial conditions,
MAD-X moves the orbit's ``pt`` through them).

Compared at every row of a thick element: the orbit ``x px y py t pt``, the
Edwards-Teng functions ``betx alfx mux bety alfy muy`` and ``r11 r12 r21 r22``, the
dispersion ``dx dpx dy dpy``. The tolerance of a column at an element's centre is
``1e-9`` (``betx bety`` relative) plus ten times how far madcrab's exit rows around the
element (this one and the one before) are from MAD-X's in that column without CENTRE:
where the two codes' element maps agree to round-off (everything but the cavities and
the strongly coupled corners) that is 1e-9; where they differ at the ends (a cavity's
``pt``, documented in ``docs/physics.md``) the centre may differ as much, no more. A
wrong centre rule moves its column by far more: a kick not halved by half the kick in
``px`` (1e-4), a solenoid at the wrong length ``betx`` by 1e-2 relative, a bend that
keeps its exit edge ``alfx`` by ``beta h tan(e2)`` (1e-3).
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

cpymad = pytest.importorskip("cpymad.madx")

import madcrab  # noqa: E402

#: the columns compared (MAD-X's names)
COLUMNS = ("x", "px", "y", "py", "t", "pt", "betx", "alfx", "mux", "bety", "alfy", "muy",
           "dx", "dpx", "dy", "dpy", "r11", "r12", "r21", "r22")
#: the absolute tolerance at a centre where the exits agree to round-off
TOL = 1e-9

#: the families in the drifts of a generated ring: MAD-X text from a random generator
#: (name, length)
FAMILIES = {
    "hkicker": lambda r: f"hkicker, l={r.uniform(0.2, 0.8):.4f}, kick={r.normal(0, 1e-4):.4e}",
    "vkicker": lambda r: f"vkicker, l={r.uniform(0.2, 0.8):.4f}, kick={r.normal(0, 1e-4):.4e}",
    "kicker": lambda r: (f"kicker, l={r.uniform(0.2, 0.8):.4f}, hkick={r.normal(0, 1e-4):.4e}"
                         f", vkick={r.normal(0, 1e-4):.4e}, tilt={r.uniform(-0.3, 0.3):.4f}"),
    "tkicker": lambda r: (f"tkicker, l={r.uniform(0.2, 0.8):.4f}, hkick={r.normal(0, 1e-4):.4e}"
                          f", vkick={r.normal(0, 1e-4):.4e}"),
    "solenoid": lambda r: f"solenoid, l={r.uniform(0.5, 2.0):.4f}, ks={r.uniform(-0.06, 0.06):.4f}",
    "elseparator": lambda r: (f"elseparator, l={r.uniform(0.5, 1.5):.4f}, "
                              f"ex={r.uniform(-0.5, 0.5):.4f}, ey={r.uniform(-0.5, 0.5):.4f}, "
                              f"tilt={r.uniform(-0.3, 0.3):.4f}"),
    "sbend": lambda r: (f"sbend, l={r.uniform(1.0, 2.5):.4f}, angle={r.uniform(-0.08, 0.08):.4f}"
                        f", e1={r.uniform(-0.05, 0.05):.4f}, e2={r.uniform(-0.05, 0.05):.4f}, "
                        f"fint={r.uniform(0, 0.7):.3f}, hgap={r.uniform(0, 0.03):.4f}, "
                        f"k1={r.uniform(-0.03, 0.03):.4f}, tilt={r.uniform(-0.05, 0.05):.4f}"),
    "rbend": lambda r: (f"rbend, l={r.uniform(1.0, 2.0):.4f}, angle={r.uniform(-0.06, 0.06):.4f}"
                        f", e1={r.uniform(-0.03, 0.03):.4f}, fint={r.uniform(0, 0.5):.3f}, "
                        f"hgap={r.uniform(0, 0.03):.4f}"),
    "quadrupole": lambda r: (f"quadrupole, l={r.uniform(0.3, 1.0):.4f}, "
                             f"k1={r.uniform(-0.05, 0.05):.4f}, k1s={r.uniform(-0.01, 0.01):.4f}"
                             f", tilt={r.uniform(-0.3, 0.3):.4f}"),
    "sextupole": lambda r: (f"sextupole, l={r.uniform(0.2, 0.6):.4f}, k2={r.uniform(-3, 3):.3f}"
                            f", k2s={r.uniform(-1, 1):.3f}, tilt={r.uniform(-0.3, 0.3):.4f}"),
    "octupole": lambda r: (f"octupole, l={r.uniform(0.2, 0.6):.4f}, k3={r.uniform(-50, 50):.2f}"
                           f", k3s={r.uniform(-20, 20):.2f}, tilt={r.uniform(-0.3, 0.3):.4f}"),
    "monitor": lambda r: f"monitor, l={r.uniform(0.1, 0.5):.4f}",
    "instrument": lambda r: f"instrument, l={r.uniform(0.1, 0.5):.4f}",
    "rcollimator": lambda r: f"rcollimator, l={r.uniform(0.1, 0.5):.4f}",
    "matrix": lambda r: (f"matrix, l={r.uniform(0.2, 0.6):.4f}, rm11=1, rm12=0.3, rm22=1, "
                         "rm33=1, rm34=0.3, rm44=1, rm55=1, rm66=1"),
}
#: MAD-X's keyword in the table of each family
KEYWORD = {"tkicker": "tkicker", "rcollimator": "rcollimator"}


def random_ring(seed: int, ncell: int = 8, families=tuple(FAMILIES)) -> str:
    """A FODO ring of ``ncell`` 12 m cells (phase advance 70 to 80 degrees) with the
    thick elements of ``families`` at random places in its drifts (each at least
    once), and MAD-X's BEAM and USE."""
    r = np.random.default_rng(seed)
    defs, placed = [], []
    fams = list(families)
    picks = fams + list(r.choice(fams, size=max(0, 2 * ncell - len(fams))))
    r.shuffle(picks)
    for k, fam in enumerate(picks):
        defs.append(f"e{k}: {FAMILIES[fam](r)};")
    kf, kd = r.uniform(0.32, 0.36), -r.uniform(0.32, 0.36)
    defs.append(f"qf: quadrupole, l=0.6, k1={kf:.4f}; qd: quadrupole, l=0.6, k1={kd:.4f};")
    at = []
    slots = iter(picks)
    for c in range(ncell):
        s0 = 12.0 * c
        at.append(("qf", s0))
        at.append(("qd", s0 + 6.0))
        for lo in (s0 + 0.6, s0 + 6.6):   # one element in each 5.4 m drift, or none
            k = len(placed)
            if k < len(picks):
                name = f"e{k}"
                placed.append(next(slots))
                at.append((name, lo + r.uniform(0.05, 2.5)))
    body = "".join(f"{n}, at={s:.4f}; " for n, s in sorted(at, key=lambda a: a[1]))
    return ("\n".join(defs) + f"\nring: sequence, l={12.0 * ncell}, refer=entry;\n{body}\n"
            "endsequence;\nbeam, particle=proton, energy=10;\nuse, sequence=ring;\n")


def _madx(text: str, **twiss) -> tuple[dict, dict] | None:
    """MAD-X's TWISS without and with CENTRE (one process), None when it fails."""
    if "deltap" in twiss:   # cpymad takes it as an expression
        twiss = {**twiss, "deltap": repr(float(twiss["deltap"]))}
    m = cpymad.Madx(stdout=False)
    try:
        m.input(text)
        out = []
        for centre in (False, True):
            try:
                tw = m.twiss(tolerance=1e-15, centre=centre, **twiss)
            except cpymad.TwissFailed:
                return None
            out.append({c: np.asarray(tw[c]) for c in ("keyword", "l", "s", *COLUMNS)})
        return out[0], out[1]
    finally:
        m.quit()


def _madcrab(text: str, **twiss):
    """madcrab's twiss without and with ``centre``."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", madcrab.MadxWarning)
        warnings.simplefilter("ignore", madcrab.MadcrabWarning)
        lat = madcrab.loads(text)
        return (madcrab.twiss(lat, chrom=False, **twiss),
                madcrab.twiss(lat, chrom=False, centre=True, **twiss))


def centre_deviations(text: str, **init) -> dict[str, np.ndarray] | None:
    """Per column, at every thick element: how far madcrab's centre row is from MAD-X's
    beyond the tolerance (``|dev| - tol``: > 0 fails), and the keywords; None when
    MAD-X finds no optics."""
    ref = _madx(text, **init)
    if ref is None:
        return None
    exits, centres = ref
    mine_exit, mine = _madcrab(text, **init)
    thick = exits["l"] > 0
    out: dict[str, np.ndarray] = {"keyword": np.asarray(exits["keyword"])[thick]}
    np.testing.assert_allclose(mine["s"], centres["s"], rtol=0, atol=1e-9)
    for c in COLUMNS:
        scale = np.maximum(np.abs(exits[c]), 1.0) if c in ("betx", "bety") else 1.0
        exit_dev = np.abs(mine_exit[c].to_numpy() - exits[c]) / scale
        around = np.maximum(exit_dev, np.concatenate([[exit_dev[-1]], exit_dev[:-1]]))
        scale_c = np.maximum(np.abs(centres[c]), 1.0) if c in ("betx", "bety") else 1.0
        dev = np.abs(mine[c].to_numpy() - centres[c]) / scale_c
        out[c] = (dev - (TOL + 10 * around))[thick]
    return out


def _failures(dev: dict[str, np.ndarray]) -> list[str]:
    bad = []
    for c in COLUMNS:
        for k in np.flatnonzero(dev[c] > 0):
            bad.append(f"{dev['keyword'][k]}: {c} {dev[c][k]:.3g} beyond tolerance")
    return bad


#: every family but the separator: the two codes' exit rows agree to 1e-10 or better on
#: these rings (the separator's exits differ by up to 1e-6 in beta, see its own test)
RING_FAMILIES = tuple(f for f in FAMILIES if f != "elseparator")
#: seeds whose rings MAD-X finds optics for (the others draw an unstable ring)
QUICK_SEEDS = [1]
SLOW_SEEDS = [2, 4, 5, 7, 8, 9, 10, 12, 13]


@pytest.mark.parametrize(("seed", "bv", "deltap"), [
    *((s, 1, 0.0) for s in QUICK_SEEDS),
    *(pytest.param(s, 1, 0.0, marks=pytest.mark.slow) for s in SLOW_SEEDS),
    pytest.param(1, -1, 0.0, marks=pytest.mark.slow),
    pytest.param(2, -1, 0.0, marks=pytest.mark.slow),
    pytest.param(1, 1, 1e-3, marks=pytest.mark.slow)])
def test_centre_of_every_family_in_a_random_ring_is_madx(seed, bv, deltap):
    """Every family of :data:`RING_FAMILIES` at least once per ring, with an orbit from
    the kickers: every column at every thick element's centre is MAD-X's; also for
    ``BEAM, BV = -1`` (a skew quadrupole's frame turns by 90 degrees: MAD-X's
    ``atan2(-k1s, -k1)``) and off momentum (where the exits themselves differ by up to
    1e-5 in ``beta``, the tolerance follows)."""
    text = random_ring(seed, families=RING_FAMILIES)
    if bv != 1:
        text = text.replace("energy=10;", f"energy=10, bv={bv};")
    dev = centre_deviations(text, **({"deltap": deltap} if deltap else {}))
    assert dev is not None, "MAD-X finds no optics for this ring"
    seen = set(np.char.lower(dev["keyword"].astype(str)))
    assert {KEYWORD.get(f, f) for f in RING_FAMILIES} <= seen
    assert not _failures(dev), _failures(dev)


@pytest.mark.slow
@pytest.mark.parametrize("seed", [1, 2])
def test_centre_of_a_tilted_separator_is_madx(seed):
    """ELSEPARATORs with ``ex``, ``ey`` and ``tilt`` among kickers: MAD-X's centre is
    tmsep at half length, the orbit left in the field's frame (``tilt - atan2(ex,
    ey)``). The exit rows differ from MAD-X's by up to 1e-6 (relative, ``betx``) here,
    and so may the centres (the tolerance follows the exits); the orbit's frame is a
    difference of ``tilt * y`` (1e-4 m)."""
    text = random_ring(seed, ncell=4, families=("elseparator", "kicker", "hkicker"))
    dev = centre_deviations(text)
    assert dev is not None, "MAD-X finds no optics for this ring"
    assert "elseparator" in set(np.char.lower(dev["keyword"].astype(str)))
    assert not _failures(dev), _failures(dev)


CAVITY_LINE = """qf: quadrupole, l=0.6, k1=0.43; qd: quadrupole, l=0.6, k1=-0.43;
rf: rfcavity, l={lrf}, volt={volt}, lag={lag}, freq=400;
cc: crabcavity, l={lcc}, volt={vcc}, lag={lcag}, freq=400;
hk: hkicker, l=0.4, kick={kick};
cavs: sequence, l=36, refer=entry;
qf, at=0; hk, at=1; rf, at=2; qd, at=6; cc, at=8; qf, at=12; rf, at=14; qd, at=18;
qf, at=24; cc, at=26; qd, at=30;
endsequence;
beam, particle=proton, energy=10;
use, sequence=cavs;
"""


@pytest.mark.parametrize("seed", [0, pytest.param(1, marks=pytest.mark.slow),
                                  pytest.param(2, marks=pytest.mark.slow)])
def test_centre_of_cavities_in_a_line_is_madx(seed):
    """RF and crab cavities off their zero crossing in a line: MAD-X's centre of an RF
    cavity is after its kick (half the drift, the kick: ``pt`` changed), of a crab
    cavity the crab cavity of half the length (a quarter of drift, the whole kick);
    their orbit ``x px t pt`` and optics at the centre are MAD-X's."""
    r = np.random.default_rng(seed)
    text = CAVITY_LINE.format(lrf=f"{r.uniform(0.5, 2):.3f}", volt=f"{r.uniform(1, 8):.3f}",
                              lag=f"{r.uniform(-0.2, 0.2):.4f}", lcc=f"{r.uniform(0.5, 2):.3f}",
                              vcc=f"{r.uniform(0.5, 3):.3f}", lcag=f"{r.uniform(-0.2, 0.2):.4f}",
                              kick=f"{r.normal(0, 2e-4):.3e}")
    init = {"betx": 12.0, "bety": 9.0, "alfx": 0.4, "alfy": -0.3, "x": 1e-3, "px": 1e-4,
            "y": -5e-4, "py": 5e-5, "dx": 0.2, "dpx": 0.01, "t": 2e-3}
    dev = centre_deviations(text, **init)
    assert dev is not None
    assert not _failures(dev), _failures(dev)


MISALIGNED = """beam, particle=proton, energy=10;
qf: quadrupole, l=1, k1=0.12; qd: quadrupole, l=1, k1=-0.12; mb: sbend, l=2, angle=0.04;
mq: multipole, knl={0, 0.02, 0.1}, ksl={0, 0.01}; hk: hkicker, l=0.4, kick=1e-4;
mx: matrix, l=0.5, rm11=1, rm12=0.5, rm22=1, rm33=1, rm34=0.5, rm44=1, rm55=1, rm66=1;
ring: sequence, l=20; qf, at=1; hk, at=2; mb, at=3.6; mq, at=5; qd, at=6; qf, at=11;
mx, at=13; mb, at=15; qd, at=17.5;
endsequence; use, sequence=ring;
eoption, seed={seed};
select, flag=error, class=multipole; select, flag=error, class=hkicker;
select, flag=error, class=matrix; select, flag=error, class=sbend;
ealign, dx := 3e-4*gauss(), dy := 2e-4*gauss(), dpsi := 1e-2*gauss(),
        dtheta := 1e-4*gauss();
"""


@pytest.mark.slow
@pytest.mark.parametrize("seed", [7, 8])
def test_centre_of_misaligned_elements_is_madx(seed):
    """EALIGN on a kicker, bends, a thin MULTIPOLE and a thick MATRIX: MAD-X's centre
    row is after the entrance frame change (tmali1), then the element's centre rule; an
    element it does not cut (the thin multipole, the matrix) whole, before the exit
    frame change, ``t`` with the frame change's own."""
    dev = centre_deviations(MISALIGNED.replace("{seed}", str(seed)))
    assert dev is not None
    assert not _failures(dev), _failures(dev)
