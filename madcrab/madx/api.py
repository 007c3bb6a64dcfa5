"""The public reading API: :func:`load` (files) and :func:`loads` (text)."""

from __future__ import annotations

import gc
import os
from collections.abc import Iterable
from pathlib import Path

from .._jit_cache import paused_gc
from ..errors import (
    MadxError,
    MadxFileError,
)
from ..lattice import Lattice
from ._session import (
    _StopAll,
    _StopFile,
)
from .interpreter import Interpreter


def _run_and_build(interp: Interpreter, runner, sequence: str | None) -> Lattice:
    # Reading and expanding a big lattice makes ~10^6 small objects without cycles (the
    # statements, element definitions, elements): with the cyclic collector running, each
    # of its full passes walks all of them (LHC 2024: the interpreter's 0.55 s were
    # 0.2 s without it, measured). It is paused for the whole load, and makes one full
    # pass at the end (inside the load: the load benchmark counts it): otherwise the
    # objects of the load, all still in the youngest generation, are walked by the
    # first collections of whatever comes next (young passes, then a full pass, in the
    # first twiss). Collector time of load + first twiss, measured in one process
    # loading the big rings in turn: LHC 2024 0.83 -> 0.26 s, HL-LHC 1.4 -> 0.43 s,
    # FCC-ee 0.56 -> 0.55 s, LEP 0.26 -> 0.46 s (a full pass walks the rings before).
    # A small load (fewer new objects than _FULL_PASS_AFTER: the test programs, a scan's
    # small rings) is left to the collector's young passes, cheap for it, instead of a
    # full pass over the whole process each time.
    # The full pass is made before the collector is back: once back, its first young
    # pass would walk every new object (all in the youngest generation) once more.
    enabled = gc.isenabled()
    with paused_gc():
        lattice = _run_and_build_unpaused(interp, runner, sequence)
        if enabled and gc.get_count()[0] > _FULL_PASS_AFTER:
            gc.collect()
    return lattice


#: objects made by a load (``gc.get_count()[0]``) beyond which it ends with a full pass
#: (SPS 2.2e4, LEP 4.8e4, LHC 2024 1.9e5)
_FULL_PASS_AFTER = 20_000


def _run_and_build_unpaused(interp: Interpreter, runner, sequence: str | None) -> Lattice:
    try:
        runner()
    except _StopAll:
        pass
    except _StopFile:
        pass
    except RecursionError:
        raise MadxError("input nested too deeply (recursion limit)") from None
    try:
        return interp.lattice(sequence)
    except RecursionError:
        raise MadxError("an expression or sequence is nested too deeply to evaluate "
                        "(recursion limit)") from None


def load(path_or_paths: str | os.PathLike | Iterable, sequence: str | None = None,
         strict: bool = False, cwd: str | os.PathLike | None = None,
         cache: bool | str | os.PathLike | None = None) -> Lattice:
    """Read MAD-X files and expand one sequence into a :class:`~madcrab.lattice.Lattice`.

    Parameters
    ----------
    path_or_paths : path or list of paths
        Files read in order, as if CALLed one after the other.
    sequence : str, optional
        Sequence (or line) to expand; default: the last USEd one, else the only one.
    strict : bool
        Turn every warning (unknown class or attribute, undefined variable, skipped
        command, ...) into an error.
    cwd : path, optional
        Working directory against which ``CALL`` resolves relative names; default the
        folder of the first file.
    cache : bool or path, optional
        Keep the parsed statements of each file in a cache keyed by the file's content
        (:mod:`madcrab.madx.parse_cache`): ``True`` for ``$XDG_CACHE_HOME/madcrab`` (or
        ``~/.cache/madcrab``), a path for that folder, ``False`` never. Default: only
        when the environment variable ``MADCRAB_CACHE`` names a folder.

    Raises
    ------
    MadxError
        Or a subclass: syntax, names, cycles, files, sequence overlaps.
    """
    if isinstance(path_or_paths, (str, os.PathLike)):
        paths = [path_or_paths]
    else:
        paths = list(path_or_paths)
    if not paths:
        raise MadxFileError("no file given")
    if cwd is None:
        cwd = Path(paths[0]).resolve().parent
    interp = Interpreter(strict=strict, cwd=cwd, cache=cache)

    def runner():
        for p in paths:
            # Top-level paths are the caller's (relative to the process directory).
            interp.run_file(p, None, base=Path.cwd())

    return _run_and_build(interp, runner, sequence)


def loads(text: str, sequence: str | None = None, strict: bool = False,
          cwd: str | os.PathLike | None = None, filename: str = "<string>",
          cache: bool | str | os.PathLike | None = None) -> Lattice:
    """Like :func:`load` for MAD-X text; ``CALL`` resolves against ``cwd`` (default the
    current directory). ``cache`` applies to the CALLed files (``text`` itself is
    always parsed)."""
    interp = Interpreter(strict=strict, cwd=cwd, cache=cache)
    return _run_and_build(interp, lambda: interp.run_text(text, filename), sequence)
