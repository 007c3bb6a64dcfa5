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
from scipy.integrate import quad

from madcrab.symplectic import symplectic_form

LATTICES = Path(__file__).resolve().parent.parent / "lattices"


def lattice_path(name: str) -> Path:
    """``lattices/NAME``, which must exist (``pytest.fail`` otherwise)."""
    path = LATTICES / name
    if not path.exists():
        pytest.fail(f"the test expects lattices/{name}, which is missing (renamed?)",
                    pytrace=False)
    return path


def random_symplectic(rng: np.random.Generator, n: int = 6, scale: float = 0.3,
                      free: tuple[int, ...] = ()) -> np.ndarray:
    """``exp(J (S + S^T))`` with ``S`` of normal entries times ``scale``: a random
    ``n x n`` symplectic matrix, coupled in all planes; the Hamiltonian does not depend
    on the coordinates ``free`` (their rows and columns of ``S`` are zero: ``free=(4,)``
    keeps the last momentum, ``(4, 5)`` gives a transverse map)."""
    s = rng.normal(size=(n, n)) * scale
    s = s + s.T
    s[list(free), :] = 0.0
    s[:, list(free)] = 0.0
    return sl.expm(symplectic_form(n) @ s)


def rotation(mu: float, beta: float, alpha: float = 0.0) -> np.ndarray:
    """The 2x2 Twiss rotation by phase ``mu`` [rad] at ``beta`` [m] and ``alpha``."""
    c, s = np.cos(mu), np.sin(mu)
    return np.array([[c + alpha * s, beta * s], [-(1 + alpha ** 2) / beta * s, c - alpha * s]])


def field_by_q_integral(x, y, sx, sy):
    """Ex = x int_0^inf exp(-x^2/(2sx^2+q) - y^2/(2sy^2+q)) / ((2sx^2+q)^1.5 (2sy^2+q)^.5).

    Evaluated in units of s = max(sx, sy) (E scales as 1/s) so that quad sees O(1) numbers.
    """
    s = max(sx, sy)
    x, y, sx, sy = x / s, y / s, sx / s, sy / s

    def integrand(q, first):
        a, b = 2 * sx * sx + q, 2 * sy * sy + q
        e = np.exp(-x * x / a - y * y / b)
        return e / (a**1.5 * b**0.5) if first else e / (a**0.5 * b**1.5)

    ex = x * quad(integrand, 0, np.inf, args=(True,), epsabs=0, epsrel=1e-13, limit=500)[0]
    ey = y * quad(integrand, 0, np.inf, args=(False,), epsabs=0, epsrel=1e-13, limit=500)[0]
    return np.array([ex, ey]) / s


def random_error_select(rng, ncell: int, prefixes: list[str], classes: list[str],
                        kicker_range: bool = False) -> str:
    """A random ``SELECT, FLAG=ERROR`` of the error tests' rings (``random.Random``
    ``rng``; cells ``qd[k]``, ``mb[k]``): by pattern (a name prefix), by class, by range,
    FULL, or (``kicker_range``) the kickers of ``#s/#e``."""
    kind = rng.random()
    if kind < 0.3:
        return f'select, flag=error, pattern="^{rng.choice(prefixes)}";'
    if kind < 0.55:
        return f"select, flag=error, class={rng.choice(classes)};"
    if kind < 0.75:
        a, b = rng.randint(1, ncell), rng.randint(1, ncell)
        return f"select, flag=error, range=qd[{a}]/mb[{b}];"
    if not kicker_range or kind < 0.85:
        return "select, flag=error, full;"
    return "select, flag=error, range=#s/#e, class=kicker;"


def quick_first(values: list, n: int = 1) -> list:
    """``pytest.mark.parametrize`` values with the first ``n`` in the quick subset and
    the others marked ``slow`` (each case of a live-MAD-X test starts a MAD-X: the quick
    subset keeps a few of them)."""
    return [v if i < n else pytest.param(*(v if isinstance(v, tuple) else (v,)),
                                         marks=pytest.mark.slow)
            for i, v in enumerate(values)]

