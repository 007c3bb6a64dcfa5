"""The ``t``, ``pt`` columns of madcrab's TWISS table against live MAD-X (cpymad).

MAD-X's TWISS moves its orbit vector ``(x, px, y, py, t, pt)`` through every element
with the element's second-order map (tmtrak). In 4-D (no RF, ``twiss, deltap=...``) the
momentum offset is in MAD-X's probe particle, not in the orbit: ``pt = 0`` along the
ring, and ``t = -c dt`` collects the orbit's path length and time of flight relative to
the probe, plus ``l dtbyds`` per thick element. madcrab computes both from its own
orbit (:func:`madcrab.optics.twiss.orbit_t_pt`).

The generated rings have drifts, sector and rectangular bends (edges, gradients,
sextupole components, fringe fields, tilts: the bends of ``test_madx_physics``),
quadrupoles, thick sextupoles, thin and thick kickers, thin multipoles, at momentum
offsets and at low and high energy (``beta0`` from 0.3 to 1).
Tolerances (measured):

- on momentum, with a kicker orbit through everything: 1e-9 m (agreement 1e-13 m, with
  MAD-X's second-order path terms of the bends; without them 3e-9 m per bend);
- off momentum without bends: 1e-9 m;
- off momentum with bends: madcrab's orbit through a bend off momentum is the exact
  solution of its equations, MAD-X's its truncated map; the ``x`` orbits differ by up to
  ~1e-7 m for the angles drawn here (0.005-0.08 rad), and ``t`` follows the orbit
  (measured up to 6e-8 m): the check is 1e-9 m plus the ``x`` difference.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, assume, given, settings
from hypothesis import strategies as st
from test_madx_physics import _num, _signed, bend

import madcrab
from madcrab.optics.twiss import madx_dtbyds

cpymad = pytest.importorskip("cpymad.madx")


def madx_table(text: str, tmp_path=None, **twiss):
    """MAD-X's twiss table (a DataFrame) after ``text`` with ``TWISS`` of ``twiss``
    (``deltap`` as a string), and (with ``tmp_path``) the ``dtbyds`` of its probe that
    MAD-X's debug output prints, and whether a tune is within 0.01 of a half integer;
    None when TWISS fails."""
    out = None if tmp_path is None else open(tmp_path / "madx.out", "w")
    m = cpymad.Madx(stdout=out if out is not None else False)
    try:
        m.input(text)
        if out is not None:
            m.input("option, debug;")
        try:
            m.twiss(tolerance=1e-15, **twiss)
        except cpymad.TwissFailed:
            return None
        df = m.table.twiss.dframe().reset_index(drop=True)
        tunes = [float(m.table.summ[q][0]) for q in ("q1", "q2")]
    finally:
        m.quit()
        if out is not None:
            out.close()
    near_half = any(abs(2 * q - round(2 * q)) < 0.02 for q in tunes)
    if out is None:
        return df
    lines = (tmp_path / "madx.out").read_text().splitlines()
    dtbyds = [float(ln.split("dtbyds=")[1]) for ln in lines if "dtbyds=" in ln]
    return df, dtbyds[-1], near_half


def madcrab_table(text: str, **kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", madcrab.MadxWarning)
        warnings.simplefilter("ignore", madcrab.MadcrabWarning)
        lat = madcrab.loads(text)
        return lat, madcrab.twiss(lat, **kwargs)


def check_t_pt(text: str, deltap: float, chrom: bool, has_bends: bool, tmp_path) -> bool:
    """``t``, ``pt`` along the ring against MAD-X's. ``t`` is split in MAD-X's
    ``s dtbyds`` (the probe's slip, compared on its own) and the orbit's path part.
    False (not counted) when MAD-X finds no orbit, or when madcrab finds the ring
    unstable within 0.01 of a half-integer tune (the two codes' stability verdicts may
    then differ; not what is tested here)."""
    res = madx_table(text, tmp_path, deltap=repr(deltap), chrom=chrom)
    if res is None:
        return False
    mx, dtbyds_mx, near_half = res
    try:
        lat, tw = madcrab_table(text, deltap=deltap, chrom=chrom)
    except madcrab.UnstableLatticeError:
        if near_half:
            return False
        pytest.fail(f"madcrab finds the ring unstable, MAD-X does not:\n{text}")
    assert len(tw) == len(mx)
    # 4-D: the orbit's pt is 0 in both codes (the offset is MAD-X's probe's)
    assert np.all(mx["pt"].to_numpy() == 0.0)
    assert np.all(tw["pt"].to_numpy() == 0.0)
    t_mx = mx["t"].to_numpy()
    assert np.abs(t_mx).max() > 1e-7                # the path length is real
    dtbyds = madx_dtbyds(lat, deltap)
    if deltap == 0.0:
        assert dtbyds == dtbyds_mx == 0.0
    # the probe's slip: exact without bends; with bends MAD-X's chromatic bend map
    # (its z row) differs from madcrab's at second order in deltap
    rel = DTBYDS_REL_BENDS if has_bends else 1e-8
    # (plus 1e-13: at 450 GeV dtbyds is 4e-9 and the slope's rounding 2e-14)
    assert abs(dtbyds - dtbyds_mx) <= rel * abs(dtbyds_mx) + 1e-13, (dtbyds, dtbyds_mx, text)
    s = tw["s"].to_numpy()
    path_mc = tw["t"].to_numpy() - s * dtbyds
    path_mx = t_mx - s * dtbyds_mx
    dev = np.abs(path_mc - path_mx).max()
    tol = 1e-9
    if deltap != 0.0 and has_bends:
        # the orbits' difference, and the bends' path off momentum: madcrab's z of the
        # exact linear body against MAD-X's z row at deltap (its first-order dh terms);
        # with the bend orbit at deltap now MAD-X's (x to 1e-11 m) this shows: 1.1e-8 m
        # over a t of 5.3e-2 m (2.1e-7 of it) measured at deltap = -2e-3
        tol += max(float(np.abs(tw["x"].to_numpy() - mx["x"].to_numpy()).max()),
                   T_PATH_REL_BENDS * float(np.abs(t_mx).max()))
    assert dev <= tol, (f"t off MAD-X's by {dev:.3e} m (tolerance {tol:.3e}, max |t| "
                        f"{np.abs(t_mx).max():.3e}) at deltap = {deltap}:\n{text}")
    if not has_bends:
        assert np.abs(tw["t"].to_numpy() - t_mx).max() <= 1e-9
    return True


#: relative agreement of ``dtbyds`` with bends of up to 0.08 rad off momentum (measured up
#: to 3.4e-7 in these draws; it grows with the bend angle: 6e-5 with four 0.3 rad bends).
#: Without bends it is MAD-X's to 2e-9 (the complex-step slope of madcrab's M56).
DTBYDS_REL_BENDS = 1e-5

#: relative agreement of the orbit's path part of ``t`` with bends off momentum, where
#: madcrab's bend z is that of the exact linear body and MAD-X's its first-order model
#: at ``deltap`` (measured 2.1e-7 at deltap = -2e-3)
T_PATH_REL_BENDS = 1e-6


# --------------------------------------------------------------------------- generator
@st.composite
def insert(draw, name: str) -> str:
    kind = draw(st.sampled_from(("kicker", "thick_kicker", "multipole", "sextupole",
                                 "quadrupole")))
    if kind == "kicker":
        body = f"kicker, hkick={draw(_signed(0, 2e-4))}, vkick={draw(_signed(0, 2e-4))}"
    elif kind == "thick_kicker":
        body = (f"kicker, l={draw(_num(0.1, 0.5))}, hkick={draw(_signed(0, 2e-4))}, "
                f"vkick={draw(_signed(0, 2e-4))}")
    elif kind == "multipole":
        # knl[0] bends the reference (path -knl[0] x; off momentum a kick knl[0] delta)
        body = (f"multipole, knl={{{draw(_signed(0, 2e-4))}, {draw(_signed(0, 0.02))}, "
                f"{draw(_signed(0, 0.5))}}}, ksl={{0, {draw(_signed(0, 0.01))}}}")
    elif kind == "sextupole":
        body = f"sextupole, l=0.3, k2={draw(_signed(0, 2.0))}, k2s={draw(_signed(0, 1.0))}"
    else:
        body = (f"quadrupole, l=0.3, k1={draw(_signed(0, 0.02))}, "
                f"k1s={draw(_signed(0, 0.01))}")
    return f"{name}: {body};"


@st.composite
def ring(draw, bends: bool = True) -> tuple[str, float]:
    """A random two-cell ring with a kicker orbit through every element, and a
    momentum offset (0 half of the time)."""
    kf = draw(_num(0.15, 0.3))
    kd = -draw(_num(0.15, 0.3))
    pc = draw(st.sampled_from((0.3, 1.0, 10.0, 450.0)))     # beta0 0.30 ... 1
    # no dipole field errors: with an RBEND whose K0 is angle / l (the chord's, so 5e-5
    # off its curvature) at BV = -1, dtbyds at deltap = -2e-3 is 1.8e-5 off MAD-X's
    # (measured, not explained; the optics of such rings agree, test_madx_physics.py)
    b1 = draw(bend("b1", field_errors=False)) if bends else "b1: drift, l=1.0;"
    b2 = draw(bend("b2", field_errors=False)) if bends else "b2: quadrupole, l=1.0, k1=0.01;"
    defs = [f"qf: quadrupole, l=0.5, k1={kf};", f"qd: quadrupole, l=0.5, k1={kd};",
            b1, b2, draw(insert("i1")), draw(insert("i2")), draw(insert("i3")),
            f"kk: kicker, hkick={draw(_signed(5e-5, 2e-4))}, "
            f"vkick={draw(_signed(5e-5, 2e-4))};"]
    places = ("qf, at=0; b1, at=2; i1, at=6; qd, at=10; b2, at=13; i2, at=17; "
              "qf, at=20; kk, at=23; b1, at=25; qd, at=30; i3, at=33; b2, at=35;")
    deltap = draw(st.sampled_from((0.0, 0.0, 1e-3, -2e-3)))
    bv = draw(st.sampled_from((1, 1, -1)))      # BEAM, BV = -1: the bends' signs
    text = ("\n".join(defs) + f"\nring: sequence, l=40, refer=entry;\n{places}\n"
            f"endsequence;\nbeam, particle=proton, pc={pc}, bv={bv};\nuse, sequence=ring;\n")
    return text, deltap


_SETTINGS = dict(deadline=None, derandomize=True,
                 suppress_health_check=[HealthCheck.too_slow],
                 phases=[Phase.explicit, Phase.reuse, Phase.generate])


@pytest.mark.slow
@settings(max_examples=10, **_SETTINGS)
@given(case=ring(), chrom=st.booleans())
def test_t_pt_generated_rings_vs_madx(case, chrom, tmp_path_factory):
    """Random rings with bends, an orbit through everything, on and off momentum, at
    low and high energy: ``t`` and ``pt`` along the ring are MAD-X's."""
    text, deltap = case
    assume(check_t_pt(text, deltap, chrom, True, tmp_path_factory.mktemp("madx")))


@pytest.mark.slow
@settings(max_examples=6, **_SETTINGS)
@given(case=ring(bends=False))
def test_t_pt_off_momentum_without_bends_vs_madx(case, tmp_path_factory):
    """Without bends the orbits agree off momentum too, and so does ``t`` (to 1e-9 m):
    MAD-X's ``dtbyds`` (its probe's slip) and the second-order path terms."""
    text, deltap = case
    assume(check_t_pt(text, deltap or 1e-3, False, False, tmp_path_factory.mktemp("madx")))


FIXED_RING = """qf: quadrupole, l=0.5, k1=0.2;
qd: quadrupole, l=0.5, k1=-0.2;
b1: sbend, l=2.0, angle=0.05, e1=0.02, e2=0.01, k1=0.01;
b2: rbend, l=1.5, angle=0.05;
sx: sextupole, l=0.3, k2=1.5;
kk: kicker, l=0.3, hkick=1e-4, vkick=-5e-5;
ring: sequence, l=40, refer=entry;
qf, at=0; b1, at=2; sx, at=6; qd, at=10; b2, at=13; qf, at=20; kk, at=23; b1, at=25;
qd, at=30; b2, at=35;
endsequence;
beam, particle=proton, pc=0.5;
use, sequence=ring;
"""


@pytest.mark.parametrize(("deltap", "bv"), [(0.0, 1), (1e-3, 1), (0.0, -1)])
def test_t_pt_fixed_ring_vs_madx(deltap, bv, tmp_path):
    """A four-bend proton ring at beta0 = 0.47 with a kicker orbit: ``t`` is MAD-X's
    (on momentum to 1e-13 m, measured; off momentum, -6.7e-2 m over the ring, to the
    orbit's difference: 3.0e-8 m measured, the x orbits differ by 1.0e-7 m), ``pt``
    is 0; with ``BEAM, BV = -1`` too (the bends' second-order path terms of the bend as
    that beam sees it: 1.3e-8 m off without, 1e-13 m with)."""
    text = FIXED_RING.replace("pc=0.5;", f"pc=0.5, bv={bv};")
    assert f"bv={bv}" in text
    assert check_t_pt(text, deltap, False, True, tmp_path)


@pytest.mark.slow
def test_t_of_a_line_vs_madx():
    """A line from initial conditions (``t`` at the start given): MAD-X's ``dtbyds`` of a
    line takes no dispersion; on momentum ``t`` agrees to 1e-13 m (measured)."""
    init = {"betx": 10, "bety": 5, "x": 1e-3, "px": 2e-4, "dx": 0.5, "t": 1e-3}
    mx = madx_table(FIXED_RING, **init)
    _, tw = madcrab_table(FIXED_RING, **init)
    assert abs(tw["t"].iloc[0] - mx["t"].iloc[0]) < 1e-12
    assert np.abs(tw["t"].to_numpy() - mx["t"].to_numpy()).max() < 1e-9
    assert np.all(tw["pt"].to_numpy() == 0.0)


@pytest.mark.slow
def test_t_at_element_centres_vs_madx():
    """``twiss(centre=True)``: ``t`` at the centre of each thick element (the first
    half of a kicker: half kick, drift) is MAD-X's ``TWISS, CENTRE`` (1e-13 m
    measured)."""
    mx = madx_table(FIXED_RING, centre=True)
    _, tw = madcrab_table(FIXED_RING, centre=True)
    assert np.abs(tw["s"].to_numpy() - mx["s"].to_numpy()).max() < 1e-9
    t_mx = mx["t"].to_numpy()
    assert np.abs(t_mx).max() > 1e-5
    assert np.abs(tw["t"].to_numpy() - t_mx).max() < 1e-12
    assert np.all(tw["pt"].to_numpy() == 0.0)
