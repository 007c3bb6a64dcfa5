"""Field errors (EFCOMP) against MAD-X.

Oracle: MAD-X 5.09 (cpymad) on seeded random rings: FODO cells of thick quadrupoles,
sector and rectangular bends, thick sextupoles and octupoles, thin multipoles, kickers
and solenoids; SELECT, FLAG=ERROR by pattern, class, range and FULL; EFCOMP with absolute
(DKN, DKS) and relative (DKNR, DKSR with ORDER and RADIUS, either sign) errors of orders
0 to 4, deferred random values (MAD-X's generator, drawn per node in MAD-X's order), fixed
ones and EOPTION, ADD. The errors MAD-X assigns (its ETABLE) and every TWISS column of the
orbit and the optics, the tunes and the chromaticities are compared.
"""

from __future__ import annotations

import random
import warnings

import numpy as np
import pytest
from corpus import madx_in
from helpers import random_error_select

import madcrab
from madcrab.errors import MadcrabError, MadcrabWarning, MadxError, MadxWarning

pytest.importorskip("cpymad.madx")
from cpymad.madx import Madx  # noqa: E402

COLUMNS = ("x", "px", "y", "py", "betx", "bety", "alfx", "alfy", "mux", "muy", "dx",
           "dpx", "dy", "dpy")
ORDERS = 5


def _ring(seed: int) -> str:
    """A random ring with field errors as a MAD-X program."""
    rng = random.Random(seed)
    u = rng.uniform
    ncell = rng.randint(2, 3)
    k = u(0.08, 0.14)
    defs = [f"beam, particle={rng.choice(['proton', 'electron'])}, energy={u(2, 20):.3f};",
            f"qf: quadrupole, l=1.2, k1={k:.5f};", f"qd: quadrupole, l=0.8, k1={-k:.5f};",
            f"mb: sbend, l=2, angle={u(0.01, 0.05):.5f};",
            f"rb: rbend, l=1.5, angle={u(0.005, 0.03):.5f};",
            f"sx: sextupole, l=0.3, k2={u(-2, 2):.4f};",
            f"oc: octupole, l=0.3, k3={u(-30, 30):.3f};",
            f"mp: multipole, knl={{{rng.choice([0.0, u(-2e-3, 2e-3)]):.6f}, "
            f"{u(-0.02, 0.02):.5f}, {u(-0.5, 0.5):.4f}}}, ksl={{0, {u(-0.01, 0.01):.5f}}};",
            f"hk: hkicker, l=0.2, kick={u(-1e-5, 1e-5):.3e};",
            f"vk: vkicker, l=0.2, kick={u(-1e-5, 1e-5):.3e};",
            f"kk: kicker, l=0.4, hkick={u(-1e-5, 1e-5):.3e}, vkick={u(-1e-5, 1e-5):.3e};",
            f"so: solenoid, l=0.5, ks={u(-0.05, 0.05):.4f};"]
    body, at = [], 0.0
    for _ in range(ncell):
        for name, length in [("qf", 1.2), ("sx", 0.3), ("mb", 2.0), ("mp", 0.0),
                             ("hk", 0.2), ("oc", 0.3), ("qd", 0.8), ("rb", 1.5),
                             ("vk", 0.2), ("kk", 0.4), ("so", 0.5), ("mb", 2.0)]:
            at += u(0.3, 1.0) + length / 2
            body.append(f"{name}, at={at:.6f};")
            at += length / 2
    total = at + 1.0
    errors = [f"eoption, seed={rng.randint(1, 10**6)};"]
    for _ in range(rng.randint(2, 4)):
        sel = random_error_select(rng, ncell, ["q", "m", "s", "o", "k"],
                                  ["quadrupole", "sbend", "rbend", "multipole", "qf",
                                   "sextupole", "octupole", "hkicker", "kicker"])
        parts = []
        relative = rng.random() < 0.5
        if relative:
            radius = f"{rng.choice([1, -1]) * u(0.02, 0.05):.4f}"
            # a deferred radius draws per node, before the coefficients (MAD-X's order)
            parts += [f"order={rng.randint(1, 3)}", f"radius={radius}" if rng.random() < 0.5
                      else f"radius:={radius}*(1 + 0.1*ranf())"]
        for att in (("dknr", "dksr") if relative else ()) + ("dkn", "dks"):
            if rng.random() < 0.35:
                continue
            scale = 1e-4 if att in ("dknr", "dksr") else 1e-5
            n = rng.randint(1, 4 if att in ("dknr", "dksr") else ORDERS)
            deferred = rng.random() < 0.6
            items = [f"{scale * 10 ** j:.1e}*gauss()" if deferred else
                     f"{rng.uniform(-scale, scale) * 10 ** j:.3e}" for j in range(n)]
            if deferred:
                items = [it if rng.random() < 0.8 else "0" for it in items]
            parts.append(f"{att}{':=' if deferred else '='}{{{', '.join(items)}}}")
        if not any(p.startswith("dk") for p in parts):
            parts.append("dkn:={0, 1e-5*gauss()}")
        if rng.random() < 0.3:
            errors.append("eoption, add;")
        errors += ["select, flag=error, clear;", sel, "efcomp, " + ", ".join(parts) + ";"]
    return "\n".join(defs + [f"ring: sequence, l={total:.6f};"] + body
                     + ["endsequence;", "use, sequence=ring;"] + errors) + "\n"


def _madx(text: str, chrom: bool = True):
    """MAD-X's field errors per node ``(n, 2, ORDERS)`` (its ETABLE) and its TWISS."""
    m = Madx(stdout=False)
    try:
        m.input(text + "select, flag=error, full; etable, table=errtab;")
        tab = m.table.errtab
        names = list(tab.name)
        errors = np.zeros((len(names), 2, ORDERS))
        for j in range(ORDERS):
            errors[:, 0, j] = tab[f"k{j}l"]
            errors[:, 1, j] = tab[f"k{j}sl"]
        try:
            want = m.twiss(chrom=chrom)
        except Exception:    # noqa: BLE001 - an unstable draw: not a test case
            pytest.skip("MAD-X finds no optics for this draw")
        twiss = {c: np.asarray(want[c]) for c in COLUMNS} | {
            "q1": want.summary.q1, "q2": want.summary.q2, "dq1": want.summary.dq1,
            "dq2": want.summary.dq2}
    finally:
        m.quit()
    return names, errors, twiss


def _load(text: str):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MadxWarning)
        warnings.simplefilter("ignore", MadcrabWarning)
        return madcrab.loads(text)


def _compare(text: str) -> None:
    names, want_errors, want = _madx(text)
    lat = _load(text)
    assert lat.field_errors is not None
    got_errors = np.zeros((len(lat), 2, ORDERS))
    m = min(ORDERS, lat.field_errors.shape[2])
    got_errors[:, :, :m] = lat.field_errors[:, :, :m]
    # MAD-X's ETABLE lists the nodes but the drifts and the $end marker
    rows = [i for i, e in enumerate(lat.elements[:-1]) if e.keyword != "drift"]
    assert [lat.elements[i].name for i in rows] == [n.rsplit(":", 1)[0] for n in names]
    assert np.allclose(got_errors[rows], want_errors, rtol=1e-12, atol=1e-20), text
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MadcrabWarning)
        got = madcrab.twiss(lat)
    for c in COLUMNS:
        w, g = want[c], np.asarray(got[c])
        assert g.shape == w.shape, c
        orbit = c in ("x", "px", "y", "py")
        scale = max(float(np.abs(w).max()), 1e-6 if orbit else 1e-3)
        err = float(np.abs(g - w).max())
        # measured on 10 rings: the orbit within 1e-8 of its size (MAD-X's closed-orbit
        # search stops there), the vertical dispersion (made by the errors only) within
        # 8e-9 of its size, the other optics within 1e-10
        rel = 1e-7 if orbit else 1e-8 if c in ("dy", "dpy") else 1e-9
        assert err <= rel * scale, (c, err, scale, text)
    for c in ("q1", "q2"):
        assert got.attrs[c] == pytest.approx(want[c], abs=1e-9), c
    for c in ("dq1", "dq2"):   # MAD-X's CHROM: finite differences of 1e-6 in deltap
        assert got.attrs[c] == pytest.approx(want[c], abs=1e-6), c


# the seeds whose draw MAD-X finds optics for (6: a deferred RADIUS drawn per node)
@pytest.mark.parametrize("seed", [0, 6])
def test_field_errors_ring_twiss_is_madx(seed):
    _compare(_ring(seed))


@pytest.mark.slow
@pytest.mark.parametrize("seed", [3, 4, 5, 7, 8, 10, 11, 14, 15, 16])
def test_field_errors_ring_twiss_is_madx_more(seed):
    _compare(_ring(seed))


HEAD = """beam, particle=proton, energy=5;
kq = 0.1;
qf: quadrupole, l=1, k1:=kq; qd: quadrupole, l=1, k1:=-kq; mb: sbend, l=2, angle=0.04;
mp: multipole, knl={0.001, 0.01}; hk: hkicker, l=0.2; mo: monitor;
ring: sequence, l=20; qf, at=1; mb, at=3.5; mp, at=4.8; hk, at=5; mo, at=5.2; qd, at=6;
qf, at=11; mb, at=13.5; mp, at=15; qd, at=17.5; endsequence; use, sequence=ring;
"""


def test_selection_use_add_and_refusals():
    """Non-magnets get no errors (a monitor, the drifts); a new USE discards them; ADD
    adds; a second EFCOMP replaces only the components it names; relative errors
    without RADIUS are refused; RFMULTIPOLE errors are not applied (warned), the orders
    MAD-X ignores on a family are noted."""
    lat = _load(HEAD + "select, flag=error, full; efcomp, dkn={1e-5, 1e-4};")
    erred = {lat.elements[i].name for i in np.flatnonzero(np.any(lat.field_errors, axis=(1, 2)))}
    assert erred == {"qf", "qd", "mb", "mp", "hk"}
    assert _load(HEAD + "select, flag=error, full; efcomp, dkn={1e-5}; use, sequence=ring;"
                 ).field_errors is None
    lat = _load(HEAD + "select, flag=error, class=qf; efcomp, dkn={1e-5, 1e-4}, dks={2e-5};"
                "efcomp, dkn={3e-5}; eoption, add; efcomp, dks={0, 1e-6};")
    i = lat.index("qf")
    assert lat.field_errors[i].tolist() == [[3e-5, 1e-4], [2e-5, 1e-6]]
    q = lat.elements[i]
    assert q.k1 == pytest.approx(0.1 + 1e-4) and q.k1s == pytest.approx(1e-6)
    with pytest.raises(MadxError, match="RADIUS"):
        madcrab.loads(HEAD + "select, flag=error, full; efcomp, order=1, dknr={0, 1e-3};")
    with pytest.warns(MadxWarning, match="RFMULTIPOLE"):
        madcrab.loads("beam; rf: rfmultipole, knl={0.1}, freq=400; s: sequence, l=4; "
                      "rf, at=2; endsequence; use, sequence=s; select, flag=error, full; "
                      "efcomp, dkn={0, 1e-3};")
    with pytest.warns(MadcrabWarning, match=r"normal orders \[0, 2\]"):
        madcrab.twiss(madcrab.loads(HEAD + "select, flag=error, class=quadrupole; "
                                    "efcomp, dkn={1e-5, 1e-4, 1e-3};"))


def test_errors_follow_a_changed_variable_and_can_be_removed():
    """The errors stay on the node when a variable changes its element (MAD-X keeps the
    numbers EFCOMP computed); ``field_errors = None`` gives the nominal machine back; a
    table of the wrong shape is refused."""
    lat = _load(HEAD + "select, flag=error, class=qf; efcomp, dkn={0, 1e-3};")
    lat.vars["kq"] = 0.12
    assert [e.k1 for e in lat.elements if e.name == "qf"] == pytest.approx([0.121, 0.121])
    assert [e.k1 for e in lat.nominal_elements if e.name == "qf"] == [0.12, 0.12]
    errors = lat.field_errors
    lat.field_errors = None
    assert [e.k1 for e in lat.elements if e.name == "qf"] == [0.12, 0.12]
    lat.field_errors = errors
    assert lat.elements[lat.index("qf")].k1 == pytest.approx(0.121)
    with pytest.raises(MadcrabError, match="field_errors has shape"):
        lat.field_errors = errors[1:]


def test_written_errors_are_read_back_by_madx(tmp_path):
    """``to_madx`` writes the errors node by node as absolute DKN, DKS: MAD-X reading
    the written file finds madcrab's orbit and optics, madcrab its own errors."""
    text = _ring(3)
    lat = _load(text)
    path = tmp_path / "written.madx"
    lat.to_madx(path)
    again = _load(path.read_text())
    assert np.allclose(again.field_errors, lat.field_errors, rtol=1e-15, atol=0)
    got = madcrab.twiss(lat)
    with madx_in(tmp_path, 'call, file="written.madx";') as m:
        want = m.twiss()
        x, bety = np.asarray(want["x"]), np.asarray(want["bety"])
    assert np.abs(x).max() > 1e-6
    assert np.abs(np.asarray(got["x"]) - x).max() <= 1e-7 * np.abs(x).max()
    assert np.abs(np.asarray(got["bety"]) - bety).max() <= 1e-9 * bety.max()


def test_xtrack_export_carries_the_errors():
    """xtrack gets the erred strengths: the quadrupole's ``k1 + dkn1/l``, the multipole's
    ``knl[0] + dkn0`` beside its nominal reference bend ``hxl`` (a kick without momentum
    terms, as MAD-X's) and its higher orders, the kicker's kick plus ``dkn0``, ``dks0``.
    (Tracking through the line needs xtrack's kernels compiled: minutes, not run here;
    the element models themselves are checked in test_export_xtrack.)"""
    pytest.importorskip("xtrack")
    text = ("beam, particle=proton, energy=5; qf: quadrupole, l=2, k1=0.1; "
            "mp: multipole, knl={0.002, 0.01, 0.2}; hk: hkicker, l=0, kick=1e-5; "
            "s: sequence, l=10; qf, at=2; mp, at=4; hk, at=5; endsequence; "
            "use, sequence=s; select, flag=error, full; "
            "efcomp, dkn={1e-4, 2e-3, 0.05}, dks={-1e-4, 1e-3};")
    line = madcrab.to_xtrack(_load(text))
    q, mp, hk = line["qf"], line["mp"], line["hk"]
    assert q.k1 == pytest.approx(0.1 + 2e-3 / 2) and q.k1s == pytest.approx(1e-3 / 2)
    assert list(mp.knl) == pytest.approx([0.002 + 1e-4, 0.01 + 2e-3, 0.2 + 0.05])
    assert list(mp.ksl) == pytest.approx([-1e-4, 1e-3, 0.0])
    assert mp.hxl == pytest.approx(0.002)
    assert list(hk.knl) == pytest.approx([-(1e-5 + 1e-4)])
    assert list(hk.ksl) == pytest.approx([-1e-4])
