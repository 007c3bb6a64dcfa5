"""The compiled weak-strong crossing: one particle at a time, all slices in registers.

:func:`crossing` takes every weak particle through Hirata's boost, the synchro-beam
kicks of all strong slices and the inverse boost with its six coordinates in
registers (no temporaries, the Faddeeva function evaluated per particle). It runs the
same pure functions as the NumPy path of :class:`~madcrab.beambeam.BeamBeam`
(:func:`~madcrab.beambeam.boost.boost_point`, :func:`~madcrab.beambeam.interaction.slice_kick`
and the field functions of :mod:`madcrab.fields`), compiled here by numba over a
namespace in which the array helpers (``np.where`` selection, the regime masks) are
replaced by their per-point twins (:func:`madcrab.fields._field_point`).

Threads: ``numba.prange`` over particles; each particle's result depends on that
particle only, and the luminosity and moment sums are taken afterwards by NumPy over
per-particle arrays, so results do not depend on the number of threads.

numba is optional: without it :data:`AVAILABLE` is False and the element uses its NumPy
path.
"""

from __future__ import annotations

import importlib

import numpy as np

from .. import fields as _fields
from .._jit_cache import numba_cache_dir, rebound

# the modules (the package exports a function named boost)
_boost = importlib.import_module("madcrab.beambeam.boost")
_interaction = importlib.import_module("madcrab.beambeam.interaction")

try:  # pragma: no cover - depends on the environment
    import numba
except ImportError:  # pragma: no cover
    numba = None

#: True when the compiled kernel can run
AVAILABLE = numba is not None

_kernel = None
#: the compiled functions by name (filled by :func:`_compile`)
_ns: dict = {}


def _cache_dir() -> str | None:
    """numba's cache folder for the sources compiled here (see
    :func:`madcrab._jit_cache.numba_cache_dir`)."""
    from pathlib import Path

    sources = (_fields.__file__, _boost.__file__, _interaction.__file__, __file__)
    return numba_cache_dir(Path(__file__).parent, sources, numba.__version__)


def _where(cond, a, b):  # pragma: no cover - compiled
    """Per-point twin of :func:`madcrab.fields._where`."""
    return a if cond else b


def _crossing(coords, ang, table, k_unit, rho, xy):  # pragma: no cover - compiled
    """Boost, the slices of ``table`` (rows: the arguments of ``slice_kick`` and the
    population), inverse boost, on every column of ``coords`` (6, n) in place;
    ``rho[j]``: the particle's summed overlap ``sum_i N_i rho_i``; ``xy``: its boosted
    ``x, y`` before the kicks (for the moments)."""
    n = coords.shape[1]
    nsl = table.shape[0]
    s0, c0, t0, s1, c1 = ang[0], ang[1], ang[2], ang[3], ang[4]
    for j in prange(n):  # noqa: F821 - numba.prange in the compiled namespace
        x, px, y, py, z, d = boost_point(coords[0, j], coords[1, j], coords[2, j],  # noqa: F821
                                         coords[3, j], coords[4, j], coords[5, j],
                                         s0, c0, t0, s1, c1)
        xy[0, j] = x
        xy[1, j] = y
        acc = 0.0
        for i in range(nsl):
            n_i = table[i, 9]
            if n_i == 0.0:
                continue
            x, px, y, py, d, r = slice_kick(x, px, y, py, z, d, table[i, 0],  # noqa: F821
                                            table[i, 1], table[i, 2], table[i, 3],
                                            table[i, 4], table[i, 5], table[i, 6],
                                            table[i, 7], table[i, 8], k_unit * n_i)
            acc += n_i * r
        x, px, y, py, z, d = inverse_boost_point(x, px, y, py, z, d,  # noqa: F821
                                                 s0, c0, t0, s1, c1)
        coords[0, j] = x
        coords[1, j] = px
        coords[2, j] = y
        coords[3, j] = py
        coords[4, j] = z
        coords[5, j] = d
        rho[j] = acc


def _compile():
    """Rebuild the pure functions over one namespace of compiled functions and compile
    the kernel (cached on disk; the first call compiles, ~10 s)."""
    global _kernel
    cache = _cache_dir()
    saved = numba.config.CACHE_DIR
    numba.config.CACHE_DIR = cache or saved
    try:
        jit = numba.njit(cache=cache is not None, error_model="numpy")
        ns = {"np": np, "prange": numba.prange}
        for name in ("_W_L", "_W_A", "_W_Q", "_W_N", "_SQRT_PI", "_N_SERIES", "_FACT", "_CORE_R2",
                     "ROUND_THRESHOLD"):
            ns[name] = getattr(_fields, name)

        def rebuild(f, key=None):
            ns[key or f.__name__] = jit(rebound(f, ns))

        rebuild(_where)
        for f in (_fields._weideman, _fields._g, _fields._is_round,
                  _fields._field_nearly_round, _fields._field_bassetti_erskine,
                  _fields._flat_fields, _fields._density):
            rebuild(f)
        rebuild(_fields._field_point, "_field_g_rho")
        for f in (_boost.boost_point, _boost.inverse_boost_point, _interaction.slice_kick):
            rebuild(f)
        _kernel = numba.njit(cache=cache is not None, error_model="numpy",
                             parallel=True)(rebound(_crossing, ns))
        _ns.update(ns)
    finally:
        numba.config.CACHE_DIR = saved


def compiled(name: str):
    """The compiled twin of one of the pure functions (e.g. ``"_field_g_rho"``,
    ``"_weideman"``, ``"slice_kick"``), for tests; compiles on first use."""
    if _kernel is None:
        _compile()
    return _ns[name]


def crossing(part: np.ndarray, theta_c: float, alpha: float, table: np.ndarray,
             k_unit: float, moments: np.ndarray, threads: int | None = None) -> float:
    """The crossing of :class:`~madcrab.beambeam.BeamBeam` on ``part`` (6, n), C-contiguous
    float64, in place. Adds ``n, sum x, sum x^2, sum y, sum y^2`` of the boosted
    coordinates to ``moments``; returns ``sum_particles sum_slices N_i rho_i`` [m^-2]."""
    if _kernel is None:
        _compile()
    n = part.shape[1]
    rho = np.empty(n)
    xy = np.empty((2, n))
    ang = np.array(_boost.angles(theta_c, alpha))
    saved = numba.get_num_threads()
    if threads is not None:
        numba.set_num_threads(min(int(threads), numba.config.NUMBA_NUM_THREADS))
    try:
        _kernel(part, ang, table, float(k_unit), rho, xy)
    finally:
        numba.set_num_threads(saved)
    x, y = xy
    moments += np.array([n, x.sum(), (x * x).sum(), y.sum(), (y * y).sum()])
    return float(rho.sum())
