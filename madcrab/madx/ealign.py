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

import math
import warnings

import numpy as np

from ..errors import MadcrabWarning, MadxError, MadxNameError, MadxUnsupportedError
from . import ast as A
from ._session import select_criteria
from .evaluator import Deferred
from .sequence import range_nodes

#: EALIGN's attributes in MAD-X's order (``att`` of error_ealign): the first six move
#: the element; the monitor and aperture ones do not enter the optics
EALIGN_ATTRIBUTES = ("dx", "dy", "ds", "dphi", "dtheta", "dpsi", "mrex", "mrey", "mredx",
                     "mredy", "arex", "arey", "mscalx", "mscaly")

#: EFCOMP's scalar attributes in MAD-X's order (``atts`` of error_efcomp), evaluated for
#: every selected magnet before its coefficients
EFCOMP_SCALARS = ("order", "radius", "hyster", "rfm_freq", "rfm_harmon", "rfm_lag")
#: EFCOMP's coefficient arrays in MAD-X's order (``attv``; ``hcoeffn``, ``hcoeffs`` come
#: between the scalars and these)
EFCOMP_ARRAYS = ("dkn", "dks", "dknr", "dksr", "dpn", "dps")
EFCOMP_ATTRIBUTES = (*EFCOMP_SCALARS, "hcoeffn", "hcoeffs", *EFCOMP_ARRAYS)
#: the orders MAD-X keeps per node (FIELD_MAX / 2)
FIELD_ORDERS = 21
#: the MAD-X classes whose definition has ``magnet = 1``: EFCOMP gives errors to these
#: only (measured in MAD-X 5.09: drifts, markers, monitors, RF cavities, crab cavities,
#: separators, collimators, instruments, placeholders get none)
MAGNETS = frozenset({"quadrupole", "sbend", "rbend", "sextupole", "octupole", "multipole",
                     "hkicker", "vkicker", "kicker", "tkicker", "solenoid", "rfmultipole"})


class ErrorCommands:
    """SELECT, FLAG=ERROR and EALIGN (see the module docstring)."""

    def _errors_reset(self) -> None:
        #: the ERROR selections (dicts of class, pattern, range, full)
        self.error_select: list[dict] = []
        #: ``(sequence, its nodes' elements, their definitions, {node: six
        #: misalignments}, {node: field errors (2, FIELD_ORDERS)})`` of the last USE, the
        #: nodes as the first EALIGN or EFCOMP expanded them
        self.node_errors: tuple[str, list, list, dict[int, np.ndarray],
                                dict[int, np.ndarray]] | None = None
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

    def _error_nodes(self, command: str, st: A.Command, known: tuple[str, ...]):
        """``(node state, arguments by name)`` of error command ``command``: the USEd
        sequence's node state (:attr:`node_errors`), expanded at the first error
        command, and the command's named arguments of ``known`` (its keywords are
        MAD-X's check before, :meth:`~madcrab.madx.interpreter.Interpreter.check_keywords`);
        None (warned) when no sequence is USEd."""
        if self.used is None:
            self.warn(f"{command}, but no sequence is USEd: ignored (as MAD-X does)",
                      st.pos, MadxNameError)
            return None
        if self.node_errors is None or self.node_errors[0] != self.used:
            saved = self._drift_count   # the lattice's own drifts keep their names
            try:
                elements, defs = self.expand(self.used)
            finally:
                self._drift_count = saved
            self.node_errors = (self.used, elements, defs, {}, {})
        args = {a.name: a for a in st.args if a.name in known}
        return self.node_errors, args

    def cmd_ealign(self, st: A.Command) -> None:
        """EALIGN: misalign the selected nodes of the USEd sequence."""
        got = self._error_nodes("EALIGN", st, EALIGN_ATTRIBUTES)
        if got is None:
            return
        (_, elements, defs, errors, _), args = got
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

    def cmd_efcomp(self, st: A.Command) -> None:
        """EFCOMP: field errors of the selected magnets of the USEd sequence (MAD-X's
        error_efcomp).

        For each selected node whose class is a magnet (:data:`MAGNETS`), in the order of
        the sequence: the scalars (:data:`EFCOMP_SCALARS`) and the arrays
        (:data:`EFCOMP_ARRAYS`, in that order whatever the order written) are evaluated,
        the deferred ones (``:=``) again for this node; then order ``j`` of the node gets

        - ``DKN[j]``, ``DKS[j]``: the absolute integrated errors (1/m^j);
        - ``DKNR[j]``, ``DKSR[j]``: relative to the main field at the radius,
          ``DKNR[j] ref radius^(order - j) j! / order!`` with ``ref`` the node's
          integrated main strength: ``k1 l`` (QUADRUPOLE), ``k2 l``, ``k3 l``, ``k0 l``
          or ``angle`` (SBEND, RBEND, whatever ``order``), ``knl[order]`` of a MULTIPOLE
          (``ksl[order]`` when ``radius < 0``; 0 with ``order < 0``), 0 for the others;
          ``|radius|`` must be at least 1e-6 m.

        Each given component replaces the node's (the others are kept), or adds to it
        after ``EOPTION, ADD``. HYSTER (with HCOEFFN, HCOEFFS) adds its correction to the
        relative errors; the RF phases DPN, DPS and RFM_* are read and not applied
        (warned)."""
        got = self._error_nodes("EFCOMP", st, EFCOMP_ATTRIBUTES)
        if got is None:
            return
        (_, elements, defs, _, errors), args = got
        for name in ("dpn", "dps", "rfm_freq", "rfm_harmon", "rfm_lag"):
            if name in args:
                self.warn(f"EFCOMP: {name.upper()} (RF multipole phases) is not applied by "
                          "madcrab", st.pos, MadxUnsupportedError)

        # '=' values are taken now (once, in the order written), ':=' ones for every node
        fixed = {k: self.ev.eval(a.value) for k, a in args.items()
                 if k in EFCOMP_ATTRIBUTES and not a.deferred
                 and not isinstance(a.value, (bool, str))}

        def value(k: str):
            a = args.get(k)
            if a is None or isinstance(a.value, (bool, str)):
                return None
            return self.ev.eval(a.value) if a.deferred else fixed[k]

        def numbers(k: str, v) -> list[float]:
            v = v if isinstance(v, list) else [v]
            try:
                return [float(x) for x in v]
            except (TypeError, ValueError):
                raise self.error(MadxError, f"EFCOMP, {k.upper()}: expected numbers, got "
                                 f"{v!r}", st.pos) from None

        for i in self._error_selected(elements, defs):
            e = elements[i]
            if getattr(e, "madx_keyword", e.keyword) not in MAGNETS:
                continue
            scalars = {k: value(k) for k in EFCOMP_SCALARS}
            order = int(float(scalars["order"] or 0.0)) if "order" in args else -1
            radius = float(scalars["radius"] or 0.0)
            hyster = int(float(scalars["hyster"] or 0.0))
            hco = {k: numbers(k, value(k) or []) for k in ("hcoeffn", "hcoeffs")}
            arrays = {k: numbers(k, value(k)) for k in EFCOMP_ARRAYS if k in args}
            node = errors.get(i)
            if node is None:
                node = errors[i] = np.zeros((2, FIELD_ORDERS))
            for k, coeffs in arrays.items():
                if k in ("dpn", "dps"):
                    continue
                plane = 0 if k in ("dkn", "dknr") else 1
                if len(coeffs) > FIELD_ORDERS:
                    self.warn(f"EFCOMP, {k.upper()}: {len(coeffs)} orders, MAD-X keeps "
                              f"{FIELD_ORDERS}: the rest ignored", st.pos, MadxError)
                    coeffs = coeffs[:FIELD_ORDERS]
                if k in ("dknr", "dksr"):
                    if abs(radius) < 1e-6:
                        raise self.error(MadxError, "EFCOMP: relative field errors "
                                         f"({k.upper()}) need RADIUS (got {radius} m)",
                                         st.pos)
                    ref, ref_abs = self._efcomp_reference(e, defs[i], order, radius)
                    rr = abs(radius)
                    cor = hco["hcoeffn" if plane == 0 else "hcoeffs"]
                    coeffs = [
                        (c + (_hysteresis(cor, j, ref_abs) if hyster == 1 else 0.0)) * ref
                        * rr ** (order - j) * math.factorial(j) / _factorial(order)
                        for j, c in enumerate(coeffs)]
                for j, c in enumerate(coeffs):
                    node[plane, j] = node[plane, j] + c if self.error_add else c

    def _efcomp_reference(self, e, d, order: int, radius: float) -> tuple[float, float]:
        """``(ref_str, ref_strn)`` of MAD-X's error_efcomp for node element ``e``: its
        integrated main strength and the absolute value of the main gradient, with the
        element's values of now (its definition evaluated again)."""
        if d is not None:
            saved = d.obj
            try:
                e = self.build(d)
            finally:
                d.obj = saved
        kw = e.keyword
        length = float(e.length)
        if kw == "multipole":
            if order < 0 or radius == 0.0:
                return 0.0, 0.0
            v = list(e.knl if radius > 0 else e.ksl)
            ref = float(v[order]) if order < len(v) else 0.0
            return ref, abs(ref)
        if kw in ("sbend", "rbend"):
            k0 = float(e.k0)
            if k0 == 0.0:
                k0 = float(e.angle) / length if length else 0.0
            return k0 * length, abs(k0)
        j = {"quadrupole": 1, "sextupole": 2, "octupole": 3}.get(kw)
        if j is None:
            return 0.0, 0.0
        k = float(getattr(e, f"k{j}"))
        return k * length, abs(k)

    def _error_selected(self, elements: list, defs: list) -> list[int]:
        """The node indices that the ERROR selections pass (MAD-X get_select_ex_ranges,
        pass_select), in order; never the last node (the ``$end`` marker)."""
        n = len(elements) - 1
        chosen: set[int] = set()
        for sel in self.error_select:
            if sel.get("full"):
                return list(range(n))
            for i in (self._error_range(sel, elements, defs) if "range_text" in sel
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

    def _error_range(self, sel: dict, elements: list, defs: list) -> list[int]:
        """The node indices of ``range=a/b`` (:func:`~madcrab.madx.sequence.range_nodes`,
        MAD-X's rule), with a warning and none when a name is not in the sequence."""
        nodes = range_nodes(sel["range_text"], [e.name for e in elements],
                            [d is None for d in defs])
        if nodes is None:
            self.warn(f"select range {sel['range_text']!r}: a name is not in the sequence",
                      sel.get("pos"), MadxNameError)
            return []
        return nodes

    def lattice_align_errors(self, name: str, elements: list) -> np.ndarray | None:
        """The EALIGN errors of the lattice of sequence ``name`` (its ``elements``), as
        :attr:`~madcrab.lattice.Lattice.align_errors`, or None."""
        if self.node_errors is None or self.node_errors[0] != name or not self.node_errors[3]:
            return None
        _, nodes, _, errors, _ = self.node_errors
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

    def lattice_field_errors(self, name: str, elements: list) -> np.ndarray | None:
        """The EFCOMP errors of the lattice of sequence ``name`` (its ``elements``), as
        :attr:`~madcrab.lattice.Lattice.field_errors` ``(n, 2, m)``, or None."""
        if self.node_errors is None or self.node_errors[0] != name:
            return None
        _, nodes, _, _, errors = self.node_errors
        errors = {i: v for i, v in errors.items() if np.any(v)}
        if not errors:
            return None
        if [e.name for e in nodes] != [e.name for e in elements]:
            self.warn(f"the EFCOMP errors of {name!r} were assigned to {len(nodes)} nodes "
                      f"that are not this lattice's {len(elements)} (an edit or a "
                      "change of positions after EFCOMP): not applied", None, MadxError)
            return None
        top = max(int(np.flatnonzero(np.any(v != 0.0, axis=0)).max()) for v in errors.values())
        out = np.zeros((len(elements), 2, top + 1))
        for i, v in errors.items():
            out[i] = v[:, :top + 1]
        self._warn_field_errors(elements, out)
        return out

    def _warn_field_errors(self, elements: list, errors: np.ndarray) -> None:
        """Warn (once per family) about the field errors MAD-X's TWISS ignores and those
        madcrab does not apply."""
        from ..elements.field_errors import ignored_orders

        told: set[str] = set()
        for i in np.flatnonzero(np.any(errors != 0.0, axis=(1, 2))).tolist():
            e = elements[i]
            family = getattr(e, "madx_keyword", e.keyword)
            if family in told:
                continue
            ignored = ignored_orders(e, errors[i])
            if ignored is None:
                told.add(family)
                self.warn(f"EFCOMP: field errors on {e.name!r} ({family.upper()}) are not "
                          "applied by madcrab", None, MadxUnsupportedError)
            elif ignored[0] or ignored[1]:
                told.add(family)   # MAD-X's own rule: a note, not an error in strict mode
                warnings.warn(MadcrabWarning(
                    f"EFCOMP: on {e.name!r} ({family.upper()}) the field errors of normal "
                    f"orders {ignored[0]} and skew orders {ignored[1]} are ignored, as "
                    "MAD-X's TWISS ignores them on this family"), stacklevel=4)


def _factorial(n: int) -> float:
    """MAD-X's ``fact``: ``n!``, and -1 for ``n < 0``."""
    return -1.0 if n < 0 else float(math.factorial(n))


def _hysteresis(coeffs: list[float], j: int, strength: float) -> float:
    """HYSTER's correction of order ``j``: ``c0 + c1 s + c2 s^2 + c3 s^3`` with the four
    coefficients ``HCOEFF[4 j : 4 j + 4]`` and ``s`` the main gradient's size."""
    c = (list(coeffs[4 * j:4 * j + 4]) + [0.0] * 4)[:4]
    return c[0] + c[1] * strength + c[2] * strength ** 2 + c[3] * strength ** 3
