"""Equilibrium sizes of the ideal EIC case with madcrab's BeamBeam and with xfields'
BeamBeamBiGaussian3D as the beam-beam element, everything else identical (the 6-D
one-turn map at the IP, madcrab's RadiationDamping with the same seed, the same initial
particles). The two equilibria should agree within their statistical errors. Each run's
equilibrium is the mean over its last half; the error comes from the scatter between
seeds (``MADCRAB_WS_SEEDS``, default ``1,2,3,4``; the README's figures use 1-14: the
scatter of 4 seeds is itself too uncertain). The sizes of consecutive turns are
correlated over one to two thousand turns, so blocks of one run understate the error.
Prints the turn where the two runs from the same start part (by 1e-6: before it they
are the same dynamical system to round-off). Writes the sizes per turn to
``ws_vs_xfields_seed<S>.npz``.

Environment: ``MADCRAB_WS_PARTICLES`` (default 2000), ``MADCRAB_WS_TURNS`` (default
20000), ``MADCRAB_WS_CASE`` (default eic_ws_cdr.toml), ``MADCRAB_WS_SEEDS``,
``MADCRAB_WS_SET`` (``--set`` overrides separated by ``;``, e.g.
``lattice.file='crab_ir_phase.seq';dpsi_a=-0.007``).
xfields compiles its kernel in a temporary directory first (minutes on a loaded
machine).
"""

from __future__ import annotations

import os
import tempfile
import warnings
from pathlib import Path

import numpy as np

os.environ.setdefault("XSUITE_ALLOW_KERNEL_COMPILATION", "1")
ROOT = Path(__file__).resolve().parent.parent
from madcrab.beam import EMASS  # noqa: E402
from madcrab.beambeam import boost, matched_gaussian  # noqa: E402
from madcrab.beambeam.case import apply_settings, build, read_case  # noqa: E402
from madcrab.beambeam.radiation import RadiationDamping  # noqa: E402

N = int(os.environ.get("MADCRAB_WS_PARTICLES", 2000))
T = int(os.environ.get("MADCRAB_WS_TURNS", 20000))
CASE = os.environ.get("MADCRAB_WS_CASE", "eic_ws_cdr.toml")
SEEDS = [int(x) for x in os.environ.get("MADCRAB_WS_SEEDS", "1,2,3,4").split(",")]
SETTINGS = [x for x in os.environ.get("MADCRAB_WS_SET", "").split(";") if x.strip()]


def sizes_star(c, theta):
    b = c.copy()
    boost(b, theta)
    return b[0].std(), b[2].std()


def track(setup, kick, seed):
    rad = RadiationDamping(setup.w, setup.radiation.damping_turns, setup.emittances, seed=seed)
    c = matched_gaussian(setup.w, setup.emittances, N, rng=seed)
    hist = np.empty((T, 2))
    for t in range(T):
        c[:] = setup.one_turn_map @ c
        kick(c)
        rad.track(c)
        hist[t] = sizes_star(c, setup.theta_c)
    return hist


def equilibrium(hist):
    """Mean of the last half of ``hist`` (turn, plane)."""
    return hist[len(hist) // 2:].mean(axis=0)


def parting_turn(a: np.ndarray, b: np.ndarray, rel: float = 1e-6) -> int | None:
    """First turn where the sizes of two runs from the same start differ by more than
    ``rel`` relative in either plane (round-off grows chaotically), or None."""
    far = np.flatnonzero((np.abs(a - b) > rel * np.abs(b)).any(axis=1))
    return int(far[0]) if len(far) else None


def seed_statistics(means: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean over seeds of ``means`` (seed, ...) and its standard error from the scatter
    between seeds: the sizes of consecutive turns are correlated over a damping time,
    so the turns of one run are not independent samples, while the seeds are."""
    k = len(means)
    err = means.std(axis=0, ddof=1) / np.sqrt(k) if k > 1 else np.full(means.shape[1:], np.nan)
    return means.mean(axis=0), err


def main() -> None:
    import xobjects as xo
    import xpart as xp

    xo.settings.allow_kernel_compilation = True
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        setup = build(apply_settings(read_case(ROOT / "lattices" / CASE), SETTINGS), seed=1)
    means = {"madcrab": [], "xfields": []}          # (seed, plane) [m]
    here = os.getcwd()
    with tempfile.TemporaryDirectory() as tmp:
        os.chdir(tmp)
        try:
            el = setup.beambeam.to_xfields()
        finally:
            os.chdir(here)

        def xf_kick(c):
            p = xp.Particles(mass0=EMASS * 1e9, q0=setup.beam.charge, p0c=setup.beam.p0c_ev,
                             x=c[0], px=c[1], y=c[2], py=c[3], zeta=c[4], delta=c[5])
            el.track(p)
            c[:] = np.array([p.x, p.px, p.y, p.py, p.zeta, p.delta])

        for seed in SEEDS:
            hist = {"xfields": track(setup, xf_kick, seed),
                    "madcrab": track(setup, lambda c: setup.beambeam.track(c, setup.beam),
                                     seed)}
            np.savez(f"ws_vs_xfields_seed{seed}.npz", **hist)   # sizes per turn [m]
            print(f"seed {seed}: the two runs' sizes part by 1e-6 at turn "
                  f"{parting_turn(hist['madcrab'], hist['xfields'])}", flush=True)
            for name, h in hist.items():
                means[name].append(equilibrium(h))
                m = means[name][-1]
                print(f"seed {seed} {name}: sigma_x* = {m[0] * 1e6:.3f} um, "
                      f"sigma_y* = {m[1] * 1e6:.4f} um", flush=True)
    for name, m in means.items():
        mean, err = seed_statistics(np.array(m))
        print(f"{name} ({len(SEEDS)} seeds): sigma_x* = {mean[0] * 1e6:.3f} +- "
              f"{err[0] * 1e6:.3f} um, sigma_y* = {mean[1] * 1e6:.4f} +- {err[1] * 1e6:.4f} um")
    diff, err = seed_statistics(np.array(means["madcrab"]) - np.array(means["xfields"]))
    print(f"madcrab - xfields, paired by seed: x {diff[0] * 1e6:+.3f} +- {err[0] * 1e6:.3f} um, "
          f"y {diff[1] * 1e6:+.4f} +- {err[1] * 1e6:.4f} um")


if __name__ == "__main__":
    main()
