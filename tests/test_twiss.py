"""Unit tests of the optics engine (twiss, closed orbit, normal modes, TFS).

Oracles: the periodic solution recomputed independently from the one-turn map at each
element (``one_turn_map(at=...)``), known constructed maps (random symplectic
similarity of a rotation with given tunes), xtrack's ``twiss(method='6d')`` for the 6-D
optics, and ``tfs.read`` for the TFS files.
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest
from helpers import random_symplectic, rotation
from scipy.linalg import block_diag, expm

import madcrab
from madcrab.errors import MadcrabWarning, UnstableLatticeError
from madcrab.optics.closed_orbit import closed_orbit_4d
from madcrab.optics.maps import cumulative_maps, one_turn_map, transfer_maps
from madcrab.optics.normal_modes import eigenmodes, symplectic_norms
from madcrab.optics.twiss import twiss
from madcrab.symplectic import J6, symplectic_inverse

LATTICES = Path(__file__).parent.parent / "lattices"


def fodo_ring():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", madcrab.MadxWarning)
        return madcrab.load(LATTICES / "fodo_ring.seq")


@pytest.fixture(scope="module")
def ring():
    return fodo_ring()


@pytest.fixture(scope="module")
def ring_twiss(ring):
    return twiss(ring)


def test_unstable_ring_names_plane_and_cos_mu():
    lat = fodo_ring()
    lat.vars["kqf"] = 2.0
    lat.vars["kqd"] = -2.0
    with pytest.raises(UnstableLatticeError) as info:
        twiss(lat)
    msg = str(info.value)
    assert "cos mu" in msg and "unstable" in msg
    assert info.value.plane in ("x", "y", "xy")
    if info.value.plane in ("x", "y"):
        assert abs(info.value.value) >= 1.0


def test_no_nan_columns(ring_twiss):
    cols = ["betx", "alfx", "mux", "bety", "alfy", "muy", "dx", "dpx", "dy", "dpy"]
    assert np.isfinite(ring_twiss[cols].to_numpy()).all()


@pytest.fixture(scope="module")
def ring_no_rf():
    lat = fodo_ring()
    lat.vars["v_rf"] = 0.0
    return lat


@pytest.mark.parametrize("where", ["ip", "qd", "mb", "rf"])
def test_periodic_functions_from_local_one_turn_map(ring_no_rf, where):
    """betx, alfx at an element exit equal those of the one-turn map taken there
    (RF off: with RF, MAD-X's propagation, hence madcrab's, is not exactly periodic)."""
    ring = ring_no_rf
    ring_twiss = twiss(ring, chrom=False)
    i = ring.index(where)
    m = one_turn_map(ring, at=i)
    for plane, k in (("x", 0), ("y", 2)):
        blk = m[k:k + 2, k:k + 2]
        cosmu = 0.5 * np.trace(blk)
        sinmu = math.copysign(math.sqrt(1 - cosmu**2), blk[0, 1])
        assert ring_twiss[f"bet{plane}"].iloc[i] == pytest.approx(blk[0, 1] / sinmu,
                                                                  rel=1e-9)
        assert ring_twiss[f"alf{plane}"].iloc[i] == pytest.approx(
            (blk[0, 0] - blk[1, 1]) / (2 * sinmu), abs=1e-9)


def test_one_turn_map_at_matches_cumulative(ring):
    maps = transfer_maps(ring)
    cum = cumulative_maps(maps)
    i = ring.index("ip")
    expected = cum[i] @ cum[-1] @ symplectic_inverse(cum[i])
    np.testing.assert_allclose(one_turn_map(ring, at="ip"), expected, atol=1e-10)


def test_line_initial_conditions_reproduce_ring(ring, ring_twiss):
    """Started from the ring's values at the start, the line solution is the ring's."""
    r0 = ring_twiss.iloc[0]
    init = {k: float(r0[k]) for k in ("betx", "alfx", "bety", "alfy", "dx", "dpx", "dy",
                                      "dpy")}
    line = twiss(ring, **init)
    assert line.attrs["ring"] is False
    # RF makes MAD-X-style dispersion non-periodic; betas are exact
    for c in ("betx", "bety"):
        np.testing.assert_allclose(line[c], ring_twiss[c], rtol=1e-9)
    for c in ("alfx", "alfy", "mux", "muy"):
        np.testing.assert_allclose(line[c], ring_twiss[c], atol=1e-9)
    np.testing.assert_allclose(line["dx"], ring_twiss["dx"], atol=1e-6)


def test_line_needs_both_betas(ring):
    with pytest.raises(madcrab.MadcrabError, match="betx and bety"):
        twiss(ring, betx=1.0, ring=False)
    with pytest.raises(madcrab.MadcrabError, match="unknown initial"):
        twiss(ring, betx=1.0, bety=1.0, betz=3.0)


def test_crab_cavities_on_warn():
    lat = fodo_ring()
    lat.vars["v_crab"] = 0.5
    with pytest.warns(MadcrabWarning, match="madcrab.dispersion"):
        twiss(lat, chrom=False)


def test_closed_orbit_failure_reports_residual():
    lat = fodo_ring()
    kick = madcrab.loads("beam, particle=positron, energy=3; hk: hkicker, kick=1e-3;"
                         "l0: line=(hk); use, sequence=l0;").elements[-2]
    lat.elements.insert(5, kick)
    with pytest.raises(UnstableLatticeError, match="residual"):
        closed_orbit_4d(lat, max_iter=0)


def rotations(tunes):
    """Uncoupled 6x6 map: a rotation by ``2 pi q`` (beta = 1) in each plane."""
    return block_diag(*[rotation(2 * math.pi * q, 1.0) for q in tunes])


@pytest.mark.parametrize("seed", range(5))
def test_eigenmodes_tunes_order_and_normalisation(seed):
    rng = np.random.default_rng(seed)
    tunes = [0.31, 0.27, 0.012]
    a = random_symplectic(rng, 6, 0.075)
    m = a @ rotations(tunes) @ symplectic_inverse(a)
    v, q = eigenmodes(m)
    np.testing.assert_allclose(q, tunes, atol=1e-10)
    for k in range(3):
        np.testing.assert_allclose(m @ v[:, k], np.exp(2j * math.pi * q[k]) * v[:, k],
                                   atol=1e-10)
        assert np.vdot(v[:, k], J6 @ v[:, k]) == pytest.approx(1j, abs=1e-10)
        assert abs(np.imag(v[2 * k, k])) < 1e-12 and np.real(v[2 * k, k]) > 0
        norms = symplectic_norms(v[:, k])
        assert int(np.argmax(np.abs(norms))) == k


def test_eigenmodes_by_symplectic_norm_not_largest_component():
    """A z-mode with a larger delta component in the x plane is still the z mode."""
    tunes = [0.3, 0.2, 0.03]
    # strong x-z mixing: the longitudinal mode's x component is large
    s = np.zeros((6, 6))
    s[0, 5] = s[5, 0] = 2.5
    a = expm(J6 @ s)
    m = a @ rotations(tunes) @ symplectic_inverse(a)
    v, q = eigenmodes(m)
    np.testing.assert_allclose(q, tunes, atol=1e-10)


def test_unstable_6d_map_raises():
    m = np.eye(6)
    m[0:2, 0:2] = [[2.0, 0.0], [0.0, 0.5]]
    with pytest.raises(UnstableLatticeError, match="unstable"):
        eigenmodes(m)


def test_tfs_round_trip(tmp_path, ring_twiss):
    import tfs

    path = madcrab.write_tfs(ring_twiss, tmp_path / "twiss.tfs")
    back = tfs.read(path)
    assert back.headers["Q1"] == pytest.approx(ring_twiss.attrs["q1"], rel=1e-10)
    assert back.headers["DQ2"] == pytest.approx(ring_twiss.attrs["dq2"], rel=1e-10)
    assert back.headers["LENGTH"] == pytest.approx(ring_twiss.attrs["length"])
    assert back.headers["TYPE"] == "TWISS"
    for c in ("S", "BETX", "ALFX", "MUX", "DX"):
        np.testing.assert_allclose(back[c].to_numpy(), ring_twiss[c.lower()].to_numpy(),
                                   rtol=1e-10, atol=1e-12)
    assert list(back["NAME"])[:2] == [n.upper() for n in ring_twiss["name"][:2]]


def test_cli_twiss_prints_and_writes(tmp_path, capsys):
    from madcrab.cli import main

    png, out = tmp_path / "t.png", tmp_path / "t.tfs"
    rc = main(["twiss", str(LATTICES / "fodo_ring.seq"), "--columns", "name", "s", "betx",
               "dx", "--tfs", str(out), "--plot", str(png), "--max-rows", "5"])
    assert rc == 0
    text = capsys.readouterr().out
    assert "betx" in text and "q1" in text and "dq1" in text
    assert out.exists() and png.stat().st_size > 10_000


@pytest.mark.slow
@pytest.mark.xtrack_build
def test_6d_optics_vs_xtrack(ring, xtrack_compiling):
    """Normal-mode betas and Qs of the fodo ring with RF against xtrack's 6-D twiss.

    xtrack's element models differ from MAD-X's (exact drifts and bends), so the
    comparison is to 1e-3 relative."""
    xt = xtrack_compiling
    from cpymad.madx import Madx
    from xtrack.mad_loader import MadLoader

    m = Madx(stdout=False)
    m.chdir(str(LATTICES))
    m.call("fodo_ring.seq")
    m.use(sequence="fodo_ring")
    line = MadLoader(m.sequence.fodo_ring, allow_thick=True).make_line()
    line.particle_ref = xt.Particles(mass0=ring.beam.mass * 1e9, q0=1,
                                     p0c=ring.beam.pc * 1e9)
    tw_x = line.twiss(method="6d")
    tw = twiss(ring, method="6d")
    assert tw.attrs["qs"] == pytest.approx(tw_x.qs, rel=2e-3)
    ip_x = list(tw_x.name).index("ip")
    ip = ring.index("ip")
    assert tw["beta11"].iloc[ip] == pytest.approx(tw_x.betx[ip_x], rel=1e-3)
    assert tw["beta22"].iloc[ip] == pytest.approx(tw_x.bety[ip_x], rel=1e-3)
    assert tw.attrs["q1"] % 1 == pytest.approx(tw_x.qx % 1, abs=1e-4)


def test_coupled_flag_and_6d_tunes_exact(ring, ring_twiss):
    """Exact properties: the fodo ring has no skew, tilted or solenoid element, so the
    x-y blocks of its one-turn map are zero and ``coupled`` is False (a tilted
    quadrupole makes it True: test_twiss_vs_madx); the 6-D twiss's ``q1``, ``q2``, ``qs``
    are the eigen-tunes of the 6-D one-turn map (numpy's eigenvalues), integer part
    from the 4-D twiss."""
    assert ring_twiss.attrs["coupled"] is False
    tw6 = twiss(ring, method="6d")
    m = one_turn_map(ring)
    frac = np.abs(np.angle(np.linalg.eigvals(m))) / (2 * np.pi)   # each mode twice
    for key, q4 in (("q1", ring_twiss.attrs["q1"]), ("q2", ring_twiss.attrs["q2"]),
                    ("qs", None)):
        q = tw6.attrs[key]
        f = q % 1.0
        gap = np.min(np.minimum(np.abs(frac - f), np.abs(frac - (1.0 - f))))
        assert gap < 1e-9, (key, q, frac)
        if q4 is not None:
            assert math.floor(q) == math.floor(q4)


def test_chromaticity_about_the_6d_orbit_is_the_fixed_momentum_one():
    """RF on, LAG 0.45 and a kicker orbit: the 6-D closed orbit has delta0 = -2.0e-5,
    and twiss takes its optics about it; its chromaticity is, by definition (MAD-X's
    without its RF double count, see the README), dQ/dPT at fixed momentum about the
    4-D orbits at delta = 0 and delta = CHROM_STEP. Oracle: the same ring with the RF
    off (the 4-D path only). Measured: dq1 differs by 2.7e-4 (the cavity's
    synchro-betatron terms in the 4-D block of the 6-D map), dq2 by 1e-8; tolerance
    1e-3. dq1 and dq2 differ by 3e-3 here, so a swapped plane is seen too."""
    src = (LATTICES / "fodo_ring.seq").read_text()
    assert "bpm: monitor;" in src
    src = src.replace("bpm: monitor;", "bpm: kicker, hkick=1e-5, vkick=-1e-5;")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", madcrab.MadxWarning)
        warnings.simplefilter("ignore", MadcrabWarning)
        lat = madcrab.loads(src + "\nlag_rf = 0.45;\nuse, sequence=fodo_ring;\n")
        from madcrab.optics.closed_orbit import closed_orbit_6d
        assert abs(closed_orbit_6d(lat).start[5]) > 1e-5     # the 6-D path is taken
        on = twiss(lat).attrs
        lat.vars["v_rf"] = 0.0
        off = twiss(lat).attrs
    assert abs(off["dq1"] - off["dq2"]) > 2e-3
    for k in ("dq1", "dq2"):
        assert on[k] == pytest.approx(off[k], abs=1e-3), k


def test_optics_inside_ends_and_positions(ring, ring_twiss):
    """Exact properties of ``optics_inside``: a point at fraction f of an element sits at
    ``s_exit - (1 - f) l``; at f = 1 the optics carried through the whole element are
    the table's own exit values (another computation: the table propagates the periodic
    solution along the ring); ``add_re_columns`` returns the table it extends."""
    from madcrab.optics.twiss import add_re_columns, optics_inside
    ins = optics_inside(ring_twiss, ring, fractions=[0.3, 1.0])
    assert len(ins) > 10
    idx = ins["index"].to_numpy()
    f = ins["fraction"].to_numpy()
    s_exit = ring_twiss["s"].to_numpy()[idx]
    length = ring_twiss["l"].to_numpy()[idx]
    np.testing.assert_allclose(ins["s"], s_exit - (1 - f) * length, rtol=0, atol=1e-12)
    end = f == 1.0
    assert end.any() and (~end).any()
    for c in ("betx", "alfx", "mux", "bety", "alfy", "muy", "dx", "dpx", "dy", "dpy", "x",
              "px", "y", "py"):
        np.testing.assert_allclose(ins[c].to_numpy()[end],
                                   ring_twiss[c].to_numpy()[idx[end]], rtol=1e-9, atol=1e-9,
                                   err_msg=c)
    t = ring_twiss.copy()
    assert add_re_columns(t, ring) is t and "re56" in t
    # s_range keeps exactly the elements that overlap it
    part = optics_inside(ring_twiss, ring, fractions=[0.5], s_range=(20.0, 40.0))
    full = optics_inside(ring_twiss, ring, fractions=[0.5])
    hi = ring_twiss["s"].to_numpy()[full["index"]]
    lo = hi - ring_twiss["l"].to_numpy()[full["index"]]
    want = full["index"].to_numpy()[(hi >= 20.0) & (lo <= 40.0)]
    assert 0 < len(want) < len(full)
    assert list(part["index"]) == list(want)



def test_6d_tunes_about_a_6d_orbit_are_the_eigen_tunes_of_its_one_turn_map():
    """RF on with LAG 0.45 and a kicker orbit (6-D orbit with z0, delta0 != 0): the 6-D
    twiss's ``q1, q2, qs`` (normal-mode phases accumulated element by element) are the
    eigen-tunes (numpy) of the one-turn map about that orbit, assembled by another path
    (``RingMaps``, the IR check's maps about the closed orbit). The ring ends with a
    quadrupole here, so a map product that misses the last element is seen."""
    from madcrab.optics.ring_maps import RingMaps
    src = (LATTICES / "fodo_ring.seq").read_text()
    src = src.replace("bpm: monitor;", "bpm: kicker, hkick=1e-5, vkick=-1e-5;")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", madcrab.MadxWarning)
        warnings.simplefilter("ignore", MadcrabWarning)
        lat = madcrab.loads(src + "\nlag_rf = 0.45;\nuse, sequence=fodo_ring;\n")
        # without the $end marker: the last element is a quadrupole (its map is not 1)
        assert lat.elements[-1].keyword == "marker"
        lat = madcrab.Lattice(list(lat.elements[:-1]), lat.beam, name="no_end",
                              vars=lat.vars)
        assert lat.elements[-1].keyword == "quadrupole"
        tw6 = twiss(lat, method="6d")
        ring = RingMaps(lat, orbit="closed")
    x0 = ring.orbit(True).at(0)
    assert abs(x0[4]) > 1e-3 and abs(x0[5]) > 1e-6
    frac = np.abs(np.angle(np.linalg.eigvals(ring.one_turn(0, True)))) / (2 * np.pi)
    for key in ("q1", "q2", "qs"):
        f = tw6.attrs[key] % 1.0
        gap = np.min(np.minimum(np.abs(frac - f), np.abs(frac - (1.0 - f))))
        assert gap < 1e-9, (key, tw6.attrs[key], frac)


def test_equal_tunes_uncoupled_and_unstable_cos_mu():
    """Exact cases of the Edwards-Teng solution: a one-turn MATRIX with the same rotation
    (nu = 0.23, beta = 3 m) in x and y makes det|C + B^+| + ((trA - trD)/2)^2 exactly 0,
    the degenerate but stable case (R = 0): q1 = q2 = the eigen-tune, betx = bety; and an
    unstable ring reports cos mu = trace / 2 of its own one-turn block (numpy)."""
    mu, b = 2 * math.pi * 0.23, 3.0
    rot = {"11": math.cos(mu), "12": b * math.sin(mu), "21": -math.sin(mu) / b,
           "22": math.cos(mu)}
    attrs = ", ".join([f"rm{i}{j}={v!r}" for (i, j), v in
                       ((tuple(k), v) for k, v in rot.items())]
                      + [f"rm{int(k[0]) + 2}{int(k[1]) + 2}={v!r}" for k, v in rot.items()])
    text = (f"beam, particle=positron, energy=3;\nm: matrix, {attrs};\n"
            "r: sequence, l=1, refer=entry;\nm, at=0;\nendsequence;\nuse, sequence=r;\n")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", madcrab.MadxWarning)
        warnings.simplefilter("ignore", MadcrabWarning)
        ring = madcrab.loads(text)
        tw = twiss(ring)
    m = one_turn_map(ring)        # the matrix and the 1 m drift after it: x and y alike
    assert np.array_equal(m[0:2, 0:2], m[2:4, 2:4])
    cos_mu = 0.5 * np.trace(m[0:2, 0:2])
    assert tw.attrs["q1"] % 1 == pytest.approx(math.acos(cos_mu) / (2 * math.pi), abs=1e-12)
    assert tw.attrs["q2"] == tw.attrs["q1"]
    assert tw["betx"].iloc[-1] == tw["bety"].iloc[-1] > 0
    for var, value, plane in (("kqd", -2.0, "x"), ("kqf", 2.0, "y")):
        lat = fodo_ring()
        lat.vars[var] = value
        # twiss works on the symplectified one-turn map (as MAD-X's twcpin); for maps this
        # unstable (cos mu ~ 4e5, 4e7) that moves the trace by 2e-6 (x), 3.2% (y): 5%
        m = one_turn_map(lat)
        with pytest.raises(UnstableLatticeError) as info:
            twiss(lat)
        half = {"x": 0.5 * np.trace(m[0:2, 0:2]), "y": 0.5 * np.trace(m[2:4, 2:4])}
        assert info.value.plane == plane
        assert info.value.value == pytest.approx(half[plane], rel=0.05)


def test_optics_inside_a_coupled_ring_ends_on_the_table():
    """With a tilted doublet quadrupole (vertical dispersion, coupling): at f = 1
    ``optics_inside`` gives the table's dispersion, orbit and Edwards-Teng functions
    (the same map, cut at its end; the Edwards-Teng step from the row before with its
    coupling matrix against the table's closed form from the start)."""
    from madcrab.optics.twiss import optics_inside
    text = ((LATTICES / "fodo_ring.seq").read_text()
            + "\nqx2, tilt=0.03;\nuse, sequence=fodo_ring;\n")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", madcrab.MadxWarning)
        lat = madcrab.loads(text, cwd=LATTICES)
    tw = twiss(lat)
    assert np.abs(tw["dy"]).max() > 1e-3
    ins = optics_inside(tw, lat, fractions=[1.0])
    idx = ins["index"].to_numpy()
    assert np.abs(tw["r11"]).max() > 1e-3
    for c in ("dx", "dpx", "dy", "dpy", "x", "px", "y", "py", "betx", "alfx", "mux",
              "bety", "alfy", "muy"):
        np.testing.assert_allclose(ins[c], tw[c].to_numpy()[idx], rtol=1e-9, atol=1e-12,
                                   err_msg=c)
