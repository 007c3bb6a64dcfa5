"""Paper Figs. ws-phase1/2: equilibrium sizes against the crab phase error
Psi_a = Psi_b = pi/2 - dPsi, at both working points.

The case files with ``lattices/crab_ir_phase.seq`` (variables ``dpsi_a``, ``dpsi_b`` in
rad; the case's Table EIC-CDR optics and crabs: beta* = 0.55 m, beta_cc = 200 m,
400 MHz; the file's crab voltages follow Eq. CCstrength for the set phases).
The paper's criterion: |dPsi| <= 0.80 deg at nu_x = 0.08, 0.58 deg at 0.07 (see
docs/physics.md: not reproduced from its own formula). Environment: see ``ws_common.py``
(default 1000 particles, 20000 turns). Writes ``ws_phase.json`` after every point (a
stopped run goes on from there) and ``ws_phase.png``.
"""

from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from ws_common import particles, run_case, run_points  # noqa: E402

N = particles(1000)
DPSI_DEG = (0.0, 0.2, 0.4, 0.8, 1.2, 1.6, 2.4)
CASES = {"eic_ws_cdr.toml": "-o", "eic_ws_new.toml": "--s"}


def compute(point: dict) -> dict:
    rad = -math.radians(point["dpsi_deg"])  # Psi = pi/2 + dpsi_file = pi/2 - dPsi
    _, s = run_case(point["case"], ["lattice.file='crab_ir_phase.seq'", f"dpsi_a={rad}",
                                    f"dpsi_b={rad}"], N)
    return {"sigma_x_eq": s["sigma_x_eq"], "sigma_y_eq": s["sigma_y_eq"],
            "luminosity_eq": s["luminosity_eq"]}


def main() -> None:
    points = [{"case": c, "dpsi_deg": d} for c in CASES for d in DPSI_DEG]
    results = run_points("ws_phase.json", points, compute, N)
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for name, style in CASES.items():
        rows = [r for r in results if r["case"] == name]
        for ax, key in zip(axes, ("sigma_x_eq", "sigma_y_eq"), strict=True):
            ax.plot([r["dpsi_deg"] for r in rows], [r[key] * 1e6 for r in rows], style,
                    label=name)
    axes[0].set_ylabel("sigma_x* [um]")
    axes[1].set_ylabel("sigma_y* [um]")
    for ax in axes:
        ax.set_xlabel("dPsi [deg]")
    axes[0].legend()
    fig.suptitle(f"weak-strong, crab phase error ({N} particles)")
    fig.tight_layout()
    fig.savefig("ws_phase.png", dpi=120)


if __name__ == "__main__":
    main()
