"""MAD-X apertures in element-mode tracking (APERTYPE circle, ellipse, rectangle,
rectellipse, with APER_OFFSET): a particle is lost exactly when it is outside the shape
at the element's entrance, with the element, its ``s`` and the turn reported
(``Tracker.losses``), in both engines; the same particles, elements and ``s`` as MAD-X
TRACK (``aperture, recloss``: its TRACKLOSS table); bad APERTURE values raise
MadcrabError, an unmodelled APERTYPE warns.

Oracles: the shapes' definitions (MAD-X user guide, "Aperture"), evaluated here on the
entrance coordinates of a field-free line (``x + l px / (1 + delta)``), independently
of the tracker; and MAD-X 5.09 (cpymad) TRACK on the same line.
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

#: one 2 m element with an aperture between two markers (``{keyword}``: its class; an
#: instrument for madcrab's own checks, a collimator for the MAD-X TRACK comparison; not
#: a drift: MAD-X 5.09's DRIFT has no APERTYPE, it stops, "illegal keyword: apertype")
_LINE = """
beam, particle = proton, energy = 7000;
d1: {keyword}, l = 2.0, apertype = {kind}, aperture = {{{vals}}}, aper_offset = {{{dx}, {dy}}};
m1: marker;
ring: sequence, l = 10, refer = entry;
m1, at = 1; d1, at = 3; m1, at = 7;
endsequence;
"""
LINE = _LINE.replace("{keyword}", "instrument")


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
    # entrance of d1 (refer = entry: d1 spans s = 3 .. 5 m of the 10 m line), turns 1
    # and 2, expanded-Hamiltonian drift
    out, near = [], np.zeros(n, dtype=bool)
    for dist in (3.0, 13.0):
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
    assert np.allclose(lost.loc[sel, "s"], 3.0)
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


MADX_LINE = _LINE.replace("{keyword}", "collimator")


@pytest.mark.parametrize("kind,vals", [("circle", [0.02]), ("ellipse", [0.025, 0.012]),
                                       ("rectangle", [0.02, 0.01]),
                                       ("rectellipse", [0.02, 0.015, 0.025, 0.018])])
def test_losses_as_madx_track(kind, vals):
    """Lost particles, their element and ``s``: madcrab against MAD-X TRACK (one turn,
    ``onepass, aperture, recloss``), particles with angles so that the entrance and
    exit of the 2 m collimator differ; particles within 1e-6 of the boundary skipped."""
    cpymad = pytest.importorskip("cpymad.madx")
    text = MADX_LINE.format(kind=kind, vals=", ".join(map(repr, vals)), dx=0.003, dy=-0.002)
    rng = np.random.default_rng(7)
    n = 120
    x, y = rng.uniform(-0.03, 0.03, (2, n))
    px, py = rng.uniform(-4e-3, 4e-3, (2, n))
    m = cpymad.Madx(stdout=False)
    try:
        m.input(text + "use, sequence = ring;\ntrack, onepass, aperture, recloss;\n")
        for i in range(n):
            m.input(f"start, x = {float(x[i])!r}, px = {float(px[i])!r}, "
                    f"y = {float(y[i])!r}, py = {float(py[i])!r};")
        m.input("run, turns = 1;\nendtrack;")
        t = m.table.trackloss
        mad = {int(k) - 1: (str(e).split(":")[0], float(s_))
               for k, e, s_ in zip(t.number, t.element, t.s, strict=True)}
    finally:
        m.quit()
    lat = loads(text)
    p = Particles(lat.beam, x=x, px=px, y=y, py=py)
    tr = Tracker(lat, monitor_at="end")
    tr.track(p, 1, monitor=False)
    lost = tr.losses(p).set_index("particle")
    u, v = x + 3.0 * px - 0.003, y + 3.0 * py + 0.002
    near = (outside(kind, [w * (1 + 1e-6) for w in vals], u, v)
            != outside(kind, [w * (1 - 1e-6) for w in vals], u, v))
    ours = {int(i): (r["name"], float(r["s"])) for i, r in lost.iterrows()}
    keep = [i for i in range(n) if not near[i]]
    assert {i: mad[i] for i in keep if i in mad} == {i: ours[i] for i in keep if i in ours}
    assert 10 < len(mad) < n - 10
