"""``madcrab weakstrong CASE.toml``: the paper's weak-strong beam-beam simulation of a case
file (``lattices/eic_ws_*.toml``): matched electrons, sliced rigid proton bunch,
radiation; writes ``DIR/monitor.parquet`` and ``DIR/summary.json``."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

HELP = "weak-strong beam-beam tracking of a TOML case (sizes and luminosity per turn)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("case", metavar="CASE.toml",
                        help="case file (see lattices/eic_ws_cdr.toml)")
    parser.add_argument("--particles", "-n", type=int, default=2000,
                        help="weak macro-particles (default 2000)")
    parser.add_argument("--turns", "-t", type=int, default=1000, help="turns (default 1000)")
    parser.add_argument("--out", "-o", required=True, metavar="DIR", help="output directory")
    parser.add_argument("--set", dest="settings", action="append", metavar="VAR=VALUE",
                        help="set a lattice variable (nu_x=0.07) or a case entry "
                        "(strong.n_slices=21); repeatable")
    parser.add_argument("--seed", type=int, default=None, help="random seed")
    parser.add_argument("--mode", choices=("linear", "element", "segments"),
                        help="override the case's tracking mode")
    parser.add_argument("--checkpoint-every", type=int, default=None, metavar="N",
                        help="checkpoint every N turns (tracker modes)")
    parser.add_argument("--resume", action="store_true",
                        help="continue from DIR/checkpoint.npz (tracker modes)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument("--plot", metavar="OUT.png", help="plot sizes and luminosity vs turn")


def run(args: argparse.Namespace) -> int:
    from ..beambeam.case import apply_settings, read_case
    from ..beambeam.case import run as run_case

    case = apply_settings(read_case(args.case), args.settings)
    if args.mode:
        case.setdefault("tracking", {})["mode"] = args.mode
    out = Path(args.out)
    bar = None
    if not args.no_progress:
        from tqdm import tqdm
        bar = tqdm(total=args.turns, unit="turn", desc="weakstrong")

    def progress(turn, alive):
        if bar is not None:
            bar.update(1)
            if turn % 50 == 0:
                bar.set_postfix(alive=alive)

    try:
        monitor, summary = run_case(case, args.particles, args.turns, seed=args.seed,
                                    out=out, checkpoint_every=args.checkpoint_every,
                                    resume=args.resume, progress=progress)
    finally:
        if bar is not None:
            bar.close()
    with open(out / "summary.json", "w") as f:
        json.dump(summary, f, indent=2, default=float)
    print(f"sigma_x_eq = {summary['sigma_x_eq']:.6g} m, sigma_y_eq = "
          f"{summary['sigma_y_eq']:.6g} m, luminosity_eq = "
          f"{summary.get('luminosity_eq', float('nan')):.6g} m^-2 s^-1 "
          f"(mean of the last {summary['averaged_turns']} turns)")
    if args.plot:
        _plot(monitor, args.plot)
    return 0


def _plot(monitor, path: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 1, sharex=True, figsize=(7, 7))
    axes[0].plot(monitor["turn"], monitor["sigma_x"] * 1e6)
    axes[0].set_ylabel("sigma_x [um]")
    axes[1].plot(monitor["turn"], monitor["sigma_y"] * 1e6)
    axes[1].set_ylabel("sigma_y [um]")
    if "luminosity" in monitor:
        axes[2].plot(monitor["turn"], monitor["luminosity"] * 1e-4)
        axes[2].set_ylabel("L [cm^-2 s^-1]")
    axes[2].set_xlabel("turn")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
