"""Symplectic forms and checks used throughout the optics code.

Coordinates ``(x, px, y, py, z, delta)``; the 2-D blocks are ``(x, px)``, ``(y, py)``,
``(z, delta)``.
"""

from __future__ import annotations

import numpy as np

_J2 = np.array([[0.0, 1.0], [-1.0, 0.0]])


def symplectic_form(n: int = 6) -> np.ndarray:
    """The ``n x n`` symplectic form ``J`` (block diagonal of ``[[0, 1], [-1, 0]]``);
    for n = 4 it is the paper's Eq. J4."""
    if n % 2:
        raise ValueError("the symplectic form needs an even dimension")
    return np.kron(np.eye(n // 2), _J2)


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
