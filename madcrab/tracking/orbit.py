"""``track_orbit``: a few particles through the elements' ``orbit_step`` (MAD-X TWISS's
orbit: their ``track``, or the second-order map where MAD-X uses one), keeping the
orbit at every element entrance (the closed-orbit searches of :mod:`madcrab.optics`
use it; it sits in the tracking core, below optics).

Two engines compute the same orbit: the elements' own ``orbit_step`` one after the other
(NumPy), and for a lattice of :data:`COMPILED_MIN_ELEMENTS` elements or more, when numba
is installed, a compiled plan (:class:`OrbitPlan`: each element's
:meth:`~madcrab.elements.base.Element.orbit_ops`, asked once for the elements that act
alike, run by :func:`madcrab.tracking._jit._run_orbit` through its C entry point
:func:`madcrab.tracking._jit.orbit_engine`, kept as machine code so that a process
need not start numba for it; the elements without operations by their
``orbit_step``). Below that size the plan costs more than it saves.
"""

from __future__ import annotations

import numpy as np

from .._jit_cache import paused_gc
from ..elements.misalign import node_frame_shifts, node_orbit_step
from ..errors import LostParticleError, MadcrabError
from ..lattice import Lattice
from . import _jit

#: Orbits larger than this [m or rad] count as lost (MAD-X's orbit limit is 1e1).
ORBIT_LIMIT = 1.0
#: lattices with at least this many elements take the compiled orbit (``engine="auto"``)
COMPILED_MIN_ELEMENTS = 1500


class OrbitPlan:
    """The compiled orbit of a lattice: runs of consecutive elements with operations as
    :class:`~madcrab.tracking._jit.Program` (built for 6-D and for fixed momentum when
    first asked), the others called one by one.

    Parameters
    ----------
    lattice : Lattice
        Its element parameters are read now; :func:`orbit_plan` rebuilds the plan when
        one of them has changed.
    """

    def __init__(self, lattice: Lattice):
        beam = lattice.beam
        n = len(lattice.elements)
        self.n = n
        self.te_of = np.full(n, -1, dtype=np.int64)
        # elements that act alike (the LHC's thousands of MB, MQ, drifts) share one
        # orbit_ops call, that of the first of them (Lattice.alike)
        alike = lattice.alike()
        firsts = np.unique(alike)
        # a misaligned node is its own first, its element's operations those of the
        # elements that act alike in their own frame (asked once)
        own = lattice.alike(misaligned_apart=False)
        elements = lattice.elements
        families: dict[type, list] = {}
        for i in np.unique(own[firsts]).tolist():
            e = elements[i]
            families.setdefault(type(e), []).append(e)
        for cls, elems in families.items():  # what a family's orbit_ops share, at once
            prepare = getattr(cls, "_orbit_prepare", None)
            if prepare is not None:
                prepare(elems, beam)
        # what the first of each set of alike elements says: its operations (one _Ops
        # shared by all of them), its second-order terms T, whether its operations hold
        # on momentum only, whether its family has _orbit_affine; as arrays over the
        # firsts, gathered for every element by ``alike``
        ops_of: list = []
        wrapped: dict[int, _Ops] = {}   # one _Ops per shared list of operations
        tes_of: list = []
        has_ops = np.zeros(len(firsts), dtype=bool)
        on_momentum = np.zeros(len(firsts), dtype=bool)
        affine = np.zeros(len(firsts), dtype=bool)
        affine_always = np.zeros(len(firsts), dtype=bool)
        #: the frame changes of the misaligned nodes (:func:`node_frame_shifts`)
        self.shifts = node_frame_shifts(lattice)
        asked: dict[int, tuple | None] = {}
        for j, i in enumerate(firsts.tolist()):
            e = elements[i]
            k = int(own[i])
            if k not in asked:   # the operations only read the element's parameters
                asked[k] = elements[k].orbit_ops(beam)
            got = asked[k]
            on_momentum[j] = bool(e.orbit_ops_on_momentum)
            affine[j] = hasattr(type(e), "_orbit_affine")
            affine_always[j] = bool(e.orbit_affine_on_momentum)
            if affine_always[j] and not affine[j]:
                got = None   # no map to take on momentum: called
            mis = self.shifts.get(i)   # a misaligned node is one of its own (alike)
            if mis is not None and got is not None:
                # its frame changes compiled around its operations (as their orbit
                # steps: at fixed momentum in the probe's coordinates); its second-order
                # terms or off-momentum map where it has them, about its entrance in its
                # own frame (marked there) and before the exit change
                inner = got[0]
                if got[1] is not None or on_momentum[j]:
                    inner = [(_jit.ORBIT_MARK, np.zeros(1)), *inner,
                             (_jit.ORBIT_TERMS, np.array([float(i)]))]
                got = ([(_jit.ORBIT_FRAME, mis[0].affine_parameters(beam)), *inner,
                        (_jit.ORBIT_FRAME, mis[1].affine_parameters(beam))], got[1])
            if got is None:
                ops_of.append(None)
                tes_of.append(None)
                continue
            has_ops[j] = True
            ops_of.append(wrapped.get(id(got[0]))
                          or wrapped.setdefault(id(got[0]), _Ops(got[0])))
            tes_of.append(got[1])
        u = np.searchsorted(firsts, alike)   # each element's first, as an index of firsts
        ops = [ops_of[j] for j in u.tolist()]
        with_ops = has_ops[u]
        with_te = np.array([t is not None for t in tes_of], dtype=bool)[u]
        #: ``{on_momentum: [("ops", (ops, elements)) or ("call", i), ...]}``: the parts
        #: for particles on momentum, and for the others (the elements whose operations
        #: hold on momentum only are called for them); a run keeps its operations and
        #: elements in a list and an array (not a pair per element: the cycle collector
        #: would scan tens of thousands of them in every full collection)
        self.parts: dict[bool, list[tuple]] = {
            True: _parts(ops, ~with_ops),
            False: _parts(ops, ~with_ops | on_momentum[u])}
        #: the elements whose operations hold on momentum only, by family (their
        #: ``_orbit_affine`` gives the orbit off momentum)
        self.affine: dict[type, list[int]] = {}
        for i in np.flatnonzero(with_ops & on_momentum[u] & affine[u]).tolist():
            self.affine.setdefault(type(elements[i]), []).append(i)
        #: those of them whose orbit at fixed momentum is that map on momentum too
        #: (:attr:`~madcrab.elements.base.Element.orbit_affine_on_momentum`)
        self.affine_on_momentum: dict[type, list[int]] = {}
        for i in np.flatnonzero(with_ops & on_momentum[u] & affine[u]
                                & affine_always[u]).tolist():
            self.affine_on_momentum.setdefault(type(elements[i]), []).append(i)
        te_at = np.flatnonzero(with_te)   # the elements with second-order terms
        self.te_of[te_at] = np.arange(len(te_at))
        tes = [tes_of[j] for j in u[te_at].tolist()]
        self.te = np.ascontiguousarray(np.array(tes, dtype=float).reshape(len(tes), 4, 4, 4))
        self._programs: dict[tuple[bool, bool], list] = {}
        self._no_affine = (np.full(n, -1, dtype=np.int64), np.zeros((0, 20)))
        self._off: dict[float, tuple] = {}
        #: all compiled at fixed momentum off momentum too (no family is only called)
        calls_off = ~with_ops | on_momentum[u]
        self.affine_complete = bool(np.all(affine[u][calls_off & on_momentum[u]]))

    def off_momentum_tables(self, lattice: Lattice, delta: float) -> tuple:
        """``(te_of, te, ea_of, ea)`` of :func:`~madcrab.tracking._jit._run_orbit` for a
        particle at fixed ``delta``: the ``_orbit_affine`` maps of the elements whose
        operations hold on momentum only (at ``delta = 0``: of those whose orbit is that
        map on momentum too, :attr:`affine_on_momentum`; the other elements keep their
        second-order terms). The tables of ``delta = 0`` and of the last other ``delta``
        asked are kept."""
        got = self._off.get(delta)
        if got is None:
            n, beam = self.n, lattice.beam
            te_of = self.te_of.copy() if delta == 0.0 else np.full(n, -1, dtype=np.int64)
            ea_of = np.full(n, -1, dtype=np.int64)
            tes, eas = [], []
            if delta == 0.0:
                tes.append(self.te)
            alike = lattice.alike(misaligned_apart=False)   # in their own frames
            families = self.affine if delta != 0.0 else self.affine_on_momentum
            for cls, idx in families.items():
                # elements that act alike once: their rows are equal
                firsts, which = np.unique(alike[idx], return_inverse=True)
                reps = [lattice.elements[i] for i in firsts]
                e, a, t = cls._orbit_affine(reps, beam, delta)
                e, a, t = e[which], a[which], t[which]
                nte, nea = sum(len(x) for x in tes), sum(len(x) for x in eas)
                te_of[idx] = np.arange(nte, nte + len(idx))
                ea_of[idx] = np.arange(nea, nea + len(idx))
                tes.append(t)
                eas.append(np.concatenate([e, a.reshape(len(idx), 16)], axis=1))
            got = (te_of, np.ascontiguousarray(np.concatenate(tes) if tes else
                                               np.zeros((0, 4, 4, 4))),
                   ea_of, np.ascontiguousarray(np.concatenate(eas) if eas else
                                               np.zeros((0, 20))))
            self._off = {d: v for d, v in self._off.items() if d == 0.0}
            self._off[delta] = got
        return got

    def programs(self, fixed: bool, on_momentum: bool) -> list:
        """The parts with their runs as programs (``fixed``: for fixed momentum)."""
        got = self._programs.get((fixed, on_momentum))
        if got is None:
            with paused_gc():
                got = [(kind, _jit.Program(*item, restore_delta=fixed)
                        if kind == "ops" else item) for kind, item in self.parts[on_momentum]]
            self._programs[(fixed, on_momentum)] = got
        return got

    def run(self, lattice: Lattice, coords: np.ndarray, out: np.ndarray,
            fixed: bool) -> None:
        """Track ``coords`` (6, k) in place, the entrance orbits into ``out`` (row 0
        already holds ``coords``). At fixed momentum the particles on momentum take the
        on-momentum parts, the others the off-momentum ones; in 6-D (``delta`` is a
        coordinate that changes along the ring, the elements' maps stay those on
        momentum, :meth:`~madcrab.elements.base.Element.orbit_step`) all take the
        on-momentum parts."""
        if not fixed:   # 6-D: delta is a coordinate, the maps those on momentum
            self._run(lattice, coords, out, fixed, True, None)
            return
        groups = []
        for d in np.unique(coords[5]):
            groups.append((coords[5] == d, *self._fixed_momentum_parts(lattice, float(d))))
        for mask, which, tables in groups:
            if mask.all():
                self._run(lattice, coords, out, fixed, which, tables)
                continue
            c = np.ascontiguousarray(coords[:, mask])
            o = np.empty((self.n + 1, 6, c.shape[1]))
            o[0] = c
            self._run(lattice, c, o, fixed, which, tables)
            coords[:, mask] = c
            out[:, :, mask] = o

    def _fixed_momentum_parts(self, lattice: Lattice, delta: float) -> tuple:
        """``(on_momentum, tables)`` for particles at fixed ``delta``: the on-momentum
        parts with the tables of :meth:`off_momentum_tables` (None: the plan's own
        terms), or the off-momentum parts (their elements called) where a family of
        operations that hold on momentum only has no ``_orbit_affine``."""
        if delta == 0.0:
            return True, (self.off_momentum_tables(lattice, 0.0)
                          if self.affine_on_momentum else None)
        if self.affine_complete:
            return True, self.off_momentum_tables(lattice, delta)
        return False, None

    def step_each(self, lattice: Lattice, inp: np.ndarray) -> np.ndarray:
        """Each element on its own at fixed momentum, from its entrance ``inp[i]``
        ``(n, 6, k)`` (each particle's ``delta`` the same at every entrance, the 4-D
        orbit of a ring): ``out`` ``(n + 1, 6, k)`` with ``out[i + 1]`` what element
        ``i``'s :meth:`~madcrab.elements.base.Element.orbit_step` makes of ``inp[i]``,
        its ``z`` and ``delta`` included (``out[0]`` is zero).

        Raises
        ------
        MadcrabError
            ``inp`` not one entrance per element, or a particle's ``delta`` changes.
        """
        inp = np.ascontiguousarray(inp, dtype=float)
        if inp.ndim != 3 or inp.shape[:2] != (self.n, 6) or \
                np.any(inp[:, 5] != inp[:1, 5]):
            raise MadcrabError(f"step_each: inp must be ({self.n}, 6, k) with each "
                               f"particle's delta fixed, got {inp.shape}")
        out = np.zeros((self.n + 1, 6, inp.shape[2]))
        beam, shifts = lattice.beam, self.shifts
        for d in np.unique(inp[0, 5]):
            mask = inp[0, 5] == d
            which, tables = self._fixed_momentum_parts(lattice, float(d))
            te_of, te, ea_of, ea = tables or (self.te_of, self.te, *self._no_affine)
            src = np.ascontiguousarray(inp[:, :, mask])
            dst = np.zeros((self.n + 1, 6, src.shape[2]))
            for kind, item in self.programs(True, which):
                if kind == "call":
                    c = src[item].copy()
                    node_orbit_step(shifts.get(item), lattice.elements[item], c, beam, True)
                    dst[item + 1] = c
                else:
                    first = int(item.check[item.check >= 0][0])
                    _jit.run_orbit(np.zeros((6, src.shape[2])), item, te_of, te, ea_of, ea,
                                   True, np.ascontiguousarray(src[first, 4:6]), dst,
                                   inp=src, first=first)
            out[:, :, mask] = dst
        return out

    def _run(self, lattice: Lattice, coords: np.ndarray, out: np.ndarray, fixed: bool,
             on_momentum: bool, tables: tuple | None) -> None:
        te_of, te, ea_of, ea = tables or (self.te_of, self.te, *self._no_affine)
        zd = coords[4:6].copy()
        beam = lattice.beam
        shifts = self.shifts
        for kind, item in self.programs(fixed, on_momentum):
            if kind == "call":
                node_orbit_step(shifts.get(item), lattice.elements[item], coords, beam, fixed)
                if fixed:
                    coords[4:6] = zd
                out[item + 1] = coords
            else:
                _jit.run_orbit(coords, item, te_of, te, ea_of, ea, fixed, zd, out)


def _parts(ops: list, called: np.ndarray) -> list[tuple]:
    """The elements in order as runs ``("ops", (ops, elements))`` of consecutive
    elements with operations (``ops[i]``; ``elements`` an index array) and
    ``("call", i)`` for those ``called``."""
    parts: list[tuple] = []
    begin = 0
    for i in np.flatnonzero(called).tolist():
        if i > begin:
            parts.append(("ops", (ops[begin:i], np.arange(begin, i))))
        parts.append(("call", i))
        begin = i + 1
    if begin < len(ops):
        parts.append(("ops", (ops[begin:], np.arange(begin, len(ops)))))
    return parts


class _Ops:
    """The operations of one element, as :class:`~madcrab.tracking._jit.Program` reads
    them (``.ops``)."""

    __slots__ = ("ops",)

    def __init__(self, ops: list):
        self.ops = ops


def orbit_plan(lattice: Lattice, engine: str = "auto") -> OrbitPlan | None:
    """The lattice's :class:`OrbitPlan` for ``engine`` (see :func:`track_orbit`), or
    None when the NumPy engine is to be used. The plan is kept on the lattice and
    rebuilt when an element, an element parameter or the beam has changed (a search
    that tracks many times asks for it once and passes it to :func:`track_orbit`).

    Raises
    ------
    MadcrabError
        An unknown ``engine``, or ``"numba"`` without numba.
    """
    _jit.check_engine(engine, "track_orbit")
    if engine == "numpy" or (engine == "auto" and not (
            _jit.AVAILABLE and len(lattice.elements) >= COMPILED_MIN_ELEMENTS)):
        return None
    def build() -> OrbitPlan:
        with paused_gc():
            return OrbitPlan(lattice)
    return lattice.derived("orbit plan", build)


def track_orbit(lattice: Lattice, start: np.ndarray, fixed_momentum: bool = False,
                fast: tuple[np.ndarray, np.ndarray] | None = None,
                engine: str = "auto", plan: OrbitPlan | None = None) -> np.ndarray:
    """Track particles through the lattice and keep the orbit at every element entrance.

    Parameters
    ----------
    lattice : Lattice
    start : array (6,) or (6, k)
        Start coordinates ``(x, px, y, py, z, delta)`` of ``k`` particles.
    fixed_momentum : bool
        4-D mode: ``z`` and ``delta`` are restored after every element, so RF cavities
        do not change the momentum (MAD-X's 4-D TWISS holds ``deltap`` fixed).
    fast : (indices, maps), optional
        From :func:`madcrab.optics.closed_orbit.fast_maps` (4-D mode, NumPy engine
        only): these elements are applied as their linear maps (one map set per
        particle column).
    engine : {"auto", "numba", "numpy"}
        ``numba``: the compiled :class:`OrbitPlan`; ``numpy``: every element's
        ``orbit_step``; ``auto``: numba for a lattice of :data:`COMPILED_MIN_ELEMENTS`
        elements or more when it is installed.
    plan : OrbitPlan, optional
        From :func:`orbit_plan` (then ``engine`` is not looked at).

    Returns
    -------
    array (n + 1, 6) or (n + 1, 6, k)
        Row ``i`` is the entrance of element ``i``; the last row is the exit of the last.

    Raises
    ------
    LostParticleError
        When the orbit exceeds :data:`ORBIT_LIMIT` or becomes NaN (naming the element).
    MadcrabError
        An unknown ``engine``, or ``"numba"`` without numba.
    """
    if plan is None:
        plan = orbit_plan(lattice, engine)
    start = np.asarray(start, dtype=float)
    single = start.ndim == 1
    coords = np.ascontiguousarray(start.reshape(6, -1), dtype=float).copy()
    n = len(lattice.elements)
    out = np.empty((n + 1, 6, coords.shape[1]))
    out[0] = coords
    with np.errstate(over="ignore", invalid="ignore"):
        if plan is not None:
            plan.run(lattice, coords, out, fixed_momentum)
        else:
            _track_numpy(lattice, coords, out, fixed_momentum, fast)
    bad = ~np.isfinite(out) | (np.abs(out[:, :4]).max(axis=1, keepdims=True) > ORBIT_LIMIT)
    if bad.any():
        i = int(np.argwhere(bad.any(axis=(1, 2)))[0, 0])
        name = lattice.elements[min(i, n - 1)].name
        raise LostParticleError(
            f"orbit search: the particle is lost at element {i} ({name!r}): "
            f"orbit {out[i, :, 0]} beyond {ORBIT_LIMIT:g} (no closed orbit?)")
    return out[:, :, 0] if single else out


def _track_numpy(lattice: Lattice, coords: np.ndarray, out: np.ndarray, fixed: bool,
                 fast: tuple[np.ndarray, np.ndarray] | None) -> None:
    """The NumPy engine of :func:`track_orbit`: ``orbit_step`` element by element (the
    ``fast`` elements by their linear maps)."""
    beam = lattice.beam
    zd = coords[4:6].copy()
    lookup: dict[int, int] = {}
    if fast is not None and fixed:
        lookup = {int(i): j for j, i in enumerate(fast[0])}
        fmaps = fast[1]
        kcols = coords.shape[1]
    shifts = node_frame_shifts(lattice)
    for i, e in enumerate(lattice.elements):
        j = lookup.get(i)
        if j is None:
            node_orbit_step(shifts.get(i), e, coords, beam, fixed)
        else:
            for c in range(kcols):
                coords[:, c] = fmaps[c, j] @ coords[:, c]
        if fixed:
            coords[4:6] = zd
        out[i + 1] = coords
