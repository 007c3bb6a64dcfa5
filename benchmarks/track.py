"""Tracking speed: madcrab element and segment modes against xtrack (same lattice, same
particles, same run): particle-turns per second and ns per particle and element.

    PYTHONPATH=. python benchmarks/track.py [--n 10000 100000] [--turns 3]

madcrab runs its compiled engine (numba, one thread; ``Tracker(engine="numba")``) and,
for reference at the first ``n``, the NumPy kernels (``engine="numpy"``). xtrack 0.118
is loaded through cpymad (``Line.from_madx_sequence``) and runs its CPU kernels (one
thread). Every figure is given twice: from the wall clock and from the process's CPU
time (``time.process_time``), which is the one-core figure on a shared machine; the
ratios use the CPU times. Goals (issue 11): element mode <= 30 ns per particle and
element at 10^4 particles, segment mode >= 10^6 particle-turns/s.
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


def timed(fn, turns: int) -> tuple[float, float]:
    """(wall, cpu) seconds per turn of ``fn(turns)``."""
    w0, c0 = time.perf_counter(), time.process_time()
    fn(turns)
    return (time.perf_counter() - w0) / turns, (time.process_time() - c0) / turns


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, nargs="+", default=[10_000, 100_000])
    ap.add_argument("--turns", type=int, default=3)
    ap.add_argument("--xtrack-turns", type=int, default=1)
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
        import tempfile
        here = os.getcwd()
        with tempfile.TemporaryDirectory() as tmp:
            os.chdir(tmp)                   # xobjects compiles its kernel in the cwd
            try:
                line.build_tracker()
            finally:
                os.chdir(here)
    except ImportError as exc:
        print(f"xtrack not available: {exc}")
    print(f"lattice {LATTICE.name}: {nel} elements; madcrab {args.turns} turns, "
          f"xtrack {args.xtrack_turns}")
    print(f"{'code':8s} {'mode':9s} {'engine':7s} {'n':>7s} {'pt/s wall':>10s} "
          f"{'pt/s cpu':>10s} {'ns/p/e wall':>12s} {'ns/p/e cpu':>11s}")

    def show(code, mode, engine, n, wall, cpu):
        print(f"{code:8s} {mode:9s} {engine:7s} {n:7d} {n / wall:10.3g} {n / cpu:10.3g} "
              f"{wall / n / nel * 1e9:12.1f} {cpu / n / nel * 1e9:11.1f}")

    for i, n in enumerate(args.n):
        c0 = start(n)
        cpu = {}
        runs = [("element", "numba"), ("segments", "numba")]
        if i == 0:
            runs += [("element", "numpy"), ("segments", "numpy")]
        for mode, engine in runs:
            tr = Tracker(lat, mode=mode, engine=engine)
            p = Particles.from_coords(lat.beam, c0)
            tr.track(p, 1, monitor=False)        # warm up (compiles on a first run)
            turns = args.turns if engine == "numba" or mode == "segments" else 1
            w, c = timed(lambda t, tr=tr, p=p: tr.track(p, t, monitor=False), turns)
            cpu[mode, engine] = c
            show("madcrab", mode, engine, n, w, c)
        if line is not None:
            p = line.build_particles(x=c0[0], px=c0[1], y=c0[2], py=c0[3], zeta=c0[4],
                                     delta=c0[5])
            if i == 0:
                line.track(p, num_turns=1)       # warm up
            w, c = timed(lambda t, p=p: line.track(p, num_turns=t), args.xtrack_turns)
            cpu["xtrack"] = c
            show("xtrack", "element", "C", n, w, c)
            print(f"  n = {n}: xtrack / madcrab element = {c / cpu['element', 'numba']:.1f}, "
                  f"xtrack / madcrab segments = {c / cpu['segments', 'numba']:.0f} "
                  "(CPU time per turn; > 1: madcrab faster)")
        ns = cpu["element", "numba"] / n / nel * 1e9
        pts = n / cpu["segments", "numba"]
        print(f"  n = {n}: element mode {ns:.1f} ns/p/e (goal <= 30), segment mode "
              f"{pts:.3g} pt/s (goal >= 1e6)")


if __name__ == "__main__":
    main()
