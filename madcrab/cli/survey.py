"""``madcrab survey FILE [FILE ...]``: MAD-X's SURVEY (global coordinates of the
reference orbit); print, write as TFS, plot the footprint with IPs and crab cavities."""

from __future__ import annotations

import argparse
import sys

from ._common import print_table, progress

HELP = "survey (MAD-X's SURVEY): global x y z theta phi psi of the reference orbit"

COLUMNS = ("name", "keyword", "s", "x", "y", "z", "theta", "phi", "psi", "globaltilt")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("files", nargs="+", metavar="FILE",
                        help="MAD-X files, read in order as if CALLed one after the other")
    parser.add_argument("--sequence", "-s", help="sequence to USE (default: the only one)")
    for key, unit in (("x0", "m"), ("y0", "m"), ("z0", "m"), ("theta0", "rad"),
                      ("phi0", "rad"), ("psi0", "rad")):
        parser.add_argument(f"--{key}", type=float, default=0.0, help=f"start {key} [{unit}]")
    parser.add_argument("--tfs", metavar="OUT", help="write the table as a TFS file")
    parser.add_argument("--plot", metavar="OUT.png",
                        help="plot the footprint (PNG, PDF or SVG by the suffix)")
    parser.add_argument("--max-rows", type=int, default=None,
                        help="print at most this many rows (default: all)")


def run(args: argparse.Namespace) -> int:
    from .. import load
    from ..optics.survey import survey

    files = args.files if len(args.files) > 1 else args.files[0]
    with progress(f"loading {files}"):
        lattice = load(files, sequence=args.sequence)
    table = survey(lattice, x0=args.x0, y0=args.y0, z0=args.z0, theta0=args.theta0,
                   phi0=args.phi0, psi0=args.psi0)
    print_table(table, list(COLUMNS), args.max_rows)
    if args.tfs:
        from ..optics.tfs import write_tfs
        print(f"wrote {write_tfs(table, args.tfs)}", file=sys.stderr)
    if args.plot:
        from ..plot import plot_survey
        plot_survey(table, args.plot, title=str(args.files[-1]))
        print(f"wrote {args.plot}", file=sys.stderr)
    return 0
