"""Live variables of a built lattice: ``Lattice.vars`` (:class:`VarsMapping`) re-evaluates
the deferred expressions that read a changed variable and rebuilds what they reach."""

from __future__ import annotations

import warnings
from collections.abc import MutableMapping
from typing import TYPE_CHECKING

from ..errors import (
    MadxError,
    MadxSyntaxError,
    MadxWarning,
)
from ..lattice import Lattice
from . import ast as A
from ._session import weak_reference
from .evaluator import Deferred, free_names

if TYPE_CHECKING:  # pragma: no cover
    from .interpreter import Interpreter


def set_rf_circumference(lat: Lattice) -> None:
    """Give every RF element the ring length, so that ``harmon`` becomes a frequency.

    MAD-X (``adjust_beam``/``adjust_rfc``, at each TWISS) sets ``freq0 = beta0 c / L``
    with ``L`` the sequence length and ``freq = harmon freq0`` on every RFCAVITY with
    ``harmon > 0``; the element computes the frequency from its ``circumference`` and the
    beam it is given, so a change of the beam needs nothing here.
    """
    circ = lat.sequence_length
    if circ is None:
        return
    circ = float(circ)
    for e in lat.elements:
        if hasattr(type(e), "circumference") and e.circumference != circ:
            e.circumference = circ  # part of the element's map-cache key


class LatticeState:
    """What a Lattice needs to re-evaluate itself when a variable changes.

    The lattice holds its state (``Lattice.vars``, its rebuild and MAD-X text); the
    state refers back to it weakly, so that a dropped lattice is freed when it is
    dropped (with its session: the interpreter, its definitions and expressions),
    not by a pass of the cycle collector over every object of the process. Pickles and
    copies carry the lattice with its state.
    """

    def __init__(self, interp: Interpreter, lat: Lattice, name: str, defs: list,
                 use_range: tuple | None = None):
        self.interp = interp
        self._lat = weak_reference(lat)
        self.name = name
        #: the USE's ``range=`` the lattice is (``(sequence, text, position)``), or None
        self.use_range = use_range
        self._set_defs(defs)
        self._reverse: dict[str, set[str]] | None = None

    @property
    def lat(self) -> Lattice | None:
        """The lattice (None once it is gone: nothing left to update)."""
        return self._lat()

    def __getstate__(self) -> dict:
        state = dict(self.__dict__)
        state["_lat"] = self._lat()
        return state

    def __setstate__(self, state: dict) -> None:
        state["_lat"] = weak_reference(state["_lat"])
        self.__dict__.update(state)

    def _set_defs(self, defs: list) -> None:
        unique = {id(d): d for d in defs if d is not None}
        self.defs = list(unique.values())
        self._index: dict[str, list] | None = None

    def _reverse_graph(self) -> dict[str, set[str]]:
        """Deferred variable -> the deferred variables that read it."""
        if self._reverse is None:
            rev: dict[str, set[str]] = {}
            for name, d in self.interp.ev.deferred.items():
                for dep in free_names(d.expr):
                    rev.setdefault(dep, set()).add(name)
            self._reverse = rev
        return self._reverse

    def _attr_index(self) -> dict[str, list]:
        """Name read -> (definition, attribute, expression) of the expanded elements;
        ``"->"`` collects the expressions that read element attributes."""
        if self._index is None:
            index: dict[str, list] = {}
            for d in self.defs:
                for attr, v in d.attrs.items():
                    if type(v) is Deferred:
                        names = free_names(v.expr)
                        for n in names:
                            index.setdefault("->" if "->" in n else n, []).append(
                                (d, attr, v.expr))
            self._index = index
        return self._index

    def affected(self, name: str) -> set[str]:
        rev = self._reverse_graph()
        out = {name}
        todo = [name]
        while todo:
            n = todo.pop()
            for m in rev.get(n, ()):
                if m not in out:
                    out.add(m)
                    todo.append(m)
        return out

    def changed(self, name: str, new_expression: bool = False) -> None:
        """Re-evaluate element attributes (and positions) that read ``name``."""
        if new_expression:
            self._reverse = None
        lat = self.lat
        if lat is None:
            return
        hit = self.affected(name)
        ev = self.interp.ev
        ev.cache.clear()
        index = self._attr_index()
        todo = {}
        for n in hit:
            for item in index.get(n, ()):
                todo[(id(item[0]), item[1])] = item
        for item in index.get("->", ()):
            todo[(id(item[0]), item[1])] = item
        positions = False
        for d, attr, expr in todo.values():
            if d.obj is None:
                continue
            old_len = d.obj.length
            d.obj.set(attr, ev.eval(expr))
            if attr == "l" or d.obj.length != old_len:
                positions = True
        if not positions:
            positions = self._positions_read(hit)
        if positions:
            self.rebuild()
        elif lat.field_errors is not None and todo:
            lat._set_nominal(lat.nominal_elements)   # the errors on the changed elements
        if any(type(v) is Deferred for b in self.interp.beams.values() for v in b.values()):
            lat.beam = self.interp.beam_for(self.name)

    def _positions_read(self, hit: set[str]) -> bool:
        for seq in self.interp.sequences.values():
            if type(seq.length) is Deferred and free_names(seq.length.expr) & hit:
                return True
            for p in seq.placements:
                if type(p.at) is Deferred and free_names(p.at.expr) & hit:
                    return True
        return False

    def rebuild(self) -> None:
        """Expand the sequence again (positions, drifts) with the current values."""
        interp, lat = self.interp, self.lat
        if lat is None:
            return
        # Keep the element objects: only positions and drifts change.
        interp._drift_count = 0
        elements, defs = interp.expand(self.name)
        keep = interp.range_of_use(self.use_range, elements, defs)
        if keep is not None:
            elements = [elements[i] for i in keep]
            defs = [defs[i] for i in keep]
        if lat.field_errors is not None and len(elements) != len(lat.nominal_elements):
            lat.field_errors = None
            lat.warnings.append("the lattice's nodes changed (positions): its EFCOMP field "
                                "errors no longer fit them and are dropped")
            warnings.warn(MadxWarning(lat.warnings[-1]), stacklevel=3)
        lat._set_nominal(elements)
        self._set_defs(defs)
        lat.sequence_length = interp.sequence_length_of(self.name, lat)
        set_rf_circumference(lat)


class VarsMapping(MutableMapping):
    """``Lattice.vars``: read MAD-X variables; setting one re-evaluates its dependents.

    A value set here is a plain number (MAD-X ``name = value``); a string is parsed as a
    deferred expression (``name := text``)."""

    def __init__(self, state: LatticeState):
        self._state = state

    def __getitem__(self, key: str) -> float:
        ev = self._state.interp.ev
        key = key.lower()
        if not (key in ev.values or key in ev.deferred):
            raise KeyError(key)
        return ev.lookup(key)

    def __setitem__(self, key: str, value) -> None:
        try:
            self._assign(key.lower(), value)
        except RecursionError:
            raise MadxError(f"setting {key!r}: an expression is nested too deeply to "
                            "evaluate (recursion limit)") from None

    def _assign(self, key: str, value) -> None:
        ev = self._state.interp.ev
        if isinstance(value, str):
            from .parser import parse

            st = parse(f"{key} := {value};", "<vars>")
            if len(st) != 1 or not isinstance(st[0], A.Assign):
                raise MadxSyntaxError(f"not an expression: {value!r}")
            ev.set_deferred(key, st[0].value, None)
            self._state.changed(key, new_expression=True)
        else:
            ev.set_value(key, float(value), None)
            self._state.changed(key)

    def __delitem__(self, key: str) -> None:
        raise TypeError("MAD-X variables cannot be deleted")

    def __iter__(self):
        return iter(list(self._state.interp.ev.names()))

    def __len__(self) -> int:
        ev = self._state.interp.ev
        return len(ev.values) + len(ev.deferred)

    def expression(self, key: str):
        """The deferred expression tree of ``key`` (None for a plain value)."""
        d = self._state.interp.ev.deferred.get(key.lower())
        return d.expr if d is not None else None
