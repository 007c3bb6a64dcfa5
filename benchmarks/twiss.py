"""Benchmark: madcrab's ``twiss`` next to MAD-X's ``TWISS, CHROM`` and xtrack's
``twiss(method='4d')`` on the largest corpus lattices, measured in the same run.

Usage::

    python3 benchmarks/twiss.py [NAME ...] [--repeat N] [--no-xtrack]

Each code computes the same lattice (the corpus recipe); the time is the best of
``--repeat`` runs of the Twiss itself (loading is not included; madcrab's includes the
closed orbit at ``deltap`` and ``deltap + 1e-6`` for the chromaticity, as MAD-X's
``CHROM`` does). xtrack needs its kernels compiled once: that warm-up is not timed.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
import warnings
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))  # the corpus recipe, shared with the tests

from corpus import madx, recipe  # noqa: E402

import madcrab  # noqa: E402

DEFAULT = ("xt_lhc_2024", "xt_hllhc15_crab", "xt_fccee_z_cw")


def best_of(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def bench(name: str, repeat: int, with_xtrack: bool) -> dict:
    r = recipe(name)
    out: dict = {"name": name}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            lat = madcrab.loads(r.text, cwd=r.cwd)
        except madcrab.MadcrabError as exc:
            out["madcrab"] = f"refused: {str(exc)[:80]}"
            lat = None
        if lat is not None:
            out["n"] = len(lat)
            # the first twiss in the process fills the element caches: timed apart
            out["first"] = best_of(lambda: madcrab.twiss(lat), 1)
            out["madcrab"] = best_of(lambda: madcrab.twiss(lat), repeat)

    with madx(r) as m:
        _madx_and_xtrack(m, r, out, repeat, with_xtrack)
    return out


def _madx_and_xtrack(m, r, out: dict, repeat: int, with_xtrack: bool) -> None:
    """MAD-X's TWISS, CHROM (and xtrack's 4-D twiss of the same sequence) in ``m``."""
    out["madx"] = best_of(lambda: m.twiss(chrom=True, **r.twiss_init), repeat)
    if with_xtrack:
        try:
            os.environ.setdefault("XSUITE_ALLOW_KERNEL_COMPILATION", "1")
            import xtrack as xt
            from xtrack.mad_loader import MadLoader
            seq = m.sequence[r.sequence]
            here = os.getcwd()
            with tempfile.TemporaryDirectory() as tmp:
                os.chdir(tmp)  # xobjects compiles its kernels in the working directory
                try:
                    line = MadLoader(seq, allow_thick=True).make_line()
                    b = seq.beam
                    line.particle_ref = xt.Particles(mass0=b.mass * 1e9, q0=b.charge,
                                                     p0c=b.pc * 1e9)
                    line.twiss(method="4d")  # compiles the kernels: not timed
                    out["xtrack"] = best_of(lambda: line.twiss(method="4d"), repeat)
                finally:
                    os.chdir(here)
        except Exception as exc:  # xtrack is optional here
            out["xtrack"] = f"failed: {type(exc).__name__}"


def fmt(v) -> str:
    return f"{v:8.3f}" if isinstance(v, float) else f"{str(v)[:20]:>8s}"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("names", nargs="*", default=list(DEFAULT))
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--no-xtrack", action="store_true")
    args = p.parse_args(argv)
    print(f"{'lattice':18s} {'elements':>8s} {'1st call':>8s} {'madcrab':>8s} {'MAD-X':>8s}"
          f" {'xtrack':>8s} {'mc/MAD-X':>9s} {'mc/xt':>7s}   [s, best of {args.repeat} "
          "after the first call]")
    for name in args.names:
        r = bench(name, args.repeat, not args.no_xtrack)
        mc, mx, xt_ = r.get("madcrab"), r.get("madx"), r.get("xtrack", "-")
        ratio_mx = f"{mc / mx:9.2f}" if isinstance(mc, float) else f"{'-':>9s}"
        ratio_xt = (f"{mc / xt_:7.2f}" if isinstance(mc, float) and isinstance(xt_, float)
                    else f"{'-':>7s}")
        print(f"{name:18s} {r.get('n', '-'):>8} {fmt(r.get('first', '-'))} {fmt(mc)} "
              f"{fmt(mx)} {fmt(xt_)} "
              f"{ratio_mx} {ratio_xt}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
