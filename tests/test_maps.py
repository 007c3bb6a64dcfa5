"""Products of maps: the blocked prefix product and the tree product against the plain
sequential loop ``C_i = M_i C_(i-1)`` (the oracle: what MAD-X does element by element)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from madcrab.optics.maps import cumulative_maps, map_product


def _sequential(maps: np.ndarray) -> np.ndarray:
    out = np.empty_like(maps)
    acc = np.eye(maps.shape[-1])
    for i, m in enumerate(maps):
        acc = m @ acc
        out[i] = acc
    return out


@settings(max_examples=25, deadline=None)
@given(n=st.integers(1, 300), k=st.sampled_from([2, 4, 6]), seed=st.integers(0, 2**16))
def test_products_equal_the_sequential_loop(n, k, seed):
    rng = np.random.default_rng(seed)
    maps = np.eye(k) + 0.1 * rng.normal(size=(n, k, k))
    ref = _sequential(maps)
    scale = np.abs(ref).max(axis=(1, 2))[:, None, None]
    c = cumulative_maps(maps)
    assert c.shape == maps.shape
    assert np.all(np.abs(c - ref) <= 1e-13 * np.maximum(scale, 1.0))
    assert np.allclose(map_product(maps), ref[-1], rtol=0,
                       atol=1e-13 * max(1.0, float(scale[-1, 0, 0])))
    assert np.array_equal(maps, np.eye(k) + 0.1 * np.random.default_rng(seed).normal(
        size=(n, k, k)))  # the input is not modified
