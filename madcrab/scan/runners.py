"""What one scan point runs: ``check``, ``track`` or ``weakstrong``.

Each runner takes the scan's :class:`~madcrab.scan.spec.ScanSpec` and one point, and
returns one flat row (a ``dict`` of numbers, strings and booleans). A point's inputs are
split by the runner: names the runner knows (:attr:`Runner.params`) are run parameters,
every other name must be a variable of the lattice, set on the point's own copy of the
lattice (deferred expressions re-evaluated) before the run.
"""

from __future__ import annotations

import copy
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass

from ..errors import MadcrabError
from ..lattice import Lattice
from ..madx.interpreter import load

#: one loaded lattice per (files, sequence) in each worker process; points copy it
_LATTICES: dict[tuple, Lattice] = {}


def base_lattice(files: tuple[str, ...], sequence: str | None) -> Lattice:
    """The lattice of ``files`` as loaded once in this process (do not modify it)."""
    key = (files, sequence)
    lat = _LATTICES.get(key)
    if lat is None:
        lat = load(list(files), sequence=sequence)
        _LATTICES.clear()  # one base per process is enough; keep memory flat
        _LATTICES[key] = lat
    return lat


def point_lattice(files: tuple[str, ...], sequence: str | None,
                  variables: Mapping[str, object]) -> Lattice:
    """A private copy of the base lattice with ``variables`` set (MAD-X names)."""
    lat = copy.deepcopy(base_lattice(files, sequence))
    for name, value in variables.items():
        key = name.lower()
        if key not in lat.vars:
            raise MadcrabError(
                f"scan input {name!r} is neither a parameter of this run nor a variable "
                f"of the lattice {lat.name!r}")
        lat.vars[key] = value
    return lat


def _slug(name: str) -> str:
    return re.sub(r"[^0-9a-z]+", "_", name.lower()).strip("_")


@dataclass(frozen=True)
class Runner:
    """A kind of scan run: its parameter names and the function that runs one point.

    ``run(files, sequence, variables, params, seed) -> dict``."""

    name: str
    params: frozenset[str]
    run: Callable[..., dict]
    uses_seed: bool


# --------------------------------------------------------------------------- check
CHECK_PARAMS = frozenset({"ip", "crab_before", "crab_after", "theta_c", "sigma_x", "orbit",
                          "sigma_z", "sigma_delta", "xi_x", "xi_y", "factor"})


def run_check(files, sequence, variables, params, seed) -> dict:
    """``check_ir`` on the point's lattice: the verdict, and per criterion its value,
    limit, margin and verdict (columns ``<criterion>__value`` ...)."""
    lat = point_lattice(files, sequence, variables)
    from ..ir import check_ir  # the IR layer (docs/architecture.md: not the face)

    report = check_ir(lat, **params)
    d = report.to_dict()
    row: dict[str, object] = {"passed": bool(report.passed)}
    n_fail = 0
    for c in d.get("criteria", []):
        key = _slug(str(c["name"]))
        for field in ("value", "limit", "margin"):
            v = c.get(field)
            row[f"{key}__{field}"] = None if v is None else float(v)
        row[f"{key}__verdict"] = str(c.get("verdict"))
        n_fail += str(c.get("verdict")).upper() == "FAIL"
    row["n_failed"] = n_fail
    for name in ("theta_c", "nu_x", "nu_z", "k_eta", "k_zeta"):
        q = d.get(name)
        if isinstance(q, Mapping) and isinstance(q.get("value"), (int, float)):
            row[name] = float(q["value"])
    return row


# --------------------------------------------------------------------------- track
TRACK_PARAMS = frozenset({"particles", "turns", "mode", "emit_x", "emit_y", "sigma_z",
                          "sigma_delta", "at", "seed"})


def _equilibrium(monitor, columns: tuple[str, ...]) -> dict:
    """Averages over the last 1000 turns, or the last half of a shorter run (the
    paper's equilibrium sizes are averaged over the last 1000 turns)."""
    n = len(monitor)
    tail = monitor.iloc[-min(1000, max(1, n // 2)):]
    return {f"{c}_eq": float(tail[c].mean()) for c in columns if c in tail}


def run_track(files, sequence, variables, params, seed) -> dict:
    """Track a matched beam (no beam-beam); equilibrium sizes of the last turns."""
    from ..tracking import Tracker, matched_beam

    lat = point_lattice(files, sequence, variables)
    p = dict(params)
    n = int(p.pop("particles", 1000))
    turns = int(p.pop("turns", 100))
    mode = str(p.pop("mode", "segments"))
    p.pop("seed", None)
    beam = matched_beam(lat, n, seed=seed, **p)
    mon = Tracker(lat, mode=mode).track(beam, turns)
    row = _equilibrium(mon, ("sigma_x", "sigma_y", "sigma_z", "sigma_delta"))
    row["alive"] = int(mon["n_alive"].iloc[-1]) if "n_alive" in mon else n
    return row


# --------------------------------------------------------------------------- weakstrong
WEAKSTRONG_PARAMS = frozenset({"case", "particles", "turns", "seed", "n_slices"})


def run_weakstrong(files, sequence, variables, params, seed) -> dict:
    """One weak-strong run of a case file (``case``, see :mod:`madcrab.beambeam.case`)
    with the point's lattice variables set (and ``table.key`` inputs as case-file
    settings); its summary's equilibrium sizes [m] and luminosity [m^-2 s^-1]."""
    from ..beambeam.case import read_case
    from ..beambeam.case import run as run_case

    p = dict(params)
    path = p.pop("case", None)
    if path is None:
        raise MadcrabError("a weakstrong scan needs a 'case' (a case TOML file)")
    p.pop("seed", None)
    case = read_case(path)
    # one core per point: a scan runs one single-threaded point per worker (the compiled
    # crossing would start a thread per core in every worker); ``tracking.threads`` as
    # an input overrides it. The results do not depend on the thread count.
    case.setdefault("tracking", {}).setdefault("threads", 1)
    for key, value in variables.items():
        table, dot, sub = key.partition(".")
        if dot:  # a case-file setting, e.g. lattice.file = "crab_ir_phase.seq"
            case.setdefault(table, {})[sub] = value
        else:  # a MAD-X variable of the case's lattice
            case["lattice"].setdefault("vars", {})[key.lower()] = float(value)
    if "n_slices" in p:
        case["strong"]["n_slices"] = int(p.pop("n_slices"))
    _, summary = run_case(case, particles=int(p.pop("particles", 1000)),
                          turns=int(p.pop("turns", 1000)), seed=seed)
    return {k: v for k, v in summary.items() if isinstance(v, (int, float, str, bool))}


RUNNERS: dict[str, Runner] = {
    "check": Runner("check", CHECK_PARAMS, run_check, uses_seed=False),
    "track": Runner("track", TRACK_PARAMS, run_track, uses_seed=True),
    "weakstrong": Runner("weakstrong", WEAKSTRONG_PARAMS, run_weakstrong, uses_seed=True),
}


def runner(name: str) -> Runner:
    """The runner called ``name``."""
    try:
        return RUNNERS[name]
    except KeyError:
        raise MadcrabError(f"unknown scan run {name!r}; choose one of "
                           f"{', '.join(sorted(RUNNERS))}") from None
