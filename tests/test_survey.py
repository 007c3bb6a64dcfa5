"""``madcrab.survey`` against MAD-X's SURVEY (live, cpymad) on every corpus lattice.

Oracle: MAD-X 5.09 runs the corpus recipe, then ``SURVEY`` (optionally with start values);
its table is compared row by row with madcrab's survey of madcrab's lattice of the same
recipe: ``x y z`` to 1e-9 m, ``theta phi psi globaltilt`` to 1e-12 rad, ``s`` to 1e-9 m.
All but one small ring are marked slow (LHC: 20 s to load).
"""

from __future__ import annotations

import numpy as np
import pytest
from corpus import NAMES, load, madx, madx_in, recipe
from test_twiss_vs_madx import LATTICES

import madcrab
from madcrab.errors import MadcrabError

#: the quick subset: one small ring; the others are marked slow
QUICK = {"xt_psb_injection"}

COORD_TOL = 1e-9
ANGLE_TOL = 1e-12
ANGLES = ("theta", "phi", "psi", "globaltilt")


def _compare(mine, theirs) -> dict[str, float]:
    assert len(mine) == len(theirs)
    names = [n.split(":")[0] for n in theirs["name"]]
    assert list(mine["name"]) == names
    return {c: float(np.abs(mine[c].to_numpy() - theirs[c].to_numpy()).max())
            for c in ("x", "y", "z", "s", *ANGLES)}


def _check(dev: dict[str, float]) -> None:
    for c in ("x", "y", "z", "s"):
        assert dev[c] < COORD_TOL, (c, dev)
    for c in ANGLES:
        assert dev[c] < ANGLE_TOL, (c, dev)


@pytest.mark.parametrize("name", [pytest.param(n, marks=[] if n in QUICK
                                               else [pytest.mark.slow]) for n in NAMES])
def test_survey_vs_madx(name):
    r = recipe(name)
    lat = load(r)
    mine = madcrab.survey(lat)
    with madx(r) as m:
        m.command.survey()
        theirs = m.table.survey.dframe()
    dev = _compare(mine, theirs)
    print(name, dev)
    _check(dev)


def test_survey_start_values_vs_madx():
    """Start position and angles: x0 y0 z0 theta0 phi0 psi0 as MAD-X's SURVEY."""
    start = dict(x0=1.5, y0=-0.3, z0=2.0, theta0=0.7, phi0=0.02, psi0=0.01)
    r = recipe("xt_psb_injection")
    mine = madcrab.survey(load(r), **start)
    with madx(r) as m:
        m.command.survey(**start)
        theirs = m.table.survey.dframe()
    _check(_compare(mine, theirs))


def test_survey_of_tilted_bends_and_rotations_vs_madx(tmp_path):
    """Vertical bends (tilt), thin multipole bends (by knl[0], and by an ANGLE other
    than knl[0]), SROTATION, XROTATION, YROTATION and TRANSLATION: every branch of
    MAD-X's suelem."""
    text = """
    beam, particle=proton, pc=10;
    bh: sbend, l=2, angle=0.3;
    bv: sbend, l=1.5, angle=0.2, tilt=pi/2;
    bt: rbend, l=1, angle=-0.1, tilt=0.3;
    mp: multipole, knl={0.05, 0.01}, tilt=0.2;
    ma: multipole, knl={0.01, 0.02}, ksl={0.003}, angle=0.03, tilt=0.1;
    sr: srotation, angle=0.4;
    xr: xrotation, angle=0.01;
    yr: yrotation, angle=-0.02;
    tr: translation, dx=0.1, dy=-0.05, ds=0.2;
    q: quadrupole, l=0.5, k1=0.1, tilt=0.1;
    seq: sequence, l=20;
    bh, at=2; bv, at=5; sr, at=6; bt, at=8; xr, at=9; mp, at=10; yr, at=11;
    tr, at=12; q, at=14; ma, at=15; bh, at=17;
    endsequence;
    use, sequence=seq;
    """
    (tmp_path / "t.madx").write_text(text)
    lat = madcrab.loads(text)
    mine = madcrab.survey(lat, theta0=0.1)
    with madx_in(tmp_path, text) as m:
        m.command.survey(theta0=0.1)
        theirs = m.table.survey.dframe()
    dev = _compare(mine, theirs)
    _check(dev)
    assert np.abs(mine.y).max() > 0.1  # the vertical bend did lift the orbit


def test_survey_azimuth_is_minus_the_sum_of_bend_angles():
    """Independent of MAD-X: a flat ring turns by minus the sum of its bend angles."""
    lat = madcrab.load(LATTICES / "eic_like_ring.seq")
    sv = madcrab.survey(lat)
    total = sum(float(e.angle) for e in lat.elements if e.keyword in ("sbend", "rbend"))
    assert sv.theta.iloc[-1] == pytest.approx(-total, abs=1e-12)
    assert np.abs(sv.y).max() == 0.0


def test_survey_bad_input():
    with pytest.raises(MadcrabError):
        madcrab.survey("not a lattice")
