"""Differential test of the MAD-X reader: random programs, run by MAD-X and by madcrab.

Oracle: live MAD-X 5.09 (cpymad). ``madx_programs.Generator`` writes small random
programs (see its docstring for the constructs); each is written to a file and CALLed by
one MAD-X process (every program has its own name prefix, so programs do not interfere),
and read by madcrab's interpreter. Compared: every variable the program defines, every
attribute it sets on its elements (to 1e-12 relative), and the expanded sequence or line
(names without implicit drifts and ``$start``/``$end``, ``s`` at the exit and ``l`` from
MAD-X's TWISS, to 1e-9 m). A program MAD-X rejects (the process stops) is not counted.

The quick subset runs ``QUICK_N`` programs; the slow test ``DEFAULT_N`` (a few hundred),
or ``MADCRAB_DIFF_N`` of them (``MADCRAB_DIFF_N=2000``, optionally ``MADCRAB_DIFF_SEED``).
"""

from __future__ import annotations

import math
import os
import warnings

import pytest
from madx_programs import Generator

from madcrab.errors import MadxError, MadxWarning
from madcrab.madx.interpreter import Interpreter

cpymad = pytest.importorskip("cpymad.madx")

QUICK_N = 40
DEFAULT_N = 300


def _close(a: float, b: float, rel: float = 1e-12, abs_: float = 1e-12) -> bool:
    if a == b or (math.isnan(a) and math.isnan(b)):  # also inf == inf
        return True
    return abs(a - b) <= abs_ + rel * max(abs(a), abs(b))


def _skip(name: str) -> bool:
    return name.startswith("drift_") or "$" in name


class MadxRunner:
    """One MAD-X process running program files one after the other."""

    def __init__(self):
        self.m = None

    def start(self):
        self.m = cpymad.Madx(stdout=False)
        self.m.command.beam()

    def run(self, path: str, prog) -> dict | None:
        if self.m is None:
            self.start()
        m = self.m
        try:
            m.call(file=path)
            out = {"vars": {v: m.globals[v] for v in prog.variables if v in m.globals},
                   "elements": {}}
            for e, attrs in prog.elements.items():
                el = m.elements[e]
                out["elements"][e] = {a: el[a] for a in attrs}
            m.use(sequence=prog.expand)
            tw = m.twiss(betx=1, bety=1)
            out["rows"] = [(n.split(":")[0], s, ln) for n, s, ln in
                           zip(tw.name, tw.s, tw.l, strict=True) if not _skip(n.split(":")[0])]
            return out
        except Exception:  # MAD-X stopped: the program is rejected; start afresh
            try:
                m.quit()
            except Exception:
                pass
            self.m = None
            return None


def madcrab_result(path: str, prog, cwd) -> dict:
    interp = Interpreter(cwd=cwd)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MadxWarning)
        interp.run_file(path)
        out = {"vars": {v: interp.ev.lookup(v) for v in prog.variables
                        if interp.ev.is_defined(v)}, "elements": {}}
        for e, attrs in prog.elements.items():
            out["elements"][e] = {a: interp.attr_value(e, a, None) for a in attrs}
        tab = interp.lattice(prog.expand).table()
    out["rows"] = [(n, s, ln) for n, s, ln in zip(tab["name"], tab["s"], tab["l"], strict=True)
                   if not _skip(n)]
    return out


def compare(want: dict, got: dict) -> list[str]:
    """Differences between MAD-X's result ``want`` and madcrab's ``got``."""
    diff = []
    for v, x in want["vars"].items():
        if v not in got["vars"]:
            # MAD-X enters every name an expression reads into its variables at 0;
            # madcrab reads such a name as 0 without defining it
            if x != 0.0:
                diff.append(f"variable {v}: MAD-X {x}, madcrab undefined")
        elif not _close(float(got["vars"][v]), float(x)):
            diff.append(f"variable {v}: MAD-X {x}, madcrab {got['vars'][v]}")
    for v in got["vars"]:
        if v not in want["vars"]:
            diff.append(f"variable {v}: madcrab defines it, MAD-X does not")
    for e, attrs in want["elements"].items():
        for a, x in attrs.items():
            y = got["elements"][e][a]
            if not _close(float(y), float(x)):
                diff.append(f"{e}->{a}: MAD-X {x}, madcrab {y}")
    names_w = [r[0] for r in want["rows"]]
    names_g = [r[0] for r in got["rows"]]
    if names_w != names_g:
        diff.append(f"expanded names: MAD-X {names_w}, madcrab {names_g}")
    else:
        for (n, s1, l1), (_, s2, l2) in zip(want["rows"], got["rows"], strict=True):
            if not (_close(s1, s2, 0, 1e-9) and _close(l1, l2, 0, 1e-9)):
                diff.append(f"{n}: MAD-X s={s1} l={l1}, madcrab s={s2} l={l2}")
    return diff


def run_programs(n: int, seed: int, folder) -> tuple[int, int, list]:
    """Run ``n`` generated programs; return (compared, rejected by MAD-X, failures)."""
    gen = Generator(seed)
    runner = MadxRunner()
    compared = rejected = 0
    failures = []
    for i in range(n):
        prog = gen.program(i)
        path = folder / f"p{i}.madx"
        path.write_text(prog.text)
        want = runner.run(str(path), prog)
        if want is None:
            rejected += 1
            continue
        compared += 1
        try:
            got = madcrab_result(str(path), prog, folder)
        except MadxError as err:
            failures.append((i, [f"madcrab refused what MAD-X read: {err}"], prog.text))
            continue
        d = compare(want, got)
        if d:
            failures.append((i, d, prog.text))
    if runner.m is not None:
        runner.m.quit()
    return compared, rejected, failures


def check_programs(n: int, seed: int, folder) -> None:
    compared, rejected, failures = run_programs(n, seed, folder)
    print(f"{compared} programs compared, {rejected} rejected by MAD-X, "
          f"{len(failures)} disagreements")
    assert compared >= 0.8 * n, f"MAD-X rejected {rejected} of {n} programs"
    for i, d, _ in failures:
        print(f"program {i}: " + "; ".join(d[:3]))
    if failures:
        i, d, text = failures[0]
        pytest.fail(f"{len(failures)} of {compared} programs disagree; first: program {i}:\n"
                    + "\n".join(d[:5]) + "\n--- program ---\n" + text)


def test_random_programs_quick(tmp_path):
    check_programs(QUICK_N, 7, tmp_path)


@pytest.mark.slow
def test_random_programs_agree_with_madx(tmp_path):
    check_programs(int(os.environ.get("MADCRAB_DIFF_N", DEFAULT_N)),
                   int(os.environ.get("MADCRAB_DIFF_SEED", 2024)), tmp_path)
