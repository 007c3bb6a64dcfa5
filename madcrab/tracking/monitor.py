"""Per-turn beam monitors and their Parquet stream.

A monitor row holds, for the particles alive at the monitor point: the centroids
``mean_x ... mean_delta``, the RMS sizes ``sigma_x sigma_px sigma_y sigma_py sigma_z
sigma_delta``, the central moments ``xz = <x z>`` and ``xdelta = <x delta>``, the
projected RMS emittances ``emit_x emit_y emit_z`` (``sqrt(det)`` of each plane's 2x2
covariance, in m, m and m), the three eigen-emittances ``emit_1 emit_2 emit_3`` of the
6x6 covariance (the moduli of the eigenvalues of ``J Sigma``; invariant under linear
symplectic coupling such as the crab's ``x-z``), and ``n_alive``.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..symplectic import J6
from .particles import COORDS, array_module

MONITOR_COLUMNS = (
    ["turn", "n_alive"] + [f"mean_{c}" for c in COORDS] + [f"sigma_{c}" for c in COORDS]
    + ["xz", "xdelta", "emit_x", "emit_y", "emit_z", "emit_1", "emit_2", "emit_3"])


def beam_moments(coords: np.ndarray) -> dict[str, float]:
    """The monitor quantities (see the module docstring) of particles ``(6, n)``."""
    xp = array_module(coords)
    n = coords.shape[1]
    out: dict[str, float] = {"n_alive": float(n)}
    if n == 0:
        for c in MONITOR_COLUMNS[2:]:
            out[c] = float("nan")
        return out
    mean = coords.mean(axis=1)
    dev = coords - mean[:, None]
    cov = (dev @ dev.T) / n
    mean = np.asarray(mean.get() if hasattr(mean, "get") else mean)
    cov = np.asarray(cov.get() if hasattr(cov, "get") else cov)
    del xp
    sig = np.sqrt(np.diag(cov))
    for i, c in enumerate(COORDS):
        out[f"mean_{c}"] = float(mean[i])
        out[f"sigma_{c}"] = float(sig[i])
    out["xz"] = float(cov[0, 4])
    out["xdelta"] = float(cov[0, 5])
    for k, plane in enumerate("xyz"):
        b = cov[2 * k:2 * k + 2, 2 * k:2 * k + 2]
        out[f"emit_{plane}"] = float(np.sqrt(max(np.linalg.det(b), 0.0)))
    ev = np.sort(np.abs(np.linalg.eigvals(J6 @ cov)))[::2]
    # eigen-emittances in the order of the projected ones they are nearest to
    proj = np.array([out["emit_x"], out["emit_y"], out["emit_z"]])
    order = _match(ev, proj)
    for k in range(3):
        out[f"emit_{k + 1}"] = float(order[k])
    return out


def _match(ev: np.ndarray, proj: np.ndarray) -> np.ndarray:
    """``ev`` permuted to follow the order of ``proj`` (nearest in log)."""
    import itertools
    best = min(itertools.permutations(range(3)),
               key=lambda p: sum(abs(np.log((ev[p[k]] + 1e-300) / (proj[k] + 1e-300)))
                                 for k in range(3)))
    return ev[list(best)]


class ParquetStream:
    """Monitor rows written to ``path`` (a directory of Parquet parts, read back as one
    table by ``pandas.read_parquet(path)``) in chunks: each chunk is a complete file,
    written atomically, so an interrupted run keeps every chunk it flushed."""

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        self.path.mkdir(parents=True, exist_ok=True)
        self.rows: list[dict] = []

    def append(self, row: dict) -> None:
        self.rows.append(row)

    def flush(self) -> None:
        """Write the buffered rows as one part file (named by its first turn)."""
        if not self.rows:
            return
        import pandas as pd
        df = pd.DataFrame(self.rows)
        name = self.path / f"part-{int(df['turn'].iloc[0]):09d}.parquet"
        tmp = name.with_suffix(".tmp")
        df.to_parquet(tmp, engine="pyarrow", index=False)
        os.replace(tmp, name)
        self.rows = []

    def truncate(self, turn: int) -> None:
        """Remove parts that start at or after ``turn`` (a resumed run rewrites them)."""
        for f in self.path.glob("part-*.parquet"):
            if int(f.stem.split("-")[1]) >= turn:
                f.unlink()
        for f in self.path.glob("*.tmp"):
            f.unlink()


def read_monitor(path: str | os.PathLike):
    """The monitor table written by a tracker (``DIR/monitor.parquet``)."""
    import pandas as pd
    parts = sorted(Path(path).glob("part-*.parquet"))
    if not parts:
        return pd.DataFrame(columns=MONITOR_COLUMNS)
    return pd.concat([pd.read_parquet(p) for p in parts], ignore_index=True)
