"""Peer check against xtrack on ``lattices/eic_like_ring.seq`` (crab cavities and RF on).

Definitions (docs/physics.md): xtrack's ``dx_zeta`` is madcrab's ``zeta``; its ``dx`` is ``k``,
the slice of the longitudinal eigen-plane at ``z = 0``, so madcrab's
``eta = k / (1 - (J zeta) . k)``. xtrack reports values at element ENTRANCES (its row j+1
is madcrab's row j, the exit of element j) and has an extra ``_end_point`` row. In the
linear approximation xtrack's ``(zeta, pzeta)`` are madcrab's ``(z, delta)``.

1. ``test_definitions_match_xtrack_normal_form`` (fast): xtrack's own normal form
   (``xtrack.linear_normal_form.get_linear_normal_form``) of madcrab's one-turn map,
   carried along the ring with madcrab's maps, and xtrack's formulas for ``dx_zeta`` and
   ``dx`` (``xtrack/twiss/lattice_functions_from_W.py``) give madcrab's zeta and eta to
   1e-9 relative: same definitions, independent mode identification.
2. ``test_xtrack_twiss_6d`` (slow: xtrack compiles its kernels, ~2 min): the full xtrack
   chain, MAD-X file -> cpymad -> ``Line.from_madx_sequence`` -> ``twiss(method="6d")``,
   with two xtrack numerical errors removed (xtrack 0.118.4, measured):

   - xtrack's default thick-bend model (``rot-kick-rot``: the dipole field of a pure
     sector bend applied as kicks in ONE 4th-order Yoshida step of polar drifts, not
     subdivided) moves the reference particle off the reference orbit by 1.23e-8 m of
     zeta and 5e-11 m of x per 11 m, 24.5 mrad bend: 3.15 um of zeta per turn (256
     bends). The 6-D closed orbit then sits at ``delta = 7.82e-7`` (whatever the RF) and,
     with Q' = -100, the tunes at 33.07992 / 36.05990, shifting dx_zeta, dx by 1.3e-3
     (Qs = 0.03) to 2.4e-2 (Qs = 0.069) relative. ``model="bend-kick-bend"`` (xtrack's
     exact sector-bend solution, whose linearisation is MAD-X's SBEND map) keeps the
     reference particle on the design orbit: closed orbit 0, tunes 33.08 / 36.06.
   - ``twiss`` differentiates numerically. Its one-turn matrix is a central difference
     (``ddelta = 1e-6``, ...) whose truncation error, quadratic in the step (measured:
     x100 for x10 steps), is 1.8e-7 m in R16 with this ring's chromatic terms; it gives
     1.15e-6 relative on eta. The test passes instead the Richardson extrapolation
     ``(4 R(h) - R(2h)) / 3`` of xtrack's own ``Line.get_R_matrix`` (default steps h).
     Twiss then carries W along the ring by tracking +-``step_W_sigma`` sigma
     eigenvector particles; at the default 0.01 rounding dominates (3e-7 relative on
     zeta, 4e-6 at 0.001), 0.05-0.3 give a plateau (1e-8 - 9e-8), 1.0 is nonlinear
     (6e-7): the test uses 0.1.
     (``xtrack.tpsa`` is no alternative: in 0.118.4 its tracking treats a CrabCavity
     as the identity.)

   Measured then (Qs = 0.03): max|zeta - dx_zeta| / max|zeta| = 4.2e-8,
   max|eta - k/(1-(J zeta).k)| / max|eta| = 5.9e-8, Qs equal to 3e-8; asserted to 2e-7
   (Qs: 1e-6). Element by element, xtrack's linear maps (TPSA, exact bends) equal
   madcrab's to 4e-15, and its crab-cavity kick to 1e-10 relative (finite difference).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import madcrab
from madcrab.optics.maps import cumulative_maps, transfer_maps

LATTICE = Path(__file__).resolve().parent.parent / "lattices" / "eic_like_ring.seq"


def xtrack_lattice_functions(ws: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """xtrack's dx_zeta..dpy_zeta and dx..dpy from W matrices, as in
    ``xtrack/twiss/lattice_functions_from_W.py`` (xtrack 0.118)."""
    a = ws[:, :4, 4] - ws[:, :4, 5] * (ws[:, 5, 4] / ws[:, 5, 5])[:, None]
    b = ws[:, 4, 4] - ws[:, 4, 5] * ws[:, 5, 4] / ws[:, 5, 5]
    dzeta = a / b[:, None]
    c = ws[:, :4, 5] - ws[:, :4, 4] * (ws[:, 4, 5] / ws[:, 4, 4])[:, None]
    e = ws[:, 5, 5] - ws[:, 5, 4] * ws[:, 4, 5] / ws[:, 4, 4]
    return dzeta, c / e[:, None]


def eta_from_k(zeta: np.ndarray, k: np.ndarray) -> np.ndarray:
    jz = np.stack([zeta[:, 1], -zeta[:, 0], zeta[:, 3], -zeta[:, 2]], axis=1)
    return k / (1.0 - np.einsum("ij,ij->i", jz, k))[:, None]


def madcrab_table(qs: float):
    lat = madcrab.load(LATTICE)
    lat.vars["qs_target"] = qs
    return lat, madcrab.dispersion(lat)


ZETA = ["zeta_x", "zeta_px", "zeta_y", "zeta_py"]
ETA = ["eta_x", "eta_px", "eta_y", "eta_py"]


@pytest.mark.parametrize("qs", [0.069, 0.03])
def test_definitions_match_xtrack_normal_form(qs):
    lnf = pytest.importorskip("xtrack.linear_normal_form")
    lat, table = madcrab_table(qs)
    cum = cumulative_maps(transfer_maps(lat))
    w0, _, _, _ = lnf.get_linear_normal_form(cum[-1])
    dzeta, k = xtrack_lattice_functions(cum @ w0)
    zeta = table[ZETA].to_numpy()
    eta = table[ETA].to_numpy()
    assert np.abs(dzeta - zeta).max() < 1e-9 * np.abs(zeta).max()
    assert np.abs(eta_from_k(dzeta, k) - eta).max() < 1e-9 * np.abs(eta).max()


@pytest.fixture(scope="module")
def xtrack_twiss(xtrack_compiling):
    return _twiss(qs=0.03)


def _twiss(qs: float):
    xt = pytest.importorskip("xtrack")
    madx_mod = pytest.importorskip("cpymad.madx")
    m = madx_mod.Madx(stdout=False)
    m.call(str(LATTICE))
    m.globals["qs_target"] = qs
    m.use("ring")
    line = xt.Line.from_madx_sequence(m.sequence["ring"], deferred_expressions=False)
    line.particle_ref = xt.Particles(mass0=xt.ELECTRON_MASS_EV, q0=-1,
                                     energy0=m.sequence["ring"].beam.energy * 1e9)
    line.build_tracker()
    slip_default = _reference_zeta_slip(line)
    # exact sector bend instead of the default one-step Yoshida integrator (docstring)
    for name in line.element_names:
        if isinstance(line[name], xt.Bend):
            line[name].model = "bend-kick-bend"
    slip_exact = _reference_zeta_slip(line)
    m.twiss()
    summ = m.table.summ
    tw = line.twiss(method="6d", R_matrix=_one_turn_matrix_richardson(line),
                    step_W_sigma=0.1)
    return tw, float(summ.q1[0]), float(summ.q2[0]), slip_default, slip_exact


def _one_turn_matrix_richardson(line) -> np.ndarray:
    """xtrack's one-turn matrix at its closed orbit, central differences with steps h
    and 2h (xtrack's defaults) extrapolated to zero step: error O(h^4)."""
    from xtrack.twiss import DEFAULT_STEPS_R_MATRIX

    co = line.find_closed_orbit()
    r_h = line.get_R_matrix(co, steps=dict(DEFAULT_STEPS_R_MATRIX))["R_matrix"]
    r_2h = line.get_R_matrix(co, steps={k: 2 * v for k, v in
                                        DEFAULT_STEPS_R_MATRIX.items()})["R_matrix"]
    return (4 * r_h - r_2h) / 3


def _reference_zeta_slip(line) -> float:
    """zeta [m] after one turn of the particle starting at zero in all coordinates."""
    p = line.build_particles(x=0, px=0, y=0, py=0, zeta=0, delta=0)
    line.track(p)
    return float(p.zeta[0])


@pytest.mark.slow
@pytest.mark.xtrack_build
def test_xtrack_twiss_6d(xtrack_twiss):
    tw, q1, q2, slip_default, slip_exact = xtrack_twiss
    lat, table = madcrab_table(0.03)
    names = [str(n) for n in tw.name]
    assert names[-1] == "_end_point" and len(names) == len(table) + 1
    # same elements in the same order (xtrack numbers repeated names "da:1", ...)
    assert [n.split(":")[0] for n in names[:-1]] == list(table.name)
    assert np.allclose(np.asarray(tw.s)[1:], table.s, rtol=0, atol=1e-9)
    # with the exact bends the design orbit is xtrack's 6-D closed orbit
    assert abs(slip_exact) < 1e-12
    assert np.abs(tw.delta).max() < 1e-12 and np.abs(tw.x).max() < 1e-12
    assert tw.qx == pytest.approx(q1, abs=1e-8)
    assert tw.qy == pytest.approx(q2, abs=1e-8)
    assert table.attrs["qs"] == pytest.approx(tw.qs, rel=1e-6)
    zx = np.stack([np.asarray(tw[c])[1:] for c in ("dx_zeta", "dpx_zeta", "dy_zeta",
                                                   "dpy_zeta")], axis=1)
    kx = np.stack([np.asarray(tw[c])[1:] for c in ("dx", "dpx", "dy", "dpy")], axis=1)
    zeta = table[ZETA].to_numpy()
    eta = table[ETA].to_numpy()
    dz = np.abs(zeta - zx).max() / np.abs(zeta).max()
    de = np.abs(eta - eta_from_k(zx, kx)).max() / np.abs(eta).max()
    print(f"xtrack reference zeta slip/turn: default bends {slip_default:.3g} m, exact "
          f"bends {slip_exact:.3g} m; qs {tw.qs:.10f} (madcrab {table.attrs['qs']:.10f}); "
          f"max|zeta - dx_zeta|/max|zeta| = {dz:.3g}; "
          f"max|eta - k/(1-(J zeta).k)|/max|eta| = {de:.3g}")
    assert dz < 2e-7 and de < 2e-7
