"""What the fast front end compiles, kept across processes as Python keeps bytecode.

The fast front end (:mod:`madcrab.madx._front_fast`) generates, per statement shape of
the files it reads, a regular expression and a few Python functions. Compiling them is
most of a process's first-statement cost (LHC 2024: 39 regular expressions, 0.07 s, and
90 functions, 0.04 s, of a 1.0 s load). :class:`KeptCompilations` keeps the results
of both compilers, keyed by their exact input (the pattern and its flags, the source
text), one file per entry in a folder of the package's ``__pycache__``:

- a function: its code object, by :mod:`marshal`, as a ``.pyc`` file holds it;
- a regular expression: what Python's own compiler (``re._compiler.compile``) hands to
  ``_sre.compile``, so that a kept pattern is the object ``re.compile`` makes.

The folder is valid for one Python build only (its bytecode and regular-expression
engine: ``importlib.util.MAGIC_NUMBER``, ``_sre.MAGIC``, ``sys.version``, in its name);
an unreadable or damaged entry is compiled again. Nothing in it comes from the files
read but which shapes they have: a kept entry is what compiling its key gives anyway,
so what is parsed never depends on it. A process reads only the entries it asks for;
the folder keeps the :data:`MAX_ENTRIES` last used. ``MADCRAB_KEEP_COMPILED=0`` turns
it off (:func:`default_path`).
"""

from __future__ import annotations

import hashlib
import importlib.util
import marshal
import os
import re
import shutil
import sys
import types
from pathlib import Path

#: entries kept at most (the least recently used go first): about 4 kB each
MAX_ENTRIES = 3000

try:  # CPython's regular-expression compiler, in two steps (see _compile_regex)
    import _sre
    from re import _compiler as _re_compiler
    from re import _parser as _re_parser
    _ENGINE = (importlib.util.MAGIC_NUMBER, _sre.MAGIC, _sre.CODESIZE, sys.version)
except (ImportError, AttributeError):  # pragma: no cover - another Python: keep functions only
    _sre = None
    _ENGINE = (importlib.util.MAGIC_NUMBER, None, None, sys.version)


def engine_tag() -> str:
    """What the kept entries are valid for (part of the folder's name)."""
    return hashlib.sha1(repr(_ENGINE).encode()).hexdigest()[:12]


def default_path() -> Path | None:
    """``madcrab/madx/__pycache__/front-end-<python tag>-<engine tag>`` (created; the
    folders of other engines removed), or None (nothing kept) when
    ``MADCRAB_KEEP_COMPILED=0`` or it cannot be written. The ``__pycache__`` is where
    this module's bytecode goes (``PYTHONPYCACHEPREFIX`` moves it, for a read-only
    installation)."""
    if os.environ.get("MADCRAB_KEEP_COMPILED", "1") == "0":
        return None
    cache = Path(importlib.util.cache_from_source(__file__)).parent
    folder = cache / f"front-end-{sys.implementation.cache_tag}-{engine_tag()}"
    try:
        if not folder.is_dir():
            folder.mkdir(parents=True, exist_ok=True)
            for old in cache.glob(f"front-end-{sys.implementation.cache_tag}-*"):
                if old != folder:   # an earlier build of this Python
                    shutil.rmtree(old, ignore_errors=True)
    except OSError:
        return None
    return folder if os.access(folder, os.W_OK) else None


def _key(kind: str, text: str, flags: int = 0) -> str:
    return hashlib.blake2b(f"{kind}\0{flags}\0{text}".encode(), digest_size=16).hexdigest()


def _compile_regex(pattern: str, flags: int) -> tuple[re.Pattern, tuple | None]:
    """``re.compile(pattern, flags)`` and the arguments it gave ``_sre.compile`` (None
    where they cannot be had): the steps of ``re._compiler.compile``."""
    if _sre is not None:
        try:
            tree = _re_parser.parse(pattern, flags)
            code = _re_compiler._code(tree, flags)
            groupindex = dict(tree.state.groupdict)
            indexgroup = [None] * tree.state.groups
            for name, i in groupindex.items():
                indexgroup[i] = name
            # plain ints (the compiler's opcodes are an int subclass) for marshal
            made = (int(flags | tree.state.flags), [int(c) for c in code],
                    int(tree.state.groups - 1), groupindex, tuple(indexgroup))
            regex = _sre.compile(pattern, *made)
            return regex, made
        except re.error:
            raise
        except Exception:  # noqa: BLE001 - another engine's internals: not kept
            pass
    return re.compile(pattern, flags), None  # pragma: no cover - see above


class KeptCompilations:
    """Compiled regular expressions and code objects by their exact input, read from
    and written to the folder ``path`` (None: kept in this process only).

    Parameters
    ----------
    path : Path or None
        The folder (:func:`default_path`).
    """

    def __init__(self, path: Path | None):
        self.path = path
        self._new: dict[str, bytes] = {}
        self._pruned = False
        #: requests answered from the folder, and compiled here (for tests and benchmarks)
        self.hits = 0
        self.misses = 0

    def _get(self, key: str) -> bytes | None:
        got = self._new.get(key)
        if got is not None or self.path is None:
            return got
        entry = self.path / key
        try:
            got = entry.read_bytes()
        except OSError:
            return None
        try:
            os.utime(entry)   # used now: kept longer (see _prune)
        except OSError:       # another user's entry: read all the same
            pass
        return got

    def has_regex(self, pattern: str, flags: int = 0) -> bool:
        """Whether :meth:`regex` of these arguments is kept (compiles nothing)."""
        if _sre is None:  # pragma: no cover - see _compile_regex
            return False
        key = _key("re", pattern, int(flags))
        return key in self._new or (self.path is not None and (self.path / key).is_file())

    def regex(self, pattern: str, flags: int = 0) -> re.Pattern:
        """``re.compile(pattern, flags)`` (an ``re.error`` as it raises it)."""
        flags = int(flags)
        key = _key("re", pattern, flags)
        got = self._get(key)
        if got is not None and _sre is not None:
            try:
                regex = _sre.compile(pattern, *marshal.loads(got))
                self.hits += 1
                return regex
            except Exception:  # noqa: BLE001 - damaged entry: compiled again
                pass
        self.misses += 1
        regex, made = _compile_regex(pattern, flags)
        if made is not None:
            try:
                self._new[key] = marshal.dumps(made)
            except ValueError:  # pragma: no cover - not plain data: not kept
                pass
        return regex

    def code(self, source: str, filename: str) -> types.CodeType:
        """``compile(source, filename, "exec")``."""
        key = _key("py", f"{filename}\0{source}")
        got = self._get(key)
        if got is not None:
            try:
                code = marshal.loads(got)
                if type(code) is types.CodeType and code.co_filename == filename:
                    self.hits += 1
                    return code
            except Exception:  # noqa: BLE001 - damaged entry: compiled again
                pass
        self.misses += 1
        code = compile(source, filename, "exec")
        self._new[key] = marshal.dumps(code)
        return code

    def save(self) -> None:
        """Write the new entries, each to a temporary file renamed over its own (a
        process reading it meanwhile reads the old or the new, both right)."""
        if not self._new or self.path is None:
            return
        try:
            for key, data in self._new.items():
                tmp = self.path / f"{key}.{os.getpid()}.tmp"
                tmp.write_bytes(data)
                os.replace(tmp, self.path / key)
        except OSError:  # read-only or full: kept in this process only
            return
        self._new = {}
        if not self._pruned:
            self._pruned = True
            self._prune()

    def _prune(self) -> None:
        """Past :data:`MAX_ENTRIES`, remove the least recently used (by modification
        time, which a read renews) down to three quarters of it."""
        try:
            entries = [e for e in os.scandir(self.path) if e.is_file()]
            if len(entries) <= MAX_ENTRIES:
                return
            entries.sort(key=lambda e: e.stat().st_mtime_ns)
            for e in entries[:len(entries) - MAX_ENTRIES * 3 // 4]:
                os.unlink(e.path)
        except OSError:  # another process pruning too
            pass
