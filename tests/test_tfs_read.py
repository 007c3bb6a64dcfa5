"""``madcrab.read_tfs``: the inverse of ``write_tfs`` and a reader of MAD-X's TFS files.

Oracles: madcrab's own ``twiss()`` table (round trip: same columns, values, attrs and
types), and MAD-X's TWISS file written by MAD-X itself (cpymad) read by ``read_tfs`` and
compared with cpymad's in-memory table.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from corpus import madx_in
from test_twiss_vs_madx import LATTICES

import madcrab
from madcrab.errors import MadcrabError


@pytest.mark.parametrize("method", ["4d", "6d"])
def test_round_trip_twiss(tmp_path, method):
    """write_tfs then read_tfs gives twiss()'s table back: values to the 12 significant
    digits tfs-pandas writes (its ``%.12g``), names, columns, attrs and their types."""
    lat = madcrab.load(LATTICES / "eic_like_ring.seq")
    table = madcrab.twiss(lat, method=method)
    path = madcrab.write_tfs(table, tmp_path / "t.tfs")
    back = madcrab.read_tfs(path)
    assert list(back.columns) == list(table.columns)
    for c in table.columns:
        if pd.api.types.is_numeric_dtype(table[c]):
            np.testing.assert_allclose(back[c].to_numpy(float), table[c].to_numpy(float),
                                       rtol=1e-11, atol=1e-300)
        else:
            assert list(back[c]) == list(table[c]), c
    # every scalar attr comes back, with its value and type (NaN stays NaN)
    for k, v in table.attrs.items():
        if isinstance(v, float) and np.isinf(v):
            continue
        if not isinstance(v, (str, bool, int, float, np.floating, np.integer)):
            continue
        assert k in back.attrs, k
        w = back.attrs[k]
        if isinstance(v, float) and np.isnan(v):
            assert np.isnan(w), k
        else:
            assert isinstance(w, type(v)) or (isinstance(v, float) and
                                               isinstance(w, (float, np.floating))), (k, v, w)
            if isinstance(v, float):
                assert w == pytest.approx(v, rel=1e-11), k
            else:
                assert w == v, k


def test_reads_madx_twiss_file(tmp_path):
    """A TFS file written by MAD-X itself reads as a madcrab table: lower-case columns
    and names, the summary in attrs, values as cpymad's table."""
    out = tmp_path / "tw.tfs"
    text = f'call, file="fodo_ring.seq";\nuse, sequence=fodo_ring;\ntwiss, file="{out}";\n'
    with madx_in(LATTICES, text) as m:
        ref = m.table.twiss.dframe()
        q1 = float(m.table.summ.q1[0])
    back = madcrab.read_tfs(out)
    assert {"name", "keyword", "s", "betx", "bety", "dx"} <= set(back.columns)
    assert list(back["name"]) == [str(n).split(":")[0] for n in ref["name"]]
    np.testing.assert_allclose(back["betx"], ref["betx"], rtol=1e-9)
    assert back.attrs["type"] == "twiss"
    assert back.attrs["q1"] == pytest.approx(q1, abs=1e-9)
    # and madcrab's own twiss has the same column names for the MAD-X quantities
    mine = madcrab.twiss(madcrab.load(LATTICES / "fodo_ring.seq"))
    assert {"betx", "alfx", "mux", "dx", "x", "px"} <= set(mine.columns) & set(back.columns)


def test_read_tfs_errors(tmp_path):
    with pytest.raises(MadcrabError, match="no file"):
        madcrab.read_tfs(tmp_path / "missing.tfs")
    bad = tmp_path / "bad.tfs"
    bad.write_text("this is not a tfs table\n1 2 3\n")
    with pytest.raises(MadcrabError, match="not a readable TFS"):
        madcrab.read_tfs(bad)
