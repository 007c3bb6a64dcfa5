"""An opt-in cache of parsed MAD-X files, keyed by their content.

Parsing is most of the time of loading a large file (the 2.8 MB LHC sequence); the
statements it gives depend only on the text, the file name (it travels in every
position) and the front end. This cache stores them, pickled and compressed, under a key
``sha256(text, file name, front-end fingerprint)``; the fingerprint hashes madcrab's
version, the Python version, the grammar ``madx.lark`` and the front end's source
(``parser.py``, ``_front_fast.py``, ``ast.py``), so a changed grammar or front end never
serves old statements.

It is never used by default: ``madcrab.load(..., cache=True)`` (or a folder), or the
environment variable ``MADCRAB_CACHE=folder``. The default folder is
``$XDG_CACHE_HOME/madcrab`` or ``~/.cache/madcrab``. An entry that cannot be read
(corrupt, truncated, other format) is ignored and written again; a folder that cannot be
written only costs the cache. Benchmarks of cold loading must not use it (the warm time
is reported separately).
"""

from __future__ import annotations

import gc
import hashlib
import os
import pickle
import sys
import tempfile
import zlib
from pathlib import Path

#: environment variable naming the cache folder (enables the cache)
ENV_VAR = "MADCRAB_CACHE"
_MAGIC = b"madcrab-parse-cache-1\n"
_fingerprint: str | None = None


def default_dir() -> Path:
    """``$XDG_CACHE_HOME/madcrab``, else ``~/.cache/madcrab``."""
    base = os.environ.get("XDG_CACHE_HOME")
    return Path(base if base else Path.home() / ".cache") / "madcrab"


def front_end_fingerprint() -> str:
    """Hash of what decides the parser's output: madcrab's version, Python's version,
    the grammar and the front end's source files."""
    global _fingerprint
    if _fingerprint is None:
        from .._version import __version__
        from .parser import grammar_path

        h = hashlib.sha256()
        h.update(f"{__version__}|{sys.version_info[:3]}|".encode())
        here = Path(__file__).resolve().parent
        for p in (grammar_path(), here / "parser.py", here / "_front_fast.py",
                  here / "ast.py"):
            try:
                h.update(p.read_bytes())
            except OSError:
                h.update(b"<missing " + p.name.encode() + b">")
        _fingerprint = h.hexdigest()
    return _fingerprint


def resolve(cache: bool | str | os.PathLike | None) -> ParseCache | None:
    """The cache a ``cache=`` argument asks for: ``None`` follows ``$MADCRAB_CACHE``
    (off when unset), ``False`` is off, ``True`` the default folder (or
    ``$MADCRAB_CACHE``), a path that folder."""
    if cache is None:
        env = os.environ.get(ENV_VAR)
        return ParseCache(Path(env).expanduser()) if env else None
    if cache is False:
        return None
    if cache is True:
        env = os.environ.get(ENV_VAR)
        return ParseCache(Path(env).expanduser() if env else default_dir())
    return ParseCache(Path(cache).expanduser())


class ParseCache:
    """Parsed statements per file content in ``folder`` (see the module docstring).

    Attributes
    ----------
    hits, misses : int
        Files served from the cache / parsed (and stored) since creation.
    """

    def __init__(self, folder: str | os.PathLike):
        self.folder = Path(folder)
        self.hits = 0
        self.misses = 0

    def key(self, text: str, filename: str) -> str:
        """Hex key of ``text`` read as ``filename`` by the current front end."""
        h = hashlib.sha256(front_end_fingerprint().encode())
        h.update(b"\0" + filename.encode("utf-8", "surrogatepass") + b"\0")
        h.update(text.encode("utf-8", "surrogatepass"))
        return h.hexdigest()

    def path(self, key: str) -> Path:
        return self.folder / key[:2] / f"{key}.pickle.z"

    def parse(self, text: str, filename: str) -> list:
        """The statements of ``text`` (as :func:`madcrab.madx.parser.parse`), from the
        cache when an entry for this content exists, else parsed and stored."""
        from .parser import parse

        key = self.key(text, filename)
        statements = self._read(key)
        if statements is not None:
            self.hits += 1
            return statements
        self.misses += 1
        statements = parse(text, filename, whole_file=True)
        self._write(key, statements)
        return statements

    def _read(self, key: str) -> list | None:
        try:
            data = self.path(key).read_bytes()
        except OSError:
            return None
        if not data.startswith(_MAGIC):
            return None
        # Unpickling makes ~10^6 small objects: the cyclic collector would run many
        # times over them (5x the time); they hold no cycles.
        was_enabled = gc.isenabled()
        gc.disable()
        try:
            stored_key, statements = pickle.loads(zlib.decompress(data[len(_MAGIC):]))
        except Exception:  # noqa: BLE001 - any damage means: parse again
            return None
        finally:
            if was_enabled:
                gc.enable()
        if stored_key != key or not isinstance(statements, list):
            return None
        return statements

    def _write(self, key: str, statements: list) -> None:
        target = self.path(key)
        was_enabled = gc.isenabled()
        gc.disable()
        try:
            blob = _MAGIC + zlib.compress(
                pickle.dumps((key, statements), protocol=pickle.HIGHEST_PROTOCOL), 1)
        except Exception:  # noqa: BLE001 - e.g. too deep to pickle: just not cached
            return
        finally:
            if was_enabled:
                gc.enable()
        try:
            target.parent.mkdir(parents=True, exist_ok=True)
            # Write aside and rename: a reader never sees half an entry.
            fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=".tmp-")
            try:
                with os.fdopen(fd, "wb") as f:
                    f.write(blob)
                os.replace(tmp, target)
            except BaseException:
                try:
                    os.unlink(tmp)
                except OSError:
                    pass
                raise
        except OSError:
            return  # a read-only or full disk only costs the cache
