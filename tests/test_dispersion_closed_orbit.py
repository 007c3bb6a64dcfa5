"""Crab and momentum dispersion about the closed orbit (issue 16), on
``lattices/orbit_crab_ring.seq``: a 10 GeV electron ring with a local crab bump, RF,
thin sextupoles and one horizontal kicker giving a 2.6 mm closed orbit.

Oracles:

1. the one-turn map about madcrab's 6-D closed orbit by central differences of the
   elements' own tracking (``track``, not their ``linear_map``);
2. MAD-X TWISS (cpymad) about its closed orbit, crab cavities off: MAD-X's ``dx`` is
   ``d x / d PT`` (times ``beta0`` for ``d x / d delta``). MAD-X's dispersion is 4-D,
   ``(1 - R_44)^-1 R_(1:4,6)`` of the one-turn map without the RF kick; madcrab's ``eta`` is the 6-D
   eigen-plane's (paper Eq. (3) definitionOfCrabDispersion). They are the same vector
   only where the RF cavity sits at zero dispersion: here (RF at 0.28 m of orbit-made
   dispersion) they differ by a relative 3.3e-3 at VOLT = 5 MV, linear in VOLT
   (measured: 3.1e-4 at 0.5 MV, 3.1e-5 at 0.05 MV). The test therefore compares (a)
   ``dispersion()`` and ``check_ir``'s ``(d, d')`` with MAD-X at VOLT = 1e-4 MV (6e-8
   expected), and (b) MAD-X's 4-D formula (RF kick left out) evaluated on madcrab's maps
   about the closed orbit at the full 5 MV.
3. xtrack's 6-D twiss about its closed orbit (slow), crab cavities on, with the numerical
   settings of ``tests/test_dispersion_vs_xtrack.py`` (its helpers are imported):
   ``dx_zeta`` is ``zeta``, ``k/(1 - (J zeta).k)`` from its ``dx`` is ``eta``.
   Measured (xtrack 0.118.4): closed orbits 7.7e-9 m apart (xtrack's exact bends vs
   madcrab's MAD-X bends), max|zeta - dx_zeta| / max|zeta| = 9.7e-8, the same for eta
   6.5e-7 (its largest at the arc dipoles, where eta_x = 5.8 m), at the IP, cavities and
   RF 6e-9 to 8e-8; Qs 0.0802391 in both (6.5e-7). Most of the time is xtrack compiling
   its kernels (20 min on a loaded 2-core machine, 4 min of CPU).
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from test_dispersion_vs_xtrack import (
    ETA,
    ZETA,
    _one_turn_matrix_richardson,
    eta_from_k,
)

import madcrab
from madcrab.optics.closed_orbit import track_orbit
from madcrab.optics.dispersion import closed_orbit_dispersion
from madcrab.optics.maps import map_product
from madcrab.optics.ring_maps import RingMaps
from madcrab.symplectic import symplectify_cayley

LATTICES = Path(__file__).resolve().parent.parent / "lattices"
RING = LATTICES / "orbit_crab_ring.seq"
#: points compared: IP, crab cavities, RF, and two arc elements
POINTS = ("ip", "ccb", "cca", "rf", "mb:5", "qd:10")


def ring(**values) -> madcrab.Lattice:
    if not RING.exists():
        raise FileNotFoundError(RING)
    lat = madcrab.load(str(RING))
    for k, v in values.items():
        lat.vars[k] = v
    return lat


def one_turn_by_tracking(lat, start: np.ndarray, h: float = 1e-7) -> np.ndarray:
    """Central differences (steps h and 2h, Richardson) of one turn of tracking."""
    def diff(step):
        pts = np.concatenate([start[:, None] + step * np.eye(6),
                              start[:, None] - step * np.eye(6)], axis=1)
        end = track_orbit(lat, pts)[-1]
        return (end[:, :6] - end[:, 6:]) / (2 * step)
    return (4 * diff(h) - diff(2 * h)) / 3


def test_maps_about_closed_orbit_vs_tracking():
    """The one-turn map about the 6-D closed orbit (crabs on) equals central differences
    of tracking, and so do its closed zeta, eta; the design-orbit ones are 4 times off
    (the orbit through the sextupoles makes the dispersion).

    The agreement is 1e-4 relative, not 1e-9: madcrab's SBEND map about an off-axis,
    off-momentum orbit is not quite the Jacobian of its ``track`` (R16 and R52 differ by
    4e-5 per magnet at x = 2 mm, delta = -4e-5; measured element by element, an
    element-layer question). The other elements agree to 1e-9."""
    lat = ring()
    rm = RingMaps(lat)
    orbit = rm.orbit(True)
    assert orbit.kind == "6-D closed orbit"
    assert 2e-3 < orbit.max_abs[0] < 5e-3
    m_track = one_turn_by_tracking(lat, orbit.at(0))
    m_maps = rm.one_turn(0)
    err = np.abs(m_maps - m_track).max() / np.abs(m_track).max()
    print(f"max |maps - tracking| / max |M| = {err:.3g}")
    assert err < 2e-4
    co_t = closed_orbit_dispersion(symplectify_cayley(m_track))
    co_m = rm.closed(0)
    scale = np.abs(co_t.eta[:2]).max()
    assert np.abs(co_m.eta[:2] - co_t.eta[:2]).max() < 2e-3 * scale
    design = RingMaps(lat, orbit="design").closed(0)
    assert np.abs(design.eta[:2] - co_t.eta[:2]).max() > 0.5 * scale


def test_table_carries_the_orbit():
    lat = ring()
    table = madcrab.dispersion(lat)
    assert table.attrs["orbit"] == "6-D closed orbit"
    assert max(table.attrs["orbit_max"][:1]) == pytest.approx(np.abs(table.x).max(), rel=0.2)
    twiss6 = madcrab.twiss(lat, method="6d")
    assert table.x.to_numpy() == pytest.approx(twiss6.x.to_numpy(), abs=1e-12)
    design = madcrab.dispersion(lat, orbit="design")
    assert design.attrs["orbit"] == "design orbit"
    assert np.abs(design.x).max() == 0.0


@pytest.mark.parametrize("name", ["crab_ir_ideal.seq", "crab_ir_dispersion.seq"])
def test_orbit_free_models_unchanged(name):
    """Without an orbit the closed-orbit linearisation is the design one: same numbers."""
    lat = madcrab.load(str(LATTICES / name))
    a = madcrab.dispersion(lat)
    b = madcrab.dispersion(lat, orbit="design")
    cols = ZETA + ETA
    assert np.abs(a[cols].to_numpy() - b[cols].to_numpy()).max() == 0.0
    ra = madcrab.check_ir(lat, theta_c=12.5e-3)
    rb = madcrab.check_ir(lat, theta_c=12.5e-3, orbit="design")
    assert [c.verdict for c in ra.criteria] == [c.verdict for c in rb.criteria]
    assert [c.value for c in ra.criteria] == [c.value for c in rb.criteria]


def _madx_twiss(**values):
    cpymad = pytest.importorskip("cpymad.madx")
    m = cpymad.Madx(stdout=False)
    m.call(str(RING))
    m.input("".join(f"{k} = {v!r};" for k, v in values.items()) + "use, sequence=ring;")
    tw = m.twiss(sequence="ring", tolerance=1e-15).dframe()
    m.exit()
    # MAD-X names repeated elements "da[2]" and the end markers "#s", "#e"
    ends = {"#s": "ring$start", "#e": "ring$end"}
    tw.index = [ends.get(str(i), re.sub(r"\[\d+\]$", "", str(i)).split(":")[0])
                for i in tw.index]
    return tw


def test_crab_off_vs_madx_weak_rf():
    """Crab cavities off, RF at 1e-4 MV (where MAD-X's 4-D dx is the 6-D eta): eta_x,
    eta_px along the ring and check_ir's (d, d') at the cavities equal MAD-X's
    beta0 (dx, dpx) about its closed orbit to 1e-6 of their largest value along the ring
    (measured: 2e-7 for dx, 1.5e-6 relative at one point for dpx = 0.0096)."""
    values = dict(on_crab=0, v_rf=1e-4)
    tw = _madx_twiss(**values)
    lat = ring(**values)
    b0 = lat.beam.beta
    table = madcrab.dispersion(lat)
    assert list(tw.index) == list(table.name)
    # MAD-X and madcrab orbits agree to 2e-9 m (its bends: 7e-10 m per magnet, bends.py)
    assert table.x.to_numpy() == pytest.approx(tw.x.to_numpy(), abs=1e-8)
    for col, mcol in (("eta_x", "dx"), ("eta_px", "dpx")):
        ours, theirs = table[col].to_numpy(), b0 * tw[mcol].to_numpy()
        err = np.abs(ours - theirs).max() / np.abs(theirs).max()
        print(f"{col}: max rel. difference to MAD-X {err:.3g}")
        assert err < 1e-6
    # check_ir's (d, d') with the crab cavities off: its crab-off state of the ring with
    # them on (VOLT = 0 on copies) is the same ring
    r = madcrab.check_ir(ring(v_rf=1e-4))
    for q, name, col in (("d_ccb", "ccb", "dx"), ("dp_ccb", "ccb", "dpx"),
                         ("d_cca", "cca", "dx"), ("dp_cca", "cca", "dpx")):
        # CCB's optics is at its entrance, CCA's at its exit; thin: the same point
        scale = b0 * np.abs(tw[col].to_numpy()).max()
        assert getattr(r, q).value == pytest.approx(b0 * float(tw.loc[name, col]),
                                                    abs=1e-6 * scale)
    assert any("closed orbit matters" in n for n in r.notes)


def test_crab_off_vs_madx_full_rf():
    """At the full 5 MV: MAD-X's dx is the 4-D dispersion ``(1 - R_44)^-1 R_(1:4,6)`` of
    the one-turn map about its (6-D) closed orbit with the RF cavity's longitudinal kick
    left out (measured: with it, -0.0726 m at CCB instead of MAD-X's -0.0985 m). That
    formula on madcrab's element maps about madcrab's closed orbit (crabs off, the RF
    cavity's map replaced by the identity) gives MAD-X's beta0 (dx, dpx)."""
    tw = _madx_twiss(on_crab=0)
    lat = ring(on_crab=0)
    maps = RingMaps(lat).maps().copy()
    maps[lat.index("rf")] = np.eye(6)
    n = len(maps)
    b0 = lat.beam.beta
    scale = b0 * np.abs(tw[["dx", "dpx"]].to_numpy()).max(axis=0)
    for name in ("ccb", "cca", "ip", "rf"):
        p = lat.index(name) + 1
        m = map_product(maps[np.r_[p:n, 0:p]])
        d4 = np.linalg.solve(np.eye(4) - m[:4, :4], m[:4, 5])
        madx = b0 * tw.loc[name, ["dx", "dpx"]].to_numpy(dtype=float).ravel()
        print(f"{name}: (dx, dpx) madcrab maps {d4[:2]}, MAD-X {madx}")
        # 1e-6 of the column's largest value (dpx: 2.3e-6 of its value at CCB, the orbit
        # through MAD-X's bends being 2e-9 m off madcrab's)
        assert np.all(np.abs(d4[:2] - madx) <= 1e-6 * scale)


@pytest.fixture(scope="module")
def xtrack_twiss_orbit(xtrack_compiling):
    xt = xtrack_compiling
    madx_mod = pytest.importorskip("cpymad.madx")
    m = madx_mod.Madx(stdout=False)
    m.call(str(RING))
    m.use("ring")
    line = xt.Line.from_madx_sequence(m.sequence["ring"], deferred_expressions=False)
    line.particle_ref = xt.Particles(mass0=xt.ELECTRON_MASS_EV, q0=-1,
                                     energy0=m.sequence["ring"].beam.energy * 1e9)
    line.build_tracker()
    for name in line.element_names:
        if isinstance(line[name], xt.Bend):
            line[name].model = "bend-kick-bend"
    tw = line.twiss(method="6d", R_matrix=_one_turn_matrix_richardson(line),
                    step_W_sigma=0.1)
    m.exit()
    return tw


@pytest.mark.slow
@pytest.mark.xtrack_build
def test_crab_on_vs_xtrack_twiss_6d(xtrack_twiss_orbit):
    """Crab cavities on: zeta and eta at the IP, the cavities, the RF and in the arcs
    equal xtrack's 6-D twiss about its closed orbit to 1e-6 relative."""
    tw = xtrack_twiss_orbit
    lat = ring()
    table = madcrab.dispersion(lat)
    names = [str(n) for n in tw.name]
    assert [n.split(":")[0] for n in names[:-1]] == list(table.name)
    # xtrack's rows are element entrances: madcrab's row j is xtrack's row j + 1
    zx = np.stack([np.asarray(tw[c])[1:] for c in ("dx_zeta", "dpx_zeta", "dy_zeta",
                                                   "dpy_zeta")], axis=1)
    kx = np.stack([np.asarray(tw[c])[1:] for c in ("dx", "dpx", "dy", "dpy")], axis=1)
    ex = eta_from_k(zx, kx)
    # closed orbits: 7.7e-9 m apart (measured; xtrack's exact bends, madcrab's MAD-X bends)
    assert np.asarray(tw.x)[1:] == pytest.approx(table.x.to_numpy(), abs=2e-8)
    zeta, eta = table[ZETA].to_numpy(), table[ETA].to_numpy()
    scale_z, scale_e = np.abs(zeta[:, :2]).max(), np.abs(eta[:, :2]).max()
    for point in POINTS:
        i = lat.index(point)
        dz = np.abs(zeta[i, :2] - zx[i, :2]).max() / scale_z
        de = np.abs(eta[i, :2] - ex[i, :2]).max() / scale_e
        print(f"{point}: zeta_x {zeta[i, 0]:.6g} (xtrack {zx[i, 0]:.6g}), eta_x "
              f"{eta[i, 0]:.6g} (xtrack {ex[i, 0]:.6g}); rel. {dz:.2g}, {de:.2g}")
        assert dz < 1e-6 and de < 1e-6
    assert np.abs(zeta[:, :2] - zx[:, :2]).max() < 1e-6 * scale_z
    assert np.abs(eta[:, :2] - ex[:, :2]).max() < 1e-6 * scale_e
