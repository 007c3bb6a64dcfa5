"""Scan files (TOML): what ``madcrab scan SCAN.toml`` reads.

::

    run = "check"                       # or "track", "weakstrong"
    files = ["crab_ir_dispersion.seq"]  # CALLed in order; relative to this file
    sequence = "ring"                   # optional
    seed = 0                            # optional: the scan's seed
    out = "scan_dd"                     # optional: dataset directory (relative: to the cwd)

    [params]                            # fixed run parameters and lattice variables
    theta_c = 0.0125

    [grid]                              # name = [values]: the Cartesian product
    d_cc = [0.0, 0.5, 1.0]
    dp_cc = [0.0, 0.5, 1.0]

    [[points]]                          # optional: explicit points (inputs that move
    dpsi_a = 0.0                        # together), each combined with every grid point
    dpsi_b = 0.0

``case`` values (weakstrong case files) are paths relative to the scan file too.
"""

from __future__ import annotations

import sys
from pathlib import Path

from ..errors import MadcrabError
from .engine import ScanSpec, scan
from .points import grid_points

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

_KEYS = {"run", "files", "sequence", "seed", "out", "params", "grid", "points",
         "title"}


def _resolve(value: object, folder: Path) -> object:
    if isinstance(value, list):
        return [_resolve(v, folder) for v in value]
    return str((folder / value).resolve()) if isinstance(value, str) else value


def load_scan_file(path: str | Path) -> tuple[ScanSpec, list[dict], Path | None]:
    """Read a scan file: ``(spec, points, out)``; paths resolved against its folder."""
    path = Path(path)
    try:
        doc = tomllib.loads(path.read_text())
    except OSError as exc:
        raise MadcrabError(f"cannot read scan file {str(path)!r}: {exc}") from exc
    except tomllib.TOMLDecodeError as exc:
        raise MadcrabError(f"{path}: not a valid TOML scan file: {exc}") from exc
    unknown = set(doc) - _KEYS
    if unknown:
        raise MadcrabError(f"{path}: unknown scan key(s) {sorted(unknown)}; the keys are "
                           f"{sorted(_KEYS)}")
    folder = path.resolve().parent
    files = doc.get("files")
    if not files:
        raise MadcrabError(f"{path}: 'files' (the lattice files) is missing")
    if isinstance(files, str):
        files = [files]
    grid = dict(doc.get("grid") or {})
    explicit = [dict(p) for p in doc.get("points") or []]
    if not grid and not explicit:
        raise MadcrabError(f"{path}: neither a [grid] table nor [[points]]")
    params = dict(doc.get("params") or {})
    for table in (grid, params, *explicit):
        if "case" in table:
            table["case"] = _resolve(table["case"], folder)
    rows = grid_points(grid) if grid else [{}]
    points = [{**g, **e} for g in rows for e in explicit] if explicit else rows
    spec = ScanSpec(files=tuple(str((folder / f).resolve()) for f in files),
                    run=str(doc.get("run", "check")), sequence=doc.get("sequence"),
                    params=params, seed=int(doc.get("seed", 0)))
    out = doc.get("out")
    return spec, points, Path(out) if out else None


def run_scan_file(path: str | Path, client=None, out: str | Path | None = None,
                  progress: bool | None = None):
    """Run the scan of a scan file (see :func:`madcrab.scan.scan`)."""
    spec, points, default_out = load_scan_file(path)
    return scan(spec, points, run=spec.run, client=client, out=out or default_out,
                progress=progress)
