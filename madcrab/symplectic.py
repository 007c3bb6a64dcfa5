"""The symplectic linear algebra every layer uses (the ground floor).

Coordinates ``(x, px, y, py, z, delta)``; the 2-D blocks are ``(x, px)``, ``(y, py)``,
``(z, delta)``. Nothing here knows about elements, lattices or optics.
"""

from __future__ import annotations

import numpy as np

#: The 2x2 symplectic form ``[[0, 1], [-1, 0]]``.
J2 = np.array([[0.0, 1.0], [-1.0, 0.0]])


def symplectic_form(n: int = 6) -> np.ndarray:
    """The ``n x n`` symplectic form ``J`` (block diagonal of ``[[0, 1], [-1, 0]]``);
    for n = 4 it is the paper's Eq. J4."""
    if n % 2:
        raise ValueError("the symplectic form needs an even dimension")
    return np.kron(np.eye(n // 2), J2)


J4 = symplectic_form(4)
J6 = symplectic_form(6)


def symplecticity_error(m: np.ndarray) -> float:
    """``max |M^T J M - J|`` relative to ``max(1, |M|^2)``; works on ``(..., n, n)``."""
    m = np.asarray(m, dtype=float)
    j = symplectic_form(m.shape[-1])
    err = np.abs(np.swapaxes(m, -1, -2) @ j @ m - j).max(axis=(-1, -2))
    scale = np.maximum(1.0, np.abs(m).max(axis=(-1, -2)) ** 2)
    return float(np.max(err / scale))


def symplectic_conjugate(m: np.ndarray) -> np.ndarray:
    """``M^+ = -J M^T J`` (for a 2x2 block: the adjugate, ``M^+ M = det(M) 1``)."""
    m = np.asarray(m, dtype=float)
    j = symplectic_form(m.shape[-1])
    return -j @ np.swapaxes(m, -1, -2) @ j


def symplectic_inverse(m: np.ndarray) -> np.ndarray:
    """Inverse of a symplectic matrix, ``-J M^T J``, exact for symplectic input."""
    return symplectic_conjugate(m)


def adjugate2(m: np.ndarray) -> np.ndarray:
    """Adjugate of 2x2 blocks ``(..., 2, 2)``, equal to their symplectic conjugate
    ``-J2 M^T J2``: ``adj(M) M = det(M) 1``."""
    out = np.empty_like(m)
    out[..., 0, 0] = m[..., 1, 1]
    out[..., 1, 1] = m[..., 0, 0]
    out[..., 0, 1] = -m[..., 0, 1]
    out[..., 1, 0] = -m[..., 1, 0]
    return out


def det2(m: np.ndarray) -> np.ndarray:
    """Determinant of 2x2 blocks ``(..., 2, 2)``."""
    return m[..., 0, 0] * m[..., 1, 1] - m[..., 0, 1] * m[..., 1, 0]


def delta_paired_z_row(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The ``z`` row's transverse part ``c = b^T J A`` that makes ``[[A, b], [c, 1]]``
    symplectic in ``(z, delta)``: ``A (..., 4, 4)`` the transverse map, ``b (..., 4)``
    its ``delta`` column; ``(..., 4)``."""
    return np.einsum("...i,ij,...jk->...k", b, J4, a)


def symplectify_first_order(maps: np.ndarray, iterations: int = 2) -> np.ndarray:
    """Symplectic correction of nearly symplectic maps ``(n, 6, 6)``:
    ``M <- M (1 + J A / 2)`` with ``A = M^T J M - J``, which squares the error at each
    step (``A`` is antisymmetric, so ``M'^T J M' = J + O(A^2)``).

    Used where madcrab copies MAD-X's truncated maps (``RE + 2 TE . X`` about an orbit,
    first-order ``dh`` terms off momentum): those are symplectic only to first order in
    the orbit / ``delta``; the correction is of the size of the truncation itself."""
    m = np.array(maps, dtype=float, copy=True)
    for _ in range(iterations):
        a = np.swapaxes(m, -1, -2) @ J6 @ m - J6
        if not np.any(np.abs(a) > 1e-15):
            break
        m = m + m @ (0.5 * (J6 @ a))
    return m


def symplectify_cayley(m: np.ndarray) -> np.ndarray:
    """Nearest-symplectic version of a 6x6 map by MAD-X's ``tmsymp`` (Healey's Cayley
    transform): ``V = (1 - M)(1 + M)^-1``, ``W = (V^s - V) / 2`` with the symplectic
    inverse ``V^s = J^T V^T J``, ``M' = (1 + W)(1 - W)^-1``. Identity on symplectic
    maps; MAD-X's TWISS applies it to the one-turn map before the periodic solution.
    ``m`` may be a stack ``(k, 6, 6)``: each map on its own."""
    m = np.asarray(m)
    eye = np.eye(m.shape[-1])
    try:
        v = (eye - m) @ np.linalg.inv(eye + m)
        vs = symplectic_inverse(v)
        w = 0.5 * (vs - v)
        out = (eye + w) @ np.linalg.inv(eye - w)
    except np.linalg.LinAlgError:
        if m.ndim > 2:   # a singular one in the stack: each on its own
            return np.array([symplectify_cayley(x) for x in m]).reshape(m.shape)
        return m  # an eigenvalue -1 (half-integer tune or unstable): leave it as it is
    if m.ndim == 2:
        return out if np.isfinite(out).all() else m
    bad = ~np.isfinite(out).all(axis=(-2, -1))
    out[bad] = m[bad]
    return out
