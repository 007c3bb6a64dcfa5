"""numba's plumbing shared by the compiled engines (ground floor; no physics): where a
kernel is cached, pure functions rebound to a namespace of compiled ones, and the cycle
collector paused while compiled code and plans are built.

numba checks only the stamp of a function's own file, so a kernel rebuilt from pure
functions of other modules (``elements/_steps.py``, ``fields.py``, ...) must not outlive
a change of those sources: the cache folder is keyed on their bytes and numba's version,
and the folders of earlier sources are removed.

A kernel the optics need in every process (the orbit engine) is also kept as its
machine code and loaded with llvmlite alone (:func:`save_native`, :func:`load_native`),
without starting numba; where the system has a C compiler, that machine code is also
linked once into a shared library, which ctypes loads without llvmlite
(:func:`link_shared`, :func:`load_shared`).
"""

from __future__ import annotations

import gc
import hashlib
import os
import platform
import shlex
import shutil
import struct
import subprocess
import sys
import tempfile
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
                    numba_version: str, prefix: str = "numba") -> str | None:
    """The cache folder ``<home>/__pycache__/<prefix>-<hash of sources>`` (created),
    or None (no caching) where it cannot be written.

    Parameters
    ----------
    home : path
        The folder of the compiling module.
    sources : paths
        Every source file whose functions the kernel inlines (its own module too).
    numba_version : str
        ``numba.__version__``: a new numba does not read an old cache (native objects
        carry :func:`native_key` in their file names instead: ``""`` here).
    prefix : str
        ``"numba"`` for numba's cache, ``"native"`` for :func:`save_native`'s objects;
        the folders of earlier sources with the same prefix are removed.
    """
    h = hashlib.sha1(numba_version.encode())
    for mod in sources:
        h.update(Path(mod).read_bytes())
    d = Path(home) / "__pycache__" / f"{prefix}-{h.hexdigest()[:16]}"
    try:
        d.mkdir(parents=True, exist_ok=True)
        for old in d.parent.glob(f"{prefix}-*"):   # caches of earlier sources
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


# ---------------------------------------------------------------------- native code
# A numba ``cfunc`` kept as its machine code (an ELF object file) and loaded with
# llvmlite alone: numba's own cache needs numba started in the process (its import and
# its compiler's registries, NRT, typing tables, scipy.linalg for BLAS: about 0.6 s,
# measured), while the object loads in ~0.01 s after llvmlite's import (~0.07 s).

#: a function for the numba runtime's symbols the object names on paths it never takes
#: (exception reports of the cfunc wrapper, freeing memory numba allocated: the entry
#: points below allocate nothing and raise nothing). Reaching one cannot go on (numba's
#: runtime is not there): it writes :data:`_UNREACHABLE_MESSAGE` to stderr and aborts.
#: The message goes by its address as an integer (no pointer type: LLVM's IR spells
#: those differently from version to version; the C calling convention passes both
#: alike).
_UNREACHABLE_IR = """
declare void @abort()
declare i64 @write(i32, i64, i64)
define void @madcrab_native_unreachable() {{
  %written = call i64 @write(i32 2, i64 {address}, i64 {size})
  call void @abort()
  unreachable
}}
"""
_UNREACHABLE_MESSAGE = (
    b"\nmadcrab: the orbit engine's kept machine code (madcrab/tracking/__pycache__/"
    b"native-*) called numba's runtime, which this process did not start. Remove that "
    b"folder (numba then compiles the engine) and report this, with the lattice.\n")
#: prefixes of those numba runtime symbols (every other one must resolve in the process)
_RUNTIME_PREFIXES = ("numba_", "NRT_")
_ENGINE: list = []   # the llvmlite MCJIT engine holding the loaded objects (and the message)


def _hash_files(h, files: Iterable[str | os.PathLike]) -> None:
    """Feed each file's bytes to the hash ``h`` (its name where it cannot be read)."""
    for f in files:
        try:
            h.update(Path(f).read_bytes())
        except OSError:
            h.update(str(f).encode())


def native_key(version_files: Iterable[str | os.PathLike]) -> str:
    """What a native object depends on besides its sources (see
    :func:`numba_cache_dir`): the bytes of ``version_files`` (numba's ``_version.py``),
    llvmlite's version and the host processor's name and features (the code is
    compiled for them)."""
    import llvmlite
    import llvmlite.binding as llvm

    h = hashlib.sha1(llvmlite.__version__.encode())
    _hash_files(h, version_files)
    h.update(llvm.get_host_cpu_name().encode())
    h.update(llvm.get_host_cpu_features().flatten().encode())
    return h.hexdigest()[:16]


def save_native(path: str | os.PathLike, symbol: str, obj: bytes) -> None:
    """Write the object file ``obj`` whose entry point is ``symbol`` to ``path`` (the
    symbol's name on the first line), atomically; an unwritable place is skipped."""
    path = Path(path)
    tmp = path.with_suffix(f".{os.getpid()}.tmp")
    try:
        tmp.write_bytes(symbol.encode() + b"\n" + obj)
        os.replace(tmp, path)
    except OSError:
        tmp.unlink(missing_ok=True)


def load_native(path: str | os.PathLike) -> int | None:
    """The address of the entry point of the object file at ``path`` (written by
    :func:`save_native`), linked into this process by llvmlite; None when there is no
    such file, or a symbol it needs is not in the process (the caller compiles)."""
    try:
        data = Path(path).read_bytes()
    except OSError:
        return None
    symbol, _, obj = data.partition(b"\n")
    import llvmlite.binding as llvm

    try:
        undefined = _undefined_symbols(obj)
    except (ValueError, IndexError, struct.error):
        return None
    try:
        if not _ENGINE:
            try:
                llvm.initialize()   # llvmlite < 0.45 (numba < 0.62) needs it
            except RuntimeError:    # later ones initialise themselves and refuse it
                pass
            llvm.initialize_native_target()
            llvm.initialize_native_asmprinter()
            tm = llvm.Target.from_default_triple().create_target_machine(
                cpu=llvm.get_host_cpu_name(),
                features=llvm.get_host_cpu_features().flatten(), jit=True)
            import ctypes

            message = ctypes.create_string_buffer(_UNREACHABLE_MESSAGE)
            stub = _UNREACHABLE_IR.format(address=ctypes.addressof(message),
                                          size=len(_UNREACHABLE_MESSAGE))
            engine = llvm.create_mcjit_compiler(llvm.parse_assembly(stub), tm)
            engine.finalize_object()
            _ENGINE.extend([engine, message])   # the stub reads the message's bytes
        engine = _ENGINE[0]
        stub = engine.get_function_address("madcrab_native_unreachable")
        for name in undefined:   # the process's symbols (libm, Python's C API, numba's)
            if llvm.address_of_symbol(name):
                continue
            if not name.startswith(_RUNTIME_PREFIXES):
                return None
            llvm.add_symbol(name, stub)   # numba not started: its runtime is not reached
        engine.add_object_file(llvm.ObjectFileRef.from_data(obj))
        engine.finalize_object()
        return engine.get_function_address(symbol.decode()) or None
    except (RuntimeError, OSError, AttributeError, UnicodeDecodeError):
        return None   # another llvmlite API, an object it refuses: the caller compiles


def _undefined_symbols(obj: bytes) -> list[str]:
    """Names of the undefined symbols of a 64-bit little-endian ELF object file (its
    ``SHT_SYMTAB`` entries in section 0)."""
    if obj[:4] != b"\x7fELF" or obj[4] != 2 or obj[5] != 1:
        raise ValueError("not a 64-bit little-endian ELF object")
    (shoff,) = struct.unpack_from("<Q", obj, 0x28)
    shentsize, shnum = struct.unpack_from("<HH", obj, 0x3A)
    sections = [struct.unpack_from("<IIQQQQIIQQ", obj, shoff + i * shentsize)
                for i in range(shnum)]
    names = []
    for _, kind, _, _, offset, size, link, _, _, entsize in sections:
        if kind != 2:   # SHT_SYMTAB
            continue
        strings = sections[link][4]
        for j in range(size // entsize):
            name, _, _, shndx, _, _ = struct.unpack_from("<IBBHQQ", obj, offset + j * entsize)
            if shndx == 0 and name:
                end = obj.index(b"\0", strings + name)
                names.append(obj[strings + name:end].decode())
    return names


# ------------------------------------------------------------------- shared library
# The same machine code, emitted position-independent and linked once by the system's
# C compiler into a shared library that ctypes loads: no llvmlite in the process
# (importing llvmlite.binding and linking the object took 0.04 s of the SPS's first
# twiss, loading the library 0.2 ms, measured). Without a compiler, or without
# /proc/cpuinfo to name the processor by, the object file above is the way.

#: the /proc/cpuinfo fields that name a processor and its instruction sets (x86 and
#: Arm spellings); its clock, cache and microcode lines change without changing the code
_CPU_FIELDS = frozenset({"vendor_id", "cpu family", "model", "model name", "flags",
                         "CPU implementer", "CPU architecture", "CPU variant", "CPU part",
                         "Features", "isa", "uarch", "cpu"})
#: the shared library's entry point: the address of the kept symbol
_ENTRY = "madcrab_native_entry"
_LIBRARIES: list = []   # the loaded shared libraries (never closed)


def host_key(version_files: Iterable[str | os.PathLike],
             cpuinfo: str | os.PathLike = "/proc/cpuinfo") -> str | None:
    """What a shared library of :func:`link_shared` depends on besides its sources, read
    without llvmlite: the bytes of ``version_files`` (numba's and llvmlite's
    ``_version.py``), Python's version, the machine, and the first processor's
    identity and instruction sets from ``cpuinfo``. None where that file is not, or
    names no processor (the caller takes the object file of :func:`load_native`)."""
    try:
        first = Path(cpuinfo).read_text().split("\n\n", 1)[0]
    except (OSError, UnicodeDecodeError):
        return None
    cpu = [ln for ln in first.splitlines() if ln.split(":", 1)[0].strip() in _CPU_FIELDS]
    if not cpu:
        return None
    h = hashlib.sha1(f"{sys.version}|{platform.machine()}".encode())
    _hash_files(h, version_files)
    h.update("\n".join(cpu).encode())
    return h.hexdigest()[:16]


def position_independent_object(library) -> bytes | None:
    """The machine code of a numba code library (a cfunc's ``_library``), emitted for
    this processor as numba's JIT does but position-independent (numba's JIT objects
    are not, and cannot go into a shared library); None if numba's API differs."""
    try:
        import llvmlite.binding as llvm

        module = llvm.parse_bitcode(library.serialize_using_bitcode()[2])
        tm = llvm.Target.from_default_triple().create_target_machine(
            cpu=llvm.get_host_cpu_name(), features=llvm.get_host_cpu_features().flatten(),
            opt=3, reloc="pic", codemodel="default")
        return tm.emit_object(module)
    except (AttributeError, RuntimeError, TypeError, ValueError):
        return None


def _stub_source(symbol: str, undefined: Iterable[str]) -> str:
    """C source of what the shared library adds to the object: :data:`_ENTRY`, and the
    numba runtime symbols as functions that say why they stop (see
    :data:`_UNREACHABLE_MESSAGE`) and abort."""
    message = "".join(f"\\{b:03o}" for b in _UNREACHABLE_MESSAGE)
    lines = ["#include <stdlib.h>", "#include <unistd.h>",
             f'static const char message[] = "{message}";',
             "void madcrab_native_unreachable(void) {",
             "    if (write(2, message, sizeof message - 1) < 0) {}",
             "    abort();", "}",
             f'extern char madcrab_kept_entry[] __asm__("{symbol}");',
             f"void *{_ENTRY}(void) {{ return (void *)madcrab_kept_entry; }}"]
    lines += [f"void {n}(void) {{ madcrab_native_unreachable(); }}"
              for n in sorted(set(undefined)) if n.startswith(_RUNTIME_PREFIXES)]
    return "\n".join(lines) + "\n"


def link_shared(path: str | os.PathLike, symbol: str, obj: bytes | None) -> bool:
    """Link the position-independent object ``obj`` (entry point ``symbol``) into the
    shared library ``path`` with the system's C compiler (``$CC``, else ``cc``), written
    atomically; False (nothing written) without a compiler, or when it fails."""
    if not obj or not all(c.isalnum() or c in "._$" for c in symbol):
        return False
    cc = shlex.split(os.environ.get("CC", "")) or [shutil.which("cc") or ""]
    if not cc[0]:
        return False
    path = Path(path)
    tmp = path.with_suffix(f".{os.getpid()}.tmp")
    try:
        undefined = _undefined_symbols(obj)
        with tempfile.TemporaryDirectory() as d:
            (Path(d) / "kept.o").write_bytes(obj)
            (Path(d) / "stub.c").write_text(_stub_source(symbol, undefined))
            done = subprocess.run([*cc, "-shared", "-fPIC", "-O1", "-o", str(tmp),
                                   "kept.o", "stub.c", "-lm"], cwd=d, capture_output=True,
                                  timeout=300, check=False)
        if done.returncode != 0:
            tmp.unlink(missing_ok=True)
            return False
        os.replace(tmp, path)
        return True
    except (OSError, ValueError, IndexError, struct.error, subprocess.SubprocessError):
        tmp.unlink(missing_ok=True)
        return False


def load_shared(path: str | os.PathLike) -> int | None:
    """The address of the entry point of the shared library at ``path`` (written by
    :func:`link_shared`), loaded by ctypes; None when there is no such file or it does
    not load (the caller takes the object file)."""
    import ctypes

    try:
        lib = ctypes.CDLL(str(path))
        entry = getattr(lib, _ENTRY)
    except (OSError, AttributeError):
        return None
    entry.restype = ctypes.c_void_p
    entry.argtypes = []
    _LIBRARIES.append(lib)
    return entry() or None
