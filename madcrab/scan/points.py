"""Scan points: a grid (Cartesian product) or an explicit table, each with a stable id.

A point is a plain ``dict`` of input names to values. Its id hashes the run kind, the
base (the lattice files' contents and the fixed parameters) and the point's own inputs,
so a rerun of the same scan finds the points it already finished, and a scan whose base
changed does not mistake old results for new ones.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import zlib
from collections.abc import Mapping, Sequence

import numpy as np
import pandas as pd

from ..errors import MadcrabError


def _plain(value: object) -> object:
    """A JSON-able, hash-stable form of one input value."""
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (np.floating,)):
        return float(value)
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, float) and not math.isfinite(value):
        raise MadcrabError(f"scan input {value!r} is not a finite number")
    if isinstance(value, (str, int, float, bool)) or value is None:
        return value
    raise MadcrabError(f"scan input {value!r} ({type(value).__name__}) is not a number, "
                       "a string or a boolean")


def grid_points(grid: Mapping[str, Sequence] | pd.DataFrame) -> list[dict]:
    """The points of a scan, in order.

    Parameters
    ----------
    grid : mapping or DataFrame
        ``{name: [values...]}``: the Cartesian product of the lists, the last name
        varying fastest (a scalar counts as a one-value list); a DataFrame or a list of
        dicts: one point per row, as given.
    """
    if isinstance(grid, pd.DataFrame):
        rows = grid.to_dict(orient="records")
    elif isinstance(grid, Mapping):
        names = [str(k) for k in grid]
        axes = []
        for k in grid:
            v = grid[k]
            values = list(v) if isinstance(v, (list, tuple, np.ndarray, range)) else [v]
            if not values:
                raise MadcrabError(f"scan grid: {k!r} has no values")
            axes.append(values)
        rows = [dict(zip(names, combo, strict=True)) for combo in itertools.product(*axes)]
    elif isinstance(grid, Sequence) and all(isinstance(r, Mapping) for r in grid):
        rows = [dict(r) for r in grid]
    else:
        raise MadcrabError("scan grid must be a mapping of names to lists of values, a "
                           f"DataFrame or a list of dicts, not {type(grid).__name__}")
    points = [{str(k): _plain(v) for k, v in r.items()} for r in rows]
    if not points:
        raise MadcrabError("scan grid has no points")
    return points


def canonical(obj: object) -> str:
    """Canonical JSON text of ``obj`` (sorted keys), the input of every hash here."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), default=str)


def point_id(base_key: str, run: str, point: Mapping[str, object]) -> str:
    """Stable id of one point: 16 hex digits of SHA-256 over run, base and inputs."""
    text = canonical({"run": run, "base": base_key, "point": dict(point)})
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def point_seed(base_seed: int, pid: str) -> int:
    """The default seed of a point: fixed by the scan's seed and the point's id (not by
    the order or the worker that runs it), so a cluster run and a serial run agree."""
    return (int(base_seed) * 1_000_003 + zlib.crc32(pid.encode())) % (2**31 - 1)
