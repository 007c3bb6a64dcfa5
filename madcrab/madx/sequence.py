"""Sequence definitions and their expansion into a flat list of placed elements.

MAD-X's rules, checked against MAD-X 5.09.03 through cpymad:

- Each placement's centre is ``at + shift + centre(from)``, with ``shift = +l/2`` for
  ``refer=entry``, ``0`` for ``centre``, ``-l/2`` for ``exit`` (the sequence's ``refer``),
  and ``centre(from)`` the centre of the ``from`` element (0 without ``from``).
- A sequence placed in another sequence counts as an element of the inner sequence's
  length, placed with the outer ``refer``; with ``refpos=name`` of the inner sequence
  ``at`` places that element instead. The inner ``$start``/``$end`` markers are kept.
- Elements are not sorted: a gap between consecutive elements above ``1e-6`` m becomes a
  drift ``drift_N``; a gap within ``+-1e-6`` m is dropped (``s`` then adds up the element
  lengths, as MAD-X's TWISS ``s`` does); an overlap beyond ``1e-6`` m is an error.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import numpy as np

from ..errors import MadxNameError, SequenceError

#: MAD-X's tolerance on gaps and overlaps between consecutive elements [m].
ELEMENT_TOLERANCE = 1e-6

_REFER_SHIFT = {"entry": 0.5, "centre": 0.0, "center": 0.0, "exit": -0.5}


@dataclass(slots=True, eq=False)
class Placement:
    """One node of a sequence: an element definition (or a sequence) at a position.

    ``at`` is a float or a deferred expression (``evaluator.Deferred``): MAD-X's
    ``at_value``/``at_expr``, read with the sequence's ``refer`` and ``from``, also after
    a SEQEDIT changed it; ``absolute`` means ``at`` is the element's centre whatever the
    ``refer`` (the placements MAKETHIN and EXTRACT make). ``position`` is MAD-X's
    ``node->position`` during a SEQEDIT, valid while ``epoch`` is the sequence's
    (:mod:`madcrab.madx.seqedit`)."""
    target: object  # ElemDef or SeqDef
    at: object = 0.0
    frm: str | None = None
    pos: tuple | None = None
    is_sequence: bool = False
    absolute: bool = False
    position: float = 0.0
    epoch: int = -1

    @property
    def name(self) -> str:
        return self.target.name


@dataclass
class SeqDef:
    """A ``SEQUENCE ... ENDSEQUENCE`` block."""
    name: str
    length: object = 0.0
    refer: str = "centre"
    refpos: str | None = None
    placements: list = field(default_factory=list)
    pos: tuple | None = None
    closed: bool = False
    start_marker: object = None
    end_marker: object = None
    #: the ``$start``/``$end`` markers are added at the ends when the sequence is
    #: expanded; False once CYCLE or REFLECT has made them nodes of its list (MAD-X's
    #: markers are nodes: REFLECT puts ``$end`` first, CYCLE moves both inside)
    boundary_markers: bool = True
    #: name -> first placement, built on demand, dropped on every edit
    first: dict | None = None
    #: counts the SEQEDITs of this sequence (the placements' ``position`` of an earlier
    #: one are stale: MAD-X computes every node's position when a SEQEDIT starts)
    epoch: int = 0
    #: the names ``from=`` refers to (``name`` of ``name[k]``), a superset once edits
    #: dropped some FROMs; built on demand, dropped when a placement is added
    from_names: set | None = None
    #: during a SEQEDIT: MAD-X's node names ``name:k`` as its start numbered them
    #: (``(name, k) -> placement``; None until needed), the placements it installed (in
    #: order) and whether a command reordered the list (:mod:`madcrab.madx.seqedit`)
    occurrences: dict | None = None
    installed: list = field(default_factory=list)
    reordered: bool = False
    #: names whose nodes an earlier SEQEDIT renumbered (see seqedit._node), and whether
    #: a REMOVE or REPLACE took a node some placement is placed FROM
    renumbered: set = field(default_factory=set)
    unresolved_from: bool = False

    def referenced_from(self) -> set:
        """The names of the nodes some placement is placed ``from``."""
        if self.from_names is None:
            self.from_names = {from_base(p.frm) for p in self.placements
                               if p.frm is not None}
        return self.from_names

    def edited(self) -> None:
        """Forget what was derived from the placement list."""
        self.first = None

    def first_placement(self, name: str):
        if self.first is None:
            first: dict = {}
            for p in self.placements:
                first.setdefault(p.name, p)
            self.first = first
        return self.first.get(name)

    def placement(self, ref: str):
        """The placement MAD-X's node reference ``ref`` names (``square_to_colon``):
        ``name[k]`` the k-th placement of ``name`` in the list, ``name`` the first;
        None when there is none."""
        name, k = split_occurrence(ref)
        if k == 1:
            return self.first_placement(name)
        for p in self.placements:
            if p.name == name:
                k -= 1
                if k == 0:
                    return p
        return None


@dataclass(slots=True)
class Node:
    """One placed thing of an expanded sequence (before drifts are added)."""
    target: object        # ElemDef (or marker) for elements
    centre: float
    length: float
    pos: tuple | None

    @property
    def entry(self) -> float:
        return self.centre - 0.5 * self.length


def _where(pos):
    if pos is None:
        return None, None, None
    return (tuple(pos) + (None, None, None))[:3]


class Expander:
    """Expands sequences; ``length_of(target)`` gives an element's path length and
    ``eval_at(placement)`` a placement's ``at`` value."""

    def __init__(self, length_of, eval_at, eval_length, marker_for):
        self.length_of = length_of
        self.eval_at = eval_at
        self.eval_length = eval_length
        self.marker_for = marker_for  # (seq, "start"|"end") -> marker target

    def centres(self, seq: SeqDef) -> tuple[np.ndarray, np.ndarray]:
        """Centre positions and lengths of the placements of ``seq`` (local frame)."""
        pl = seq.placements
        n = len(pl)
        centre = np.empty(n)
        length = np.empty(n)
        shift = _REFER_SHIFT.get(seq.refer, 0.0)
        first_index: dict[str, int] = {}
        for i, p in enumerate(pl):
            first_index.setdefault(p.name, i)
        done = np.zeros(n, dtype=bool)
        pending = []
        for i, p in enumerate(pl):
            if p.is_sequence:
                sub = p.target
                length[i] = self.eval_length(sub)
            else:
                length[i] = self.length_of(p.target)
            if p.frm is None:
                c = self.eval_at(p)
                if not p.absolute:
                    c += self._shift(p, shift, length[i])
                centre[i] = c
                done[i] = True
            else:
                pending.append(i)
        if pending:
            visiting: set[int] = set()

            def resolve(i: int) -> float:
                if done[i]:
                    return centre[i]
                p = pl[i]
                if i in visiting:
                    file, line, col = _where(p.pos)
                    raise SequenceError(f"from= references form a cycle at {p.name!r}",
                                        file, line, col)
                visiting.add(i)
                j = first_index.get(p.frm)
                if j is None and "[" in p.frm:
                    q = seq.placement(p.frm)
                    j = None if q is None else next(k for k, r in enumerate(pl) if r is q)
                if j is None:
                    raise _unknown_from(seq, p)
                c = self.eval_at(p) + resolve(j)
                if not p.absolute:
                    c += self._shift(p, shift, length[i])
                centre[i] = c
                done[i] = True
                visiting.discard(i)
                return c

            for i in pending:
                resolve(i)
        return centre, length

    def centre_of(self, seq: SeqDef, p: Placement, depth: int = 0) -> float:
        """The centre of one placement of ``seq`` (local frame): MAD-X's ``get_node_pos``,
        ``at + shift + centre(from)`` as :meth:`centres` computes them all."""
        if depth > len(seq.placements):
            file, line, col = _where(p.pos)
            raise SequenceError(f"from= references form a cycle at {p.name!r}", file,
                                line, col)
        c = self.eval_at(p)
        if not p.absolute:
            length = (self.eval_length(p.target) if p.is_sequence
                      else self.length_of(p.target))
            c += self._shift(p, _REFER_SHIFT.get(seq.refer, 0.0), length)
        if p.frm is not None:
            q = seq.placement(p.frm)
            if q is None:
                raise _unknown_from(seq, p)
            c += self.centre_of(seq, q, depth + 1)
        return c

    def _shift(self, p: Placement, shift: float, length: float) -> float:
        """From the placement's reference point to its centre."""
        if p.is_sequence and p.target.refpos:
            return self._refpos_offset(p.target, length)
        return shift * length

    def _refpos_offset(self, sub: SeqDef, sublen: float) -> float:
        """Shift from 'the refpos element sits at at' to the centre of ``sub``."""
        c, _ = self.centres(sub)
        for p, ci in zip(sub.placements, c, strict=False):
            if p.name == sub.refpos:
                return sublen / 2 - ci
        raise MadxNameError(f"refpos={sub.refpos!r} is not in sequence {sub.name!r}",
                            *_where(sub.pos))

    def nodes(self, seq: SeqDef, offset: float = 0.0, out: list | None = None,
              depth: int = 0) -> list[Node]:
        """Flat list of nodes of ``seq`` (nested sequences expanded), ``$start`` and
        ``$end`` markers included, in order; entry positions global."""
        if depth > 50:
            raise SequenceError(f"sequence {seq.name!r} is nested in itself",
                                *_where(seq.pos))
        if out is None:
            out = []
        total = self.eval_length(seq)
        centre, length = self.centres(seq)
        if seq.boundary_markers:
            out.append(Node(self.marker_for(seq, "start"), offset, 0.0, seq.pos))
        centres = (centre + offset).tolist()
        for p, c, ln in zip(seq.placements, centres, length.tolist(), strict=True):
            if p.is_sequence:
                self.nodes(p.target, c - 0.5 * ln, out, depth + 1)
            else:
                out.append(Node(p.target, c, ln, p.pos))
        if seq.boundary_markers:
            out.append(Node(self.marker_for(seq, "end"), offset + total, 0.0, seq.pos))
        return out


def gaps(nodes: list[Node], seq_name: str) -> np.ndarray:
    """Gap before each node (after the previous one's exit); checks overlaps."""
    centre = np.fromiter((n.centre for n in nodes), float, len(nodes))
    half = 0.5 * np.fromiter((n.length for n in nodes), float, len(nodes))
    # As MAD-X: (entry of the next) - (exit of the previous), each from its centre.
    gap = np.zeros(len(nodes))
    gap[1:] = (centre[1:] - half[1:]) - (centre[:-1] + half[:-1])
    bad = np.flatnonzero(gap < -ELEMENT_TOLERANCE)
    if bad.size:
        i = int(bad[0])
        a, b = nodes[i - 1], nodes[i]
        file, line, col = _where(b.pos)
        raise SequenceError(
            f"negative drift in sequence {seq_name!r}: {_label(a)} (entry "
            f"{a.entry:.9g} m, exit {a.entry + a.length:.9g} m) overlaps {_label(b)} "
            f"(entry {b.entry:.9g} m) by {-gap[i]:.6g} m", file, line, col)
    return gap


def _unknown_from(seq: SeqDef, p: Placement) -> MadxNameError:
    """The error of a placement whose FROM names no node of ``seq``."""
    file, line, col = _where(p.pos)
    return MadxNameError(
        f"from={p.frm!r}: no such element in sequence {seq.name!r}"
        + (" (MAD-X read this FROM as empty: it names an attribute of the element's "
           "class; see the warning of the placement)" if p.frm == "" else ""),
        file, line, col)


def _label(node: Node) -> str:
    return repr(getattr(node.target, "name", "?"))


_OCCURRENCE = re.compile(r"(.+?)\[(\d+)\]")


def from_base(ref: str) -> str:
    """The element name of a node reference (``name`` of ``name[k]``)."""
    return split_occurrence(ref)[0]


def split_occurrence(ref: str) -> tuple[str, int]:
    """``(name, k)`` of a node reference ``name[k]``; ``(name, 1)`` of ``name``."""
    m = _OCCURRENCE.fullmatch(ref)
    return (ref, 1) if m is None else (m.group(1), int(m.group(2)))


def range_nodes(text: str, names: list[str], implicit: list[bool]) -> list[int] | None:
    """The node indices of a MAD-X range ``a/b`` over an expanded sequence, in order.

    MAD-X's ``get_ex_range`` and ``find_node_by_name`` (mad_select.c, mad_node.c): a
    name starting with ``#s`` is the first node, with ``#e`` the last; ``name[k]`` is
    the k-th node of that name and ``name`` the first; an implicit drift is the node
    ``drift_N:0``, found as ``drift_N[0]`` only; ``a`` alone is the range ``a/a``. From
    ``a`` on to ``b``, past the end and on from the start when ``b`` comes first (the
    expanded sequence is a ring; measured with MAD-X 5.09 for USE and SELECT).

    Parameters
    ----------
    text : str
        The range (case does not matter).
    names : list of str
        The names of the expanded nodes, in order.
    implicit : list of bool
        Whether each node is an implicit drift.

    Returns
    -------
    list of int or None
        The indices; None when a name is not in the sequence (MAD-X: "illegal expand
        range ignored").
    """
    n = len(names)

    def find(part: str) -> int | None:
        part = part.strip().lower()
        if part.startswith("#"):
            return 0 if part.startswith("#s") else n - 1 if part.startswith("#e") else None
        m = _OCCURRENCE.fullmatch(part)
        name, k = (m.group(1), int(m.group(2))) if m else (part, 1)
        seen = 0
        for i, (nm, drift) in enumerate(zip(names, implicit, strict=True)):
            if nm == name and (k == 0) == drift:
                seen += 1
                if drift or seen == k:
                    return i
        return None

    a, _, b = text.partition("/")
    i, j = find(a), find(b or a)
    if i is None or j is None or n == 0:
        return None
    return list(range(i, j + 1)) if i <= j else list(range(i, n)) + list(range(j + 1))
