"""Wall time of a 16-point scan: serial (one process) against a 2-worker Dask
``LocalCluster`` on the same points, with the speed-up and the scheduling overhead.

    python benchmarks/scan.py [--points 16] [--workers 2] [--run check|track]

The points are ``check_ir`` runs on ``lattices/eic_like_ring.seq`` (1199 elements,
crab cavities, RF), each with its own crab-cavity frequency, heavy enough (about 0.3 s)
that the cluster's per-point cost shows as the difference between the two. The serial
process and every worker first run one untimed point (:func:`_warm_up`). With
``--run track`` each point tracks a matched beam of 2000 particles for 200 turns on the
same ring (segment mode), one seed per point. The overhead
per point is measured separately on trivial points (``crab_ir_ideal.seq``), as
(cluster wall time - serial wall time / workers) / points. Goal: speed-up above 1.8 on
2 cores.
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from madcrab.scan import scan

ROOT = Path(__file__).resolve().parent.parent
HEAVY = ROOT / "lattices" / "eic_like_ring.seq"
LIGHT = ROOT / "lattices" / "crab_ir_ideal.seq"


def _timed(base, grid, client, params=None, run="check") -> tuple[float, object]:
    out = Path(tempfile.mkdtemp(prefix="madcrab-bench-scan-"))
    try:
        t0 = time.perf_counter()
        frame = scan(base, grid, run=run, client=client, out=out, params=params,
                     progress=False)
        return time.perf_counter() - t0, frame
    finally:
        shutil.rmtree(out, ignore_errors=True)


def _warm_up(run: str, params) -> None:
    """One untimed point of each kind, in the calling process: imports, the lattices'
    first loads and caches, and numba's compile (or its cache) are paid here, so that
    both timings measure the steady state of a long scan (thousands of points)."""
    warm = {"f_cc": [401.234]} if run == "check" else {"seed": [10_000]}
    _timed(HEAVY, warm, "serial", params, run)
    _timed(LIGHT, {"nu_x": [0.0801234]}, "serial")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=16)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--run", choices=("check", "track"), default="check")
    args = ap.parse_args()
    from dask.distributed import Client, LocalCluster

    if args.run == "check":
        grid, params = {"f_cc": list(np.linspace(380.0, 420.0, args.points))}, None
    else:
        grid = {"seed": list(range(args.points))}
        params = {"particles": 2000, "turns": 200, "mode": "segments"}
    light = {"nu_x": list(np.linspace(0.075, 0.085, args.points))}
    _warm_up(args.run, params)
    t_serial, f_serial = _timed(HEAVY, grid, "serial", params, args.run)
    t_light_serial, _ = _timed(LIGHT, light, "serial")
    t_start = time.perf_counter()
    with LocalCluster(n_workers=args.workers, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        t_cluster_start = time.perf_counter() - t_start
        client.run(_warm_up, args.run, params)  # every worker, as this process above
        t_cluster, f_cluster = _timed(HEAVY, grid, client, params, args.run)
        t_light_cluster, _ = _timed(LIGHT, light, client)
    assert (f_serial["status"] == "ok").all() and (f_cluster["status"] == "ok").all()
    per_point = f_serial["wall_time"].mean()
    overhead = (t_light_cluster - t_light_serial / args.workers) / args.points
    print(f"scan of {args.points} {args.run} points on {HEAVY.name} "
          f"({per_point:.3f} s of work per point)")
    print(f"  serial (this process):          {t_serial:8.2f} s")
    print(f"  LocalCluster, {args.workers} workers:       {t_cluster:8.2f} s   "
          f"(cluster start {t_cluster_start:.1f} s, not counted)")
    print(f"  speed-up:                       {t_serial / t_cluster:8.2f}x   (goal > 1.8)")
    print(f"  scheduling overhead per point:  {overhead * 1e3:8.1f} ms   "
          f"(trivial points on {LIGHT.name})")


if __name__ == "__main__":
    main()
