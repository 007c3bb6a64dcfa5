"""Paper Figs. ws-phase1/2: equilibrium sizes against the crab phase error
Psi_a = Psi_b = pi/2 - dPsi, at both working points.

The case files with ``lattices/crab_ir_phase.seq`` (variables ``dpsi_a``, ``dpsi_b`` in
rad; the case's Table EIC-CDR optics and crabs: beta* = 0.55 m, beta_cc = 200 m,
400 MHz; the file's crab voltages follow Eq. CCstrength for the set phases).
The paper's criterion: |dPsi| <= 0.80 deg at nu_x = 0.08, 0.58 deg at 0.07 (see
docs/physics.md: not reproduced from its own formula). Environment as ws_ideal.py.
Writes ``ws_phase.png`` / ``.json``.
"""

from __future__ import annotations

import json
import math
import os
import warnings
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from madcrab.beambeam.case import apply_settings, read_case, run  # noqa: E402

LATTICES = Path(__file__).resolve().parent.parent / "lattices"
N = int(os.environ.get("MADCRAB_WS_PARTICLES", 1000))
T = int(os.environ.get("MADCRAB_WS_TURNS", 20000))
SEED = int(os.environ.get("MADCRAB_WS_SEED", 1))
DPSI_DEG = (0.0, 0.4, 0.8, 1.2, 1.6)


def main() -> None:
    results = []
    for name in ("eic_ws_cdr.toml", "eic_ws_new.toml"):
        for dpsi in DPSI_DEG:
            rad = -math.radians(dpsi)  # Psi = pi/2 + dpsi_file = pi/2 - dPsi
            case = apply_settings(read_case(LATTICES / name),
                                  ["lattice.file='crab_ir_phase.seq'", f"dpsi_a={rad}",
                                   f"dpsi_b={rad}"])
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                _, s = run(case, N, T, seed=SEED)
            results.append({"case": name, "dpsi_deg": dpsi, "sigma_x_eq": s["sigma_x_eq"],
                            "sigma_y_eq": s["sigma_y_eq"]})
            print(results[-1])
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for name, style in (("eic_ws_cdr.toml", "-o"), ("eic_ws_new.toml", "--s")):
        rows = [r for r in results if r["case"] == name]
        for ax, key in zip(axes, ("sigma_x_eq", "sigma_y_eq"), strict=True):
            ax.plot([r["dpsi_deg"] for r in rows], [r[key] * 1e6 for r in rows], style,
                    label=name)
    axes[0].set_ylabel("sigma_x [um]")
    axes[1].set_ylabel("sigma_y [um]")
    for ax in axes:
        ax.set_xlabel("dPsi [deg]")
    axes[0].legend()
    fig.tight_layout()
    fig.savefig("ws_phase.png", dpi=120)
    Path("ws_phase.json").write_text(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
