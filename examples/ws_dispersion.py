"""Paper Fig. ws-dispersion: equilibrium sizes against the momentum dispersion (d, d')
at the crab cavities (r56 = 0 from CCB to the IP), both working points.

The case files with ``lattices/crab_ir_dispersion.seq`` instead of the ideal IR
(variables ``d_cc``, ``dp_cc``, ``r56_ir``). The paper states that the equilibrium size
is mainly determined by d' rather than by d d' + r56. Environment:
``MADCRAB_WS_PARTICLES`` (default 1000), ``MADCRAB_WS_TURNS`` (default 20000),
``MADCRAB_WS_SEED``. Writes ``ws_dispersion.png`` / ``.json``.
"""

from __future__ import annotations

import json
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
D_VALUES = (0.0, 0.5, 1.0)          # d [m]
DP_VALUES = (-0.5, 0.0, 0.5)        # d'


def main() -> None:
    results = []
    for name, style in (("eic_ws_cdr.toml", "-"), ("eic_ws_new.toml", "--")):
        for d in D_VALUES:
            for dp in DP_VALUES:
                case = apply_settings(read_case(LATTICES / name),
                                      ["lattice.file='crab_ir_dispersion.seq'",
                                       f"d_cc={d}", f"dp_cc={dp}", "r56_ir=0"])
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    _, s = run(case, N, T, seed=SEED)
                results.append({"case": name, "d": d, "dp": dp, "style": style,
                                "sigma_x_eq": s["sigma_x_eq"], "sigma_y_eq": s["sigma_y_eq"]})
                print(results[-1])
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for name in ("eic_ws_cdr.toml", "eic_ws_new.toml"):
        for d in D_VALUES:
            rows = [r for r in results if r["case"] == name and r["d"] == d]
            style = rows[0]["style"]
            for ax, key in zip(axes, ("sigma_x_eq", "sigma_y_eq"), strict=True):
                ax.plot([r["dp"] for r in rows], [r[key] * 1e6 for r in rows], style,
                        marker="o", label=f"{name[7:10]} d={d}")
    axes[0].set_ylabel("sigma_x [um]")
    axes[1].set_ylabel("sigma_y [um]")
    for ax in axes:
        ax.set_xlabel("d'")
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig("ws_dispersion.png", dpi=120)
    Path("ws_dispersion.json").write_text(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
