"""Tracking speed: madcrab element and segment modes against xtrack (same lattice, same
particles, same run): particle-turns per second and ns per particle and element.

    PYTHONPATH=. python benchmarks/track.py [--n 10000 100000] [--turns 3]

xtrack 0.118 is loaded through cpymad (``Line.from_madx_sequence``) and runs its CPU
kernels (one thread). Prints one line per (code, mode, n).
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
LATTICE = ROOT / "lattices" / "eic_like_ring.seq"


def start(n: int) -> np.ndarray:
    rng = np.random.default_rng(1)
    s = np.array([1e-4, 1e-5, 1e-5, 1e-6, 1e-2, 5e-4])[:, None]
    return rng.normal(size=(6, n)) * s


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, nargs="+", default=[10_000, 100_000])
    ap.add_argument("--turns", type=int, default=3)
    args = ap.parse_args()
    from madcrab import load
    from madcrab.tracking import Particles, Tracker
    lat = load(LATTICE)
    nel = len(lat.elements)
    line = None
    try:
        os.environ.setdefault("XSUITE_ALLOW_KERNEL_COMPILATION", "1")
        import xtrack as xt
        from cpymad.madx import Madx
        m = Madx(stdout=False)
        m.call(str(LATTICE))
        m.use("ring")
        line = xt.Line.from_madx_sequence(m.sequence["ring"], deferred_expressions=False)
        line.particle_ref = xt.Particles(mass0=xt.ELECTRON_MASS_EV, q0=-1, energy0=10e9)
        line.build_tracker()
    except ImportError as exc:
        print(f"xtrack not available: {exc}")
    print(f"lattice {LATTICE.name}: {nel} elements, {args.turns} turns")
    print(f"{'code':8s} {'mode':9s} {'n':>7s} {'pt/s':>10s} {'ns/p/elem':>10s}")
    for n in args.n:
        c0 = start(n)
        results = {}
        for mode in ("element", "segments"):
            tr = Tracker(lat, mode=mode)
            p = Particles.from_coords(lat.beam, c0)
            tr.track(p, 1, monitor=False)        # warm up
            t0 = time.perf_counter()
            tr.track(p, args.turns, monitor=False)
            dt = (time.perf_counter() - t0) / args.turns
            results[mode] = dt
            print(f"{'madcrab':8s} {mode:9s} {n:7d} {n / dt:10.3g} {dt / n / nel * 1e9:10.1f}")
        if line is not None:
            p = line.build_particles(x=c0[0], px=c0[1], y=c0[2], py=c0[3], zeta=c0[4],
                                     delta=c0[5])
            line.track(p, num_turns=1)
            t0 = time.perf_counter()
            line.track(p, num_turns=args.turns)
            dt = (time.perf_counter() - t0) / args.turns
            print(f"{'xtrack':8s} {'element':9s} {n:7d} {n / dt:10.3g} {dt / n / nel * 1e9:10.1f}"
                  f"   madcrab element / xtrack = {results['element'] / dt:.2f}")


if __name__ == "__main__":
    main()
