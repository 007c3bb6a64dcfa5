"""What the weak-strong example scripts share: the size of a run from the environment,
and a store of finished points that is written after every point, so that a long
script that is stopped goes on where it stopped when run again.

Environment: ``MADCRAB_WS_PARTICLES``, ``MADCRAB_WS_TURNS`` (default 20000: five
horizontal damping times of Table EIC-CDR), ``MADCRAB_WS_SEED`` (default 1; every point
of a scan uses the same seed, so that the differences between points are not hidden by
the sampling noise), ``MADCRAB_WS_THREADS`` (threads of the beam-beam kernel; default:
numba's choice).
"""

from __future__ import annotations

import json
import os
import warnings
from collections.abc import Callable, Iterable
from pathlib import Path

from madcrab.beambeam.case import apply_settings, read_case, run

LATTICES = Path(__file__).resolve().parent.parent / "lattices"
TURNS = int(os.environ.get("MADCRAB_WS_TURNS", 20000))
SEED = int(os.environ.get("MADCRAB_WS_SEED", 1))
THREADS = os.environ.get("MADCRAB_WS_THREADS")


def particles(default: int) -> int:
    """Weak macro-particles of a run: ``MADCRAB_WS_PARTICLES`` or ``default``."""
    return int(os.environ.get("MADCRAB_WS_PARTICLES", default))


def run_case(case_file: str, settings: Iterable[str], n: int, turns: int = TURNS):
    """Run ``lattices/case_file`` with ``--set``-style ``settings``; returns
    ``(monitor, summary)`` of :func:`madcrab.beambeam.case.run`."""
    extra = [f"tracking.threads={THREADS}"] if THREADS else []
    case = apply_settings(read_case(LATTICES / case_file), [*settings, *extra])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return run(case, n, turns, seed=SEED)


def run_points(path: str | Path, points: list[dict], compute: Callable[[dict], dict],
               n: int) -> list[dict]:
    """Compute ``compute(point)`` for every point not yet in the JSON file ``path``.

    The file holds ``{"run": {...}, "points": [point | result, ...]}`` and is rewritten
    after each point; a file made with another run size (``n`` particles, turns, seed)
    is not reused. Returns the finished points in the order of ``points``."""
    path = Path(path)
    meta = {"particles": n, "turns": TURNS, "seed": SEED}
    done: list[dict] = []
    if path.exists():
        stored = json.loads(path.read_text())
        if stored.get("run") == meta:
            done = stored["points"]
    out = []
    for point in points:
        prev = next((d for d in done if all(d.get(k) == v for k, v in point.items())), None)
        if prev is None:
            prev = {**point, **compute(point)}
            done.append(prev)
            path.write_text(json.dumps({"run": meta, "points": done}, indent=2))
        print(prev, flush=True)
        out.append(prev)
    return out
