"""SEQEDIT against MAD-X 5.09 on random sequences and random edits.

MAD-X's SEQEDIT (mad_seq.c, mad_node.c) keeps each node's ``at`` and ``from`` and reads
them with the sequence's REFER when the sequence is expanded; its commands write ``at``
from the node positions without taking the REFER's half length off (REFLECT, MOVE BY,
CYCLE), REPLACE keeps ``at`` for an element of another length, a node placed FROM another
moves with it, FLATTEN makes the sequence REFER=CENTRE, and ELEMENT=name edits the first
node of that name (``name[k]`` the k-th). Each case is a random sequence (REFER entry,
centre or exit; thick and thin elements, some placed FROM a marker, some elements placed
several times) with one to three SEQEDIT blocks of random commands; the expanded
sequence (every node but the implicit drifts: names, ``s``, ``l``) must be MAD-X's, and
MAD-X stops (a negative drift) exactly when madcrab raises.
"""

from __future__ import annotations

import random
import tempfile
import warnings

import numpy as np
import pytest
from helpers import quick_first

import madcrab
from madcrab.errors import MadcrabError

cpymad = pytest.importorskip("cpymad.madx")

_CLASSES = {"q": 1.0, "qs": 0.4, "k": 0.2, "sx": 0.3, "mk": 0.0}
_DEFS = ("q: quadrupole, l=1, k1=0.1; qs: quadrupole, l=0.4, k1=-0.1; "
         "k: hkicker, l=0.2; sx: sextupole, l=0.3; mk: marker;\n")


def _case(seed: int) -> str:
    """A random sequence ``s`` and one to three SEQEDIT blocks of random commands."""
    rng = random.Random(seed)
    refer = rng.choice(["entry", "centre", "exit"])
    lines, at, markers, labels, repeated = [], 1.5, [], [], []
    for i in range(rng.randint(5, 9)):
        cls = rng.choice(["q", "q", "qs", "k", "sx", "mk", "mk"])
        at += rng.uniform(1.3, 2.5)
        if cls != "mk" and rng.random() < 0.3:
            lines.append(f"{cls}, at={at:.4f};")          # unlabelled: occurrences
            repeated.append(cls)
            continue
        label = f"p{i}"
        if markers and rng.random() < 0.35:
            m, m_at = rng.choice(markers)
            lines.append(f"{label}: {cls}, at={at - m_at:.4f}, from={m};")
        else:
            lines.append(f"{label}: {cls}, at={at:.4f};")
        labels.append(label)
        if cls == "mk":
            markers.append((label, at))
    length = at + 3.0
    text = [_DEFS, f"s: sequence, l={length:.4f}, refer={refer};", *lines, "endsequence;"]
    names = labels + [f"{c}[{rng.randint(1, repeated.count(c))}]"
                      for c in sorted(set(repeated))]
    # MAD-X 5.09 loses its ring when the node a CYCLE started at is removed, moved or
    # replaced (it hangs at the next SEQEDIT, measured), and a MOVE from the moved node
    # itself confuses it: no such commands
    starts: set[str] = set()
    n_new = 0
    for block in range(rng.randint(1, 3)):
        if block == 1:   # MAD-X's names k of name[k] are reliable in the first SEQEDIT only
            names = [n for n in names if "[" not in n]
        text.append("seqedit, sequence=s;")
        for _ in range(rng.randint(1, 3)):
            kind = rng.choice(["install", "install", "move", "move", "remove", "replace",
                               "reflect", "cycle", "flatten"])
            if kind == "install":
                n_new += 1
                cls = rng.choice(["k", "mk"])
                where = (f"at={rng.uniform(-0.6, 0.6):.4f}, from={rng.choice(names)}"
                         if rng.random() < 0.4 else f"at={rng.uniform(0.5, length - 0.5):.4f}")
                text.append(f"install, element=n{n_new}, class={cls}, {where};")
            editable = [n for n in names if n not in starts]
            if kind == "move" and editable:
                moved = rng.choice(editable)
                others = [m for m, _ in markers if m != moved]
                if rng.random() < 0.6 or not others:
                    text.append(f"move, element={moved}, by={rng.uniform(-0.4, 0.4):.4f};")
                else:
                    text.append(f"move, element={moved}, to={rng.uniform(-0.8, 0.8):.4f}, "
                                f"from={rng.choice(others)};")
            elif kind == "remove" and editable:
                gone = rng.choice(editable)
                names.remove(gone)
                text.append(f"remove, element={gone};")
            elif kind == "replace" and editable:
                text.append(f"replace, element={rng.choice(editable)}, "
                            f"by={rng.choice(['k', 'mk', 'qs'])};")
            elif kind == "reflect":
                text.append("reflect;")
            elif kind == "cycle" and markers:
                start = rng.choice(markers)[0]
                if start in names:
                    starts.add(start)
                    text.append(f"cycle, start={start};")
            elif kind == "flatten":
                text.append("flatten;")
        text.append("endedit;")
    return "\n".join(text) + "\n"


#: MAD-X 5.09's message when a node's FROM name has been lost: ``'from' reference to
#: unknown element:`` with no name (measured: ``e1: mk, at=6; e5: q, at=7, from=e1;``
#: stops so, with or without a SEQEDIT, ``e5: k, at=7, from=e1;`` with a kicker does not;
#: a defect of MAD-X's memory, not a rule: such draws are not cases)
_LOST_FROM = "'from' reference to unknown element: \n"
#: MAD-X 5.09 crashing (two CYCLEs on the same start in one SEQEDIT, then more edits:
#: "memory access outside program range"): not a case either
_CRASH = "memory access outside program range"


def _rows_madx(text: str):
    """MAD-X's rows, None where it stops, ``"lost"`` for :data:`_LOST_FROM` and
    :data:`_CRASH` (MAD-X's defects, not its rules)."""
    with tempfile.TemporaryFile("w+") as out:
        m = cpymad.Madx(stdout=out, stderr=out)
        try:
            m.input(text + "beam;\nuse, sequence=s;\n")
            tw = m.twiss(betx=1, bety=1)
            return [(n.split(":")[0], s, ln)
                    for n, s, ln in zip(tw.name, tw.s, tw.l, strict=True)
                    if not n.startswith("drift_")]
        except RuntimeError:   # MAD-X stopped
            out.seek(0)
            said = out.read()
            return "lost" if _LOST_FROM in said or _CRASH in said else None
        finally:
            try:
                m.quit()
            except Exception:  # noqa: BLE001 - a stopped MAD-X is already gone
                pass


def _rows_madcrab(text: str):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        lat = madcrab.loads(text + "beam;\nuse, sequence=s;\n")
    tab = lat.table()
    return [(n, s, ln) for n, s, ln in zip(tab["name"], tab["s"], tab["l"], strict=True)
            if not n.startswith("drift_")]


@pytest.mark.parametrize("block", quick_first(list(range(8)), 2))
def test_random_seqedits_are_madx(block):
    """Ten random cases per block (two blocks in the quick subset)."""
    for seed in range(10 * block, 10 * block + 10):
        text = _case(seed)
        want = _rows_madx(text)
        if want == "lost":
            continue
        if want is None:
            with pytest.raises(MadcrabError):
                _rows_madcrab(text)
            continue
        got = _rows_madcrab(text)
        assert [g[0] for g in got] == [w[0] for w in want], text
        np.testing.assert_allclose([g[1:] for g in got], [w[1:] for w in want], atol=1e-9,
                                   err_msg=text)


_BASE = ("q: quadrupole, l=1, k1=0.1; k: hkicker, l=0.2; mk: marker;\n"
         "s: sequence, l=20, refer={refer};\nq, at=2;\nq, at=6;\nm1: mk, at=9;\n"
         "q3: q, at=3, from=m1;\nq, at=16;\nendsequence;\n")


@pytest.mark.parametrize("refer", ["entry", "exit"])
@pytest.mark.parametrize("edit", quick_first([
    "install, element=n1, class=k, at=1, from=m1; move, element=m1, by=0.5;",
    "move, element=m1, by=1;",               # q3 (from=m1) moves with it
    "install, element=n1, class=k, at=1, from=m1; endedit; seqedit, sequence=s; "
    "move, element=m1, by=-0.5;",
    "remove, element=q[2];",
    "move, element=q, by=0.5;",              # the first q only
    "replace, element=q[3], by=k;",
    "flatten; install, element=n1, class=k, at=4;",   # REFER=CENTRE after FLATTEN
    "reflect; move, element=q[1], by=0.5;",  # names as the SEQEDIT found them
], 3))
def test_measured_seqedits_are_madx(edit, refer):
    """Cases measured by hand in MAD-X 5.09 (a node placed FROM another moves with it,
    ELEMENT=name[k], REFER after FLATTEN), each REFER ENTRY and EXIT."""
    text = _BASE.format(refer=refer) + f"seqedit, sequence=s;\n{edit}\nendedit;\n"
    want = _rows_madx(text)
    assert isinstance(want, list)
    got = _rows_madcrab(text)
    assert [g[0] for g in got] == [w[0] for w in want]
    np.testing.assert_allclose([g[1:] for g in got], [w[1:] for w in want], atol=1e-9)
