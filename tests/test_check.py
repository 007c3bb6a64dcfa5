"""``madcrab.check_ir`` and ``madcrab check`` on the paper's IR models in ``lattices/``.

Oracles: the paper's analytic results (Eqs. dispersionBeforeCollision, ketaDef, kzetaDef,
CCstrength), typed here from the paper with the lattice files' own parameters (read from
``lattice.vars``, so that changing a variable moves both sides), and an independent
eigenvector computation of the closed-orbit crab dispersion from the one-turn map.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import brentq

import madcrab
from madcrab import IRCheckError, check_ir
from madcrab.cli import main

LATTICES = Path(__file__).resolve().parent.parent / "lattices"
IDEAL = LATTICES / "crab_ir_ideal.seq"
DISPERSION = LATTICES / "crab_ir_dispersion.seq"
PHASE = LATTICES / "crab_ir_phase.seq"
THETA_C = 12.5e-3


def load(path: Path) -> madcrab.Lattice:
    if not path.exists():
        pytest.fail(f"expected lattice {path.name} is missing", pytrace=False)
    return madcrab.load(str(path))


def set_initial_size(lat) -> None:
    """Table initialSize: beta* = 0.45 m, beta = 222 m (sigma_x = 95 um is passed to
    check_ir: the file's BEAM takes ``ex = ex_beam`` by value, as MAD-X does)."""
    lat.vars["beta_star"] = 0.45
    lat.vars["beta_cc"] = 222.0


def bisect(f, lo: float, hi: float, n: int = 40) -> float:
    """Root of a boolean ``f`` that changes between ``lo`` and ``hi``."""
    f_lo = f(lo)
    assert f(hi) != f_lo
    for _ in range(n):
        mid = 0.5 * (lo + hi)
        if f(mid) == f_lo:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def closed_orbit_zeta_x_outside_bump(lat) -> float:
    """Independent of madcrab.check: the paper's R_t = R_b M_CCB R_b^-1, R_b with the
    crab cavities off (the file's ``on_crab = 0``), and the closed-orbit zeta_x from the
    real and imaginary parts of the longitudinal eigenvector (numpy)."""
    names = [e.name for e in lat.elements]
    i_b, i_ip = names.index("ccb"), names.index("ip")
    maps_on = madcrab.transfer_maps(lat)
    lat.vars["on_crab"] = 0
    maps_off = madcrab.transfer_maps(lat)
    lat.vars["on_crab"] = 1

    def prod(maps):
        m = np.eye(6)
        for r in maps:
            m = r @ m
        return m

    n = len(maps_on)
    b_off = prod(maps_off[i_b:i_ip + 1])
    m_ccb = prod(np.concatenate([maps_on[i_b:], maps_on[:i_b]]))
    r_t = b_off @ m_ccb @ np.linalg.inv(b_off)
    w, v = np.linalg.eig(r_t)
    k = int(np.argmax(np.abs(v[4]) ** 2 + np.abs(v[5]) ** 2))
    basis = np.column_stack([v[:, k].real, v[:, k].imag])
    assert n > 0
    return float((basis[:4] @ np.linalg.inv(basis[4:]))[0, 0])


# ---------------------------------------------------------------------- ideal IR
def test_ideal_ir_passes_every_criterion():
    lat = load(IDEAL)
    r = check_ir(lat, theta_c=THETA_C)
    print(r)
    assert r.passed
    assert {c.verdict for c in r.criteria} <= {"PASS", "N/A"}
    assert all(c.verdict == "PASS" for c in r.criteria if "stability" not in c.name)
    # the stability criteria cannot fail at nu_x = 0.08, nu_z = 0.069: said, not PASSed
    stab = [c for c in r.criteria if "stability" in c.name]
    assert len(stab) == 2 and all(c.verdict == "N/A" and "cannot fail" in c.note for c in stab)
    v = lat.vars
    assert r.beta_star.value == pytest.approx(v["beta_star"], rel=1e-9)
    assert r.beta_ccb.value == pytest.approx(v["beta_cc"], rel=1e-9)
    assert r.psi_b.value == pytest.approx(math.pi / 2, abs=1e-9)
    assert r.psi_a.value == pytest.approx(math.pi / 2, abs=1e-9)
    assert r.nu_x.value == pytest.approx(v["nu_x"], abs=1e-9)
    assert r.nu_z.value == pytest.approx(v["nu_z"], abs=1e-9)
    lam = math.sqrt(v["beta_cc"] * v["beta_star"])
    assert r.Lambda_b.value == pytest.approx(lam, rel=1e-9)
    # Eq. CCstrength at pi/2, and the head-on condition at the IP
    assert r.lambda_b.value == pytest.approx(THETA_C / lam, rel=1e-6)
    assert r.lambda_b_needed.value == pytest.approx(THETA_C / lam, rel=1e-9)
    assert r.zeta_b.value[0] == pytest.approx(-THETA_C, rel=1e-6)
    assert r.zeta_ip.value[0] == pytest.approx(-THETA_C, rel=1e-5)
    assert abs(r.k_zeta.value) < 1e-12
    assert "sigma_x" in str(r) and "N/A" in str(r)


def test_theta_c_inferred_and_said_so():
    lat = load(IDEAL)
    r = check_ir(lat)
    assert r.theta_c.value == pytest.approx(THETA_C, rel=1e-6)
    assert "inferred" in r.theta_c.equation
    assert any("inferred" in n for n in r.notes)
    assert "two sides" in r.criterion("closure").equation


# ---------------------------------------------------------------------- momentum dispersion
@pytest.mark.parametrize("d, dp, r56", [(1.0, 1.0, 2.0), (0.5, -0.3, 0.1), (0.0, 0.0, 1.0)])
def test_k_eta_first_order(d, dp, r56):
    """k_eta = 2 theta_c (d d' + r56) (Eq. ketaDef) with the file's d, d', r56; the
    neglected terms are second order, relative size <= 2 lambda |d| + 1e-5 (bound used)."""
    lat = load(DISPERSION)
    lat.vars["d_cc"], lat.vars["dp_cc"], lat.vars["r56_ir"] = d, dp, r56
    r = check_ir(lat, theta_c=THETA_C)
    expected = 2 * THETA_C * (d * dp + r56)
    lam = THETA_C / math.sqrt(lat.vars["beta_cc"] * lat.vars["beta_star"])
    assert r.k_eta.value == pytest.approx(expected, rel=2 * lam * abs(d) + 1e-5)
    assert r.d_ccb.value == pytest.approx(d, abs=1e-9)
    assert r.dp_ccb.value == pytest.approx(dp, abs=1e-9)
    assert r.r56_b.value == pytest.approx(r56, abs=1e-9)
    print(f"d={d} d'={dp} r56={r56}: k_eta = {r.k_eta.value:.9g} m, 2 theta_c (d d' + r56)"
          f" = {expected:.9g} m")


def test_dispersion_before_collision_exact():
    """Eq. dispersionBeforeCollision (exact) with Fig. distribution's parameters."""
    lat = load(DISPERSION)
    r = check_ir(lat, theta_c=THETA_C)
    v = lat.vars
    d, dp, r56 = v["d_cc"], v["dp_cc"], v["r56_ir"]
    lam_ir = math.sqrt(v["beta_cc"] * v["beta_star"])
    lb = r.lambda_b.value
    assert lb == pytest.approx(THETA_C / lam_ir, rel=1e-6)
    zb = -lam_ir * lb / (1 + lb * d)
    eb_x = (1 + lb * d) * lb * d * lam_ir * dp + r56 * (1 - lb * d) * lam_ir * lb
    eb_px = -(1 + lb * d) * lb * d * d / lam_ir
    assert r.zeta_b.value[0] == pytest.approx(zb, rel=1e-9)
    assert r.eta_b.value[0] == pytest.approx(eb_x, rel=1e-5)
    assert r.eta_b.value[1] == pytest.approx(eb_px, rel=1e-5)


def crab_flip_setup():
    lat = load(DISPERSION)
    set_initial_size(lat)
    lat.vars["d_cc"], lat.vars["dp_cc"], lat.vars["r56_ir"] = 0.2, 1.0, 0.2  # d d' + r56 = 0.4
    return lat


def test_crab_constraint_flips_where_exact_zeta_co_reaches_bound():
    """d d' + r56 = 0.4 m, Table initialSize: nu_x from 0.25 towards nu_z flips
    Eq. constraintGivenByCrab PASS -> FAIL; the flip tune agrees with the tune where the
    exact closed-orbit |zeta_co,x| (one-turn map, eigenvector) reaches factor sigma_x /
    sigma_z."""
    lat = crab_flip_setup()

    def report(nu):
        lat.vars["nu_x"] = nu
        return check_ir(lat, theta_c=THETA_C, sigma_x=95e-6)

    r0 = report(0.25)
    crab = r0.criterion("constraintGivenByCrab")
    assert crab.verdict == "PASS"
    assert r0.sigma_x.value == pytest.approx(95e-6, rel=1e-6)
    nu_z = lat.vars["nu_z"]
    assert report(nu_z + 0.005).criterion("constraintGivenByCrab").verdict == "FAIL"
    flip = bisect(lambda nu: report(nu).criterion("constraintGivenByCrab").passed,
                  0.25, nu_z + 0.005, 30)
    bound = 0.1 * 95e-6 / lat.vars["sigma_z"]

    def exact_inside(nu):
        lat.vars["nu_x"] = nu
        return abs(closed_orbit_zeta_x_outside_bump(lat)) <= bound

    exact = bisect(exact_inside, 0.25, nu_z + 0.005, 30)
    lat.vars["nu_x"] = flip
    zeta_report = report(flip).zeta_co_x.value
    print(f"crab-constraint flip at nu_x = {flip:.5f}; exact |zeta_co,x| = bound at "
          f"nu_x = {exact:.5f}; report zeta_co_x there = {zeta_report:.4g}, bound {bound:.4g}")
    # measured (this lattice, bisection to 1e-10): flip 0.10610, exact 0.10628, a gap of
    # 1.8e-4 (the paper's first-order k_eta against the exact closed orbit), and the
    # report's |zeta_co,x| 0.57% above the bound there; tolerances 1.7x those
    assert abs(flip - exact) < 3e-4
    assert abs(zeta_report) == pytest.approx(bound, rel=0.01)


# ---------------------------------------------------------------------- phase error
def test_phase_ir_reports_k_zeta():
    lat = load(PHASE)
    r = check_ir(lat, theta_c=THETA_C)
    v = lat.vars
    psi_b, psi_a = math.pi / 2 + v["dpsi_b"], math.pi / 2 + v["dpsi_a"]
    assert r.psi_b.value == pytest.approx(psi_b, abs=1e-9)
    assert r.psi_a.value == pytest.approx(psi_a, abs=1e-9)
    k_zeta = -THETA_C * (1 / math.tan(psi_a) + 1 / math.tan(psi_b)) / v["beta_star"]
    assert r.k_zeta.value == pytest.approx(k_zeta, rel=1e-6)
    lam = math.sqrt(v["beta_cc"] * v["beta_star"])
    assert r.lambda_b.value == pytest.approx(THETA_C / (lam * math.sin(psi_b)), rel=1e-6)
    print(f"phase IR: k_zeta = {r.k_zeta.value:.6g} 1/m (Eq. kzetaDef {k_zeta:.6g})")


@pytest.mark.parametrize("xi_x", [None, 0.09])
def test_phase_scan_flips_at_reported_allowed_delta_psi(xi_x):
    """Psi_a = Psi_b = pi/2 - Delta Psi set through the file's dpsi_b, dpsi_a: the crab-
    leakage verdict flips at the |Delta Psi| the report gives as allowed."""
    lat = load(PHASE)
    eq = "zetaConstraintFromCrabLeakageBB" if xi_x else "zetaConstraintFromCrabLeakage"

    def report(dpsi):
        lat.vars["dpsi_b"] = lat.vars["dpsi_a"] = -dpsi
        return check_ir(lat, theta_c=THETA_C, xi_x=xi_x)

    r0 = report(0.0)
    allowed = r0.allowed_delta_psi.value
    assert r0.criterion(eq).verdict == "PASS"
    flip = bisect(lambda x: report(x).criterion(eq).passed, 0.0, 3 * allowed, 40)
    print(f"xi_x = {xi_x}: allowed |Delta Psi| = {math.degrees(allowed):.4f} deg, verdict "
          f"flips at {math.degrees(flip):.4f} deg\n{r0.allowed_delta_psi_formula}")
    assert flip == pytest.approx(allowed, rel=1e-4)
    # and symmetric in the sign of the error
    assert not report(-1.01 * allowed).criterion(eq).passed
    assert report(-0.99 * allowed).criterion(eq).passed
    for piece in ("sigma_x =", "sigma_z =", "theta_c =", "factor =", "nu_z ="):
        assert piece in r0.allowed_delta_psi_formula


# ---------------------------------------------------------------------- beam-beam
@pytest.mark.parametrize("nu_x, nu_y", [(0.08, 0.06), (0.07, 0.12)])
def test_dynamical_tune_eic_above_013(nu_x, nu_y):
    """Paper Sec. weak-strong: xi_x = 0.09 (beta* = 55 cm) gives a dynamical horizontal tune
    above 0.13 at both working points."""
    lat = load(IDEAL)
    lat.vars["beta_star"] = 0.55
    lat.vars["nu_x"], lat.vars["nu_y"] = nu_x, nu_y
    r = check_ir(lat, theta_c=THETA_C, xi_x=0.09, xi_y=0.10)
    print(f"({nu_x}, {nu_y}): nu_x_bar = {r.nu_x_bar.value:.5f}, beta*_bar = "
          f"{r.beta_star_bar.value:.4f} m, nu_y_bar = {r.nu_y_bar.value:.5f}")
    assert r.nu_x.value == pytest.approx(nu_x, abs=1e-9)
    assert r.nu_x_bar.value > 0.13
    # thin-lens oracle: cos mu_bar = cos mu - 2 pi xi sin mu (d' = 0)
    mu = 2 * math.pi * nu_x
    assert math.cos(2 * math.pi * r.nu_x_bar.value) == pytest.approx(
        math.cos(mu) - 2 * math.pi * 0.09 * math.sin(mu), rel=1e-9)
    assert r.criterion("zetaConstraintFromCrabLeakageBB").verdict == "PASS"


# ---------------------------------------------------------------------- from the lattice
def test_numbers_follow_the_seq_text():
    if not IDEAL.exists():
        pytest.fail("expected lattice crab_ir_ideal.seq is missing", pytrace=False)
    text = IDEAL.read_text()
    base = check_ir(madcrab.loads(text, cwd=str(LATTICES)), theta_c=THETA_C)
    old = "beta_star   = 0.5;"
    assert old in text
    changed = text.replace(old, "beta_star   = 0.8;").replace(
        "nu_x        = 0.08;", "nu_x        = 0.21;")
    r = check_ir(madcrab.loads(changed, cwd=str(LATTICES)), theta_c=THETA_C)
    assert base.beta_star.value == pytest.approx(0.5, rel=1e-9)
    assert r.beta_star.value == pytest.approx(0.8, rel=1e-9)
    assert r.nu_x.value == pytest.approx(0.21, abs=1e-9)
    assert r.Lambda_b.value == pytest.approx(math.sqrt(200 * 0.8), rel=1e-9)
    assert r.sigma_x.value == pytest.approx(math.sqrt(20e-9 * 0.8), rel=1e-6)
    assert r.allowed_delta_psi.value != base.allowed_delta_psi.value


# ---------------------------------------------------------------------- errors
def _ideal_text() -> str:
    if not IDEAL.exists():
        pytest.fail("expected lattice crab_ir_ideal.seq is missing", pytrace=False)
    return IDEAL.read_text()


def test_error_no_ip():
    text = _ideal_text().replace("ip:  marker;", "xp:  marker;").replace("  ip,", "  xp,")
    with pytest.raises(IRCheckError, match="no IP found.*ip\\*"):
        check_ir(madcrab.loads(text))


def test_error_two_ips_lists_them():
    # ip2 at the ring's start: the crab cavities of ip lie between ip and ip2 (a second IP
    # between the IP and a crab cavity would end that side's group there)
    text = _ideal_text().replace("ip:  marker;", "ip:  marker; ip2: marker;").replace(
        "  arc, at = 0;", "  ip2, at = 0;\n  arc, at = 0;")
    with pytest.raises(IRCheckError, match="2 candidate IPs.*ip2 .*ip "):
        check_ir(madcrab.loads(text))
    assert check_ir(madcrab.loads(text), ip="ip", theta_c=THETA_C).passed


def test_error_named_ip_missing():
    with pytest.raises(madcrab.MadxNameError, match="nowhere"):
        check_ir(madcrab.loads(_ideal_text()), ip="nowhere")


def test_error_no_crab_on_one_side():
    text = _ideal_text().replace("cca: crabcavity, l = 0, volt := v_cc, freq := f_cc, lag = 0;",
                                 "cca: marker;")
    with pytest.raises(IRCheckError, match="only one CRABCAVITY"):
        check_ir(madcrab.loads(text))


def test_error_crab_cavities_off():
    lat = madcrab.loads(_ideal_text())
    lat.vars["on_crab"] = 0
    with pytest.raises(IRCheckError, match="ccb, cca are off"):
        check_ir(lat)


def test_error_unstable_ring():
    lat = madcrab.loads(_ideal_text())
    lat.vars["nu_x"] = 0.5
    with pytest.raises(madcrab.UnstableLatticeError, match="crab cavities off"):
        check_ir(lat)


# ---------------------------------------------------------------------- CLI
def test_cli_exit_codes_and_json(tmp_path, capsys):
    if not (IDEAL.exists() and DISPERSION.exists()):
        pytest.fail("expected lattice files are missing", pytrace=False)
    out = tmp_path / "report.json"
    assert main(["check", str(IDEAL), "--theta-c", "0.0125", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "constraintGivenByCrab" in text and "RESULT: PASS" in text
    data = json.loads(out.read_text())
    for key in ("k_eta", "k_zeta", "psi_a", "psi_b", "beta_star", "Lambda_b", "zeta_co_x",
                "eta_co_x", "zeta_co_x_weak", "nu_x", "nu_z", "r56_b", "lambda_b",
                "lambda_b_needed", "allowed_delta_psi", "allowed_dd_r56"):
        assert set(data[key]) >= {"value", "unit", "equation"}, key
    assert data["passed"] is True
    for c in data["criteria"]:
        assert set(c) >= {"name", "value", "limit", "margin", "verdict", "equation"}
    # a failing design
    assert main(["check", str(DISPERSION), "--theta-c", "0.0125"]) == 1
    # several files: the worst status; JSON a list
    assert main(["check", "--each", str(IDEAL), str(DISPERSION), "--json", str(out)]) == 1
    assert len(json.loads(out.read_text())) == 2
    # bad input: exit 2
    assert main(["check", str(IDEAL), "--ip", "nowhere"]) == 2
    assert main(["check", str(tmp_path / "missing.seq")]) == 2
    assert "nowhere" in capsys.readouterr().err


def test_cli_unstable_ring_exit_2(tmp_path, capsys):
    text = _ideal_text().replace("nu_x        = 0.08;", "nu_x        = 0.5;")
    path = tmp_path / "unstable.seq"
    path.write_text(text)
    assert main(["check", str(path)]) == 2
    assert "no stable" in capsys.readouterr().err


# ---------------------------------------------------------------------- stability
def test_stability_is_a_real_test_when_nu_z_above_half():
    """With nu_z = 1 - 0.069 (the longitudinal motion turning the other way) the paper's
    Eq. stabilityCriterion is a real test: PASS while the ring is stable, and the ring with
    the crab cavities on turns unstable where it says (eigenvalues of the one-turn map)."""
    lat = load(DISPERSION)
    lat.vars["nu_z"] = 1 - 0.069
    lat.vars["nu_x"] = 0.1
    r = check_ir(lat, theta_c=THETA_C)
    stab = r.criterion("stability, momentum leakage")
    assert stab.verdict == "PASS" and "real test" in stab.note
    assert any("sum resonance" in n for n in r.notes)

    def stable(nu):
        lat.vars["nu_x"] = nu
        try:
            check_ir(lat, theta_c=THETA_C)
        except madcrab.UnstableLatticeError as exc:
            assert "Eq. stabilityCriterion gives -" in str(exc)
            return False
        return True

    edge = bisect(stable, 0.1, 0.0695, 30)
    # where the criterion's left-hand side (paper formula, typed) crosses zero
    k_eta = 2 * THETA_C * (lat.vars["d_cc"] * lat.vars["dp_cc"] + lat.vars["r56_ir"])
    mu_z = 2 * math.pi * (1 - 0.069)
    beta_z = lat.vars["sigma_z"] / lat.vars["sigma_delta"]

    def lhs_positive(nu):
        mu = 2 * math.pi * nu
        return ((math.cos(mu) - math.cos(mu_z)) ** 2
                + k_eta ** 2 * math.sin(mu) * math.sin(mu_z) / (lat.vars["beta_star"] * beta_z)
                ) > 0

    predicted = bisect(lhs_positive, 0.1, 0.0695, 40)
    print(f"nu_z = 0.931: ring unstable below nu_x = {edge:.5f}, Eq. stabilityCriterion "
          f"predicts {predicted:.5f}")
    assert abs(edge - predicted) < 5e-4


# ---------------------------------------------------------------------- asymmetric IR
class _Mat(madcrab.elements.Element):
    keyword = "matrix"

    def __init__(self, name, m):
        super().__init__(name)
        self.m = np.asarray(m, dtype=float)

    def linear_map(self, beam, delta=0.0, orbit=None):
        return self.m.copy()


class _Marker(madcrab.elements.Element):
    keyword = "marker"

    def linear_map(self, beam, delta=0.0, orbit=None):
        return np.eye(6)


class _ThinCrab(madcrab.elements.Element):
    """The paper's linear C_b, C_a with lambda = VOLT (a stand-in, not a MAD-X cavity)."""

    keyword = "crabcavity"
    parameters = {"volt": 0.0}

    def linear_map(self, beam, delta=0.0, orbit=None):
        m = np.eye(6)
        m[1, 4] = m[5, 0] = -self.volt
        return m


def _embed(m4: np.ndarray, ry: np.ndarray | None = None) -> np.ndarray:
    m = np.eye(6)
    ix = [0, 1, 4, 5]
    m[np.ix_(ix, ix)] = m4
    if ry is not None:
        m[2:4, 2:4] = ry
    return m


def _rot(mu: float, beta: float) -> np.ndarray:
    return np.array([[math.cos(mu), beta * math.sin(mu)], [-math.sin(mu) / beta, math.cos(mu)]])


def asymmetric_ir(db, dpb, r56b, da, dpa, r56a, beta_star=0.5, beta=200.0):
    """The paper's R_b (dispersion (db, dpb) at CCB) and R_a written for the dispersion
    (da, dpa) at CCA (the paper's R_a is da = d, dpa = -d'), the arc closing R_t1."""
    lam_ir = math.sqrt(beta * beta_star)
    rb = np.array([[0, lam_ir, 0, -lam_ir * dpb], [-1 / lam_ir, 0, 0, db / lam_ir],
                   [dpb, -db, 1, r56b], [0, 0, 0, 1]])
    ra = np.array([[0, lam_ir, 0, da], [-1 / lam_ir, 0, 0, dpa],
                   [-da / lam_ir, -lam_ir * dpa, 1, r56a], [0, 0, 0, 1]])
    rt1 = np.zeros((4, 4))
    rt1[:2, :2] = _rot(2 * math.pi * 0.25, beta_star)
    rt1[2:, 2:] = _rot(2 * math.pi * 0.069, 0.02 / 5.5e-4)
    rr = np.linalg.inv(rb) @ rt1 @ np.linalg.inv(ra)
    lam = THETA_C / lam_ir
    els = [_Marker("ip"), _Mat("ra", _embed(ra)), _ThinCrab("cca", volt=lam),
           _Mat("rr", _embed(rr, _rot(2 * math.pi * 0.12, 1.0))), _ThinCrab("ccb", volt=lam),
           _Mat("rb", _embed(rb))]
    beam = madcrab.Beam(particle="electron", energy=10.0, ex=1e-8, sigt=0.02, sige=5.5e-4)
    return madcrab.Lattice(els, beam, name="asymmetric")


@pytest.mark.parametrize("args", [(1, 1, 2, 1, -1, 2), (0.5, 0.2, 0.1, -0.3, 0.4, 0.7),
                                  (0, 0, 0, 1, 1, 0)])
def test_k_eta_first_order_asymmetric(args):
    """Each side adds its first-order eta (Eqs. dispersionBeforeCollision1stOrder,
    dispersionAfterCollision1stOrder with (d, d') -> (d_a, -d'_a) at CCA):
    k_eta = theta_c (d_b d'_b + r56_b) + theta_c (r56_a - d_a d'_a); symmetric: Eq. ketaDef."""
    db, dpb, r56b, da, dpa, r56a = args
    r = check_ir(asymmetric_ir(*args), theta_c=THETA_C)
    expected = THETA_C * (db * dpb + r56b + r56a - da * dpa)
    assert (r.d_ccb.value, r.dp_ccb.value, r.d_cca.value, r.dp_cca.value) == pytest.approx(
        (db, dpb, da, dpa), abs=1e-9)
    assert (r.r56_b.value, r.r56_a.value) == pytest.approx((r56b, r56a), abs=1e-12)
    lam = THETA_C / 10.0
    assert r.k_eta.value == pytest.approx(expected, rel=2 * lam * max(abs(db), abs(da)) + 1e-6)
    assert r.k_eta_first_order.value == pytest.approx(expected, rel=1e-9)


@pytest.mark.parametrize("dp", [0.0, 0.3])
@pytest.mark.parametrize("nu_x", [0.08, 0.07])
def test_dynamical_tune_and_beta_vs_lattice_with_beam_beam_lens(nu_x, dp):
    """Eq. dynamicalTuneAndBeta (with a_x from the lattice's Lambda, theta_c, d') against
    the lattice's own one-turn map at the IP times the linear beam-beam map in the
    Frenet-Serret frame, L^-1 B L (Eqs. lorentzBoost, linearBB, linearBB2): its
    horizontal eigen-tune, and beta* in the paper's frame R_t1 R_bb (the crab kicks
    folded into the IP: T^-1 M T with T = R_b C_b R_b^-1; d = r56 = 0, so k_eta = 0)."""
    from madcrab.optics.dispersion import closed_orbit_dispersion
    lat = load(DISPERSION)
    lat.vars["beta_star"] = 0.55
    lat.vars["d_cc"], lat.vars["dp_cc"], lat.vars["r56_ir"] = 0.0, dp, 0.0
    lat.vars["nu_x"] = nu_x
    r = check_ir(lat, theta_c=THETA_C, xi_x=0.09)
    names = [e.name for e in lat.elements]
    i_b, i_ip = names.index("ccb"), names.index("ip")
    on = madcrab.transfer_maps(lat)
    lat.vars["on_crab"] = 0
    off = madcrab.transfer_maps(lat)
    lat.vars["on_crab"] = 1

    def prod(maps):
        out = np.eye(6)
        for x in maps:
            out = x @ out
        return out

    t = prod(on[i_b:i_ip + 1]) @ np.linalg.inv(prod(off[i_b:i_ip + 1]))
    m = madcrab.one_turn_map(lat, at="ip")
    f = 0.55 / (4 * math.pi * 0.09)
    boost = np.eye(6)
    boost[0, 4], boost[5, 1] = THETA_C, -THETA_C
    lens = np.eye(6)
    lens[1, 0] = -1 / f
    m_bb = np.linalg.inv(t) @ m @ np.linalg.inv(boost) @ lens @ boost @ t
    nu_bar = closed_orbit_dispersion(m_bb).tunes[0]
    beta_bar = m_bb[0, 1] / math.sin(2 * math.pi * nu_bar)
    print(f"nu_x = {nu_x}, d' = {dp}: nu_x_bar = {r.nu_x_bar.value:.6f} (lattice + lens "
          f"{nu_bar:.6f}), beta*_bar = {r.beta_star_bar.value:.5f} m (lattice + lens "
          f"{beta_bar:.5f} m)")
    assert r.nu_x_bar.value == pytest.approx(nu_bar, abs=1e-9)
    assert r.beta_star_bar.value == pytest.approx(beta_bar, rel=1e-9)


# ---------------------------------------------------------------------- MAD-X oracle
@pytest.mark.parametrize("dpsi_b, dpsi_a", [(0.5 * math.pi / 180, 0.0), (-0.02, 0.013)])
def test_optics_vs_madx_twiss(dpsi_b, dpsi_a):
    """beta at the crab cavities and the IP, Psi_b, Psi_a and nu_x of the report against
    MAD-X TWISS (cpymad) of the same file, crab cavities off (MAD-X's TWISS is 4-D)."""
    cpymad = pytest.importorskip("cpymad.madx")
    if not PHASE.exists():
        pytest.fail("expected lattice crab_ir_phase.seq is missing", pytrace=False)
    m = cpymad.Madx(stdout=False)
    m.call(str(PHASE))
    m.input(f"on_crab = 0; dpsi_b = {dpsi_b!r}; dpsi_a = {dpsi_a!r}; use, sequence=ring;")
    tw = m.twiss(sequence="ring").dframe()
    q1 = float(m.table.summ.q1[0])
    m.exit()
    lat = load(PHASE)
    lat.vars["dpsi_b"], lat.vars["dpsi_a"] = dpsi_b, dpsi_a
    r = check_ir(lat, theta_c=THETA_C)
    two_pi = 2 * math.pi
    assert r.beta_ccb.value == pytest.approx(tw.loc["ccb", "betx"], rel=1e-9)
    assert r.beta_cca.value == pytest.approx(tw.loc["cca", "betx"], rel=1e-9)
    assert r.beta_star.value == pytest.approx(tw.loc["ip", "betx"], rel=1e-9)
    assert r.psi_b.value == pytest.approx(two_pi * (tw.loc["ip", "mux"] - tw.loc["ccb", "mux"]),
                                          abs=1e-9)
    assert r.psi_a.value == pytest.approx(two_pi * (tw.loc["cca", "mux"] - tw.loc["ip", "mux"]),
                                          abs=1e-9)
    assert r.nu_x.value == pytest.approx(q1 % 1.0, abs=1e-9)


# ---------------------------------------------------------------------- EIC-like ring
EIC = LATTICES / "eic_like_ring.seq"


def test_eic_like_ring_vs_madx():
    """The EIC-like ring (real drifts, quadrupoles, dipoles, RF, a crab pair): the report's
    optics against MAD-X TWISS with the crab cavities switched off (their VOLT = 0), the
    crab strengths against Eq. CCstrength, and the bump closes (Eq.
    headOnCollisionCondition)."""
    cpymad = pytest.importorskip("cpymad.madx")
    lat = load(EIC)
    r = check_ir(lat)
    print(r)
    (ccb,), (cca,), ip = r.crab_before.value, r.crab_after.value, r.ip.value
    m = cpymad.Madx(stdout=False)
    m.call(str(EIC))
    seq = lat.name
    m.input(f"use, sequence={seq}; {ccb}->volt = 0; {cca}->volt = 0;")
    tw = m.twiss(sequence=seq).dframe()
    m.exit()
    tw.index = [str(i).split(":")[0] for i in tw.index]
    assert r.beta_star.value == pytest.approx(tw.loc[ip, "betx"], rel=1e-6)
    assert r.beta_ccb.value == pytest.approx(tw.loc[ccb, "betx"], rel=1e-6)
    assert r.beta_cca.value == pytest.approx(tw.loc[cca, "betx"], rel=1e-6)
    two_pi = 2 * math.pi
    assert r.psi_b.value == pytest.approx(two_pi * (tw.loc[ip, "mux"] - tw.loc[ccb, "mux"]),
                                          abs=1e-6)
    assert r.psi_a.value == pytest.approx(two_pi * (tw.loc[cca, "mux"] - tw.loc[ip, "mux"]),
                                          abs=1e-6)
    assert r.lambda_b.value == pytest.approx(r.lambda_b_needed.value, rel=1e-3)
    assert r.lambda_a.value == pytest.approx(r.lambda_a_needed.value, rel=1e-3)
    assert r.criterion("closure").verdict == "PASS"
    if r.nu_z.value > 0.5:
        assert any("sum resonance" in n for n in r.notes)


def test_closure_fails_when_crabs_do_not_match_theta_c():
    """Crab strengths set for 10 mrad (the file's theta_c) checked against the design
    12.5 mrad: the bump tilts by 10 mrad, Eq. headOnCollisionCondition fails by 2.5 mrad;
    inferred, theta_c = 10 mrad and the two sides agree."""
    lat = load(IDEAL)
    lat.vars["theta_c"] = 0.010
    r = check_ir(lat, theta_c=THETA_C)
    c = r.criterion("closure")
    assert c.verdict == "FAIL"
    assert c.value == pytest.approx(THETA_C - 0.010, rel=1e-6)
    r = check_ir(lat)
    assert r.theta_c.value == pytest.approx(0.010, rel=1e-6)
    assert r.criterion("closure").verdict == "PASS"


@pytest.mark.parametrize("nu_x", [0.03, 0.05, 0.12, 0.25])
def test_weak_coupling_closed_orbit_vs_exact(nu_x):
    """The paper's weak-coupling zeta_co,x (momentum leakage, r56 = 0.4 m) against the exact
    closed orbit: magnitudes agree away from nu_z (within 1%); the sign agrees only for
    cos mu_x < cos mu_z (docs/physics.md: the paper's W lacks -sgn), which the report says."""
    lat = load(DISPERSION)
    lat.vars["d_cc"], lat.vars["dp_cc"], lat.vars["r56_ir"] = 0.0, 0.0, 0.4
    lat.vars["nu_x"] = nu_x
    r = check_ir(lat, theta_c=THETA_C)
    exact, weak = r.zeta_co_x.value, r.zeta_co_x_weak.value
    assert abs(weak) == pytest.approx(abs(exact), rel=1e-2)
    assert r.eta_co_x.value == pytest.approx(-r.k_eta.value / 2, rel=1e-2)
    above = math.cos(2 * math.pi * nu_x) > math.cos(2 * math.pi * lat.vars["nu_z"])
    assert (exact * weak < 0) == above
    assert any("wrong sign" in n for n in r.notes) == above


# ---------------------------------------------------------------------- exact verdicts
IP_DISPERSION = LATTICES / "crab_ir_ip_dispersion.seq"
THREE = LATTICES / "crab_ir_three_cavities.seq"


def closed_zeta_eta(m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Independent of madcrab: closed-orbit zeta and eta of a one-turn map from the
    real and imaginary parts of its longitudinal eigenvector (numpy): the plane
    [P; Q], K = P Q^-1, zeta = K[:, 0], k = K[:, 1], eta = k / (1 - (J zeta).k)."""
    w, v = np.linalg.eig(m)
    k = int(np.argmax(np.abs(v[4]) ** 2 + np.abs(v[5]) ** 2))
    return _plane_dispersion(np.column_stack([v[:, k].real, v[:, k].imag]))


def _plane_dispersion(basis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    kk = basis[:4] @ np.linalg.inv(basis[4:])
    zeta, k = kk[:, 0], kk[:, 1]
    jz = np.array([zeta[1], -zeta[0], zeta[3], -zeta[2]])
    return zeta, k / (1.0 - jz @ k)


@pytest.mark.parametrize("theta_c", [THETA_C, None])
def test_ip_dispersion_ring_fails_on_exact_and_names_cause(theta_c):
    """Momentum dispersion D* = 0.48 m at the IP, d' = +-0.048 at the crab cavities, d = 0:
    the paper's first-order criteria PASS (k_eta = 2 theta_c (d d' + r56) ~ 0), the exact
    closed-orbit momentum dispersion at the IP fails; the report says so and names
    eta_x* and the cavities' d'. The report's closed-orbit zeta*, eta* equal the
    eigenvector of the one-turn map at the IP (numpy)."""
    lat = load(IP_DISPERSION)
    r = check_ir(lat, theta_c=theta_c)
    print(r)
    assert not r.passed
    paper = [c for c in r.criteria if not c.name.startswith("exact")]
    assert all(c.passed for c in paper)
    exact_eta = r.criterion("exact eta at IP")
    assert exact_eta.verdict == "FAIL"
    zeta, eta = closed_zeta_eta(madcrab.one_turn_map(lat, at="ip"))
    assert r.eta_ip.value[0] == pytest.approx(eta[0], rel=1e-9)
    assert r.zeta_ip.value[0] == pytest.approx(zeta[0], rel=1e-9)
    assert r.eta_ip.value[0] == pytest.approx(lat.vars["dstar"], rel=1e-3)
    assert exact_eta.value == pytest.approx(abs(eta[0]) * r.sigma_delta.value, rel=1e-9)
    note = next(n for n in r.notes if "first-order criteria PASS" in n)
    assert "eta_x* = 0.48 m" in note and "ccb" in note and "0.048" in note
    assert r.dp_ccb.value == pytest.approx(lat.vars["dstar"] / 10.0, rel=1e-9)


@pytest.mark.parametrize("theta_c", [THETA_C, None])
def test_unmatched_ip_dispersion_fails_on_exact_tilt(theta_c):
    """The same IR with the arc's dispersion not closed (match_disp = 0: one dispersion kick
    R26 = p, R51 = -p a turn): eta_x* = 0.126 m at the IP, d' at the cavities, and the
    closed-orbit tilt at the IP is -0.074 instead of -theta_c. The paper's criteria PASS
    (k_eta ~ 0), the exact tilt FAILs; the report says so and names eta_x*; the tilt is
    the eigenvector of the one-turn map at the IP (numpy)."""
    lat = load(IP_DISPERSION)
    lat.vars["match_disp"] = 0
    r = check_ir(lat, theta_c=theta_c)
    assert not r.passed
    assert all(c.passed for c in r.criteria if not c.name.startswith("exact"))
    tilt = r.criterion("exact tilt at IP")
    assert tilt.verdict == "FAIL"
    zeta, _ = closed_zeta_eta(madcrab.one_turn_map(lat, at="ip"))
    assert r.zeta_ip.value[0] == pytest.approx(zeta[0], rel=1e-9)
    assert tilt.value == pytest.approx(abs(zeta[0] + r.theta_c.value) * r.sigma_z.value,
                                       rel=1e-9)
    assert r.theta_c.value == pytest.approx(THETA_C, rel=1e-2)
    note = next(n for n in r.notes if "first-order criteria PASS" in n)
    assert "exact tilt at IP" in note and "eta_x* =" in note and "at ccb" in note


@pytest.mark.parametrize("w, d_sp", [((0.5, 0.5, 0.0), 0.0), ((0.5, 0.5, 0.0), 1.5),
                                     ((1 / 3, 1 / 3, 1 / 3), 0.0), ((0.5, 0.3, 0.2), 1.5)])
def test_several_cavities_per_side_pass_and_theta_c_inferred(w, d_sp, tmp_path):
    """Two and three cavities per side, at one place or spread over 3 m with the phase
    kept: PASS, theta_c inferred to 1% (it is 12.5 mrad by construction: the cavities
    share one cavity's kick), every cavity named, an off one named as left out."""
    lat = load(THREE)
    lat.vars["w1"], lat.vars["w2"], lat.vars["w3"] = w
    lat.vars["d_sp"] = d_sp
    r = check_ir(lat)
    assert r.passed, str(r)
    assert r.theta_c.value == pytest.approx(THETA_C, rel=1e-2)
    n = 3 if w[2] else 2
    assert r.crab_before.value == [f"ccb{k}" for k in range(1, n + 1)]
    assert r.crab_after.value == [f"cca{k}" for k in range(1, n + 1)]
    if n == 2:
        assert any("ccb3 left out" in x for x in r.notes)
        assert any("cca3" in x for x in r.crab_excluded.value)
    data = json.loads(r.to_json())
    assert data["crab_before"] == r.crab_before.value
    assert data["crab_after"] == r.crab_after.value
    # named explicitly (several names) gives the same report
    named = check_ir(lat, crab_before=r.crab_before.value, crab_after=r.crab_after.value)
    assert named.theta_c.value == pytest.approx(r.theta_c.value, rel=1e-12)
    # with theta_c given the closure holds too
    assert check_ir(lat, theta_c=THETA_C).criterion("closure").verdict == "PASS"


def _flip_check(lat, var: str, lo: float, hi: float, crit: str, **kw) -> float:
    """Scan ``var`` from a PASS (``lo``) to a FAIL (``hi``) of criterion ``crit``: find
    where the reported value crosses the reported limit (Brent, on value/limit - 1) and
    check the verdict flips there: PASS just before, FAIL just after. Returns the
    ratio value/limit at the crossing."""
    def report(x):
        lat.vars[var] = x
        return check_ir(lat, **kw).criterion(crit)

    assert report(lo).verdict == "PASS"
    assert report(hi).verdict == "FAIL"
    def excess(x):
        c = report(x)
        return c.value / c.limit - 1.0

    flip = brentq(excess, lo, hi, xtol=1e-14, rtol=1e-12)
    step = 1e-7 * (hi - lo)
    assert report(flip - step).verdict == "PASS" and report(flip + step).verdict == "FAIL"
    c = report(flip)
    print(f"{crit}: flips at {var} = {flip:.9g}; value {c.value:.9g}, limit {c.limit:.9g}")
    return c.value / c.limit


def test_exact_eta_at_ip_flips_at_reported_limit():
    lat = load(IP_DISPERSION)
    ratio = _flip_check(lat, "dstar", 0.0, 0.48, "exact eta at IP", theta_c=THETA_C,
                        sigma_x=9.5e-5)
    assert ratio == pytest.approx(1.0, abs=1e-9)


def test_exact_tilt_flips_at_reported_limit():
    """The crab voltages set for theta (the file's theta_c) checked against 12.5 mrad."""
    lat = load(IDEAL)
    ratio = _flip_check(lat, "theta_c", THETA_C, 0.9 * THETA_C, "exact tilt at IP",
                        theta_c=THETA_C)
    assert ratio == pytest.approx(1.0, abs=1e-9)


def test_exact_zeta_leak_outside_bump_flips_at_reported_limit():
    """Phase errors of the IR leak crab dispersion into the ring."""
    lat = load(PHASE)
    ratio = _flip_check(lat, "dpsi_b", 0.0, -0.2, "exact leak outside bump zeta_x",
                        theta_c=THETA_C)
    assert ratio == pytest.approx(1.0, abs=1e-9)


def test_exact_eta_leak_outside_bump_flips_at_reported_limit():
    """An r56 between CCB and the IP leaks momentum dispersion into the ring."""
    lat = load(DISPERSION)
    lat.vars["d_cc"], lat.vars["dp_cc"] = 0.0, 0.0
    ratio = _flip_check(lat, "r56_ir", 0.0, 2.0, "exact leak outside bump eta_x",
                        theta_c=THETA_C)
    assert ratio == pytest.approx(1.0, abs=1e-9)


# ---------------------------------------------------------------------- planted mistakes
def test_closure_takes_the_worse_side():
    """CCB at 0.8 of its voltage, CCA right: the before side tilts 0.8 theta_c (Eq.
    dispersionBeforeCollision with d = 0: zeta_b = -Lambda lambda_b), so the closure
    error is 0.2 theta_c from that side (the after side's is 0) and the check FAILs;
    the VOLT that closes the bump is CCB's design voltage."""
    lat = load(IDEAL)
    design_volt = lat["ccb"].volt
    lat["ccb"].volt = 0.8 * design_volt
    r = check_ir(lat, theta_c=THETA_C)
    c = r.criterion("closure")
    assert c.verdict == "FAIL"
    assert c.value == pytest.approx(0.2 * THETA_C, rel=1e-6)
    assert r.volt_to_close_before.value[0] == pytest.approx(design_volt, rel=1e-6)
    assert r.volt_to_close_after.value[0] == pytest.approx(design_volt, rel=1e-6)
    assert any("closure fails" in n and "ccb" in n for n in r.notes)


@pytest.mark.parametrize("args", [(0.5, 0.2, 0.1, -0.3, 0.4, 0.7), (1, 0.5, 0.3, -0.4, 0.8, 1.1)])
def test_leakage_is_the_before_side_then_the_after_side(args):
    """The leakage seen at the IP is the dispersion of R_t1^-1 R_t with zero input, R_t =
    R_b M_CCB R_b^-1 the one-turn map with the crab kicks folded in, R_t1 the crab-off
    one-turn map at the IP (R_t = R_t1 (R_a^-1 C_a R_a)(R_b C_b R_b^-1)): built here
    from the element maps with numpy; the other product order gives other numbers."""
    lat = asymmetric_ir(*args)
    r = check_ir(lat, theta_c=THETA_C)
    on = madcrab.transfer_maps(lat)
    for e in lat.elements:
        if e.keyword == "crabcavity":
            e.volt = 0.0
    off = madcrab.transfer_maps(lat)

    def prod(maps):
        out = np.eye(6)
        for x in maps:
            out = x @ out
        return out

    # elements: ip, ra, cca, rr, ccb, rb (IP exit = point 1, CCB entrance = point 4)
    b_off = prod(off[4:6])
    r_t = b_off @ prod(np.concatenate([on[4:], on[:4]])) @ np.linalg.inv(b_off)
    r_t1 = prod(np.concatenate([off[1:], off[:1]]))
    zeta, eta = _plane_dispersion((np.linalg.inv(r_t1) @ r_t)[:, 4:6])
    assert r.k_eta.value == pytest.approx(eta[0], rel=1e-9)
    assert r.k_zeta.value == pytest.approx(zeta[1], rel=1e-9, abs=1e-15)
    fold_b = prod(on[4:6]) @ np.linalg.inv(b_off)
    a_off = prod(off[1:3])
    fold_a = np.linalg.inv(a_off) @ prod(on[1:3])
    _, eta_wrong = _plane_dispersion((fold_b @ fold_a)[:, 4:6])
    assert abs(eta_wrong[0] - eta[0]) > 1e-6 * abs(eta[0])


# ---------------------------------------------------------------------- report
def test_equations_cited_by_number():
    """Every equation the report cites carries the paper's number; the docs table is the
    code's table."""
    from madcrab.ir.equations import EQUATION_NUMBERS

    lat = load(PHASE)
    r = check_ir(lat, theta_c=THETA_C, xi_x=0.09)
    text = r.text(verbose=True)
    assert "Eq. (63) CCstrength" in text and "Eq. (80) zetaConstraintFromCrabLeakageBB" in text
    import re
    unnumbered = re.findall(r"Eqs?\. (?!\()([A-Za-z][\w-]*)", text)
    assert not [u for u in unnumbered if u in EQUATION_NUMBERS], unnumbered
    doc = (LATTICES.parent / "docs" / "equations.md").read_text()
    rows = dict((lab, int(n)) for n, lab in re.findall(r"\| \((\d+)\) \| `([^`]+)` \|", doc))
    assert rows == EQUATION_NUMBERS
    # the phase verdict gives the actual Delta Psi beside the allowed one
    c = r.criterion("zetaConstraintFromCrabLeakageBB")
    assert "Delta Psi_b =" in c.note and "allowed |Delta Psi| =" in c.note


def test_verdict_table_first_verbose_quantities():
    r = check_ir(load(IDEAL), theta_c=THETA_C)
    short, full = str(r), r.text(verbose=True)
    assert short.splitlines()[1].startswith("criterion")
    assert "quantity" not in short and "beta_star" not in short
    assert "beta_star" in full and "allowed phase error" in full


def test_stability_diagnosis_names_the_plane_twiss_names():
    """A ring unstable only in y: check_ir names y alone, as twiss does."""
    lat = load(IDEAL)
    lat.vars["ay11"], lat.vars["ay12"], lat.vars["ay21"], lat.vars["ay22"] = 3.0, 0.0, 0.0, 1 / 3
    with pytest.raises(madcrab.UnstableLatticeError) as tw:
        madcrab.twiss(lat, chrom=False)
    with pytest.raises(madcrab.UnstableLatticeError) as ch:
        check_ir(lat)
    assert tw.value.plane == ch.value.plane == "y"
    text = str(ch.value)
    assert "vertical (y)" in text and "horizontal" not in text and "longitudinal" not in text


def test_cli_one_input_set_strict_version_each(tmp_path, capsys):
    """Several files are one input (a knobs file CALLed after the sequence), --set,
    --strict, --version, --each with a heading per file, --verbose."""
    knobs = tmp_path / "knobs.madx"
    knobs.write_text("theta_c = 0.010;\n")
    assert main(["check", str(IDEAL), str(knobs), "--theta-c", "0.0125"]) == 1
    assert "closure fails" in capsys.readouterr().out
    assert main(["check", str(IDEAL), "--set", "theta_c=0.010", "--theta-c", "0.0125"]) == 1
    capsys.readouterr()
    assert main(["check", str(IDEAL), "--set", "theta_c=0.010", "--set", "theta_c=0.0125",
                 "--theta-c", "0.0125", "--strict", "--verbose"]) == 0
    out = capsys.readouterr().out
    assert "quantity" in out and "RESULT: PASS" in out
    assert main(["check", str(IDEAL), "--set", "nosuchvar=1"]) == 2
    assert main(["check", "--each", str(IDEAL), str(PHASE)]) == 1  # the phase IR fails
    out = capsys.readouterr().out
    assert f"== {IDEAL}" in out and f"== {PHASE}" in out
    assert main(["check", str(THREE), "--crab-before", "ccb1", "ccb2", "ccb3",
                 "--crab-after", "cca1", "cca2", "cca3"]) == 0
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert madcrab.__version__ in capsys.readouterr().out


# ------------------------------------------------------------- one side wrong (asymmetric)
@pytest.mark.parametrize("wrong", ["ccb", "cca"])
def test_one_group_with_the_wrong_sign_fails_closure(wrong):
    """One group's VOLT with the wrong sign, the other right: both groups tilt the IP
    the same way (zeta_b,x = zeta_a,x = -theta_c from the paper's Eqs.
    dispersionBeforeCollision / AfterCollision with d = 0), so the bump does not close:
    Eq. headOnCollisionCondition fails by 2 theta_c, the report says which sign is
    wrong, and the exact closed-orbit criteria fail too. (Magnitudes alone would pass:
    |zeta_b,x| = |zeta_a,x| = theta_c.)"""
    lat = load(IDEAL)
    lat[wrong].volt = -lat[wrong].volt
    r = check_ir(lat, theta_c=THETA_C)
    c = r.criterion("closure")
    assert c.verdict == "FAIL"
    assert c.value == pytest.approx(2 * THETA_C, rel=1e-5)
    assert abs(r.zeta_b.value[0]) == pytest.approx(THETA_C, rel=1e-6)
    assert r.zeta_b.value[0] * r.zeta_a.value[0] > 0
    assert any("same sign" in n and "wrong sign of VOLT" in n for n in r.notes)
    assert not r.passed
    assert r.criterion("exact leak outside bump zeta").verdict == "FAIL"


def test_orbit_from_the_crab_cavities_alone_makes_no_dispersion():
    """Both cavities off their zero crossing (LAG = 0.02): the crabs on make a closed
    orbit, the crabs off none. Exact: the crab-off maps are then linearised about the
    design orbit, so the orbit-made dispersion the report gives is zero on both sides
    (and is given: the orbit with the crabs on is not the design one)."""
    lat = load(IDEAL)
    lat["ccb"].lag = lat["cca"].lag = 0.02
    r = check_ir(lat, theta_c=THETA_C)
    assert np.abs(r.orbit_max.value).max() > 1e-6
    assert not np.any(r.orbit_ip_off.value)
    for side in ("b", "a"):
        assert getattr(r, f"d_orbit_{side}").value == 0.0
        assert getattr(r, f"dd_r56_orbit_{side}").value == 0.0
    assert not any(k.startswith("d_orbit") for k in check_ir(load(IDEAL),
                                                             theta_c=THETA_C).quantities)


def test_phase_note_gives_each_side_its_own_error():
    """Psi_b = pi/2 + dpsi_b, Psi_a = pi/2 + dpsi_a set through the file's variables
    (different on the two sides): the note gives Delta Psi = pi/2 - Psi of each side."""
    import re
    lat = load(PHASE)
    lat.vars["dpsi_b"], lat.vars["dpsi_a"] = 0.004, -0.007
    r = check_ir(lat, theta_c=THETA_C)
    note = r.criterion("zetaConstraint").note
    got = {k: float(v) for k, v in re.findall(r"Delta Psi_([ab]) = ([-0-9.e]+) deg", note)}
    assert got["b"] == pytest.approx(math.degrees(-0.004), abs=1e-4)
    assert got["a"] == pytest.approx(math.degrees(0.007), abs=1e-4)
    assert r.delta_psi_b.value == pytest.approx(-0.004, abs=1e-9)
    assert r.delta_psi_a.value == pytest.approx(0.007, abs=1e-9)
    # the beam size at a cavity (orbit notes) is sqrt(ex beta + (d sigma_delta)^2)
    from madcrab.ir.check import BeamSizes
    sx, ex = 95e-6, 2e-8
    sizes = BeamSizes(sx, 0.02, 5.5e-4, ex)
    assert sizes.sigma_x_at(np.array(200.0), np.array(-0.3)) == pytest.approx(
        math.sqrt(ex * 200.0 + (0.3 * 5.5e-4) ** 2), rel=1e-14)


@pytest.mark.parametrize("pairs", [
    [(1, 2, 1e-3), (3, 0, 1e-3)],       # thin skew quadrupole: px += k y, py += k x
    [(0, 3, 1e-3), (2, 1, 1e-3)],       # the symplectic shear x += k py, y += k px
])
def test_coupling_note_is_the_x_y_blocks_of_the_one_turn_map(pairs):
    """A coupling element just before the IP of the asymmetric IR: the note gives max
    |R_xy| / max |R| of the crab-off one-turn map at the IP, multiplied out here with
    numpy from the element maps (crab cavities off, no dispersion at the IP: the
    decoupled map is the map). The two cases put the largest x-y entry in different
    rows and columns."""
    import re
    lat = asymmetric_ir(0, 0, 0, 0, 0, 0)
    shear = np.eye(6)
    for i, j, k in pairs:
        shear[i, j] = k
    lat = madcrab.Lattice(list(lat.elements) + [_Mat("sk", shear)], lat.beam, name="c")
    r = check_ir(lat, theta_c=THETA_C)
    for e in lat.elements:
        if e.keyword == "crabcavity":
            e.volt = 0.0
    m = np.eye(6)
    for x in madcrab.transfer_maps(lat):
        m = x @ m
    expected = max(np.abs(m[0:2, 2:4]).max(), np.abs(m[2:4, 0:2]).max()) / np.abs(m).max()
    note = next(n for n in r.notes if "couples x and y" in n)
    got = float(re.search(r"max \|R_xy\| = ([0-9.e+-]+)", note).group(1))
    assert got == pytest.approx(expected, rel=5e-3)
    assert not any("couples x and y" in n
                   for n in check_ir(asymmetric_ir(0, 0, 0, 0, 0, 0), theta_c=THETA_C).notes)


@pytest.mark.parametrize("off", ["ccb", "cca"])
def test_named_cavity_that_is_off_is_refused_by_name(off):
    """The two groups named explicitly, one cavity off (VOLT = 0), the other on: the
    check refuses it and names the cavity that is off (not the other one)."""
    lat = load(IDEAL)
    lat[off].volt = 0.0
    with pytest.raises(IRCheckError, match=f"crab cavity {off} is off") as info:
        check_ir(lat, theta_c=THETA_C, crab_before=["ccb"], crab_after=["cca"])
    other = "cca" if off == "ccb" else "ccb"
    assert f"crab cavity {other} is off" not in str(info.value)


def test_default_emittance_is_said():
    """BEAM without EX has MAD-X's default ex = 1 m: the beam size taken from it is
    meaningless, and the report says so (with the file's emittance it does not)."""
    text = _ideal_text()
    assert "ex = ex_beam, " in text
    lat = madcrab.loads(text.replace("ex = ex_beam, ", ""))
    assert lat.beam.ex == 1.0
    r = check_ir(lat, theta_c=THETA_C)
    assert any("ex = 1 m is MAD-X's default" in n for n in r.notes)
    assert not any("MAD-X's default" in n for n in check_ir(load(IDEAL),
                                                            theta_c=THETA_C).notes)
