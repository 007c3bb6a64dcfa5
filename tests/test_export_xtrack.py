"""``madcrab.to_xtrack``: the exported line's optics in xtrack equal madcrab's.

Oracle: xtrack 0.118 (its own tracking code) on the line madcrab exports, against
madcrab's twiss / dispersion of the same lattice. xtrack compiles its tracking kernel
for each line (minutes on a loaded machine): every test here but the error and
element-mapping checks is slow.

- 4-D: ``line.twiss(method="4d")`` beta functions equal madcrab's 4-D twiss to 1e-6
  relative, with xtrack's exact sector bend (``model="bend-kick-bend"``) for bends
  without gradient and ``"mat-kick-mat"`` for combined-function bends.
- 6-D: ``dx_zeta`` of the exported EIC-like ring equals madcrab's ``zeta_x`` to 1e-6
  relative, with the numerical settings of ``test_dispersion_vs_xtrack.py`` (Richardson
  one-turn matrix, ``step_W_sigma = 0.1``), whose helpers are reused.
"""

from __future__ import annotations

import numpy as np
import pytest
from corpus import load
from test_dispersion_vs_xtrack import LATTICE, ZETA, _one_turn_matrix_richardson

import madcrab
from madcrab.errors import MadcrabError

xt = pytest.importorskip("xtrack")

CORPUS_FIVE = ["xt_lhc_2024", "xt_fccee_z_cw", "xt_sps_thick", "at_esrf_ebs",
               "xt_psb_injection"]


def test_element_models_and_reference_particle():
    from madcrab.export.xtrack import BEND_MODEL, COMBINED_FUNCTION_MODEL

    lat = madcrab.load(LATTICE)
    line = madcrab.to_xtrack(lat)
    assert len(line.element_names) == len(lat)
    assert line.particle_ref.p0c[0] == pytest.approx(lat.beam.pc * 1e9, rel=1e-14)
    assert line.particle_ref.q0 == lat.beam.charge
    for e, n in zip(lat.elements, line.element_names, strict=True):
        x = line[n]
        if e.keyword == "sbend":
            assert x.model == (BEND_MODEL if not e.k1 else COMBINED_FUNCTION_MODEL)
            assert x.angle == pytest.approx(e.angle, rel=1e-15)
        if e.keyword == "crabcavity":
            assert x.frequency == pytest.approx(e.freq * 1e6, rel=1e-15)
            assert x.phase == pytest.approx(2 * np.pi * e.lag, rel=1e-15, abs=1e-15)
    s_x = np.asarray(line.get_table().s)[1:]
    assert np.abs(s_x - lat.s).max() < 1e-9


def test_unsupported_element_is_named():
    lat = madcrab.loads("""
    beam, particle=proton, pc=10;
    w: wire, current={1.0}, l_int={1.0}, l_phy={1.0}, xma={0.01}, yma={0.0};
    q: quadrupole, l=1, k1=0.1;
    seq: sequence, l=10; q, at=2; w, at=5; endsequence;
    use, sequence=seq;
    """)
    with pytest.raises(MadcrabError, match="'w'"):
        madcrab.to_xtrack(lat)


def _beta_deviation(lat) -> float:
    from madcrab.export import build_tracker

    line = madcrab.to_xtrack(lat)
    build_tracker(line)
    tw = line.twiss(method="4d")
    mine = madcrab.twiss(lat, chrom=False)
    return max(float(np.abs(np.asarray(tw[c])[1:] / mine[c].to_numpy() - 1).max())
               for c in ("betx", "bety"))


@pytest.mark.slow
@pytest.mark.xtrack_build
@pytest.mark.parametrize("name", ["eic_like_ring", *CORPUS_FIVE])
def test_4d_beta_vs_xtrack(name):
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", madcrab.MadcrabWarning)
        lat = madcrab.load(LATTICE) if name == "eic_like_ring" else load(name)
        dev = _beta_deviation(lat)
    print(name, "max |beta_xtrack / beta_madcrab - 1| =", dev)
    assert dev < 1e-6


@pytest.mark.slow
@pytest.mark.xtrack_build
def test_6d_dx_zeta_vs_xtrack():
    from madcrab.export import build_tracker

    lat = madcrab.load(LATTICE)
    lat.vars["qs_target"] = 0.03
    table = madcrab.dispersion(lat)
    line = madcrab.to_xtrack(lat)
    build_tracker(line)
    tw = line.twiss(method="6d", R_matrix=_one_turn_matrix_richardson(line),
                    step_W_sigma=0.1)
    zx = np.asarray(tw["dx_zeta"])[1:]
    zeta = table[ZETA[0]].to_numpy()
    rel = np.abs(zeta - zx).max() / np.abs(zeta).max()
    print("max|zeta_x - dx_zeta| / max|zeta_x| =", rel)
    assert rel < 1e-6


def test_missing_xtrack_is_a_clear_error(monkeypatch):
    import builtins

    real = builtins.__import__

    def fake(name, *args, **kwargs):
        if name == "xtrack" or name.startswith("xtrack."):
            raise ImportError("No module named 'xtrack'")
        return real(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", fake)
    with pytest.raises(MadcrabError, match=r"madcrab\[xsuite\]"):
        madcrab.to_xtrack(madcrab.load(LATTICE))


RF_MULTIPOLE = """beam, particle=proton, pc=10;
rm: rfmultipole, volt=0.5, lag=0.1, freq=400, knl={1e-3, 0.02, 0.3},
    ksl={5e-4, 0.01, 0.1}, pnl={0.1, 0.2, 0.05}, psl={0.3, 0.4, 0.15}, tilt=0.1;
seq: sequence, l=2; rm, at=1; endsequence;
use, sequence=seq;
"""


@pytest.mark.slow
@pytest.mark.xtrack_build
def test_rf_multipole_kick_vs_xtrack():
    """An RFMULTIPOLE (normal and skew, dipole to sextupole, phases, tilt, RF voltage)
    exported to ``xt.RFMultipole``: xtrack's tracking of a few particles equals the
    element's own ``track`` (madcrab's kick adds ``delta`` to first order in the energy
    kick, xtrack the energy itself: the difference is second order, 4.8e-11 here;
    measured: a flipped tilt, phase_n or phase sign moves the kicks by 4e-6 ... 5e-4)."""
    from madcrab.export import build_tracker

    lat = madcrab.loads(RF_MULTIPOLE)
    e = next(el for el in lat.elements if el.keyword == "rfmultipole")
    line = madcrab.to_xtrack(lat)
    build_tracker(line)
    rng = np.random.default_rng(7)
    n = 8
    coords = np.zeros((6, n))
    coords[0], coords[2] = rng.normal(0, 2e-3, n), rng.normal(0, 2e-3, n)
    coords[1], coords[3] = rng.normal(0, 1e-4, n), rng.normal(0, 1e-4, n)
    coords[4], coords[5] = rng.normal(0, 0.05, n), rng.normal(0, 1e-4, n)
    p = line.build_particles(x=coords[0], px=coords[1], y=coords[2], py=coords[3],
                             zeta=coords[4], delta=coords[5])
    line.track(p, ele_start=line.element_names.index("rm"),
               ele_stop=line.element_names.index("rm") + 1)
    mine = coords.copy()
    e.track(mine, lat.beam)
    got = np.array([p.x, p.px, p.y, p.py, p.zeta, p.delta])
    kick = np.abs(mine - coords).max(axis=1)
    assert kick[1] > 1e-6 and kick[3] > 1e-6 and kick[5] > 1e-6   # the kicks are real
    assert np.abs(got - mine).max() < 1e-10, np.abs(got - mine).max(axis=1)


LENS_LINE = """beam, particle=proton, pc=10;
tw: twcavity, l=0.5, volt=0, freq=3000;
cr: changeref;
nl: nllens, knll=1e-4, cnll=0.01;
seq: sequence, l=3; tw, at=0.5; cr, at=1.2; nl, at=2; endsequence;
use, sequence=seq;
"""


@pytest.mark.slow
@pytest.mark.xtrack_build
def test_nllens_twcavity_changeref_vs_xtrack():
    """NLLENS exported as ``xt.NonLinearLens``: at small amplitude (x, y ~ 1e-5 cnll)
    its kick is madcrab's linear thin lens (``k1 = 2 knll/cnll^2``) to 1e-9 relative
    (measured 9.5e-11, the lens's own ``(x/cnll)^2``), at 0.2 cnll it is the elliptic
    lens (3.8 % off the linear kick, measured); the TWCAVITY (a drift) and CHANGEREF
    (identity) track as madcrab's."""
    from madcrab.export import build_tracker

    lat = madcrab.loads(LENS_LINE)
    line = madcrab.to_xtrack(lat)
    build_tracker(line)
    for amp, agree in ((1e-7, True), (2e-3, False)):
        n = 6
        rng = np.random.default_rng(3)
        coords = np.zeros((6, n))
        coords[0], coords[2] = amp * rng.uniform(-1, 1, n), amp * rng.uniform(-1, 1, n)
        coords[1], coords[3] = 1e-3 * amp * rng.normal(size=n), 1e-3 * amp * rng.normal(size=n)
        p = line.build_particles(x=coords[0], px=coords[1], y=coords[2], py=coords[3])
        line.track(p)
        mine = coords.copy()
        for e in lat.elements:
            e.track(mine, lat.beam)
        got = np.array([p.x, p.px, p.y, p.py])
        kick = np.abs(mine[[1, 3]] - coords[[1, 3]]).max()
        rel = np.abs(got - mine[:4]).max() / kick
        print(f"amplitude {amp}: kick {kick:.3e}, |xtrack - madcrab| / kick = {rel:.3e}")
        assert (rel < 1e-9) if agree else (rel > 1e-2)


def test_changeref_with_a_patch_is_refused():
    lat = madcrab.loads(LENS_LINE.replace("cr: changeref;",
                                          "cr: changeref, patch_ang={0, 1e-3, 0};"))
    with pytest.raises(MadcrabError, match="'?cr'?.*patch"):
        madcrab.to_xtrack(lat)


def test_bend_k3_is_not_exported_and_says_so():
    """madcrab's bend (as MAD-X's TWISS, tmbend) has no octupole component: to_xtrack
    warns instead of dropping it silently."""
    lat = madcrab.loads("""beam, particle=proton, pc=10;
    b: sbend, l=1, angle=0.01, k3=0.5;
    seq: sequence, l=3; b, at=1; endsequence;
    use, sequence=seq;""")
    with pytest.warns(madcrab.MadcrabWarning, match="k3 = 0.5"):
        line = madcrab.to_xtrack(lat)
    assert not np.any(np.asarray(line["b"].knl)[3:])


def test_thin_solenoid_is_exported_as_its_linear_map_and_says_so():
    """xtrack has no thin solenoid (its own MAD-X loader makes one a drift): to_xtrack
    exports madcrab's map on momentum, with a warning, instead of a silent marker. The
    map is MAD-X's tmsol_th: the rotation by ``ksi / 2`` and, with ``lrad > 0``, the
    focusing ``-(ksi / lrad / 2) (ksi / 2)`` (MAD-X 5.09: ``R21 = -0.0199`` here)."""
    lat = madcrab.loads("""beam, particle=proton, pc=10;
    s: solenoid, l=0, ksi=0.2, lrad=0.5;
    seq: sequence, l=2; s, at=1; endsequence;
    use, sequence=seq;""")
    with pytest.warns(madcrab.MadcrabWarning, match="thin SOLENOID"):
        line = madcrab.to_xtrack(lat)
    m1 = np.asarray(line["s"].m1)
    c, s = np.cos(0.1), np.sin(0.1)
    q = -(0.2 / 0.5 / 2) * 0.1
    expected = np.array([[c, 0, s, 0], [q * c, c, q * s, s],
                         [-s, 0, c, 0], [-q * s, -s, q * c, c]])
    np.testing.assert_allclose(m1[:4, :4], expected, atol=1e-15)
