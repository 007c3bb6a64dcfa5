"""Every corpus lattice loads and its expanded sequence matches MAD-X's.

Oracles: live MAD-X through cpymad (same recipe: main file, extra files, BEAM,
post_commands, USE), compared element by element (names without MAD-X's ``:N`` suffix,
implicit drifts and ``$start``/``$end`` markers left out): ``s`` at the exit and ``l`` to
1e-9 m, main strengths to 1e-12 relative; and the stored MAD-X Twiss tables
``twiss/NAME.csv.gz`` (10 significant digits); RF frequencies (FREQ, or HARMON with the
ring length) as MAD-X's TWISS sets them. The recipe comes from ``tests/corpus.py``.
"""

from __future__ import annotations

import csv
import re
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from corpus import CORPUS, Recipe, load, madx, madx_elements, madx_expanded_elements, params, recipe
from helpers import quick_first

import madcrab

#: Attributes compared with MAD-X when MAD-X says they were set on the element.
STRENGTHS = ("k0", "k1", "k1s", "k2", "k2s", "k3", "k3s", "angle", "knl", "ksl", "volt",
             "lag", "freq", "kick", "hkick", "vkick", "ks", "e1", "e2", "tilt")

_LOAD_CACHE: dict[str, tuple] = {}


def load_corpus(name: str) -> tuple[madcrab.Lattice, float]:
    """madcrab's lattice (cached per module: the tests only read it) and its load time."""
    if name not in _LOAD_CACHE:
        t0 = time.perf_counter()
        lat = load(name)
        _LOAD_CACHE[name] = (lat, time.perf_counter() - t0)
    return _LOAD_CACHE[name]


def _is_skipped(name: str) -> bool:
    return name.startswith("drift_") or "$start" in name or "$end" in name


def _element_name(node: str) -> str:
    """The element of an expanded node as cpymad names it (``mb[2]``: ``mb``)."""
    return re.sub(r"\[\d+\]$", "", node)


_MADX_CACHE: dict[str, dict] = {}


def madx_reference(name: str | Recipe) -> dict:
    """Names, exit ``s``, ``l`` and set strengths of MAD-X's expanded sequence."""
    r = name if isinstance(name, Recipe) else recipe(name)
    name = r.name
    if name in _MADX_CACHE:
        return _MADX_CACHE[name]
    t0 = time.perf_counter()
    with madx(r) as m:
        t_madx = time.perf_counter() - t0
        seq = m.sequence[r.sequence]
        # One fetch (a round trip to MAD-X) per element compared, not per node: the
        # implicit drifts are half of a ring's nodes, and the nodes of one element
        # (``name``, ``name[2]``, ...: MAD-X's occurrences, ``name:2``) point to the one
        # element of that name (MAD-X keeps one per name and points every node to the
        # new one when it is redefined: add_to_el_list, mad_elem.c). ESRF-EBS has 2998
        # such nodes of 75 elements, CLIC's damping ring 5322 of 32. The names of all
        # nodes come in one call.
        kept = [(i, _element_name(n)) for i, n in enumerate(seq.expanded_element_names())
                if not _is_skipped(n)]
        first = {}
        for i, el_name in kept:
            first.setdefault(el_name, i)
        fetched = dict(zip(first, madx_expanded_elements(m, r.sequence, list(first.values())),
                           strict=True))
        assert all(e.name == el_name for el_name, e in fetched.items())
        out = {"name": [], "s": [], "l": [], "strengths": [], "t_madx": t_madx}
        # Strengths before TWISS: TWISS rewrites FREQ from HARMON on RF cavities.
        strengths = {}
        for el_name, e in fetched.items():
            st = {}
            for a in STRENGTHS:
                try:
                    par = e.cmdpar[a]
                except (KeyError, AttributeError):
                    continue
                if par.inform:
                    st[a] = par.value
            strengths[el_name] = st
        out["strengths"] = [strengths[el_name] for _, el_name in kept]
        # A TWISS with initial values gives MAD-X's own s and l (RBEND: arc length) for
        # rings and lines alike.
        tw = m.twiss(betx=1, bety=1)
        for n, s, ln in zip(tw.name, tw.s, tw.l, strict=False):
            n = n.split(":")[0]
            if _is_skipped(n):
                continue
            out["name"].append(n)
            out["s"].append(s)
            out["l"].append(ln)
        # TWISS has set FREQ from HARMON (harmon beta0 c / L) on the RF cavities.
        out["rf_freq"] = {n.split(":")[0]: m.elements[n.split(":")[0]].freq
                          for n, k in zip(tw.name, tw.keyword, strict=False)
                          if k == "rfcavity"}
    _MADX_CACHE[name] = out
    return out


def madcrab_rows(lat: madcrab.Lattice) -> tuple[list, np.ndarray, np.ndarray, list]:
    tab = lat.table()
    keep = ~tab["name"].map(_is_skipped).to_numpy()
    els = [e for e, k in zip(lat.elements, keep, strict=False) if k]
    return (list(tab["name"][keep]), tab["s"].to_numpy()[keep], tab["l"].to_numpy()[keep],
            els)


def param(el, attr: str):
    """An element's attribute as madcrab holds it (parameter or extra)."""
    if attr in getattr(type(el), "parameters", {}) or attr == "l":
        return getattr(el, attr)
    if attr in el.extra:
        return el.extra[attr]
    return getattr(el, attr, None)


def _close(a, b) -> bool:
    a = np.atleast_1d(np.asarray(a, float))
    b = np.atleast_1d(np.asarray(b, float))
    n = max(a.size, b.size)
    a = np.pad(a, (0, n - a.size))
    b = np.pad(b, (0, n - b.size))
    return bool(np.all(np.abs(a - b) <= 1e-12 * np.maximum(np.abs(b), 1e-300) + 1e-300))


def assert_matches_madx(lat: madcrab.Lattice, ref: dict) -> None:
    """Same names in order, ``s`` and ``l`` to 1e-9 m, set strengths to 1e-12 relative."""
    names, s, length, els = madcrab_rows(lat)
    assert names == ref["name"]
    assert names == ref["name"]
    np.testing.assert_allclose(length, ref["l"], rtol=0, atol=1e-9)
    np.testing.assert_allclose(s, ref["s"], rtol=0, atol=1e-9)
    bad = []
    for el, st in zip(els, ref["strengths"], strict=False):
        for attr, want in st.items():
            got = param(el, attr)
            if got is None:
                got = 0.0
            if not _close(got, want):
                bad.append((el.name, attr, got, want))
    assert not bad, f"{len(bad)} strengths differ, first: {bad[:5]}"


LATTICES = Path(__file__).resolve().parent.parent / "lattices"


#: the example files in the quick subset (the others in the slow suite)
QUICK_LATTICES = ("eic_like_ring.seq", "crab_ir_ideal.seq", "orbit_crab_ring.seq")


@pytest.mark.parametrize("path", quick_first(sorted(
    LATTICES.glob("*.seq"), key=lambda p: (p.name not in QUICK_LATTICES, p.name)),
    len(QUICK_LATTICES)), ids=lambda p: p.name)
def test_model_lattice_matches_live_madx(path):
    """The files of ``lattices/`` expand as in MAD-X (same comparison as the corpus)."""
    lat = madcrab.load(path)
    r = Recipe(name=f"lattices/{path.name}", cwd=path.parent, sequence=lat.name,
               text=f'call, file="{path.name}";\nuse, sequence={lat.name};\n',
               is_line=False)
    assert_matches_madx(lat, madx_reference(r))


#: Lattices that madcrab refuses, with the exact refusal (type, file, line).
REFUSED: dict[str, tuple] = {}


@pytest.mark.parametrize("name", params())
def test_matches_live_madx(name):
    if name in REFUSED:
        exc_type, file, line = REFUSED[name]
        with pytest.raises(exc_type) as info:
            load_corpus(name)
        assert (info.value.file, info.value.line) == (file, line)
        return
    lat, t_load = load_corpus(name)
    assert_matches_madx(lat, madx_reference(name))


@pytest.mark.parametrize("name", params())
def test_rf_frequencies_match_madx(name):
    """The RF frequency of every RFCAVITY, FREQ or HARMON, as MAD-X's TWISS sets it."""
    if name in REFUSED:
        pytest.skip("refused: see test_matches_live_madx")
    lat, _ = load_corpus(name)
    want = madx_reference(name)["rf_freq"]
    if not want:
        pytest.skip("no RF cavity")
    got = {n: lat[n].freq_mhz(lat.beam) for n in want}
    bad = {n: (got[n], w) for n, w in want.items() if got[n] != pytest.approx(w, rel=1e-12)}
    assert not bad, bad


@pytest.mark.parametrize("name", params())
def test_matches_stored_twiss_table(name):
    if name in REFUSED:
        pytest.skip("refused: see test_matches_live_madx")
    lat, _ = load_corpus(name)
    tw = pd.read_csv(CORPUS / "twiss" / f"{name}.csv.gz")
    tw = tw[~tw["name"].map(lambda n: _is_skipped(n.split(":")[0]))]
    names, s, length, _ = madcrab_rows(lat)
    assert names == [n.split(":")[0] for n in tw["name"]]
    keep = ~lat.table()["name"].map(_is_skipped).to_numpy()
    assert list(lat.table()["keyword"][keep]) == list(tw["keyword"].str.lower())
    # 10 significant digits of the stored values
    np.testing.assert_allclose(s, tw["s"], rtol=5.1e-10, atol=1e-9)
    np.testing.assert_allclose(length, tw["l"], rtol=5.1e-10, atol=1e-9)


def test_reference_counts():
    """Expanded element counts agree with MAD-X's reference.csv (drifts included)."""
    ref = {r["name"]: r for r in csv.DictReader(open(CORPUS / "reference.csv"))}
    for name in ("xt_pimms", "xt_elena", "xt_psb_injection"):
        lat, _ = load_corpus(name)
        # MAD-X counts the drifts and the $start/$end markers.
        n = len(lat.elements)
        assert n == int(ref[name]["n_elements_expanded"])
        # MAD-X's summary LENGTH is the declared sequence length (the sum of the element
        # lengths can differ by the gaps below 1e-6 m that MAD-X drops).
        assert lat.sequence_length == pytest.approx(float(ref[name]["length_m"]), rel=1e-9)
        assert lat.length == pytest.approx(lat.sequence_length, abs=1e-5)


@pytest.mark.parametrize("name", params(["xt_lhc_2024"]))
def test_lhc_vars_change_reevaluates_like_madx(name):
    """Setting knobs through Lattice.vars gives the strengths MAD-X gives after the
    same assignments (crossing-angle knob -> orbit correctors, a quadrupole family).
    The lattice is the module's (its ring's xdist group: one load), its knobs set back
    afterwards."""
    lat, _ = load_corpus(name)
    changes = {"on_x1": 100.0, "kqd.a12": -0.0091, "on_sep5": 1.5}
    saved = {k: lat.vars[k] for k in changes}
    try:
        _check_vars_change(lat, name, changes)
    finally:
        for k, v in saved.items():
            lat.vars[k] = v


def _check_vars_change(lat: madcrab.Lattice, name: str, changes: dict) -> None:
    before = [param(e, "kick") for e in lat.elements if e.name.startswith("mcbx")]
    for k, v in changes.items():
        lat.vars[k] = v
    after = [param(e, "kick") for e in lat.elements if e.name.startswith("mcbx")]
    assert before != after  # the knobs really moved something
    with madx(name) as m:
        m.input("".join(f"{k} = {v!r};\n" for k, v in changes.items()))
        bad = []
        n_checked = 0
        checked = [el for el in lat.elements
                   if not _is_skipped(el.name) and el.name.startswith(("mcb", "mq."))]
        refs = madx_elements(m, [el.name for el in checked])
        for el in checked:
            ref = refs[el.name]
            for attr in ("kick", "hkick", "vkick", "k1"):
                try:
                    want = ref[attr]
                except KeyError:
                    continue
                got = param(el, attr)
                n_checked += 1
                if not _close(0.0 if got is None else got, want):
                    bad.append((el.name, attr, got, want))
    assert n_checked > 1000
    assert not bad, bad[:5]
