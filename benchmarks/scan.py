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

import os

# One BLAS thread in this process, as Dask gives its workers (distributed's
# pre-spawn-environ sets OMP_NUM_THREADS=1 ...): otherwise the "serial" run borrows the
# second core for its matrix work (0.36 s per point against 0.41 s on one thread,
# measured) and the comparison is not one core against two.
for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import shutil  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from madcrab.scan import scan  # noqa: E402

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
    ap.add_argument("--repeat", type=int, default=3,
                    help="serial and cluster scans alternate this many times; best of each")
    args = ap.parse_args()
    from dask.distributed import Client

    from madcrab.scan.engine import local_cluster

    if args.run == "check":
        grid, params = {"f_cc": list(np.linspace(380.0, 420.0, args.points))}, None
    else:
        grid = {"seed": list(range(args.points))}
        params = {"particles": 2000, "turns": 200, "mode": "segments"}
    light = {"nu_x": list(np.linspace(0.075, 0.085, args.points))}
    _warm_up(args.run, params)
    t_start = time.perf_counter()
    serial, cluster_t, light_s, light_c, work_s, work_c = [], [], [], [], [], []
    with local_cluster(args.workers) as cluster, Client(cluster) as client:
        t_cluster_start = time.perf_counter() - t_start
        client.run(_warm_up, args.run, params)  # every worker, as this process above
        # alternated, so that a drift of the machine's speed (seen here: 0.41 to 0.61 s
        # for the same point within minutes) falls on both alike
        for _ in range(args.repeat):
            t, f = _timed(HEAVY, grid, "serial", params, args.run)
            serial.append(t)
            work_s.append(f["wall_time"].mean())
            assert (f["status"] == "ok").all()
            t, f = _timed(HEAVY, grid, client, params, args.run)
            cluster_t.append(t)
            work_c.append(f["wall_time"].mean())
            assert (f["status"] == "ok").all()
            light_s.append(_timed(LIGHT, light, "serial")[0])
            light_c.append(_timed(LIGHT, light, client)[0])
    overhead = (min(light_c) - min(light_s) / args.workers) / args.points
    print(f"scan of {args.points} {args.run} points on {HEAVY.name}, best of {args.repeat} "
          "alternated runs")
    print(f"  serial (this process):          {min(serial):8.2f} s   "
          f"({min(work_s):.3f} s of work per point)")
    print(f"  LocalCluster, {args.workers} workers:       {min(cluster_t):8.2f} s   "
          f"({min(work_c):.3f} s per point on the workers; cluster start "
          f"{t_cluster_start:.1f} s, not counted)")
    print(f"  speed-up:                       {min(serial) / min(cluster_t):8.2f}x   "
          f"(goal > 1.8; per repeat: "
          f"{', '.join(f'{a / b:.2f}' for a, b in zip(serial, cluster_t, strict=True))})")
    print(f"  scheduling overhead per point:  {overhead * 1e3:8.1f} ms   "
          f"(trivial points on {LIGHT.name})")


if __name__ == "__main__":
    main()
