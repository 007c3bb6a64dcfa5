"""``madcrab dispersion FILE [FILE ...]``: crab dispersion zeta and momentum dispersion eta
(paper Eq. definitionOfCrabDispersion) along a lattice; print, write as TFS, plot."""

from __future__ import annotations

import argparse
import sys

from ._common import print_table

HELP = ("crab dispersion zeta and momentum dispersion eta in 6-D (closed orbit or "
        "propagated), printed, written as TFS or plotted")

COLUMNS = ("name", "keyword", "s", "zeta_x", "zeta_px", "eta_x", "eta_px",
           "r55_bar", "r56_bar", "r65_bar", "r66_bar")
ALL_COLUMNS = ("name", "keyword", "s", "zeta_x", "zeta_px", "zeta_y", "zeta_py",
               "eta_x", "eta_px", "eta_y", "eta_py", "r55_bar", "r56_bar", "r65_bar",
               "r66_bar")


def _vector(text: str | None, what: str):
    from ..errors import MadcrabError

    if text is None:
        return None
    try:
        values = [float(v) for v in text.replace(",", " ").split()]
    except ValueError:
        raise MadcrabError(f"--{what} expects 2 or 4 numbers, got {text!r}") from None
    if len(values) not in (2, 4):
        raise MadcrabError(f"--{what} expects 2 (x, px) or 4 (x, px, y, py) numbers, "
                           f"got {len(values)}")
    return values


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("files", nargs="+", metavar="FILE",
                        help="MAD-X files, read in order as if CALLed one after the other")
    parser.add_argument("--sequence", "-s", help="sequence to USE (default: the only one)")
    parser.add_argument("--mode", choices=("closed", "open"), default="closed",
                        help="closed: periodic solution of the ring (default); open: "
                        "propagate --zeta0/--eta0 from --start")
    parser.add_argument("--method", choices=("eigen", "edwards-teng"), default="eigen",
                        help="closed-orbit method: 6-D eigen-mode (default) or "
                        "Edwards-Teng in (x, px, z, delta)")
    parser.add_argument("--start", metavar="ELEMENT",
                        help="element where the one-turn map is taken / the open "
                        "propagation starts (its entrance); default: the first")
    parser.add_argument("--zeta0", metavar="'ZX ZPX [ZY ZPY]'",
                        help="open mode: crab dispersion at the start")
    parser.add_argument("--eta0", metavar="'EX EPX [EY EPY]'",
                        help="open mode: momentum dispersion at the start [m, 1]")
    parser.add_argument("--orbit", choices=("closed", "design"), default="closed",
                        help="linearise about the closed orbit (default: 6-D with RF on) "
                        "or the design orbit")
    parser.add_argument("--all-columns", action="store_true",
                        help="print the vertical components too")
    parser.add_argument("--max-rows", type=int, default=None,
                        help="print at most this many rows (default: all)")
    parser.add_argument("--tfs", metavar="OUT", help="write the table as a TFS file")
    parser.add_argument("--plot", metavar="OUT.png",
                        help="plot zeta_x and eta_x along s, crab cavities and IP marked, "
                        "one zoom panel per IR (PNG, PDF or SVG by the suffix)")
    parser.add_argument("--range", metavar="S1:S2|E1/E2", dest="s_range",
                        help="plot only s in [S1, S2] m, or from element E1 to E2")
    parser.add_argument("--theta-c", type=float, default=None, metavar="RAD",
                        help="HALF crossing angle [rad]: draw zeta_x = -theta_c at the IPs")


def run(args: argparse.Namespace) -> int:

    from .. import load
    from ..errors import MadcrabError
    from ..optics.lattice_dispersion import dispersion

    files = args.files if len(args.files) > 1 else args.files[0]
    lattice = load(files, sequence=args.sequence)
    zeta0 = _vector(args.zeta0, "zeta0")
    eta0 = _vector(args.eta0, "eta0")
    if args.mode == "closed" and (zeta0 is not None or eta0 is not None):
        raise MadcrabError("--zeta0/--eta0 are for --mode open")
    table = dispersion(lattice, mode=args.mode, method=args.method, start=args.start,
                       zeta0=zeta0, eta0=eta0, orbit=args.orbit)
    columns = list(ALL_COLUMNS if args.all_columns else COLUMNS)
    print_table(table, columns, args.max_rows)
    attrs = table.attrs
    print(f"\nsummary ({lattice.name}, {len(table)} elements, mode {attrs['mode']}, "
          f"method {attrs['method']}, start {attrs['start']}):")
    for key in ("q1", "q2", "qs", "g"):
        if key in attrs:
            print(f"  {key:<8s}{attrs[key]:.10g}")
    if "W" in attrs:
        print(f"  W       {attrs['W']}")
    print(f"  zeta0   {attrs['zeta0']}\n  eta0    {attrs['eta0']}")
    print(f"  orbit   {attrs['orbit']}; max |x px y py z delta| = "
          + " ".join(f"{v:.4g}" for v in attrs["orbit_max"]))
    print("  zeta = dX/dzbar, eta = dX/ddeltabar (paper Eq. definitionOfCrabDispersion);"
          " Xsuite's dx_zeta = zeta_x")
    if args.tfs:
        out = table.copy()
        out.attrs = {k: v for k, v in attrs.items() if not isinstance(v, (list, dict))}
        try:
            from ..optics.tfs import write_tfs
        except ImportError:  # no TFS writer: plain CSV, said so
            out.to_csv(args.tfs, index=False)
            print(f"wrote {args.tfs} (CSV: madcrab.optics.tfs not available)",
                  file=sys.stderr)
        else:
            path = write_tfs(out, args.tfs)
            print(f"wrote {path}", file=sys.stderr)
    if args.plot:
        from ..plot import parse_range, plot_dispersion
        plot_dispersion(table, args.plot, title=str(args.files[-1]),
                        s_range=parse_range(args.s_range, table), theta_c=args.theta_c)
        print(f"wrote {args.plot}", file=sys.stderr)
    return 0
