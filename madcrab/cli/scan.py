"""``madcrab scan``: run a tolerance scan file on Dask (or in this process).

Exit status: 0 when every point ran, 1 when some point failed (its error is in the
table), 2 for bad input.
"""

from __future__ import annotations

import argparse

HELP = "run a scan file (grid of check / track / weakstrong points) on a Dask cluster"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", metavar="SCAN.toml", help="scan file (see madcrab.scan)")
    parser.add_argument("--scheduler", metavar="ADDR",
                        help="Dask scheduler address (tcp://host:8786); 'serial' runs in "
                        "this process; default: a LocalCluster on this machine's cores")
    parser.add_argument("--workers", type=int, metavar="N",
                        help="workers of the default LocalCluster (default: the cores)")
    parser.add_argument("--out", metavar="DIR",
                        help="result dataset directory (default: the file's 'out', or a "
                        "temporary directory); finished points there are not rerun")
    parser.add_argument("--quiet", action="store_true", help="no progress bar, no table")


def run(args: argparse.Namespace) -> int:
    from ..scan.config import load_scan_file
    from ..scan.engine import scan
    from ._common import print_table

    spec, points, default_out = load_scan_file(args.file)
    frame = scan(spec, points, run=spec.run, client=args.scheduler,
                 out=args.out or default_out, n_workers=args.workers,
                 progress=None if not args.quiet else False)
    if not args.quiet:
        inputs = [c for c in frame.columns if c in {k for p in points for k in p}]
        outputs = [c for c in ("passed", "n_failed", "sigma_x_eq", "sigma_y_eq",
                               "luminosity_eq", "alive") if c in frame.columns]
        print_table(frame, ["index", "status", *inputs, *outputs])
        n_bad = int((frame["status"] != "ok").sum())
        print(f"{len(frame)} points ({frame.attrs['computed']} computed now, "
              f"{n_bad} failed) in {frame.attrs['out']}")
    return 1 if (frame["status"] != "ok").any() else 0
