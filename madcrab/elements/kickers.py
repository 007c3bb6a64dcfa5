"""Orbit correctors: KICKER, HKICKER, VKICKER, TKICKER (MAD-X's tmcorr).

A kick of ``hkick`` [rad] adds ``hkick`` to ``px`` (normalised to ``p0``, so the angle of
a particle with ``delta`` changes by ``hkick/(1+delta)``, as MAD-X's ``kick/(1+deltap)``);
a thick corrector kicks half at each end of a drift. HKICKER and VKICKER use ``kick``,
KICKER and TKICKER ``hkick`` and ``vkick``. ``tilt`` turns the kick vector by ``tilt``.
The linear map is the drift's, about the orbit inside the element (the z-row terms of a
kicked orbit, as MAD-X's TWISS gets them from its second-order drift map).
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np

from ..beam import Beam
from ._core import MapElement
from ._steps import KICK, ops_kernel
from .base import Element, register
from .drift import Drift, drift_kernel, drift_maps


@register
class Kicker(MapElement):
    """MAD-X KICKER/HKICKER/VKICKER/TKICKER (see the module docstring).

    ``dkn0``, ``dks0`` (not MAD-X attributes: madcrab's record of EFCOMP's ``DKN(0)``,
    ``DKS(0)`` on this node, see :mod:`~madcrab.elements.field_errors`): added to the
    horizontal and the vertical kick of every corrector class before the tilt, not
    divided by the length (MAD-X 5.09's tmcorr, measured)."""

    keyword = "kicker"
    aliases = ("hkicker", "vkicker", "tkicker")
    parameters: ClassVar[dict[str, object]] = {"hkick": 0.0, "vkick": 0.0, "kick": 0.0,
                                               "tilt": 0.0, "sinkick": 0.0, "sinpeak": 0.0,
                                               "sintune": 0.0, "sinphase": 0.0, "dkn0": 0.0,
                                               "dks0": 0.0}
    map_params: ClassVar[tuple[str, ...]] = ("hkick", "vkick", "kick", "tilt", "dkn0",
                                             "dks0")
    bv_attributes: ClassVar[tuple[str, ...]] = ("hkick", "vkick", "kick", "dkn0", "dks0")
    orbit_dependent = True
    track_is_kernel = True
    cuttable = True

    def entrance_pieces(self, fraction: float) -> list[Element] | None:
        """The half kick at the entrance, the drift of ``fraction`` of the length, and
        at ``fraction = 1`` the exit's half kick. At 0.5: MAD-X's tmcorr with
        ``fcentre`` (TWISS, CENTRE: the exit's half kick dropped)."""
        if not self.length:
            return None
        half = self._part(l=0.0, hkick=0.5 * float(self.hkick), vkick=0.5 * float(self.vkick),
                          kick=0.5 * float(self.kick))
        drift = Drift(self.name, l=float(self.l) * fraction)
        return [half, drift, half] if fraction >= 1.0 else [half, drift]

    def kicks(self) -> tuple[float, float]:
        """``(Delta px, Delta py)`` of the whole corrector [rad], tilt applied."""
        kw = self.madx_keyword.lower()
        if kw == "hkicker":
            xk, yk = float(self.kick), 0.0
        elif kw == "vkicker":
            xk, yk = 0.0, float(self.kick)
        else:
            xk, yk = float(self.hkick), float(self.vkick)
        xk, yk = xk + float(self.dkn0), yk + float(self.dks0)
        t = float(self.tilt)
        if t:
            c, s = math.cos(t), math.sin(t)
            xk, yk = xk * c - yk * s, xk * s + yk * c
        return xk, yk

    @classmethod
    def _maps(cls, elems, beam, delta, orbits):
        length = np.array([float(e.l) for e in elems])
        k = np.array([e.kicks() for e in elems]).reshape(len(elems), 2)
        px = 0.5 * k[:, 0]
        py = 0.5 * k[:, 1]
        if orbits is not None:
            px = px + orbits[:, 1]
            py = py + orbits[:, 3]
        return drift_maps(length, beam, delta, px, py)

    def track(self, coords: np.ndarray, beam: Beam) -> None:
        """Half kick, drift, half kick."""
        self.kernel(beam)(coords)

    def kernel(self, beam: Beam, *, crab_linear: bool = False):
        """Half kick, expanded drift (:func:`~madcrab.elements.drift.drift_kernel`),
        half kick."""
        xk, yk = self.kicks()
        half = ops_kernel((KICK, (0.5 * xk, 0.5 * yk)))
        return half + drift_kernel(float(self.l), beam) + half
