"""Values, element objects and the expansion of sequences and lines into a
:class:`~madcrab.lattice.Lattice`: the building part of the interpreter, as a mixin."""

from __future__ import annotations

import functools
import math
import warnings

import numpy as np

from ..elements import Element, element_class
from ..errors import (
    MadxCycleError,
    MadxElementError,
    MadxError,
    MadxNameError,
    MadxWarning,
    SequenceError,
)
from ..lattice import Lattice
from . import ast as A
from ._session import (
    _MAX_LINE,
    ElemDef,
    _generic_class,
)
from .evaluator import Deferred, free_names
from .live import LatticeState, VarsMapping, set_rf_circumference
from .sequence import ELEMENT_TOLERANCE, Expander, Placement, SeqDef, gaps, range_nodes
from .writer import madx_text


class LatticeBuilder:
    """``obj->attr`` values, element objects, expansion and the Lattice, mixed into the
    interpreter."""

    def attr_value(self, obj: str, attr: str, pos) -> float:
        """``obj->attr`` in an expression."""
        base, _, sub = obj.partition("%")
        if base == "beam":
            beam = self.beam_for(sub or self.used)
            if attr in beam.extra:
                return float(beam.extra[attr])
            try:
                return float(getattr(beam, attr))
            except (AttributeError, TypeError, ValueError):
                return self.ev._undefined(f"{obj}->{attr}", pos)
        d = self.elements.get(obj)
        if d is not None:
            return self.element_par_value(d, attr, pos)
        seq = self.sequences.get(obj)
        if seq is not None and attr in ("l", "length"):
            return self.eval_length(seq)
        key = f"{obj}->{attr}"
        if key not in self.ev.warned_undefined:
            self.ev.warned_undefined.add(key)
            self.warn(f"{key}: {obj!r} is no element or sequence madcrab knows (a value "
                      "of SAVEBETA or of a table, which madcrab does not compute?); taken "
                      "as 0" + self.ev.reader_text(), pos, MadxNameError)
        return 0.0

    def _own_value(self, d: ElemDef, attr: str) -> object:
        """The value of ``d``'s attribute as stored (evaluated), else its class default."""
        v = d.attrs.get(attr)
        if v is None:
            cls = element_class(d.base)
            default = cls.parameters.get(attr, 0.0) if cls is not None else 0.0
            return default if isinstance(default, float) else 0.0
        if type(v) is Deferred:
            v = self.ev.eval(v.expr)
        return v

    def _own_number(self, d: ElemDef, attr: str) -> float:
        """:meth:`_own_value` as MAD-X's ``command_par_value``: an array or a string
        attribute reads 0."""
        v = self._own_value(d, attr)
        if isinstance(v, bool):
            return float(v)
        return v if isinstance(v, float) else (float(v) if isinstance(v, int) else 0.0)

    def element_par_value(self, d: ElemDef, attr: str, pos=None) -> float:
        """``element->attr`` in an expression, as MAD-X's ``el_par_value`` (mad_elem.c).

        - a bend (SBEND, RBEND and their children): ``l`` of an RBEND under ``option,
          rbarc`` (the default) is its arc, ``l angle / (2 sin(angle/2))`` when
          ``|angle| > 1e-8``; ``rhoinv`` is ``angle / l`` and ``blen`` is ``l`` (the
          length as given); a bend of zero length stops MAD-X;
        - any other element: ``rhoinv`` and ``blen`` are 0;
        - a MULTIPOLE: ``l`` is 0, ``kNl`` / ``kNsl`` are the components ``knl[N]`` /
          ``ksl[N]`` (0 past the given ones);
        - an HKICKER (VKICKER) whose ``kick`` is 0 reads its ``hkick`` (``vkick``), and
          the other way round;
        - an array (``knl``) or a string attribute (``type``) reads 0.

        Parameters
        ----------
        d : ElemDef
            The element.
        attr : str
            The attribute, lower case.
        pos : tuple, optional
            Where the expression is, for an error.

        Returns
        -------
        float
            The value MAD-X gives (units of the attribute: m, rad, m^-n).
        """
        base = d.base
        if base == "sbend" or base == "rbend":
            length = self._own_number(d, "l")
            if length == 0.0:
                raise self.error(MadxElementError, f"bend with zero length: {d.name} "
                                 f"(read as {d.name}->{attr}; MAD-X stops)", pos or d.pos)
            if attr == "l":
                angle = self._own_number(d, "angle")
                if (base == "rbend" and self.options.get("rbarc", True)
                        and abs(angle) > 1e-8):
                    return length * angle / (2.0 * math.sin(angle / 2.0))
                return length
            if attr == "rhoinv":
                return self._own_number(d, "angle") / length
            if attr == "blen":
                return length
            val = self._own_number(d, attr)
        elif attr == "rhoinv" or attr == "blen":
            return 0.0
        elif base == "multipole":
            if attr == "l":
                return 0.0
            if len(attr) > 2 and attr[0] == "k" and attr[1].isdigit() and attr[-1] == "l":
                digits = attr[1:len(attr) - len(attr[1:].lstrip("0123456789"))]
                order = int(digits)
                vec = self._own_value(d, "ksl" if "s" in attr else "knl")
                if not isinstance(vec, list):
                    vec = [vec] if isinstance(vec, float) else []
                v = vec[order] if order < len(vec) else 0.0
                return float(v) if isinstance(v, (int, float)) else 0.0
            val = self._own_number(d, attr)
        else:
            val = self._own_number(d, attr)
        if val == 0.0 and base in ("hkicker", "vkicker"):
            other = {"kick": "hkick" if base == "hkicker" else "vkick"}.get(attr)
            if other is None and attr == ("hkick" if base == "hkicker" else "vkick"):
                other = "kick"
            if other is not None:
                val = self._own_number(d, other)
        return val

    def eval_length(self, seq: SeqDef) -> float:
        v = seq.length
        if type(v) is Deferred:
            v = self.ev.eval_number(v.expr, v.pos)
        return float(v)

    def length_of(self, d) -> float:
        """Path length of an element definition (via its object, built on demand)."""
        obj = d.obj
        if obj is None:
            obj = self.build(d)
        return obj.length

    def check_length_rule(self, d: ElemDef, length: object = None, pos=None) -> None:
        """Refuse a bend of zero length and a marker of nonzero length, as MAD-X does.

        MAD-X's ``el_par_value`` (mad_elem.c) stops with "bend with zero length" for an
        SBEND or RBEND whose ``l`` is 0 and "marker with nonzero length" for a MARKER
        whose ``l`` is not; MAD-X evaluates it when the element is defined, placed in a
        sequence and expanded by USE (measured with MAD-X 5.09: ``mb: sbend;`` stops at
        its definition, ``b: sbend, l:=ll; ll = 0;`` at the sequence or at USE).

        Parameters
        ----------
        d : ElemDef
            The element definition.
        length : float, optional
            Its length in m, when already evaluated; else read from ``d``.
        pos : tuple, optional
            Where to report the error (default: the definition).
        """
        base = d.base
        if base != "marker" and base != "sbend" and base != "rbend":
            return
        if length is None:
            length = d.attrs.get("l", 0.0)
            if type(length) is Deferred:
                length = self.ev.eval(length.expr)
        if not isinstance(length, (int, float)) or isinstance(length, bool):
            return
        if base == "marker":
            if length != 0.0:
                raise self.error(MadxElementError, f"marker with nonzero length: {d.name} "
                                 f"(l = {length:g}; MAD-X stops)", pos or d.pos)
        elif length == 0.0:
            raise self.error(MadxElementError, f"bend with zero length: {d.name} (MAD-X "
                             "stops)", pos or d.pos)

    def build(self, d: ElemDef) -> Element:
        """Create the element object of a definition with current values."""
        ev = self.ev
        params = {}
        for k, v in d.attrs.items():
            if type(v) is Deferred:
                ev.reader = (d.name, k)   # named in a warning only: formatted then
                try:
                    v = ev.eval(v.expr)
                finally:
                    ev.reader = None
            params[k] = v
        self.check_length_rule(d, params.get("l", 0.0))
        cls = element_class(d.base)
        if cls is None:
            cls = _generic_class(d.base)
        if d.base == "rbend":
            params["rbarc"] = bool(self.options.get("rbarc", True))
        elif d.base == "matrix":   # MAD-X's option sympl, which its TWISS map reads
            params["sympl"] = bool(self.options.get("sympl", True))
        try:
            obj = cls(d.name, keyword=d.base, parent=d.parent, **params)
        except MadxError:
            raise
        except (TypeError, ValueError, KeyError, IndexError, ZeroDivisionError) as exc:
            raise self.error(MadxElementError, f"element {d.name!r} ({d.base}): {exc}",
                             d.pos) from None
        try:
            length = float(obj.length)
        except (TypeError, ValueError) as exc:
            raise self.error(MadxElementError, f"element {d.name!r}: bad length: {exc}",
                             d.pos) from None
        if not math.isfinite(length):
            raise self.error(MadxElementError, f"element {d.name!r} has length {length}",
                             d.pos)
        d.obj = obj
        return obj

    def _eval_at(self, p: Placement) -> float:
        v = p.at
        if type(v) is Deferred:
            return self.ev.eval_position(v.expr, v.pos)
        return v

    def _marker(self, seq: SeqDef, which: str):
        attr = "start_marker" if which == "start" else "end_marker"
        m = getattr(seq, attr)
        if m is None:
            m = ElemDef(f"{seq.name}${which}", "marker", None, {}, seq.pos)
            setattr(seq, attr, m)
        return m

    def _expander(self) -> Expander:
        return Expander(self.length_of, self._eval_at, self.eval_length, self._marker)

    # ------------------------------------------------------------------ the lattice
    def finish_checks(self) -> None:
        if self.current_seq is not None:
            s = self.current_seq
            raise self.error(SequenceError, f"SEQUENCE {s.name!r} has no ENDSEQUENCE",
                             s.pos)
        if self.edit_seq is not None:
            self.warn(f"SEQEDIT of {self.edit_seq.name!r} has no ENDEDIT", None,
                      SequenceError)
        self.check_cycles()

    def check_cycles(self) -> None:
        """Deferred variables that read each other in a cycle, even if nothing uses them
        (MAD-X only fails when one is evaluated): a warning, an error when strict."""
        deferred = self.ev.deferred
        graph = {n: [m for m in free_names(d.expr) if m in deferred]
                 for n, d in deferred.items()}
        state: dict[str, int] = {}  # 1: on the stack, 2: done
        for root in graph:
            if state.get(root):
                continue
            stack = [(root, iter(graph[root]))]
            path = [root]
            state[root] = 1
            while stack:
                node, it = stack[-1]
                nxt = next(it, None)
                if nxt is None:
                    state[node] = 2
                    stack.pop()
                    path.pop()
                elif state.get(nxt) == 1:
                    chain = path[path.index(nxt):] + [nxt]
                    d = deferred[nxt]
                    msg = "deferred expressions form a cycle: " + " -> ".join(chain)
                    if self.strict:
                        raise self.error(MadxCycleError, msg, d.pos)
                    self.warn(msg, d.pos, MadxCycleError)
                    state[nxt] = 2
                elif not state.get(nxt):
                    state[nxt] = 1
                    stack.append((nxt, iter(graph[nxt])))
                    path.append(nxt)

    def choose(self, sequence: str | None) -> str:
        if sequence is not None:
            name = sequence.lower()
            if name not in self.sequences and name not in self.lines:
                raise MadxNameError(f"no sequence or line {sequence!r}; defined: "
                                    f"{sorted(self.sequences) + sorted(self.lines)}")
            return name
        if self.used is not None:
            if self.used not in self.sequences and self.used not in self.lines:
                raise MadxNameError(f"USE of undefined sequence {self.used!r}")
            return self.used
        if len(self.sequences) == 1:
            return next(iter(self.sequences))
        if not self.sequences and len(self.lines) == 1:
            return next(iter(self.lines))
        if not self.sequences and not self.lines:
            raise MadxNameError("no sequence or line is defined in "
                                + ", ".join(self.files_read or ["the input"]))
        raise MadxNameError("several sequences are defined and none is USEd: choose one "
                            "(sequence=..., or --sequence on the command line) of "
                            f"{sorted(self.sequences) + sorted(self.lines)}")

    def expand(self, name: str) -> tuple[list[Element], list[ElemDef]]:
        """Elements (drifts included) and their definitions (None for drifts)."""
        if name in self.sequences:
            seq = self.sequences[name]
            nodes = self._expander().nodes(seq)
            gap = gaps(nodes, name)
        else:
            seq = SeqDef(name)
            defs = self.expand_line(name, {}, 0)
            nodes = []
            s = 0.0
            from .sequence import Node
            nodes.append(Node(self._marker(seq, "start"), 0.0, 0.0, None))
            for d in defs:
                ln = self.length_of(d)
                nodes.append(Node(d, s + 0.5 * ln, ln, d.pos))
                s += ln
            nodes.append(Node(self._marker(seq, "end"), s, 0.0, None))
            gap = np.zeros(len(nodes))
        out: list[Element] = []
        defs_out: list = []
        drift_cls = element_class("drift") or _generic_class("drift")
        for n, g in zip(nodes, gap.tolist(), strict=False):
            if g > ELEMENT_TOLERANCE:
                out.append(drift_cls(f"drift_{self._drift_count}", keyword="drift", l=g))
                self._drift_count += 1
                defs_out.append(None)
            d = n.target
            obj = d.obj if d.obj is not None else self.build(d)
            out.append(obj)
            defs_out.append(d)
        return out, defs_out

    def expand_line(self, name: str, env: dict, depth: int) -> list[ElemDef]:
        if depth > 50:
            raise MadxError(f"LINE {name!r} is nested too deeply (recursive?)")
        ld = self.lines[name]
        return self._line_items(ld.items, dict(env), depth, ld.pos)

    def _line_items(self, items, env: dict, depth: int, pos) -> list[ElemDef]:
        out: list[ElemDef] = []
        for it in items:
            if it.items is not None:
                part = self._line_items(it.items, env, depth + 1, pos)
            else:
                nm = env.get(it.name, it.name)
                if isinstance(nm, list):
                    part = list(nm)
                elif nm in self.lines:
                    ld = self.lines[nm]
                    sub_env = {}
                    if it.args:
                        for p, a in zip(ld.params, it.args, strict=False):
                            sub_env[p] = self._line_arg(a, env, depth, pos)
                    part = self._line_items(ld.items, sub_env, depth + 1, ld.pos)
                elif nm in self.elements:
                    part = [self.elements[nm]]
                else:
                    raise self.error(MadxNameError, f"LINE member {nm!r} is not defined",
                                     pos)
            if it.reflect:
                part = part[::-1]
            rep = max(int(it.repeat), 0)
            if (len(out) + len(part) * rep) > _MAX_LINE:
                raise self.error(MadxError, f"LINE expands to more than {_MAX_LINE} "
                                 "elements", pos)
            out.extend(part * rep)
        return out

    def _line_arg(self, a, env, depth, pos):
        if isinstance(a, A.LineItem):
            return self._line_items([a], env, depth + 1, pos)
        if isinstance(a, str):
            return env.get(a.lower(), a.lower())
        return a

    def lattice(self, sequence: str | None = None) -> Lattice:
        self.finish_checks()
        name = self.choose(sequence)
        # Objects built during SEQEDIT (for lengths) hold the values of that moment.
        for d in self.elements.values():
            d.obj = None
        for seq in self.sequences.values():
            for m in (seq.start_marker, seq.end_marker):
                if m is not None:
                    m.obj = None
        elements, defs = self.expand(name)
        align = self.lattice_align_errors(name, elements)
        field = self.lattice_field_errors(name, elements)
        use_range = self.use_range if self.use_range and self.use_range[0] == name else None
        keep = self.range_of_use(use_range, elements, defs)
        if keep is not None:
            elements = [elements[i] for i in keep]
            defs = [defs[i] for i in keep]
            align = None if align is None else align[keep]
            field = None if field is None else field[keep]
        if not self.beams:
            # not escalated by strict=True: a file without BEAM is correct MAD-X
            text = ("no BEAM command: MAD-X's default BEAM is taken (particle=positron, "
                    "energy=1 GeV)")
            self.warning_list.append(text)
            warnings.warn(MadxWarning(text), stacklevel=3)
        beam = self.beam_for(name)
        lat = Lattice(elements, beam=beam, name=name, warnings=self.warning_list)
        lat.align_errors = align
        lat.field_errors = field
        state = LatticeState(self, lat, name, defs,
                             use_range if keep is not None else None)
        lat._vars = VarsMapping(state)
        lat._rebuild = state.rebuild
        # a partial, not a lambda: the lattice pickles (Dask) and deep-copies (scans)
        # with its own state
        lat._madx_text = functools.partial(madx_text, state)
        lat.sequence_names = sorted(self.sequences)
        lat.sequence_length = self.sequence_length_of(name, lat)
        lat.line_names = sorted(self.lines)
        set_rf_circumference(lat)
        return lat

    def range_of_use(self, use_range: tuple | None, elements: list, defs: list
                     ) -> list[int] | None:
        """The node indices a USE's ``range=`` keeps of the expanded ``elements`` (their
        ``defs``, None for implicit drifts), or None for all of them: MAD-X's
        ``set_range`` (mad_select.c); a name not in the sequence makes MAD-X warn
        "illegal expand range ignored" and keep the whole sequence.

        Parameters
        ----------
        use_range : (str, str, tuple) or None
            The sequence, the range text and the USE's position.
        elements, defs : list
            The expanded nodes and their definitions.
        """
        if use_range is None:
            return None
        name, text, pos = use_range
        keep = range_nodes(text, [e.name for e in elements], [d is None for d in defs])
        if keep is None:
            self.warn(f"illegal expand range ignored: {text} (a name is not in {name!r}; "
                      "MAD-X's warning): the whole sequence is used", pos, MadxNameError)
        elif len(keep) == len(elements):
            return None
        return keep

    def sequence_length_of(self, name: str, lat: Lattice) -> float:
        """The declared ``L`` of sequence ``name`` [m]; for a LINE the sum of its
        element lengths."""
        if name in self.sequences:
            return self.eval_length(self.sequences[name])
        return lat.length
