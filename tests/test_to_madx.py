"""``Lattice.to_madx``: the written file reads back to the same lattice, in madcrab and in
MAD-X, and its variables still drive what depends on them.

Oracles: MAD-X (cpymad) reading the original input against MAD-X reading the written
file (TWISS to 1e-9), and madcrab reading the written file against madcrab's lattice of
the original (``table(strengths=True)``: names, ``s``, ``l`` to 1e-12 m and every
attribute to 1e-12 relative). For (c), a variable that a magnet strength (else any
element attribute) reads, and whose change moves no element, is changed by 1e-4 in both
(``Lattice.vars``; ``name = value;`` in MAD-X): the attributes that read it (madcrab's
table, MAD-X's element values) and MAD-X's TWISS must move the same way, and the test
checks that the change did move them (a test that cannot fail is no test).

The small lattices of ``lattices/`` and three small corpus lattices are in the quick
subset; the rest of the corpus is ``slow``.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from corpus import NAMES, Recipe, load, madx, recipe
from helpers import quick_first

import madcrab
from madcrab.errors import MadcrabError
from madcrab.lattice import Lattice

HERE = Path(__file__).resolve().parent
LATTICES = HERE.parent / "lattices"
SMALL = ["crab_ir_ideal.seq", "crab_ir_phase.seq", "eic_like_ring.seq", "fodo_ring.seq"]
QUICK_CORPUS = ["xt_pimms", "xt_elena"]
#: in the quick subset: two of the example files and the quick corpus lattices
QUICK_SMALL = ["crab_ir_ideal.seq", "fodo_ring.seq"]
CASES = ([pytest.param(f, id=f, marks=() if f in QUICK_SMALL else pytest.mark.slow)
          for f in SMALL]
         + [pytest.param(n, id=n) for n in QUICK_CORPUS]
         + [pytest.param(n, id=n, marks=pytest.mark.slow)
            for n in NAMES if n not in QUICK_CORPUS])
TWISS_COLUMNS = ["s", "betx", "bety", "alfx", "alfy", "mux", "muy", "dx", "dpx", "dy",
                 "x", "y"]


def _recipe(case: str) -> Recipe:
    if case.endswith(".seq"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", madcrab.MadxWarning)
            seq = madcrab.load(LATTICES / case).name
        return Recipe(name=case, cwd=LATTICES, sequence=seq, is_line=False,
                      text=f'call, file="{case}";\nuse, sequence={seq};\n')
    return recipe(case)


def _load_written(path: Path) -> Lattice:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", madcrab.MadxWarning)
        return madcrab.load(path)


def _written_recipe(path: Path, seq: str, init: dict) -> Recipe:
    return Recipe(name=path.name, cwd=path.parent, sequence=seq, is_line=bool(init),
                  text=f'call, file="{path.name}";\nuse, sequence={seq};\n',
                  twiss_init=init)


def assert_same_table(a: pd.DataFrame, b: pd.DataFrame, what: str) -> None:
    """``table(strengths=True)`` frames: same names and keywords, s and l to 1e-12 m,
    every attribute to 1e-12 relative (lists element by element)."""
    a = a.drop(columns="parent")
    b = b.drop(columns="parent")
    assert list(a["name"]) == list(b["name"]), what
    assert list(a["keyword"]) == list(b["keyword"]), what
    assert sorted(a.columns) == sorted(b.columns), (
        what, set(a.columns) ^ set(b.columns))
    for col in ("s", "l"):
        np.testing.assert_allclose(b[col], a[col], rtol=0, atol=1e-12, err_msg=what + col)
    for col in a.columns:
        if col in ("name", "keyword", "s", "l"):
            continue
        u, v = a[col].to_numpy(), b[col].to_numpy()
        try:  # a column of numbers: at once
            u, v = u.astype(float), v.astype(float)
        except (TypeError, ValueError):  # lists (tuples) or strings: cell by cell
            names = a["name"].to_numpy()
            for i, (x, y) in enumerate(zip(u, v, strict=True)):
                if type(x) is type(y) and x == y:
                    continue  # the same tuple (string): within any tolerance
                if isinstance(x, str) or isinstance(y, str):
                    assert x == y, (what, col, names[i], x, y)
                    continue
                x, y = np.asarray(x, float), np.asarray(y, float)
                assert x.shape == y.shape, (what, col, names[i], x, y)
                np.testing.assert_allclose(y, x, rtol=1e-12, atol=1e-300,
                                           err_msg=f"{what} {col} {names[i]}")
            continue
        np.testing.assert_allclose(v, u, rtol=1e-12, atol=1e-300, equal_nan=True,
                                   err_msg=f"{what} {col}")


def _twiss(m, r: Recipe) -> dict:
    """MAD-X's TWISS of the USEd sequence, read out while the process lives."""
    t = m.twiss(sequence=r.sequence, **r.twiss_init)
    return {c: (list(t[c]) if c == "name" else np.array(t[c]))
            for c in ["name"] + TWISS_COLUMNS}


def assert_same_twiss(t0, t1, what: str) -> None:
    """MAD-X TWISS tables: same names, the optics columns to 1e-9 (relative to each
    column's largest value)."""
    n0 = [n.split(":")[0] for n in t0["name"]]
    n1 = [n.split(":")[0] for n in t1["name"]]
    # the written sequence has no implicit drifts as elements: compare non-drifts
    keep0 = [i for i, n in enumerate(n0) if not n.startswith("drift_")]
    keep1 = [i for i, n in enumerate(n1) if not n.startswith("drift_")]
    assert [n0[i] for i in keep0] == [n1[i] for i in keep1], what
    for c in TWISS_COLUMNS:
        a = np.asarray(t0[c])[keep0]
        b = np.asarray(t1[c])[keep1]
        scale = max(float(np.max(np.abs(a))), 1.0)
        np.testing.assert_allclose(b, a, rtol=0, atol=1e-9 * scale, err_msg=f"{what} {c}")


def _changed(v: float) -> float:
    """The changed value of a variable in (c): 1e-4 relative (1e-6 from zero)."""
    return v * (1 + 1e-4) if v != 0 else 1e-6


#: attributes whose change moves the 4-D optics MAD-X's TWISS prints
STRENGTHS = frozenset({"k0", "k1", "k1s", "k2", "k3", "knl", "ksl", "angle", "kick",
                       "hkick", "vkick", "k0l", "k1l"})


def driving_variable(lat: Lattice, tries: int = 5) -> str | None:
    """A plain-value variable that a magnet strength reads (directly or through deferred
    variables) and whose change moves no element (positions are written as numbers):
    the one (c) changes."""
    state = lat.vars._state
    index = state._attr_index()
    strength_readers = {n for n, items in index.items()
                        if any(attr in STRENGTHS for _, attr, _ in items)}
    s0 = lat.s.copy()
    readers = {n for n in index if n != "->"}
    values = list(state.interp.ev.values)
    # magnet strengths first (they move MAD-X's TWISS), then any other attribute
    for pool in (strength_readers, readers - strength_readers):
        left = tries
        for name in values:
            if not state.affected(name) & pool:
                continue
            left -= 1
            if left < 0:
                break
            v0 = lat.vars[name]
            lat.vars[name] = _changed(v0)
            try:
                still = len(lat.s) == len(s0) and np.array_equal(lat.s, s0)
            finally:
                lat.vars[name] = v0
            if still:
                return name
    return None


def dependent_attributes(lat: Lattice, name: str) -> list[tuple[str, str]]:
    """``(element, attribute)`` pairs whose expressions read variable ``name``."""
    state = lat.vars._state
    index = state._attr_index()
    out = {(d.name, attr) for n in state.affected(name) for d, attr, _ in index.get(n, ())}
    return sorted(out)[:50]


def _madx_attributes(m, pairs) -> list[float]:
    """MAD-X's current values of ``(element, attribute)`` pairs (lists flattened)."""
    out = []
    for el, attr in pairs:
        v = m.elements[el][attr]
        out.extend(np.atleast_1d(np.asarray(v, float)).tolist())
    return out


class _Written:
    """case -> (recipe, original lattice, path of the written file), built once; the
    lattice madcrab reads from that file (:meth:`back`), read once; and the original
    lattice's ``table(strengths=True)`` (:meth:`table`), made once (1.5 s for the LHC):
    the tests that change a variable set it back."""

    def __init__(self, base: Path):
        self.base = base
        self.cache: dict = {}
        self.backs: dict = {}
        self.tables: dict = {}

    def __call__(self, case: str):
        if case not in self.cache:
            r = _recipe(case)
            lat = load(r)
            path = self.base / (case.replace(".seq", "") + "_written.madx")
            lat.to_madx(path)
            self.cache[case] = (r, lat, path)
        return self.cache[case]

    def back(self, case: str) -> Lattice:
        if case not in self.backs:
            self.backs[case] = _load_written(self(case)[2])
        return self.backs[case]

    def table(self, case: str) -> pd.DataFrame:
        if case not in self.tables:
            self.tables[case] = self(case)[1].table(strengths=True)
        return self.tables[case]


@pytest.fixture(scope="module")
def written(tmp_path_factory) -> _Written:
    return _Written(tmp_path_factory.mktemp("to_madx"))


@pytest.mark.parametrize("case", CASES)
def test_madcrab_reads_back_the_same_lattice(case, written):
    r, lat, path = written(case)
    back = written.back(case)
    assert back.name == lat.name
    assert back.beam.particle == lat.beam.particle
    np.testing.assert_allclose(back.beam.energy, lat.beam.energy, rtol=1e-14)
    assert back.sequence_length == pytest.approx(lat.sequence_length, abs=1e-12)
    assert_same_table(written.table(case), back.table(strengths=True), case)


@pytest.mark.parametrize("case", CASES)
def test_madx_reads_back_the_same_twiss(case, written):
    """MAD-X on the original and on the written file: the same TWISS, and again after
    the same change of a variable an element attribute reads (one session each)."""
    r, lat, path = written(case)
    name = driving_variable(lat)
    change = f"{name} = {_changed(lat.vars[name])!r};\n" if name else ""
    pairs = dependent_attributes(lat, name) if name else []
    tables = []
    for rr in (r, _written_recipe(path, r.sequence, r.twiss_init)):
        with madx(rr) as m:
            before = _twiss(m, r)
            if change:
                a0 = _madx_attributes(m, pairs)
                m.input(change)
                tables.append((before, _twiss(m, r), a0, _madx_attributes(m, pairs)))
            else:
                tables.append((before, None, None, None))
    (t0, c0, a0, b0), (t1, c1, a1, b1) = tables
    assert_same_twiss(t0, t1, case)
    if change:
        # MAD-X's own values of the attributes that read the variable: the change moved
        # them, and the same way in the written file
        assert a0 != b0, f"{case}: changing {name} changed none of {pairs} in MAD-X"
        np.testing.assert_allclose(a1, a0, rtol=1e-12, atol=1e-300, err_msg=case)
        np.testing.assert_allclose(b1, b0, rtol=1e-12, atol=1e-300, err_msg=case)
        assert_same_twiss(c0, c1, f"{case} after {change.strip()}")


@pytest.mark.parametrize("case", CASES)
def test_a_changed_variable_changes_the_same(case, written):
    """madcrab: ``Lattice.vars[name] = ...`` on the original and on the lattice read
    from the written file give the same attributes."""
    r, lat, path = written(case)
    name = driving_variable(lat)
    if name is None:
        pytest.skip(f"{case}: no element attribute reads a variable, or none that "
                    "changes without moving an element (positions are numbers)")
    back = written.back(case)
    v0 = lat.vars[name]
    v1 = _changed(v0)
    before = written.table(case)
    lat.vars[name] = v1
    back.vars[name] = v1
    try:
        after = lat.table(strengths=True)
        moved = [c for c in before.columns if c not in ("name", "keyword", "parent")
                 and not before[c].equals(after[c])]
        assert moved, f"{case}: changing {name} changed nothing"
        assert_same_table(after, back.table(strengths=True), f"{case} {name}")
    finally:
        lat.vars[name] = v0  # the module fixture is shared
        back.vars[name] = v0


def test_the_written_expressions_are_deferred(written):
    """The variable-change property rests on ``:=``: the crab cavity voltage of the
    crab IR is written as its expression, not as a number."""
    _, lat, path = written("crab_ir_phase.seq")
    text = path.read_text()
    assert "ccb: crabcavity" in text
    line = next(ln for ln in text.splitlines() if ln.startswith("ccb:"))
    assert "volt:=v_ccb" in line
    assert "v_ccb := " in text


def test_table_strengths_lists_every_attribute():
    """One column per physics attribute (MAD-X names), NaN where a family lacks it;
    the values are the elements' own."""
    lat = madcrab.load(LATTICES / "fodo_ring.seq")
    t = lat.table(strengths=True)
    assert len(t) == len(lat)
    for e, (_, row) in zip(lat.elements, t.iterrows(), strict=True):
        for k, v in e.params().items():
            if k == "l":
                continue
            if isinstance(v, list):
                assert row[k] == tuple(v)
            else:
                assert row[k] == v
        for k in t.columns:
            if k not in e.params() and k not in ("name", "keyword", "s", "l", "parent"):
                assert row[k] == () or np.isnan(row[k])
    assert "k1" in t.columns
    assert list(lat.table().columns) == ["name", "keyword", "s", "l", "parent"]


def test_to_madx_needs_a_lattice_from_madx_input(tmp_path):
    lat = Lattice([], name="by_hand")
    with pytest.raises(MadcrabError, match="not built from MAD-X input"):
        lat.to_madx(tmp_path / "x.madx")



def test_a_copied_or_pickled_lattice_writes_its_own_variables(tmp_path):
    """Scans deep-copy lattices and Dask pickles them: each copy writes its own state
    (read back by MAD-X's reader, madcrab.load, as the oracle of what was written)."""
    import copy
    import pickle

    src = Path(__file__).resolve().parent.parent / "lattices" / "crab_ir_phase.seq"
    lat = madcrab.load(src)
    for i, other in enumerate((copy.deepcopy(lat), pickle.loads(pickle.dumps(lat)))):
        other.vars["dpsi_b"] = 0.01 * (i + 1)
        path = tmp_path / f"copy{i}.madx"
        other.to_madx(path)
        back = madcrab.load(path)
        assert back.vars["dpsi_b"] == 0.01 * (i + 1)
        assert back["ccb"].volt == pytest.approx(other["ccb"].volt, rel=1e-12)
    lat.to_madx(tmp_path / "orig.madx")
    assert madcrab.load(tmp_path / "orig.madx").vars["dpsi_b"] == lat.vars["dpsi_b"]


@pytest.mark.parametrize("edit", quick_first(["cycle, start=m1; reflect;", "cycle, start=q3;",
                                              "reflect;"]))
def test_an_edited_sequence_is_written_as_madx_lays_it_out(edit, tmp_path):
    """After CYCLE (on a thick element: MAD-X counts from its centre and adds a copy of
    it after the end) or REFLECT, the written file gives MAD-X the TWISS that MAD-X
    computes from the edit itself (names, s, betx, alfx, bety, mux at every row)."""
    cpymad = pytest.importorskip("cpymad.madx")
    text = ("beam, particle=proton, pc=2;\nq: quadrupole, l=1, k1=0.1;\nmk: marker;\n"
            "s: sequence, l=20;\nq1: q, at=2;\nq2: q, at=6;\nm1: mk, at=9;\nq3: q, at=12, "
            "k1=-0.12;\nq4: q, at=16;\nendsequence;\n"
            f"seqedit, sequence=s;\n{edit}\nendedit;\n")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        lat = madcrab.loads(text + "use, sequence=s;\n")
    path = tmp_path / "edited.madx"
    lat.to_madx(path)
    tables = []
    for source in (text, f'call, file="{path}";\n'):
        m = cpymad.Madx(stdout=False)
        try:
            m.input(source + "use, sequence=s;\n")
            tw = m.twiss(betx=1, bety=1)
            tables.append({c: np.asarray(tw[c]) for c in ("s", "betx", "alfx", "bety", "mux")}
                          | {"name": [n.split(":")[0] for n in tw.name]})
        finally:
            m.quit()
    original, written = tables
    # MAD-X's own markers and the drifts between them are not written
    keep, keep_w = ([i for i, n in enumerate(t["name"])
                     if "$" not in n and not n.startswith("drift_")] for t in tables)
    assert [original["name"][i] for i in keep] == [written["name"][i] for i in keep_w]
    for c in ("s", "betx", "alfx", "bety", "mux"):
        np.testing.assert_allclose(original[c][keep], written[c][keep_w], atol=1e-10, err_msg=c)
