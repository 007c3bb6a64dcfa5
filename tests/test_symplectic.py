"""The ground-floor symplectic helpers tested themselves (``madcrab/symplectic.py``).

``symplecticity_error`` is the oracle of many other tests, so it is checked here on maps
that are NOT symplectic, with errors known in closed form, and against a direct numpy
computation with a symplectic form written out by hand. The other helpers are checked by
exact identities (``adj(M) M = det(M) 1``, ``M^-1 M = 1``) and by what each symplectifier
promises (error squared per step; identity on symplectic maps).
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sl
from helpers import random_symplectic
from hypothesis import given, settings
from hypothesis import strategies as st

from madcrab.symplectic import (
    J2,
    J4,
    J6,
    adjugate2,
    det2,
    symplectic_conjugate,
    symplectic_form,
    symplectic_inverse,
    symplecticity_error,
    symplectify_cayley,
    symplectify_first_order,
)

#: The 6x6 form written out, independent of ``symplectic_form``.
J6_BY_HAND = np.array([
    [0, 1, 0, 0, 0, 0], [-1, 0, 0, 0, 0, 0],
    [0, 0, 0, 1, 0, 0], [0, 0, -1, 0, 0, 0],
    [0, 0, 0, 0, 0, 1], [0, 0, 0, 0, -1, 0]], dtype=float)

SEED = 20261217


def direct_error(m: np.ndarray, j: np.ndarray) -> float:
    """``max |M^T J M - J| / max(1, max|M|^2)``, written out for one matrix."""
    err = np.abs(m.T @ j @ m - j).max()
    return float(err / max(1.0, np.abs(m).max() ** 2))


# --------------------------------------------------------------------------- the forms
def test_forms_are_the_block_diagonal_of_j2():
    np.testing.assert_array_equal(J6, J6_BY_HAND)
    np.testing.assert_array_equal(J4, J6_BY_HAND[:4, :4])
    np.testing.assert_array_equal(J2, J6_BY_HAND[:2, :2])
    np.testing.assert_array_equal(symplectic_form(2), J2)
    for n in (2, 4, 6, 8):
        j = symplectic_form(n)
        np.testing.assert_array_equal(j.T, -j)
        np.testing.assert_array_equal(j @ j, -np.eye(n))


def test_odd_dimension_has_no_form():
    with pytest.raises(ValueError, match="even"):
        symplectic_form(5)


# --------------------------------------------------------------------------- the error
def test_error_is_zero_only_for_symplectic_maps():
    rng = np.random.default_rng(SEED)
    for n in (2, 4, 6):
        for _ in range(5):
            assert symplecticity_error(random_symplectic(rng, n)) < 1e-13
    assert symplecticity_error(np.eye(6)) == 0.0


@pytest.mark.parametrize("n", [2, 4, 6])
def test_error_of_a_stretched_coordinate_is_known(n):
    """``diag(a, 1, ...)``: ``M^T J M - J`` has ``+-(a - 1)`` at (0, 1), (1, 0), so the
    error is ``|a - 1| / max(1, a^2)``."""
    for a in (0.5, 1.001, 2.0, 3.0):
        m = np.eye(n)
        m[0, 0] = a
        assert symplecticity_error(m) == pytest.approx(abs(a - 1) / max(1.0, a * a),
                                                      rel=1e-12)


@settings(max_examples=40, deadline=None)
@given(eps=st.floats(-0.5, 0.5).filter(lambda e: abs(e) > 1e-9))
def test_error_of_a_scaled_symplectic_map(eps):
    """``(1 + eps) S`` with ``S`` symplectic: ``M^T J M - J = ((1 + eps)^2 - 1) J`` exactly
    in its largest entry when ``S`` is a rotation (entries <= 1): error
    ``|(1 + eps)^2 - 1| / max(1, (1 + eps)^2)``."""
    c, s = np.cos(0.7), np.sin(0.7)
    rot = sl.block_diag(*[[[c, s], [-s, c]]] * 3)
    m = (1 + eps) * rot
    want = abs((1 + eps) ** 2 - 1) / max(1.0, (1 + eps) ** 2 * max(c, s) ** 2)
    assert symplecticity_error(m) == pytest.approx(want, rel=1e-9)


def test_error_agrees_with_direct_computation_on_random_maps():
    rng = np.random.default_rng(SEED + 1)
    for _ in range(20):
        m = random_symplectic(rng) + rng.normal(size=(6, 6)) * 10 ** rng.uniform(-8, -1)
        assert symplecticity_error(m) == pytest.approx(direct_error(m, J6_BY_HAND), rel=1e-12)
        assert symplecticity_error(m) > 1e-10


def test_error_of_a_batch_is_its_worst_member():
    rng = np.random.default_rng(SEED + 2)
    good = np.stack([random_symplectic(rng) for _ in range(4)])
    bad = good.copy()
    bad[2, 3, 3] += 1e-3
    assert symplecticity_error(good) < 1e-13
    assert symplecticity_error(bad) == pytest.approx(direct_error(bad[2], J6_BY_HAND),
                                                     rel=1e-12)
    assert symplecticity_error(bad[None]) == symplecticity_error(bad)


# --------------------------------------------------------------------------- inverses
def test_symplectic_inverse_is_the_inverse():
    rng = np.random.default_rng(SEED + 3)
    for n in (2, 4, 6):
        m = random_symplectic(rng, n)
        np.testing.assert_allclose(symplectic_inverse(m) @ m, np.eye(n), atol=1e-12)
        np.testing.assert_allclose(symplectic_inverse(m), np.linalg.inv(m), atol=1e-11)
    batch = np.stack([random_symplectic(rng) for _ in range(3)])
    np.testing.assert_allclose(symplectic_inverse(batch) @ batch,
                               np.broadcast_to(np.eye(6), batch.shape), atol=1e-12)


def test_conjugate_of_2x2_is_the_adjugate_for_any_matrix():
    rng = np.random.default_rng(SEED + 4)
    m = rng.normal(size=(7, 2, 2))
    det = np.linalg.det(m)
    np.testing.assert_allclose(det2(m), det, rtol=1e-12)
    for adj in (adjugate2(m), symplectic_conjugate(m)):
        np.testing.assert_allclose(adj @ m, det[:, None, None] * np.eye(2), atol=1e-12)
        np.testing.assert_allclose(m @ adj, det[:, None, None] * np.eye(2), atol=1e-12)
    np.testing.assert_allclose(adjugate2(m), symplectic_conjugate(m), atol=0)


# --------------------------------------------------------------------------- symplectifiers
def test_first_order_symplectifier_squares_the_error():
    """``M (1 + J A / 2)`` with ``A = M^T J M - J``: one step leaves an error of order
    ``A^2``, two steps of order ``A^4``; the correction is of the size of ``A``."""
    rng = np.random.default_rng(SEED + 5)
    s = random_symplectic(rng)
    for eps in (1e-3, 1e-5):
        m = s @ (np.eye(6) + eps * rng.normal(size=(6, 6)))
        e0 = symplecticity_error(m)
        one = symplectify_first_order(m[None], iterations=1)[0]
        two = symplectify_first_order(m[None])[0]
        assert symplecticity_error(one) < 50 * e0 ** 2
        assert symplecticity_error(two) < max(1e-14, 1e3 * e0 ** 4)
        assert np.abs(two - m).max() < 20 * e0
        assert np.abs(two - m).max() > 0.01 * e0
    np.testing.assert_array_equal(symplectify_first_order(s[None])[0], s)


def test_cayley_symplectifier():
    """MAD-X's ``tmsymp``: identity on symplectic maps, symplectic output, close to its
    input; a map with an eigenvalue -1 is returned unchanged."""
    rng = np.random.default_rng(SEED + 6)
    for _ in range(5):
        s = random_symplectic(rng, scale=0.2)
        np.testing.assert_allclose(symplectify_cayley(s), s, atol=1e-12)
        m = s + 1e-6 * rng.normal(size=(6, 6))
        out = symplectify_cayley(m)
        assert symplecticity_error(out) < 1e-12
        assert 1e-8 < np.abs(out - m).max() < 1e-4
    flip = -np.eye(6)
    assert symplectify_cayley(flip) is flip
