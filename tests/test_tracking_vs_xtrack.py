"""Element tracking against xtrack 0.118 (its own elements and its MAD-X importer via
cpymad), 20 particles.

Same model (expanded drift ``x' = px/(1+delta)``; thick quadrupole solved exactly at
each ``delta``; thin multipole kick): agreement to 1e-12 relative, element by element.
Different model: xtrack's ``Bend`` keeps the exact curvature terms of the bend
Hamiltonian (``(1 + h x)`` times the square root), madcrab's body is the expanded
Hamiltonian linear in ``x`` (MAD-X's TRANSPORT map, exact in ``delta``); the difference
is measured for one bend. xtrack's ``model="expanded"`` bend is madcrab's body (1e-13
for one bend), so the rings are tracked with it, 1000 turns: ``lattices/eic_like_ring.seq``
(RF and crab off) and the corpus PIMMS ring (six sextupoles, protons at
``beta0 = 0.43``) agree to 1e-9 relative turn by turn, except PIMMS' ``zeta`` where the
bends' path length at low energy differs (named and measured below). The crab kick against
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


def _expanded_bends(xt, line):
    """xtrack's ``model="expanded"`` for every bend: madcrab's body (1e-13 for one bend,
    against ~1e-5 for xtrack's default exact bend, :func:`test_bend_model_difference_measured`)."""
    for name in line.element_names:
        if isinstance(line[name], xt.Bend):
            line[name].model = "expanded"


def _turn_by_turn(xt, line, lat, turns: int, every: int = 100) -> np.ndarray:
    """Largest relative difference of each coordinate (to the coordinate's largest
    value in xtrack) over checkpoints every ``every`` turns: array (6,)."""
    line.build_tracker()
    c0 = _start(a=1e-4)
    c0[4:] *= 0.1   # zeta 1 mm, delta 1e-4
    px = line.build_particles(x=c0[0], px=c0[1], y=c0[2], py=c0[3], zeta=c0[4], delta=c0[5])
    pm = Particles.from_coords(lat.beam, c0.copy())
    tracker = Tracker(lat)
    worst = np.zeros(6)
    for _ in range(turns // every):
        line.track(px, num_turns=every)
        tracker.track(pm, every, monitor=False)
        assert (px.state > 0).all() and pm.coords.shape[1] == 20   # nothing lost
        x = np.stack([px.x, px.px, px.y, px.py, px.zeta, px.delta])
        worst = np.maximum(worst, [np.abs(pm.coords[i] - x[i]).max() / np.abs(x[i]).max()
                                   for i in range(6)])
    return worst


TURNS = int(os.environ.get("MADCRAB_XTRACK_TURNS", "1000"))


def test_ring_vs_xtrack_turn_by_turn(xt):
    """eic_like_ring (RF and crab off), 20 particles, 1000 turns with xtrack's expanded
    bend: every coordinate to 1e-9 relative at every 100th turn (measured: x..py 2.6e-10,
    zeta 7.4e-10, delta 5e-13 -- xtrack's delta is recomputed from its ptau)."""
    madx = pytest.importorskip("cpymad.madx")
    f = ROOT / "lattices" / "eic_like_ring.seq"
    m = madx.Madx(stdout=False)
    m.call(str(f))
    m.globals["on_rf"] = 0
    m.globals["on_crab"] = 0
    m.use("ring")
    line = xt.Line.from_madx_sequence(m.sequence["ring"], deferred_expressions=False)
    line.particle_ref = xt.Particles(mass0=xt.ELECTRON_MASS_EV, q0=-1, energy0=10e9)
    m.exit()
    _expanded_bends(xt, line)
    lat = load(f)
    lat.vars["on_rf"] = 0
    lat.vars["on_crab"] = 0
    d = _turn_by_turn(xt, line, lat, TURNS)
    print("eic_like_ring: max relative difference per coordinate", d)
    assert (d < 1e-9).all()


def test_corpus_sextupole_ring_vs_xtrack_turn_by_turn(xt):
    """The corpus PIMMS ring (96 elements, six sextupoles, 16 bends, 0.44 GeV/c
    protons, ``beta0 = 0.43``; no RF), 20 particles, 1000 turns, expanded bends:
    ``x, px, y, py`` to 1e-9 relative (measured 5.5e-11) and ``delta`` to 1e-11
    (2.9e-12). ``zeta`` differs by the bends' path length at this low energy: madcrab's
    body and xtrack's expanded bend differ by 2.8e-5 of the ``zeta`` change through one
    3 m, 0.2 rad bend at 0.44 GeV/c (drift, quadrupole and sextupole by < 1e-9); over
    the ring that is 9.6e-5 of the largest ``zeta`` (constant from turn 100 on: the
    same relative slip every turn); asserted between 1e-5 and 3e-4."""
    from corpus import load as corpus_load
    from corpus import madx as corpus_madx
    from corpus import recipe

    r = recipe("xt_pimms")
    with corpus_madx(r) as m:
        seq = m.sequence[r.sequence]
        b = seq.beam
        line = xt.Line.from_madx_sequence(seq, deferred_expressions=False)
        line.particle_ref = xt.Particles(mass0=b.mass * 1e9, q0=b.charge, p0c=b.pc * 1e9)
    _expanded_bends(xt, line)
    lat = corpus_load(r)
    assert lat.beam.beta == pytest.approx(0.428, abs=1e-3)
    d = _turn_by_turn(xt, line, lat, TURNS)
    print("PIMMS: max relative difference per coordinate", d)
    assert (d[:4] < 1e-9).all()
    assert d[5] < 1e-11
    assert 1e-5 < d[4] < 3e-4
