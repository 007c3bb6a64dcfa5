"""SEQEDIT (install, remove, move, replace, flatten, cycle, reflect, extract):
the editing commands of :class:`~madcrab.madx.interpreter.Interpreter`, as a mixin."""

from __future__ import annotations

import bisect

from ..errors import (
    MadxError,
    MadxNameError,
    MadxUnsupportedError,
)
from . import ast as A
from ._session import (
    ElemDef,
    _name_arg,
    select_criteria,
)
from .sequence import Placement, SeqDef


def centre_order(p: Placement) -> tuple[bool, float]:
    """A placement's key in the order of its centre (an absolute ``at``), a NaN after
    every number, as NumPy sorts and searches floats."""
    c = p.at
    return (c != c, c)


class SeqEditCommands:
    """SEQEDIT and its commands (``edit_*``), mixed into the interpreter."""

    def cmd_seqedit(self, st: A.Command) -> None:
        name = None
        for a in st.args:
            if a.name == "sequence":
                name = _name_arg(a)
        seq = self.sequences.get(name)
        if seq is None:
            raise self.error(MadxNameError, f"SEQEDIT of unknown sequence {name!r}", st.pos)
        self.edit_seq = seq

    def edit_endedit(self, st: A.Command) -> None:
        self.edit_seq = None

    def _absolute(self, seq: SeqDef) -> None:
        """Turn every placement of ``seq`` into an absolute centre (SEQEDIT edits)."""
        if seq.all_absolute:
            return
        centres, _ = self._expander().centres(seq)
        for p, c in zip(seq.placements, centres.tolist(), strict=True):
            p.at = c
            p.frm = None
            p.absolute = True
        seq.all_absolute = True
        seq.edited()

    def _centre_of(self, seq: SeqDef, name: str, pos) -> float:
        p = seq.first_placement(name)
        if p is not None:
            return p.at
        raise self.error(MadxNameError, f"no element {name!r} in sequence {seq.name!r}",
                         pos)

    def _insert_sorted(self, seq: SeqDef, placement: Placement) -> None:
        # after the placements whose centres are <= this one's: numpy.searchsorted's
        # bisection (side "right", a NaN after every number), without a pass over the
        # placements per INSTALL (HL-LHC installs hundreds among 13,000)
        i = bisect.bisect_right(seq.placements, centre_order(placement), key=centre_order)
        seq.placements.insert(i, placement)
        if seq.first is not None:
            seq.first.setdefault(placement.name, placement)

    def _edit_args(self, st: A.Command) -> dict:
        out = {}
        for a in st.args:
            if a.name is None:
                continue
            if a.name in ("element", "class", "from", "by", "start") and \
                    not isinstance(a.value, float):
                out[a.name] = _name_arg(a)
            else:
                out[a.name] = a
        return out

    def _selected_names(self, seq: SeqDef, which: str) -> list[str]:
        if which != "selected":
            return [which]
        names = []
        for p in seq.placements:
            if self._is_selected(p):
                names.append(p.name)
        return names

    def _is_selected(self, p: Placement) -> bool:
        for sel in self.selected:
            cls = sel.get("class")
            if cls is not None:
                d = p.target
                chain = {getattr(d, "base", None), getattr(d, "parent", None)}
                if cls not in chain and not self._inherits(d, cls):
                    continue
            pat = sel.get("pattern")
            if pat is not None and not pat.search(p.name):
                continue
            if "range_text" in sel and p.name not in self._range_names(sel):
                continue
            return True
        return False

    def _range_names(self, sel: dict) -> set:
        """Names in ``range=a/b`` of a SELECT, in the sequence being edited."""
        seq = self.edit_seq
        key = (id(seq), len(seq.placements) if seq else 0)
        if sel.get("range_key") != key:
            text = sel["range_text"]
            a_, _, b_ = text.partition("/")
            names = [p.name for p in seq.placements] if seq is not None else []
            try:
                i, j = names.index(a_), names.index(b_ or a_)
                sel["range"] = set(names[min(i, j):max(i, j) + 1])
            except ValueError:
                self.warn(f"select range {text!r}: element not in the sequence",
                          sel.get("pos"), MadxNameError)
                sel["range"] = set()
            sel["range_key"] = key
        return sel["range"]

    def _inherits(self, d, cls: str) -> bool:
        seen = 0
        while d is not None and seen < 100:
            if getattr(d, "parent", None) == cls or getattr(d, "base", None) == cls:
                return True
            d = self.elements.get(getattr(d, "parent", None) or "")
            seen += 1
        return False

    def edit_select(self, st: A.Command) -> None:
        args = {a.name: a for a in st.args if a.name}
        flag = _name_arg(args["flag"]) if "flag" in args else None
        if flag != "seqedit":
            self.skip(st)
            return
        if "clear" in args:
            self.selected = []
            return
        sel = select_criteria(args, lambda msg: self.error(MadxError, msg, st.pos))
        sel["pos"] = st.pos
        self.selected.append(sel)

    def edit_install(self, st: A.Command) -> None:
        seq = self.edit_seq
        args = self._edit_args(st)
        name = args.get("element")
        if name is None:
            raise self.error(MadxError, "INSTALL without element=", st.pos)
        cls = args.get("class")
        if cls is not None:
            if name not in self.elements or cls != self.elements[name].parent:
                self.define_element(A.Command(name, cls, [], (), st.pos), None)
        d = self.elements.get(name)
        if d is None:
            # MAD-X warns and installs nothing.
            self.warn(f"INSTALL of undefined element {name!r} skipped (as MAD-X does)",
                      st.pos, MadxNameError)
            return
        self._absolute(seq)
        at_arg = args.get("at")
        at = self.ev.eval_position(at_arg.value, st.pos) if at_arg is not None else 0.0
        frm = args.get("from")
        if frm is not None:
            if frm == "selected":
                for sel_name in self._selected_names(seq, "selected"):
                    c = self._centre_of(seq, sel_name, st.pos) + at
                    self._insert_sorted(seq, self._abs_placement(seq, d, c, st.pos))
                return
            at += self._centre_of(seq, frm, st.pos)
        self._insert_sorted(seq, self._abs_placement(seq, d, at, st.pos))

    def _abs_placement(self, seq: SeqDef, d: ElemDef, at: float, pos) -> Placement:
        shift = {"entry": 0.5, "exit": -0.5}.get(seq.refer, 0.0)
        centre = at + shift * self.length_of(d)
        return Placement(d, centre, None, pos, False, True)

    def edit_remove(self, st: A.Command) -> None:
        seq = self.edit_seq
        args = self._edit_args(st)
        which = args.get("element")
        if which is None:
            raise self.error(MadxError, "REMOVE without element=", st.pos)
        self._absolute(seq)
        if which == "selected":
            seq.placements = [p for p in seq.placements if not self._is_selected(p)]
            seq.edited()
        else:
            # The name index answers "not there" without a pass over the placements
            # (HL-LHC removes hundreds of names from 13,000 placements).
            if seq.first_placement(which) is None:
                self.warn(f"REMOVE: no element {which!r} in {seq.name!r}", st.pos,
                          MadxNameError)
                return
            seq.placements = [p for p in seq.placements if p.target.name != which]
            seq.first.pop(which, None)

    def edit_move(self, st: A.Command) -> None:
        seq = self.edit_seq
        args = self._edit_args(st)
        which = args.get("element")
        self._absolute(seq)
        names = self._selected_names(seq, which) if which else []
        for name in names:
            idx = [i for i, p in enumerate(seq.placements) if p.name == name]
            if not idx:
                self.warn(f"MOVE: no element {name!r} in {seq.name!r}", st.pos,
                          MadxNameError)
                continue
            p = seq.placements.pop(idx[0])
            seq.edited()
            if "by" in args:
                p.at += self.ev.eval_number(args["by"].value, st.pos)
            elif "to" in args:
                to = self.ev.eval_position(args["to"].value, st.pos)
                if "from" in args:
                    to += self._centre_of(seq, args["from"], st.pos)
                shift = {"entry": 0.5, "exit": -0.5}.get(seq.refer, 0.0)
                p.at = to + shift * self.length_of(p.target)
            self._insert_sorted(seq, p)

    def edit_replace(self, st: A.Command) -> None:
        seq = self.edit_seq
        args = self._edit_args(st)
        which, by = args.get("element"), args.get("by")
        new = self.elements.get(by or "")
        if new is None:
            raise self.error(MadxNameError, f"REPLACE by undefined element {by!r}", st.pos)
        self._absolute(seq)
        for p in seq.placements:
            if p.name == which or (which == "selected" and self._is_selected(p)):
                p.target = new
        seq.edited()

    def edit_flatten(self, st: A.Command) -> None:
        seq = self.edit_seq
        if not any(p.is_sequence for p in seq.placements):
            return
        nodes = self._expander().nodes(seq)
        new = []
        for n in nodes[1:-1]:
            if isinstance(n.target, ElemDef):
                new.append(Placement(n.target, n.centre, None, n.pos, False, True))
        seq.placements = new
        seq.edited()

    def _markers_as_nodes(self, seq: SeqDef) -> None:
        """Make the ``$start``/``$end`` markers nodes of ``seq``'s list, as MAD-X's are,
        before CYCLE or REFLECT moves them (once: later edits move them as any node)."""
        if not seq.boundary_markers:
            return
        total = self.eval_length(seq)
        seq.placements = ([Placement(self._marker(seq, "start"), 0.0, None, seq.pos,
                                     False, True)]
                          + seq.placements
                          + [Placement(self._marker(seq, "end"), total, None, seq.pos,
                                       False, True)])
        seq.boundary_markers = False
        seq.edited()

    def edit_cycle(self, st: A.Command) -> None:
        seq = self.edit_seq
        args = self._edit_args(st)
        start = args.get("start")
        self._absolute(seq)
        self._markers_as_nodes(seq)
        names = [p.name for p in seq.placements]
        if start not in names:
            raise self.error(MadxNameError, f"CYCLE start={start!r} not in {seq.name!r}",
                             st.pos)
        i = names.index(start)
        total = self.eval_length(seq)
        first = seq.placements[i]
        # MAD-X's seq_cycle: positions are counted from the start element's centre (the
        # table's s from its entry), and unless the node before it is such a copy
        # already, a copy of the start element named ``<sequence><start>_p_`` is linked
        # in front of it: the last node, centred at L (for a marker, a marker at L; for
        # a thick element the ring gets it twice and is longer by its length: measured
        # in MAD-X 5.09)
        half = 0.0 if first.is_sequence else 0.5 * self.length_of(first.target)
        origin = first.at
        rotated = seq.placements[i:] + seq.placements[:i]
        for k, p in enumerate(rotated):
            p.at -= origin
            if k >= len(seq.placements) - i:
                p.at += total
        if "_p_" not in rotated[-1].name:
            mark_name = f"{seq.name}{start}_p_"
            copy = self.elements.get(mark_name)
            if copy is None:
                d = first.target
                if first.is_sequence or d.base == "marker":
                    copy = ElemDef(mark_name, "marker", None, {}, st.pos)
                else:
                    copy = ElemDef(mark_name, d.base, d.parent, dict(d.attrs), st.pos)
                self.elements[mark_name] = copy
            if half:
                self.warn(f"CYCLE start={start!r} is not a marker: MAD-X puts a copy of it, "
                          f"{mark_name!r}, at the end of {seq.name!r}, which makes the ring "
                          f"{2 * half:g} m longer (madcrab does the same; cycle on a marker "
                          "to keep the ring)", st.pos)
            rotated.append(Placement(copy, total, None, st.pos, False, True))
        seq.placements = rotated
        seq.edited()

    def edit_reflect(self, st: A.Command) -> None:
        seq = self.edit_seq
        self._absolute(seq)
        self._markers_as_nodes(seq)
        total = self.eval_length(seq)
        for p in seq.placements:
            p.at = total - p.at
        seq.placements.reverse()
        seq.edited()

    def edit_extract(self, st: A.Command) -> None:
        """EXTRACT, SEQUENCE=s, FROM=a, TO=b, NEWNAME=n (in a SEQEDIT or on its own, as
        MAD-X reads it): a new flat sequence ``n`` of the nodes of ``s`` from ``a`` to
        ``b`` (both included), centred as in ``s`` less ``a``'s centre, of length ``b``'s
        centre less ``a``'s (MAD-X 5.09: from marker to marker the parts keep their
        positions; a thick ``a`` reaches before ``s = 0``, a negative drift in MAD-X as
        here). ``s`` is left as it is."""
        args = {a.name: _name_arg(a) for a in st.args if a.name is not None}
        missing = [k for k in ("sequence", "from", "to", "newname") if not args.get(k)]
        if missing:
            raise self.error(MadxError, "EXTRACT needs SEQUENCE, FROM, TO and NEWNAME "
                             f"(missing: {', '.join(k.upper() for k in missing)})", st.pos)
        source = self.sequences.get(args["sequence"])
        if source is None:
            raise self.error(MadxNameError, f"EXTRACT: no sequence {args['sequence']!r}",
                             st.pos)
        nodes = self._expander().nodes(source)
        names = [n.target.name for n in nodes]
        for k in ("from", "to"):
            if args[k] not in names:
                raise self.error(MadxNameError, f"EXTRACT {k.upper()}={args[k]!r} is not in "
                                 f"{source.name!r}", st.pos)
        i, j = names.index(args["from"]), names.index(args["to"])
        if j < i:
            raise self.error(MadxUnsupportedError, f"EXTRACT: TO={args['to']!r} comes "
                             f"before FROM={args['from']!r} in {source.name!r} (a part "
                             "across the ring's start is not supported)", st.pos)
        origin = nodes[i].centre
        name = args["newname"]
        self.sequences[name] = SeqDef(
            name, length=nodes[j].centre - origin, refer="centre",
            placements=[Placement(n.target, n.centre - origin, None, n.pos, False, True)
                        for n in nodes[i:j + 1]],
            pos=st.pos, closed=True, all_absolute=True)
