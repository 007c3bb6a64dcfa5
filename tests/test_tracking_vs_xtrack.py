"""Element tracking against xtrack 0.118 (its own elements and its MAD-X importer via
cpymad), 20 particles.

Same model (expanded drift ``x' = px/(1+delta)``; thick quadrupole solved exactly at
each ``delta``; thin multipole kick): agreement to 1e-12 relative, element by element.
Different model: xtrack's ``Bend`` keeps the exact curvature terms of the bend
Hamiltonian (``(1 + h x)`` times the square root), madcrab's body is the expanded
Hamiltonian linear in ``x`` (MAD-X's TRANSPORT map, exact in ``delta``); the difference
is measured for one bend and for the ring (``lattices/eic_like_ring.seq``, RF and crab
off), where it must stay of the size the bend model explains. The crab kick against
xtrack's ``CrabCavity`` at amplitudes where the sine matters is in
``tests/test_crab_kick.py::test_kicks_vs_xtrack``.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from madcrab import load
from madcrab.beam import Beam
from madcrab.elements.base import element_class
from madcrab.tracking import Particles, Tracker

pytestmark = [pytest.mark.slow, pytest.mark.xtrack_build]
ROOT = Path(__file__).resolve().parents[1]
BEAM = Beam.from_madx({"particle": "electron", "energy": 10.0})


@pytest.fixture(scope="module")
def xt(xtrack_compiling):
    return xtrack_compiling


def _start(n=20, seed=3, a=1e-3):
    rng = np.random.default_rng(seed)
    return rng.normal(size=(6, n)) * np.array([a, a / 10, a, a / 10, 1e-2, 1e-3])[:, None]


def _xt_track(xt, line, c0, turns=1):
    line.build_tracker()
    p = line.build_particles(x=c0[0], px=c0[1], y=c0[2], py=c0[3], zeta=c0[4], delta=c0[5])
    line.track(p, num_turns=turns)
    return np.stack([p.x, p.px, p.y, p.py, p.zeta, p.delta])


def _rel(a, b):
    return max(np.abs(a[i] - b[i]).max() / np.abs(b[i]).max() for i in range(len(a)))


def test_same_model_elements_agree(xt):
    ref = xt.Particles(mass0=xt.ELECTRON_MASS_EV, q0=-1, energy0=10e9)
    cases = [(xt.Drift(length=2.0), "drift", dict(l=2.0)),
             (xt.Quadrupole(length=0.8, k1=0.3), "quadrupole", dict(l=0.8, k1=0.3)),
             (xt.Quadrupole(length=0.8, k1=-0.5), "quadrupole", dict(l=0.8, k1=-0.5)),
             (xt.Multipole(knl=[0, 0, 3.6, 20.0]), "multipole", dict(knl=[0, 0, 3.6, 20.0]))]
    c0 = _start()
    for xe, kind, params in cases:
        line = xt.Line(elements=[xe])
        line.particle_ref = ref
        x = _xt_track(xt, line, c0)
        c = c0.copy()
        element_class(kind)("e", **params).kernel(BEAM)(c)
        assert _rel(c, x) < 1e-12, kind


def test_bend_model_difference_measured(xt):
    """One 3 m, 50 mrad bend at 1 mm / 0.1 mrad amplitudes: madcrab's expanded linear
    body and xtrack's exact bend differ by the curvature terms, ~1e-5 relative in
    ``x, px`` (measured 7e-6); well above rounding, well below the motion."""
    ref = xt.Particles(mass0=xt.ELECTRON_MASS_EV, q0=-1, energy0=10e9)
    line = xt.Line(elements=[xt.Bend(length=3.0, angle=0.05, k0=0.05 / 3.0)])
    line.particle_ref = ref
    c0 = _start()
    x = _xt_track(xt, line, c0)
    c = c0.copy()
    e = element_class("sbend")("b", l=3.0, angle=0.05)
    e.kernel(BEAM)(c)
    d = _rel(c, x)
    assert 1e-7 < d < 1e-4


def test_ring_vs_xtrack_turn_by_turn(xt):
    """eic_like_ring (RF and crab off), 20 particles, turn by turn: the difference grows
    from the bend model alone (the drifts and quadrupoles agree to 1e-12 above); after
    one turn it is ~1e-3 of the amplitude and stays bounded over the turns tracked."""
    madx = pytest.importorskip("cpymad.madx")
    f = ROOT / "lattices" / "eic_like_ring.seq"
    m = madx.Madx(stdout=False)
    m.call(str(f))
    m.globals["on_rf"] = 0
    m.globals["on_crab"] = 0
    m.use("ring")
    line = xt.Line.from_madx_sequence(m.sequence["ring"], deferred_expressions=False)
    line.particle_ref = xt.Particles(mass0=xt.ELECTRON_MASS_EV, q0=-1, energy0=10e9)
    lat = load(f)
    lat.vars["on_rf"] = 0
    lat.vars["on_crab"] = 0
    c0 = _start(a=1e-4)
    turns = int(os.environ.get("MADCRAB_XTRACK_TURNS", "5"))
    x = _xt_track(xt, line, c0, turns)
    p = Particles.from_coords(lat.beam, c0)
    Tracker(lat).track(p, turns, monitor=False)
    d = _rel(p.coords[:4], x[:4])
    assert d < 5e-3 * turns
    # delta is untouched by both codes without RF: identical
    assert np.abs(p.delta - x[5]).max() < 1e-15
