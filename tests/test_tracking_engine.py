"""The compiled tracking engine (numba, :mod:`madcrab.tracking._jit`) against the NumPy
kernels applied element by element (``Tracker(engine="numpy")``): same coordinates to
1e-14 relative, same losses (turn and element), on a ring with every family whose
kernel is made of steps and two that are not (solenoid, MATRIX: they cut the compiled
runs), in element and segment modes; and body by body over generated strengths (the
three branches of the focusing functions), amplitudes and momenta.

The oracle is the NumPy path, which the symplecticity, linear-map, MAD-X and xtrack
tests check; this test shows that compiling, fusing runs of elements and computing
each distinct body's focusing functions once per particle change nothing.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from madcrab import loads
from madcrab.beam import Beam
from madcrab.elements._core import thick_body_kernel
from madcrab.tracking import Particles, Tracker, _jit

pytestmark = pytest.mark.skipif(not _jit.AVAILABLE, reason="numba is not installed")

RING = """
beam, particle = electron, energy = 10;
kqf = 0.25; kqd = -0.25;
qf: quadrupole, l = 0.5, k1 := kqf;
qd: quadrupole, l = 0.5, k1 := kqd;
qt: quadrupole, l = 0.3, k1 = 0.4, tilt = 0.1, apertype = ellipse, aperture = {0.05, 0.03};
qs: quadrupole, l = 0.2, k1 = 1e-4;
sf: sextupole, l = 0.2, k2 = 8.0;
oc: octupole, l = 0.2, k3 = 50.0;
mp: multipole, knl = {0.0, 0.01, 0.5, 3.0}, ksl = {0.0, 0.002};
b: sbend, l = 2.0, angle = 0.1, e1 = 0.02, e2 = 0.03, k1 = 0.01, hgap = 0.02, fint = 0.5;
bt: sbend, l = 1.0, angle = 0.02, tilt = 0.05, apertype = rectellipse,
    aperture = {0.06, 0.04, 0.07, 0.045};
rb: rbend, l = 1.0, angle = 0.03;
hk: hkicker, l = 0.2, kick = 1e-5;
sol: solenoid, l = 0.5, ks = 0.05;
mx: matrix, rm11 = 1, rm22 = 1, rm33 = 1, rm44 = 1, rm55 = 1, rm66 = 1, rm12 = 0.1;
cc: crabcavity, freq = 400, volt = 2.0, tilt = 0.02;
rf: rfcavity, freq = 500, volt = 10.0, lag = 0.5, l = 0.4;
ip: marker;
ring: sequence, l = 50, refer = entry;
ip, at = 0;
qf, at = 2; sf, at = 3; b, at = 4; qd, at = 10; b, at = 12; qt, at = 15;
cc, at = 16; oc, at = 17; mp, at = 18;
qf, at = 20; sf, at = 21; b, at = 22; qd, at = 28; b, at = 30; hk, at = 33;
rf, at = 34; qf, at = 35; qd, at = 36; qs, at = 37; bt, at = 38; rb, at = 40;
sol, at = 42; mx, at = 43; qf, at = 44; cc, at = 47;
endsequence;
"""


@pytest.fixture(scope="module")
def ring():
    return loads(RING)


def _beam(lat, n, seed=3):
    rng = np.random.default_rng(seed)
    s = np.array([3e-4, 3e-5, 3e-4, 3e-5, 1e-2, 1e-3])[:, None]
    c = rng.normal(size=(6, n)) * s
    c[1, :5] = [0.05, 0.1, 0.2, -0.3, 0.5]      # lost at different elements
    c[0, 5] = 1e200                             # overflows: lost at the first magnet
    return Particles.from_coords(lat.beam, c)


@pytest.mark.parametrize("mode", ["element", "segments"])
def test_engines_agree_on_every_family(ring, mode):
    """numba and NumPy engines: coordinates to 1e-14 of each coordinate's scale, the
    same particles lost at the same turn and element."""
    a = _beam(ring, 300)
    b = a.copy()
    ta = Tracker(ring, mode=mode, engine="numba", aperture=0.1)
    tb = Tracker(ring, mode=mode, engine="numpy", aperture=0.1)
    assert ta.engine == "numba" and tb.engine == "numpy"
    assert any(isinstance(r, _jit.Program) for r in ta.runs)
    da = ta.track(a, 3)
    db = tb.track(b, 3)
    assert (a.alive == b.alive).all()
    assert (a.lost_turn == b.lost_turn).all()
    assert (a.lost_element == b.lost_element).all()
    assert (~a.alive).sum() >= 5
    assert len(set(a.lost_element[~a.alive])) >= 3
    alive = a.alive
    scale = np.abs(b.coords[:, alive]).max(axis=1)[:, None]
    assert (np.abs(a.coords[:, alive] - b.coords[:, alive]) <= 1e-14 * scale).all()
    lost = ~alive & np.isfinite(b.coords).all(axis=0)
    assert np.allclose(a.coords[:, lost], b.coords[:, lost], rtol=1e-14, atol=0)
    cols = [c for c in da.columns if c != "turn"]
    assert np.allclose(da[cols].to_numpy(), db[cols].to_numpy(), rtol=1e-12, atol=1e-300)


BEAM = Beam.from_madx({"particle": "proton", "energy": 5.0})


@settings(max_examples=60, deadline=None)
@given(length=st.floats(0.05, 5.0), k1=st.floats(-2.0, 2.0), angle=st.floats(-0.2, 0.2),
       tiny=st.booleans(), seed=st.integers(0, 2**31))
def test_body_program_equals_numpy_kernel(length, k1, angle, tiny, seed):
    """A run of the same body three times (slot computed once) and a drift, compiled,
    equals the NumPy kernel applied three times: every branch of the focusing
    functions (series, trigonometric, hyperbolic), on and far off momentum."""
    if tiny:
        k1 *= 1e-5
    h = angle / length
    body = thick_body_kernel(length, h, h, k1, BEAM)
    rng = np.random.default_rng(seed)
    c = rng.normal(size=(6, 40)) * np.array([1e-3, 1e-4, 1e-3, 1e-4, 1e-2, 1e-2])[:, None]
    c[5, :4] = [-0.3, 0.2, 0.05, -0.05]
    ref = c.copy()
    for _ in range(3):
        body(ref)
    prog = _jit.Program([body, body, body], [0, 1, 2])
    lost = prog.run(c, np.inf)
    assert (lost < 0).all()
    scale = np.abs(ref).max(axis=1)[:, None]
    assert (np.abs(c - ref) <= 1e-14 * scale).all()
