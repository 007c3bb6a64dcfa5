"""Paper Fig. beamSizeEvolutionInMomentumLeakage: the head-on horizontal envelope
driven by the leakage of momentum dispersion, ``k_eta = 2 theta_c (d d' + r56)``
(Eq. (47) ketaDef).

``lattices/crab_ir_dispersion.seq`` with Table initialSize (beta* = 0.45 m, beta_cc =
222 m, 200 MHz, theta_c = 12.5 mrad), ``nu_z = 0.069``; top: ``nu_x = 0.08``, bottom:
``nu_x = 0.07`` (near the difference resonance). Curves with equal ``d d' + r56``
overlap to first order; the beat period is ``1 / |nu_1 - nu_2|`` of the one-turn map's
eigen-tunes (``1 / |nu_x - nu_z|`` at weak coupling). The beam is drawn at the IP as
the paper does (uncorrelated Gaussians in the head-on frame, Eq. (58)); segment-mode
tracking, sinusoidal crab kicks (Eq. (1)).

Environment: ``MADCRAB_TRACK_PARTICLES`` (default 5000), ``MADCRAB_TRACK_TURNS``
(2000), ``MADCRAB_TRACK_SEED`` (1), ``MADCRAB_TRACK_OUT`` (output directory).
Writes ``track_momentum_leakage.png`` and prints, per curve, the first envelope peak
and the half beat period from the eigen-tunes.
"""

from __future__ import annotations

import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from track_common import TABLE_INITIAL_SIZE as T  # noqa: E402
from track_common import load_lattice, paper_beam_at_ip, track_envelope  # noqa: E402

from madcrab.optics.maps import one_turn_map  # noqa: E402

N = int(os.environ.get("MADCRAB_TRACK_PARTICLES", 5000))
TURNS = int(os.environ.get("MADCRAB_TRACK_TURNS", 2000))
SEED = int(os.environ.get("MADCRAB_TRACK_SEED", 1))
OUT = Path(os.environ.get("MADCRAB_TRACK_OUT", "."))
NU_Z = 0.069
#: (d [m], d', r56 [m]): one curve with d d' + r56 = 0.25, three with 0.5
SETTINGS = [(0.0, 0.0, 0.25), (0.0, 0.0, 0.5), (0.5, 1.0, 0.0), (1.0, 0.25, 0.25)]


def main() -> None:
    fig, axes = plt.subplots(2, 1, figsize=(7, 7), sharex=True)
    for ax, nu_x in zip(axes, (0.08, 0.07), strict=True):
        for k, (d, dp, r56) in enumerate(SETTINGS):
            lat = load_lattice("crab_ir_dispersion", d_cc=d, dp_cc=dp, r56_ir=r56,
                               nu_x=nu_x, nu_z=NU_Z, beta_cc=T["beta_cc"],
                               beta_star=T["beta_star"], f_cc=T["f_cc"])
            c = paper_beam_at_ip(lat, N, SEED + k, T["theta_c"], T["sigma_x"],
                                 T["sigma_px"], T["sigma_z"], T["sigma_delta"])
            s = track_envelope(lat, c, TURNS, T["theta_c"])["sigma_xh"].to_numpy()
            ev = np.linalg.eigvals(one_turn_map(lat, at="ip"))
            nu = np.sort(np.abs(np.angle(ev[ev.imag > 0])) / (2 * np.pi))
            half = 0.5 / abs(nu[2] - nu[1])
            first = int(np.argmax(s[:max(2, int(1.5 * half))])) + 1
            print(f"nu_x = {nu_x}  (d, d', r56) = ({d}, {dp}, {r56})  "
                  f"d d' + r56 = {d * dp + r56:.2f} m  max sigma_x = {s.max() * 1e6:.0f} um"
                  f"  first peak turn {first}  half beat (eigen-tunes) {half:.0f}  "
                  f"1/(2|nu_x-nu_z|) = {0.5 / abs(nu_x - NU_Z):.0f}")
            ax.plot(np.arange(1, TURNS + 1), s * 1e6, lw=1,
                    label=f"d={d}, d'={dp}, r56={r56}")
        ax.set_title(f"nu_x = {nu_x}, nu_z = {NU_Z}")
        ax.set_ylabel("sigma_x, head-on [um]")
        ax.legend(fontsize=8)
    axes[1].set_xlabel("turn")
    fig.tight_layout()
    OUT.mkdir(parents=True, exist_ok=True)
    fig.savefig(OUT / "track_momentum_leakage.png", dpi=120)


if __name__ == "__main__":
    main()
