"""``madcrab twiss FILE [FILE ...]``: print the Twiss table and its summary; optionally
write it as TFS and plot beta/dispersion along ``s`` with the element layout."""

from __future__ import annotations

import argparse
import math
import sys

from ._common import print_table, progress

HELP = "compute Twiss (MAD-X's 4-D TWISS, or 6-D normal modes) and print, write or plot it"

DEFAULT_COLUMNS = ("name", "keyword", "s", "betx", "alfx", "mux", "bety", "alfy", "muy",
                   "dx", "dpx")
DEFAULT_COLUMNS_6D = ("name", "keyword", "s", "beta11", "alfa11", "mu1", "beta22",
                      "alfa22", "mu2", "beta33", "mu3")
SUMMARY_KEYS = ("length", "q1", "q2", "dq1", "dq2", "qs", "alfa", "gammatr", "deltap",
                "betxmax", "betymax", "dxmax", "xcomax", "ycomax", "parametrisation")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("files", nargs="+", metavar="FILE",
                        help="MAD-X files, read in order as if CALLed one after the other")
    parser.add_argument("--sequence", "-s", help="sequence to USE (default: the only or "
                        "last one)")
    parser.add_argument("--method", choices=("4d", "6d"), default="4d",
                        help="4d: MAD-X's TWISS (default); 6d: normal modes of the 6-D map")
    parser.add_argument("--columns", "-c", nargs="+", metavar="COL",
                        help="columns to print (MAD-X names, e.g. name s betx dx)")
    parser.add_argument("--deltap", type=float, default=0.0, help="momentum offset dp/p0")
    parser.add_argument("--no-chrom", action="store_true",
                        help="skip the chromaticity (one closed orbit less)")
    parser.add_argument("--line", metavar="KEY=VALUE", nargs="+",
                        help="treat as a line with these initial conditions "
                        "(betx=10 bety=10 alfx=0 ...)")
    parser.add_argument("--tfs", metavar="OUT", help="write the table as a TFS file")
    parser.add_argument("--plot", metavar="OUT.png", help="save the beta/dispersion plot "
                        "(PNG, PDF or SVG by the suffix)")
    parser.add_argument("--range", metavar="S1:S2|E1/E2", dest="s_range",
                        help="plot only s in [S1, S2] m, or from element E1 to E2")
    parser.add_argument("--centre", action="store_true",
                        help="optics at the element centres (MAD-X's TWISS, CENTRE)")
    parser.add_argument("--max-rows", type=int, default=None,
                        help="print at most this many rows (default: all)")


def _parse_init(items: list[str] | None) -> dict[str, float]:
    from ..errors import MadcrabError

    init: dict[str, float] = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        if not sep:
            raise MadcrabError(f"--line expects KEY=VALUE, got {item!r}")
        try:
            init[key.strip().lower()] = float(value)
        except ValueError:
            raise MadcrabError(f"--line {key}: {value!r} is not a number") from None
    return init


def format_summary(attrs: dict) -> str:
    """The summary lines printed under the table."""
    lines = []
    for key in SUMMARY_KEYS:
        if key not in attrs:
            continue
        value = attrs[key]
        if isinstance(value, float):
            if math.isnan(value):
                continue
            text = f"{value:.10g}"
        else:
            text = str(value)
        lines.append(f"  {key:<16s}{text}")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:

    from .. import load
    from ..errors import MadcrabError
    from ..optics.twiss import twiss

    files = args.files if len(args.files) > 1 else args.files[0]
    with progress(f"loading {files}"):
        lattice = load(files, sequence=args.sequence)
    init = _parse_init(args.line)
    with progress(f"twiss of {lattice.name}"):
        table = twiss(lattice, method=args.method, deltap=args.deltap,
                      chrom=not args.no_chrom, centre=args.centre, **init)
    default = DEFAULT_COLUMNS if args.method == "4d" else DEFAULT_COLUMNS_6D
    columns = [c.lower() for c in (args.columns or default)]
    missing = [c for c in columns if c not in table.columns]
    if missing:
        raise MadcrabError(f"unknown column(s) {missing}; available: "
                           f"{' '.join(map(str, table.columns))}")
    print_table(table, columns, args.max_rows)
    print(f"\nsummary ({lattice.name}, {len(table)} elements, method {args.method}):")
    print(format_summary(table.attrs))
    if args.tfs:
        from ..optics.tfs import write_tfs
        path = write_tfs(table, args.tfs)
        print(f"wrote {path}", file=sys.stderr)
    if args.plot:
        from ..plot import parse_range, plot_twiss
        plot_twiss(table, lattice, path=args.plot, s_range=parse_range(args.s_range, table))
        print(f"wrote {args.plot}", file=sys.stderr)
    return 0
