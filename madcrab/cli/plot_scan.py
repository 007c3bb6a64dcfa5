"""``madcrab plot-scan``: the paper-style figures of a finished (or partial) scan."""

from __future__ import annotations

import argparse

HELP = "plot the results of a scan directory (equilibrium sizes, verdict maps, margins)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("dir", metavar="DIR", help="scan result directory")
    parser.add_argument("--out", metavar="FILE", default=None,
                        help="figure file, .png/.pdf/.svg (default DIR/scan.png)")
    parser.add_argument("--x", metavar="NAME", help="the variable on the x axis (default: "
                        "the first scanned one)")


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from ..plot import plot_scan
    from ..scan.engine import ResultStore

    frame = ResultStore(args.dir).read()
    out = args.out or str(Path(args.dir) / "scan.png")
    plot_scan(frame, x=args.x, path=out)
    print(f"wrote {out}")
    return 0
