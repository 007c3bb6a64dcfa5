"""Benchmark: madcrab's ``twiss`` next to MAD-X's ``TWISS, CHROM`` on the big corpus
rings, and madcrab's 6-D optics next to xtrack's ``twiss(method="6d")``, measured in the
same run.

Usage::

    python benchmarks/twiss.py [NAME ...] [--repeat N] [--six-d NAME ...] [--no-xtrack]
                               [--no-4d] [--fresh [--processes N]] [--misaligned]
                               [--field-errors]

Part 1 (rings ``NAME``, default the five of :data:`DEFAULT`): each code computes the
corpus recipe's lattice; madcrab's ``twiss`` (with the chromaticity: the closed orbits
at ``deltap`` and ``deltap + 1e-6``, as MAD-X's ``CHROM``) and MAD-X's ``twiss,
chrom`` through cpymad take turns, the time is the best of ``--repeat`` turns (loading
not included). ``1st`` is madcrab's first ``twiss`` of the lattice (for the first ring:
the first in the process; numba's compile of the orbit engine, once per
installation and cached on disk with its machine code, is done before in another
process, so that the first twiss loads that code without starting numba),
``1st/later`` its ratio to the best later one.

With ``--misaligned`` every quadrupole and dipole of the rings of part 1 is misaligned by
MAD-X's EALIGN in both codes (:data:`MISALIGNED`: an error study's machine); with
``--field-errors`` they get EFCOMP's field errors (:data:`FIELD_ERRORS`).

With ``--fresh`` each ring of part 1 is measured in a process of its own, so that every
ring's ``1st`` is the first twiss of a process (what a user who loads one ring sees;
the once-per-process costs weigh most on the smallest ring). ``--processes N`` measures
each ring in N such processes and prints the best of each column: a process has one
first twiss, which a busy moment of the machine spoils more than the best of the later
ones.

Part 2 (rings ``--six-d``, default FCC-ee Z and LHC 2024): ``madcrab.twiss(method="6d")``,
``madcrab.dispersion`` and xtrack's ``line.twiss(method="6d")`` of the same sequence
(xtrack's line from cpymad's sequence, ``MadLoader(allow_thick=True)``). xtrack compiles
its kernels in the first call: that warm-up is not timed (it takes minutes). The LHC
corpus recipe has its RF off: the eight 400 MHz cavities get ``volt = 1`` MV,
``lag = 0.5`` in both codes (:data:`RF_ON`).

madcrab's modules are read from their bytecode, as an installed package's are: the
script compiles them first (``_bytecode.compile_package``), so that the first twiss does
not compile the optics modules it imports from source where ``PYTHONDONTWRITEBYTECODE``
is set.

The load average (``/proc/loadavg``) is printed with each ring: on a shared machine the
timings are only comparable within a row.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

from _bytecode import compile_package

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))  # the corpus recipe, shared with the tests
compile_package()  # madcrab's modules read from bytecode, as installed (see _bytecode)

from corpus import madx, recipe  # noqa: E402

import madcrab  # noqa: E402

DEFAULT = ("xt_lhc_2024", "xt_hllhc15_crab", "xt_fccee_z_cw", "xt_lep", "xt_sps_thick")
SIX_D = ("xt_fccee_z_cw", "xt_lhc_2024")
#: cavities switched on for the 6-D comparison where the recipe has them off:
#: ``{lattice: ([cavity names], volt [MV], lag [2 pi])}``
RF_ON = {"xt_lhc_2024": ([f"acsca.{c}{n}.b1" for c in "abcd" for n in ("5l4", "5r4")],
                         1.0, 0.5)}


#: ``--misaligned``: every quadrupole and dipole misaligned by MAD-X's EALIGN (an error
#: study's machine), the same random numbers in both codes
MISALIGNED = """
select, flag=error, clear;
select, flag=error, class=quadrupole; select, flag=error, class=sbend;
select, flag=error, class=rbend;
eoption, seed=1;
ealign, dx := 1e-5 * tgauss(3), dy := 1e-5 * tgauss(3), dpsi := 1e-4 * tgauss(3);
"""

#: ``--field-errors``: every quadrupole and dipole with MAD-X EFCOMP field errors
#: (relative, orders 0-2 normal and 0-1 skew at 17 mm)
FIELD_ERRORS = """
select, flag=error, clear;
select, flag=error, class=quadrupole; select, flag=error, class=sbend;
select, flag=error, class=rbend;
eoption, seed=2;
efcomp, order=1, radius=0.017, dknr:={1e-4*tgauss(3), 1e-4*tgauss(3), 1e-4*tgauss(3)},
        dksr:={1e-4*tgauss(3), 1e-4*tgauss(3)};
"""

_WARM_NUMBA = """
import numpy as np
import madcrab
from madcrab.tracking.orbit import track_orbit
lat = madcrab.loads("q: quadrupole, l=1, k1=0.1; b: sbend, l=1, angle=0.01; "
                    "s: sextupole, l=0.2, k2=1; r: sequence, l=10; q, at=1; b, at=4; "
                    "s, at=7; endsequence; beam; use, sequence=r;")
track_orbit(lat, np.zeros(6), engine="numba")
"""


def load_average() -> str:
    try:
        return " ".join(Path("/proc/loadavg").read_text().split()[:3])
    except OSError:  # pragma: no cover - not Linux
        return "?"


def timed(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def bench_4d(name: str, repeat: int, errors: str = "") -> dict:
    """madcrab's twiss and MAD-X's twiss, chrom of ring ``name``, taking turns; the
    MAD-X statements ``errors`` (:data:`MISALIGNED`) run after the recipe in both."""
    r = recipe(name)
    out: dict = {"name": name}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        lat = madcrab.loads(r.text + errors, cwd=r.cwd)
        out["n"] = len(lat)
        out["first"] = timed(lambda: madcrab.twiss(lat))
        mc, mx = [], []
        with madx(r) as m:
            if errors:
                m.input(errors)
            m.twiss(chrom=True, **r.twiss_init)  # MAD-X's own first call, not timed
            for _ in range(repeat):
                mc.append(timed(lambda: madcrab.twiss(lat)))
                mx.append(timed(lambda: m.twiss(chrom=True, **r.twiss_init)))
    out["madcrab"], out["madx"] = min(mc), min(mx)
    out["load"] = load_average()
    return out


def bench_6d(name: str, repeat: int, with_xtrack: bool) -> dict:
    """madcrab's 6-D twiss and dispersion, xtrack's 6-D twiss, of ring ``name``."""
    r = recipe(name)
    out: dict = {"name": name}
    cavities, volt, lag = RF_ON.get(name, ([], 0.0, 0.0))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        lat = madcrab.loads(r.text, cwd=r.cwd)
        for c in cavities:
            lat[c].volt, lat[c].lag = volt, lag
        madcrab.twiss(lat, method="6d")   # the first call, not timed (see part 1)
        line = None
        with tempfile.TemporaryDirectory() as tmp:  # xobjects compiles its kernels there
            if with_xtrack:
                line = _xtrack_line(r, cavities, volt, lag, out, tmp)
            t6, td, tx = [], [], []
            for _ in range(repeat):
                t6.append(timed(lambda: madcrab.twiss(lat, method="6d")))
                td.append(timed(lambda: madcrab.dispersion(lat)))
                if line is not None:
                    tx.append(timed(lambda: line.twiss(method="6d")))
    out["6d"], out["dispersion"] = min(t6), min(td)
    if tx:
        out["xtrack"] = min(tx)
    out["load"] = load_average()
    return out


def _xtrack_line(r, cavities, volt: float, lag: float, out: dict, tmp: str):
    """xtrack's line of the recipe's sequence, its kernels compiled (untimed), or None."""
    try:
        os.environ.setdefault("XSUITE_ALLOW_KERNEL_COMPILATION", "1")
        os.environ.setdefault("TQDM_DISABLE", "1")   # MadLoader's progress bar
        import xtrack as xt
        from xtrack.mad_loader import MadLoader
        with madx(r) as m:
            for c in cavities:
                m.input(f"{c}, volt = {volt}, lag = {lag};")
            seq = m.sequence[r.sequence]
            here = os.getcwd()
            os.chdir(tmp)  # xobjects compiles its kernels in the working directory
            try:
                line = MadLoader(seq, allow_thick=True).make_line()
                b = seq.beam
                line.particle_ref = xt.Particles(mass0=b.mass * 1e9, q0=b.charge,
                                                 p0c=b.pc * 1e9)
                t0 = time.perf_counter()
                line.twiss(method="6d")  # compiles the kernels: not timed
                out["xtrack_warmup"] = time.perf_counter() - t0
            finally:
                os.chdir(here)
        return line
    except Exception as exc:  # xtrack is optional here
        out["xtrack"] = f"failed: {type(exc).__name__}: {str(exc)[:60]}"
        return None


def _fresh_row(name: str, repeat: int, extra: tuple[str, ...] = (),
               processes: int = 1) -> str:
    """Part 1's row of ring ``name``, measured by this script in ``processes`` new
    processes one after the other: each time the best of that process (madcrab's later
    twiss, MAD-X's), ``1st`` the best first twiss of the processes (each process has
    one first twiss, as it has ``repeat`` later ones)."""
    rows = []
    for _ in range(processes):
        proc = subprocess.run([sys.executable, __file__, name, "--repeat", str(repeat),
                               "--six-d", *extra], capture_output=True, text=True,
                              check=False)
        got = [ln for ln in proc.stdout.splitlines() if ln.startswith(name + " ")]
        if not got or "failed" in got[-1]:
            last = (proc.stderr.strip().splitlines() or ["no output"])[-1]
            return got[-1] if got else f"{name:16s} failed: {last[:100]}"
        rows.append(got[-1])
    if processes == 1:
        return rows[0]
    fields = [r.split() for r in rows]
    n = fields[0][1]
    mc, mx, first = (min(float(f[k]) for f in fields) for k in (2, 3, 5))
    loads = ", ".join(" ".join(f[7:10]) for f in fields)
    return (f"{name:16s} {n:>8s} {_f(mc)} {_f(mx)} {mc / mx:8.2f} {_f(first)} "
            f"{first / mc:9.2f}   {loads} ({processes} processes)")


def _f(v) -> str:
    return f"{v:8.3f}" if isinstance(v, float) else f"{str(v):>8s}"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("names", nargs="*", default=list(DEFAULT))
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--six-d", nargs="*", default=list(SIX_D),
                   help="rings of part 2 (none: skip it)")
    p.add_argument("--no-xtrack", action="store_true")
    p.add_argument("--no-4d", action="store_true", help="skip part 1")
    p.add_argument("--misaligned", action="store_true",
                   help="part 1: every quadrupole and dipole misaligned (MISALIGNED)")
    p.add_argument("--field-errors", action="store_true",
                   help="part 1: every quadrupole and dipole with field errors "
                        "(FIELD_ERRORS)")
    p.add_argument("--fresh", action="store_true",
                   help="part 1: each ring in its own process (its first twiss is the "
                        "first of a process)")
    p.add_argument("--processes", type=int, default=1,
                   help="with --fresh: this many processes per ring, the best of each "
                        "column over them")
    args = p.parse_args(argv)
    if args.no_4d:
        args.names = []
    # numba's compile of the orbit engine (once, cached on disk) is not a twiss's time
    subprocess.run([sys.executable, "-c", _WARM_NUMBA], check=False,
                   env=dict(os.environ, PYTHONPATH=str(ROOT)))
    print(f"{os.cpu_count()} cores; wall-clock seconds, best of {args.repeat}")
    if args.names:
        errors = (MISALIGNED if args.misaligned else "") + (
            FIELD_ERRORS if args.field_errors else "")
        flags = tuple(f for f, on in (("--misaligned", args.misaligned),
                                      ("--field-errors", args.field_errors)) if on)
        print("\nPart 1: madcrab.twiss (4-D, chromaticity) vs MAD-X TWISS, CHROM"
              + (", quadrupoles and dipoles misaligned" if args.misaligned else "")
              + (", quadrupoles and dipoles with field errors" if args.field_errors
                 else ""))
        print(f"{'ring':16s} {'elements':>8s} {'madcrab':>8s} {'MAD-X':>8s} {'mc/MAD-X':>8s}"
              f" {'1st':>8s} {'1st/later':>9s}   load average")
        for name in args.names:
            if args.fresh:
                print(_fresh_row(name, args.repeat, flags, args.processes), flush=True)
                continue
            r = bench_4d(name, args.repeat, errors)
            print(f"{name:16s} {r['n']:>8d} {_f(r['madcrab'])} {_f(r['madx'])} "
                  f"{r['madcrab'] / r['madx']:8.2f} {_f(r['first'])} "
                  f"{r['first'] / r['madcrab']:9.2f}   {r['load']}", flush=True)
    if args.six_d:
        print("\nPart 2: madcrab twiss(method='6d') and dispersion vs xtrack "
              "twiss(method='6d')")
        print(f"{'ring':16s} {'mc 6d':>8s} {'mc disp':>8s} {'xtrack':>8s} {'6d/xt':>7s} "
              f"{'disp/xt':>7s}   xtrack warm-up, load average")
        for name in args.six_d:
            r = bench_6d(name, args.repeat, not args.no_xtrack)
            xt_ = r.get("xtrack", "-")
            ok = isinstance(xt_, float)
            print(f"{name:16s} {_f(r['6d'])} {_f(r['dispersion'])} {_f(xt_) if ok else '-':>8s} "
                  f"{r['6d'] / xt_ if ok else float('nan'):7.2f} "
                  f"{r['dispersion'] / xt_ if ok else float('nan'):7.2f}   "
                  f"{r.get('xtrack_warmup', float('nan')):.0f} s, {r['load']}"
                  + ("" if ok else f"   ({xt_})"), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
