"""madcrab's Twiss against MAD-X's, element by element, on every corpus lattice.

Oracles: live MAD-X through cpymad (same recipe as the corpus: main file, extra files,
BEAM, post_commands, USE; then ``TWISS, CHROM``, a line with its initial Twiss), at full
precision, and the stored MAD-X tables ``twiss/NAME.csv.gz`` (10 significant digits).
Each lattice is loaded and computed once per module (cached), by both codes.

Tolerances (issue 3): ``betx bety`` 1e-6 relative; ``alfx alfy dx dpx dy dpy`` 1e-6
absolute (``dx dpx`` 1e-5 with active RF, where MAD-X's 4-D TWISS is not periodic);
``mux muy`` 1e-6 (2 pi units); tunes 1e-7; chromaticities 1e-3 absolute; ``alfa`` 1e-5
relative (not in the issue: it follows the dispersion).

LHC beam 2 (``lhcb2`` of the LHC 2024 files with ``BEAM, BV = -1``) is compared as the
corpus lattices are (slow).

Chromaticity with active RF cavities is compared with MAD-X's ``TWISS, CHROM`` with the
cavities' VOLT set to 0: with a cavity on, MAD-X counts DELTAP twice (see ``run_madx``).
"""

from __future__ import annotations

import math
import time
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from corpus import CORPUS, MANIFEST, NAMES, SLOW, Recipe, madx_in, recipe

import madcrab

HERE = Path(__file__).parent
LATTICES = HERE.parent / "lattices"

REL_COLUMNS = ("betx", "bety")
ABS_COLUMNS = ("alfx", "alfy", "dx", "dpx", "dy", "dpy", "mux", "muy")
TOL = {"betx": 1e-6, "bety": 1e-6, "alfx": 1e-6, "alfy": 1e-6, "dx": 1e-6, "dpx": 1e-6,
       "dy": 1e-6, "dpy": 1e-6, "mux": 1e-6, "muy": 1e-6}
TOL_RF = {"dx": 1e-5, "dpx": 1e-5}
TUNE_TOL = 1e-7
CHROM_TOL = 1e-3
#: MAD-X's closed-orbit tolerance for the live oracle. At its default (1e-6) MAD-X stops
#: with an orbit that is not closed (FCC-ee: x up to 1.2e-10 m, start and end differ);
#: its strong sextupoles turn that into a y beta-beat of 6.5e-9 (alfy off by 2.0e-5 at
#: qc1l1.1, where alfy = 3143). At 1e-15 the orbit is 1.7e-15 m and madcrab agrees.
ORBIT_TOL = 1e-15


def fodo_recipe(extra: str = "") -> Recipe:
    """``lattices/fodo_ring.seq`` as a recipe (``extra``: MAD-X lines before USE)."""
    return Recipe(name="fodo_ring", cwd=LATTICES, sequence="fodo_ring", is_line=False,
                  text=f'call, file="fodo_ring.seq";\n{extra}use, sequence=fodo_ring;\n')


def lhcb2_recipe() -> Recipe:
    """LHC 2024 beam 2: the corpus recipe of ``xt_lhc_2024`` with ``lhcb2`` and
    ``BEAM, BV = -1``, as every LHC beam-2 file has it."""
    r = recipe("xt_lhc_2024")
    text = r.text.replace("beam, sequence=lhcb1, particle=proton, pc=450;",
                          "beam, sequence=lhcb2, particle=proton, pc=450, bv=-1;")
    text = text.replace("use, sequence=lhcb1;", "use, sequence=lhcb2;")
    assert "bv=-1" in text and "sequence=lhcb2;" in text
    return Recipe(name=LHCB2, cwd=r.cwd, text=text, sequence="lhcb2", is_line=False)


#: the name of the lhcb2 case in the live tests
LHCB2 = "xt_lhc_2024_lhcb2_bv-1"


def run_madx(r: Recipe) -> tuple[pd.DataFrame, dict, float]:
    """Live MAD-X: TWISS, CHROM after the recipe; table, summary and the twiss time."""
    with madx_in(r.cwd, r.text, r.mkdirs) as m:
        beam = m.sequence[r.sequence].beam
        if beam.radiate:
            # madcrab's twiss has no radiation (it warns); MAD-X with BEAM, RADIATE finds
            # the orbit with the energy loss (BESSY III: pt to -1.07e-4, betx off 1e-3).
            # The oracle is the same MAD-X beam without radiation.
            m.input(f"beam, sequence={r.sequence}, particle={beam.particle}, "
                    f"mass={beam.mass!r}, charge={beam.charge!r}, energy={beam.energy!r}, "
                    "radiate=false;")
            m.use(sequence=r.sequence)
            assert not m.sequence[r.sequence].beam.radiate
        t0 = time.perf_counter()
        m.twiss(chrom=True, tolerance=ORBIT_TOL, **r.twiss_init)
        dt = time.perf_counter() - t0
        df = m.table.twiss.dframe().reset_index(drop=True)
        summ = {k: float(m.table.summ[k][0]) for k in ("q1", "q2", "dq1", "dq2", "alfa",
                                                       "gammatr", "length")}
        cavities = [n.split(":")[0] for n, k in zip(df["name"], df["keyword"], strict=False)
                    if k == "rfcavity" and m.elements[n.split(":")[0]].volt != 0]
        if cavities:
            # With an active cavity MAD-X's TWISS, CHROM puts DELTAP into the strengths
            # AND into the orbit's PT (PSB: pt = 5.65e-7 at deltap = 1e-6), counting the
            # offset twice: dq1 = -15.03 with RF on, -7.5949209 with VOLT = 0 (madcrab:
            # -7.5949208). The chromaticity oracle is MAD-X with its cavities off.
            for n in set(cavities):
                m.input(f"{n}, volt = 0;")
            m.twiss(chrom=True, tolerance=ORBIT_TOL, **r.twiss_init)
            summ["dq1_rf_on"], summ["dq2_rf_on"] = summ["dq1"], summ["dq2"]
            summ["dq1"] = float(m.table.summ["dq1"][0])
            summ["dq2"] = float(m.table.summ["dq2"][0])
    return df, summ, dt


_CACHE: dict[str, dict] = {}


def computed(name: str) -> dict:
    """Both codes on one lattice (cached per module run)."""
    if name in _CACHE:
        return _CACHE[name]
    r = (fodo_recipe() if name == "fodo_ring" else lhcb2_recipe() if name == LHCB2
         else recipe(name))
    out: dict = {}
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", madcrab.MadxWarning)
            warnings.simplefilter("ignore", madcrab.MadcrabWarning)
            lat = madcrab.loads(r.text, cwd=r.cwd)
    except madcrab.MadxUnsupportedError as exc:
        out["refused"] = str(exc)
        _CACHE[name] = out
        return out
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", madcrab.MadcrabWarning)
        tw = madcrab.twiss(lat, **r.twiss_init)
    out["t_madcrab"] = time.perf_counter() - t0
    out["madcrab"] = tw
    out["lattice"] = lat
    out["madx"], out["summ"], out["t_madx"] = run_madx(r)
    _CACHE[name] = out
    return out


def result(name: str) -> dict:
    out = computed(name)
    if "refused" in out:
        pytest.skip(f"madcrab refuses {name}: {out['refused'][:200]}")
    return out


def _strip(names) -> np.ndarray:
    return np.array([str(n).lower().split(":")[0] for n in names])


def deviations(mc: pd.DataFrame, mx: pd.DataFrame) -> dict[str, float]:
    """Max deviation per column (relative for betas, absolute otherwise)."""
    out = {}
    for c in REL_COLUMNS:
        out[c] = float(np.max(np.abs(mc[c].to_numpy() / mx[c].to_numpy() - 1.0)))
    for c in ABS_COLUMNS:
        out[c] = float(np.max(np.abs(mc[c].to_numpy() - mx[c].to_numpy())))
    return out


def has_active_rf(lat) -> bool:
    return any(e.keyword == "rfcavity" and float(getattr(e, "volt", 0) or 0) != 0
               for e in lat.elements)


def check_columns(name: str, mc: pd.DataFrame, mx: pd.DataFrame, lat) -> None:
    assert len(mc) == len(mx), f"{name}: {len(mc)} rows, MAD-X {len(mx)}"
    np.testing.assert_array_equal(_strip(mc["name"]), _strip(mx["name"]))
    # the stored tables keep 10 significant digits: 3e-6 m at the end of LEP
    np.testing.assert_allclose(mc["s"], mx["s"], atol=1e-6, rtol=5e-10)
    tol = dict(TOL)
    if has_active_rf(lat):
        tol.update(TOL_RF)
    dev = deviations(mc, mx)
    bad = {c: v for c, v in dev.items() if not v <= tol[c]}
    assert not bad, f"{name}: deviations beyond tolerance {bad} (all: {dev})"


#: BESSY III's file has ``BEAM, RADIATE=TRUE``: the stored table was made by MAD-X with the
#: radiation energy loss in its closed orbit (``pt`` down to -1.07e-4 at ``drift_765``;
#: betx differs by 1.0e-3, alfx by 5.7e-3 from the orbit without radiation). madcrab's
#: twiss has no radiation (it warns); the live comparison runs MAD-X with RADIATE off.
STORED_WITH_RADIATION = {"xt_bessy3"}

#: The stored FCC-ee table was made with MAD-X's default orbit tolerance (see ORBIT_TOL):
#: live MAD-X at that default matches it to 4e-7 in alfy at qc1l1.1, madcrab differs from
#: it by 1.6e-5 there (and agrees with MAD-X at ORBIT_TOL to 1e-8).
STORED_WITH_OPEN_ORBIT = {"xt_fccee_z_cw"}


def _param(n: str, stored: bool = False):
    marks = []
    if n in SLOW:
        marks.append(pytest.mark.slow)
    if stored and n in STORED_WITH_RADIATION:
        marks.append(pytest.mark.xfail(reason="stored MAD-X table made with radiation: "
                                       "see STORED_WITH_RADIATION", strict=True))
    if stored and n in STORED_WITH_OPEN_ORBIT:
        marks.append(pytest.mark.xfail(reason="stored MAD-X table made with an orbit "
                                       "closed to 1e-10 m only: see ORBIT_TOL", strict=True))
    return pytest.param(n, marks=marks)


PARAMS = [_param(n) for n in NAMES] + [pytest.param(LHCB2, marks=pytest.mark.slow)]


@pytest.mark.parametrize("name", PARAMS + ["fodo_ring"])
def test_columns_vs_live_madx(name):
    out = result(name)
    check_columns(name, out["madcrab"], out["madx"], out["lattice"])


@pytest.mark.parametrize("name", PARAMS + ["fodo_ring"])
def test_tunes_and_chromaticity_vs_live_madx(name):
    out = result(name)
    a, s = out["madcrab"].attrs, out["summ"]
    assert abs(a["q1"] - s["q1"]) <= TUNE_TOL, (a["q1"], s["q1"])
    assert abs(a["q2"] - s["q2"]) <= TUNE_TOL, (a["q2"], s["q2"])
    assert abs(a["dq1"] - s["dq1"]) <= CHROM_TOL, (a["dq1"], s["dq1"])
    assert abs(a["dq2"] - s["dq2"]) <= CHROM_TOL, (a["dq2"], s["dq2"])
    if MANIFEST.get(name, {}).get("twiss_mode", "ring") == "ring":
        assert a["length"] == pytest.approx(s["length"], abs=1e-9)
        assert a["alfa"] == pytest.approx(s["alfa"], rel=1e-5)


@pytest.mark.parametrize("name", PARAMS + ["fodo_ring"])
def test_t_pt_vs_live_madx(name):
    """MAD-X's ``t``, ``pt`` of the orbit (the stored tables do not have them): LHC's
    crossing-angle orbit gives ``t`` up to 1.2e-5 m, madcrab's agrees to 1.6e-11 m (beam
    2 at ``BV = -1``: 1.3e-11 m); FCC-ee's 6-D orbit (RF lag) has ``t`` = 7.5e-2 m, to
    4e-12 m (measured); most corpus rings have no orbit (``t = pt = 0``)."""
    out = result(name)
    mc, mx = out["madcrab"], out["madx"]
    for c in ("t", "pt"):
        dev = float(np.max(np.abs(mc[c].to_numpy() - mx[c].to_numpy())))
        assert dev <= 1e-9, f"{name}: {c} off MAD-X's by {dev:.3e}"


@pytest.mark.parametrize("name", [_param(n, stored=True) for n in NAMES])
def test_columns_vs_stored_table(name):
    out = result(name)
    stored = pd.read_csv(CORPUS / "twiss" / f"{name}.csv.gz")
    check_columns(name, out["madcrab"], stored, out["lattice"])


def test_fodo_ring_has_rf_and_low_beta():
    """The ring of lattices/ does what its README says: active RF, a low-beta IP."""
    out = result("fodo_ring")
    tw = out["madcrab"]
    ip = tw[tw["name"] == "ip"].iloc[0]
    assert ip["bety"] < 1.0 and ip["betx"] < 2.0
    assert has_active_rf(out["lattice"])
    assert 0.0 < tw.attrs["qs"] < 0.1


def test_coupled_ring_edwards_teng_vs_live_madx():
    """x-y coupling (a tilted doublet quadrupole in the fodo ring): madcrab's
    Edwards-Teng functions and coupling matrix R are MAD-X's."""
    r = fodo_recipe("qx2, tilt=0.03;\n")
    mx, summ, _ = run_madx(r)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", madcrab.MadxWarning)
        lat = madcrab.loads(r.text, cwd=r.cwd)
    tw = madcrab.twiss(lat)
    assert tw.attrs["coupled"]
    assert np.abs(mx["dy"]).max() > 1e-3  # the coupling is real
    check_columns("fodo_ring+tilt", tw, mx, lat)
    for c in ("r11", "r12", "r21", "r22"):
        np.testing.assert_allclose(tw[c], mx[c], atol=1e-9, rtol=0)
    assert abs(tw.attrs["q1"] - summ["q1"]) <= TUNE_TOL
    assert abs(tw.attrs["q2"] - summ["q2"]) <= TUNE_TOL



def test_low_energy_asymmetric_ring_tunes_chromaticity_vs_live_madx():
    """A proton ring at pc = 1 GeV (beta0 = 0.73) with sextupoles that make dq1 != dq2,
    RF off. Two oracles:

    - exact: the lattice is magnetic, so dQ/ddelta does not depend on beta0: madcrab's
      dq (MAD-X's dQ/dPT = dQ/ddelta / beta0) times beta0 is the same as for the ring's
      3 GeV positrons;
    - MAD-X's TWISS without CHROM (its chromatic functions): q1, q2, dq1, dq2, alfa,
      gammatr.

    MAD-X 5.09's TWISS, CHROM (a finite difference in DELTAP) is not the oracle here: at
    beta0 = 0.73 it gives dq1 = -31.84 against -14.47 from its own chromatic functions
    and from madcrab (at beta0 = 1 all three agree to 3e-4), i.e. it breaks the exact
    property above. The fodo ring alone has beta0 = 1 and dq1 = dq2 = +1 by design,
    which tells neither dQ/dPT from dQ/ddelta nor dq1 from dq2."""
    extra = "ksf := 0.3;\nv_rf := 0;\n"
    r = fodo_recipe(extra + "beam, particle=proton, pc=1.0;\n")
    with madx_in(r.cwd, r.text, r.mkdirs) as m:
        m.twiss(chrom=False, tolerance=ORBIT_TOL)
        summ = {k: float(m.table.summ[k][0]) for k in ("q1", "q2", "dq1", "dq2", "alfa",
                                                       "gammatr")}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", madcrab.MadxWarning)
        lat = madcrab.loads(r.text, cwd=r.cwd)
        ref = madcrab.loads(fodo_recipe(extra).text, cwd=r.cwd)
    assert lat.beam.beta == pytest.approx(1 / math.hypot(1, 0.93827 / 1.0), rel=1e-5)
    a, b = madcrab.twiss(lat).attrs, madcrab.twiss(ref).attrs
    for k in ("dq1", "dq2"):
        assert a[k] * lat.beam.beta == pytest.approx(b[k] * ref.beam.beta, rel=1e-6), k
    assert abs(summ["dq1"] - summ["dq2"]) > 1.0              # the planes differ
    assert abs(summ["dq1"]) * (1 / lat.beam.beta - 1) > 10 * CHROM_TOL   # beta0 is seen
    for k in ("q1", "q2"):
        assert abs(a[k] - summ[k]) <= TUNE_TOL, (k, a[k], summ[k])
    for k in ("dq1", "dq2"):
        assert abs(a[k] - summ[k]) <= CHROM_TOL, (k, a[k], summ[k])
    assert a["alfa"] == pytest.approx(summ["alfa"], rel=1e-6)
    assert a["gammatr"] == pytest.approx(summ["gammatr"], rel=1e-6)
