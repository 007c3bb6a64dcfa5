"""SELECT, FLAG=ERROR and EALIGN (misalignments), as MAD-X 5.09 assigns them
(mad_select.c, mad_elemerr.c): the commands of
:class:`~madcrab.madx.interpreter.Interpreter`, as a mixin.

- EALIGN acts on the nodes of the USEd sequence, expanded as it is then, that the ERROR
  selections pass (one SELECT: its RANGE, CLASS and PATTERN all; several: any; ``FULL``:
  every node; the class and the pattern are matched against the element's name; the
  sequence's ``$end`` marker is never reached). ``SELECT, FLAG=ERROR, CLEAR`` forgets
  the selections, not the errors.
- Each selected node gets the six misalignments ``dx dy ds dphi dtheta dpsi``, replacing
  what it had, or added to it after ``EOPTION, ADD``. A deferred value (``dx :=
  1e-4*gauss()``) is evaluated again for every node, in that order of the attributes
  and of the nodes, so MAD-X's random numbers are drawn as MAD-X draws them.
- A new USE discards every error (MAD-X expands the sequence again without them).

The errors are kept per node of that expansion; the lattice built from the same
sequence gets them as :attr:`~madcrab.lattice.Lattice.align_errors`.
"""

from __future__ import annotations

import re

import numpy as np

from ..errors import MadxError, MadxNameError, MadxUnsupportedError
from . import ast as A
from ._session import select_criteria
from .evaluator import Deferred

#: EALIGN's attributes in MAD-X's order (``att`` of error_ealign): the first six move
#: the element; the monitor and aperture ones do not enter the optics
EALIGN_ATTRIBUTES = ("dx", "dy", "ds", "dphi", "dtheta", "dpsi", "mrex", "mrey", "mredx",
                     "mredy", "arex", "arey", "mscalx", "mscaly")


class ErrorCommands:
    """SELECT, FLAG=ERROR and EALIGN (see the module docstring)."""

    def _errors_reset(self) -> None:
        #: the ERROR selections (dicts of class, pattern, range, full)
        self.error_select: list[dict] = []
        #: ``(sequence, its nodes' elements, their definitions, {node: six
        #: misalignments})`` of the last USE, the nodes as the first EALIGN expanded them
        self.node_errors: tuple[str, list, list, dict[int, np.ndarray]] | None = None
        self.error_add = False
        self._error_add_seen = False
        self._warned_monitor_errors = False

    def error_select_cmd(self, st: A.Command) -> None:
        """SELECT, FLAG=ERROR (MAD-X store_select)."""
        args = {a.name: a for a in st.args if a.name}
        if "clear" in args and args["clear"].value is not False:
            self.error_select = []
            return
        sel = select_criteria(args, lambda msg: self.error(MadxError, msg, st.pos))
        sel["pos"] = st.pos
        if "full" in args and args["full"].value is not False:
            sel["full"] = True
        self.error_select.append(sel)

    def cmd_ealign(self, st: A.Command) -> None:
        """EALIGN: misalign the selected nodes of the USEd sequence."""
        if self.used is None:
            self.warn("EALIGN, but no sequence is USEd: ignored (as MAD-X does)", st.pos,
                      MadxNameError)
            return
        if self.node_errors is None or self.node_errors[0] != self.used:
            saved = self._drift_count   # the lattice's own drifts keep their names
            try:
                elements, defs = self.expand(self.used)
            finally:
                self._drift_count = saved
            self.node_errors = (self.used, elements, defs, {})
        _, elements, defs, errors = self.node_errors
        args = {a.name: a for a in st.args if a.name}
        for name in args:
            if name not in EALIGN_ATTRIBUTES:
                self.warn(f"EALIGN: unknown attribute {name!r} ignored", st.pos, MadxError)
        # '=' values are taken now (once), ':=' ones for every node (MAD-X's order)
        fixed = {k: self.ev.eval_number(a.value, a.pos or st.pos)
                 for k, a in args.items() if k in EALIGN_ATTRIBUTES and not a.deferred
                 and not isinstance(a.value, (bool, str))}
        deferred = {k: Deferred(a.value, a.pos or st.pos) for k, a in args.items()
                    if k in EALIGN_ATTRIBUTES and a.deferred}
        for i in self._error_selected(elements, defs):
            values = np.zeros(len(EALIGN_ATTRIBUTES))
            for j, k in enumerate(EALIGN_ATTRIBUTES):
                if k in deferred:
                    values[j] = self.ev.eval_number(deferred[k].expr, deferred[k].pos)
                else:
                    values[j] = fixed.get(k, 0.0)
            if np.any(values[6:]) and not self._warned_monitor_errors:
                self._warned_monitor_errors = True
                self.warn("EALIGN's monitor and aperture errors (MREX ... MSCALY) do not "
                          "enter madcrab's optics or tracking; kept only as given",
                          st.pos, MadxUnsupportedError)
            old = errors.get(i)
            errors[i] = values[:6] + old if (self.error_add and old is not None) \
                else values[:6]

    def _error_selected(self, elements: list, defs: list) -> list[int]:
        """The node indices that the ERROR selections pass (MAD-X get_select_ex_ranges,
        pass_select), in order; never the last node (the ``$end`` marker)."""
        n = len(elements) - 1
        chosen: set[int] = set()
        for sel in self.error_select:
            if sel.get("full"):
                return list(range(n))
            for i in (self._error_range(sel, elements) if "range_text" in sel
                      else range(n)):
                if i >= n:
                    continue
                d = defs[i]
                cls = sel.get("class")
                if cls is not None and not self._error_class(d, cls):
                    continue
                pat = sel.get("pattern")
                if pat is not None and not pat.search(elements[i].name):
                    continue
                chosen.add(i)
        return sorted(chosen)

    def _error_class(self, d, cls: str) -> bool:
        """MAD-X's belongs_to_class for a node's element."""
        if d is None:   # an implicit drift
            return cls == "drift"
        if d.name == cls or getattr(d, "base", None) == cls or getattr(d, "parent", None) == cls:
            return True
        return self._inherits(d, cls)

    def _error_range(self, sel: dict, elements: list) -> list[int]:
        """The node indices of ``range=a/b`` (``#s``, ``#e``, ``name[k]`` the k-th
        occurrence of ``name``): from ``a`` on to ``b``, past the end and on from the
        start when ``b`` comes first (MAD-X's node list is a ring: measured)."""
        names = [e.name for e in elements]

        def find(text: str) -> int:
            text = text.strip()
            if text in ("#s", ""):
                return 0
            if text == "#e":
                return len(names) - 1
            m = re.fullmatch(r"(.+?)\[(\d+)\]", text)
            name, k = (m.group(1), int(m.group(2))) if m else (text, 1)
            seen = 0
            for i, nm in enumerate(names):
                if nm == name:
                    seen += 1
                    if seen == k:
                        return i
            self.warn(f"select range {sel['range_text']!r}: no {text!r} in the sequence",
                      sel.get("pos"), MadxNameError)
            return -1
        a, _, b = sel["range_text"].partition("/")
        i, j = find(a), find(b or a)
        if i < 0 or j < 0:
            return []
        if i <= j:
            return list(range(i, j + 1))
        return list(range(i, len(names))) + list(range(j + 1))

    def lattice_align_errors(self, name: str, elements: list) -> np.ndarray | None:
        """The EALIGN errors of the lattice of sequence ``name`` (its ``elements``), as
        :attr:`~madcrab.lattice.Lattice.align_errors`, or None."""
        if self.node_errors is None or self.node_errors[0] != name or not self.node_errors[3]:
            return None
        _, nodes, _, errors = self.node_errors
        names = [e.name for e in nodes]
        if names != [e.name for e in elements]:
            self.warn(f"the EALIGN errors of {name!r} were assigned to {len(names)} nodes "
                      f"that are not this lattice's {len(elements)} (an edit or a "
                      "change of positions after EALIGN): not applied", None, MadxError)
            return None
        out = np.zeros((len(elements), 6))
        for i, v in errors.items():
            out[i] = v
        return out
