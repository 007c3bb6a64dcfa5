"""Paper Fig. comparison: the horizontal momentum dispersion in the head-on frame,
``eta_x = <x delta> / sigma_delta^2`` (Eq. (42)), against ``r56`` from CCB to the IP.

``lattices/crab_ir_dispersion.seq`` with the parameters of Fig. distribution (its
defaults: d = 1 m, d' = 1, theta_c = 12.5 mrad, beta* = 0.5 m, beta_cc = 200 m,
lambda_b = theta_c / Lambda); ``r56_ir`` is swept. A beam without correlations at the
IP is taken to CCB by the inverse of the lattice's map CCB -> IP, kicked by the
sinusoidal crab kick (Eq. (1)) and brought back; the statistics of the boosted beam
(Eq. (9)) are compared with the analytic line of Eq. (40)
dispersionBeforeCollision1stOrder, ``theta_c (d d' + r56)``, and the exact Eq. (39).
Both linearise the crab kick; the sinusoidal kick's mean slope over a Gaussian bunch is
``<cos(k_c z)> = exp(-k_c^2 sigma_z^2 / 2)`` (0.986 at 400 MHz, sigma_z = 2 cm), which
scales the line by that factor (shown dashed, not a paper result).

Environment: ``MADCRAB_TRACK_PARTICLES`` (default 100000), ``MADCRAB_TRACK_SEED`` (1),
``MADCRAB_TRACK_OUT`` (output directory, default the current one).
Writes ``track_comparison.png`` and prints the table.
"""

from __future__ import annotations

import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from track_common import load_lattice, single_pass_before_collision  # noqa: E402

N = int(os.environ.get("MADCRAB_TRACK_PARTICLES", 100000))
SEED = int(os.environ.get("MADCRAB_TRACK_SEED", 1))
OUT = Path(os.environ.get("MADCRAB_TRACK_OUT", "."))
R56 = np.linspace(-4.0, 4.0, 17)


def main() -> None:
    rows = []
    for k, r56 in enumerate(R56):
        lat = load_lattice("crab_ir_dispersion", r56_ir=r56)
        v = lat.vars
        theta, d, dp, lam_ir = v["theta_c"], v["d_cc"], v["dp_cc"], v["lambda_ir"]
        eta, err = single_pass_before_collision(lat, N, seed=SEED + k, theta_c=theta)
        lam = theta / lam_ir
        first = theta * (d * dp + r56)                                       # Eq. (40)
        exact = (1 + lam * d) * lam * d * lam_ir * dp + r56 * (1 - lam * d) * lam_ir * lam
        sine = first * np.exp(-0.5 * (v["kc_cc"] * lat.beam.sigt) ** 2)
        rows.append((r56, eta, err, first, exact, sine))
        print(f"r56 = {r56:5.2f} m  eta_x = {eta * 1e3:8.3f} +- {err * 1e3:.3f} mm  "
              f"Eq.(40) {first * 1e3:8.3f} mm  Eq.(39) {exact * 1e3:8.3f} mm  "
              f"pull {(eta - first) / err:+.2f}")
    r = np.array(rows)
    fig, ax = plt.subplots(figsize=(5, 4))
    ax.plot(r[:, 0], r[:, 3] * 1e3, "-", color="tab:blue", label="Eq. (40), first order")
    ax.plot(r[:, 0], r[:, 4] * 1e3, ":", color="k", label="Eq. (39)")
    ax.plot(r[:, 0], r[:, 5] * 1e3, "--", color="tab:green",
            label="Eq. (40) x exp(-k^2 sigma_z^2/2)")
    ax.errorbar(r[:, 0], r[:, 1] * 1e3, yerr=r[:, 2] * 1e3, fmt="o", color="orange",
                label=f"tracking, N = {N}")
    ax.set_xlabel("r56 (CCB -> IP) [m]")
    ax.set_ylabel("<x delta>/sigma_delta^2, head-on frame [mm]")
    ax.legend()
    fig.tight_layout()
    OUT.mkdir(parents=True, exist_ok=True)
    fig.savefig(OUT / "track_comparison.png", dpi=120)
    chi2 = float(np.sum(((r[:, 1] - r[:, 3]) / r[:, 2]) ** 2))
    chi2s = float(np.sum(((r[:, 1] - r[:, 5]) / r[:, 2]) ** 2))
    print(f"chi2 against Eq. (40): {chi2:.1f}, against Eq. (40) x <cos k_c z>: "
          f"{chi2s:.1f}, for {len(r)} points")


if __name__ == "__main__":
    main()
