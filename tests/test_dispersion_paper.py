"""The paper's analytic results (Sec. III) on the model lattices in ``lattices/``.

Oracle: the paper's closed-form equations (``madcrab.optics.crab_formulas``), evaluated
from the lattice files' own MAD-X variables; madcrab computes the same quantities from the
parsed lattice (element maps, ``madcrab.dispersion``). Exact results must agree to
round-off; first-order and weak-coupling results within the size of the terms they drop
(each test states its bound).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import madcrab
from madcrab.ir import formulas as cf
from madcrab.optics.dispersion import closed_orbit_dispersion, propagate_dispersion
from madcrab.optics.maps import transfer_maps

LATTICES = Path(__file__).resolve().parent.parent / "lattices"
IX = [0, 1, 4, 5]  # (x, px, z, delta): the paper's 4-D phase space


def load(name: str, **settings) -> madcrab.Lattice:
    lat = madcrab.load(LATTICES / name)
    for key, value in settings.items():
        lat.vars[key] = value
    return lat


def product(maps: np.ndarray, idx) -> np.ndarray:
    r = np.eye(6)
    for i in idx:
        r = maps[i] @ r
    return r


def ir_pieces(lat):
    """R_b (CCB exit -> IP), C_b, R_a (IP -> CCA entrance), C_a, R_r (CCA -> CCB)."""
    maps = transfer_maps(lat)
    n = len(maps)
    b, p, a = lat.index("ccb"), lat.index("ip"), lat.index("cca")
    return (product(maps, range(b + 1, p + 1)), maps[b], product(maps, range(p + 1, a)),
            maps[a], product(maps, [*range(a + 1, n), *range(0, b)]))


def params(lat) -> dict:
    v = lat.vars
    names = ("theta_c", "beta_cc", "beta_star", "nu_x", "nu_z", "sigma_z", "sigma_delta",
             "lambda_ir")
    out = {k: float(v[k]) for k in names}
    out["mux"] = 2 * np.pi * out["nu_x"]
    out["muz"] = 2 * np.pi * out["nu_z"]
    return out


def row(table, name: str):
    return table.loc[table.name == name].iloc[0]


# --------------------------------------------------------------------------- ideal IR
def test_ideal_ir_closes_the_crab_bump():
    """Eq. headOnCollisionCondition: zeta* = (-theta_c, 0) at the IP; zero outside the
    crab cavities. The only leak is the IR drifts' r56 = 2 Lambda/gamma^2 (5e-8 m):
    k_eta = 2 theta_c r56 = 1.3e-9 m, so eta outside stays below 1e-6 m and zeta* is
    -theta_c to 1e-7 relative (near nu_x = nu_z the closed-orbit leak is amplified)."""
    lat = load("crab_ir_ideal.seq")
    t = madcrab.dispersion(lat)
    p = params(lat)
    ip = row(t, "ip")
    assert abs(ip.zeta_x + p["theta_c"]) < 1e-7 * p["theta_c"]
    assert abs(ip.zeta_px) < 1e-9 and abs(ip.eta_x) < 1e-9
    out = t[(t.s < row(t, "ccb").s - 1e-9) | (t.s > row(t, "cca").s + 1e-9)]
    assert np.abs(out[["zeta_x", "zeta_px"]].values).max() < 1e-9
    assert np.abs(t[["eta_x", "eta_px"]].values).max() < 1e-6
    assert t.attrs["q1"] == pytest.approx(p["nu_x"], abs=1e-8)
    assert t.attrs["qs"] == pytest.approx(p["nu_z"], abs=1e-8)


@pytest.mark.parametrize("name", ["crab_ir_ideal.seq", "crab_ir_dispersion.seq",
                                  "crab_ir_phase.seq"])
def test_crab_voltage_gives_the_papers_strength(name):
    """Eq. CCstrength through docs/physics.md's mapping; changing theta_c or beta_cc in the
    file changes VOLT (lambda = theta_c / (Lambda sin Psi))."""
    lat = load(name)
    for settings in ({}, {"theta_c": 0.02}, {"beta_cc": 150.0}):
        for key, value in settings.items():
            lat.vars[key] = value
        p = params(lat)
        for cc, psi_var in (("ccb", "psi_b"), ("cca", "psi_a")):
            psi = float(lat.vars[psi_var]) if psi_var in lat.vars else np.pi / 2
            lam, k_c, phi_c = lat[cc].kick_strength(lat.beam)
            assert lam == pytest.approx(cf.crab_strength_needed(
                p["theta_c"], np.sqrt(p["beta_cc"] * p["beta_star"]), psi), rel=1e-12)
            assert k_c == pytest.approx(2 * np.pi * lat[cc].freq * 1e6
                                        / (lat.beam.beta * 299_792_458.0), rel=1e-12)
            assert phi_c == 0.0


# --------------------------------------------------------------------------- (d, d')
def test_dispersion_ir_model_is_the_papers_matrices():
    """R_b, R_a of Sec. momentumDispersionLeakage, C_b, C_a, and R_t1 = R_b R_r R_a."""
    lat = load("crab_ir_dispersion.seq")
    p = params(lat)
    d, dp, r56 = (float(lat.vars[k]) for k in ("d_cc", "dp_cc", "r56_ir"))
    big = p["lambda_ir"]
    rb, cb, ra, ca, rr = ir_pieces(lat)
    rb_paper = np.array([[0, big, 0, -big * dp], [-1 / big, 0, 0, d / big],
                         [dp, -d, 1, r56], [0, 0, 0, 1]])
    ra_paper = np.array([[0, big, 0, d], [-1 / big, 0, 0, -dp],
                         [-d / big, big * dp, 1, r56], [0, 0, 0, 1]])
    lam = p["theta_c"] / big
    c_paper = np.array([[1, 0, 0, 0], [0, 1, -lam, 0], [0, 0, 1, 0], [-lam, 0, 0, 1]])
    assert np.allclose(rb[np.ix_(IX, IX)], rb_paper, rtol=0, atol=1e-12)
    assert np.allclose(ra[np.ix_(IX, IX)], ra_paper, rtol=0, atol=1e-12)
    assert np.allclose(cb[np.ix_(IX, IX)], c_paper, rtol=0, atol=1e-15)
    assert np.allclose(ca[np.ix_(IX, IX)], c_paper, rtol=0, atol=1e-15)
    rt1 = cf.one_turn_map_Rt1(p["mux"], p["muz"], p["beta_star"], p["sigma_z"],
                              p["sigma_delta"])
    assert np.allclose((rb @ rr @ ra)[np.ix_(IX, IX)], rt1, rtol=0, atol=1e-12)


def test_dispersion_at_crab_cavities_with_crabs_off():
    lat = load("crab_ir_dispersion.seq", on_crab=0)
    t = madcrab.dispersion(lat)
    assert np.allclose([row(t, "ccb").eta_x, row(t, "ccb").eta_px], [1.0, 1.0], atol=1e-12)
    assert np.allclose([row(t, "cca").eta_x, row(t, "cca").eta_px], [1.0, -1.0], atol=1e-12)
    assert np.abs([row(t, "ip").eta_x, row(t, "ip").eta_px]).max() < 1e-12
    assert np.abs(t[["zeta_x", "zeta_px"]].values).max() < 1e-12


@pytest.mark.parametrize("d, dp, r56", [(1.0, 1.0, 2.0), (0.3, -0.5, 0.1), (0.0, 0.0, 0.5),
                                        (-0.7, 0.2, -1.0)])
def test_dispersion_before_and_after_collision(d, dp, r56):
    """Eqs. dispersionBeforeCollision / AfterCollision exact (1e-12 relative) and first
    order (Eqs. ...1stOrder). Bound tested: the first-order error equals the neglected
    second-order terms to 2%: zeta: Lambda lambda^2 d; eta_x: Lambda lambda^2 d (d d' -
    r56); eta_px: -lambda^2 d^3 / Lambda (signs flip after the IP). Residual
    eta_a + eta_b = (k_eta, 0) (Eq. ketaDef) within |2 Lambda lambda^2 d (d d' - r56)|
    plus |2 lambda^2 d^3 / Lambda| (px)."""
    lat = load("crab_ir_dispersion.seq", d_cc=d, dp_cc=dp, r56_ir=r56)
    p = params(lat)
    big = p["lambda_ir"]
    lam = p["theta_c"] / big
    # Before: open propagation from the CCB entrance with the crabs-off state (0, (d, d')).
    t = madcrab.dispersion(lat, mode="open", start="ccb", zeta0=np.zeros(4),
                           eta0=[d, dp, 0, 0])
    ip = row(t, "ip")
    zeta_b = np.array([ip.zeta_x, ip.zeta_px])
    eta_b = np.array([ip.eta_x, ip.eta_px])
    z_ex, e_ex = cf.dispersion_before_collision(lam, big, d, dp, r56)
    scale = max(np.abs(e_ex).max(), np.abs(z_ex).max())
    assert np.abs(zeta_b - z_ex).max() < 1e-12 * scale + 1e-16
    assert np.abs(eta_b - e_ex).max() < 1e-12 * scale + 1e-16
    # After: IP (0, 0) -> CCA -> kick -> back to the IP (the paper's projection).
    rb, cb, ra, ca, _ = ir_pieces(lat)
    z_a, e_a = propagate_dispersion(np.linalg.inv(ra) @ ca @ ra, np.zeros(4), np.zeros(4))
    za_ex, ea_ex = cf.dispersion_after_collision(lam, big, d, dp, r56)
    assert np.abs(z_a[:2] - za_ex).max() < 1e-12 * scale + 1e-16
    assert np.abs(e_a[:2] - ea_ex).max() < 1e-12 * scale + 1e-16
    # First order and the size of the neglected terms.
    z1, e1 = cf.dispersion_before_collision_first_order(lam, big, d, dp, r56,
                                                        p["beta_cc"], p["beta_star"])
    second_b = np.array([big * lam**2 * d, 0.0]), np.array(
        [big * lam**2 * d * (d * dp - r56), -lam**2 * d**3 / big])
    for exact, first, second in ((zeta_b, z1, second_b[0]), (eta_b, e1, second_b[1])):
        err = exact - first
        assert np.all(np.abs(err - second) <= 0.02 * np.abs(second) + 1e-17), (err, second)
    za1, ea1 = cf.dispersion_after_collision_first_order(lam, big, d, dp, r56)
    assert np.all(np.abs((z_a[:2] - za1) + second_b[0]) <= 0.02 * abs(second_b[0][0]) + 1e-17)
    # Residual momentum dispersion.
    k_eta = cf.k_eta(p["theta_c"], d, dp, r56)
    resid = eta_b + e_a[:2] - np.array([k_eta, 0.0])
    bound = np.array([abs(2 * big * lam**2 * d * (d * dp - r56)),
                      abs(2 * lam**2 * d**3 / big)]) * 1.02 + 1e-16
    assert np.all(np.abs(resid) <= bound), (resid, bound)
    # Crab dispersion closes at the IP to first order: zeta_a + zeta_b = O(lambda^2 d).
    assert abs(zeta_b[0] + z_a[0]) <= 2.02 * big * lam**2 * abs(d) + 1e-17


def test_one_turn_map_Rt2():
    """Eq. Rt2: (R_b R_r R_a)(R_a^-1 C_a R_a)(R_b C_b R_b^-1) from the lattice equals the
    paper's first-order form. Bound: the dropped terms are 2 lambda |d| (diagonal),
    theta_c^2 (Lambda d'^2 + 2 |r56| + ...) and k_eta^2-size; we test |difference| <=
    3 (lambda |d| + theta_c^2 (Lambda d'^2 + 2 |r56| + 1)) element by element, and that
    the exact one-turn map seen in the head-on frame is this product to 1e-12."""
    for d, dp, r56 in ((1.0, 1.0, 2.0), (0.1, 0.2, 0.1), (0.0, 0.0, 0.3)):
        lat = load("crab_ir_dispersion.seq", d_cc=d, dp_cc=dp, r56_ir=r56)
        p = params(lat)
        rb, cb, ra, ca, rr = ir_pieces(lat)
        ka = np.linalg.inv(ra) @ ca @ ra
        kb = rb @ cb @ np.linalg.inv(rb)
        rt2 = rb @ rr @ ra @ ka @ kb
        # The lattice's one-turn map at the IP, in the frame with CCB's kick removed.
        from madcrab.optics.maps import one_turn_map
        m_ip = one_turn_map(lat, at="ip")
        assert np.allclose(np.linalg.inv(kb) @ m_ip @ kb, rt2, rtol=0, atol=1e-12)
        k_eta = cf.k_eta(p["theta_c"], d, dp, r56)
        paper = cf.one_turn_map_Rt2(p["mux"], p["muz"], p["beta_star"], p["sigma_z"],
                                    p["sigma_delta"], k_eta)
        lam = p["theta_c"] / p["lambda_ir"]
        bound = 3 * (lam * abs(d) + p["theta_c"] ** 2 * (p["lambda_ir"] * dp**2
                                                        + 2 * abs(r56) + 1))
        # compare the kick parts R_t1^-1 R_t2 (the paper's bracket), element by element
        rt1 = (rb @ rr @ ra)[np.ix_(IX, IX)]
        kick = np.linalg.solve(rt1, rt2[np.ix_(IX, IX)])
        kick_paper = np.linalg.solve(rt1, paper)
        assert np.abs(kick - kick_paper).max() <= bound
        assert np.allclose(kick_paper[[0, 2], [3, 1]], k_eta, rtol=1e-12)


def test_closed_orbit_momentum_leakage_vs_weak_coupling():
    """zeta_co,x and eta_co,x (equations after Eq. stabilityCriterion) against the exact
    closed orbit of the one-turn map in the head-on frame (R_t1 C_a' C_b', from the
    lattice), with d = d' = 0, r56 = 0.05 m: the relative error grows as nu_x -> nu_z
    (0.069) and stays below |W| ~ sqrt(det H) / (2 |cos mu_x - cos mu_z|), the coupling
    the approximation neglects against 1."""
    errors = []
    for nu_x in (0.25, 0.15, 0.1, 0.085, 0.078, 0.074, 0.071):
        lat = load("crab_ir_dispersion.seq", d_cc=0.0, dp_cc=0.0, r56_ir=0.05, nu_x=nu_x)
        p = params(lat)
        rb, cb, ra, ca, rr = ir_pieces(lat)
        kb = rb @ cb @ np.linalg.inv(rb)
        rt2 = rb @ rr @ ra @ np.linalg.inv(ra) @ ca @ ra @ kb
        co = closed_orbit_dispersion(rt2)
        et = closed_orbit_dispersion(rt2, "edwards-teng")
        assert np.abs(co.zeta - et.zeta).max() < 1e-10 * max(1, np.abs(co.zeta).max())
        assert np.abs(co.eta - et.eta).max() < 1e-10 * max(1, np.abs(co.eta).max())
        k_eta = cf.k_eta(p["theta_c"], 0.0, 0.0, 0.05)
        zw = cf.zeta_co_x(p["mux"], p["muz"], k_eta=k_eta, sigma_z=p["sigma_z"],
                          sigma_delta=p["sigma_delta"])
        ew = cf.eta_co_x(p["mux"], p["muz"], k_eta=k_eta)
        dl = np.cos(p["mux"]) - np.cos(p["muz"])
        det_h = (k_eta**2 * np.sin(p["mux"]) * np.sin(p["muz"]) * p["sigma_delta"]
                 / (p["sigma_z"] * p["beta_star"]))
        w = np.sqrt(det_h) / (2 * abs(dl))
        ez, ee = abs(co.zeta[0] / zw - 1), abs(co.eta[0] / ew - 1)
        assert ez < w and ee < w, (nu_x, ez, ee, w)
        errors.append(ez)
    assert all(b > a for a, b in zip(errors[:-1], errors[1:], strict=True)), errors
    assert errors[-1] > 50 * errors[0]


# --------------------------------------------------------------------------- phase error
def test_phase_error_model_phases_and_crab_leakage():
    """Eq. zetabCrabDispersionLeakage, zeta_a, zeta_a + zeta_b = (0, k_zeta) (Eq.
    kzetaDef) with Eq. CCstrength strengths, exact to 1e-12; phase advances from the
    lattice maps."""
    for dpsi_b, dpsi_a in ((0.5 * np.pi / 180, 0.0), (0.02, -0.01), (-0.03, 0.03)):
        lat = load("crab_ir_phase.seq", dpsi_b=dpsi_b, dpsi_a=dpsi_a)
        p = params(lat)
        psi_b, psi_a = np.pi / 2 + dpsi_b, np.pi / 2 + dpsi_a
        rb, cb, ra, ca, _ = ir_pieces(lat)
        big, bs = p["lambda_ir"], p["beta_star"]
        # the lattice's R_b, R_a are the paper's (beta_cc, alpha = 0 -> beta*, alpha = 0)
        rb_paper = np.array([[bs / big * np.cos(psi_b), big * np.sin(psi_b)],
                             [-np.sin(psi_b) / big, big / bs * np.cos(psi_b)]])
        ra_paper = np.array([[big / bs * np.cos(psi_a), big * np.sin(psi_a)],
                             [-np.sin(psi_a) / big, bs / big * np.cos(psi_a)]])
        assert np.allclose(rb[:2, :2], rb_paper, atol=1e-12)
        assert np.allclose(ra[:2, :2], ra_paper, atol=1e-12)
        lam_b = cf.crab_strength_needed(p["theta_c"], big, psi_b)
        lam_a = cf.crab_strength_needed(p["theta_c"], big, psi_a)
        t = madcrab.dispersion(lat, mode="open", start="ccb")
        ip = row(t, "ip")
        zeta_b = np.array([ip.zeta_x, ip.zeta_px])
        expected_b = -big * lam_b * np.array([np.sin(psi_b), np.cos(psi_b) / bs])
        assert np.abs(zeta_b - expected_b).max() < 1e-14
        z_a, _ = propagate_dispersion(np.linalg.inv(ra) @ ca @ ra, np.zeros(4), np.zeros(4))
        expected_a = -big * lam_a * np.array([-np.sin(psi_a), np.cos(psi_a) / bs])
        assert np.abs(z_a[:2] - expected_a).max() < 1e-14
        k_zeta = cf.k_zeta(p["theta_c"], psi_a, psi_b, bs)
        assert np.allclose(zeta_b + z_a[:2], [0.0, k_zeta], rtol=0, atol=1e-14)


def test_one_turn_map_Rt3():
    """The equation after Eq. kzetaDef. The paper writes '='; the exact product differs
    by r65 = (J zeta_a') . zeta_b (M_zeta(z1) M_zeta(z2) = M_zeta(z1 + z2) only for
    parallel z1, z2), of second order in theta_c: |difference| <= 2 theta_c^2 (|cot
    Psi_a| + |cot Psi_b|) / beta* + 1e-12."""
    lat = load("crab_ir_phase.seq", dpsi_b=0.02, dpsi_a=-0.005)
    p = params(lat)
    psi_b, psi_a = np.pi / 2 + 0.02, np.pi / 2 - 0.005
    rb, cb, ra, ca, rr = ir_pieces(lat)
    rt3 = rb @ rr @ ra @ (np.linalg.inv(ra) @ ca @ ra) @ (rb @ cb @ np.linalg.inv(rb))
    k_zeta = cf.k_zeta(p["theta_c"], psi_a, psi_b, p["beta_star"])
    paper = cf.one_turn_map_Rt3(p["mux"], p["muz"], p["beta_star"], p["sigma_z"],
                                p["sigma_delta"], k_zeta)
    bound = 2 * p["theta_c"] ** 2 * (abs(1 / np.tan(psi_a)) + abs(1 / np.tan(psi_b))) \
        / p["beta_star"] + 1e-12
    rt1 = (rb @ rr @ ra)[np.ix_(IX, IX)]
    kick = np.linalg.solve(rt1, rt3[np.ix_(IX, IX)])
    kick_paper = np.linalg.solve(rt1, paper)
    diff = kick - kick_paper
    assert np.abs(diff).max() <= bound
    # the difference is the r65 term (J zeta_a') . zeta_b, of size theta_c^2 k_zeta-ish
    assert np.abs(diff).max() == pytest.approx(abs(diff[3, 2]), rel=1e-6)
    assert abs(diff[3, 2]) > 1e-7


def test_closed_orbit_crab_leakage_vs_weak_coupling():
    """Eq. closedOrbitDispersionFromCrabLeakage against the exact closed orbit (head-on
    frame) for Psi_b = pi/2 + 0.5 deg: error grows as nu_x -> nu_z, below |W| =
    sqrt(det H) / (2 |cos mu_x - cos mu_z|) with det H = k_zeta^2 sin mu_x sin mu_z
    beta* sigma_z / sigma_delta, plus theta_c^2 / |k_zeta beta*| for the r65 term of
    R_t3 the paper drops."""
    errors = []
    for nu_x in (0.25, 0.15, 0.1, 0.085, 0.078, 0.074):
        lat = load("crab_ir_phase.seq", nu_x=nu_x)
        p = params(lat)
        psi_b = np.pi / 2 + float(lat.vars["dpsi_b"])
        psi_a = np.pi / 2 + float(lat.vars["dpsi_a"])
        rb, cb, ra, ca, rr = ir_pieces(lat)
        kb = rb @ cb @ np.linalg.inv(rb)
        rt3 = rb @ rr @ ra @ np.linalg.inv(ra) @ ca @ ra @ kb
        co = closed_orbit_dispersion(rt3)
        k_zeta = cf.k_zeta(p["theta_c"], psi_a, psi_b, p["beta_star"])
        zw = cf.zeta_co_x(p["mux"], p["muz"], k_zeta=k_zeta, beta_star=p["beta_star"])
        assert cf.eta_co_x(p["mux"], p["muz"], k_zeta=k_zeta) == 0.0
        dl = np.cos(p["mux"]) - np.cos(p["muz"])
        det_h = (k_zeta**2 * np.sin(p["mux"]) * np.sin(p["muz"]) * p["beta_star"]
                 * p["sigma_z"] / p["sigma_delta"])
        bound = np.sqrt(det_h) / (2 * abs(dl)) + p["theta_c"] ** 2 / abs(k_zeta * p["beta_star"])
        err = abs(co.zeta[0] / zw - 1)
        assert err < bound, (nu_x, err, bound)
        errors.append(err)
    assert all(b > a for a, b in zip(errors[:-1], errors[1:], strict=True)), errors


def test_stability_criteria_cannot_fail_between_0_and_half():
    for mux in np.linspace(0.05, 0.45, 9) * 2 * np.pi:
        for muz in np.linspace(0.01, 0.49, 7) * 2 * np.pi:
            assert cf.stability_criterion_momentum_leakage(mux, muz, 0.1, 0.5, 0.02,
                                                           5.5e-4) > 0
            assert cf.stability_criterion_crab_leakage(mux, muz, 1e-3, 0.5, 0.02,
                                                       5.5e-4) > 0


# --------------------------------------------------------------------------- along a ring
@pytest.mark.parametrize("name", ["crab_ir_dispersion.seq", "crab_ir_phase.seq",
                                  "eic_like_ring.seq"])
def test_block_diagonal_along_the_ring_and_periodic(name):
    """M(zeta2, eta2)^-1 R M(zeta1, eta1) is block diagonal to 1e-12 (relative to the
    size of Rbar) for every element, and the closed solution returns to itself after a
    turn; closed forms and the general rule give the same table; another start element
    gives the same closed solution."""
    from madcrab.optics.dispersion import decoupled_map

    lat = load(name)
    t = madcrab.dispersion(lat)
    maps = transfer_maps(lat)
    zeta = t[["zeta_x", "zeta_px", "zeta_y", "zeta_py"]].to_numpy()
    eta = t[["eta_x", "eta_px", "eta_y", "eta_py"]].to_numpy()
    z_in = np.vstack([t.attrs["zeta0"], zeta[:-1]])
    e_in = np.vstack([t.attrs["eta0"], eta[:-1]])
    rbar = decoupled_map(maps, z_in, e_in, zeta, eta)
    off = np.maximum(np.abs(rbar[:, :4, 4:]).max(axis=(1, 2)),
                     np.abs(rbar[:, 4:, :4]).max(axis=(1, 2)))
    assert (off / np.abs(rbar).max(axis=(1, 2))).max() < 1e-12
    blocks = t[["r55_bar", "r56_bar", "r65_bar", "r66_bar"]].to_numpy().reshape(-1, 2, 2)
    assert np.allclose(rbar[:, 4:, 4:], blocks, rtol=0, atol=1e-10)
    assert np.allclose(zeta[-1], t.attrs["zeta0"], atol=1e-12)
    assert np.allclose(eta[-1], t.attrs["eta0"], atol=1e-10)
    general = madcrab.dispersion(lat, closed_forms=False)
    cols = ["zeta_x", "zeta_px", "eta_x", "eta_px", "r55_bar", "r56_bar", "r65_bar",
            "r66_bar"]
    assert np.allclose(general[cols].to_numpy(), t[cols].to_numpy(), rtol=0, atol=1e-10)
    other = madcrab.dispersion(lat, start="ip")
    assert np.allclose(other[cols].to_numpy(), t[cols].to_numpy(), rtol=0, atol=1e-9)


def test_ring_without_rf_is_unstable_in_z_and_bad_input_is_reported():
    lat = load("eic_like_ring.seq", on_rf=0)
    with pytest.raises(madcrab.UnstableLatticeError, match="longitudinal"):
        madcrab.dispersion(lat)
    lat = load("crab_ir_ideal.seq")
    with pytest.raises(madcrab.MadcrabError, match="start element 'nowhere'"):
        madcrab.dispersion(lat, start="nowhere")
    with pytest.raises(madcrab.MadcrabError, match="unknown mode"):
        madcrab.dispersion(lat, mode="periodic")
    # an open line from the IP with the head-on values: zeta* is carried to the CCA,
    # whose kick removes it (the bump closes)
    t = madcrab.dispersion(lat, mode="open", start="ip", zeta0=[-0.0125, 0.0],
                           eta0=[0.0, 0.0])
    assert t.name.iloc[0] == "ip" and t.name.iloc[-1] == "ring$end"
    assert abs(row(t, "cca").zeta_x) < 1e-15 and abs(row(t, "cca").zeta_px) < 1e-12


@pytest.mark.parametrize("nu_x", [0.03, 0.05, 0.06, 0.075, 0.1, 0.25])
def test_eigen_equals_edwards_teng_on_the_lattice(nu_x):
    """nu_x below and above nu_z = 0.069, (d, d', r56) = (1 m, 1, 2 m): 1e-10 relative."""
    lat = load("crab_ir_dispersion.seq", nu_x=nu_x)
    a = madcrab.dispersion(lat)
    b = madcrab.dispersion(lat, method="edwards-teng")
    cols = ["zeta_x", "zeta_px", "eta_x", "eta_px"]
    scale = np.abs(a[cols].to_numpy()).max()
    assert np.abs(a[cols].to_numpy() - b[cols].to_numpy()).max() < 1e-10 * scale
    assert 0.9 < b.attrs["g"] <= 1.0 and np.shape(b.attrs["W"]) == (2, 2)


@pytest.mark.parametrize("qs", [0.005, 0.032])
def test_small_synchrotron_tune_on_the_eic_like_ring(qs):
    """Modes identified by symplectic norm (docs/physics.md): the tunes stay (0.08, 0.06, qs)
    and zeta* = -theta_c with crab cavities on at small Qs (Xsuite 0.118 swaps modes on
    such rings); Edwards-Teng agrees."""
    lat = load("eic_like_ring.seq", qs_target=qs)
    a = madcrab.dispersion(lat)
    assert a.attrs["q1"] == pytest.approx(0.08, abs=1e-6)
    assert a.attrs["q2"] == pytest.approx(0.06, abs=1e-6)
    assert a.attrs["qs"] == pytest.approx(qs, rel=0.01)
    ip = row(a, "ip")
    assert ip.zeta_x == pytest.approx(-float(lat.vars["theta_c"]), rel=1e-7)
    b = madcrab.dispersion(lat, method="edwards-teng")
    assert np.abs(a.zeta_x - b.zeta_x).max() < 1e-12
