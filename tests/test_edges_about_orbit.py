"""Thin dipole edges and thin solenoids about a closed orbit against MAD-X 5.09's TWISS.

MAD-X's rules (twiss.f90), which madcrab follows:

- DIPEDGE (tmdpdg): tmfrng's first-order kick ``Delta x' = h tan(e) x``, ``Delta y' =
  -h tan(psi) y`` (no second-order terms: tmdpdg asks tmfrng for none), tilted; at
  ``deltap`` in ``x' = px/(1+deltap)``, not divided by ``1 + deltap``. So both the maps
  and the orbit at fixed momentum have ``(1 + delta) h tan(e)`` in madcrab's ``px``; the
  dispersion and the tunes are first order, the chromaticity of MAD-X's CHROM (tunes at
  ``deltap + 1e-6``, about the orbit there) sees the orbit's move through the edges
  where sextupoles turn it into focusing.
- thin SOLENOID (tmsol_th): the rotation by ``ksi / (2 (1+deltap))`` and focusing, no
  ``delta`` column and no second-order terms: about an off-axis orbit MAD-X's
  dispersion does not see the chromatic change of the kick.

Oracle: MAD-X 5.09 (cpymad) on seeded random small rings: thin FODO cells whose bends
are what MAKETHIN makes of a sector bend (``name_den`` DIPEDGE, a thin MULTIPOLE with
``knl = {angle}``, ``angle``, ``name_dex`` DIPEDGE; ``e1``, ``e2``, ``fint``, ``fintx``,
``hgap``, ``tilt`` drawn), thin sextupoles, thin solenoids (``ksi``, ``lrad``) and kickers
making a closed orbit of 1-5 mm. Independent check: madcrab's map of each element about
an orbit against finite differences of its orbit step.
"""

from __future__ import annotations

import random
import warnings

import numpy as np
import pytest

import madcrab

cpymad = pytest.importorskip("cpymad.madx")

COLUMNS = ("x", "px", "y", "py", "betx", "bety", "alfx", "alfy", "dx", "dpx", "dy", "dpy",
           "mux", "muy")


def ring(seed: int, makethin: bool = False, deltap: float = 0.0) -> str:
    """A random ring of four thin FODO cells (see the module docstring); with
    ``makethin`` the bends are thick SBENDs that MAD-X's MAKETHIN slices."""
    rng = random.Random(seed)
    u = rng.uniform
    lines = ["beam, particle=proton, pc=10;",
             # tunes 0.29..0.36: far from the half integer
             f"qf: multipole, knl={{0, {u(0.08, 0.1):.5f}}};",
             f"qd: multipole, knl={{0, {-u(0.08, 0.1):.5f}}};"]
    body = []
    for c in range(4):
        at = 10.0 * c
        body += [(at, "qf"), (at + 5, "qd")]
        for j, pos in enumerate((2.5, 7.5)):
            angle, lb = u(0.02, 0.08), 2.0
            e1, e2 = u(-0.05, 0.05), u(-0.05, 0.05)
            fint, fintx, hgap = u(0, 0.6), u(0, 0.6), u(0, 0.05)
            tilt = rng.choice([0.0, u(-0.3, 0.3)])
            b = f"b{c}{j}"
            if makethin:
                lines.append(f"{b}: sbend, l={lb}, angle={angle:.5f}, e1={e1:.4f}, "
                             f"e2={e2:.4f}, fint={fint:.3f}, fintx={fintx:.3f}, "
                             f"hgap={hgap:.4f}, tilt={tilt:.4f};")
                body.append((at + pos, b))
                continue
            h = angle / lb
            lines += [
                f"{b}_den: dipedge, h={h:.6f}, e1={e1:.4f}, fint={fint:.3f}, "
                f"hgap={hgap:.4f}, tilt={tilt:.4f};",
                f"{b}: multipole, knl={{{angle:.5f}}}, angle={angle:.5f}, lrad={lb}, "
                f"tilt={tilt:.4f};",
                f"{b}_dex: dipedge, h={h:.6f}, e1={e2:.4f}, fint={fintx:.3f}, "
                f"hgap={hgap:.4f}, tilt={tilt:.4f};"]
            body += [(at + pos - 1e-9, f"{b}_den"), (at + pos, b),
                     (at + pos + 1e-9, f"{b}_dex")]
        lines.append(f"sx{c}: multipole, knl={{0, 0, {u(-0.5, 0.5):.4f}}};")
        body.append((at + 1.0, f"sx{c}"))
        if rng.random() < 0.7:
            lines.append(f"so{c}: solenoid, l=0, ksi={u(-0.1, 0.1):.5f}, "
                         f"lrad={u(0.3, 1.0):.3f};")
            body.append((at + 4.0, f"so{c}"))
        lines.append(f"k{c}: kicker, hkick={u(-1.5e-4, 1.5e-4):.4e}, "
                     f"vkick={u(-1.5e-4, 1.5e-4):.4e};")
        body.append((at + 6.0, f"k{c}"))
    text = "\n".join(lines + ["r: sequence, l=40, refer=centre;",
                              *(f"{n}, at={a:.9f};" for a, n in sorted(body)), "endsequence;",
                              "use, sequence=r;"])
    if makethin:
        text += "\nselect, flag=makethin, class=sbend, slice=2;\nmakethin, sequence=r;"
        text += "\nuse, sequence=r;"
    return text + "\n"


def madx(text: str, deltap: float) -> tuple[dict, dict]:
    m = cpymad.Madx(stdout=False)
    try:
        m.input(text)
        t = m.twiss(chrom=True, tolerance=1e-15, **({"deltap": str(deltap)} if deltap
                                                    else {}))
        cols = {c: np.asarray(t[c]) for c in COLUMNS}
        summ = {k: float(m.table.summ[k][0]) for k in ("q1", "q2", "dq1", "dq2")}
        return cols, summ
    finally:
        m.quit()


def deviations(text: str, deltap: float = 0.0,
               columns: tuple[str, ...] = COLUMNS) -> dict[str, float]:
    """Largest differences of madcrab's TWISS from MAD-X's: the orbit absolute [m, rad],
    the optics relative to each column's size, the tunes and chromaticities absolute."""
    want, summ = madx(text, deltap)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", madcrab.MadxWarning)
        warnings.simplefilter("ignore", madcrab.MadcrabWarning)
        got = madcrab.twiss(madcrab.loads(text), deltap=deltap)
    dev = {}
    for c in columns:
        g, w = np.asarray(got[c]), want[c]
        assert len(g) == len(w), (c, len(g), len(w))
        scale = 1.0 if c in ("x", "px", "y", "py") else max(float(np.abs(w).max()), 1e-3)
        dev[c] = float(np.abs(g - w).max()) / scale
    for k in ("q1", "q2", "dq1", "dq2"):
        dev[k] = abs(got.attrs[k] - summ[k])
    dev["orbit_size"] = float(max(np.abs(want["x"]).max(), np.abs(want["y"]).max()))
    return dev


#: measured on the 14 rings of the tests (orbits 2.5-14 mm): orbit 1e-13 m, optics
#: 9e-13 of each column's size, tunes 2e-13, dq1 dq2 <= 6e-9 (MAD-X's CHROM: differences
#: over 1e-6 in deltap). Before (the orbit through the edges without MAD-X's 1 + deltap,
#: the thin solenoid's exact delta column): dq1 dq2 up to 9.7e-4, dx dy up to 1.3e-3 of
#: their size; at deltap = 2e-3 the orbit 6.8e-7 m, betas 2.6e-6, tunes 5.8e-7
TOL = {"orbit": 1e-12, "optics": 1e-9, "q": 1e-10, "dq": 1e-6}


def assert_agrees(dev: dict[str, float], text: str) -> None:
    assert 5e-4 < dev["orbit_size"] < 2e-2, dev["orbit_size"]   # an orbit of mm
    bad = {}
    for k, v in dev.items():
        kind = ("orbit" if k in ("x", "px", "y", "py") else "q" if k in ("q1", "q2")
                else "dq" if k in ("dq1", "dq2") else None if k == "orbit_size"
                else "optics")
        if kind and not v <= TOL[kind]:
            bad[k] = v
    assert not bad, f"madcrab vs MAD-X: {bad}\n{text}"


@pytest.mark.parametrize("seed", [0, 1])
def test_thin_edges_and_solenoids_about_an_orbit_vs_madx(seed):
    assert_agrees(deviations(ring(seed)), ring(seed))


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(2, 10))
def test_thin_edges_and_solenoids_about_an_orbit_vs_madx_more(seed):
    assert_agrees(deviations(ring(seed)), ring(seed))


@pytest.mark.slow
@pytest.mark.parametrize("seed", [20, 21])
def test_makethin_edges_about_an_orbit_vs_madx(seed):
    """The same with MAD-X's own MAKETHIN of the bends (its default MAKEDIPEDGE)."""
    assert_agrees(deviations(ring(seed, makethin=True)), ring(seed, makethin=True))


@pytest.mark.slow
@pytest.mark.parametrize("seed", [30, 31])
def test_edges_about_an_orbit_off_momentum_vs_madx(seed):
    """TWISS at ``deltap = 2e-3``: the orbit at fixed momentum through the edges with
    MAD-X's ``(1 + deltap) h tan(e)``, the maps at that ``deltap``, the dispersion in
    the probe's ``pt`` with the thin bends' MAD-X delta column ``knl[0] / (1 +
    deltap)`` (measured 1.4e-12 of its size; before, ``deltap`` relative off: see
    ``test_deltap_vs_madx.py``)."""
    assert_agrees(deviations(ring(seed), deltap=2e-3), ring(seed))


def one_element(text: str):
    """The element ``text`` and the beam (proton, 10 GeV/c) of a lattice of it."""
    lat = madcrab.loads(f"e: {text};\nr: sequence, l=1; e, at=0.5; endsequence;\n"
                        "beam, particle=proton, pc=10;\nuse, sequence=r;\n")
    return next(e for e in lat.elements if e.name == "e"), lat.beam


EDGE = "dipedge, h=0.04, e1=0.07, fint=0.5, hgap=0.04, tilt=0.3"
SOLENOID = "solenoid, l=0, ksi=0.08, lrad=0.5"


@pytest.mark.parametrize("text", [EDGE, SOLENOID])
@pytest.mark.parametrize("delta", [0.0, 3e-3])
def test_map_about_an_orbit_is_the_jacobian_of_the_orbit_step(text, delta):
    """Independent of MAD-X: the transverse 4x4 of the map about an orbit at fixed
    ``delta`` is the Jacobian of :meth:`orbit_step` there (central differences); the
    thin solenoid's ``delta`` column is MAD-X's (zero) with ``madx_chromatic``, the
    derivative of its orbit step in ``delta`` without."""
    el, beam = one_element(text)
    x0 = np.array([3e-3, -2e-4, -4e-3, 1e-4, 0.0, delta])

    def step(x):
        c = np.array(x, dtype=float).reshape(6, 1)
        el.orbit_step(c, beam, fixed_momentum=True)
        return c[:, 0]

    h = 1e-6
    jac = np.column_stack([(step(x0 + h * e) - step(x0 - h * e)) / (2 * h)
                           for e in np.eye(6)])
    m = el.linear_map(beam, orbit=x0)
    assert np.allclose(m[:4, :4], jac[:4, :4], rtol=0, atol=1e-9)
    exact = el.linear_map(beam, orbit=x0, madx_chromatic=False)
    if el.keyword == "solenoid":
        assert np.all(m[:4, 5] == 0.0) and np.all(m[4, :4] == 0.0)
        assert np.abs(exact[:4, 5]).max() > 1e-5            # the orbit makes one
        assert np.allclose(exact[:4, 5], jac[:4, 5], rtol=0, atol=1e-9)


def test_edge_orbit_step_has_madx_momentum_factor():
    """At fixed ``delta`` the edge's orbit kick is ``(1 + delta) h tan(e) x`` (MAD-X's
    TWISS at ``deltap``), the tracked particle's ``h tan(e) x`` (the physical edge, a
    6-D orbit)."""
    el, beam = one_element("dipedge, h=0.05, e1=0.1")
    d, x = 0.01, 2e-3
    fixed = np.array([[x], [0.0], [0.0], [0.0], [0.0], [d]])
    el.orbit_step(fixed, beam, fixed_momentum=True)
    free = np.array([[x], [0.0], [0.0], [0.0], [0.0], [d]])
    el.orbit_step(free, beam, fixed_momentum=False)
    assert fixed[1, 0] == pytest.approx((1 + d) * 0.05 * np.tan(0.1) * x, rel=1e-14)
    assert free[1, 0] == pytest.approx(0.05 * np.tan(0.1) * x, rel=1e-14)
