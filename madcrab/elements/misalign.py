"""Misaligned elements as MAD-X computes them: the frame changes ``tmali1`` at the
entrance and ``tmali2`` at the exit (twiss.f90) around the element's own map.

A misalignment is six numbers ``(dx, dy, ds, dphi, dtheta, dpsi)`` [m, m, m, rad, rad,
rad]: the element displaced by ``(dx, dy, ds)`` and turned by MAD-X's survey rotation
``W(dtheta, dphi, dpsi)`` (``sumtrx``: azimuth ``dtheta`` about ``y``, elevation
``dphi`` about ``x``, roll ``dpsi`` about ``s``) with respect to its entrance frame.
MAD-X takes them from EALIGN (per node) plus the element's own attributes of those
names (its "permanent" misalignment, MAD-X 5.09).

Both frame changes are affine maps in MAD-X's ``(x, px, y, py, t, pt)``, exact as MAD-X
writes them (no second-order terms). ``tmali2`` also depends on where the exit frame
lies with respect to the entrance (``suelem``): ``(0, 0, L)`` for a straight element;
the sector geometry of arc ``L``, ``angle`` and ``tilt`` for SBEND and RBEND (``angle``
and ``tilt`` as the beam sees them at ``BV = -1``); a thin MULTIPOLE's exit turned by its
``knl[0]``; XROTATION, YROTATION, SROTATION and TRANSLATION by their own change of frame.
For a straight element of zero length the exit undoes the entrance exactly.

Where MAD-X applies them (measured in its source): TWISS at every misaligned node, drifts
included, the element seeing the transformed orbit and the table's row at the exit taken
after ``tmali2``; TRACK at every node but the drifts.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from ..beam import Beam
from ._core import from_madx_map, madx_scales
from ._steps import MATRIX, ops_kernel
from .geometry import element_frame, survey_rotation
from .special import _AffineMadx, madx_affine_track

#: the misalignment attributes, in MAD-X's order (EALIGN's first six)
MISALIGNMENTS = ("dx", "dy", "ds", "dphi", "dtheta", "dpsi")


def exit_frame(element, beam: Beam) -> tuple[np.ndarray, np.ndarray]:
    """``(VE, WE)``: the exit frame's displacement ``(3,)`` and rotation ``(3, 3)`` with
    respect to the entrance frame, as MAD-X's ``suelem`` (survey.f90) gives them
    (:func:`~madcrab.elements.geometry.element_frame` of the element as the beam sees
    it)."""
    ve, we, _, _ = element_frame(element.seen_by(beam))
    return ve, np.eye(3) if we is None else we


def entrance_shift(errors, beam: Beam) -> tuple[np.ndarray, np.ndarray]:
    """MAD-X's ``tmali1``: ``(k, R)`` of ``x -> R x + k`` in ``(x, px, y, py, t, pt)``
    (``errors``: the six of :data:`MISALIGNMENTS`, ``(6,)``, or ``(m, 6)`` for ``m``
    nodes at once: ``k (m, 6)``, ``R (m, 6, 6)``)."""
    dx, dy, ds, dphi, dtheta, dpsi = np.moveaxis(np.asarray(errors, dtype=float), -1, 0)
    b, g = beam.beta, beam.gamma
    w = survey_rotation(dtheta, dphi, dpsi)

    def at(i: int, j: int) -> np.ndarray:
        return w[..., i, j]
    s2 = (at(0, 2) * dx + at(1, 2) * dy + at(2, 2) * ds) / at(2, 2)
    r = np.broadcast_to(np.eye(6), w.shape[:-2] + (6, 6)).copy()
    r[..., 1, 1], r[..., 1, 3], r[..., 1, 5] = at(0, 0), at(1, 0), at(2, 0) / b
    r[..., 3, 1], r[..., 3, 3], r[..., 3, 5] = at(0, 1), at(1, 1), at(2, 1) / b
    r[..., 0, 0] = at(1, 1) / at(2, 2)
    r[..., 0, 1] = r[..., 0, 0] * s2
    r[..., 0, 2] = -at(0, 1) / at(2, 2)
    r[..., 0, 3] = r[..., 0, 2] * s2
    r[..., 2, 0] = -at(1, 0) / at(2, 2)
    r[..., 2, 1] = r[..., 2, 0] * s2
    r[..., 2, 2] = at(0, 0) / at(2, 2)
    r[..., 2, 3] = r[..., 2, 2] * s2
    r[..., 4, 0] = at(0, 2) / (at(2, 2) * b)
    r[..., 4, 1] = r[..., 4, 0] * s2
    r[..., 4, 2] = at(1, 2) / (at(2, 2) * b)
    r[..., 4, 3] = r[..., 4, 2] * s2
    r[..., 4, 5] = -s2 / (b * g) ** 2
    k = np.stack(np.broadcast_arrays(
        -(at(1, 1) * dx - at(0, 1) * dy) / at(2, 2), at(2, 0),
        -(at(0, 0) * dy - at(1, 0) * dx) / at(2, 2), at(2, 1), -s2 / b, 0.0 * s2), axis=-1)
    return k, r


def exit_shift(errors, ve: np.ndarray, we: np.ndarray,
               beam: Beam) -> tuple[np.ndarray, np.ndarray]:
    """MAD-X's ``tmali2``: ``(k, R)`` of ``x -> R x + k`` in ``(x, px, y, py, t, pt)``
    (MAD-X: ``R (x + c)``, so ``k = R c``), for the exit frame ``(ve, we)`` of
    :func:`exit_frame`; ``errors (m, 6)``, ``ve (m, 3)``, ``we (m, 3, 3)`` for ``m``
    nodes at once."""
    errors = np.asarray(errors, dtype=float)
    dx, dy, ds, dphi, dtheta, dpsi = np.moveaxis(errors, -1, 0)
    b, g = beam.beta, beam.gamma
    w = survey_rotation(dtheta, dphi, dpsi)
    ve, we = np.asarray(ve, dtype=float), np.asarray(we, dtype=float)
    # the exit's displacement in the entrance frame, then in the exit frame
    v = errors[..., :3] + np.einsum("...ij,...j->...i", w, ve) - ve
    v = np.einsum("...ji,...j->...i", we, v)
    w = np.swapaxes(we, -1, -2) @ w @ we

    def at(i: int, j: int) -> np.ndarray:
        return w[..., i, j]
    s2 = -(at(0, 2) * v[..., 0] + at(1, 2) * v[..., 1] + at(2, 2) * v[..., 2]) / at(2, 2)
    r = np.broadcast_to(np.eye(6), w.shape[:-2] + (6, 6)).copy()
    r[..., 0, 0], r[..., 2, 0], r[..., 4, 0] = at(0, 0), at(1, 0), at(2, 0) / b
    r[..., 0, 2], r[..., 2, 2], r[..., 4, 2] = at(0, 1), at(1, 1), at(2, 1) / b
    r[..., 1, 1] = at(1, 1) / at(2, 2)
    r[..., 0, 1] = r[..., 1, 1] * s2
    r[..., 3, 1] = -at(0, 1) / at(2, 2)
    r[..., 2, 1] = r[..., 3, 1] * s2
    r[..., 1, 3] = -at(1, 0) / at(2, 2)
    r[..., 0, 3] = r[..., 1, 3] * s2
    r[..., 3, 3] = at(0, 0) / at(2, 2)
    r[..., 2, 3] = r[..., 3, 3] * s2
    r[..., 1, 5] = at(0, 2) / (at(2, 2) * b)
    r[..., 0, 5] = r[..., 1, 5] * s2
    r[..., 3, 5] = at(1, 2) / (at(2, 2) * b)
    r[..., 2, 5] = r[..., 3, 5] * s2
    r[..., 4, 5] = -s2 / (b * g) ** 2
    c = np.stack(np.broadcast_arrays(
        (at(1, 1) * v[..., 0] - at(0, 1) * v[..., 1]) / at(2, 2), -at(2, 0),
        (at(0, 0) * v[..., 1] - at(1, 0) * v[..., 0]) / at(2, 2), -at(2, 1), -s2 / b,
        0.0 * s2), axis=-1)
    return np.einsum("...ij,...j->...i", r, c), r


class FrameShift(_AffineMadx):
    """One of a misaligned element's two frame changes (``tmali1`` or ``tmali2``) as an
    affine element: its linear map, orbit step and tracking are those of every MAD-X
    affine map here (:class:`~madcrab.elements.special._AffineMadx`: ``R`` applied in
    the probe's momenta by the optics at ``deltap``, the TWISS orbit at fixed momentum
    moved in the probe's coordinates, tracking on the canonical momenta, ``(t, pt)``
    converted to first order). Not a MAD-X element: not registered."""

    keyword = "misalignment"
    parameters: ClassVar[dict[str, object]] = {}
    map_params: ClassVar[tuple[str, ...]] = ()

    def __init__(self, name: str, kick: np.ndarray, r: np.ndarray):
        super().__init__(name, l=0.0)
        self._kick, self._r = np.asarray(kick, dtype=float), np.asarray(r, dtype=float)

    @property
    def length(self) -> float:
        """Thin."""
        return 0.0

    def madx_map(self, beam: Beam, delta: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        return self._kick, self._r

    def ops(self, beam: Beam) -> list:
        """The change as one affine :data:`~madcrab.elements._steps.MATRIX` operation in
        madcrab's coordinates: ``S R S^-1`` and the offsets ``S k`` (what :meth:`track`
        applies)."""
        m = from_madx_map(self._r, beam.beta)
        return [(MATRIX, np.concatenate([m.ravel(), self._kick * madx_scales(beam.beta)]))]

    def affine_parameters(self, beam: Beam) -> np.ndarray:
        """``R`` (row major), ``k`` and ``beta0`` (43 values): the parameters of
        :func:`~madcrab.elements._steps.madx_affine_step`, the compiled orbit's
        :meth:`orbit_step`."""
        return np.concatenate([self._r.ravel(), self._kick, [beam.beta]])


def step_each_frame_change(changes: list[FrameShift], coords: np.ndarray, beam: Beam,
                           fixed_momentum: bool = True) -> None:
    """Each of ``changes`` on its own column of ``coords`` ``(6, k)``, in place (what
    their :meth:`FrameShift.orbit_step` does, at once)."""
    if changes:
        madx_affine_track(np.array([c._kick for c in changes]),
                          np.array([c._r for c in changes]), coords, beam,
                          probe=coords[5] if fixed_momentum else None)


def frame_shifts(elements: list, errors: np.ndarray, beam: Beam,
                 names: list[str] | None = None) -> list[tuple[FrameShift, FrameShift]]:
    """The entrance and exit :class:`FrameShift` of each of ``elements`` misaligned by
    its row of ``errors`` ``(m, 6)`` (the six of :data:`MISALIGNMENTS`), at once, named
    after ``names`` (default: the elements')."""
    if not len(elements):
        return []
    frames: dict[int, tuple] = {}   # an element object's exit frame once
    ve = np.empty((len(elements), 3))
    we = np.empty((len(elements), 3, 3))
    for j, e in enumerate(elements):
        got = frames.get(id(e))
        if got is None:
            got = frames[id(e)] = exit_frame(e, beam)
        ve[j], we[j] = got
    k_in, r_in = entrance_shift(errors, beam)
    k_out, r_out = exit_shift(errors, ve, we, beam)
    names = [e.name for e in elements] if names is None else names
    return [(FrameShift(f"{name}$entrance", k_in[j], r_in[j]),
             FrameShift(f"{name}$exit", k_out[j], r_out[j]))
            for j, name in enumerate(names)]


def permanent_misalignment(element) -> np.ndarray | None:
    """The element's own misalignment attributes (MAD-X 5.09's permanent misalignment:
    ``q: quadrupole, dx = 1e-3``), or None when it has none; a family whose parameters
    carry those names (TRANSLATION's ``dx, dy, ds``) has none."""
    extra = getattr(element, "extra", None)
    if not extra or extra.keys().isdisjoint(MISALIGNMENTS):   # mostly: no array made
        return None
    params = getattr(element, "parameters", {})
    values = [0.0 if k in params else float(extra.get(k, 0.0) or 0.0) for k in MISALIGNMENTS]
    return np.array(values) if any(values) else None


def node_frame_shifts(lattice) -> dict[int, tuple[FrameShift, FrameShift]]:
    """``{node: (entrance, exit)}`` for every misaligned node of ``lattice``
    (:meth:`~madcrab.lattice.Lattice.misalignments`), kept as its derived data."""
    def compute():
        index, errors = lattice.misalignments()
        # the elements that act alike in their own frame have one exit frame; the
        # frame changes carry each node's own name
        own = lattice.alike(misaligned_apart=False)
        shifts = frame_shifts([lattice.elements[k] for k in own[index].tolist()], errors,
                              lattice.beam, [lattice.elements[i].name for i in index])
        return dict(zip(index.tolist(), shifts, strict=True))
    return lattice.derived("frame shifts", compute)


def node_orbit_step(shifts: tuple[FrameShift, FrameShift] | None, element,
                    coords: np.ndarray, beam: Beam, fixed_momentum: bool) -> None:
    """:meth:`~madcrab.elements.base.Element.orbit_step` of a node: with its frame
    changes ``shifts`` (a misaligned node, :func:`node_frame_shifts`) the entrance
    change, the element in its own frame, the exit change; without (None) the
    element's own step."""
    if shifts is None:
        element.orbit_step(coords, beam, fixed_momentum)
        return
    entrance, exit_ = shifts
    entrance.orbit_step(coords, beam, fixed_momentum)
    element.orbit_step(coords, beam, fixed_momentum)
    exit_.orbit_step(coords, beam, fixed_momentum)


def misaligned_ops(shifts: tuple[FrameShift, FrameShift], ops: list, beam: Beam) -> list:
    """The operations of a misaligned element: its frame changes around its own."""
    return [*shifts[0].ops(beam), *ops, *shifts[1].ops(beam)]


def misaligned_kernel(shifts: tuple[FrameShift, FrameShift], kernel, beam: Beam):
    """A tracking kernel (a function of ``coords (6, n)``, in place) of a misaligned
    element, from the element's own ``kernel``: operations where it is made of them
    (compiled with the rest), else a function around it."""
    if getattr(kernel, "ops", None) is not None:
        return ops_kernel(*misaligned_ops(shifts, kernel.ops, beam))
    entrance, exit_ = shifts

    def run(coords: np.ndarray) -> None:
        entrance.track(coords, beam)
        kernel(coords)
        exit_.track(coords, beam)
    return run
