"""The compiled weak-strong crossing (madcrab.beambeam._jit) against the NumPy path.

Both run the same pure functions (boost_point, slice_kick, the field functions of
madcrab.fields); the NumPy path applies them to whole arrays, the compiled kernel to one
particle at a time. They differ only by rounding (the compiler may contract a*b+c and
orders the luminosity sum differently), so the tolerance is stated relative to the kick:
per coordinate, |compiled - numpy| <= 1e-12 * max |kick| of that coordinate (measured:
~1e-15). The NumPy field itself is checked against integration in test_fields.py.
"""

from __future__ import annotations

import numpy as np
import pytest

from madcrab.beam import EMASS, Beam
from madcrab.beambeam import BeamBeam, StrongBeam
from madcrab.errors import MadcrabError
from madcrab.fields import ROUND_THRESHOLD, gaussian_field_and_size_derivatives

_jit = pytest.importorskip("madcrab.beambeam._jit")
if not _jit.AVAILABLE:  # pragma: no cover
    pytest.skip("numba is not installed", allow_module_level=True)

TOL = 1e-12

BEAM = Beam(particle="electron", mass=EMASS, charge=-1.0, energy=10.0, npart=1.7e11)

# (sigma_x, sigma_y) at the IP: flat, tall, round, nearly round (inside the expansion's
# threshold), just outside it (Bassetti-Erskine with a small sx^2 - sy^2)
GEOMETRIES = {
    "flat": (95e-6, 8.5e-6),
    "tall": (8.5e-6, 95e-6),
    "round": (30e-6, 30e-6),
    "nearly_round": (30e-6, 30e-6 * (1 - 0.4 * ROUND_THRESHOLD)),
    "just_flat": (30e-6, 30e-6 * (1 - 3 * ROUND_THRESHOLD)),
}


def _particles(sx, sy, n, seed):
    """Gaussian particles of about the strong beam's size, some 50-300 sigma out, some
    with x = y = 0 exactly (with no crossing angle the boosted frame keeps them there)."""
    rng = np.random.default_rng(seed)
    c = np.empty((6, n))
    c[0] = rng.normal(0, 1.5 * sx, n)
    c[1] = rng.normal(0, 1e-4, n)
    c[2] = rng.normal(0, 1.5 * sy, n)
    c[3] = rng.normal(0, 1e-4, n)
    c[4] = rng.normal(0, 0.01, n)
    c[5] = rng.normal(0, 5e-4, n)
    far = rng.random(n) < 0.1
    c[0, far] *= rng.uniform(50, 300, far.sum())
    c[2, far] *= rng.uniform(50, 300, far.sum())
    c[:4, :20] = 0.0   # at the origin
    c[0, 20:30] = 0.0  # on an axis
    c[2, 30:40] = 0.0
    return c


def _element(sx, sy, theta_c, hourglass, engine, threads=None):
    sb = StrongBeam(population=0.69e11, sigma_z=0.06, beta_x=0.8, beta_y=0.8 * sy / sx,
                    sigma_x=sx, sigma_y=sy, n_slices=5, hourglass=hourglass,
                    crab="harmonic2" if theta_c else "off")
    return BeamBeam(sb, theta_c=theta_c, revolution_frequency=78e3, engine=engine,
                    threads=threads)


@pytest.mark.parametrize("geometry", sorted(GEOMETRIES))
@pytest.mark.parametrize("theta_c, hourglass", [(0.0, False), (12.5e-3, True)])
def test_compiled_crossing_equals_numpy(geometry, theta_c, hourglass):
    sx, sy = GEOMETRIES[geometry]
    c0 = _particles(sx, sy, 600, seed=len(geometry))
    out = {}
    for engine in ("numpy", "numba"):
        el = _element(sx, sy, theta_c, hourglass, engine)
        c = c0.copy()
        el.track(c, BEAM)
        out[engine] = (c, el.monitor_values())
    (a, ma), (b, mb) = out["numpy"], out["numba"]
    kick = np.max(np.abs(a - c0), axis=1)
    assert np.all(kick[[1, 3]] > 0)  # the element did something
    diff = np.max(np.abs(a - b), axis=1)
    assert np.all(diff <= TOL * kick + 4 * np.finfo(float).eps * np.max(np.abs(a), axis=1)), (
        diff, kick)
    assert np.isfinite(b).all()
    for key in ma:
        assert mb[key] == pytest.approx(ma[key], rel=1e-13), key


def test_threads_do_not_change_the_result():
    sx, sy = GEOMETRIES["flat"]
    c0 = _particles(sx, sy, 1000, seed=3)
    res = []
    for threads in (1, 2):
        el = _element(sx, sy, 12.5e-3, True, "numba", threads=threads)
        c = c0.copy()
        el.track(c, BEAM)
        res.append((c, el.monitor_values()))
    assert np.array_equal(res[0][0], res[1][0])
    assert res[0][1] == res[1][1]


def test_any_memory_layout_and_alive_mask():
    """Fortran-ordered coordinates and an alive mask give what the NumPy path gives (the
    kernel runs on a C-contiguous copy and writes back)."""
    sx, sy = GEOMETRIES["flat"]
    c0 = _particles(sx, sy, 300, seed=5)
    alive = np.arange(300) % 3 != 0
    out = []
    for engine, order in (("numpy", "C"), ("numba", "F")):
        el = _element(sx, sy, 12.5e-3, True, engine)
        c = np.array(c0, order=order)
        el.track(c, BEAM, alive)
        out.append(c)
    assert np.array_equal(out[1][:, ~alive], c0[:, ~alive])
    assert np.allclose(out[1], out[0], rtol=1e-12, atol=1e-18)
    el = _element(sx, sy, 12.5e-3, True, "numba")
    c = np.array(c0, order="F")
    el.track(c, BEAM)
    ref = c0.copy()
    _element(sx, sy, 12.5e-3, True, "numpy").track(ref, BEAM)
    assert np.allclose(c, ref, rtol=1e-12, atol=1e-18)


def test_compiled_field_point_equals_arrays():
    """The per-point field (all regimes chosen by ``if``) against the array version
    (chosen by masks), random points and sizes across the regimes, and the origin: to
    1e-12 of the natural scales ``1/sigma_max`` (E) and ``1/(sigma_x sigma_y)`` (G, rho)
    (measured: 1.4e-13, where Bassetti-Erskine cancels just outside the round threshold
    near the centre, the same cancellation in both)."""
    rng = np.random.default_rng(7)
    n = 400
    sx = 10 ** rng.uniform(-6, -4, n)
    ratio = np.concatenate([10 ** rng.uniform(-1.5, 1.5, n // 2),
                            1 + rng.uniform(-3, 3, n // 2) * ROUND_THRESHOLD])
    sy = sx * ratio
    x = rng.normal(0, 1, n) * sx * 10 ** rng.uniform(-6, 2, n)
    y = rng.normal(0, 1, n) * sy * 10 ** rng.uniform(-6, 2, n)
    x[:5] = y[:5] = 0.0
    ref = np.array(gaussian_field_and_size_derivatives(x, y, sx, sy, with_density=True))
    point = _jit.compiled("_field_g_rho")
    got = np.array([point(x[j], y[j], sx[j], sy[j]) for j in range(n)]).T
    smax = np.maximum(sx, sy)
    scale = np.array([1 / smax, 1 / smax, 1 / (sx * sy), 1 / (sx * sy), 1 / (sx * sy)])
    assert np.all(np.abs(got - ref) <= 1e-12 * scale)
    assert np.all(got[:2, :5] == 0.0)   # no field at the centre


def test_engine_is_checked():
    sx, sy = GEOMETRIES["flat"]
    with pytest.raises(MadcrabError, match="engine"):
        _element(sx, sy, 0.0, False, "fast")
    for bad in (0, 1.5, "2", True):
        with pytest.raises(MadcrabError, match="threads"):
            _element(sx, sy, 0.0, False, "numba", threads=bad)


def test_case_file_sets_the_threads():
    """``[tracking] threads`` of a case file (or ``--set tracking.threads=N``) reaches the
    element."""
    import warnings
    from pathlib import Path

    from madcrab.beambeam.case import apply_settings, build, read_case

    case = read_case(Path(__file__).resolve().parent.parent / "lattices" / "eic_ws_cdr.toml")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        setup = build(apply_settings(case, ["tracking.threads=2"]), seed=1)
    assert setup.beambeam.threads == 2
