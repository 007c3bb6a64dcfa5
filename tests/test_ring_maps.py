"""``madcrab.optics.ring_maps.RingMaps``: sections, one-turn maps and their accuracy.

Oracles: plain left-to-right numpy products of the element maps, and MAD-X-free
identities (a section from p to q then q to p is the one-turn map; crab-off maps equal
the maps of the same lattice with every VOLT set to 0 by hand).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import madcrab
from madcrab.optics.ring_maps import RingMaps

LATTICES = Path(__file__).resolve().parent.parent / "lattices"


def load(name: str) -> madcrab.Lattice:
    path = LATTICES / name
    if not path.exists():
        raise FileNotFoundError(path)
    return madcrab.load(str(path))


def product(maps: np.ndarray) -> np.ndarray:
    out = np.eye(6)
    for m in maps:
        out = m @ out
    return out


@pytest.mark.parametrize("name", ["crab_ir_dispersion.seq", "eic_like_ring.seq",
                                  "orbit_crab_ring.seq"])
def test_sections_direct_and_from_cumulative(name):
    """Sections (direct tree products) equal a sequential product; C_q C_p^-1 with the
    symplectic inverse agrees with them to the printed accuracy (asserted 1e-9)."""
    lat = load(name)
    rm = RingMaps(lat)
    maps = rm.maps()
    n = len(maps)
    rng = np.random.default_rng(20261217)
    worst = 0.0
    for p, q in rng.integers(0, n, size=(12, 2)):
        idx = np.r_[p:q] if q >= p else np.r_[p:n, 0:q]
        ref = product(maps[idx])
        scale = np.abs(ref).max()
        assert np.abs(rm.section(p, q) - ref).max() < 1e-12 * scale * max(1, len(idx))
        worst = max(worst, np.abs(rm.section_from_cumulative(p, q) - ref).max() / scale)
        # p -> q -> p is the one-turn map at p (p != q)
        if p != q:
            turn = rm.section(q, p) @ rm.section(p, q)
            assert np.abs(turn - rm.one_turn(p)).max() < 1e-10 * np.abs(turn).max()
    print(f"{name}: max |C_q C_p^-1 - direct| / max |direct| = {worst:.3g}")
    assert worst < 1e-9


def test_crab_off_maps_and_lattice_untouched():
    lat = load("crab_ir_ideal.seq")
    volts = [e.volt for e in lat.elements if e.keyword == "crabcavity"]
    rm = RingMaps(lat)
    off = rm.maps(crab=False)
    assert [e.volt for e in lat.elements if e.keyword == "crabcavity"] == volts
    lat.vars["on_crab"] = 0
    assert np.abs(off - madcrab.transfer_maps(lat)).max() == 0.0
    assert rm.orbit_kind(False).startswith("4-D closed orbit")


def test_bad_orbit_argument():
    with pytest.raises(madcrab.MadcrabError, match="closed.*design"):
        RingMaps(load("crab_ir_ideal.seq"), orbit="exact")
