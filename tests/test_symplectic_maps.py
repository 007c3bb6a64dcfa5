"""Symplecticity of element maps, cumulative maps and one-turn maps.

Oracle: the symplectic condition itself, ``M^T J M = J`` to 1e-12 relative to
``max(1, |M|^2)`` (:func:`madcrab.symplectic.symplecticity_error`), on
- a line of every element family with random parameters, linearised about a random
  tracked orbit off momentum (so feed-down and chromatic terms are exercised);
- every cumulative map and the one-turn map of every corpus lattice madcrab loads and of
  ``lattices/fodo_ring.seq``, about the closed orbit.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
from corpus import MANIFEST, load, params

import madcrab
from madcrab.optics.closed_orbit import closed_orbit_4d, track_orbit
from madcrab.optics.maps import cumulative_maps, element_maps
from madcrab.symplectic import symplecticity_error

HERE = Path(__file__).parent
TOL = 1e-12


def random_line(seed: int) -> str:
    """MAD-X text: one element of each family, random strengths, a 2 GeV proton beam."""
    rng = np.random.default_rng(seed)

    def u(a, b):
        return f"{rng.uniform(a, b):.15g}"

    return f"""
beam, particle=proton, energy=2.0;
q:   quadrupole, l={u(0.2, 1)}, k1={u(-0.5, 0.5)}, k1s={u(-0.05, 0.05)}, tilt={u(-0.2, 0.2)};
b:   sbend, l={u(0.5, 2)}, angle={u(-0.2, 0.2)}, k1={u(-0.1, 0.1)}, e1={u(-0.05, 0.05)},
     e2={u(-0.05, 0.05)}, fint={u(0, 0.6)}, hgap={u(0, 0.04)}, tilt={u(-0.1, 0.1)};
rb:  rbend, l={u(0.5, 2)}, angle={u(-0.1, 0.1)}, k1={u(-0.05, 0.05)};
de:  dipedge, h={u(-0.2, 0.2)}, e1={u(-0.1, 0.1)}, fint={u(0, 0.5)}, hgap={u(0, 0.03)};
sx:  sextupole, l={u(0.1, 0.5)}, k2={u(-5, 5)}, k2s={u(-1, 1)};
oc:  octupole, l={u(0.1, 0.5)}, k3={u(-50, 50)};
mp:  multipole, knl={{{u(-1e-3, 1e-3)}, {u(-0.1, 0.1)}, {u(-1, 1)}, {u(-5, 5)}}},
     ksl={{{u(-1e-3, 1e-3)}, {u(-0.1, 0.1)}, {u(-1, 1)}}};
so:  solenoid, l={u(0.5, 2)}, ks={u(-0.5, 0.5)};
kk:  kicker, l={u(0, 0.5)}, hkick={u(-1e-4, 1e-4)}, vkick={u(-1e-4, 1e-4)};
hk:  hkicker, l=0, kick={u(-1e-4, 1e-4)};
vk:  vkicker, l=0.1, kick={u(-1e-4, 1e-4)};
rf:  rfcavity, l={u(0.1, 1)}, volt={u(0.1, 5)}, freq={u(100, 800)}, lag={u(0, 1)};
cc:  crabcavity, l={u(0, 0.5)}, volt={u(0.1, 5)}, freq={u(100, 800)}, lag={u(0, 1)};
d:   drift, l={u(0.1, 2)};
mk:  marker;
line0: line = (mk, q, d, b, d, rb, de, d, sx, oc, mp, d, so, kk, hk, vk, d, rf, cc, d, mk);
"""


@pytest.mark.parametrize("seed", range(6))
def test_random_elements_symplectic(seed):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        lat = madcrab.loads(random_line(seed) + "use, sequence=line0;\n")
    rng = np.random.default_rng(100 + seed)
    start = np.array([*rng.normal(0, 1e-3, 4), rng.normal(0, 1e-3), rng.normal(0, 1e-3)])
    orbit = track_orbit(lat, start)
    maps = element_maps(lat, orbits=orbit[:-1])
    for e, m in zip(lat.elements, maps, strict=True):
        err = symplecticity_error(m)
        assert err <= TOL, f"{e!r}: |M^T J M - J| = {err:.3e} (seed {seed})"
    cum = cumulative_maps(maps)
    assert symplecticity_error(cum) <= TOL


NAMES = params(sorted(MANIFEST)) + ["fodo_ring"]


@pytest.mark.parametrize("name", NAMES)
def test_lattice_maps_symplectic(name):
    try:
        if name == "fodo_ring":
            lat = madcrab.loads('call, file="fodo_ring.seq";\n', cwd=HERE.parent / "lattices")
        else:   # the manifest's recipe (corpus.recipe), MAD-X's warnings silenced
            lat = load(name)
    except madcrab.MadxUnsupportedError as exc:
        pytest.skip(f"madcrab refuses {name}: {exc}")
    ring = MANIFEST.get(name, {}).get("twiss_mode", "ring") == "ring"
    if ring:
        entrance = closed_orbit_4d(lat).entrance
    else:
        entrance = track_orbit(lat, np.zeros(6))
    maps = element_maps(lat, orbits=entrance[:-1])
    # the error of the worst map, over the stack at once (one element at a time took 5 s
    # on the HL-LHC); the element is named only when it fails
    if symplecticity_error(maps) > TOL:
        errs = np.array([symplecticity_error(m) for m in maps])
        worst = int(np.argmax(errs))
        pytest.fail(f"{name}: element {lat.elements[worst]!r}: {errs[worst]:.3e}")
    cum = cumulative_maps(maps)
    cerr = symplecticity_error(cum)
    assert cerr <= TOL, f"{name}: cumulative map error {cerr:.3e}"
    assert symplecticity_error(cum[-1]) <= TOL
