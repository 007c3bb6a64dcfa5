"""Run MAD-X statements: variables, elements, sequences, lines, BEAM, USE, CALL, SEQEDIT,
``if``/``while``, macros; build the :class:`~madcrab.lattice.Lattice` of one sequence.

MAD-X semantics followed (checked with cpymad on MAD-X 5.09.03 where marked in tests):

- ``child: parent, ...`` copies the parent's attributes *at definition time*; later
  updates of the parent do not reach the child (MAD-X clones the definition).
- ``attr = expr`` is evaluated at once (also ``at=``), ``attr := expr`` when the lattice
  is built and again whenever :attr:`Lattice.vars` changes something it reads.
- Inside a ``SEQUENCE`` a ``name: class, ...`` of an already defined ``name`` places the
  existing element (MAD-X: "implicit element re-definition ignored").
- ``CALL, file=`` is resolved against the working directory of the run (MAD-X's process
  directory): for :func:`load` the folder of the first file unless ``cwd=`` is given.
- Commands that compute (TWISS, MATCH, PTC_*, ...) are skipped with one warning per
  command name; ``SYSTEM`` is never executed (a warning, an error with ``strict=True``).
- RFCAVITY with ``harmon``: the element gets the sequence length as ``circumference``
  (MAD-X: ``freq = harmon beta0 c / L``), again whenever ``Lattice.vars`` changes it.

``cache=`` (or ``$MADCRAB_CACHE``) keeps the parsed statements of files in a cache keyed
by their content (:mod:`madcrab.madx.parse_cache`); off by default.
"""

from __future__ import annotations

import os
import re
import warnings
from collections.abc import Iterable, MutableMapping
from pathlib import Path

import numpy as np

from ..beam import Beam
from ..elements import Element, element_class
from ..errors import (
    MadxCycleError,
    MadxElementError,
    MadxError,
    MadxFileError,
    MadxNameError,
    MadxSyntaxError,
    MadxUnsupportedError,
    MadxWarning,
    SequenceError,
)
from ..lattice import Lattice
from . import ast as A
from .commands import MADX_CLASSES, SKIPPED_COMMANDS
from .evaluator import Deferred, Evaluator, free_names
from .parse_cache import resolve as resolve_cache
from .sequence import ELEMENT_TOLERANCE, Expander, Placement, SeqDef, gaps

#: Element attributes whose values are names or strings, not numbers.
STRING_ATTRS = frozenset({"apertype", "type", "comments", "mad8_type", "model",
                          "method", "from", "refpos", "particle", "sequence", "refer"})

_BEAM_ENERGY_KEYS = ("energy", "pc", "gamma", "beta", "brho")
_MAX_WHILE = 100_000
_MAX_LINE = 5_000_000
_MAX_DEPTH = 100


class ElemDef:
    """An element definition: MAD-X class (``base``), parent user class and attributes
    (floats, lists, strings, or :class:`Deferred` expressions)."""

    __slots__ = ("name", "base", "parent", "attrs", "pos", "obj")

    def __init__(self, name: str, base: str, parent: str | None, attrs: dict, pos):
        self.name = name
        self.base = base
        self.parent = parent
        self.attrs = attrs
        self.pos = pos
        self.obj = None


class _StopFile(Exception):
    """``return``: stop reading the current file."""


class _StopAll(Exception):
    """``exit``/``stop``/``quit``: stop reading altogether."""


def _where(pos) -> tuple:
    if pos is None:
        return None, None, None
    return (tuple(pos) + (None, None, None))[:3]


_GENERIC: dict[str, type] = {}


def _generic_class(keyword: str) -> type:
    """A plain :class:`Element` subclass for a keyword without its own class yet."""
    cls = _GENERIC.get(keyword)
    if cls is None:
        cls = type(f"Generic_{keyword}", (Element,), {"keyword": keyword, "parameters": {}})
        _GENERIC[keyword] = cls
    return cls


class Interpreter:
    """State of one MAD-X session (variables, elements, sequences, beams)."""

    def __init__(self, strict: bool = False, cwd: str | os.PathLike | None = None,
                 cache: bool | str | os.PathLike | None = False):
        self.strict = strict
        self.cwd = Path(cwd) if cwd is not None else Path.cwd()
        #: the parse cache of files (:mod:`madcrab.madx.parse_cache`), or None
        self.parse_cache = resolve_cache(cache)
        self.ev = Evaluator(self.warn, self.attr_value)
        self.elements: dict[str, ElemDef] = {}
        self.sequences: dict[str, SeqDef] = {}
        self.lines: dict[str, A.LineDef] = {}
        self.macros: dict[str, A.MacroDef] = {}
        self.beams: dict[str | None, dict] = {}
        self.options: dict[str, bool] = {"rbarc": True}
        self.used: str | None = None
        self.current_seq: SeqDef | None = None
        self.edit_seq: SeqDef | None = None
        self.selected: list[dict] = []
        self.warning_list: list[str] = []
        self._warned_commands: set[str] = set()
        self._checked_attrs: set[tuple] = set()
        self._depth = 0
        self._drift_count = 0

    # ------------------------------------------------------------------ diagnostics
    def warn(self, message: str, pos=None, error: type = MadxError) -> None:
        """A warning with file and line; with ``strict=True`` the error ``error``."""
        file, line, col = _where(pos)
        if self.strict:
            raise error(message + " (strict mode)", file, line, col)
        where = f"{file or '<string>'}:{line}: " if line is not None else ""
        text = where + message
        self.warning_list.append(text)
        warnings.warn(MadxWarning(text), stacklevel=3)

    def error(self, cls: type, message: str, pos=None) -> MadxError:
        file, line, col = _where(pos)
        return cls(message, file, line, col)

    # ------------------------------------------------------------------ files
    def run_file(self, path: str | os.PathLike, pos=None, base: Path | None = None) -> None:
        """Read and run one file (as ``CALL, file=path``, relative to ``cwd``)."""
        p = Path(path)
        full = p if p.is_absolute() else (base or self.cwd) / p
        try:
            text = full.read_text(encoding="utf-8", errors="replace")
        except OSError as exc:
            raise self.error(MadxFileError, f"cannot read file {str(path)!r}: "
                             f"{exc.strerror or exc}", pos) from None
        self.run_text(text, str(path), cached=True)

    def run_text(self, text: str, filename: str, cached: bool = False) -> None:
        """Parse and run MAD-X text; ``cached``: through the parse cache, if enabled."""
        if cached and self.parse_cache is not None:
            statements = self.parse_cache.parse(text, filename)
        else:
            from .parser import parse

            statements = parse(text, filename)
        try:
            self.run(statements)
        except _StopFile:
            pass

    # ------------------------------------------------------------------ statements
    def run(self, statements: Iterable) -> None:
        self._depth += 1
        if self._depth > _MAX_DEPTH:
            self._depth = 0
            raise MadxError("CALL/macro nesting deeper than 100 levels")
        try:
            for st in statements:
                t = type(st)
                if t is A.Assign:
                    self.do_assign(st)
                elif t is A.Command:
                    self.do_command(st)
                elif t is A.AttrAssign:
                    self.do_attr_assign(st)
                elif t is A.If:
                    self.do_if(st)
                elif t is A.While:
                    self.do_while(st)
                elif t is A.LineDef:
                    self.lines[st.label] = st
                elif t is A.MacroDef:
                    self.macros[st.name] = st
                elif t is A.MacroCall:
                    self.do_exec(st)
                else:
                    raise MadxError(f"unknown statement {st!r}")
        finally:
            self._depth -= 1

    def do_assign(self, st: A.Assign) -> None:
        ev = self.ev
        name = st.name
        if name in ev.const:  # MAD-X (enter_variable, mad_var.c): the first one stays
            self.warn(f"ignored: attempt to redefine constant: {name}", st.pos,
                      MadxNameError)
            return
        if st.deferred:
            ev.set_deferred(name, st.value, st.pos)
        else:
            v = st.value if type(st.value) is float else ev.eval(st.value)
            if "int" in st.qualifiers and isinstance(v, float):
                v = float(int(v))
            ev.set_value(name, v, st.pos)
        if "const" in st.qualifiers:
            ev.const.add(name)

    def do_attr_assign(self, st: A.AttrAssign) -> None:
        obj = st.obj
        value = Deferred(st.value, st.pos) if (st.deferred and type(st.value) is not float) \
            else (st.value if type(st.value) is float else self.ev.eval(st.value))
        if obj.startswith("beam"):
            key = obj.partition("%")[2] or None
            self._beam_update(key, {st.attr: value})
            return
        d = self.elements.get(obj)
        if d is None:
            seq = self.sequences.get(obj)
            if seq is not None and st.attr == "l":
                seq.length = value
                return
            self.warn(f"{obj}->{st.attr}: no element {obj!r}", st.pos, MadxNameError)
            return
        self._set_attr(d, st.attr, value, st.pos)
        self.ev.invalidate()

    def do_if(self, st: A.If) -> None:
        for cond, body in st.branches:
            if cond is None or self._truth(cond):
                self.run(body)
                return

    def do_while(self, st: A.While) -> None:
        n = 0
        while self._truth(st.cond):
            n += 1
            if n > _MAX_WHILE:
                raise self.error(MadxError, f"while loop ran more than {_MAX_WHILE} "
                                 "times; stopped", st.pos)
            self.run(st.body)

    def _truth(self, cond) -> bool:
        """A condition of ``if``/``while``: non-zero is true."""
        v = self.ev.eval(cond)
        if isinstance(v, list):
            raise MadxError(f"an array {v!r} is not a condition")
        return bool(v)

    # ------------------------------------------------------------------ macros
    def do_exec(self, st: A.MacroCall) -> None:
        m = self.macros.get(st.name)
        if m is None:
            self.warn(f"exec of undefined macro {st.name!r}", st.pos, MadxNameError)
            return
        body = m.body
        if len(st.args) > len(m.params):
            self.warn(f"macro {st.name!r} takes {len(m.params)} arguments, got "
                      f"{len(st.args)}", st.pos, MadxError)
        for param, arg in zip(m.params, st.args, strict=False):
            # MAD-X replaces every occurrence of the formal parameter, also inside
            # longer names (``ENAMEL1`` with ``ENAME=TAXS.1`` is ``TAXS.1L1``),
            # ignoring case (checked with cpymad).
            body = re.sub(re.escape(param), lambda _m, a=str(arg): a, body,
                          flags=re.IGNORECASE)
        from .parser import parse

        file, line, col = _where(m.body_pos or m.pos)
        pad = "\n" * ((line or 1) - 1) + " " * ((col or 1) - 1)
        statements = parse(pad + body, file or "<macro>")
        try:
            self.run(statements)
        except _StopFile:
            pass

    # ------------------------------------------------------------------ commands
    def do_command(self, st: A.Command) -> None:
        name = st.name
        label = st.label
        if self.edit_seq is not None and name in _SEQEDIT_COMMANDS:
            getattr(self, "edit_" + name)(st)
            return
        if name == "select" and any(a.name == "flag" and _name_arg(a) == "seqedit"
                                    for a in st.args):
            self.edit_select(st)  # MAD-X keeps the SEQEDIT selection across commands
            return
        handler = _COMMANDS.get(name)
        if handler is not None and (label is None or name in ("sequence", "beam")):
            handler(self, st)
            return
        seq = self.current_seq
        if label is not None:
            if name in MADX_CLASSES or name in self.elements:
                self.define_element(st, seq)
                return
            if name in self.sequences and seq is not None:
                self.warn(f"{label}: {name}: a sequence cannot be a class; ignored",
                          st.pos, MadxElementError)
                return
            if name in SKIPPED_COMMANDS or name.startswith("ptc_"):
                self.skip(st)
                return
            if handler is not None:
                handler(self, st)
                return
            self.warn(f"unknown element class or command {name!r} (for {label!r}); "
                      "taken as a marker-like element", st.pos, MadxElementError)
            self.define_element(st, seq, unknown=True)
            return
        if seq is not None:
            # MAD-X looks in the sequence list first (``process``, mad_eval.c): a sequence
            # takes precedence over an element of the same name
            if name in self.sequences:
                self.place(seq, self.sequences[name], st, is_sequence=True)
                return
            if name in self.elements:
                self.place(seq, self.elements[name], st)
                return
            if name in MADX_CLASSES:
                # MAD-X: a bare class in a sequence places an element named after it.
                self.define_element(A.Command(name, name, st.args, st.qualifiers, st.pos),
                                    seq)
                return
        elif name in self.elements:
            d = self.elements[name]
            for a in st.args:
                if a.name is None:
                    continue
                self._set_attr(d, a.name, self._attr_arg(a), a.pos or st.pos)
            self.ev.invalidate()
            return
        if name in SKIPPED_COMMANDS or name.startswith("ptc_"):
            self.skip(st)
            return
        if name in self.sequences or name in self.lines:
            self.warn(f"{name!r} is a sequence or line; a statement with its name "
                      "does nothing here", st.pos, MadxNameError)
            return
        self.warn(f"unknown command or element {name!r}; skipped", st.pos, MadxNameError)

    def skip(self, st: A.Command) -> None:
        if st.name not in self._warned_commands:
            self._warned_commands.add(st.name)
            self.warn(f"command {st.name.upper()} computes or writes something; madcrab "
                      "skips it (warned once per command)", st.pos, MadxUnsupportedError)

    def cmd_system(self, st: A.Command) -> None:
        self.warn(f"{st.name.upper()} (a shell command) is never executed by madcrab",
                  st.pos, MadxUnsupportedError)

    def cmd_call(self, st: A.Command) -> None:
        path = None
        for a in st.args:
            if a.name == "file" or a.name is None:
                path = _string_arg(a)
        if not path:
            raise self.error(MadxFileError, "CALL without file=", st.pos)
        self.run_file(path, st.pos)

    def cmd_return(self, st: A.Command) -> None:
        raise _StopFile()

    def cmd_exit(self, st: A.Command) -> None:
        raise _StopAll()

    def cmd_option(self, st: A.Command) -> None:
        for a in st.args:
            if a.name is None:
                continue
            v = a.value
            if not isinstance(v, bool):
                v = bool(self.ev.eval(v)) if not isinstance(v, str) else v
            self.options[a.name] = v

    def cmd_use(self, st: A.Command) -> None:
        for a in st.args:
            if a.name in ("sequence", "period") or a.name is None:
                self.used = _name_arg(a)
            elif a.value is True and (a.name in self.sequences or a.name in self.lines):
                self.used = a.name  # ``use, lhcb1;``
            elif a.name in ("range", "survey", "survtest"):
                self.warn(f"USE, {a.name}= is ignored by madcrab", st.pos,
                          MadxUnsupportedError)

    def cmd_beam(self, st: A.Command) -> None:
        params = {}
        key = None
        for a in st.args:
            if a.name is None:
                continue
            if a.name == "sequence":
                key = _name_arg(a)
                continue
            if a.name == "particle":
                params["particle"] = _name_arg(a)
                continue
            params[a.name] = self._attr_arg(a)
        self._beam_update(key, params)

    def cmd_resbeam(self, st: A.Command) -> None:
        key = None
        for a in st.args:
            if a.name == "sequence":
                key = _name_arg(a)
        self.beams.pop(key, None)

    def _beam_update(self, key, params: dict) -> None:
        b = self.beams.setdefault(key, {})
        if any(k in params for k in _BEAM_ENERGY_KEYS):
            for k in _BEAM_ENERGY_KEYS:
                b.pop(k, None)
        if "particle" in params:
            for k in ("mass", "charge"):
                b.pop(k, None)
        b.update(params)

    def beam_for(self, seq: str | None) -> Beam:
        params = dict(self.beams.get(None, {}))
        if seq in self.beams:
            own = self.beams[seq]
            if any(k in own for k in _BEAM_ENERGY_KEYS):
                for k in _BEAM_ENERGY_KEYS:
                    params.pop(k, None)
            params.update(own)
        ev = self.ev
        values = {k: (ev.eval(v.expr) if type(v) is Deferred else v) for k, v in params.items()}
        if seq is not None:
            values["sequence"] = seq
        try:
            return Beam.from_madx(values)
        except (ValueError, TypeError, ZeroDivisionError) as exc:
            raise MadxError(f"BEAM cannot be built from {values}: {exc}") from None

    # ------------------------------------------------------------------ elements
    def _attr_arg(self, a: A.Arg):
        """An attribute value: a Deferred expression, or the evaluated value."""
        name = a.name
        v = a.value
        if name in STRING_ATTRS:
            return _name_arg(a)
        t = type(v)
        if t is float or t is bool or t is str:
            return v
        if a.deferred:
            return Deferred(v, a.pos)
        return self.ev.eval(v)

    def _set_attr(self, d: ElemDef, attr: str, value, pos) -> None:
        d.attrs[attr] = value
        key = (d.base, attr)
        if key in self._checked_attrs:
            return
        self._checked_attrs.add(key)
        cls = element_class(d.base)
        if cls is not None and not cls.accepts(attr):
            self.warn(f"unknown attribute {attr!r} of {d.base.upper()} {d.name!r} "
                      "(warned once per class and attribute)", pos, MadxElementError)

    def define_element(self, st: A.Command, seq: SeqDef | None, unknown: bool = False) -> None:
        label, cls_name = st.label, st.name
        if seq is not None and label in self.elements and label != cls_name:
            # MAD-X: "implicit element re-definition ignored" inside a sequence.
            d = self.elements[label]
        else:
            parent = self.elements.get(cls_name)
            if parent is not None and cls_name != label:
                d = ElemDef(label, parent.base, cls_name, dict(parent.attrs), st.pos)
            elif parent is not None:
                d = parent  # ``q: q, ...`` re-states q
            else:
                d = ElemDef(label, cls_name, None, {}, st.pos)
            place_args = []
            for a in st.args:
                if a.name in ("at", "from", "refpos"):
                    place_args.append(a)
                    continue
                if a.name is None:
                    self.warn(f"positional value {a.text or a.value!r} in the definition "
                              f"of {label!r} ignored", a.pos or st.pos, MadxElementError)
                    continue
                if unknown:
                    d.attrs[a.name] = self._attr_arg(a)
                else:
                    self._set_attr(d, a.name, self._attr_arg(a), a.pos or st.pos)
            self.elements[label] = d
            self.ev.invalidate()
        if seq is not None:
            self.place(seq, d, st)

    def place(self, seq: SeqDef, target, st: A.Command, is_sequence: bool = False) -> None:
        at = 0.0
        frm = None
        for a in st.args:
            if a.name == "at":
                v = a.value
                if type(v) is float:
                    at = v
                elif a.deferred:
                    at = Deferred(v, a.pos or st.pos)
                else:
                    at = self.ev.eval_position(v, a.pos or st.pos)
            elif a.name == "from":
                frm = _name_arg(a)
        if not is_sequence:
            # MAD-X keeps the placement's at (and from) on the element: ``q->at``.
            target.attrs["at"] = at
            if frm is not None:
                target.attrs["from"] = frm
        seq.placements.append(Placement(target, at, frm, st.pos, is_sequence))
        seq.all_absolute = False
        seq.edited()

    # ------------------------------------------------------------------ sequences
    def cmd_sequence(self, st: A.Command) -> None:
        if st.label is None:
            raise self.error(MadxSyntaxError, "SEQUENCE needs a name (name: sequence, l=..)",
                             st.pos)
        if self.current_seq is not None:
            raise self.error(SequenceError, f"SEQUENCE {st.label!r} starts inside sequence "
                             f"{self.current_seq.name!r} (ENDSEQUENCE missing)", st.pos)
        seq = SeqDef(st.label, pos=st.pos)
        for a in st.args:
            if a.name == "l":
                seq.length = self._attr_arg(a)
            elif a.name == "refer":
                seq.refer = _name_arg(a)
                if seq.refer not in ("entry", "centre", "center", "exit"):
                    raise self.error(MadxError, f"refer={seq.refer!r}: expected entry, "
                                     "centre or exit", a.pos or st.pos)
            elif a.name == "refpos":
                seq.refpos = _name_arg(a)
        self.sequences[seq.name] = seq
        self.current_seq = seq

    def cmd_endsequence(self, st: A.Command) -> None:
        if self.current_seq is None:
            self.warn("ENDSEQUENCE without SEQUENCE", st.pos, SequenceError)
            return
        self.current_seq.closed = True
        self.current_seq = None

    # ------------------------------------------------------------------ seqedit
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
        cs = [p.at for p in seq.placements]
        i = int(np.searchsorted(np.asarray(cs, float), placement.at, side="right"))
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
        sel: dict = {}
        if "class" in args:
            sel["class"] = _name_arg(args["class"])
        if "pattern" in args:
            text = _string_arg(args["pattern"]) or ""
            try:
                sel["pattern"] = re.compile(text.lower())
            except re.error as exc:
                raise self.error(MadxError, f"select pattern {text!r} is not a regular "
                                 f"expression: {exc}", st.pos) from None
        if "range" in args:
            sel["range_text"] = (_string_arg(args["range"]) or "").lower()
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

    def edit_cycle(self, st: A.Command) -> None:
        seq = self.edit_seq
        args = self._edit_args(st)
        start = args.get("start")
        self._absolute(seq)
        names = [p.name for p in seq.placements]
        if start not in names:
            raise self.error(MadxNameError, f"CYCLE start={start!r} not in {seq.name!r}",
                             st.pos)
        i = names.index(start)
        total = self.eval_length(seq)
        # MAD-X: the start element's centre becomes s = 0, and a marker
        # ``<sequence><start>_p_`` closes the ring at s = L (checked with cpymad).
        origin = seq.placements[i].at
        rotated = seq.placements[i:] + seq.placements[:i]
        for k, p in enumerate(rotated):
            p.at -= origin
            if k >= len(seq.placements) - i:
                p.at += total
        mark_name = f"{seq.name}{start}_p_"
        mark = self.elements.get(mark_name)
        if mark is None:
            mark = ElemDef(mark_name, "marker", None, {}, st.pos)
            self.elements[mark_name] = mark
        rotated.append(Placement(mark, total, None, st.pos, False, True))
        seq.placements = rotated
        seq.edited()

    def edit_reflect(self, st: A.Command) -> None:
        seq = self.edit_seq
        self._absolute(seq)
        total = self.eval_length(seq)
        for p in seq.placements:
            p.at = total - p.at
        seq.placements.reverse()
        seq.edited()

    def edit_extract(self, st: A.Command) -> None:
        raise self.error(MadxUnsupportedError, "SEQEDIT EXTRACT is not supported", st.pos)

    # ------------------------------------------------------------------ values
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
            v = d.attrs.get(attr)
            if v is None:
                cls = element_class(d.base)
                default = cls.parameters.get(attr, 0.0) if cls is not None else 0.0
                return default if isinstance(default, float) else 0.0
            if type(v) is Deferred:
                v = self.ev.eval(v.expr)
            return v
        seq = self.sequences.get(obj)
        if seq is not None and attr in ("l", "length"):
            return self.eval_length(seq)
        return self.ev._undefined(f"{obj}->{attr}", pos)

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

    def build(self, d: ElemDef) -> Element:
        """Create the element object of a definition with current values."""
        ev = self.ev
        params = {}
        for k, v in d.attrs.items():
            if type(v) is Deferred:
                v = ev.eval(v.expr)
            params[k] = v
        cls = element_class(d.base)
        if cls is None:
            cls = _generic_class(d.base)
        if d.base == "rbend":
            params["rbarc"] = bool(self.options.get("rbarc", True))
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
        if not np.isfinite(length):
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
            raise MadxNameError("no sequence or line is defined")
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
        beam = self.beam_for(name)
        lat = Lattice(elements, beam=beam, name=name, warnings=self.warning_list)
        state = _LatticeState(self, lat, name, defs)
        lat._vars = state.vars
        lat._rebuild = state.rebuild
        lat.sequence_names = sorted(self.sequences)
        lat.sequence_length = self.sequence_length_of(name, lat)
        lat.line_names = sorted(self.lines)
        set_rf_circumference(lat)
        return lat

    def sequence_length_of(self, name: str, lat: Lattice) -> float:
        """The declared ``L`` of sequence ``name`` [m]; for a LINE the sum of its
        element lengths."""
        if name in self.sequences:
            return self.eval_length(self.sequences[name])
        return lat.length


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


# ---------------------------------------------------------------------- vars / rebuild
class _LatticeState:
    """What a Lattice needs to re-evaluate itself when a variable changes."""

    def __init__(self, interp: Interpreter, lat: Lattice, name: str, defs: list):
        self.interp = interp
        self.lat = lat
        self.name = name
        self.vars = VarsMapping(self)
        self._set_defs(defs)
        self._reverse: dict[str, set[str]] | None = None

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
        if any(type(v) is Deferred for b in self.interp.beams.values() for v in b.values()):
            self.lat.beam = self.interp.beam_for(self.name)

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
        interp = self.interp
        # Keep the element objects: only positions and drifts change.
        interp._drift_count = 0
        elements, defs = interp.expand(self.name)
        self.lat.elements = elements
        self._set_defs(defs)
        self.lat.sequence_length = interp.sequence_length_of(self.name, self.lat)
        set_rf_circumference(self.lat)


class VarsMapping(MutableMapping):
    """``Lattice.vars``: read MAD-X variables; setting one re-evaluates its dependents.

    A value set here is a plain number (MAD-X ``name = value``); a string is parsed as a
    deferred expression (``name := text``)."""

    def __init__(self, state: _LatticeState):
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


_COMMANDS = {
    "call": Interpreter.cmd_call,
    "return": Interpreter.cmd_return,
    "exit": Interpreter.cmd_exit,
    "stop": Interpreter.cmd_exit,
    "quit": Interpreter.cmd_exit,
    "option": Interpreter.cmd_option,
    "use": Interpreter.cmd_use,
    "beam": Interpreter.cmd_beam,
    "resbeam": Interpreter.cmd_resbeam,
    "sequence": Interpreter.cmd_sequence,
    "endsequence": Interpreter.cmd_endsequence,
    "seqedit": Interpreter.cmd_seqedit,
    "system": Interpreter.cmd_system,
}

_SEQEDIT_COMMANDS = frozenset({"install", "remove", "move", "replace", "flatten", "cycle",
                               "reflect", "extract", "endedit", "select"})


def _name_arg(a: A.Arg) -> str | None:
    """An argument meant as a name (``sequence=lhcb1``, ``refer=centre``)."""
    v = a.value
    if isinstance(v, A.Var):
        return v.name
    if isinstance(v, str):
        return v.lower()
    if a.text is not None:
        return a.text.strip().strip("\"'").lower()
    if isinstance(v, float):
        return repr(v)
    return None


def _string_arg(a: A.Arg) -> str | None:
    """An argument meant as a string (a file name): case kept."""
    v = a.value
    if isinstance(v, str):
        return v
    if a.text is not None:
        return a.text.strip().strip("\"'")
    if isinstance(v, A.Var):
        return v.name
    return None


# ---------------------------------------------------------------------- public API
def _run_and_build(interp: Interpreter, runner, sequence: str | None) -> Lattice:
    try:
        runner()
    except _StopAll:
        pass
    except _StopFile:
        pass
    except RecursionError:
        raise MadxError("input nested too deeply (recursion limit)") from None
    try:
        return interp.lattice(sequence)
    except RecursionError:
        raise MadxError("an expression or sequence is nested too deeply to evaluate "
                        "(recursion limit)") from None


def load(path_or_paths: str | os.PathLike | Iterable, sequence: str | None = None,
         strict: bool = False, cwd: str | os.PathLike | None = None,
         cache: bool | str | os.PathLike | None = None) -> Lattice:
    """Read MAD-X files and expand one sequence into a :class:`~madcrab.lattice.Lattice`.

    Parameters
    ----------
    path_or_paths : path or list of paths
        Files read in order, as if CALLed one after the other.
    sequence : str, optional
        Sequence (or line) to expand; default: the last USEd one, else the only one.
    strict : bool
        Turn every warning (unknown class or attribute, undefined variable, skipped
        command, ...) into an error.
    cwd : path, optional
        Working directory against which ``CALL`` resolves relative names; default the
        folder of the first file.
    cache : bool or path, optional
        Keep the parsed statements of each file in a cache keyed by the file's content
        (:mod:`madcrab.madx.parse_cache`): ``True`` for ``$XDG_CACHE_HOME/madcrab`` (or
        ``~/.cache/madcrab``), a path for that folder, ``False`` never. Default: only
        when the environment variable ``MADCRAB_CACHE`` names a folder.

    Raises
    ------
    MadxError
        Or a subclass: syntax, names, cycles, files, sequence overlaps.
    """
    if isinstance(path_or_paths, (str, os.PathLike)):
        paths = [path_or_paths]
    else:
        paths = list(path_or_paths)
    if not paths:
        raise MadxFileError("no file given")
    if cwd is None:
        cwd = Path(paths[0]).resolve().parent
    interp = Interpreter(strict=strict, cwd=cwd, cache=cache)

    def runner():
        for p in paths:
            # Top-level paths are the caller's (relative to the process directory).
            interp.run_file(p, None, base=Path.cwd())

    return _run_and_build(interp, runner, sequence)


def loads(text: str, sequence: str | None = None, strict: bool = False,
          cwd: str | os.PathLike | None = None, filename: str = "<string>",
          cache: bool | str | os.PathLike | None = None) -> Lattice:
    """Like :func:`load` for MAD-X text; ``CALL`` resolves against ``cwd`` (default the
    current directory). ``cache`` applies to the CALLed files (``text`` itself is
    always parsed)."""
    interp = Interpreter(strict=strict, cwd=cwd, cache=cache)
    return _run_and_build(interp, lambda: interp.run_text(text, filename), sequence)
