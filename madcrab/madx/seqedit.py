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
from .sequence import Placement, SeqDef, from_base, split_occurrence


def _position_order(position: float) -> tuple[bool, float]:
    """A position's key in the order MAD-X inserts nodes, a NaN after every number, as
    NumPy sorts and searches floats."""
    return (position != position, position)


def _number_next(tags: dict, p: Placement) -> None:
    """Give ``p`` the next number of its name in ``tags`` (``(name, k) -> placement``):
    MAD-X's ``install_one`` and ``replace_one`` (``++occ_list->inform``)."""
    k = 1 + sum(1 for name, _ in tags if name == p.name)
    tags.setdefault((p.name, k), p)


class SeqEditCommands:
    """SEQEDIT and its commands (``edit_*``), mixed into the interpreter."""

    # MAD-X's SEQEDIT works on the nodes of the sequence as defined (mad_seq.c): each
    # keeps its at_value (or at_expr) and from_name, read with the sequence's REFER when
    # the sequence is expanded (get_node_pos: centre = at + refer * l / 2 + centre of
    # from), and a position, set to that centre when the SEQEDIT starts (all_node_pos).
    # The commands write at_value from positions without taking the REFER's half length
    # off: REFLECT at = L - position, MOVE BY at = position + by, CYCLE at = position -
    # position of the start; INSTALL and MOVE TO set position = at (+ from); REPLACE keeps
    # at_value and from; FLATTEN makes every at a centre and the sequence REFER=CENTRE.
    # So with REFER=ENTRY or EXIT an edited element lands half its length away from
    # where a geometric edit would put it (measured in MAD-X 5.09: REFLECT, MOVE BY,
    # CYCLE, REPLACE by a shorter element); madcrab follows MAD-X.

    def cmd_seqedit(self, st: A.Command) -> None:
        name = None
        for a in st.args:
            if a.name == "sequence":
                name = _name_arg(a)
        seq = self.sequences.get(name)
        if seq is None:
            raise self.error(MadxNameError, f"SEQEDIT of unknown sequence {name!r}", st.pos)
        if seq.unresolved_from:
            # MAD-X's seq_edit_ex computes every node's position: a FROM whose node an
            # earlier REMOVE or REPLACE took stops it ("'from' reference to unknown
            # element")
            for p in seq.placements:
                if p.frm is not None and seq.placement(p.frm) is None:
                    raise self.error(MadxNameError, f"SEQEDIT of {seq.name!r}: {p.name!r} "
                                     f"is placed from={p.frm!r}, which an earlier edit "
                                     "removed or replaced (MAD-X stops: 'from' reference "
                                     "to unknown element)", st.pos)
            seq.unresolved_from = False
        self.edit_seq = seq
        seq.epoch += 1   # every position as MAD-X's seq_edit_ex computes it, on demand
        seq.occurrences, seq.installed, seq.reordered = None, [], False

    def edit_endedit(self, st: A.Command) -> None:
        seq = self.edit_seq
        if seq is not None:
            # MAD-X numbers the nodes again in the list's order here, but its index of
            # node names keeps the old names' order: names whose numbers changed are not
            # found reliably by later SEQEDITs (see _node)
            changed = {p.name for p in seq.installed}
            if seq.reordered:
                counts: dict[str, int] = {}
                for p in seq.placements:
                    counts[p.name] = counts.get(p.name, 0) + 1
                changed |= {name for name, n in counts.items() if n > 1}
            seq.renumbered |= changed
        self.edit_seq = None

    def _position(self, seq: SeqDef, p: Placement) -> float:
        """MAD-X's ``node->position`` of ``p`` in the current SEQEDIT: what a command of
        it set, else the centre (``all_node_pos``: ``get_node_pos``, plus the sequence's
        length when negative)."""
        if p.epoch != seq.epoch:
            c = self._expander().centre_of(seq, p)
            if c < 0.0:
                c += self.eval_length(seq)
            p.position, p.epoch = c, seq.epoch
        return p.position

    def _keep_positions(self, seq: SeqDef, changed: list[Placement] | None = None) -> None:
        """Fix the positions a command is about to invalidate: before ``changed`` nodes
        get a new ``at``, element or place in the list, their own and those of the
        placements ``from`` anything (which ``get_node_pos`` would read through them),
        as MAD-X computed them all when the SEQEDIT started; every one with
        ``changed=None``."""
        if changed is None:
            todo = seq.placements
        else:
            todo = list(changed)
            names = seq.referenced_from()
            if names and any(p.name in names for p in changed):
                todo += [p for p in seq.placements if p.frm is not None]
        for p in todo:
            if p.epoch != seq.epoch:
                try:
                    self._position(seq, p)
                except MadxNameError:   # placed from a removed node: MAD-X stops at USE
                    pass

    def _note_from_targets(self, seq: SeqDef, taken: list[Placement]) -> None:
        """REMOVE and REPLACE take nodes by name: one some placement is FROM may leave
        that FROM without its node (checked when the next SEQEDIT starts)."""
        names = seq.referenced_from()
        if any(p.name in names for p in taken):
            seq.unresolved_from = True

    def _set_position(self, seq: SeqDef, p: Placement, at: float) -> None:
        """A command's new ``at_value`` and ``position`` (MAD-X: ``install_one``)."""
        p.at, p.frm, p.absolute = at, None, False
        p.position, p.epoch = at, seq.epoch

    def _occurrences(self, seq: SeqDef) -> dict:
        """``(name, k) -> placement``: MAD-X's node names ``name:k`` in this SEQEDIT,
        numbered in the list's order when it started (``resequence_nodes``), an
        installed node the next number of its name (``install_one``). Made when first
        needed, before a command reorders the list."""
        if seq.occurrences is None:
            new = {id(p) for p in seq.installed}
            counts: dict[str, int] = {}
            tags = {}
            for p in seq.placements:
                if id(p) not in new:
                    k = counts[p.name] = counts.get(p.name, 0) + 1
                    tags[(p.name, k)] = p
            for p in seq.installed:
                k = counts[p.name] = counts.get(p.name, 0) + 1
                tags.setdefault((p.name, k), p)
            seq.occurrences = tags
        return seq.occurrences

    def _reordering(self, seq: SeqDef) -> None:
        """A command is about to change the list's order: the node names first."""
        self._occurrences(seq)
        seq.reordered = True

    def _node(self, seq: SeqDef, ref: str, command: str, pos) -> Placement | None:
        """The node ``ref`` names (``name`` is ``name[1]``, MAD-X's ``square_to_colon``)
        in this SEQEDIT; None, with MAD-X's warning ("ignored because of unknown
        element"), when there is none."""
        name, k = split_occurrence(ref)
        if name in seq.renumbered and seq.placement(f"{name}[2]") is not None:
            self.warn(f"{command} {ref!r}: an earlier SEQEDIT of {seq.name!r} numbered the "
                      f"nodes {name!r} again, and MAD-X 5.09 then finds another node or "
                      "none (its index of node names keeps their old order); madcrab "
                      "takes the one with this number in the list now", pos, MadxNameError)
        if k == 1 and not seq.reordered and all(q.name != name for q in seq.installed):
            p = seq.first_placement(name)   # the list as the SEQEDIT found it
        else:
            p = self._occurrences(seq).get((name, k))
        if p is None:
            self.warn(f"{command}: no element {ref!r} in sequence {seq.name!r}, ignored "
                      "(as MAD-X does)", pos, MadxNameError)
        return p

    def _insert_by_position(self, seq: SeqDef, placement: Placement) -> None:
        """Link ``placement`` in by its position, after the nodes at or before it
        (measured in MAD-X 5.09: an INSTALL at the position of a marker lands after
        it), never in front of the first node or after the last one when the
        ``$start``/``$end`` markers are nodes (MAD-X's ``insert_elem``). A bisection
        (the positions are in order), without a pass over the placements per INSTALL
        (HL-LHC installs hundreds among 13,000)."""
        pl = seq.placements
        lo, hi = 0, len(pl)
        if not seq.boundary_markers and pl:
            lo, hi = 1, len(pl) - 1
        key = _position_order(placement.position)
        i = bisect.bisect_right(pl, key, lo, max(lo, hi),
                                key=lambda q: _position_order(self._position(seq, q)))
        pl.insert(i, placement)
        if seq.first is not None:   # the first of its name: the list is in position order
            first = seq.first.get(placement.name)
            if first is None or _position_order(placement.position) < _position_order(
                    self._position(seq, first)):
                seq.first[placement.name] = placement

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
        """INSTALL, ELEMENT=e, [CLASS=c,] AT=a [, FROM=f]: a node whose ``at`` is ``a``
        (from ``f``: kept, the node moves with it as MAD-X's does), at position
        ``a + centre(f)``; FROM=SELECTED: one per selected node."""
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
        at_arg = args.get("at")
        at = self.ev.eval_position(at_arg.value, st.pos) if at_arg is not None else 0.0
        frm = args.get("from")
        expander = self._expander()
        if frm == "selected":
            # MAD-X names each from node by its occurrence; here its centre now
            for q in [q for q in seq.placements if self._is_selected(q)]:
                new = Placement(d, 0.0, None, st.pos)
                self._set_position(seq, new, at + expander.centre_of(seq, q))
                self._install(seq, new)
            return
        new = Placement(d, 0.0, None, st.pos)
        self._set_position(seq, new, at)
        if frm is not None:
            ref = self._node(seq, frm, "INSTALL from", st.pos)
            if ref is None:
                return
            new.frm = frm
            new.position = at + expander.centre_of(seq, ref)
            seq.referenced_from().add(from_base(frm))
        self._install(seq, new)

    def _install(self, seq: SeqDef, new: Placement) -> None:
        """Link a new node in, with the next number of its name."""
        self._insert_by_position(seq, new)
        seq.installed.append(new)
        if seq.occurrences is not None:
            _number_next(seq.occurrences, new)

    def _targets(self, seq: SeqDef, which: str, command: str, pos) -> list[Placement]:
        """The nodes ELEMENT= names: every selected one for SELECTED, else the one node
        ``which`` names (``name`` its first, ``name[k]`` its k-th: MAD-X edits one)."""
        if which == "selected":
            return [p for p in seq.placements if self._is_selected(p)]
        p = self._node(seq, which, command, pos)
        return [] if p is None else [p]

    def edit_remove(self, st: A.Command) -> None:
        seq = self.edit_seq
        args = self._edit_args(st)
        which = args.get("element")
        if which is None:
            raise self.error(MadxError, "REMOVE without element=", st.pos)
        targets = self._targets(seq, which, "REMOVE", st.pos)
        self._keep_positions(seq, targets)
        self._note_from_targets(seq, targets)
        gone = {id(p) for p in targets}
        if gone and seq.occurrences is not None:
            seq.occurrences = {t: p for t, p in seq.occurrences.items() if id(p) not in gone}
        if len(targets) == 1:
            self._unlink(seq, targets[0])
        elif gone:
            seq.placements = [p for p in seq.placements if id(p) not in gone]
            seq.edited()

    def _unlink(self, seq: SeqDef, p: Placement) -> None:
        """Take one node out of the list, keeping the index of first names (HL-LHC
        removes hundreds of nodes among 13,000 by name)."""
        pl = seq.placements
        i = pl.index(p)   # identity (Placement compares so)
        del pl[i]
        if seq.first is not None and seq.first.get(p.name) is p:
            following = next((q for q in pl[i:] if q.name == p.name), None)
            if following is None:
                del seq.first[p.name]
            else:
                seq.first[p.name] = following

    def edit_move(self, st: A.Command) -> None:
        """MOVE, ELEMENT=e, BY=b: ``at = position + b``; MOVE, ELEMENT=e, TO=t [, FROM=f]:
        ``at = t + centre(f)`` (MAD-X's seq_move: the node is installed again there,
        without its FROM)."""
        seq = self.edit_seq
        args = self._edit_args(st)
        which = args.get("element")
        if not which:
            return
        targets = self._targets(seq, which, "MOVE", st.pos)
        self._keep_positions(seq, targets)
        if targets:
            self._reordering(seq)
        for p in targets:
            if "by" in args:
                at = self._position(seq, p) + self.ev.eval_number(args["by"].value, st.pos)
            elif "to" in args and which != "selected":
                at = self.ev.eval_position(args["to"].value, st.pos)
                if "from" in args:
                    ref = self._node(seq, args["from"], "MOVE from", st.pos)
                    if ref is None:
                        return
                    at += self._expander().centre_of(seq, ref)
            else:
                self.warn("MOVE without BY (or TO for one element) ignored (as MAD-X "
                          "does)", st.pos, MadxError)
                return
            self._unlink(seq, p)
            self._set_position(seq, p, at)
            self._insert_by_position(seq, p)

    def edit_replace(self, st: A.Command) -> None:
        """REPLACE, ELEMENT=e, BY=n: the node keeps its ``at`` and ``from`` (with REFER
        ENTRY or EXIT the new element's half length then moves its centre)."""
        seq = self.edit_seq
        args = self._edit_args(st)
        which, by = args.get("element"), args.get("by")
        new = self.elements.get(by or "")
        if new is None:
            raise self.error(MadxNameError, f"REPLACE by undefined element {by!r}", st.pos)
        targets = self._targets(seq, which or "", "REPLACE", st.pos)
        self._keep_positions(seq, targets)
        self._note_from_targets(seq, targets)
        for p in targets:
            p.target = new
            if seq.occurrences is not None:   # replace_one: the node's new name
                seq.occurrences = {t: q for t, q in seq.occurrences.items() if q is not p}
                _number_next(seq.occurrences, p)
        seq.edited()

    def edit_flatten(self, st: A.Command) -> None:
        """FLATTEN: the nodes of nested sequences in line, every ``at`` the node's centre
        and the sequence REFER=CENTRE, also when nothing is nested (MAD-X's
        seq_flatten: ``ref_flag = 0``; an INSTALL after it places centres)."""
        seq = self.edit_seq
        nodes = self._expander().nodes(seq)
        total = self.eval_length(seq)
        inner = nodes if not seq.boundary_markers else nodes[1:-1]
        new = []
        for n in inner:
            if isinstance(n.target, ElemDef):
                c = n.centre + total if n.centre < 0.0 else n.centre
                p = Placement(n.target, c, None, n.pos, False, False, c, seq.epoch)
                new.append(p)
        seq.placements = new
        seq.refer = "centre"
        seq.occurrences, seq.installed, seq.reordered = None, [], False   # new nodes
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
        """CYCLE, START=s: MAD-X's seq_cycle. A copy of ``s`` named
        ``<sequence><s>_p_`` is linked in front of it (unless the node before it is such
        a copy), the list starts at ``s``, and every node without FROM gets
        ``at = position - position(s)`` (plus the length where that is negative, or zero
        after a positive one: ``set_new_position``), the copy ``at = L``."""
        seq = self.edit_seq
        args = self._edit_args(st)
        start = args.get("start")
        first = self._node(seq, start or "", "CYCLE start", st.pos)
        if first is None:
            return
        self._reordering(seq)
        self._markers_as_nodes(seq)
        self._keep_positions(seq)
        pl = seq.placements
        i = next(k for k, p in enumerate(pl) if p is first)
        total = self.eval_length(seq)
        if "_p_" not in pl[i - 1].name:
            mark_name = f"{seq.name}{first.name}_p_"
            copy = self.elements.get(mark_name)
            if copy is None:
                d = first.target
                if first.is_sequence or d.base == "marker":
                    copy = ElemDef(mark_name, "marker", None, {}, st.pos)
                else:
                    copy = ElemDef(mark_name, d.base, d.parent, dict(d.attrs), st.pos)
                self.elements[mark_name] = copy
            if not first.is_sequence and self.length_of(first.target):
                self.warn(f"CYCLE start={start!r} is not a marker: MAD-X puts a copy of "
                          f"it, {mark_name!r}, at the end of {seq.name!r}, which makes the "
                          f"ring {self.length_of(first.target):g} m longer (madcrab does "
                          "the same; cycle on a marker to keep the ring)", st.pos)
            clone = Placement(copy, first.at, first.frm, st.pos, False, first.absolute,
                              first.position, first.epoch)
            pl.insert(i, clone)
            i += 1
        rotated = pl[i:] + pl[:i]
        zero = first.position
        after_positive = False
        for p in rotated:
            if p.frm is None:
                c = p.position - zero
                if c < 0.0 or (after_positive and c == 0.0):
                    c += total
                if c > 0.0:
                    after_positive = True
                p.at, p.absolute, p.position = c, False, c
        end = rotated[-1]
        end.at, end.absolute, end.position = total, False, total
        seq.placements = rotated
        seq.epoch += 1   # all_node_pos: every position its centre again
        seq.edited()

    def edit_reflect(self, st: A.Command) -> None:
        """REFLECT: the list reversed, every node's ``at = L - position``, FROM dropped
        (MAD-X's seq_reflect)."""
        seq = self.edit_seq
        self._reordering(seq)
        self._markers_as_nodes(seq)
        self._keep_positions(seq)
        total = self.eval_length(seq)
        for p in seq.placements:
            self._set_position(seq, p, total - p.position)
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
            pos=st.pos, closed=True)
