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
                        help="plot zeta_x and eta_x along s, crab cavities and IP marked")


def _curve(table, column: str):
    """``s`` and values with the entrance point added and a break across thick MATRIX
    elements (their interior is unknown: no straight line through an arc matrix)."""
    import numpy as np

    s = table["s"].to_numpy(dtype=float)
    v = table[column].to_numpy(dtype=float)
    length = np.diff(np.r_[0.0, s])
    xs, ys = [], []
    for si, vi, li, kw in zip(s, v, length, table["keyword"].str.lower(), strict=True):
        if kw == "matrix" and li > 0:
            xs += [si - li, np.nan]
            ys += [np.nan, np.nan]
        xs.append(si)
        ys.append(vi)
    return np.asarray(xs), np.asarray(ys)


def plot_dispersion(table, path: str, title: str = "") -> None:
    """zeta_x and eta_x along ``s``: the whole lattice (left) and the crab-cavity region
    (right, when there are crab cavities); crab cavities and IP marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keyword = table["keyword"].str.lower()
    names = table["name"].str.lower()
    crabs = table[keyword == "crabcavity"]
    ips = table[names.str.match(r"^ip")]
    zoom = None
    if len(crabs):
        lo, hi = crabs["s"].min(), crabs["s"].max()
        pad = max(0.25 * (hi - lo), 1.0)
        zoom = (lo - pad, hi + pad)
    ncol = 2 if zoom else 1
    fig, axes = plt.subplots(2, ncol, sharex="col", squeeze=False,
                             figsize=(11 if zoom else 8, 5.5),
                             gridspec_kw={"width_ratios": [2, 1] if zoom else [1]})
    for col in range(ncol):
        for row, (column, color, label) in enumerate(
                (("zeta_x", "tab:blue", r"$\zeta_x$"),
                 ("eta_x", "tab:red", r"$\eta_x$ [m]"))):
            ax = axes[row, col]
            xs, ys = _curve(table, column)
            ax.plot(xs, ys, color=color, lw=1.2)
            ax.axhline(0.0, color="0.7", lw=0.6)
            if col == 0:
                ax.set_ylabel(label)
            for i, (_, r) in enumerate(crabs.iterrows()):
                ax.axvline(r.s, color="tab:green", ls="--", lw=0.9,
                           label="crab cavity" if i == 0 else None)
            for i, (_, r) in enumerate(ips.iterrows()):
                ax.axvline(r.s, color="k", ls=":", lw=1.0, label="IP" if i == 0 else None)
            if row == 1:
                ax.set_xlabel("s [m]")
        if col == 1:
            axes[0, 1].set_xlim(*zoom)
            for row in range(2):
                ax = axes[row, 1]
                inside = table[(table.s >= zoom[0]) & (table.s <= zoom[1])]
                col_name = "zeta_x" if row == 0 else "eta_x"
                if len(inside):
                    lo_v, hi_v = inside[col_name].min(), inside[col_name].max()
                    span = max(hi_v - lo_v, 1e-30)
                    ax.set_ylim(lo_v - 0.1 * span, hi_v + 0.1 * span)
            for _, r in crabs.iterrows():
                axes[0, 1].annotate(r["name"], (r.s, 1.0), xycoords=("data", "axes fraction"),
                                    fontsize=8, ha="center", va="bottom", color="tab:green")
            for _, r in ips.iterrows():
                axes[0, 1].annotate(r["name"], (r.s, 1.0), xycoords=("data", "axes fraction"),
                                    fontsize=8, ha="center", va="bottom")
            axes[0, 1].set_title("crab-cavity region", fontsize=9, pad=14)
    if len(crabs) or len(ips):
        axes[0, 0].legend(loc="best", fontsize=8)
    attrs = table.attrs
    info = f"mode {attrs.get('mode')}, method {attrs.get('method')}"
    if "q1" in attrs:
        info += f", Q1 {attrs['q1']:.4f}, Q2 {attrs['q2']:.4f}, Qs {attrs['qs']:.4f}"
    fig.suptitle((title + "\n" if title else "") + info, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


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
        plot_dispersion(table, args.plot, title=str(args.files[-1]))
        print(f"wrote {args.plot}", file=sys.stderr)
    return 0
