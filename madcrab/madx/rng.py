"""MAD-X's random generator, number for number (its default kind, ``mad_rand.c``).

MAD-X draws ``ranf()``, ``gauss()`` and ``tgauss(cut)`` from one stream: Knuth's
subtractive generator (55 integers below 1e9, lags 24 and 55, refilled 55 at a time),
seeded with 123456789 when MAD-X starts and again by ``EOPTION, SEED = s``
(``init55``). ``gauss()`` is the polar Box-Muller method, keeping one of each pair;
``tgauss(cut)`` draws ``gauss()`` until ``|g| <= |cut|`` (0 without drawing where
``cut <= 0``). Measured against MAD-X 5.09 through cpymad: the same numbers bit for bit.
"""

from __future__ import annotations

import math

#: MAD-X's modulus, table size and lags (``MAX_RAND``, ``NR_RAND``, ``NJ_RAND``,
#: ``ND_RAND``)
_MAX, _NR, _NJ, _ND = 1_000_000_000, 55, 24, 21
#: the seed MAD-X starts with (``mad_init_c``)
START_SEED = 123456789


class MadxRandom:
    """One MAD-X random stream (see the module docstring); starts as MAD-X does."""

    def __init__(self, seed: int = START_SEED):
        self._table = [0] * _NR
        self._next = _NR
        self.seed(seed)

    def seed(self, seed: int) -> None:
        """Restart the stream from ``seed`` (MAD-X's ``init55``: ``|seed| mod 1e9``)."""
        table = self._table
        j, k = abs(int(seed)) % _MAX, 1
        table[_NR - 1] = j
        for i in range(_NR - 1):
            ii = (_ND * (i + 1)) % _NR
            table[ii - 1] = k
            k = j - k
            if k < 0:
                k += _MAX
            j = table[ii - 1]
        for _ in range(3):   # MAD-X's warm-up
            self._refill()

    def _refill(self) -> None:
        """MAD-X's ``irngen``: the next 55 integers."""
        t = self._table
        for i in range(_NJ):
            j = t[i] - t[i + _NR - _NJ]
            t[i] = j + _MAX if j < 0 else j
        for i in range(_NJ, _NR):
            j = t[i] - t[i - _NJ]
            t[i] = j + _MAX if j < 0 else j
        self._next = 0

    def ranf(self) -> float:
        """A number in [0, 1) from the flat distribution (MAD-X ``ranf()``, ``frndm``)."""
        if self._next == _NR:
            self._refill()
        v = (1.0 / _MAX) * self._table[self._next]
        self._next += 1
        return v

    def gauss(self) -> float:
        """A number from the normal distribution (MAD-X ``gauss()``, ``grndm``)."""
        x1, x2 = 2 * self.ranf() - 1.0, 2 * self.ranf() - 1.0
        r2 = x1 * x1 + x2 * x2
        while r2 > 1.0:
            x1, x2 = 2 * self.ranf() - 1.0, 2 * self.ranf() - 1.0
            r2 = x1 * x1 + x2 * x2
        return x1 * math.sqrt(-2 * math.log(r2) / r2)

    def tgauss(self, cut: float) -> float:
        """``gauss()`` cut at ``|cut|`` sigmas, 0 where ``cut <= 0`` (MAD-X ``tgauss``,
        ``tgrndm``)."""
        if not cut > 0.0:
            return 0.0
        g = self.gauss()
        while abs(g) > abs(cut):
            g = self.gauss()
        return g
