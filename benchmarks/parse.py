"""Cold load times of the largest corpus lattices: madcrab vs MAD-X (cpymad) vs xtrack.

Every number comes from a FRESH Python process (no cache of madcrab's survives between
measurements: its parse cache is off; Python's bytecode is read, see below), all
measured in the same run:

- madcrab parse: ``madcrab.madx.parser.parse_file`` of each file (the front end alone),
  after importing it and building the grammar (reported as "grammar build");
- madcrab load: ``madcrab.loads`` of the corpus recipe (CALL the files, BEAM, USE), if
  the interpreter is available. ``import madcrab`` (numpy, pandas) is done before and not
  timed, as MAD-X's process start is not; what the first ``loads`` of a process does
  once is timed: importing the reader (``madcrab.madx``: interpreter, parser, lark) and
  building the grammar's LALR tables (~0.1 s each), and the collector pass at the end
  of the load (``madcrab.madx.api``). Nothing of the files is read from a disk cache
  (``cache=False``). What the front end compiles per statement shape (regular
  expressions, replay functions) is kept across processes as Python keeps bytecode
  (``madcrab.madx._kept``); one load runs first, unmeasured, so that "load" is what a
  later process pays, and "first" is the same load with nothing kept
  (``MADCRAB_KEEP_COMPILED=0``: what the first load after an installation pays).
  A second table splits the best load into its phases (timers around the reader's
  import, the grammar's tables, ``parse``, ``Interpreter.lattice`` and ``gc.collect``;
  the interpreter is the rest);
- MAD-X: ``from cpymad.madx import Madx`` and ``Madx()`` (process start, reported
  separately as ``(start)``), then the timed part: ``call`` of the files, the BEAM
  command, ``use``;
- xtrack: ``xtrack.load(file=[...], format="madx")`` (xtrack's own MAD-X loader), after
  ``import xtrack`` (not timed).

Every code reads its Python modules from bytecode, as an installed package does:
madcrab's are compiled before the measured processes (``_bytecode.compile_package``,
what ``pip install`` does); ``--source`` makes every process of every code compile
every module it imports from source instead (an empty ``PYTHONPYCACHEPREFIX``).

Usage: ``python benchmarks/parse.py [--repeat N] [--only NAME] [--no-xtrack]
[--source]``; with ``--repeat`` each number is the best of N fresh processes, the codes
taking turns. Wall-clock seconds.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

from _bytecode import compile_package

ROOT = Path(__file__).resolve().parent.parent
CORPUS = ROOT / "tests" / "data" / "madx-corpus" / "files"

CASES = {
    "LHC 2024": dict(
        dir="xt_lhc_2024",
        files=["test_data/lhc_2024/lhc.seq", "test_data/lhc_2024/injection_optics.madx"],
        beam="beam, sequence=lhcb1, particle=proton, pc=450;",
        post=[], sequence="lhcb1"),
    "HL-LHC 1.5": dict(
        dir="xt_hllhc15_crab",
        files=["test_data/hllhc15_thick/lhc.seq",
               "test_data/hllhc15_thick/hllhc_sequence.madx",
               "test_data/hllhc15_thick/macro.madx"],
        beam="beam, sequence=lhcb1, particle=proton, energy=7000;",
        post=["test_data/hllhc15_thick/opt_round_150_1500.madx",
              "test_data/hllhc15_thick/enable_crabcavities.madx"],
        sequence="lhcb1"),
    "FCC-ee Z": dict(
        dir="xt_fccee_z_cw", files=["test_data/fcc_ee/fccee_z.seq"],
        beam="beam, particle=positron, energy=45.6;", post=[], sequence="fccee_p_ring"),
}


def _script(case: dict) -> str:
    calls = "".join(f'call, file="{f}";\n' for f in case["files"])
    post = "".join(f'call, file="{f}";\n' for f in case["post"])
    return calls + case["beam"] + "\n" + post + f"use, sequence={case['sequence']};\n"


MADCRAB_PARSE = """
import json, sys, time
sys.path.insert(0, {root!r})
t0 = time.perf_counter()
from madcrab.madx import parser
t1 = time.perf_counter()
parser._build()
t2 = time.perf_counter()
n = 0
for f in {files!r}:
    n += len(parser.parse_file(f))
t3 = time.perf_counter()
print(json.dumps(dict(imp=t1 - t0, build=t2 - t1, parse=t3 - t2, statements=n)))
"""

MADCRAB_LOAD = """
import gc, json, os, sys, time, warnings
sys.path.insert(0, {root!r})
os.chdir({cwd!r})
import madcrab
phases = dict(grammar=0.0, front=0.0, use=0.0, collector=0.0)

def timed(owner, name, phase):
    # the load's phases, by timers around the functions that make them
    f = getattr(owner, name)
    def wrapper(*args, **kwargs):
        t = time.perf_counter()
        try:
            return f(*args, **kwargs)
        finally:
            phases[phase] += time.perf_counter() - t
    setattr(owner, name, wrapper)

t0 = time.perf_counter()
import madcrab.madx.api  # what the first loads of a process imports (timed, as before)
from madcrab.madx import interpreter, parser
phases["reader"] = time.perf_counter() - t0
timed(parser, "_build", "grammar")
timed(parser, "parse", "front")
timed(interpreter.Interpreter, "lattice", "use")
timed(gc, "collect", "collector")
with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    lat = madcrab.loads({script!r}, sequence={sequence!r}, cwd={cwd!r}, cache=False)
t1 = time.perf_counter()
phases["front"] -= phases["grammar"]   # the tables are built inside the first parse
phases["interpreter"] = t1 - t0 - sum(phases.values())
print(json.dumps(dict(load=t1 - t0, elements=len(lat.elements), phases=phases)))
"""

MADX = """
import json, os, time
os.chdir({cwd!r})
t0 = time.perf_counter()
from cpymad.madx import Madx
m = Madx(stdout=False)
t1 = time.perf_counter()
m.input({script!r})
t2 = time.perf_counter()
n = len(m.sequence[{sequence!r}].expanded_elements)
print(json.dumps(dict(start=t1 - t0, load=t2 - t1, elements=n)))
"""

XTRACK = """
import json, os, time, warnings
os.chdir({cwd!r})
import xtrack as xt
t0 = time.perf_counter()
with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    env = xt.load(file={files!r}, format="madx")
t1 = time.perf_counter()
print(json.dumps(dict(load=t1 - t0)))
"""


#: the environment of the measured processes (``--source`` adds an empty pycache prefix)
_ENV = dict(os.environ, PYTHONDONTWRITEBYTECODE="1")


def _run(code: str, timeout: float = 600, env: dict | None = None) -> dict:
    """Run ``code`` in a fresh interpreter; its last stdout line is JSON."""
    env = _ENV if env is None else env
    proc = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True,
                          text=True, timeout=timeout, env=env)
    lines = proc.stdout.strip().splitlines()
    if proc.returncode != 0 or not lines:
        last = (proc.stderr.strip().splitlines() or ["no output"])[-1]
        return {"error": last[:120]}
    return json.loads(lines[-1])


def _best(results: list[dict]) -> dict:
    ok = [r for r in results if "error" not in r]
    if not ok:
        return results[0]
    key = "parse" if "parse" in ok[0] else "load"
    return min(ok, key=lambda r: r[key])


def measure(name: str, case: dict, repeat: int, with_xtrack: bool = True) -> dict:
    """Best of ``repeat`` fresh processes of each code; the codes take turns (madcrab
    parse, madcrab load, MAD-X, xtrack, then again), so that a change of the machine's
    load during the run reaches them alike."""
    cwd = str(CORPUS / case["dir"])
    files = [str(Path(cwd) / f) for f in case["files"] + case["post"]]
    script = _script(case)
    codes = {"parse": MADCRAB_PARSE.format(root=str(ROOT), files=files),
             "load": MADCRAB_LOAD.format(root=str(ROOT), cwd=cwd, script=script,
                                         sequence=case["sequence"]),
             "madx": MADX.format(cwd=cwd, script=script, sequence=case["sequence"])}
    codes["first"] = codes["load"]
    if with_xtrack:
        codes["xtrack"] = XTRACK.format(cwd=cwd, files=files)
    envs = {"first": dict(_ENV, MADCRAB_KEEP_COMPILED="0")}
    _run(codes["load"])  # what the front end compiles, kept for the measured loads
    runs: dict[str, list[dict]] = {key: [] for key in codes}
    for _ in range(repeat):
        for key, code in codes.items():
            runs[key].append(_run(code, env=envs.get(key)))
    out = {"name": name, **{key: _best(r) for key, r in runs.items()}}
    if not with_xtrack:
        out["xtrack"] = {"error": "not run (--no-xtrack)"}
    out["mb"] = sum(Path(f).stat().st_size for f in files) / 1e6
    return out


def _cell(result: dict, key: str) -> str:
    if "error" in result:
        return "n/a"
    return f"{result[key]:.2f}"


def _ratio(a: dict, ka: str, b: dict, kb: str) -> str:
    if "error" in a or "error" in b or not b.get(kb):
        return "-"
    return f"{a[ka] / b[kb]:.2f}x"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=1, help="best of N fresh processes")
    ap.add_argument("--only", help="one case name (substring)")
    ap.add_argument("--no-xtrack", action="store_true",
                    help="skip xtrack's loader (20-30 s per process for the LHC)")
    ap.add_argument("--source", action="store_true",
                    help="every module compiled from source in every process")
    args = ap.parse_args(argv)
    if args.source:
        _ENV["PYTHONPYCACHEPREFIX"] = tempfile.mkdtemp(prefix="madcrab-no-bytecode-")
    else:
        compile_package()
    rows = []
    for name, case in CASES.items():
        if args.only and args.only.lower() not in name.lower():
            continue
        rows.append(measure(name, case, args.repeat, not args.no_xtrack))
    try:
        load_avg = "load average {:.2f} {:.2f} {:.2f}".format(*os.getloadavg())
    except OSError:  # pragma: no cover
        load_avg = ""
    print(f"Cold load times, wall-clock seconds, best of {args.repeat} fresh process(es);"
          f" {os.cpu_count()} cores, {load_avg}; modules "
          + ("compiled from source in each process" if args.source else "from bytecode"))
    head = (f"{'lattice':<11} {'MB':>4} | {'parse':>6} {'load':>6} {'first':>6} | "
            f"{'MAD-X':>6} {'(start)':>7} | {'xtrack':>6} | {'parse/MADX':>10} "
            f"{'load/MADX':>9} {'first/MADX':>10} {'xtrack/MADX':>11}")
    print(head)
    print("-" * len(head))
    for r in rows:
        print(f"{r['name']:<11} {r['mb']:4.1f} | {_cell(r['parse'], 'parse'):>6} "
              f"{_cell(r['load'], 'load'):>6} {_cell(r['first'], 'load'):>6} | "
              f"{_cell(r['madx'], 'load'):>6} "
              f"{_cell(r['madx'], 'start'):>7} | {_cell(r['xtrack'], 'load'):>6} | "
              f"{_ratio(r['parse'], 'parse', r['madx'], 'load'):>10} "
              f"{_ratio(r['load'], 'load', r['madx'], 'load'):>9} "
              f"{_ratio(r['first'], 'load', r['madx'], 'load'):>10} "
              f"{_ratio(r['xtrack'], 'load', r['madx'], 'load'):>11}")
    print()
    print("parse = madcrab front end (parse_file of every file); load = madcrab.loads of "
          "the recipe (n/a: interpreter not available or failed), with the front end's "
          "compilations kept by an earlier process; first = the same with nothing kept "
          "(the first load after an installation); MAD-X = call + beam + use in a fresh "
          "cpymad process, (start) = Madx() itself; xtrack = xtrack.load.")
    phased = [r for r in rows if "phases" in r["load"]]
    if phased:
        names = ["reader", "grammar", "front", "interpreter", "use", "collector"]
        print("\nWhere madcrab's load goes (its best run; timers around the functions):")
        print(f"{'lattice':<11} | " + " ".join(f"{n:>11}" for n in names))
        for r in phased:
            ph = r["load"]["phases"]
            print(f"{r['name']:<11} | " + " ".join(f"{ph[n]:11.3f}" for n in names))
        print("reader = importing the reader (madcrab.madx, lark); grammar = its LALR "
              "tables; front = the front end (parse) of every file; interpreter = "
              "running the statements; use = USE (the expanded lattice); collector = "
              "the collector's one full pass at the end.")
    for r in rows:
        p = r["parse"]
        if "error" not in p:
            print(f"  {r['name']}: {p['statements']} statements; madcrab import "
                  f"{p['imp']:.2f} s, grammar build {p['build']:.2f} s (not in 'parse')")
        for key in ("parse", "load", "first", "madx", "xtrack"):
            if "error" in r[key]:
                print(f"  {r['name']} {key}: not available ({r[key]['error']})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
