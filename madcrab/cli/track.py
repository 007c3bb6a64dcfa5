"""``madcrab track FILE --particles N --turns T``: track a matched Gaussian beam, with a
progress bar, the monitor in ``DIR/monitor.parquet`` and an optional plot."""

from __future__ import annotations

import argparse
import time

from ..errors import MadcrabError

HELP = "track a matched beam turn by turn (element or segment model); monitor to Parquet"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", metavar="FILE", help="MAD-X file")
    parser.add_argument("--particles", "-n", type=int, default=1000)
    parser.add_argument("--turns", "-t", type=int, default=100)
    parser.add_argument("--mode", choices=("element", "segments"), default="element")
    parser.add_argument("--out", metavar="DIR", help="write DIR/monitor.parquet and "
                        "checkpoints there")
    parser.add_argument("--checkpoint-every", type=int, default=None, metavar="N")
    parser.add_argument("--resume", action="store_true", help="continue from DIR's checkpoint")
    parser.add_argument("--plot", metavar="OUT.png", help="beam size vs turn and the x-z, "
                        "x-delta scatter normalised by the RMS sizes")
    parser.add_argument("--set", nargs="+", default=[], metavar="VAR=VALUE",
                        help="set lattice variables before tracking")
    parser.add_argument("--seed", type=int, default=1)


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from ..madx.interpreter import load
    from ..tracking import Tracker, matched_beam
    lat = load(args.file)
    for item in args.set:
        name, sep, value = item.partition("=")
        if not sep:
            raise MadcrabError(f"--set expects VAR=VALUE, got {item!r}")
        try:
            lat.vars[name.strip()] = float(value)
        except ValueError:
            raise MadcrabError(f"--set {name}: {value!r} is not a number") from None
    tracker = Tracker(lat, mode=args.mode)
    particles = matched_beam(lat, args.particles, at=tracker.monitor_at, seed=args.seed)
    bar = tqdm(total=args.turns, unit="turn")

    def progress(turn, alive):
        bar.update(1)
        bar.set_postfix(alive=alive)
    t0 = time.perf_counter()
    df = tracker.track(particles, args.turns, out=args.out, resume=args.resume,
                       checkpoint_every=args.checkpoint_every, progress=progress)
    bar.close()
    dt = time.perf_counter() - t0
    print(f"{tracker}: {args.turns} turns x {args.particles} particles in {dt:.2f} s "
          f"({args.turns * args.particles / max(dt, 1e-12):.3g} particle-turns/s); "
          f"alive {particles.n_alive}/{particles.n}")
    if len(df):
        last = df.iloc[-1]
        print("last turn: " + ", ".join(f"{c} = {last[c]:.4g}" for c in
                                        ("sigma_x", "sigma_z", "sigma_delta", "xz", "xdelta",
                                         "emit_1", "emit_2", "emit_3")))
    if args.plot:
        _plot(df, particles, args.plot)
    return 0


def _plot(df, particles, path: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    c = particles.coords[:, particles.alive]
    fig, ax = plt.subplots(1, 3, figsize=(13, 4))
    ax[0].plot(df["turn"], df["sigma_x"] / df["sigma_x"].iloc[0])
    ax[0].set_xlabel("turn")
    ax[0].set_ylabel("sigma_x / sigma_x(turn 1)")
    for a, j, lab in ((ax[1], 4, "z"), (ax[2], 5, "delta")):
        a.plot(c[j] / c[j].std(), c[0] / c[0].std(), ",", alpha=0.5)
        a.set_xlabel(f"{lab} / sigma_{lab}")
        a.set_ylabel("x / sigma_x")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
