"""MAD-X BEAMBEAM: a thin lens of the field of a 2-D Gaussian bunch (the strong beam).

The kick on a particle at ``(x, y)`` is that of MAD-X's TWISS (tmbb, tmbb_gauss)::

    Delta px = fk Ex(x - xma, y - yma),   Delta py = fk Ey(x - xma, y - yma),

with ``(Ex, Ey)`` the reduced field of a unit Gaussian of sizes ``sigx``, ``sigy``
(:func:`madcrab.fields.gaussian_field`: ``(x, y)/r^2`` far away, Bassetti-Erskine for a
flat beam) and the strength (tmbb, default ``bbdir = -1``: the strong bunch moves against
the particle)::

    fk = 2 r0 q' N / (gamma0 beta0 q) (1 - beta0^2 bbdir) / (beta0 + (bbdir - 1) bbdir beta0 / 2)

(``2 r0 q' N / gamma0`` with MAD-X's ``option, bb_ultra_relati``), where ``r0`` is the
classical radius of the beam particle (MAD-X's ``arad``), ``q`` its charge, ``q'`` the
element's ``charge`` and ``N`` the element's ``npart`` when it is at least 1, else the
beam's (:meth:`madcrab.beam.Beam.particles_per_bunch`: from ``bcurrent`` and the ring
length when BEAM gives a current). ``fk > 0`` (like charges, head-on) defocuses.

The linear map is the Jacobian of the kick about the entrance orbit (MAD-X's ``re(2,1),
re(2,3), re(4,1), re(4,3)``); off axis the lens is nonlinear and, with ``xma``, ``yma``,
couples the planes. ``sigx`` or ``sigy`` below 1e-16 m: no lens (MAD-X's identity).
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np

from ..beam import Beam
from ..errors import MadxUnsupportedError
from ..fields import gaussian_field, gaussian_field_and_size_derivatives
from ._core import MapElement, eye_maps
from .base import register

#: relative step (of the beam size) of the central difference for dEx/dy = dEy/dx
_CROSS_STEP = 1e-5


def beam_beam_strength(beam: Beam, charge: float, npart: float, bbdir: float = -1.0,
                       ultra_relativistic: bool = False) -> float:
    """MAD-X's ``fk`` of a BEAMBEAM element (tmbb), in m.

    Parameters
    ----------
    beam : Beam
        The particle that is kicked (``arad``, ``charge q``, ``gamma0``, ``beta0``).
    charge : float
        Charge ``q'`` of the strong bunch's particles [e].
    npart : float
        Particles in the strong bunch.
    bbdir : float
        MAD-X's BBDIR: -1 the bunches move in opposite directions (default), +1 the
        same direction, 0 the strong bunch is at rest.
    ultra_relativistic : bool
        MAD-X's ``option, bb_ultra_relati``: ``fk = 2 r0 q' N / gamma0``.
    """
    g, b = beam.gamma, beam.beta
    if ultra_relativistic:
        return 2.0 * beam.arad * charge * npart / g
    d = 0.0 if bbdir == 0 else math.copysign(1.0, bbdir)
    return (2.0 * beam.arad * charge * npart / g / b / beam.charge
            * (1.0 - b * b * d) / (b + 0.5 * (d - 1.0) * d * b))


@register
class BeamBeam(MapElement):
    """MAD-X BEAMBEAM (thin): ``sigx``, ``sigy`` [m], ``xma``, ``yma`` [m] (centre of the
    strong bunch), ``charge`` [e], ``npart``, ``bbdir``, ``bbshape`` (1, Gaussian, the
    only one madcrab has). See the module docstring for the kick and its strength.

    Tracking applies the kick minus its value on the reference orbit
    (``x = y = 0``), so that an offset lens does not move the closed orbit: MAD-X's TWISS
    (without ``option, bborbit``) does not kick the orbit either, and its TRACK
    subtracts the kick on the closed orbit. Where the closed orbit at the lens is zero
    the orbits are MAD-X's; with another orbit through an offset lens madcrab's orbit
    feels the lens's gradient, MAD-X's does not.
    """

    keyword = "beambeam"
    parameters: ClassVar[dict[str, object]] = {
        "sigx": 0.0, "sigy": 0.0, "xma": 0.0, "yma": 0.0, "charge": 1.0, "npart": 0.0,
        "bbshape": 1.0, "width": 0.0, "bbdir": -1.0,
    }
    map_params: ClassVar[tuple[str, ...]] = ("sigx", "sigy", "xma", "yma", "charge",
                                             "npart", "bbshape", "bbdir", "circumference")
    orbit_dependent = True
    #: ring length [m], set by the interpreter (as for RF): the beam's ``npart`` from
    #: ``bcurrent`` needs the revolution frequency
    circumference: float | None = None
    #: MAD-X's ``option, bb_ultra_relati``
    ultra_relativistic: ClassVar[bool] = False

    @property
    def length(self) -> float:
        """A BEAMBEAM element is thin."""
        return 0.0

    def _active(self) -> bool:
        return float(self.sigx) >= 1e-16 and float(self.sigy) >= 1e-16

    def strength(self, beam: Beam) -> float:
        """MAD-X's ``fk`` [m] (:func:`beam_beam_strength`) with this element's
        ``charge``, ``bbdir`` and ``npart`` (the beam's when below 1)."""
        if float(self.bbshape) != 1.0:
            raise MadxUnsupportedError(
                f"{self.name}: BEAMBEAM with bbshape = {self.bbshape:g} (flat-top or hollow "
                "parabolic) is not implemented; only the Gaussian (bbshape = 1)")
        n = float(self.npart)
        if n < 1.0:
            n = beam.particles_per_bunch(self.circumference)
        return beam_beam_strength(beam, float(self.charge), n, float(self.bbdir),
                                  self.ultra_relativistic)

    def kick(self, x: np.ndarray, y: np.ndarray, beam: Beam) -> tuple[np.ndarray, np.ndarray]:
        """``(Delta px, Delta py)`` [rad] of particles at ``(x, y)`` [m] (no
        subtraction; see the class docstring)."""
        ex, ey = gaussian_field(np.asarray(x) - float(self.xma),
                                np.asarray(y) - float(self.yma),
                                float(self.sigx), float(self.sigy))
        fk = self.strength(beam)
        return fk * ex, fk * ey

    def kick_jacobian(self, x: float, y: float, beam: Beam) -> np.ndarray:
        """``[[dpx/dx, dpx/dy], [dpy/dx, dpy/dy]]`` of the kick at ``(x, y)``: the diagonal
        from the field's size derivatives (``dEx/dx = 2 Gx``), the symmetric cross term
        ``dEx/dy = dEy/dx`` by a central difference of the field (step 1e-5 sigma)."""
        sx, sy = float(self.sigx), float(self.sigy)
        xs, ys = float(x) - float(self.xma), float(y) - float(self.yma)
        _, _, gx, gy = gaussian_field_and_size_derivatives(xs, ys, sx, sy)
        h = _CROSS_STEP * sy
        ex_p, _ = gaussian_field(xs, ys + h, sx, sy)
        ex_m, _ = gaussian_field(xs, ys - h, sx, sy)
        cross = float(ex_p - ex_m) / (2.0 * h)
        fk = self.strength(beam)
        return fk * np.array([[2.0 * float(gx), cross], [cross, 2.0 * float(gy)]])

    @classmethod
    def _maps(cls, elems, beam, delta, orbits):
        m = eye_maps(len(elems))
        for i, e in enumerate(elems):
            if not e._active():
                continue
            x, y = (0.0, 0.0) if orbits is None else (orbits[i, 0], orbits[i, 2])
            k = e.kick_jacobian(x, y, beam)
            m[i, 1, 0], m[i, 1, 2] = k[0]
            m[i, 3, 0], m[i, 3, 2] = k[1]
        return m

    def track(self, coords: np.ndarray, beam: Beam) -> None:
        """Thin kick minus the kick on the reference orbit (class docstring)."""
        if not self._active():
            return
        dpx, dpy = self.kick(coords[0], coords[2], beam)
        px0, py0 = self.kick(0.0, 0.0, beam)
        coords[1] += dpx - px0
        coords[3] += dpy - py0
