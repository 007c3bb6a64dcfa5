"""numba's plumbing shared by the compiled engines (ground floor; no physics): where a
kernel is cached, pure functions rebound to a namespace of compiled ones, and the cycle
collector paused while compiled code and plans are built.

numba checks only the stamp of a function's own file, so a kernel rebuilt from pure
functions of other modules (``elements/_steps.py``, ``fields.py``, ...) must not outlive
a change of those sources: the cache folder is keyed on their bytes and numba's version,
and the folders of earlier sources are removed.
"""

from __future__ import annotations

import gc
import hashlib
import os
import shutil
import types
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path


@contextmanager
def paused_gc() -> Iterator[None]:
    """Python's cycle collector paused meanwhile (restored as it was): importing numba,
    loading its cached code or building a per-lattice plan allocates hundreds of
    thousands of objects without cycles, which would start full collections over every
    object of the process (a loaded LHC lattice: numba's start 2.1 -> 1.0 s, the LHC's
    orbit plan 0.83 -> 0.49 s, measured)."""
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if enabled:
            gc.enable()


def numba_cache_dir(home: str | os.PathLike, sources: Iterable[str | os.PathLike],
                    numba_version: str) -> str | None:
    """The cache folder ``<home>/__pycache__/numba-<hash of sources>`` (created), or
    None (no caching) where it cannot be written.

    Parameters
    ----------
    home : path
        The folder of the compiling module.
    sources : paths
        Every source file whose functions the kernel inlines (its own module too).
    numba_version : str
        ``numba.__version__``: a new numba does not read an old cache.
    """
    h = hashlib.sha1(numba_version.encode())
    for mod in sources:
        h.update(Path(mod).read_bytes())
    d = Path(home) / "__pycache__" / f"numba-{h.hexdigest()[:16]}"
    try:
        d.mkdir(parents=True, exist_ok=True)
        for old in d.parent.glob("numba-*"):   # caches of earlier sources
            if old != d:
                shutil.rmtree(old, ignore_errors=True)
    except OSError:
        return None
    return str(d) if os.access(d, os.W_OK) else None


def rebound(f: Callable, namespace: dict, name: str | None = None) -> Callable:
    """``f``'s code with ``namespace`` as its globals, so that the functions it calls are
    the namespace's (the compiled ones): how a pure function of the NumPy path is
    compiled for numba without a second copy. ``name`` renames it (its ``__qualname__``
    too); ``f``'s defaults, closure and module are kept."""
    g = types.FunctionType(f.__code__, namespace, name or f.__name__, f.__defaults__,
                           f.__closure__)
    g.__module__ = f.__module__
    g.__qualname__ = name or f.__qualname__
    return g
