"""Mutation testing of the modules whose mistakes give wrong numbers or wrong verdicts.

A small AST mutator (no dependency): each *mutant* is the module with ONE small change,
the kind a tired physicist makes. For every module the script applies one mutant at a
time to a scratch copy of the repository, runs a fast subset of the tests that guard the
module (``pytest -x -q -m "not slow" FILES``, with a timeout per mutant) and counts the
mutant *killed* when the tests fail (or time out), *survived* when they pass. It prints the
score per module and lists the survivors (``file:line  mutation``) so that each can be
killed by a test with an independent oracle or an exact property, or named equivalent.

Mutation operators:

- comparisons ``<`` <-> ``<=``, ``>`` <-> ``>=``, ``==`` <-> ``!=``, ``is`` <-> ``is not``,
  ``in`` <-> ``not in``;
- arithmetic ``+`` <-> ``-``, ``*`` <-> ``/`` (also in ``+=`` ...), ``**`` -> ``*``;
- ``and`` <-> ``or``; unary minus dropped; ``not`` dropped;
- numeric constants ``c`` -> ``c + 1`` and ``c`` -> ``0``;
- ``min`` <-> ``max``, ``abs(x)`` -> ``x``;
- ``return x`` -> ``return 0``.

Docstrings, the text of exceptions and warnings (``raise ...``, ``warnings.warn(...)``),
f-strings and type annotations are not mutated: a mistake there gives no wrong number.

Not part of the test suite (it runs the tests hundreds of times). The machine may be
shared: sample the mutants and run it with ``nice``::

    nice python benchmarks/mutation.py --max-per-module 30 --seed 1
    nice python benchmarks/mutation.py --only symplectic --list   # the sites, no run

A mutant that survives is either a gap in the tests or *equivalent* (it computes the same
thing, e.g. ``x < 0`` -> ``x <= 0`` where ``x == 0`` gives the same result both ways).
The equivalent ones are named, with the reason, in :data:`EQUIVALENT`; the script prints
a second score without them. Each mutant's line ends with ``[#index.variant]``, so that
``--recheck LOG`` (after new tests) runs exactly the mutants that survived in LOG::

    nice python benchmarks/mutation.py --only ir --max-per-module 25 --seed 1 > run.log
    nice python benchmarks/mutation.py --only ir --recheck run.log
    nice python benchmarks/mutation.py --planted     # the issue's planted mistakes
"""

from __future__ import annotations

import argparse
import ast
import atexit
import os
import random
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
#: where the unmutated sources are read: a snapshot taken when the run starts, so that
#: editing the worktree during a run cannot shift the mutants (``--list``: the worktree)
SOURCE = [ROOT]


def _snapshot() -> None:
    snap = Path(tempfile.mkdtemp(prefix="madcrab-mutants-src-"))
    shutil.copytree(ROOT / "madcrab", snap / "madcrab",
                    ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    atexit.register(shutil.rmtree, snap, True)
    SOURCE[0] = snap

#: Modules under test and the fast tests that guard them (paths relative to the repo).
#: ``functions``: if set, only code inside functions whose name is listed is mutated.
TARGETS: dict[str, dict] = {
    "evaluator": {
        "files": ["madcrab/madx/evaluator.py"],
        # the expression tests with oracles that need no MAD-X session (the MAD-X
        # comparisons of test_load.py take minutes per mutant on a shared machine)
        "tests": ["tests/test_mutants_evaluator.py", "tests/test_bad_input.py"],
    },
    "dispersion": {
        "files": ["madcrab/optics/dispersion.py", "madcrab/optics/lattice_dispersion.py"],
        "tests": ["tests/test_dispersion_math.py", "tests/test_dispersion_paper.py",
                  "tests/test_mutants_optics.py"],
    },
    "twiss": {
        "files": ["madcrab/optics/twiss.py"],
        "tests": ["tests/test_twiss.py", "tests/test_mutants_optics.py",
                  # MAD-X on the model rings (the corpus ones take minutes)
                  "tests/test_twiss_vs_madx.py::test_tunes_and_chromaticity_vs_live_madx"
                  "[fodo_ring]",
                  "tests/test_twiss_vs_madx.py::test_coupled_ring_edwards_teng_vs_live_madx",
                  "tests/test_twiss_vs_madx.py::"
                  "test_low_energy_asymmetric_ring_tunes_chromaticity_vs_live_madx",
                  # strength columns, centre=True, rmatrix against MAD-X (PSB; quick)
                  "tests/test_tfs_columns_vs_madx.py"],
    },
    "normal_modes": {
        "files": ["madcrab/optics/normal_modes.py"],
        "tests": ["tests/test_twiss.py", "tests/test_dispersion_math.py",
                  "tests/test_mutants_optics.py"],
    },
    "elements": {
        "files": ["madcrab/elements/_core.py", "madcrab/elements/drift.py",
                  "madcrab/elements/magnets.py", "madcrab/elements/bends.py",
                  "madcrab/elements/_bend2.py", "madcrab/elements/rf.py",
                  "madcrab/elements/kickers.py", "madcrab/elements/special.py"],
        "tests": ["tests/test_elements.py", "tests/test_crab_kick.py",
                  "tests/test_element_maps_vs_madx.py"],
        # the element *map and kick* code, not attribute bookkeeping
        "skip_functions": {"__init__", "__repr__", "accepts", "set", "params", "register",
                           "element_class", "get", "_param_key", "as_float"},
    },
    "symplectic": {
        "files": ["madcrab/symplectic.py"],
        "tests": ["tests/test_symplectic.py", "tests/test_dispersion_math.py"],
    },
    "ir": {  # the IR check and its criteria (the verdicts)
        "files": ["madcrab/ir/check.py", "madcrab/ir/criteria.py"],
        "tests": ["tests/test_check.py", "tests/test_criteria.py"],
    },
}

#: The planted mistakes of the mutation-testing issue that these tests must catch:
#: ``(name, file, exact text, replacement, tests)``. ``--planted`` plants each in the
#: scratch copy and runs the tests (``pytest -x -q -m "not slow"``).
PLANTED = [
    ("det(E) dropped from coupled betx", "madcrab/optics/twiss.py",
     "out[f\"bet{plane}\"] = (tb * tb + blk[:, 0, 1] ** 2) / (dete * bet0)",
     "out[f\"bet{plane}\"] = (tb * tb + blk[:, 0, 1] ** 2) / bet0",
     ["tests/test_mutants_optics.py", "tests/test_twiss.py"]),
    ("symplecticity_error returns 0", "madcrab/symplectic.py",
     "return float(np.max(err / scale))", "return 0.0",
     ["tests/test_symplectic.py"]),
    ("crab-cavity closed-form sign", "madcrab/optics/dispersion.py",
     "zeta2 = np.einsum(\"...ij,...j->...i\", rc, zeta1) + c - (num / den)[..., None] * eta2",
     "zeta2 = np.einsum(\"...ij,...j->...i\", rc, zeta1) + c + (num / den)[..., None] * eta2",
     ["tests/test_dispersion_math.py", "tests/test_dispersion_paper.py"]),
    ("crab kick strength without beta0", "madcrab/elements/rf.py",
     "return 2.0 * math.pi * self.freq_mhz(beam) * 1e6 / (beam.beta * CLIGHT)",
     "return 2.0 * math.pi * self.freq_mhz(beam) * 1e6 / CLIGHT",
     ["tests/test_crab_kick.py", "tests/test_elements.py"]),
    ("closure takes min instead of max over the two sides", "madcrab/ir/check.py",
     "max(abs(abs(zb_x) - x.theta), abs(after_sign * za_x - x.theta))",
     "min(abs(abs(zb_x) - x.theta), abs(after_sign * za_x - x.theta))",
     ["tests/test_check.py"]),
    ("leakage product order fold_b @ fold_a", "madcrab/ir/check.py",
     "lz, le = propagate_dispersion(fold_a @ fold_b, zero, zero)",
     "lz, le = propagate_dispersion(fold_b @ fold_a, zero, zero)",
     ["tests/test_check.py"]),
    ("sin(mu_bar) in the beam-beam bound of Eq. (80)", "madcrab/ir/criteria.py",
     "return factor * sigma_x * abs(math.cos(mu_num) - math.cos(mu_z)) / (beta_star * sigma_z * s)",
     "return factor * sigma_x * abs(math.cos(mu_num) - math.cos(mu_z)) / (beta_star * sigma_z"
     " * abs(math.sin(mu_num)))",
     ["tests/test_criteria.py", "tests/test_check.py"]),
    ("sin(mu_bar) in the allowed phase error (Eq. (80) numerical form)",
     "madcrab/ir/criteria.py",
     "/ (sigma_z * abs(theta_c) * s))",
     "/ (sigma_z * abs(theta_c) * abs(math.sin(mu_num))))",
     ["tests/test_criteria.py", "tests/test_check.py"]),
    ("<= evaluated as < in MAD-X expressions", "madcrab/madx/evaluator.py",
     "\"<=\": lambda a, b: a <= b", "\"<=\": lambda a, b: a < b",
     ["tests/test_mutants_evaluator.py", "tests/test_grammar.py", "tests/test_load.py"]),
]

#: Mutants named *equivalent* (they compute the same numbers and verdicts for every
#: input that can reach them): ``(file, text of the mutant's source, why)`` (``"line:
#: text"``: every mutant of the source line holding ``text``). The
#: script still runs them; a survivor that matches is reported as equivalent and left
#: out of the second score it prints.
EQUIVALENT = [
    ("madcrab/optics/dispersion.py", "rbar[4:7, 4:6]",
     "a slice stop past the end of a 6x6 array: numpy clips 4:7 to 4:6"),
    ("madcrab/optics/dispersion.py", "rbar[4:6, 4:7]",
     "a slice stop past the end of a 6x6 array: numpy clips 4:7 to 4:6"),
    ("madcrab/ir/check.py", "beta: float = 1.0",
     "a dataclass default never used: every Cavity is built with all its fields"),
    ("madcrab/ir/check.py", "alfa: float = 1.0",
     "a dataclass default never used: every Cavity is built with all its fields"),
    ("madcrab/ir/check.py", "psi: float = 1.0",
     "a dataclass default never used: every Cavity is built with all its fields"),
    ("madcrab/ir/check.py", "d: float = 1.0",
     "a dataclass default never used: every Cavity is built with all its fields"),
    ("madcrab/ir/check.py", "dp: float = 1.0",
     "a dataclass default never used: every Cavity is built with all its fields"),
    ("madcrab/ir/check.py", "abs(c.d) >= 1e-06",
     "differs only at |d| = 1e-6 exactly, and only in the text of a note"),
    ("madcrab/ir/check.py", "abs(c.dp) >= 1e-06",
     "differs only at |d'| = 1e-6 exactly, and only in the text of a note"),
    ("madcrab/elements/special.py", "(1 - u / 72)",
     "the u^4 term of ELSEPARATOR's sinh(E l)/E series: below the switch |E l| = 0.05 it "
     "moves the sum by at most 2 u^4/362880 = 2e-16 relative, under double precision"),
    ("madcrab/elements/_bend2.py", "line:h_b = ",
     "tmsect's hx enters only T566 (z, delta, delta), which no map or kick of madcrab "
     "uses: the feed-down takes T[i, j, k] with k < 4, the off-momentum map t116..t226"),
    ("madcrab/elements/_bend2.py", "line:h_s = ",
     "the series of tmsect's hx: as above, only T566, unused"),
    ("madcrab/optics/lattice_dispersion.py", "np.mod(co.tunes[2], 2.0)",
     "the closed-orbit tunes are fractional, in [0, 1): mod 2 is mod 1 there"),
    ("madcrab/optics/dispersion.py", "if blk[0, 1] <= 0:",
     "a stable symplectic 2x2 block has b12 != 0 (b12 = 0 gives b11 b22 = 1, so |trace/2| "
     ">= 1); the x and z blocks are checked stable just above"),
    ("madcrab/elements/magnets.py", "line:ones = np.ones_like(P * 1.0) * np.ones(n)",
     "a product or quotient with arrays of ones (only the broadcast shape is wanted)"),
    ("madcrab/optics/twiss.py", "np.any(cum[-1][0:2, 3:4])",
     "for a symplectic map one zero x-y block forces the other to zero (A^T J B = 0 with "
     "A invertible), so 'coupled' = any(B) or any(C) = any(B[:, 1]) or any(C)"),
    ("madcrab/optics/twiss.py", "np.any(cum[-1][3:4, 0:2])",
     "as above with the blocks exchanged: any(B) or any(C[1]) = any(B) or any(C)"),
]

_CMP = {ast.Lt: ast.LtE, ast.LtE: ast.Lt, ast.Gt: ast.GtE, ast.GtE: ast.Gt,
        ast.Eq: ast.NotEq, ast.NotEq: ast.Eq, ast.Is: ast.IsNot, ast.IsNot: ast.Is,
        ast.In: ast.NotIn, ast.NotIn: ast.In}
_BIN = {ast.Add: ast.Sub, ast.Sub: ast.Add, ast.Mult: ast.Div, ast.Div: ast.Mult,
        ast.Pow: ast.Mult}
_SYM = {ast.Lt: "<", ast.LtE: "<=", ast.Gt: ">", ast.GtE: ">=", ast.Eq: "==",
        ast.NotEq: "!=", ast.Is: "is", ast.IsNot: "is not", ast.In: "in",
        ast.NotIn: "not in", ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/",
        ast.Pow: "**", ast.And: "and", ast.Or: "or"}


@dataclass(frozen=True)
class Site:
    """One mutation: the ``index``-th node visited in ``path``, with ``variant``."""

    path: str
    line: int
    index: int
    variant: int
    what: str

    def label(self) -> str:
        return f"{self.path}:{self.line}  {self.what}"


def _quiet_nodes(tree: ast.AST) -> set[int]:
    """ids of nodes whose mutation gives no wrong number: docstrings, annotations,
    f-strings, the arguments of ``raise`` and ``warnings.warn``."""
    quiet: set[int] = set()

    def mark(node: ast.AST | None) -> None:
        if node is not None:
            quiet.update(id(n) for n in ast.walk(node))

    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.FunctionDef, ast.AsyncFunctionDef,
                             ast.ClassDef)):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value,
                                                                     ast.Constant):
                mark(body[0])
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            mark(node.returns)
            for a in node.args.args + node.args.kwonlyargs + node.args.posonlyargs:
                mark(a.annotation)
        if isinstance(node, ast.AnnAssign):
            mark(node.annotation)
        if isinstance(node, (ast.Raise, ast.JoinedStr, ast.Assert)):
            mark(node)
        if (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
                and node.func.attr == "warn"):
            mark(node)
    return quiet


def _skipped_functions(tree: ast.AST, names: set[str]) -> set[int]:
    out: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and node.name in names:
            out.update(id(n) for n in ast.walk(node))
    return out


def _variants(node: ast.AST) -> list[str]:
    """Descriptions of the mutations possible at ``node`` (in a fixed order)."""
    if isinstance(node, ast.Compare) and len(node.ops) == 1 and type(node.ops[0]) in _CMP:
        op = type(node.ops[0])
        return [f"{_SYM[op]} -> {_SYM[_CMP[op]]}"]
    if isinstance(node, (ast.BinOp, ast.AugAssign)) and type(node.op) in _BIN:
        op = type(node.op)
        return [f"{_SYM[op]} -> {_SYM[_BIN[op]]}"]
    if isinstance(node, ast.BoolOp):
        return ["and -> or" if isinstance(node.op, ast.And) else "or -> and"]
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.Not)):
        return ["unary - dropped" if isinstance(node.op, ast.USub) else "not dropped"]
    if (isinstance(node, ast.Constant) and isinstance(node.value, (int, float))
            and not isinstance(node.value, bool)):
        out = [f"{node.value!r} -> {node.value + 1!r}"]
        if node.value != 0:
            out.append(f"{node.value!r} -> 0")
        return out
    if isinstance(node, ast.Call) and isinstance(node.func, ast.Name):
        if node.func.id in ("min", "max"):
            return [f"{node.func.id} -> {'max' if node.func.id == 'min' else 'min'}"]
        if node.func.id == "abs" and len(node.args) == 1:
            return ["abs(x) -> x"]
    if (isinstance(node, ast.Return) and node.value is not None
            and not (isinstance(node.value, ast.Constant) and node.value.value in (0, None))):
        return ["return x -> return 0"]
    return []


def _apply(node: ast.AST, variant: int) -> ast.AST:
    """The mutated replacement of ``node``."""
    if isinstance(node, ast.Compare):
        node.ops = [_CMP[type(node.ops[0])]()]
    elif isinstance(node, (ast.BinOp, ast.AugAssign)):
        node.op = _BIN[type(node.op)]()
    elif isinstance(node, ast.BoolOp):
        node.op = ast.Or() if isinstance(node.op, ast.And) else ast.And()
    elif isinstance(node, ast.UnaryOp):
        return node.operand
    elif isinstance(node, ast.Constant):
        node.value = node.value + 1 if variant == 0 else type(node.value)(0)
    elif isinstance(node, ast.Call) and node.func.id in ("min", "max"):
        node.func = ast.Name(id="max" if node.func.id == "min" else "min", ctx=ast.Load())
    elif isinstance(node, ast.Call):  # abs
        return node.args[0]
    elif isinstance(node, ast.Return):
        node.value = ast.Constant(value=0)
    return node


def _candidates(tree: ast.AST, skip: set[str]) -> list[ast.AST]:
    """Every mutable node of ``tree`` in a fixed (walk) order."""
    quiet = _quiet_nodes(tree) | _skipped_functions(tree, skip)
    return [n for n in ast.walk(tree) if id(n) not in quiet and _variants(n)]


def sites(path: str, skip: set[str] = frozenset()) -> list[Site]:
    tree = ast.parse((SOURCE[0] / path).read_text())
    out = []
    for index, node in enumerate(_candidates(tree, skip)):
        for variant, what in enumerate(_variants(node)):
            out.append(Site(path, node.lineno, index, variant, what))
    return out


def mutant_source(site: Site, skip: set[str] = frozenset()) -> str:
    tree = ast.parse((SOURCE[0] / site.path).read_text())
    node = _candidates(tree, skip)[site.index]

    class Swap(ast.NodeTransformer):
        def generic_visit(self, n):
            if n is node:
                return _apply(n, site.variant)
            return super().generic_visit(n)

    tree = Swap().visit(tree)
    ast.fix_missing_locations(tree)
    return ast.unparse(tree)


def _equivalent(site: Site, skip: set[str] = frozenset()) -> str:
    """The reason ``site`` is a named equivalent mutant, or ``""``."""
    src = None
    line = (SOURCE[0] / site.path).read_text().splitlines()[site.line - 1]
    for path, text, why in EQUIVALENT:
        if site.path != path:
            continue
        if text.startswith("line:"):      # any mutant on a source line with this text
            if text[5:] in line:
                return why
            continue
        src = src if src is not None else mutant_source(site, skip)
        if text in src:
            return why
    return ""


def _scratch_repo() -> Path:
    """A scratch copy of the package and tests; data and lattices are linked."""
    tmp = Path(tempfile.mkdtemp(prefix="madcrab-mutants-"))
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "data")
    shutil.copytree(ROOT / "madcrab", tmp / "madcrab", ignore=ignore)
    shutil.copytree(ROOT / "tests", tmp / "tests", ignore=ignore)
    for name in ("grammar", "lattices", "docs"):
        if (ROOT / name).exists():
            (tmp / name).symlink_to(ROOT / name)
    (tmp / "tests" / "data").symlink_to(ROOT / "tests" / "data")
    shutil.copy(ROOT / "pyproject.toml", tmp / "pyproject.toml")
    return tmp


def _pytest_args(tests: list[str]) -> list[str]:
    return ["-x", "-q", "-m", "not slow", "-p", "no:cacheprovider", "-o", "addopts=",
            "--no-header", "-W", "ignore", *tests]


def run_tests(repo: Path, tests: list[str], timeout: float) -> tuple[str, float]:
    """``("pass" | "fail" | "timeout", seconds)`` of the test subset in ``repo``, in a
    fresh interpreter."""
    env = dict(os.environ, PYTHONPATH=str(repo), PYTHONDONTWRITEBYTECODE="1",
               PYTHONHASHSEED="0")
    cmd = [sys.executable, "-m", "pytest", *_pytest_args(tests)]
    t0 = time.perf_counter()
    try:
        res = subprocess.run(cmd, cwd=repo, env=env, capture_output=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return "timeout", time.perf_counter() - t0
    return ("pass" if res.returncode == 0 else "fail"), time.perf_counter() - t0


def preload() -> None:
    """Import the heavy third-party modules once, so that each forked run only imports
    madcrab (never imported here) and the tests."""
    for name in ("numpy", "scipy.linalg", "scipy.optimize", "pandas", "lark", "pytest",
                 "hypothesis", "tfs", "matplotlib"):
        try:
            __import__(name)
        except ImportError:
            pass
    assert not any(m == "madcrab" or m.startswith("madcrab.") for m in sys.modules)


#: the test ids that failed in the last forked run (the test that caught the mutant)
FAILED: list[str] = []


def run_tests_forked(repo: Path, tests: list[str], timeout: float) -> tuple[str, float]:
    """As :func:`run_tests`, in a child forked from this (preloaded) process: the child
    imports the mutated madcrab from ``repo`` and runs pytest in-process."""
    t0 = time.perf_counter()
    failed_file = repo / ".failed-tests"
    failed_file.unlink(missing_ok=True)
    pid = os.fork()
    if pid == 0:  # the child: never returns
        try:
            os.chdir(repo)
            sys.path.insert(0, str(repo))
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, 1)
            os.dup2(devnull, 2)
            import pytest

            class _Failed:
                def pytest_runtest_logreport(self, report):
                    if report.failed:
                        with open(failed_file, "a") as fh:
                            fh.write(report.nodeid + "\n")

            rc = int(pytest.main(_pytest_args(tests), plugins=[_Failed()]))
        except BaseException:
            rc = 99
        os._exit(rc)
    while True:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            rc = os.waitstatus_to_exitcode(status)
            FAILED[:] = (failed_file.read_text().split() if failed_file.exists() else [])
            return ("pass" if rc == 0 else "fail"), time.perf_counter() - t0
        if time.perf_counter() - t0 > timeout:
            os.kill(pid, 9)
            os.waitpid(pid, 0)
            return "timeout", time.perf_counter() - t0
        time.sleep(0.05)


def run_planted(runner) -> int:
    """Plant each mistake of :data:`PLANTED` in a scratch copy; report caught or not."""
    repo = _scratch_repo()
    caught = 0
    try:
        for name, path, old, new, tests in PLANTED:
            target = repo / path
            original = target.read_text()
            if original.count(old) != 1:
                print(f"   n/a      {name}: the text to change is not in {path} (moved?)")
                continue
            target.write_text(original.replace(old, new))
            try:
                status, dt = runner(repo, [t for t in tests
                                           if (ROOT / t.split("::")[0]).exists()], 1800)
            finally:
                target.write_text(original)
            caught += status != "pass"
            by = f"caught by {FAILED[0]}" if status == "fail" and FAILED else status
            print(f"   {'caught' if status != 'pass' else 'MISSED':8s} {dt:6.1f} s  {name}  "
                  f"({path}; {by if status != 'pass' else 'tests: ' + ' '.join(tests)})",
                  flush=True)
    finally:
        shutil.rmtree(repo, ignore_errors=True)
    print(f"planted mistakes caught: {caught} / {len(PLANTED)}")
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--only", nargs="*", help="target names (default: all present)")
    ap.add_argument("--max-per-module", type=int, default=30,
                    help="mutants sampled per target (0: all)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--timeout-factor", type=float, default=3.0,
                    help="a mutant times out after this many times the clean run")
    ap.add_argument("--list", action="store_true", help="print the sampled sites, no run")
    ap.add_argument("--no-fork", action="store_true",
                    help="a fresh interpreter per mutant (slower; default: fork a "
                         "preloaded process)")
    ap.add_argument("--recheck", metavar="LOG",
                    help="run only the mutants a previous run's output LOG lists as SURVIVED")
    ap.add_argument("--planted", action="store_true",
                    help="plant the issue's mistakes (PLANTED) one at a time instead")
    args = ap.parse_args(argv)
    runner = run_tests if args.no_fork or not hasattr(os, "fork") else run_tests_forked
    if runner is run_tests_forked and not args.list and not args.planted:
        preload()

    if args.planted:
        if runner is run_tests_forked:
            preload()
        return run_planted(runner)
    if not args.list:
        _snapshot()
    rng = random.Random(args.seed)
    names = args.only or list(TARGETS)
    repo = None if args.list else _scratch_repo()
    summary = []
    try:
        for name in names:
            spec = TARGETS[name]
            files = sorted({str(p.relative_to(ROOT)) for pattern in spec["files"]
                            for p in ROOT.glob(pattern)})
            tests = [t for t in spec["tests"] if (ROOT / t.split("::")[0]).exists()]
            if not files or not tests:
                print(f"\n== {name}: not present, skipped")
                continue
            skip = spec.get("skip_functions", set())
            pool = [s for f in files for s in sites(f, skip)]
            if args.recheck:
                # "SURVIVED  12.3 s  path:line  what  [#index.variant]" (older logs have
                # no [#...]: then every site with that label is run again)
                seen = set()
                for line in Path(args.recheck).read_text().splitlines():
                    if line.strip().startswith("SURVIVED"):
                        text = line.split("s  ", 1)[1].strip()
                        label, _, tag = text.partition("  [#")
                        seen.add((label.strip(), tag.rstrip("]") or None))
                pool = [s for s in pool
                        if (s.label(), f"{s.index}.{s.variant}") in seen
                        or (s.label(), None) in seen]
            chosen = (pool if not args.max_per_module or args.max_per_module >= len(pool)
                      else rng.sample(pool, args.max_per_module))
            chosen.sort(key=lambda s: (s.path, s.line, s.index, s.variant))
            print(f"\n== {name}: {len(chosen)} of {len(pool)} mutants; tests: "
                  f"{' '.join(tests)}", flush=True)
            if args.list:
                for s in chosen:
                    print("  ", s.label())
                continue
            status, clean = runner(repo, tests, timeout=1800)
            if status != "pass":
                print(f"   the unmutated tests do not pass ({status}): skipped")
                continue
            timeout = max(30.0, args.timeout_factor * clean)
            print(f"   clean run {clean:.1f} s; timeout per mutant {timeout:.0f} s",
                  flush=True)
            killed, survivors = 0, []
            for s in chosen:
                target = repo / s.path
                original = target.read_text()
                target.write_text(mutant_source(s, skip))
                try:
                    status, dt = runner(repo, tests, timeout)
                finally:
                    target.write_text(original)
                if status == "pass":
                    survivors.append(s)
                else:
                    killed += 1
                print(f"   {'SURVIVED' if status == 'pass' else status:8s} {dt:6.1f} s  "
                      f"{s.label()}  [#{s.index}.{s.variant}]", flush=True)
            score = killed / len(chosen) if chosen else float("nan")
            summary.append((name, killed, len(chosen), score, survivors))
    finally:
        if repo is not None:
            shutil.rmtree(repo, ignore_errors=True)

    if summary:
        print("\nmodule          killed / mutants   score")
        for name, killed, n, score, _ in summary:
            print(f"{name:15s} {killed:6d} / {n:<7d}  {100 * score:5.1f} %")
        total_k = sum(s[1] for s in summary)
        total_n = sum(s[2] for s in summary)
        print(f"{'all':15s} {total_k:6d} / {total_n:<7d}  {100 * total_k / total_n:5.1f} %")
        why_eq = {(name, s): _equivalent(s, TARGETS[name].get("skip_functions", set()))
                  for name, *_, survivors in summary for s in survivors}
        equivalent = {name: [s for s in survivors if why_eq[name, s]]
                      for name, *_, survivors in summary}
        print("\nwithout the named equivalent mutants (EQUIVALENT):")
        for name, killed, n, _, _ in summary:
            m = n - len(equivalent[name])
            print(f"{name:15s} {killed:6d} / {m:<7d}  "
                  f"{100 * killed / m if m else float('nan'):5.1f} %")
        for name, *_, survivors in summary:
            for s in survivors:
                why = why_eq[name, s]
                print(f"survivor [{name}] {s.label()}"
                      + (f"   (equivalent: {why})" if why else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
