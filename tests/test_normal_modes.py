"""madcrab's one eigen-mode solver and its stability diagnosis.

Oracles: constructed one-turn maps whose unstable planes and eigenvalues are known
analytically (a hyperbolic 2x2 block ``[[cosh u, b sinh u], [sinh u / b, cosh u]]`` has
the pair ``exp(+-u)`` and ``cos mu = cosh u``, unchanged by a symplectic similarity), and
the 4-D Edwards-Teng test of ``twiss`` (MAD-X's ``twcpin``): both must name the same
planes with the same ``cos mu``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.linalg import block_diag, expm

import madcrab
from madcrab.errors import UnstableLatticeError
from madcrab.optics.dispersion import closed_orbit_dispersion
from madcrab.optics.normal_modes import eigenmodes
from madcrab.symplectic import J6, symplectic_inverse


def _rotation(q: float, beta: float) -> np.ndarray:
    c, s = math.cos(2 * math.pi * q), math.sin(2 * math.pi * q)
    return np.array([[c, beta * s], [-s / beta, c]])


def _hyperbolic(u: float, beta: float, sign: float) -> np.ndarray:
    """Eigenvalues ``sign exp(+-u)``: ``cos mu = sign cosh u`` (``sign = -1``: a
    half-integer stop band)."""
    return sign * np.array([[math.cosh(u), beta * math.sinh(u)],
                            [math.sinh(u) / beta, math.cosh(u)]])


@settings(max_examples=40, deadline=None)
@given(unstable=st.sets(st.sampled_from("xyz"), min_size=1),
       u=st.floats(0.05, 1.5), sign=st.sampled_from([1.0, -1.0]),
       tunes=st.tuples(st.floats(0.05, 0.45), st.floats(0.55, 0.95),
                       st.floats(0.002, 0.04)),
       coupling=st.floats(0.0, 0.02), seed=st.integers(0, 2**16))
def test_unstable_planes_named_with_cos_mu(unstable, u, sign, tunes, coupling, seed):
    rng = np.random.default_rng(seed)
    betas = (2.0, 7.0, 300.0)
    grow = (1.0, 1.3, 1.7)  # distinct eigenvalues: no degenerate eigenspace to split
    blocks = [_hyperbolic(g * u, b, sign) if p in unstable else _rotation(q, b)
              for p, q, b, g in zip("xyz", tunes, betas, grow, strict=True)]
    # a weak symplectic coupling similarity: eigenvalues (and cos mu) are unchanged
    h = rng.normal(size=(6, 6))
    a = expm(J6 @ (coupling * (h + h.T)))
    m = a @ block_diag(*blocks) @ symplectic_inverse(a)
    with pytest.raises(UnstableLatticeError, match="unstable: no stable") as info:
        eigenmodes(m)
    err = info.value
    assert err.planes == tuple(p for p in "xyz" if p in unstable)
    assert err.plane == err.planes[0]
    for p, g in zip("xyz", grow, strict=True):
        if p in unstable:
            assert err.cos_mu[p] == pytest.approx(sign * math.cosh(g * u), rel=1e-9)
    # the crab-dispersion solver (used by the IR check) raises the same diagnosis
    with pytest.raises(UnstableLatticeError) as info2:
        closed_orbit_dispersion(m)
    assert info2.value.planes == err.planes and str(info2.value) == str(err)


RING = """
qx = 0.31; qz = 0.02; ux = {ux}; uy = {uy};
beam, particle = electron, energy = 10;
m1: matrix, l = 10,
    rm11 := {x11}, rm12 := {x12}, rm21 := {x21}, rm22 := {x11},
    rm33 := cosh(uy), rm34 := 2*sinh(uy), rm43 := sinh(uy)/2, rm44 := cosh(uy),
    rm55 := cos(qz*twopi), rm56 := 50*sin(qz*twopi), rm65 := -sin(qz*twopi)/50,
    rm66 := cos(qz*twopi);
ring: sequence, l = 10, refer = entry;
  m1, at = 0;
endsequence;
use, sequence = ring;
"""


@pytest.mark.parametrize("x_unstable", [False, True])
def test_twiss_and_dispersion_name_the_same_planes(x_unstable):
    """A ring unstable only in y (and one unstable in x and y): ``twiss`` (4-D Edwards-
    Teng, as MAD-X) and ``dispersion`` (6-D eigen-modes, what the IR check uses) name the
    same planes with the same ``cos mu``, ``cosh u`` of the constructed map."""
    x = (("cosh(ux)", "3*sinh(ux)", "sinh(ux)/3") if x_unstable else
         ("cos(qx*twopi)", "3*sin(qx*twopi)", "-sin(qx*twopi)/3"))
    ux, uy = 0.3, 0.2
    lat = madcrab.loads(RING.format(ux=ux, uy=uy, x11=x[0], x12=x[1], x21=x[2]))
    expected = ("x", "y") if x_unstable else ("y",)
    errors = []
    for compute in (madcrab.twiss, madcrab.dispersion):
        with pytest.raises(UnstableLatticeError) as info:
            compute(lat)
        errors.append(info.value)
    for err in errors:
        assert err.planes == expected
        assert err.cos_mu["y"] == pytest.approx(math.cosh(uy), rel=1e-12)
        if x_unstable:
            assert err.cos_mu["x"] == pytest.approx(math.cosh(ux), rel=1e-12)
    assert "vertical" in str(errors[0]) and "vertical" in str(errors[1])
