"""MAD-X apertures in element-mode tracking (APERTYPE circle, ellipse, rectangle,
rectellipse, with APER_OFFSET): a particle is lost exactly when it is outside the shape
at the element's exit, with the element, its ``s`` and the turn reported
(``Tracker.losses``), in both engines; bad APERTURE values raise MadcrabError, an
unmodelled APERTYPE warns.

Oracle: the shapes' definitions (MAD-X user guide, "Aperture"), evaluated here on the
exit coordinates of a field-free line (``x + l px / (1 + delta)``), independently of
the tracker.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from madcrab import loads
from madcrab.errors import MadcrabError, MadcrabWarning
from madcrab.tracking import Particles, Tracker, _jit

ENGINES = ["numpy"] + (["numba"] if _jit.AVAILABLE else [])

LINE = """
beam, particle = proton, energy = 7000;
d1: drift, l = 2.0, apertype = {kind}, aperture = {{{vals}}}, aper_offset = {{{dx}, {dy}}};
m1: marker;
ring: sequence, l = 10, refer = entry;
m1, at = 1; d1, at = 3; m1, at = 7;
endsequence;
"""


def outside(kind: str, vals, u, v):
    """MAD-X's shapes: True outside."""
    if kind == "circle":
        return np.hypot(u, v) > vals[0]
    if kind == "ellipse":
        return (u / vals[0]) ** 2 + (v / vals[1]) ** 2 > 1.0
    if kind == "rectangle":
        return (np.abs(u) > vals[0]) | (np.abs(v) > vals[1])
    a, b, c, d = vals
    return (np.abs(u) > a) | (np.abs(v) > b) | ((u / c) ** 2 + (v / d) ** 2 > 1.0)


KINDS = {"circle": 1, "ellipse": 2, "rectangle": 2, "rectellipse": 4}


@settings(max_examples=25, deadline=None)
@given(kind=st.sampled_from(sorted(KINDS)),
       vals=st.lists(st.floats(0.002, 0.05), min_size=4, max_size=4),
       dx=st.floats(-0.005, 0.005), dy=st.floats(-0.005, 0.005),
       seed=st.integers(0, 2**31), engine=st.sampled_from(ENGINES))
def test_particle_lost_iff_outside_the_shape(kind, vals, dx, dy, seed, engine):
    vals = vals[:KINDS[kind]]
    lat = loads(LINE.format(kind=kind, vals=", ".join(map(repr, vals)), dx=dx, dy=dy))
    rng = np.random.default_rng(seed)
    n = 400
    span = 1.5 * max(vals) + 0.005
    x, y = rng.uniform(-span, span, (2, n))
    px, py = rng.uniform(-2e-3, 2e-3, (2, n))
    delta = rng.uniform(-1e-2, 1e-2, n)
    p = Particles(lat.beam, x=x, px=px, y=y, py=py, delta=delta)
    tr = Tracker(lat, engine=engine, monitor_at="end")
    tr.track(p, 2, monitor=False)
    i_d1 = lat.index("d1")
    # exit of d1 (refer = entry: d1 spans s = 3 .. 5 m of the 10 m line), turns 1 and 2,
    # expanded-Hamiltonian drift
    out, near = [], np.zeros(n, dtype=bool)
    for dist in (5.0, 15.0):
        u = x + dist * px / (1 + delta) - dx
        v = y + dist * py / (1 + delta) - dy
        out.append(outside(kind, vals, u, v))
        # clear of the boundary (rounding may put a particle on either side there)
        near |= (outside(kind, [w * (1 + 1e-9) for w in vals], u, v)
                 != outside(kind, [w * (1 - 1e-9) for w in vals], u, v))
    ok = ~near
    lost_ref = out[0] | out[1]
    assert (p.alive[ok] == ~lost_ref[ok]).all()
    assert lost_ref.sum() > 0
    lost = tr.losses(p).set_index("particle")
    assert set(lost.index) == set(np.flatnonzero(~p.alive))
    sel = lost.index[ok[lost.index]]
    assert (lost.loc[sel, "element"] == i_d1).all()
    assert (lost.loc[sel, "turn"] == np.where(out[0][sel], 1, 2)).all()
    assert np.allclose(lost.loc[sel, "s"], 5.0)
    assert (lost.loc[sel, "name"] == "d1").all()
    assert (lost.loc[sel, "apertype"] == kind).all()


def test_bad_aperture_values_raise():
    lat = loads(LINE.format(kind="ellipse", vals="0.01", dx=0, dy=0))
    with pytest.raises(MadcrabError, match="needs 2 APERTURE values"):
        Tracker(lat)
    lat = loads(LINE.format(kind="circle", vals="-0.01", dx=0, dy=0))
    with pytest.raises(MadcrabError, match="must be > 0"):
        Tracker(lat)


def test_unmodelled_apertype_warns_and_zero_aperture_is_none():
    lat = loads(LINE.format(kind="octagon", vals="0.01, 0.01, 0.3, 0.3", dx=0, dy=0))
    with pytest.warns(MadcrabWarning, match="octagon is not modelled"):
        Tracker(lat)
    lat = loads(LINE.format(kind="circle", vals="0", dx=0, dy=0))
    p = Particles(lat.beam, x=0.5)
    Tracker(lat).track(p, 1, monitor=False)
    assert p.alive.all()          # APERTURE = 0: no aperture of its own (MAD-X)
