"""Paper Fig. ws-dispersion: equilibrium sizes against the momentum dispersion (d, d')
at the crab cavities (r56 = 0 from CCB to the IP), both working points.

The case files with ``lattices/crab_ir_dispersion.seq`` instead of the ideal IR
(variables ``d_cc``, ``dp_cc``, ``r56_ir``). The paper states that the equilibrium size
is mainly determined by d' rather than by d d' + r56. Each point also
records the paper's dynamical beta* (Eq. dynamicalTuneAndBeta, xi_x = 0.09) that explains
it. Environment: see ``ws_common.py`` (default 1000 particles, 20000 turns). Writes
``ws_dispersion.json`` after every point (a stopped run goes on from there) and
``ws_dispersion.png``.
"""

from __future__ import annotations

import math
import warnings

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from ws_common import LATTICES, particles, run_case, run_points  # noqa: E402

from madcrab.beambeam.case import apply_settings, build, read_case  # noqa: E402
from madcrab.ir.criteria import dynamical_tune_and_beta, linear_beam_beam_map  # noqa: E402
from madcrab.optics.normal_modes import eigenmodes  # noqa: E402

N = particles(1000)
D_VALUES = (0.0, 0.5, 1.0)             # d [m]: at d = 0, d d' = 0 whatever d' is
DP_VALUES = (-0.5, 0.0, 0.5)        # d'
CASES = {"eic_ws_cdr.toml": (0.08, 0.09, "-"), "eic_ws_new.toml": (0.07, 0.09, "--")}
BETA_STAR, BETA_CC, THETA_C = 0.55, 200.0, 12.5e-3   # the case files' values [m, m, rad]


def predicted_beta_star(nu_x: float, xi_x: float, dp: float) -> float:
    """Dynamical beta* [m] of Eq. dynamicalTuneAndBeta with Lambda = sqrt(beta_cc beta*)."""
    lam = math.sqrt(BETA_CC * BETA_STAR)
    return dynamical_tune_and_beta(2 * math.pi * nu_x, BETA_STAR, xi_x, lam, THETA_C, dp)[1]


def settings(point: dict) -> list[str]:
    return ["lattice.file='crab_ir_dispersion.seq'", f"d_cc={point['d']}",
            f"dp_cc={point['dp']}", "r56_ir=0"]


def linear_model(point: dict) -> dict:
    """The point in the linear model: the lattice's 6-D one-turn map at the IP, without
    and with the linearised beam-beam kick (Eq. linearBB2, xi_x of the case): head-on
    frame size ``sigma_x*`` [m] from the normal modes at the case's emittances, beta*
    [m] and tune of the horizontal mode. No approximation of Eq. dynamicalTuneAndBeta."""
    nu_x, xi_x, _ = CASES[point["case"]]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        setup = build(apply_settings(read_case(LATTICES / point["case"]), settings(point)))
    emit = np.asarray(setup.emittances)
    out = {}
    for tag, m in (("bare", setup.one_turn_map),
                   ("bb", linear_beam_beam_map(xi_x, BETA_STAR, THETA_C) @ setup.one_turn_map)):
        v, tunes = eigenmodes(m)[:2]
        head_on = v[0] + THETA_C * v[4]     # x* = x + theta_c z (linear boost)
        out[f"sigma_x_star_{tag}"] = float(np.sqrt(np.sum(2 * emit * np.abs(head_on) ** 2)))
        out[f"beta_star_{tag}"] = float(2 * abs(v[0, 0]) ** 2)
        out[f"nu_x_{tag}"] = float(tunes[0])
    return out


def compute(point: dict) -> dict:
    _, s = run_case(point["case"], settings(point), N)
    nu_x, xi_x, _ = CASES[point["case"]]
    return {"sigma_x_eq": s["sigma_x_eq"], "sigma_y_eq": s["sigma_y_eq"],
            "luminosity_eq": s["luminosity_eq"],
            "beta_star_bar": predicted_beta_star(nu_x, xi_x, point["dp"])}


def main() -> None:
    points = [{"case": c, "d": d, "dp": dp} for c in CASES for d in D_VALUES for dp in DP_VALUES]
    results = run_points("ws_dispersion.json", points, compute, N)
    print("case d d' | tracked sigma_x* [um] | linear model: sigma_x* bare, with bb [um], "
          "beta*_bb [m], nu_x_bb | Eq. dynamicalTuneAndBeta beta*_bar [m]")
    for r in results:
        lin = linear_model(r)
        r.update(lin)
        print(f"{r['case'][7:10]} {r['d']:4.1f} {r['dp']:5.2f} | {r['sigma_x_eq'] * 1e6:7.1f} | "
              f"{lin['sigma_x_star_bare'] * 1e6:7.1f} {lin['sigma_x_star_bb'] * 1e6:6.1f} "
              f"{lin['beta_star_bb']:.3f} {lin['nu_x_bb']:.4f} | {r['beta_star_bar']:.3f}")
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for name, (_, _, style) in CASES.items():
        for d in D_VALUES:
            rows = [r for r in results if r["case"] == name and r["d"] == d]
            for ax, key in zip(axes, ("sigma_x_eq", "sigma_y_eq"), strict=True):
                ax.plot([r["dp"] for r in rows], [r[key] * 1e6 for r in rows], style,
                        marker="o", label=f"{name[7:10]} d={d} m")
    axes[0].set_ylabel("sigma_x* [um]")
    axes[1].set_ylabel("sigma_y* [um]")
    for ax in axes:
        ax.set_xlabel("d' at CCB")
    axes[0].legend(fontsize=7)
    fig.suptitle(f"weak-strong, momentum dispersion at the crab cavities ({N} particles)")
    fig.tight_layout()
    fig.savefig("ws_dispersion.png", dpi=120)


if __name__ == "__main__":
    main()
