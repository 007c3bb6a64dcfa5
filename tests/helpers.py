"""Set-ups shared by several test modules (one copy of each; fixtures are in conftest.py).

- :func:`lattice_path`: a file of ``lattices/`` that a test expects; a missing file (a
  rename) fails loudly at collection instead of turning the test into a silent skip.
- :func:`random_symplectic`: ``exp(J S)`` with ``S`` symmetric, symplectic to rounding.
- :func:`rotation`: the 2x2 Twiss rotation ``[[c + alpha s, beta s], [-gamma s,
  c - alpha s]]``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import scipy.linalg as sl

from madcrab.symplectic import symplectic_form

LATTICES = Path(__file__).resolve().parent.parent / "lattices"


def lattice_path(name: str) -> Path:
    """``lattices/NAME``, which must exist (``pytest.fail`` otherwise)."""
    path = LATTICES / name
    if not path.exists():
        pytest.fail(f"the test expects lattices/{name}, which is missing (renamed?)",
                    pytrace=False)
    return path


def random_symplectic(rng: np.random.Generator, n: int = 6, scale: float = 0.3) -> np.ndarray:
    """``exp(J (S + S^T))`` with ``S`` of normal entries times ``scale``: a random
    ``n x n`` symplectic matrix, coupled in all planes."""
    s = rng.normal(size=(n, n)) * scale
    return sl.expm(symplectic_form(n) @ (s + s.T))


def rotation(mu: float, beta: float, alpha: float = 0.0) -> np.ndarray:
    """The 2x2 Twiss rotation by phase ``mu`` [rad] at ``beta`` [m] and ``alpha``."""
    c, s = np.cos(mu), np.sin(mu)
    return np.array([[c + alpha * s, beta * s], [-(1 + alpha ** 2) / beta * s, c - alpha * s]])
