"""The segment model (above optics): the paper's lumped ring.

The ring is cut at chosen markers (by default the monitor point, e.g. the IP), at every
``elements_at`` name, and at every crab cavity and RF cavity with ``volt != 0``. Between
cuts the particles go through the product of the elements' linear maps (6x6, from
:func:`madcrab.optics.maps.element_maps` about the reference orbit at ``delta = 0``, so
chromatic and nonlinear terms are absent); a cavity of length ``l`` is drift(l/2) (in the
linear maps), its thin sinusoidal kick (paper Eq. pxpz for a crab cavity, the RF energy
kick for an RF cavity), drift(l/2). The maps are evaluated when the plan is built: a new
:class:`~madcrab.tracking.tracker.Tracker` sees changed ``lattice.vars``.
"""

from __future__ import annotations

import numpy as np

from ..elements._core import linear_maps
from ..elements._steps import MATRIX, ops_kernel
from ..elements.drift import drift_maps
from ..elements.misalign import misaligned_kernel, node_frame_shifts
from ..lattice import Lattice
from ..optics.maps import element_maps, map_product
from .tracker import Step

#: families tracked as thin sinusoidal kicks in the segment model
KICK_KEYWORDS = ("crabcavity", "rfcavity")


def matrix_kernel(m: np.ndarray):
    """A kernel applying the 6x6 map ``m`` to particles ``(6, n)`` in place."""
    m = np.array(m, dtype=float)
    kernel = ops_kernel((MATRIX, m.ravel()))
    kernel.matrix = m
    return kernel


def segment_plan(lattice: Lattice, markers, hook_names: set[str], monitor_at: int | None,
                 crab_linear: bool = False) -> list[Step]:
    """The segment-mode plan (see the module docstring).

    Parameters
    ----------
    lattice : Lattice
    markers : list of str or None
        Extra cut points (element names, every occurrence).
    hook_names : set of str
        ``elements_at`` names (cut points with hooks).
    monitor_at : int or None
        Index of the monitor element.
    crab_linear : bool
        Linearised crab kicks.
    """
    beam = lattice.beam
    cut_names = set(hook_names) | {m.lower() for m in (markers or [])}
    names = {e.name for e in lattice.elements}
    missing = cut_names - names
    if missing:
        from ..errors import MadcrabError
        raise MadcrabError(f"segments: no element(s) {sorted(missing)} in {lattice.name!r}")
    maps = element_maps(lattice)
    for i in node_frame_shifts(lattice):   # a drift's misalignment: not in TRACK
        if lattice.elements[i].keyword == "drift":
            maps[i] = linear_maps([lattice.elements[i]], beam)[0]
    steps: list[Step] = []
    pending: list[np.ndarray] = []
    last = -1

    def flush():
        if pending:
            steps.append(Step(matrix_kernel(map_product(np.array(pending))), last, "segment"))
            pending.clear()

    # a misaligned node (not a drift: MAD-X TRACK) is tracked by its own kernel between
    # its frame changes, which are affine: a matrix would lose their offsets
    shifts = {i: v for i, v in node_frame_shifts(lattice).items()
              if lattice.elements[i].keyword != "drift"}
    for i, e in enumerate(lattice.elements):
        kick = None
        if i in shifts:
            flush()
            kernel = e.kernel(beam, crab_linear=crab_linear)
            steps.append(Step(misaligned_kernel(shifts[i], kernel, beam), i, e.name))
            last = i
        elif e.keyword in KICK_KEYWORDS and float(getattr(e, "volt", 0.0) or 0.0):
            kick = e.kick_kernel(beam, crab_linear=crab_linear or getattr(e, "linear", False))
        if kick is not None:
            half = drift_maps(np.array([0.5 * e.length]), beam, np.zeros(1))[0]
            pending.append(half)
            last = i
            flush()
            steps.append(Step(kick, i, e.name))
            pending.append(half)
        elif i not in shifts:
            pending.append(maps[i])
            last = i
        if e.name in cut_names or i == monitor_at:
            flush()
            steps.append(Step(None, i, e.name, monitor=i == monitor_at))
    flush()
    return steps
