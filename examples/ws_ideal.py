"""Paper Fig. ws-ideal: weak-strong beam sizes against turn at both working points.

No dispersion leakage (``lattices/eic_ws_cdr.toml`` at (0.08, 0.06, 0.069) and
``lattices/eic_ws_new.toml`` at (0.07, 0.12, 0.069)). The paper finds the new point ends
smaller in both planes. Sizes are in the head-on frame at the IP (betatron sizes).

Size of the run from the environment (``ws_common.py``; default 2000 particles, 20000
turns: five horizontal damping times).
Writes ``ws_ideal.png`` and ``ws_ideal.json`` next to the working directory.
"""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from ws_common import particles, run_case  # noqa: E402

N = particles(2000)


def main() -> None:
    fig, axes = plt.subplots(2, 1, sharex=True, figsize=(7, 6))
    results = {}
    for name, label in (("eic_ws_cdr.toml", "(0.08, 0.06, 0.069)"),
                        ("eic_ws_new.toml", "(0.07, 0.12, 0.069)")):
        mon, summary = run_case(name, [], N)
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
