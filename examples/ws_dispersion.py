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

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from ws_common import particles, run_case, run_points  # noqa: E402

from madcrab.ir.criteria import dynamical_tune_and_beta  # noqa: E402

N = particles(1000)
D_VALUES = (0.0, 1.0)               # d [m]: at d = 0, d d' = 0 whatever d' is
DP_VALUES = (-0.5, 0.0, 0.5)        # d'
CASES = {"eic_ws_cdr.toml": (0.08, 0.09, "-"), "eic_ws_new.toml": (0.07, 0.09, "--")}
BETA_STAR, BETA_CC, THETA_C = 0.55, 200.0, 12.5e-3   # the case files' values [m, m, rad]


def predicted_beta_star(nu_x: float, xi_x: float, dp: float) -> float:
    """Dynamical beta* [m] of Eq. dynamicalTuneAndBeta with Lambda = sqrt(beta_cc beta*)."""
    lam = math.sqrt(BETA_CC * BETA_STAR)
    return dynamical_tune_and_beta(2 * math.pi * nu_x, BETA_STAR, xi_x, lam, THETA_C, dp)[1]


def compute(point: dict) -> dict:
    _, s = run_case(point["case"], ["lattice.file='crab_ir_dispersion.seq'",
                                    f"d_cc={point['d']}", f"dp_cc={point['dp']}", "r56_ir=0"], N)
    nu_x, xi_x, _ = CASES[point["case"]]
    return {"sigma_x_eq": s["sigma_x_eq"], "sigma_y_eq": s["sigma_y_eq"],
            "luminosity_eq": s["luminosity_eq"],
            "beta_star_bar": predicted_beta_star(nu_x, xi_x, point["dp"])}


def main() -> None:
    points = [{"case": c, "d": d, "dp": dp} for c in CASES for d in D_VALUES for dp in DP_VALUES]
    results = run_points("ws_dispersion.json", points, compute, N)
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
