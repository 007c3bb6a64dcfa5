"""Paper Fig. beamSizeEvolutionInCrabLeakage (and Fig. distributionCrabLeakage): the
head-on horizontal envelope driven by a crab-to-IP phase error, ``Psi_b = pi/2 +
dpsi_b``, and the beam in ``x-z`` and ``x-delta`` at the envelope's maximum.

``lattices/crab_ir_phase.seq`` (its defaults are Table initialSize: beta* = 0.45 m,
beta_cc = 222 m, 200 MHz, theta_c = 12.5 mrad), ``nu_z = 0.069``; top: ``nu_x =
0.08``, middle: ``nu_x = 0.07``, for ``dpsi_b = 0, 0.25, 0.5 deg``. The dotted line is
the first-order expectation ``sqrt(sigma_x0^2 + (2 zeta_co sigma_z)^2)`` for 0.5 deg,
``zeta_co`` from Eq. (68) closedOrbitDispersionFromCrabLeakage with ``k_zeta`` of
Eq. (65). Bottom: the 0.5 deg, ``nu_x = 0.07`` beam at its maximum, normalised by the
RMS sizes (head-on frame). Beam and tracking as ``track_momentum_leakage.py``.

Environment: ``MADCRAB_TRACK_PARTICLES`` (default 5000), ``MADCRAB_TRACK_TURNS``
(2000), ``MADCRAB_TRACK_SEED`` (1), ``MADCRAB_TRACK_OUT`` (output directory).
Writes ``track_crab_leakage.png``.
"""

from __future__ import annotations

import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from track_common import TABLE_INITIAL_SIZE as T  # noqa: E402
from track_common import (  # noqa: E402
    load_lattice,
    paper_beam_at_ip,
    to_end_of_turn,
    track_envelope,
)

from madcrab.beambeam.boost import boost  # noqa: E402
from madcrab.tracking import Particles, Tracker  # noqa: E402

N = int(os.environ.get("MADCRAB_TRACK_PARTICLES", 5000))
TURNS = int(os.environ.get("MADCRAB_TRACK_TURNS", 2000))
SEED = int(os.environ.get("MADCRAB_TRACK_SEED", 1))
OUT = Path(os.environ.get("MADCRAB_TRACK_OUT", "."))
NU_Z = 0.069
DPSI_DEG = (0.0, 0.25, 0.5)


def zeta_co(nu_x: float, dpsi_b: float, dpsi_a: float = 0.0) -> float:
    """Eq. (68) with Eq. (65): closed-orbit crab dispersion at the IP (weak coupling)."""
    k_zeta = -T["theta_c"] * (1 / np.tan(np.pi / 2 + dpsi_a)
                              + 1 / np.tan(np.pi / 2 + dpsi_b)) / T["beta_star"]
    mu_x, mu_z = 2 * np.pi * nu_x, 2 * np.pi * NU_Z
    return T["beta_star"] * k_zeta * np.sin(mu_x) / (2 * abs(np.cos(mu_x) - np.cos(mu_z)))


def beam(lat, seed):
    return paper_beam_at_ip(lat, N, seed, T["theta_c"], T["sigma_x"], T["sigma_px"],
                            T["sigma_z"], T["sigma_delta"])


def main() -> None:
    fig = plt.figure(figsize=(8, 10))
    axes = [fig.add_subplot(3, 1, 1), fig.add_subplot(3, 1, 2)]
    turns = np.arange(1, TURNS + 1)
    for ax, nu_x in zip(axes, (0.08, 0.07), strict=True):
        for k, dpsi in enumerate(DPSI_DEG):
            lat = load_lattice("crab_ir_phase", dpsi_b=np.radians(dpsi), nu_x=nu_x,
                               nu_z=NU_Z)
            df = track_envelope(lat, beam(lat, SEED + k), TURNS, T["theta_c"])
            s = df["sigma_xh"].to_numpy()
            i = int(np.argmax(s))
            expect = np.hypot(T["sigma_x"], 2 * zeta_co(nu_x, np.radians(dpsi)) * T["sigma_z"])
            print(f"nu_x = {nu_x}  dpsi_b = {dpsi} deg  max sigma_x = {s[i] * 1e6:.0f} um "
                  f"at turn {i + 1}  r(x,z) = {df['corr_xh_z'].iloc[i]:+.3f}  "
                  f"r(x,delta) = {df['corr_xh_delta'].iloc[i]:+.3f}  first-order "
                  f"{expect * 1e6:.0f} um")
            ax.plot(turns, s * 1e6, lw=1, label=f"dPsi_b = {dpsi} deg")
        peak = np.hypot(T["sigma_x"], 2 * zeta_co(nu_x, np.radians(0.5)) * T["sigma_z"])
        ax.axhline(peak * 1e6, ls=":", color="k", label="Eq. (68), 0.5 deg")
        ax.set_title(f"nu_x = {nu_x}, nu_z = {NU_Z}")
        ax.set_ylabel("sigma_x, head-on [um]")
        ax.set_xlabel("turn")
        ax.legend(fontsize=8)
    # the 0.5 deg, nu_x = 0.07 beam at its maximum
    lat = load_lattice("crab_ir_phase", dpsi_b=np.radians(0.5), nu_x=0.07, nu_z=NU_Z)
    c0 = beam(lat, SEED + 2)
    df = track_envelope(lat, c0, TURNS, T["theta_c"])
    i_max = int(np.argmax(df["sigma_xh"].to_numpy())) + 1
    c = c0.copy()
    to_end_of_turn(lat, c)
    p = Particles.from_coords(lat.beam, c)
    Tracker(lat, mode="segments").track(p, i_max - 1, monitor=False)
    # turn i_max: keep the copy taken at the IP by a hook
    keep = _Keep()
    Tracker(lat, mode="segments", elements_at={"ip": [keep]}).track(p, 1, monitor=False)
    h = keep.coords
    boost(h, T["theta_c"])
    h = h[[0, 4, 5]]
    h = (h - h.mean(axis=1, keepdims=True)) / h.std(axis=1, keepdims=True)
    for j, (row, name) in enumerate(((1, "z"), (2, "delta"))):
        ax = fig.add_subplot(3, 2, 5 + j)
        ax.plot(h[row], h[0], ",", alpha=0.5)
        ax.set_xlabel(f"{name} / sigma_{name}")
        ax.set_ylabel("x / sigma_x")
        ax.set_title(f"turn {i_max}, r = {np.mean(h[row] * h[0]):+.2f}", fontsize=9)
    fig.tight_layout()
    OUT.mkdir(parents=True, exist_ok=True)
    fig.savefig(OUT / "track_crab_leakage.png", dpi=120)


class _Keep:
    """``elements_at`` hook: keeps a copy of the coordinates where it is placed."""

    def __init__(self):
        self.coords = None

    def track(self, coords, beam, alive=None):
        self.coords = coords.copy()


if __name__ == "__main__":
    main()
