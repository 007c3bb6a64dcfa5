"""The tracker: a per-lattice plan of kernels, applied turn after turn.

``Tracker(lattice, mode="element")`` evaluates every element's tracking map once (its
:meth:`~madcrab.elements.base.Element.kernel`) and merges consecutive drifts;
``mode="segments"`` builds the paper's lumped model (:mod:`madcrab.tracking.segments`).
:meth:`Tracker.track` moves :class:`~madcrab.tracking.particles.Particles` in place,
marks lost particles (circular aperture, default 1 m, checked after every step; a
non-finite coordinate counts as lost, so no NaN or inf is ever tracked further), records
one monitor row per turn (:mod:`madcrab.tracking.monitor`), streams the rows to Parquet
and writes checkpoints from which a run resumes bit for bit.

Objects in ``elements_at[name]`` are applied right after every element called ``name``
(each turn, both modes): ``obj.track(coords (6, n), beam, alive=None)`` in place on the
particles alive (``alive`` is None: the tracker passes only those), and optionally
``obj.monitor_values() -> dict[str, float]`` whose entries become monitor columns. An
object with an ``rng`` attribute (a ``numpy.random.Generator``) has its state saved in
the checkpoints.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import MadcrabError
from ..lattice import Lattice
from . import _jit
from .aperture import NO_APERTURE, element_aperture, inside
from .monitor import ParquetStream, beam_moments, read_monitor
from .particles import Particles, array_module

#: default aperture radius [m]
DEFAULT_APERTURE = 1.0
CHECKPOINT = "checkpoint.npz"
MONITOR_DIR = "monitor.parquet"


@dataclass
class Step:
    """One step of a plan: ``kernel(coords)`` in place, then the aperture check that
    charges a loss to ``element`` (index in ``lattice.elements``)."""

    kernel: Callable[[np.ndarray], None]
    element: int
    name: str = ""
    hooks: list = field(default_factory=list)
    monitor: bool = False
    #: the element's own aperture row (:mod:`madcrab.tracking.aperture`)
    aperture: np.ndarray = field(default_factory=lambda: NO_APERTURE)


def element_plan(lattice: Lattice, hook_names: set[str], monitor_at: int | None,
                 crab_linear: bool = False) -> list[Step]:
    """The element-mode plan: every element's kernel, with consecutive drifts (and
    markers) merged into one drift, except where a hook, the monitor or an element's
    own aperture sits: MAD-X TRACK checks APERTYPE at the element's entrance (measured
    with MAD-X 5.09), so such an element is preceded by an empty step carrying its
    aperture, the loss charged to it."""
    from ..elements._steps import ops_kernel
    from ..elements.drift import drift_kernel
    from ..elements.misalign import misaligned_kernel, node_frame_shifts
    beam = lattice.beam
    steps: list[Step] = []
    pending = 0.0     # drift length not yet emitted
    last = -1
    # misaligned nodes: their frame changes around their kernel (MAD-X TRACK: not a drift's)
    shifts = {i: v for i, v in node_frame_shifts(lattice).items()
              if lattice.elements[i].keyword != "drift"}
    for i, e in enumerate(lattice.elements):
        stop = e.name in hook_names or i == monitor_at
        ap = element_aperture(e)
        if ap is not NO_APERTURE:
            if pending:
                steps.append(Step(drift_kernel(pending, beam), last, "drift"))
                pending = 0.0
            steps.append(Step(ops_kernel(), i, e.name, aperture=ap))
        mis = shifts.get(i)
        dl = e.drift_length() if mis is None else None
        if dl is not None:
            pending += dl
            last = i
            if not stop:
                continue
        else:
            if pending:
                steps.append(Step(drift_kernel(pending, beam), last, "drift"))
            pending = 0.0
            kernel = e.kernel(beam, crab_linear=crab_linear)
            steps.append(Step(kernel if mis is None else misaligned_kernel(mis, kernel, beam),
                              i, e.name))
        if stop:
            if pending:
                steps.append(Step(drift_kernel(pending, beam), last, "drift"))
                pending = 0.0
            steps.append(Step(None, i, e.name, monitor=i == monitor_at))
    if pending:
        steps.append(Step(drift_kernel(pending, beam), last, "drift"))
    return steps


def _fuse(steps: list[Step]) -> list:
    """Consecutive steps whose kernels are operations (and that carry no hook and no
    monitor) as one compiled program each; the others as they are."""
    out: list = []
    run: list[Step] = []

    def flush():
        if run:
            out.append(_jit.Program([s.kernel for s in run], [s.element for s in run],
                                    [s.aperture for s in run]))
            run.clear()
    for s in steps:
        if s.kernel is not None and getattr(s.kernel, "ops", None) is not None:
            run.append(s)
        else:
            flush()
            out.append(s)
    flush()
    return out


def _default_monitor(lattice: Lattice) -> str | None:
    names = {e.name for e in lattice.elements}
    for cand in ("ip", "ip1", "ip6", "ip8"):
        if cand in names:
            return cand
    return None


class Tracker:
    """Turn-by-turn tracking of a ring.

    Parameters
    ----------
    lattice : Lattice
    mode : {"element", "segments"}
        ``element``: every element by its own symplectic map (its ``kernel``);
        ``segments``: the linear maps between ``markers`` from the optics, crab cavities
        and RF cavities as thin sinusoidal kicks between them
        (:func:`madcrab.tracking.segments.segment_plan`).
    markers : list of str, optional
        Segment mode: element names where the linear maps are cut (default: the
        monitor point; the crab and RF cavities and the ``elements_at`` names are
        always cut).
    elements_at : dict of str -> list, optional
        Objects applied after the named element each turn (see the module docstring).
    monitor_at : str, optional
        Element after which the monitor row is taken (default ``"ip"`` if the lattice
        has one, else the end of the turn; ``"end"``: the end of the turn).
    aperture : float
        Radius [m] of the circular aperture checked after every step; in element mode
        an element's own MAD-X ``APERTYPE``/``APERTURE`` is checked at its entrance too,
        as MAD-X TRACK does
        (:mod:`madcrab.tracking.aperture`). :meth:`losses` reports where particles
        were lost (element, ``s``, turn).
    crab_linear : bool
        Track the crab kicks linearised about ``z = x = 0`` (default: sinusoidal).
    seed : int, optional
        Seed of :attr:`rng`, the tracker's random generator (saved in checkpoints).
    engine : {"auto", "numba", "numpy"}
        ``numba``: runs of consecutive elements are compiled programs, each particle
        taken through a whole run with its coordinates in registers
        (:mod:`madcrab.tracking._jit`, the same step functions as the NumPy kernels);
        ``numpy``: every kernel on whole arrays (also what runs for non-NumPy arrays,
        e.g. CuPy); ``auto``: numba when it is installed.

    The plan (every element's parameters) is evaluated here: after changing
    ``lattice.vars``, build a new tracker.
    """

    def __init__(self, lattice: Lattice, mode: str = "element", markers=None,
                 elements_at: dict | None = None, monitor_at: str | None = None,
                 aperture: float = DEFAULT_APERTURE, crab_linear: bool = False,
                 seed: int | None = None, engine: str = "auto"):
        if mode not in ("element", "segments"):
            raise MadcrabError(f"Tracker mode must be 'element' or 'segments', got {mode!r}")
        _jit.check_engine(engine, "Tracker")
        if not aperture > 0:
            raise MadcrabError(f"aperture must be > 0 m, got {aperture!r}")
        self.lattice = lattice
        self.beam = lattice.beam
        self.mode = mode
        self.aperture = float(aperture)
        self.crab_linear = crab_linear
        self.rng = np.random.default_rng(seed)
        self.elements_at = {k.lower(): list(v) for k, v in (elements_at or {}).items()}
        names = {e.name for e in lattice.elements}
        for k in self.elements_at:
            if k not in names:
                raise MadcrabError(f"elements_at: no element {k!r} in {lattice.name!r}")
        if monitor_at is None:
            monitor_at = _default_monitor(lattice)
        if monitor_at == "end":
            monitor_at = None
        self.monitor_at = monitor_at
        imon = lattice.index(monitor_at) if monitor_at is not None else None
        if mode == "element":
            self.steps = element_plan(lattice, set(self.elements_at), imon, crab_linear)
        else:
            from .segments import segment_plan
            self.steps = segment_plan(lattice, markers, set(self.elements_at), imon,
                                      crab_linear)
        for s in self.steps:
            if s.kernel is None:
                s.hooks = self.elements_at.get(s.name, [])
        self._has_monitor = any(s.monitor for s in self.steps)
        #: the plan as the compiled engine runs it: consecutive steps made of operations
        #: fused into one :class:`~madcrab.tracking._jit.Program`, other steps as they are
        self.engine = "numba" if engine != "numpy" and _jit.AVAILABLE else "numpy"
        self.runs = _fuse(self.steps) if self.engine == "numba" else list(self.steps)

    # ------------------------------------------------------------------ tracking
    def track(self, particles: Particles, turns: int, monitor: bool = True,
              out: str | os.PathLike | None = None, checkpoint_every: int | None = None,
              resume: bool = False, chunk: int = 100,
              progress: Callable[[int, int], None] | None = None):
        """Track ``particles`` in place for ``turns`` turns.

        Parameters
        ----------
        particles : Particles
        turns : int
            Turns to track (with ``resume``, the run continues up to the total asked
            when it was started).
        monitor : bool
            Record one monitor row per turn.
        out : path, optional
            Directory: ``out/monitor.parquet`` (Parquet parts, streamed every ``chunk``
            turns and at every checkpoint) and ``out/checkpoint.npz``.
        checkpoint_every : int, optional
            Write a checkpoint (particles, turn, random generator states) every N turns
            (needs ``out``).
        resume : bool
            Continue from ``out/checkpoint.npz`` if it exists: the particles are
            restored from it and the monitor rows after it are recomputed.
        progress : callable, optional
            ``progress(turn, n_alive)`` after every turn.

        Returns
        -------
        pandas.DataFrame
            The monitor, one row per turn (column ``turn``: turns counted from the start
            of the run, 1 for the first), or None with ``monitor=False``.
        """
        import pandas as pd
        if turns < 0:
            raise MadcrabError(f"turns must be >= 0, got {turns}")
        if checkpoint_every is not None and out is None:
            raise MadcrabError("checkpoint_every needs an output directory (out=...)")
        outdir = Path(out) if out is not None else None
        stream = None
        target = particles.turn + int(turns)
        if outdir is not None:
            outdir.mkdir(parents=True, exist_ok=True)
            stream = ParquetStream(outdir / MONITOR_DIR)
            ck = outdir / CHECKPOINT
            if resume and ck.exists():
                target = self._load_checkpoint(ck, particles)
                stream.truncate(particles.turn + 1)
            elif not resume:
                stream.truncate(particles.turn + 1)
                if ck.exists():
                    ck.unlink()
        rows: list[dict] = []
        ids = np.flatnonzero(particles.alive)
        # the alive particles, C-contiguous (what the compiled engine takes)
        w = (particles.coords if len(ids) == particles.n
             else array_module(particles.coords).ascontiguousarray(particles.coords[:, ids]))
        a2 = self.aperture ** 2
        beam = self.beam
        try:
            with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
                while particles.turn < target:
                    turn = particles.turn + 1
                    row = None
                    plan = self.runs if _jit.can_run(w) else self.steps
                    for step in plan:
                        if isinstance(step, _jit.Program):
                            lost = step.run(w, a2)
                            ok = lost < 0
                            if not ok.all():
                                w, ids = self._lose(particles, w, ids, ok, turn, lost[~ok])
                            continue
                        if step.kernel is not None:
                            step.kernel(w)
                        else:
                            for h in step.hooks:
                                h.track(w, beam, None)
                        ok = inside(w[0], w[2], a2, step.aperture)
                        if not ok.all():
                            w, ids = self._lose(particles, w, ids, ok, turn, step.element)
                        if step.monitor and monitor:
                            row = self._row(w, turn)
                    if monitor:
                        if row is None:
                            row = self._row(w, turn)
                        if stream is not None:
                            stream.append(row)
                        else:
                            rows.append(row)
                    particles.turn = turn
                    if stream is not None and monitor and len(stream.rows) >= chunk:
                        stream.flush()
                    if checkpoint_every and turn % checkpoint_every == 0:
                        particles.coords[:, ids] = w
                        stream.flush()
                        self._save_checkpoint(outdir / CHECKPOINT, particles, target)
                    if progress is not None:
                        progress(turn, len(ids))
        finally:
            if w is not particles.coords:
                particles.coords[:, ids] = w
            if stream is not None:
                stream.flush()
        if not monitor:
            return None
        if stream is not None:
            return read_monitor(outdir / MONITOR_DIR)
        return pd.DataFrame(rows)

    def losses(self, particles: Particles):
        """The lost particles: a DataFrame with one row per lost particle, columns
        ``particle`` (index), ``turn``, ``element`` (index in ``lattice.elements``),
        ``name``, ``s`` [m], ``apertype`` and the coordinates ``x ... delta`` there.

        A particle stopped by an element's own APERTYPE was stopped at its entrance
        (``s`` of the entrance, ``apertype`` the element's); one beyond the tracker's
        circle (``apertype = "circle"``) was found there after the element (``s`` of its
        exit). The two are told apart by the stored coordinates: at an element's
        entrance a particle is still inside the circle (it was checked at the previous
        exit)."""
        import pandas as pd
        idx = np.flatnonzero(~particles.alive)
        el = particles.lost_element[idx]
        elems = self.lattice.elements
        s = np.asarray(self.lattice.s, dtype=float)[el]
        c = particles.coords[:, idx]
        in_circle = c[0] * c[0] + c[2] * c[2] <= self.aperture ** 2
        own = np.array([element_aperture(elems[i]) is not NO_APERTURE for i in el],
                       dtype=bool) & in_circle & (self.mode == "element")
        s = s - np.where(own, [elems[i].length for i in el], 0.0)
        rows = {"particle": idx, "turn": particles.lost_turn[idx], "element": el,
                "name": [elems[i].name for i in el], "s": s,
                "apertype": [str(elems[i].extra["apertype"]).strip('"').lower() if o
                             else "circle" for i, o in zip(el, own, strict=True)]}
        for k, c in enumerate(("x", "px", "y", "py", "z", "delta")):
            rows[c] = particles.coords[k, idx]
        return pd.DataFrame(rows)

    def _row(self, w: np.ndarray, turn: int) -> dict:
        row = {"turn": turn, **beam_moments(w)}
        row["n_alive"] = int(w.shape[1])
        for hooks in self.elements_at.values():
            for h in hooks:
                mv = getattr(h, "monitor_values", None)
                if mv is not None:
                    row.update({k: float(v) for k, v in mv().items()})
        return row

    @staticmethod
    def _lose(particles: Particles, w, ids, ok, turn: int, element):
        bad = ~ok
        lost = ids[bad]
        particles.coords[:, lost] = w[:, bad]
        particles.alive[lost] = False
        particles.lost_turn[lost] = turn
        particles.lost_element[lost] = element
        return array_module(w).ascontiguousarray(w[:, ok]), ids[ok]

    # ------------------------------------------------------------------ checkpoints
    def _generators(self) -> list[np.random.Generator]:
        gens = [self.rng]
        for hooks in self.elements_at.values():
            for h in hooks:
                g = getattr(h, "rng", None)
                if isinstance(g, np.random.Generator):
                    gens.append(g)
        return gens

    def _save_checkpoint(self, path: Path, particles: Particles, target: int) -> None:
        states = json.dumps([g.bit_generator.state for g in self._generators()])
        tmp = path.with_name(path.name + ".tmp.npz")
        np.savez(tmp, coords=particles.coords, alive=particles.alive,
                 lost_turn=particles.lost_turn, lost_element=particles.lost_element,
                 turn=particles.turn, target=target, rng=np.array(states))
        os.replace(tmp, path)

    def _load_checkpoint(self, path: Path, particles: Particles) -> int:
        with np.load(path) as d:
            if d["coords"].shape != particles.coords.shape:
                raise MadcrabError(
                    f"checkpoint {path} holds {d['coords'].shape[1]} particles, the run "
                    f"{particles.n}")
            particles.coords[:] = d["coords"]
            particles.alive[:] = d["alive"]
            particles.lost_turn[:] = d["lost_turn"]
            particles.lost_element[:] = d["lost_element"]
            particles.turn = int(d["turn"])
            target = int(d["target"])
            states = json.loads(str(d["rng"]))
        for g, s in zip(self._generators(), states, strict=False):
            g.bit_generator.state = s
        return target

    def __repr__(self) -> str:
        return (f"Tracker({self.lattice.name!r}, mode={self.mode!r}, "
                f"{len(self.steps)} steps, monitor at {self.monitor_at!r})")
