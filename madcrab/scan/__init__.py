"""Tolerance scans: a grid of points, each a ``check``, ``track`` or ``weakstrong`` run on
its own copy of the lattice, on Dask (a ``LocalCluster`` by default, or any cluster),
with results written to a Parquet dataset as each point finishes (rerun = resume).

``madcrab.scan(...)`` calls :func:`madcrab.scan.engine.scan`: this package and the
function share the name the design gives them, so the module itself is callable.
"""

import sys
import types

from .config import load_scan_file, run_scan_file
from .engine import ResultStore, ScanSpec, run_point, scan
from .points import grid_points, point_id

__all__ = ["ResultStore", "ScanSpec", "grid_points", "load_scan_file", "point_id",
           "run_point", "run_scan_file", "scan"]


class _CallableModule(types.ModuleType):
    """``madcrab.scan`` is both this package and :func:`scan` (importing the package
    sets the attribute ``madcrab.scan`` to it, so the function is reached by a call)."""

    def __call__(self, *args, **kwargs):
        return scan(*args, **kwargs)


sys.modules[__name__].__class__ = _CallableModule
