"""Suite-wide set-up: markers and the check that the oracles are installed.

Markers (registered in ``pyproject.toml``): ``slow`` for the long MAD-X / xtrack
comparisons on the large corpus lattices. ``pytest -m "not slow"`` is the quick subset
for a working day (under 2 minutes on 2 cores); ``pytest`` runs everything (under 10).

The oracles (MAD-X through cpymad, xtrack, xfields, hypothesis) are part of the ``test``
extra. Many tests ``importorskip`` them; if one is missing the run stops here with a clear
message instead of skipping a third of the suite in silence. Set
``MADCRAB_ALLOW_MISSING_ORACLES=1`` to run without them on purpose.

MAD-X processes (``cpymad.madx.Madx()``) come from a fork server, ``tests/madx_fork.py``:
a fresh MAD-X each, started in 10 ms instead of 0.75 s; ``MADCRAB_MADX_FORK=0`` spawns
them as cpymad does.

Hypothesis draws its examples from a seed of each test (profile ``default``,
``derandomize``): a run is reproducible, and a red CI is a defect, not a draw.
``pytest --hypothesis-profile=explore`` draws new examples each run
to look for what the fixed draws miss; what it finds goes into a test.

Shared helpers (random symplectic maps, Twiss rotations, expected lattice files) are in
``tests/helpers.py``; the corpus recipes in ``tests/corpus.py``.
"""

from __future__ import annotations

import importlib.util
import os
from pathlib import Path

import pytest

ORACLES = ("cpymad", "xtrack", "xobjects", "xfields", "hypothesis")

try:
    from hypothesis import settings as _hypothesis_settings
except ImportError:  # pragma: no cover - reported by pytest_sessionstart
    pass
else:
    _hypothesis_settings.register_profile("default", derandomize=True)
    _hypothesis_settings.register_profile("explore", derandomize=False)
    _hypothesis_settings.load_profile("default")   # --hypothesis-profile overrides


def pytest_sessionstart(session: pytest.Session) -> None:
    if os.environ.get("MADCRAB_ALLOW_MISSING_ORACLES"):
        return
    missing = [m for m in ORACLES if importlib.util.find_spec(m) is None]
    if missing:
        raise pytest.UsageError(
            f"the test oracles {missing} are not installed (pip install '.[test]'); set "
            "MADCRAB_ALLOW_MISSING_ORACLES=1 to run without them and skip their tests")


def _fork_madx() -> None:
    """MAD-X processes from a fork server (``tests/madx_fork.py``: 10 ms a start instead
    of 0.75 s of CPU, ~560 starts in the suite); ``MADCRAB_MADX_FORK=0`` turns it off."""
    if os.environ.get("MADCRAB_MADX_FORK", "1") == "0":
        return
    if importlib.util.find_spec("cpymad") is None:
        return
    import madx_fork

    madx_fork.install()


def pytest_configure(config: pytest.Config) -> None:
    """MAD-X processes come from a fork server (:func:`_fork_madx`).

    Under ``-n``, the tests of one ring in one file go to one worker (their
    ``xdist_group``, set in :func:`pytest_collection_modifyitems`): those files load a
    corpus ring once per process (module fixtures, ``lru_cache``), and a ring's tests
    spread over both workers loaded the LHC-sized ones twice. ``-n`` alone means
    ``--dist load``; it becomes ``--dist loadgroup``, which schedules every test without
    a group as ``load`` does. The workers learn it from their ``workerinput``
    (:func:`pytest_configure_node`): xdist reads their mode before this hook runs."""
    _fork_madx()
    if getattr(config.option, "dist", None) == "load":
        config.option.dist = "loadgroup"
    workerinput = getattr(config, "workerinput", None)
    if workerinput is not None and workerinput.get("madcrab_loadgroup"):
        config.option.loadgroup = True


@pytest.hookimpl(optionalhook=True)
def pytest_configure_node(node) -> None:
    """Tell an xdist worker that the run groups tests (see :func:`pytest_configure`)."""
    node.workerinput["madcrab_loadgroup"] = node.config.getvalue("dist") == "loadgroup"


def _is_ring(value: object) -> bool:
    """A parameter that names a lattice a module caches: a corpus ring, a variant of
    one (``xt_lhc_2024_lhcb2_bv-1``: the LHC's recipe for beam 2), a file of
    ``lattices/`` (``fodo_ring.seq``, or ``fodo_ring``)."""
    from corpus import NAMES

    if not isinstance(value, str):
        return False
    return (value in NAMES or any(value.startswith(n + "_") for n in NAMES)
            or value.removesuffix(".seq") in _LATTICE_FILES)


_LATTICE_FILES = frozenset(
    p.stem for p in (Path(__file__).resolve().parent.parent / "lattices").glob("*.seq"))


def _ring_group(item: pytest.Item) -> str | None:
    """``file::ring`` of a test parametrized by a ring's name (:func:`_is_ring`), else
    None."""
    callspec = getattr(item, "callspec", None)
    if callspec is None:
        return None
    rings = [v for v in callspec.params.values() if _is_ring(v)]
    return f"{item.path.name}::{rings[0]}" if rings else None


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Each test of a corpus ring gets its ``xdist_group`` (see
    :func:`pytest_configure`), and so do the tests of a module that compile xtrack
    kernels (:func:`xtrack_compiling`): one build per module, not one per worker.

    ``xtrack_build`` tests compile an xtrack tracking kernel for their line (xtrack
    0.118 has none prebuilt for these element sets: 2-13 min of C compile each on 2
    cores), which does not fit the suite's 10 minutes: they run with
    ``MADCRAB_XTRACK_PEER=1`` (the README names the command) and are skipped, with that
    reason printed, otherwise."""
    for item in items:
        group = _ring_group(item)
        if group is None and "xtrack_compiling" in item.fixturenames:
            # the module's xtrack kernels are compiled once per process (30-60 s)
            group = f"{item.path.name}::xtrack"
        if group is not None:
            item.add_marker(pytest.mark.xdist_group(group))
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
