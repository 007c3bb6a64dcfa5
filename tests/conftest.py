"""Suite-wide set-up: markers and the check that the oracles are installed.

Markers (registered in ``pyproject.toml``): ``slow`` for the long MAD-X / xtrack
comparisons on the large corpus lattices. ``pytest -m "not slow"`` is the quick subset
for a working day (under 2 minutes on 2 cores); ``pytest`` runs everything (under 10).

The oracles (MAD-X through cpymad, xtrack, xfields, hypothesis) are part of the ``test``
extra. Many tests ``importorskip`` them; if one is missing the run stops here with a clear
message instead of skipping a third of the suite in silence. Set
``MADCRAB_ALLOW_MISSING_ORACLES=1`` to run without them on purpose.

Shared helpers (random symplectic maps, Twiss rotations, expected lattice files) are in
``tests/helpers.py``; the corpus recipes in ``tests/corpus.py``.
"""

from __future__ import annotations

import importlib.util
import os

import pytest

ORACLES = ("cpymad", "xtrack", "xobjects", "xfields", "hypothesis")


def pytest_sessionstart(session: pytest.Session) -> None:
    if os.environ.get("MADCRAB_ALLOW_MISSING_ORACLES"):
        return
    missing = [m for m in ORACLES if importlib.util.find_spec(m) is None]
    if missing:
        raise pytest.UsageError(
            f"the test oracles {missing} are not installed (pip install '.[test]'); set "
            "MADCRAB_ALLOW_MISSING_ORACLES=1 to run without them and skip their tests")
