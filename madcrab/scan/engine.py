"""The scan engine: points on Dask (or in this process), results to a Parquet dataset.

Layout of ``out``:

``scan.json``
    the scan as asked (run, base, grid), for the record and for ``madcrab plot-scan``;
``points/<id>.parquet``
    one file per finished point (one row), written to a temporary name and renamed, so
    a crash leaves either the whole row or nothing. A rerun skips every id present:
    nothing is recomputed, nothing counted twice.
"""

from __future__ import annotations

import json
import os
import socket
import tempfile
import time
import traceback
import warnings
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from ..errors import MadcrabError, MadcrabWarning
from .points import canonical, grid_points, point_id, point_seed
from .runners import runner

#: columns every row has, before the inputs and the run's outputs
META_COLUMNS = ("point", "index", "status", "error", "seed", "wall_time", "worker")


@dataclass(frozen=True)
class ScanSpec:
    """What a scan runs: the lattice files, the run kind and its fixed parameters.

    Attributes
    ----------
    files : tuple of str
        Lattice files, CALLed in order (absolute paths: every worker must reach them).
    run : str
        ``"check"``, ``"track"`` or ``"weakstrong"``.
    sequence : str, optional
        The sequence to use (default: as :func:`madcrab.load`).
    params : dict
        Fixed run parameters and lattice variables, overridden by a point's inputs.
    seed : int
        The scan's seed; a point's seed is derived from it and the point's id, unless the
        point gives ``seed`` itself.
    """

    files: tuple[str, ...]
    run: str = "check"
    sequence: str | None = None
    params: Mapping[str, object] = field(default_factory=dict)
    seed: int = 0

    def key(self) -> str:
        """Identity of the base: file contents, sequence, fixed parameters, seed."""
        digests = []
        for f in self.files:
            try:
                digests.append(Path(f).read_bytes())
            except OSError as exc:
                raise MadcrabError(f"scan: cannot read lattice file {f!r}: {exc}") from exc
        import hashlib

        h = hashlib.sha256()
        for d in digests:
            h.update(hashlib.sha256(d).digest())
        h.update(canonical({"sequence": self.sequence, "params": dict(self.params),
                            "seed": self.seed}).encode())
        return h.hexdigest()[:16]


def _as_spec(base, run: str, sequence: str | None, params: Mapping | None,
             seed: int) -> ScanSpec:
    if isinstance(base, ScanSpec):
        return base
    if isinstance(base, (str, os.PathLike)):
        files = (base,)
    elif isinstance(base, Sequence):
        files = tuple(base)
    else:
        raise MadcrabError("scan base must be a lattice file, a list of files or a "
                           f"ScanSpec, not {type(base).__name__}")
    files = tuple(str(Path(f).resolve()) for f in files)
    return ScanSpec(files=files, run=run, sequence=sequence, params=dict(params or {}),
                    seed=int(seed))


def run_point(spec: ScanSpec, index: int, pid: str, point: Mapping[str, object]) -> dict:
    """Run one point and return its row; an exception becomes a row with
    ``status="error"`` and the message, so the scan goes on."""
    r = runner(spec.run)
    inputs = {**dict(spec.params), **dict(point)}
    seed = int(inputs.pop("seed")) if "seed" in inputs else point_seed(spec.seed, pid)
    params = {k: v for k, v in inputs.items() if k in r.params}
    variables = {k: v for k, v in inputs.items() if k not in r.params}
    row: dict[str, object] = {"point": pid, "index": index, "status": "ok", "error": "",
                              "seed": seed if r.uses_seed else None,
                              "worker": f"{socket.gethostname()}:{os.getpid()}"}
    t0 = time.perf_counter()
    try:
        out = r.run(spec.files, spec.sequence, variables, params, seed)
    except Exception as exc:  # a failed point is recorded, never fatal to the scan
        out = {}
        row["status"] = "error"
        last = traceback.extract_tb(exc.__traceback__)[-1:]
        where = f" ({Path(last[0].filename).name}:{last[0].lineno})" if last else ""
        row["error"] = f"{type(exc).__name__}: {exc}{where}"
    row["wall_time"] = time.perf_counter() - t0
    row.update({k: v for k, v in point.items()})
    row.update(out)
    return row


class ResultStore:
    """The Parquet dataset of one scan directory (see the module docstring)."""

    def __init__(self, out: str | os.PathLike):
        self.root = Path(out)
        self.points = self.root / "points"
        self.points.mkdir(parents=True, exist_ok=True)

    def done(self) -> set[str]:
        """Ids of the points already written."""
        return {p.stem for p in self.points.glob("*.parquet")}

    def write(self, row: Mapping[str, object]) -> None:
        """Write one row atomically (temporary file, then rename).

        pyarrow directly, not through a pandas frame: a third of the time per row, which
        the client of a Dask scan spends on the cores its workers compute on."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        table = pa.Table.from_pylist([dict(row)])
        fd, tmp = tempfile.mkstemp(dir=self.points, suffix=".tmp")
        os.close(fd)
        try:
            pq.write_table(table, tmp)
            os.replace(tmp, self.points / f"{row['point']}.parquet")
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)

    def read(self, ids: Iterable[str] | None = None) -> pd.DataFrame:
        """The rows of ``ids`` (default: all), ordered by the point index."""
        files = sorted(self.points.glob("*.parquet"))
        if ids is not None:
            wanted = set(ids)
            files = [f for f in files if f.stem in wanted]
        if not files:
            return pd.DataFrame(columns=list(META_COLUMNS))
        import pyarrow as pa
        import pyarrow.parquet as pq

        # rows differ in their columns' types where a value is None in one (null type)
        # and a number in another, or an int in one and a float in another: promoted
        table = pa.concat_tables([pq.read_table(f) for f in files],
                                 promote_options="permissive")
        frame = table.to_pandas()
        return frame.sort_values("index", kind="stable").reset_index(drop=True)

    def write_spec(self, spec: ScanSpec, grid: list[dict]) -> None:
        doc = {"run": spec.run, "files": list(spec.files), "sequence": spec.sequence,
               "params": dict(spec.params), "seed": spec.seed, "points": grid}
        (self.root / "scan.json").write_text(json.dumps(doc, indent=2, default=str))


def _progress(total: int, initial: int, enabled: bool):
    if not enabled:
        return None
    try:
        from tqdm import tqdm
    except ImportError:  # pragma: no cover - tqdm is a dependency
        return None
    return tqdm(total=total, initial=initial, unit="point", desc="scan", leave=True)


def scan(base, grid, run: str = "check", client=None, out: str | os.PathLike | None = None,
         *, sequence: str | None = None, params: Mapping | None = None, seed: int = 0,
         n_workers: int | None = None, progress: bool | None = None) -> pd.DataFrame:
    """Run ``run`` at every point of ``grid`` and return one row per point.

    Parameters
    ----------
    base : str, path, list of them, or ScanSpec
        The lattice file(s), CALLed in order (with ``sequence``, ``params``, ``seed``).
    grid : mapping, DataFrame or list of dicts
        ``{name: [values]}`` (Cartesian product) or explicit points. Names are run
        parameters (``check``: ``theta_c factor xi_x ...``; ``track``: ``particles turns
        mode ...``; ``weakstrong``: ``case particles turns ...``; all: ``seed``) or MAD-X
        variables of the lattice, in the lattice's units.
    run : {"check", "track", "weakstrong"}
    client : dask.distributed.Client, str, or "serial", optional
        ``None``: a ``LocalCluster`` on this machine's cores (one single-threaded worker
        process per core); an address (``"tcp://host:8786"``) or a ``Client``: that
        cluster; ``"serial"``: this process, no Dask.
    out : path, optional
        Directory of the Parquet dataset (default: a new temporary directory). Points
        already there are not run again.
    n_workers : int, optional
        Workers of the default ``LocalCluster``.
    progress : bool, optional
        A progress bar over points on stderr (default: when stderr is a terminal).

    Returns
    -------
    pandas.DataFrame
        One row per point in grid order: ``point`` (id), ``index``, ``status`` (``ok`` or
        ``error``), ``error``, ``seed``, ``wall_time`` [s], ``worker``, the inputs, and
        the run's outputs (``check``: ``passed``, ``n_failed``, per criterion
        ``<name>__value/limit/margin/verdict``; ``track``/``weakstrong``: equilibrium
        sizes ``sigma_x_eq`` [m] ..., ``luminosity_eq`` [m^-2 s^-1]).
        ``attrs["out"]`` is the dataset directory, ``attrs["computed"]`` how many points
        this call ran. A point whose task was lost with its workers (after Dask's own
        retries) comes back with ``status="lost"`` and is not stored, so a rerun runs it.
    """
    spec = _as_spec(base, run, sequence, params, seed)
    runner(spec.run)  # an unknown run fails here, before any work
    points = grid_points(grid)
    key = spec.key()
    ids = [point_id(key, spec.run, p) for p in points]
    if len(set(ids)) != len(ids):
        raise MadcrabError("scan grid has repeated points")
    store = ResultStore(out if out is not None else tempfile.mkdtemp(prefix="madcrab-scan-"))
    store.write_spec(spec, points)
    done = store.done()
    todo = [(i, pid, p) for i, (pid, p) in enumerate(zip(ids, points, strict=True))
            if pid not in done]
    if progress is None:
        progress = os.isatty(2)
    bar = _progress(len(points), len(points) - len(todo), progress)
    lost: list[dict] = []
    try:
        if todo:
            if isinstance(client, str) and client == "serial":
                for i, pid, p in todo:
                    store.write(run_point(spec, i, pid, p))
                    if bar is not None:
                        bar.update()
            else:
                lost = _run_dask(spec, todo, store, client, n_workers, bar)
    finally:
        if bar is not None:
            bar.close()
    frame = store.read(ids)
    if lost:
        warnings.warn(f"scan: {len(lost)} point(s) lost with their workers and not "
                      "stored; run the scan again to compute them", MadcrabWarning,
                      stacklevel=2)
        frame = pd.concat([frame, pd.DataFrame(lost)], ignore_index=True)
        frame = frame.sort_values("index", kind="stable").reset_index(drop=True)
    frame.attrs.update({"out": str(store.root), "computed": len(todo), "run": spec.run})
    return frame


def local_cluster(n_workers: int | None = None):
    """The embedded default cluster: a ``dask.distributed.LocalCluster`` of
    single-threaded worker processes, one per core (``n_workers``), with Dask's
    statistical profiler off.

    The profiler samples every worker thread every 10 ms. That cost 15-20 % of the
    wall time of ``check_ir`` points (mostly Python), measured here: 0.60-0.64 s per
    point against 0.76 s with it on. On a cluster of your own, set
    ``distributed.worker.profile.enabled: false`` in its Dask configuration for the
    same gain."""
    import dask
    from dask.distributed import LocalCluster

    with dask.config.set({"distributed.worker.profile.enabled": False}):
        return LocalCluster(n_workers=n_workers or os.cpu_count() or 1,
                            threads_per_worker=1, processes=True, dashboard_address=None)


def _run_dask(spec: ScanSpec, todo, store: ResultStore, client, n_workers, bar) -> list[dict]:
    """Run ``todo`` on Dask; returns the rows of points whose task was lost."""
    try:
        from dask.distributed import Client, as_completed
    except ImportError as exc:  # pragma: no cover - dask is a dependency
        raise MadcrabError("scans need dask.distributed (pip install 'dask[distributed]'),"
                           " or client='serial'") from exc
    own = []
    if client is None:
        cluster = local_cluster(n_workers)
        own.append(cluster)
        client = Client(cluster)
        own.insert(0, client)
    elif isinstance(client, str):
        client = Client(client)
        own.append(client)
    lost: list[dict] = []
    try:
        futures = {client.submit(run_point, spec, i, pid, p, key=f"madcrab-point-{pid}",
                                 pure=False): (i, pid, p) for i, pid, p in todo}
        for fut in as_completed(futures):
            i, pid, p = futures[fut]
            try:
                row = fut.result()
            except Exception as exc:  # the task itself died (e.g. its workers were lost)
                # not stored: it says nothing about the point, so a rerun runs it again
                lost.append({"point": pid, "index": i, "status": "lost", "seed": None,
                             "error": f"{type(exc).__name__}: {exc}",
                             "wall_time": float("nan"), "worker": "", **p})
                continue
            store.write(row)
            if bar is not None:
                bar.update()
    finally:
        for obj in own:
            obj.close()
    return lost
