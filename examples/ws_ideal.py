"""Paper Fig. ws-ideal: weak-strong beam sizes against turn at both working points.

No dispersion leakage (``lattices/eic_ws_cdr.toml`` at (0.08, 0.06, 0.069) and
``lattices/eic_ws_new.toml`` at (0.07, 0.12, 0.069)). The paper finds the new point ends
smaller in both planes. Sizes are in the head-on frame at the IP (betatron sizes).

Size of the run from the environment: ``MADCRAB_WS_PARTICLES`` (default 2000),
``MADCRAB_WS_TURNS`` (default 20000: five horizontal damping times), ``MADCRAB_WS_SEED``.
Writes ``ws_ideal.png`` and ``ws_ideal.json`` next to the working directory.
"""

from __future__ import annotations

import json
import os
import warnings
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from madcrab.beambeam.case import read_case, run  # noqa: E402

LATTICES = Path(__file__).resolve().parent.parent / "lattices"
N = int(os.environ.get("MADCRAB_WS_PARTICLES", 2000))
T = int(os.environ.get("MADCRAB_WS_TURNS", 20000))
SEED = int(os.environ.get("MADCRAB_WS_SEED", 1))


def main() -> None:
    fig, axes = plt.subplots(2, 1, sharex=True, figsize=(7, 6))
    results = {}
    for name, label in (("eic_ws_cdr.toml", "(0.08, 0.06, 0.069)"),
                        ("eic_ws_new.toml", "(0.07, 0.12, 0.069)")):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            mon, summary = run(read_case(LATTICES / name), N, T, seed=SEED)
        results[label] = {k: summary[k] for k in ("sigma_x_eq", "sigma_y_eq", "luminosity_eq")}
        print(label, results[label])
        axes[0].plot(mon["turn"], mon["sigma_x_star"] * 1e6, label=label)
        axes[1].plot(mon["turn"], mon["sigma_y_star"] * 1e6, label=label)
    axes[0].set_ylabel("sigma_x [um]")
    axes[1].set_ylabel("sigma_y [um]")
    axes[1].set_xlabel("turn")
    axes[0].legend(title="(nu_x, nu_y, nu_z)")
    fig.suptitle(f"weak-strong, no dispersion leakage ({N} particles)")
    fig.tight_layout()
    fig.savefig("ws_ideal.png", dpi=120)
    Path("ws_ideal.json").write_text(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
