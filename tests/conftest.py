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


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """``xtrack_build`` tests compile an xtrack tracking kernel for their line (xtrack
    0.118 has none prebuilt for these element sets: 2-13 min of C compile each on 2
    cores), which does not fit the suite's 10 minutes: they run with
    ``MADCRAB_XTRACK_PEER=1`` (the README names the command) and are skipped, with that
    reason printed, otherwise."""
    if os.environ.get("MADCRAB_XTRACK_PEER"):
        return
    skip = pytest.mark.skip(reason="builds an xtrack kernel (minutes of compile); "
                            "MADCRAB_XTRACK_PEER=1 runs it")
    for item in items:
        if "xtrack_build" in item.keywords:
            item.add_marker(skip)


@pytest.fixture(scope="module")
def xtrack_compiling(tmp_path_factory):
    """xtrack with kernel compilation allowed and the working directory in a scratch
    folder while the module's tests run: xobjects builds its kernels with setuptools in
    the working directory, which fails inside this repository (several top-level
    packages). The one home of that set-up for every xtrack / xfields peer test."""
    os.environ.setdefault("XSUITE_ALLOW_KERNEL_COMPILATION", "1")
    # the variable is read when xobjects is imported (maybe already, by a fast test)
    xo = pytest.importorskip("xobjects")
    xo.settings.allow_kernel_compilation = True
    xtrack = pytest.importorskip("xtrack")
    here = os.getcwd()
    os.chdir(tmp_path_factory.mktemp("xsuite_build"))
    try:
        yield xtrack
    finally:
        os.chdir(here)
