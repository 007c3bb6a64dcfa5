"""What the fast front end compiles, kept across processes as Python keeps bytecode.

The fast front end (:mod:`madcrab.madx._front_fast`) generates, per statement shape of
the files it reads, a regular expression and a few Python functions. Compiling them is
most of a process's first-statement cost (LHC 2024: 39 regular expressions, 0.07 s, and
90 functions, 0.04 s, of a 1.0 s load). :class:`KeptCompilations` keeps the results
of both compilers, keyed by their exact input (the pattern and its flags, the source
text), in one file of the package's ``__pycache__``:

- a function: its code object, by :mod:`marshal`, as a ``.pyc`` file holds it;
- a regular expression: what Python's own compiler (``re._compiler.compile``) hands to
  ``_sre.compile``, so that a kept pattern is the object ``re.compile`` makes.

The file is valid for one Python build only (its bytecode and regular-expression
engine: ``importlib.util.MAGIC_NUMBER``, ``_sre.MAGIC``, ``sys.version``); any other,
unreadable or missing file is taken as empty. Nothing in it comes from the files read
but which shapes they have: a kept entry is what compiling its key gives anyway, so
what is parsed never depends on the file. ``MADCRAB_KEEP_COMPILED=0`` turns it off
(:func:`default_path`).
"""

from __future__ import annotations

import hashlib
import importlib.util
import marshal
import os
import re
import sys
import types
from pathlib import Path

#: entries kept at most (the oldest go first): about 2 kB each
MAX_ENTRIES = 4000

try:  # CPython's regular-expression compiler, in two steps (see _compile_regex)
    import _sre
    from re import _compiler as _re_compiler
    from re import _parser as _re_parser
    _ENGINE = (importlib.util.MAGIC_NUMBER, _sre.MAGIC, _sre.CODESIZE, sys.version)
except (ImportError, AttributeError):  # pragma: no cover - another Python: keep functions only
    _sre = None
    _ENGINE = (importlib.util.MAGIC_NUMBER, None, None, sys.version)


def default_path() -> Path | None:
    """``madcrab/madx/__pycache__/front-end.<python tag>.marshal``, or None (nothing
    kept) when ``MADCRAB_KEEP_COMPILED=0`` or the folder cannot be written."""
    if os.environ.get("MADCRAB_KEEP_COMPILED", "1") == "0":
        return None
    folder = Path(__file__).parent / "__pycache__"
    try:
        folder.mkdir(exist_ok=True)
    except OSError:
        return None
    if not os.access(folder, os.W_OK):
        return None
    return folder / f"front-end.{sys.implementation.cache_tag}.marshal"


def _key(kind: str, text: str, flags: int = 0) -> bytes:
    return hashlib.blake2b(f"{kind}\0{flags}\0{text}".encode(), digest_size=16).digest()


def _read(path: Path) -> dict:
    try:
        engine, entries = marshal.loads(path.read_bytes())
    except Exception:  # noqa: BLE001 - missing, another Python's, damaged: empty
        return {}
    return entries if engine == _ENGINE and type(entries) is dict else {}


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
    and written to ``path`` (None: kept in this process only).

    Parameters
    ----------
    path : Path or None
        The file (:func:`default_path`); read at the first request.
    """

    def __init__(self, path: Path | None):
        self.path = path
        self._entries: dict[bytes, bytes] | None = None
        self._new: dict[bytes, bytes] = {}
        #: requests answered from the file, and compiled here (for tests and benchmarks)
        self.hits = 0
        self.misses = 0

    def _get(self, key: bytes) -> bytes | None:
        if self._entries is None:
            self._entries = _read(self.path) if self.path is not None else {}
        got = self._entries.get(key)
        return got if got is not None else self._new.get(key)

    def has_regex(self, pattern: str, flags: int = 0) -> bool:
        """Whether :meth:`regex` of these arguments is kept (compiles nothing)."""
        return _sre is not None and self._get(_key("re", pattern, int(flags))) is not None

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
        """Write the new entries (with the file's current ones, which other processes
        may have added meanwhile): to a temporary file, then renamed over it."""
        if not self._new or self.path is None:
            return
        entries = _read(self.path)
        entries.update(self._new)
        if len(entries) > MAX_ENTRIES:
            entries = dict(list(entries.items())[-MAX_ENTRIES:])
        tmp = self.path.with_name(f"{self.path.name}.{os.getpid()}.tmp")
        try:
            tmp.write_bytes(marshal.dumps((_ENGINE, entries)))
            os.replace(tmp, self.path)
        except OSError:  # read-only or full: kept in this process only
            try:
                tmp.unlink(missing_ok=True)
            except OSError:
                pass
            return
        self._entries = entries
        self._new = {}
