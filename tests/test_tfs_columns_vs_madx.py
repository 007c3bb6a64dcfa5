"""MAD-X's TWISS table options in madcrab's twiss: strength columns, ``centre=True``,
``rmatrix=True``, against live MAD-X (cpymad) on corpus lattices and ``lattices/``.

Oracle: MAD-X's ``TWISS`` (with ``CENTRE`` / ``RMATRIX``) of the same recipe. Strength
columns ``angle k0l k1l k2l k3l k1sl tilt`` to 1e-12 (absolute); centre optics
``betx bety`` 1e-6 relative, ``alfx alfy dx`` 1e-6 absolute, ``s`` 1e-9 m;
``re11 .. re66`` 1e-6 absolute.
"""

from __future__ import annotations

import numpy as np
import pytest
from corpus import load, madx, madx_in, recipe
from test_twiss_vs_madx import LATTICES, ORBIT_TOL

import madcrab
from madcrab.optics.twiss import STRENGTH_COLUMNS

QUICK = ["xt_psb_injection"]
SLOW = ["xt_elena", "xt_sps_thick", "at_esrf_ebs", "xt_sls"]
PARAMS = QUICK + [pytest.param(n, marks=pytest.mark.slow) for n in SLOW]


def _madx_twiss(m, **kw):
    m.command.coguess(x=0, px=0, y=0, py=0, t=0, pt=0)
    m.twiss(tolerance=ORBIT_TOL, **kw)
    return m.table.twiss.dframe()


def _strip(names):
    return [str(n).split(":")[0] for n in names]


_CACHE: dict[str, tuple] = {}


def computed(name: str) -> tuple:
    """madcrab's lattice of ``name`` and MAD-X's TWISS tables without and with
    ``centre=True``, from one MAD-X session (each TWISS starts from COGUESS zero), once
    per module: the tests of one ring share its xdist group (tests/conftest.py) and
    only read them."""
    if name not in _CACHE:
        r = recipe(name)
        with madx(r) as m:
            tables = {"plain": _madx_twiss(m), "centre": _madx_twiss(m, centre=True)}
        _CACHE[name] = (load(r), tables)
    return _CACHE[name]


@pytest.mark.parametrize("name", PARAMS)
def test_strength_columns_vs_madx(name):
    lat, tables = computed(name)
    mine = madcrab.twiss(lat, chrom=False)
    ref = tables["plain"]
    assert list(mine.name) == _strip(ref.name)
    for c in STRENGTH_COLUMNS:
        dev = np.abs(mine[c].to_numpy() - ref[c].to_numpy()).max()
        assert dev < 1e-12, (c, dev)


@pytest.mark.parametrize("name", PARAMS)
def test_centre_vs_madx(name):
    lat, tables = computed(name)
    mine = madcrab.twiss(lat, chrom=False, centre=True)
    ref = tables["centre"]
    assert np.abs(mine.s.to_numpy() - ref.s.to_numpy()).max() < 1e-9
    for c in ("betx", "bety"):
        rel = np.abs(mine[c].to_numpy() / ref[c].to_numpy() - 1).max()
        assert rel < 1e-6, (c, rel)
    for c in ("alfx", "alfy", "dx"):
        dev = np.abs(mine[c].to_numpy() - ref[c].to_numpy()).max()
        assert dev < 1e-6, (c, dev)


def test_rmatrix_vs_madx():
    text = 'call, file="fodo_ring.seq";\nuse, sequence=fodo_ring;\n'
    lat = madcrab.load(LATTICES / "fodo_ring.seq")
    mine = madcrab.twiss(lat, chrom=False, rmatrix=True)
    with madx_in(LATTICES, text) as m:
        ref = _madx_twiss(m, rmatrix=True)
    for i in range(1, 7):
        for j in range(1, 7):
            c = f"re{i}{j}"
            dev = np.abs(mine[c].to_numpy() - ref[c].to_numpy()).max()
            assert dev < 1e-6, (c, dev)
