"""Tracking check of zeta and eta (paper Fig. comparison, Eq.
dispersionBeforeCollisionFromDistribution), linear.

Particles are drawn uncorrelated at the crab cavity CCB (paper Eq. gaussianDistribution,
in the coordinates without dispersion; the crabs-off dispersion (d, d') of the lattice
file's variables is added by M_eta, paper Eq. M-eta), kicked by the LINEAR thin crab of paper
Eq. pxpz (Delta px = -lambda z, Delta delta = -lambda x, lambda from the file's VOLT by
docs/physics.md's mapping) and carried to the IP by MAD-X's own linear map (cpymad TWISS
RMATRIX): neither uses madcrab. Their second moments at the IP must give madcrab's open
``zeta_x`` and ``eta_x`` within 4 standard errors (seeded RNG).

With r56 = 0 between CCB and the IP, z and delta stay uncorrelated and the paper's ratios
``<x z>/sigma_z^2`` and ``<x delta>/sigma_delta^2`` are the estimators. With r56 != 0
(Fig. distribution, r56 = 2 m) z and delta are correlated at the IP (<z delta> =
r56 sigma_delta^2) and the simple ratio mixes the two dispersions (by zeta_x r56 = 0.025
here, 70% of eta_x); the joint regression of x on (z, delta) gives (zeta_x, k_x) with
eta = k / (1 - (J zeta) . k).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import madcrab

cpymad = pytest.importorskip("cpymad.madx")

LATTICE = Path(__file__).resolve().parent.parent / "lattices" / "crab_ir_dispersion.seq"
CLIGHT = 299_792_458.0
N_PARTICLES = 400_000


def madx_ccb_to_ip(settings: dict) -> tuple[np.ndarray, dict]:
    """MAD-X's linear map from the CCB exit to the IP, converted to (z, delta)."""
    m = cpymad.Madx(stdout=False)
    m.call(str(LATTICE))
    for key, value in settings.items():
        m.globals[key] = value
    m.use("ring")
    m.input("twiss, rmatrix, betx=1, bety=1;")
    tw = m.table.twiss.dframe()
    re = np.stack([tw[f"re{i}{j}"].to_numpy() for i in range(1, 7) for j in range(1, 7)],
                  axis=-1).reshape(-1, 6, 6)
    names = [n.split(":")[0] for n in tw["name"]]
    i_ccb, i_ip = names.index("ccb"), names.index("ip")
    r = re[i_ip] @ np.linalg.inv(re[i_ccb])
    beta0 = m.sequence["ring"].beam.beta
    s = np.diag([1, 1, 1, 1, beta0, 1 / beta0])
    g = m.globals
    crab = m.elements["ccb"]
    k_c = 2 * np.pi * crab.freq * 1e6 / (beta0 * CLIGHT)
    lam = k_c * crab.volt * 1e6 / (m.sequence["ring"].beam.pc * 1e9)
    info = {"lambda": lam, "d": g.d_cc, "dp": g.dp_cc, "beta_cc": g.beta_cc,
            "ex": g.ex_beam, "sigma_z": g.sigma_z, "sigma_delta": g.sigma_delta}
    return s @ r @ np.linalg.inv(s), info


def track_to_ip(settings: dict, seed: int) -> tuple[np.ndarray, dict]:
    r, p = madx_ccb_to_ip(settings)
    rng = np.random.default_rng(seed)
    n = N_PARTICLES
    sig_x = np.sqrt(p["ex"] * p["beta_cc"])
    sig_px = np.sqrt(p["ex"] / p["beta_cc"])  # alpha = 0 at the crab cavity
    xbar = rng.normal(0.0, sig_x, n)
    pxbar = rng.normal(0.0, sig_px, n)
    z = rng.normal(0.0, p["sigma_z"], n)
    delta = rng.normal(0.0, p["sigma_delta"], n)
    coords = np.zeros((6, n))
    # M_eta of (d, d') (paper Eq. M-eta): x = xbar + d deltabar, px = pxbar + d' deltabar,
    # z = zbar - (J eta) . Xbar; a symplectic change of variables, so the decoupled
    # coordinates stay independent of each other all the way to the IP.
    coords[0] = xbar + p["d"] * delta
    coords[1] = pxbar + p["dp"] * delta
    coords[2] = rng.normal(0.0, 1e-5, n)
    coords[3] = rng.normal(0.0, 1e-6, n)
    coords[4] = z - (p["dp"] * xbar - p["d"] * pxbar)
    coords[5] = delta
    # linear thin crab (paper Eq. pxpz linearised)
    x0 = coords[0].copy()
    coords[1] -= p["lambda"] * coords[4]
    coords[5] -= p["lambda"] * x0
    return r @ coords, p


def ratio_and_error(x: np.ndarray, u: np.ndarray) -> tuple[float, float]:
    """``<x u> / <u^2>`` and its standard error."""
    x = x - x.mean()
    u = u - u.mean()
    b = float((x * u).mean() / (u * u).mean())
    resid = x - b * u
    return b, float(resid.std() / (u.std() * np.sqrt(len(u))))


def regression_and_errors(x: np.ndarray, z: np.ndarray, d: np.ndarray):
    """Least-squares ``x = a z + b delta`` and the standard errors of ``a``, ``b``."""
    a = np.stack([z - z.mean(), d - d.mean()], axis=1)
    y = x - x.mean()
    coef, *_ = np.linalg.lstsq(a, y, rcond=None)
    resid = y - a @ coef
    cov = np.linalg.inv(a.T @ a) * resid.var()
    return coef, np.sqrt(np.diag(cov))


def madcrab_ip(settings: dict) -> pd.Series:
    lat = madcrab.load(LATTICE)
    for key, value in settings.items():
        lat.vars[key] = value
    t = madcrab.dispersion(lat, mode="open", start="ccb", zeta0=np.zeros(4),
                           eta0=[float(lat.vars["d_cc"]), float(lat.vars["dp_cc"]), 0, 0])
    return t.loc[t.name == "ip"].iloc[0]


@pytest.mark.parametrize("d, dp", [(1.0, 1.0), (0.5, -0.3)])
def test_paper_ratios_with_r56_zero(d, dp):
    # a small emittance keeps the betatron noise of the estimators small
    settings = {"d_cc": d, "dp_cc": dp, "r56_ir": 0.0, "ex_beam": 1e-10}
    ip_coords, _ = track_to_ip(settings, seed=4242)
    ip = madcrab_ip(settings)
    x, z, delta = ip_coords[0], ip_coords[4], ip_coords[5]
    zeta_x, se_z = ratio_and_error(x, z)
    eta_x, se_e = ratio_and_error(x, delta)
    assert abs(zeta_x - ip.zeta_x) < 4 * se_z, (zeta_x, ip.zeta_x, se_z)
    assert abs(eta_x - ip.eta_x) < 4 * se_e, (eta_x, ip.eta_x, se_e)
    # the check has teeth: zeta's error is far below its value; eta's simple ratio is
    # noisy (the residual keeps zeta_x z), the joint regression is not
    assert se_z < 1e-3 * abs(ip.zeta_x)
    (zeta_j, k_j), (se_zj, se_kj) = regression_and_errors(x, z, delta)
    assert abs(zeta_j - ip.zeta_x) < 4 * se_zj and abs(k_j - ip.eta_x) < 4 * se_kj
    assert se_kj < 0.02 * abs(ip.eta_x)


def test_joint_regression_with_r56_of_fig_distribution():
    """d = 1 m, d' = 1, r56 = 2 m (paper Fig. distribution)."""
    settings = {"d_cc": 1.0, "dp_cc": 1.0, "r56_ir": 2.0, "ex_beam": 1e-10}
    ip_coords, _ = track_to_ip(settings, seed=777)
    ip = madcrab_ip(settings)
    x, z, delta = ip_coords[0], ip_coords[4], ip_coords[5]
    (zeta_x, k_x), (se_z, se_k) = regression_and_errors(x, z, delta)
    # eta from k: eta = k / (1 - (J zeta).k) with the 4-D zeta, k of madcrab's own px row
    # (a tiny correction here: (J zeta).k ~ 1e-5)
    zeta = np.array([ip.zeta_x, ip.zeta_px, ip.zeta_y, ip.zeta_py])
    eta = np.array([ip.eta_x, ip.eta_px, ip.eta_y, ip.eta_py])
    b = zeta[1] * eta[0] * -1 + zeta[0] * eta[1] + zeta[3] * -eta[2] + zeta[2] * eta[3]
    k_expected = ip.eta_x / (1 + b)
    assert abs(zeta_x - ip.zeta_x) < 4 * se_z, (zeta_x, ip.zeta_x, se_z)
    assert abs(k_x - k_expected) < 4 * se_k, (k_x, k_expected, se_k)
    # and the naive ratio is off by zeta_x r56 as explained in the module docstring
    naive, _ = ratio_and_error(x, delta)
    assert abs(naive - (ip.eta_x + ip.zeta_x * 2.0)) < 0.05 * abs(ip.zeta_x * 2.0)
