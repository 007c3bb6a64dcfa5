"""Speed of the weak-strong beam-beam element: madcrab vs xfields, same problem, same run.

The EIC case of Table EIC-CDR: 10 GeV electrons (matched Gaussian at the IP, crabbed),
the 275 GeV proton bunch in 11 equal-charge slices with the second-harmonic crab and
hourglass, half crossing angle 12.5 mrad. One "turn" is the 6-D linear one-turn map at
the IP (a 6x6 product, the same numpy code for both) plus one crossing:
madcrab's ``BeamBeam.track`` or xfields' ``BeamBeamBiGaussian3D.track`` (serial CPU
context; its kernel is compiled before timing). madcrab is timed three ways: its NumPy
path (``engine="numpy"``, the reference), and its compiled kernel (numba,
``engine="numba"``, compiled or loaded from numba's cache before timing) on one and on
two threads. Reported: particle-turns per second (best of ``--repeat``; the codes take turns
within each repeat), the ratio of
each to xfields' serial build on one thread, and for the two-thread row the CPU time
over the wall time (about 2 when a second core was free; under load it is nearer 1 and
the two-thread figure says little). numpy's BLAS is limited to one thread by the
environment variables set below.

Usage: ``python benchmarks/weakstrong.py [--particles 10000 100000] [--turns 5]
[--repeat 3] [--no-xfields]``.
"""

from __future__ import annotations

import argparse
import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")
os.environ.setdefault("XSUITE_ALLOW_KERNEL_COMPILATION", "1")

import tempfile  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
CASE = ROOT / "lattices" / "eic_ws_cdr.toml"


def setup():
    from madcrab.beambeam.case import build, read_case

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return build(read_case(CASE), seed=1)


def time_madcrab(s, coords, turns, engine, threads):
    """Wall and CPU seconds of ``turns`` turns."""
    c = coords.copy()
    m = s.one_turn_map
    bb = s.beambeam
    bb.engine, bb.threads = engine, threads
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(turns):
        c[:] = m @ c
        bb.track(c, s.beam)
    return time.perf_counter() - t0, time.process_time() - c0


def time_xfields(s, el, coords, turns):
    import xpart as xp

    from madcrab.beam import EMASS

    m = s.one_turn_map
    p = xp.Particles(mass0=EMASS * 1e9, q0=s.beam.charge, p0c=s.beam.p0c_ev,
                     x=coords[0], px=coords[1], y=coords[2], py=coords[3], zeta=coords[4],
                     delta=coords[5])
    t0 = time.perf_counter()
    for _ in range(turns):
        c = np.array([p.x, p.px, p.y, p.py, p.zeta, p.delta])
        c = m @ c
        p.x[:], p.px[:], p.y[:], p.py[:], p.zeta[:] = c[0], c[1], c[2], c[3], c[4]
        p.delta[:] = c[5]  # xpart keeps its energy variables consistent on assignment
        el.track(p)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--particles", type=int, nargs="+", default=[10_000, 100_000])
    ap.add_argument("--turns", type=int, default=5)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--no-xfields", action="store_true")
    args = ap.parse_args()
    from madcrab.beambeam import matched_gaussian

    s = setup()
    el = None
    if not args.no_xfields:
        import xobjects as xo
        xo.settings.allow_kernel_compilation = True
        here = os.getcwd()
        with tempfile.TemporaryDirectory() as tmp:
            os.chdir(tmp)  # xobjects compiles in the working directory
            try:
                el = s.beambeam.to_xfields()
                t0 = time.perf_counter()
                time_xfields(s, el, matched_gaussian(s.w, s.emittances, 10, rng=0), 1)
                print(f"xfields kernel compilation: {time.perf_counter() - t0:.1f} s (not timed)")
            finally:
                os.chdir(here)
    t0 = time.perf_counter()
    time_madcrab(s, matched_gaussian(s.w, s.emittances, 10, rng=0), 1, "numba", 1)
    print(f"madcrab kernel compilation or cache load: {time.perf_counter() - t0:.1f} s "
          "(not timed)")
    runs = (("numpy", 1, "madcrab NumPy"), ("numba", 1, "madcrab compiled"),
            ("numba", 2, "madcrab compiled"))
    print("particle-turns per second, 11 slices; ratio = / xfields (serial, 1 thread)")
    print(f"{'particles':>10} {'code':<18} {'threads':>7} {'p-turn/s':>10} {'ratio':>7} "
          f"{'cpu/wall':>8}")
    for n in args.particles:
        coords = matched_gaussian(s.w, s.emittances, n, rng=2)
        # the codes take turns within each repeat (the load of a shared machine drifts)
        best_x = np.inf
        best = [(np.inf, np.inf)] * len(runs)
        for _ in range(args.repeat):
            if el is not None:
                best_x = min(best_x, time_xfields(s, el, coords, args.turns))
            for k, (engine, threads, _label) in enumerate(runs):
                best[k] = min(best[k], time_madcrab(s, coords, args.turns, engine, threads))
        rx = n * args.turns / best_x if el is not None else None
        if rx:
            print(f"{n:>10d} {'xfields':<18} {1:>7d} {rx:>10.4g} {1.0:>7.3f} {'':>8}")
        for (_engine, threads, label), (wall, cpu) in zip(runs, best, strict=True):
            rm = n * args.turns / wall
            ratio = f"{rm / rx:>7.3f}" if rx else f"{'-':>7}"
            print(f"{n:>10d} {label:<18} {threads:>7d} {rm:>10.4g} {ratio} "
                  f"{cpu / wall:>8.2f}")


if __name__ == "__main__":
    main()
