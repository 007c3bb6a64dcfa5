"""The compiled engine: a run of kernels' operations, one particle at a time (numba).

:func:`compile_program` turns consecutive :class:`~madcrab.elements._steps.OpsKernel`
kernels into a program (operation codes, a parameter table, and after which operation
the aperture is checked and which element a loss is charged to); :func:`run_program`
takes every particle through the whole program with its six coordinates in registers,
calling the same step functions as the NumPy kernels (:mod:`madcrab.elements._steps`,
compiled here by numba). A particle beyond the aperture (or with a non-finite ``x`` or
``y``) stops there: its coordinates are those after the step that lost it, as in the
NumPy path.

The closed-orbit engine :func:`_run_orbit` is also compiled as a C entry point
(:func:`_orbit_entry`) whose machine code is kept on disk and loaded by llvmlite alone
(:func:`orbit_engine`): the optics of a process do not start numba (~0.6 s).

numba is optional: without it (or for arrays that are not NumPy float64, e.g. CuPy)
the tracker applies the kernels on whole arrays instead (:data:`AVAILABLE` is False).
"""

from __future__ import annotations

import importlib.util

import numpy as np

from .._jit_cache import (
    host_key,
    link_shared,
    load_native,
    load_shared,
    native_key,
    numba_cache_dir,
    paused_gc,
    position_independent_object,
    rebound,
    save_native,
)
from ..elements import _steps
from ..errors import MadcrabError
from . import aperture as _aperture

#: True when the compiled engine can run. numba itself is imported, and the engine
#: built, on first use (:func:`_ensure_compiled`): the optics import this package for
#: ``track_orbit`` and need not pay numba's import (0.35 s) for it.
AVAILABLE = importlib.util.find_spec("numba") is not None
numba = None
_built = False          # the tracking engine (_run and its per-step loops)
_steps_built = False    # the compiled steps and helpers alone
_orbit_built = False    # the orbit engine (_run_orbit)
#: particles per block of :func:`_run` (6 x 256 float64 = 12 kB, in the L1 cache)
BLOCK = 256


#: the sources compiled here (the caches are keyed on their bytes)
_SOURCES = (_steps.__file__, _aperture.__file__, __file__)


def _cache_dir() -> str | None:
    """numba's cache folder for the sources compiled here (see
    :func:`madcrab._jit_cache.numba_cache_dir`)."""
    from pathlib import Path

    return numba_cache_dir(Path(__file__).parent, _SOURCES, numba.__version__)


def _compiled(what: str) -> None:
    """numba versions of the steps (``what == "steps"``: each step is rebuilt over a
    namespace in which the helpers it calls are the compiled ones), of the tracking
    engine below (``"tracking"``) or of the orbit engine (``"orbit"``)."""
    cache = _cache_dir()
    saved = numba.config.CACHE_DIR
    numba.config.CACHE_DIR = cache or saved
    glob = globals()
    try:
        jit = numba.njit(cache=cache is not None, error_model="numpy")
        if what == "steps":
            ns = {"np": np}
            for f in (*_steps.HELPERS, *_steps.STEPS):
                ns[f.__name__] = jit(rebound(f, ns))
            for f in (*_steps.HELPERS, *_steps.STEPS):
                glob[f"_{f.__name__}"] = ns[f.__name__]
            glob["_inside"] = jit(_aperture.inside)
        elif what == "tracking":
            for f in _steps.STEPS:   # the loop of each step, compiled on its own
                name = f"_apply_{f.__name__}"
                glob[name] = jit(rebound(_apply, {"step": glob[f"_{f.__name__}"],
                                                  "_inside": glob["_inside"]}, name))
            for name in ("_body_block", "_refresh", "_run"):
                glob[name] = jit(glob[name])
        else:
            for name in ("_orbit_term", "_orbit_terms", "_element_terms", "_run_orbit"):
                glob[name] = jit(glob[name])
            glob["_carray"] = numba.carray
    finally:
        numba.config.CACHE_DIR = saved


#: the compiled steps and helpers (set by :func:`_compiled`; the engine below calls them)
_focus_series = _plane_functions = _body_transfer = _separator_functions = _inside = None
_drift_step = _body_step = _rotate_step = _edge_step = _mkick_step = None
_multipole_step = _rfkick_step = _crabkick_step = _matrix_step = _kick_step = None
_sextupole_orbit_step = _separator_step = None
_to_probe = _from_probe = _madx_affine_step = None
_apply_drift_step = _apply_body_step = _apply_rotate_step = _apply_edge_step = None
_apply_mkick_step = _apply_multipole_step = _apply_rfkick_step = None
_apply_crabkick_step = _apply_matrix_step = _apply_kick_step = None
_apply_separator_step = None

DRIFT, BODY, ROTATE, EDGE = _steps.DRIFT, _steps.BODY, _steps.ROTATE, _steps.EDGE
MKICK, MULTIPOLE, RFKICK = _steps.MKICK, _steps.MULTIPOLE, _steps.RFKICK
CRABKICK, MATRIX, KICK = _steps.CRABKICK, _steps.MATRIX, _steps.KICK
SXORBIT, SEPARATOR = _steps.SXORBIT, _steps.SEPARATOR
#: operations of the orbit engine alone (a misaligned element's second-order terms,
#: taken in its own frame, :class:`~madcrab.tracking.orbit.OrbitPlan`): ``ORBIT_MARK``
#: keeps the transverse orbit there (the element's entrance in its frame);
#: ``ORBIT_TERMS`` (``p = (e,)``) adds element ``e``'s second-order terms about it (or
#: takes its off-momentum map), which its end then does not; ``ORBIT_FRAME`` (``p`` of
#: :func:`~madcrab.elements._steps.madx_affine_step`) is a misaligned element's frame
#: change as MAD-X's TWISS moves its orbit (:meth:`~madcrab.elements.special.
#: _AffineMadx.orbit_step`): at fixed momentum in the probe's coordinates at the
#: particle's ``delta``, in 6-D on the canonical momenta
ORBIT_MARK, ORBIT_TERMS, ORBIT_FRAME = (len(_steps.STEPS), len(_steps.STEPS) + 1,
                                        len(_steps.STEPS) + 2)


def _apply(coords, p, j0, j1, lost, e, a2, ap):  # pragma: no cover - compiled
    """Template: ``step`` (bound to one compiled step of
    :data:`madcrab.elements._steps.STEPS` by :func:`_compiled`, one function per step)
    on the particles ``j0 .. j1-1`` still alive, then (``e >= 0``) the aperture check
    (:func:`madcrab.tracking.aperture.inside`, element row ``ap``) that charges a loss
    to element ``e``."""
    for j in range(j0, j1):
        if lost[j] >= 0:
            continue
        x, px, y, py, z, d = step(coords[0, j], coords[1, j], coords[2, j],  # noqa: F821
                                  coords[3, j], coords[4, j], coords[5, j], p)
        coords[0, j] = x
        coords[1, j] = px
        coords[2, j] = y
        coords[3, j] = py
        coords[4, j] = z
        coords[5, j] = d
        if e >= 0 and not _inside(x, y, a2, ap):
            lost[j] = e


def _refresh(coords, slots, s, j0, j1, tab):  # pragma: no cover - compiled
    """``tab[s, :, j - j0]``: the plane functions of slot ``s`` (strength, branch,
    sqrt|k|, length in ``slots[s]``) at the ``delta`` of particles ``j0 .. j1-1``."""
    for j in range(j0, j1):
        rpp = 1.0 / (1.0 + coords[5, j])
        f = _plane_functions(slots[s, 0], slots[s, 1], slots[s, 2], slots[s, 3], rpp)
        i = j - j0
        for m in range(6):
            tab[s, m, i] = f[m]


def _body_block(coords, p, j0, j1, lost, e, a2, ap, tab):  # pragma: no cover - compiled
    """:func:`~madcrab.elements._steps.body_step` on particles ``j0 .. j1-1`` with the
    planes' functions from ``tab`` (slots ``p[13]``, ``p[14]``), then the aperture."""
    sx = int(p[13])
    sy = int(p[14])
    for j in range(j0, j1):
        if lost[j] >= 0:
            continue
        i = j - j0
        fpx = (tab[sx, 0, i], tab[sx, 1, i], tab[sx, 2, i], tab[sx, 3, i],
               tab[sx, 4, i], tab[sx, 5, i])
        fpy = (tab[sy, 0, i], tab[sy, 1, i], tab[sy, 2, i], tab[sy, 3, i],
               tab[sy, 4, i], tab[sy, 5, i])
        x, px, y, py, z, d = _body_transfer(coords[0, j], coords[1, j], coords[2, j],
                                            coords[3, j], coords[4, j], coords[5, j],
                                            p, fpx, fpy)
        coords[0, j] = x
        coords[1, j] = px
        coords[2, j] = y
        coords[3, j] = py
        coords[4, j] = z
        coords[5, j] = d
        if e >= 0 and not _inside(x, y, a2, ap):
            lost[j] = e


def _run(coords, codes, params, check, apers, a2, lost, block, slots, ref_ptr,
         ref_slots):  # pragma: no cover - compiled
    """The program on blocks of ``block`` particles: within a block, operation after
    operation over its particles (independent particles keep the processor's pipelines
    full; the block stays in the L1 cache), each followed by the aperture check where
    ``check[k] >= 0`` (the circle ``a2`` and the element's row ``apers[k]``; a loss
    charged to element ``check[k]``; the particle stops there). Before operation ``k``
    the plane functions of the slots ``ref_slots[ref_ptr[k]:ref_ptr[k+1]]`` are
    computed for the block's particles."""
    n = coords.shape[1]
    nops = codes.shape[0]
    tab = np.empty((max(slots.shape[0], 1), 6, block))
    for j0 in range(0, n, block):
        j1 = min(j0 + block, n)
        for k in range(nops):
            for q in range(ref_ptr[k], ref_ptr[k + 1]):
                _refresh(coords, slots, ref_slots[q], j0, j1, tab)
            c = codes[k]
            p = params[k]
            e = check[k]
            ap = apers[k]
            if c == BODY:
                _body_block(coords, p, j0, j1, lost, e, a2, ap, tab)
            elif c == DRIFT:
                _apply_drift_step(coords, p, j0, j1, lost, e, a2, ap)
            elif c == ROTATE:
                _apply_rotate_step(coords, p, j0, j1, lost, e, a2, ap)
            elif c == EDGE:
                _apply_edge_step(coords, p, j0, j1, lost, e, a2, ap)
            elif c == MKICK:
                _apply_mkick_step(coords, p, j0, j1, lost, e, a2, ap)
            elif c == MULTIPOLE:
                _apply_multipole_step(coords, p, j0, j1, lost, e, a2, ap)
            elif c == RFKICK:
                _apply_rfkick_step(coords, p, j0, j1, lost, e, a2, ap)
            elif c == CRABKICK:
                _apply_crabkick_step(coords, p, j0, j1, lost, e, a2, ap)
            elif c == MATRIX:
                _apply_matrix_step(coords, p, j0, j1, lost, e, a2, ap)
            elif c == KICK:
                _apply_kick_step(coords, p, j0, j1, lost, e, a2, ap)
            elif c == SEPARATOR:
                _apply_separator_step(coords, p, j0, j1, lost, e, a2, ap)


def _orbit_terms(ea, a_, te, t, x0):  # pragma: no cover - compiled
    """``E + A x0 + T x0 x0`` of :func:`_run_orbit` (row ``a_`` of ``ea``, ``T =
    te[t]``), or ``T x0 x0`` alone for ``a_ < 0``; transverse, 4 values (a tuple: the
    orbit engine allocates nothing)."""
    return (_orbit_term(ea, a_, te, t, x0, 0), _orbit_term(ea, a_, te, t, x0, 1),
            _orbit_term(ea, a_, te, t, x0, 2), _orbit_term(ea, a_, te, t, x0, 3))


def _orbit_term(ea, a_, te, t, x0, a):  # pragma: no cover - compiled
    """Row ``a`` of :func:`_orbit_terms`."""
    acc = ea[a_, a] if a_ >= 0 else 0.0
    for b in range(4):
        if a_ >= 0:
            acc += ea[a_, 4 + 4 * a + b] * x0[b]
        for g in range(4):
            acc += te[t, a, b, g] * x0[b] * x0[g]
    return acc


def _element_terms(x, px, y, py, x0, t, a_, ea, te):  # pragma: no cover - compiled
    """The transverse orbit after an element's operations ``(x, px, y, py)`` with its
    second-order terms ``te[t]`` about its entrance orbit ``x0`` added where
    ``max |x0| > 1e-7`` (``t >= 0``), or its off-momentum map ``E + A x0 + T x0 x0``
    (``a_ >= 0``) instead (see :func:`_run_orbit`)."""
    if a_ >= 0:
        return _orbit_terms(ea, a_, te, t, x0)
    if t >= 0 and max(abs(x0[0]), abs(x0[1]), abs(x0[2]), abs(x0[3])) > 1e-7:
        dv = _orbit_terms(ea, -1, te, t, x0)
        return x + dv[0], px + dv[1], y + dv[2], py + dv[3]
    return x, px, y, py


def _run_orbit(coords, codes, params, ends, slots, ref_ptr, ref_slots, te_of, te,
               ea_of, ea, fixed, zd, out, tab, inp, first):  # pragma: no cover - compiled
    """The orbit engine (:func:`madcrab.tracking.orbit.track_orbit`): the program on
    each particle (column of ``coords``) in turn, as the tracking engine but with no
    aperture and

    - after the last operation of element ``e = ends[k] >= 0``: the element's
      second-order terms ``te[te_of[e]]`` (when ``te_of[e] >= 0``) contracted with its
      entrance orbit ``out[e]`` where ``max |x0| > 1e-7`` (as
      :meth:`~madcrab.elements.bends.SBend.track`); where ``ea_of[e] >= 0`` the
      transverse coordinates are instead ``E + A x0 + T x0 x0`` (``E = ea[.., :4]``,
      ``A = ea[.., 4:]`` row major, ``T = te[te_of[e]]``: an element's orbit off
      momentum) (:func:`_element_terms`); a misaligned element has them at its
      :data:`ORBIT_TERMS` operation instead, about the orbit its :data:`ORBIT_MARK`
      kept (in its own frame, before its exit frame change); then with ``fixed`` the
      particle's ``z, delta`` restored to ``zd``, then its coordinates stored in
      ``out[e + 1]`` (the entrance of the next element);
    - the plane functions of slots ``ref_slots[ref_ptr[k]:ref_ptr[k+1]]`` computed
      before operation ``k`` at the particle's ``delta`` (into the scratch ``tab``,
      one row of 6 per slot).

    With ``first >= 0`` (each element on its own, the program's elements consecutive
    from ``first``): every element starts from its entrance ``inp[e]`` instead of the
    particle the element before left, its terms are taken about that entrance, and
    ``out[e + 1]`` gets what the element made of it, ``z, delta`` included (not
    restored); ``coords`` is not read."""
    nops = codes.shape[0]
    each = first >= 0
    for j in range(coords.shape[1]):
        if each:
            x = inp[first, 0, j]
            px = inp[first, 1, j]
            y = inp[first, 2, j]
            py = inp[first, 3, j]
            z = inp[first, 4, j]
            d = inp[first, 5, j]
        else:
            x = coords[0, j]
            px = coords[1, j]
            y = coords[2, j]
            py = coords[3, j]
            z = coords[4, j]
            d = coords[5, j]
        m0 = m1 = m2 = m3 = 0.0
        done = -1   # the element whose terms ORBIT_TERMS has added
        for k in range(nops):
            for q in range(ref_ptr[k], ref_ptr[k + 1]):
                s = ref_slots[q]
                f = _plane_functions(slots[s, 0], slots[s, 1], slots[s, 2], slots[s, 3],
                                     1.0 / (1.0 + d))
                for m in range(6):
                    tab[s, m] = f[m]
            c = codes[k]
            p = params[k]
            if c == BODY:
                sx = int(p[13])
                sy = int(p[14])
                fpx = (tab[sx, 0], tab[sx, 1], tab[sx, 2], tab[sx, 3], tab[sx, 4],
                       tab[sx, 5])
                fpy = (tab[sy, 0], tab[sy, 1], tab[sy, 2], tab[sy, 3], tab[sy, 4],
                       tab[sy, 5])
                x, px, y, py, z, d = _body_transfer(x, px, y, py, z, d, p, fpx, fpy)
            elif c == DRIFT:
                x, px, y, py, z, d = _drift_step(x, px, y, py, z, d, p)
            elif c == ROTATE:
                x, px, y, py, z, d = _rotate_step(x, px, y, py, z, d, p)
            elif c == EDGE:
                x, px, y, py, z, d = _edge_step(x, px, y, py, z, d, p)
            elif c == MKICK:
                x, px, y, py, z, d = _mkick_step(x, px, y, py, z, d, p)
            elif c == MULTIPOLE:
                x, px, y, py, z, d = _multipole_step(x, px, y, py, z, d, p)
            elif c == RFKICK:
                x, px, y, py, z, d = _rfkick_step(x, px, y, py, z, d, p)
            elif c == CRABKICK:
                x, px, y, py, z, d = _crabkick_step(x, px, y, py, z, d, p)
            elif c == MATRIX:
                x, px, y, py, z, d = _matrix_step(x, px, y, py, z, d, p)
            elif c == KICK:
                x, px, y, py, z, d = _kick_step(x, px, y, py, z, d, p)
            elif c == SXORBIT:
                x, px, y, py, z, d = _sextupole_orbit_step(x, px, y, py, z, d, p)
            elif c == SEPARATOR:
                x, px, y, py, z, d = _separator_step(x, px, y, py, z, d, p)
            elif c == ORBIT_MARK:
                m0 = x
                m1 = px
                m2 = y
                m3 = py
            elif c == ORBIT_FRAME:
                x, px, y, py, z, d = _madx_affine_step(x, px, y, py, z, d, p,
                                                       d if fixed else 0.0)
            elif c == ORBIT_TERMS:
                done = int(p[0])
                x, px, y, py = _element_terms(x, px, y, py, (m0, m1, m2, m3),
                                              te_of[done], ea_of[done], ea, te)
            e = ends[k]
            if e < 0:
                continue
            src = inp if each else out
            if done != e:
                x, px, y, py = _element_terms(
                    x, px, y, py, (src[e, 0, j], src[e, 1, j], src[e, 2, j], src[e, 3, j]),
                    te_of[e], ea_of[e], ea, te)
            done = -1
            if fixed and not each:
                z = zd[0, j]
                d = zd[1, j]
            out[e + 1, 0, j] = x
            out[e + 1, 1, j] = px
            out[e + 1, 2, j] = y
            out[e + 1, 3, j] = py
            out[e + 1, 4, j] = z
            out[e + 1, 5, j] = d
            if each and e + 1 < inp.shape[0]:   # the next element from its entrance
                x = inp[e + 1, 0, j]
                px = inp[e + 1, 1, j]
                y = inp[e + 1, 2, j]
                py = inp[e + 1, 3, j]
                z = inp[e + 1, 4, j]
                d = inp[e + 1, 5, j]
        coords[0, j] = x
        coords[1, j] = px
        coords[2, j] = y
        coords[3, j] = py
        coords[4, j] = z
        coords[5, j] = d


def _ensure_compiled(what: str = "tracking") -> None:
    """Import numba and build the compiled steps and the engine ``what``
    (``"tracking"``: :func:`_run`; ``"orbit"``: :func:`_run_orbit` and its C entry
    point, see :func:`orbit_engine`), once per process."""
    global numba, _built, _steps_built, _orbit_built
    if _steps_built and (_built if what == "tracking" else _orbit_built):
        return
    with paused_gc():
        if not _steps_built:
            import numba as _numba

            numba = _numba
            _compiled("steps")
            _steps_built = True
        if what == "tracking" and not _built:
            _compiled("tracking")
            _built = True
        elif what == "orbit" and not _orbit_built:
            _compiled("orbit")
            _orbit_built = True


def _orbit_entry(coords_p, k, codes_p, params_p, nops, width, ends_p, slots_p, nslots,
                 ref_ptr_p, ref_slots_p, nref, te_of_p, n, te_p, nte, ea_of_p, ea_p, nea,
                 fixed, zd_p, out_p, nout, tab_p, inp_p, nin,
                 first):  # pragma: no cover - compiled
    """:func:`_run_orbit` on C arrays (pointers and sizes, see :data:`ORBIT_ARGTYPES`):
    the C entry point of the orbit engine, kept as machine code (:func:`orbit_engine`)."""
    _run_orbit(_carray(coords_p, (6, k)), _carray(codes_p, (nops,)),
               _carray(params_p, (nops, width)), _carray(ends_p, (nops,)),
               _carray(slots_p, (nslots, 4)), _carray(ref_ptr_p, (nops + 1,)),
               _carray(ref_slots_p, (nref,)), _carray(te_of_p, (n,)),
               _carray(te_p, (nte, 4, 4, 4)), _carray(ea_of_p, (n,)),
               _carray(ea_p, (nea, 20)), fixed != 0, _carray(zd_p, (2, k)),
               _carray(out_p, (nout, 6, k)), _carray(tab_p, (max(nslots, 1), 6)),
               _carray(inp_p, (nin, 6, k)), first)


_carray = None   # numba.carray, set by _compiled("orbit")
#: the C types of :func:`_orbit_entry`'s arguments (``f``: pointer to float64, ``l``:
#: pointer to int64, ``i``: int64)
ORBIT_ARGTYPES = "filfiilfillilifilfiiffiffii"
_orbit_native = None   # the ctypes function of _orbit_entry, once loaded
_keep: list = []       # numba's cfunc, where its machine code could not be kept


def _native_path():
    """Where the orbit engine's machine code is kept (a ``Path``), or None.

    The folder is keyed by the engine's sources (a folder of other sources is removed);
    in it, each processor, numba and llvmlite has a file of its own
    (``orbit-<native_key>.o``): the processes of a cluster whose nodes differ, sharing
    one installation, each find theirs instead of removing the others'."""
    from pathlib import Path

    d = numba_cache_dir(Path(__file__).parent, _SOURCES, "", prefix="native")
    if d is None:
        return None
    return Path(d) / f"orbit-{native_key(_version_files('numba'))}.o"


def _shared_path():
    """Where the orbit engine's shared library is kept (a ``Path``), or None: beside
    :func:`_native_path`'s object, one per processor (``orbit-<host_key>.so``, named
    without llvmlite)."""
    from pathlib import Path

    key = host_key(_version_files("numba", "llvmlite"))
    if key is None:
        return None
    d = numba_cache_dir(Path(__file__).parent, _SOURCES, "", prefix="native")
    return None if d is None else Path(d) / f"orbit-{key}.so"


def _version_files(*packages: str) -> list:
    """The ``_version.py`` of each installed package (found without importing it)."""
    from pathlib import Path

    found = []
    for name in packages:
        spec = importlib.util.find_spec(name)
        if spec and spec.origin:
            found.append(Path(spec.origin).parent / "_version.py")
    return found


def run_orbit(coords, program, te_of, te, ea_of, ea, fixed: bool, zd, out,
              inp: np.ndarray | None = None, first: int = -1) -> None:
    """:func:`_run_orbit` of ``program`` (a :class:`Program`) by the C entry point of
    :func:`orbit_engine`; the arrays as :func:`_run_orbit` takes them, C-ordered
    (``coords``, ``out`` are written in place; ``inp`` and ``first >= 0``: each element
    from its own entrance ``inp[e]``)."""
    inp = out if inp is None else inp
    for a in (coords, out, inp):
        if not (a.flags.c_contiguous and a.dtype == np.float64):
            raise MadcrabError("run_orbit: coords, out and inp must be C-ordered float64")
    if first >= 0 and (inp.shape[1:] != out.shape[1:] or inp.shape[0] < out.shape[0] - 1):
        raise MadcrabError("run_orbit: inp must hold an entrance per element of out")
    f64 = [np.ascontiguousarray(a, dtype=np.float64)
           for a in (program.params, program.slots, te, ea, zd)]
    i64 = [np.ascontiguousarray(a, dtype=np.int64)
           for a in (program.codes, program.check, program.ref_ptr, program.ref_slots,
                     te_of, ea_of)]
    params, slots, te, ea, zd = f64
    codes, ends, ref_ptr, ref_slots, te_of, ea_of = i64
    tab = np.empty((max(len(slots), 1), 6))
    if len(te_of) < out.shape[0] - 1 or len(ea_of) < out.shape[0] - 1:
        raise MadcrabError("run_orbit: te_of, ea_of shorter than the lattice")
    orbit_engine()(coords.ctypes.data, coords.shape[1], codes.ctypes.data,
                   params.ctypes.data, len(codes), params.shape[1], ends.ctypes.data,
                   slots.ctypes.data, len(slots), ref_ptr.ctypes.data,
                   ref_slots.ctypes.data, len(ref_slots), te_of.ctypes.data, len(te_of),
                   te.ctypes.data, len(te), ea_of.ctypes.data, ea.ctypes.data, len(ea),
                   int(bool(fixed)), zd.ctypes.data, out.ctypes.data, out.shape[0],
                   tab.ctypes.data, inp.ctypes.data, inp.shape[0], int(first))


def orbit_engine():
    """The orbit engine's C entry point :func:`_orbit_entry` as a ctypes function.

    Loaded from its machine code in ``__pycache__/native-*``, numba not started (the
    first closed orbit of a process then costs ~0.1 s instead of numba's ~0.6 s start,
    measured on the LHC): from the shared library linked there by the system's C
    compiler (ctypes alone), else from the object file (llvmlite alone, ~0.04 s more);
    else compiled by numba (once per installation, sources and processor) and both
    written there. It runs the code numba compiled from the same functions, so the
    orbits are those of :func:`_run_orbit` run by numba."""
    global _orbit_native
    if _orbit_native is not None:
        return _orbit_native
    import ctypes

    with paused_gc():
        shared = _shared_path()
        address = load_shared(shared) if shared is not None else None
        if address is None:
            path = _native_path()
            address = load_native(path) if path is not None else None
        if address is None:
            _ensure_compiled("orbit")
            t = numba.types
            sig = t.void(*[{"f": t.CPointer(t.float64), "l": t.CPointer(t.int64),
                            "i": t.int64}[c] for c in ORBIT_ARGTYPES])
            entry = numba.cfunc(sig, error_model="numpy")(_orbit_entry)
            if shared is not None and link_shared(
                    shared, entry.native_name, position_independent_object(entry._library)):
                address = load_shared(shared)
            if path is not None:
                save_native(path, entry.native_name,
                            entry._library.serialize_using_object_code()[2][0])
                if address is None:
                    address = load_native(path)
            if address is None:
                _keep.append(entry)
                address = entry.address
        types = [ctypes.c_int64 if c == "i" else ctypes.c_void_p for c in ORBIT_ARGTYPES]
        _orbit_native = ctypes.CFUNCTYPE(None, *types)(address)
    return _orbit_native


#: the operations of an empty kernel (a zero-length body): a zero kick, still checked
_EMPTY_OPS = ((_steps.KICK, np.zeros(2)),)
#: by operation code (an index of :data:`~madcrab.elements._steps.STEPS`): True for
#: those of :data:`~madcrab.elements._steps.CHANGES_DELTA` (and a frame change, an
#: affine map as MATRIX)
_CHANGES_DELTA = np.zeros(ORBIT_FRAME + 1, dtype=bool)
_CHANGES_DELTA[[*_steps.CHANGES_DELTA, ORBIT_FRAME]] = True


class Program:
    """Operations of consecutive kernels ``kernels[j]`` (objects with the list of
    operations ``.ops``) of elements ``elements[j]`` (indices in the lattice), each
    checked against its aperture row ``apertures[j]`` after its last operation (the
    loss charged to that kernel's element; ``apertures`` None: no aperture).

    The plane functions of the bodies (:func:`~madcrab.elements._steps.plane_functions`,
    functions of ``delta`` alone) are computed once per particle for every distinct
    (strength, length) of the run, and again only after an operation that changes
    ``delta`` (:data:`~madcrab.elements._steps.CHANGES_DELTA`): the same numbers as
    computing them in every body, at a fraction of the cost in a ring of identical
    quadrupoles and bends. ``restore_delta``: a program for :func:`_run_orbit` at fixed
    momentum (``delta`` restored after every element), where they are computed again
    after the element too."""

    def __init__(self, kernels, elements, apertures=None, restore_delta: bool = False):
        # the operations in order; the last one of each kernel is checked against the
        # aperture (its element and aperture row), the others are not (element -1).
        # Elements that act alike share one kernel object: the operations of each
        # distinct kernel are read once and gathered (``source``: the distinct
        # operation each operation copies)
        index: dict[int, int] = {}
        m = len(kernels)
        of = np.fromiter(map(index.setdefault, map(id, kernels), range(m)),
                         dtype=np.int64, count=m)
        firsts, of = np.unique(of, return_inverse=True)
        kernels = [kernels[j].ops or _EMPTY_OPS for j in firsts.tolist()]
        of = of.reshape(-1)
        params = [p for ops in kernels for _, p in ops]
        sizes = np.fromiter(map(len, params), dtype=np.int64, count=len(params))
        kernel_codes = np.array([c for ops in kernels for c, _ in ops], dtype=np.int64)
        counts = np.array([len(ops) for ops in kernels], dtype=np.int64)
        lens = counts[of]
        last = np.cumsum(lens) - 1
        n = int(lens.sum())
        source = np.arange(n) + np.repeat(counts.cumsum()[of] - 1 - last, lens)
        self.codes = kernel_codes[source]
        self.check = np.full(n, -1, dtype=np.int64)
        self.check[last] = elements
        self.apers = np.empty((n, 7))
        self.apers[:] = _aperture.NO_APERTURE
        if apertures is not None and m:
            self.apers[last] = np.array(apertures, dtype=np.float64)
        # the parameter table: row k holds operation k's parameters, zero-padded; a
        # body's row is its 13 parameters and then its two planes' slots (below)
        width = max(int(sizes.max(initial=1)),
                    15 if (kernel_codes == _steps.BODY).any() else 1)
        table = np.zeros((len(params), width))
        flat = np.concatenate(params, dtype=np.float64) if params else np.zeros(0)
        # distinct operation k's parameters go to the flat positions k * width + 0, 1, ...
        shift = np.arange(0, len(params) * width, width) - (sizes.cumsum() - sizes)
        table.reshape(-1)[np.arange(len(flat)) + shift.repeat(sizes)] = flat
        self.params = table[source] if n else np.zeros((0, width))
        body = (self.codes == _steps.BODY).nonzero()[0]
        # plane-function slots of the bodies, refreshed where delta has changed: delta
        # changes after an operation of CHANGES_DELTA (and, for the orbit engine at
        # fixed momentum, again at the end of that element, where it is restored)
        changes = _CHANGES_DELTA[self.codes].nonzero()[0]
        resets = changes + 1
        if restore_delta and len(changes):
            ends = last[np.searchsorted(last, changes)]   # of the kernels of those operations
            resets = np.union1d(resets, ends + 1)
        # each body's x and y plane (two rows per body, in order) and its slot: the
        # distinct (strength, length) keys, numbered in order of first use
        keys = (self.params[body][:, [6, 7, 8, 0, 9, 10, 11, 0]].reshape(-1, 4)
                if len(body) else np.zeros((0, 4)))
        slot, first = _first_use_numbers(keys)
        self.slots = np.ascontiguousarray(keys[first], dtype=float).reshape(-1, 4)
        # a slot is computed before the first operation after the last change of delta
        # (``since``), at its first use since then, in order of first use
        at = body.repeat(2)
        segment = np.searchsorted(resets, at, side="right")
        since = np.concatenate([[0], resets])[segment]
        uses = np.unique(segment * (len(first) + 1) + slot, return_index=True)[1]
        uses.sort()
        if len(body):
            self.params[body, 13:] = 0.0
            self.params[body, 13:15] = slot.reshape(-1, 2)
        counts = np.bincount(since[uses] + 1, minlength=n + 1)
        self.ref_ptr = counts.cumsum()
        self.ref_slots = slot[uses].astype(np.int64)

    def __len__(self) -> int:
        return len(self.codes)

    def run(self, coords: np.ndarray, a2: float) -> np.ndarray:
        """Track ``coords`` ``(6, n)`` (C-contiguous float64) in place; returns the
        element index at which each particle was lost (-1: alive)."""
        _ensure_compiled()
        lost = np.full(coords.shape[1], -1, dtype=np.int64)
        _run(coords, self.codes, self.params, self.check, self.apers, float(a2), lost, BLOCK,
             self.slots, self.ref_ptr, self.ref_slots)
        return lost


def _first_use_numbers(rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each row's number among the distinct rows (equal as floats: ``-0.0 == 0.0``, a NaN
    equal to nothing), numbered in order of first appearance, and the index of each
    distinct row's first appearance: what numbering them in a dict of tuples gives."""
    if not len(rows):
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    order = np.lexsort(rows.T[::-1])   # stable: equal rows stay in their order
    ranked = rows[order]
    starts = np.ones(len(rows), dtype=bool)
    starts[1:] = (ranked[1:] != ranked[:-1]).any(axis=1)
    group = np.empty(len(rows), dtype=np.int64)
    group[order] = np.cumsum(starts) - 1
    first = order[starts]              # the first appearance of each group
    by_first = np.argsort(first, kind="stable")
    number = np.empty(len(first), dtype=np.int64)
    number[by_first] = np.arange(len(first))
    return number[group], first[by_first]


def check_engine(engine: str, who: str) -> None:
    """``engine`` as ``who`` (``"Tracker"``, ``"track_orbit"``) takes it: ``"auto"``,
    ``"numba"`` or ``"numpy"``.

    Raises
    ------
    MadcrabError
        Another name, or ``"numba"`` when numba is not installed.
    """
    if engine not in ("auto", "numba", "numpy"):
        raise MadcrabError(f"{who} engine must be 'auto', 'numba' or 'numpy', got "
                           f"{engine!r}")
    if engine == "numba" and not AVAILABLE:
        raise MadcrabError(f"{who} engine 'numba' asked for, but numba is not installed "
                           "(pip install numba, or engine='numpy')")


def can_run(coords) -> bool:
    """True when the compiled engine can take ``coords`` (NumPy float64, C order)."""
    return (AVAILABLE and isinstance(coords, np.ndarray) and coords.dtype == np.float64
            and coords.flags.c_contiguous)
