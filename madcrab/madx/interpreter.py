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

The interpreter is split by job: statements and commands here, SEQEDIT in
:mod:`~madcrab.madx.seqedit`, values, building and expansion in :mod:`~madcrab.madx.build`,
the live ``Lattice.vars`` in :mod:`~madcrab.madx.live`, and the public ``load``/``loads``
in :mod:`~madcrab.madx.api`.

``cache=`` (or ``$MADCRAB_CACHE``) keeps the parsed statements of files in a cache keyed
by their content (:mod:`madcrab.madx.parse_cache`); off by default.
"""

from __future__ import annotations

import math
import os
import re
import warnings
from collections.abc import Callable, Iterable
from pathlib import Path

from ..beam import Beam
from ..elements import element_class
from ..errors import (
    MadxElementError,
    MadxError,
    MadxFileError,
    MadxKeywordError,
    MadxNameError,
    MadxSyntaxError,
    MadxUnsupportedError,
    MadxWarning,
    SequenceError,
)
from . import ast as A
from ._session import (
    _BEAM_ENERGY_KEYS,
    _MAX_DEPTH,
    _MAX_WHILE,
    _SEQEDIT_COMMANDS,
    STRING_ATTRS,
    ElemDef,
    OwnerMethod,
    _name_arg,
    _StopAll,
    _StopFile,
    _string_arg,
    _where,
)
from .build import LatticeBuilder
from .commands import MADX_CLASSES, SKIPPED_COMMANDS
from .dictionary import (
    MADX_VERSION,
    command_keywords,
    element_keywords,
    illegal_keywords,
    kept_silently,
    nearest,
)
from .ealign import ErrorCommands
from .evaluator import Deferred, Evaluator, _first_pos, calls_random
from .makethin import MakethinCommands
from .parse_cache import resolve as resolve_cache
from .seqedit import SeqEditCommands
from .sequence import Placement, SeqDef


class Interpreter(SeqEditCommands, ErrorCommands, MakethinCommands, LatticeBuilder):
    """State of one MAD-X session (variables, elements, sequences, beams)."""

    def __init__(self, strict: bool = False, cwd: str | os.PathLike | None = None,
                 cache: bool | str | os.PathLike | None = False):
        self.strict = strict
        self.cwd = Path(cwd) if cwd is not None else Path.cwd()
        #: the parse cache of files (:mod:`madcrab.madx.parse_cache`), or None
        self.parse_cache = resolve_cache(cache)
        # callbacks without a cycle interpreter <-> evaluator (see OwnerMethod)
        self.ev = Evaluator(OwnerMethod(self, "warn"), OwnerMethod(self, "attr_value"))
        self.elements: dict[str, ElemDef] = {}
        self.sequences: dict[str, SeqDef] = {}
        self.lines: dict[str, A.LineDef] = {}
        self.macros: dict[str, A.MacroDef] = {}
        self.beams: dict[str | None, dict] = {}
        self.options: dict[str, bool] = {"rbarc": True}
        self.used: str | None = None
        #: ``(sequence, range text, position)`` of the last USE with ``range=``
        self.use_range: tuple[str, str, tuple | None] | None = None
        self.current_seq: SeqDef | None = None
        self.edit_seq: SeqDef | None = None
        self.selected: list[dict] = []
        self.warning_list: list[str] = []
        self._warned_commands: set[str] = set()
        self._errors_reset()
        self._makethin_reset()
        self._warned_random = False
        self._warned_condition = False
        self._warned_solenoid_ks = False
        self._checked_attrs: set[tuple] = set()
        self._depth = 0
        self._drift_count = 0
        #: names of the files (and texts) read, in order
        self.files_read: list[str] = []
        #: their texts by name (the line an error shows)
        self._texts: dict[str, str] = {}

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

    def check_keywords(self, st: A.Command, keywords: dict[str, str] | None, owner: str,
                       what: str | Callable[[], str],
                       args: Iterable[A.Arg] | None = None) -> None:
        """Stop, as MAD-X does, at the first argument of ``st`` (or of ``args``) that is
        no keyword of MAD-X's definition ``keywords`` of command or class ``owner``
        (:func:`~madcrab.madx.dictionary.illegal_keywords`); ``what`` names the
        statement in the message (``"QUADRUPOLE 'q'"``; or a function that makes it, called
        only for the message). Nothing when ``keywords`` is None (no definition).

        Raises
        ------
        MadxKeywordError
            With file, line, column, the line, and the nearest attribute of ``owner``.
        """
        if keywords is None:
            return
        args = st.args if args is None else args
        for a in args:   # most statements: every argument a keyword (nothing to refuse)
            if a.name is None or a.name not in keywords:
                break
        else:
            return
        for a in illegal_keywords(args, keywords):
            if callable(what):
                what = what()
            word = a.name if a.name is not None else (a.text or str(a.value))
            hint = nearest(word, keywords)
            message = (f"illegal keyword: {word} ({what}; MAD-X {MADX_VERSION} stops here, "
                       f"\"illegal keyword\")")
            message += (f"; the nearest attribute of {owner.upper()} is {hint!r}" if hint
                        else f"; {owner.upper()} has no attribute like it")
            file, line, col = _where(a.pos or st.pos)
            text = self._texts.get(file) if file is not None else None
            source = None
            if text is not None and line is not None:
                from .parser import _source_line  # the parser's, imported when needed
                source = _source_line(text, line) or None
            raise MadxKeywordError(message, file, line, col, source, keyword=word,
                                   owner=owner, suggestion=hint)

    def _check_element_statement(self, st: A.Command, d: ElemDef, what: str) -> None:
        """MAD-X's check of an element statement's keywords against its base class."""
        self.check_keywords(st, element_keywords(d.base), d.base,
                            lambda: f"{what} of {d.base.upper()} {d.name!r}")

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
        self.files_read.append(filename)
        self._texts[filename] = text
        if not text.strip():
            self.warn(f"{filename} is empty", None, MadxFileError)
        if cached and self.parse_cache is not None:
            statements = self.parse_cache.parse(text, filename)
        else:
            from .parser import parse

            statements = parse(text, filename, whole_file=True)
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
                elif t is A.Ignored:  # MAD-X reads it and does not execute it
                    self.warn(st.message, st.pos, MadxSyntaxError)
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
            self._check_random(st.value, st.pos)
            ev.set_deferred(name, st.value, st.pos)
        else:
            if type(st.value) is float:
                v = st.value
            else:
                ev.reader = name
                try:
                    v = ev.eval(st.value)
                finally:
                    ev.reader = None
            if "int" in st.qualifiers and isinstance(v, float):
                v = float(int(v))
            ev.set_value(name, v, st.pos)
        if "const" in st.qualifiers:
            ev.const.add(name)

    def do_attr_assign(self, st: A.AttrAssign) -> None:
        """``obj->attr = expr`` and ``obj->attr := expr``: both evaluated now. MAD-X's
        ``enter_variable`` hands a name with ``->`` to ``set_sub_variable`` (mad_var.c),
        which computes the expression's value and stores only the value, for ``:=`` as
        well (``q->k1 := a; a = 2;`` leaves k1 at the old ``a``)."""
        obj = st.obj
        value = st.value if type(st.value) is float else self.ev.eval(st.value)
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
        keywords = element_keywords(d.base)
        if keywords is not None and st.attr not in keywords:
            self.warn(f"{obj}->{st.attr}: {st.attr!r} is no attribute of {d.base.upper()}; "
                      "MAD-X ignores the assignment (its value stays 0)", st.pos,
                      MadxElementError)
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
        """A condition of ``if``/``while``, as MAD-X's ``logic_expr`` (mad_eval.c) reads it.

        MAD-X reads the condition's tokens as ``simple1 op rest`` with ``op`` the first
        ``&&`` or ``||`` (inside parentheses too); a simple expression is one comparison
        (``== <> < > <= >=``) outside parentheses between two expressions, anything else
        is invalid (so ``if (1)`` and ``if ((a < b))`` are false). ``||``: true if
        ``simple1`` is not false (an invalid one counts as true), else ``rest``; ``&&``:
        false if ``simple1`` is false, else ``rest``. ``rest`` must itself be one
        comparison (a second ``&&``/``||`` makes it invalid, i.e. false).
        """
        if not self._warned_condition and calls_random(cond, without_arguments=True):
            self._warned_condition = True
            self.warn("ranf() or gauss() in an IF or WHILE condition: MAD-X 5.09 draws the "
                      "number there but does not compare it (measured: 'ranf() > 0' is "
                      "false, 'ranf() == 0' true, '1 + ranf()' neither 1 nor more); madcrab "
                      "compares the number it draws, so the branch may differ from "
                      "MAD-X's (the random numbers after it stay MAD-X's)", _first_pos(cond),
                      MadxUnsupportedError)
        toks: list = []
        _logic_tokens(cond, toks)
        i = next((k for k, t in enumerate(toks) if type(t) is str and t in ("&&", "||")),
                 None)
        if i is None:
            return self._simple_logic(toks) == 1
        tok = toks[i]
        first = self._simple_logic(toks[:i])
        rest = toks[i + 1:]
        if tok == "||":
            if first != 0:
                return True
        elif first == 0:
            return False
        return self._simple_logic(rest) == 1

    def _simple_logic(self, toks: list) -> int:
        """1, 0, or -1 (not one comparison outside parentheses between two expressions),
        as MAD-X's ``simple_logic_expr``."""
        depth = 0
        i = None
        for k, tok in enumerate(toks):
            if type(tok) is not str:
                continue
            if tok == "(":
                depth += 1
            elif tok == ")":
                depth -= 1
            elif depth == 0 and tok in _COMPARISONS:
                i = k
                break
        if i is None:
            return -1
        left, right = toks[:i], toks[i + 1:]
        if len(left) != 1 or len(right) != 1 or type(left[0]) is not tuple \
                or type(right[0]) is not tuple:
            return -1
        v = self.ev.eval(A.BinOp(tok, left[0][0], right[0][0]))
        if isinstance(v, list):
            raise MadxError(f"an array {v!r} is not a condition")
        return 1 if v else 0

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
        keywords = command_keywords(name)
        if keywords is not None and name not in self.elements:
            self.check_keywords(st, keywords, name, name.upper)
        if self.edit_seq is not None and name in _SEQEDIT_COMMANDS:
            getattr(self, "edit_" + name)(st)
            return
        if name == "select":
            flag = next((_name_arg(a) for a in st.args if a.name == "flag"), None)
            if flag == "seqedit":
                self.edit_select(st)  # MAD-X keeps the SEQEDIT selection across commands
                return
            if flag == "error":
                self.error_select_cmd(st)
                return
            if flag == "makethin":
                self.makethin_select_cmd(st)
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
                self.check_keywords(st, command_keywords("sequence"), "sequence",
                                    f"the placement of sequence {name!r}")
                self.place(seq, self.sequences[name], st, is_sequence=True)
                return
            if name in self.elements:
                self._check_element_statement(st, self.elements[name], "the placement")
                self.place(seq, self.elements[name], st)
                return
            if name in MADX_CLASSES:
                # MAD-X: a bare class in a sequence places an element named after it.
                self.define_element(A.Command(name, name, st.args, st.qualifiers, st.pos),
                                    seq, checked=False)
                return
        elif name in self.elements:
            d = self.elements[name]
            self._check_element_statement(st, d, "a re-statement")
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

    # ------------------------------------------------------------------ random numbers
    def _deferred(self, expr: object, pos) -> Deferred:
        """A deferred expression (``:=``), checked for random functions."""
        self._check_random(expr, pos)
        return Deferred(expr, pos)

    def _check_random(self, expr: object, pos, where: str = "a deferred expression") -> None:
        """Warn (once) where MAD-X draws random numbers that madcrab does not: in a
        deferred expression (MAD-X draws again at every evaluation) or a skipped command
        (it evaluates its arguments); MAD-X's stream is then further on than madcrab's."""
        if self._warned_random or not calls_random(expr):
            return
        self._warned_random = True
        self.warn(f"{where} calls a random function (ranf, gauss, tgauss): MAD-X draws "
                  "there as many times as it evaluates it, madcrab does not, so the random "
                  "numbers from here on differ from MAD-X's (immediate expressions before "
                  "this one have MAD-X's)", pos, MadxUnsupportedError)

    def cmd_eoption(self, st: A.Command) -> None:
        """EOPTION: ``SEED`` restarts MAD-X's random stream (MAD-X: ``init55`` of the value
        as a C int); ``ADD``: EALIGN adds to a node's errors instead of replacing them
        (MAD-X: set by an EOPTION that names it, else false until one does)."""
        add = next((a for a in st.args if a.name == "add"), None)
        if add is not None:
            v = add.value
            self.error_add = bool(v if isinstance(v, bool) else self.ev.eval(v))
            self._error_add_seen = True
        elif not self._error_add_seen:
            self.error_add = False
        for a in st.args:
            if a.name != "seed" or isinstance(a.value, (bool, str)):
                continue
            v = a.value if type(a.value) is float else self.ev.eval_number(a.value,
                                                                           a.pos or st.pos)
            if not math.isfinite(v):
                self.warn(f"EOPTION, SEED = {v}: not a number; the seed is unchanged",
                          a.pos or st.pos, MadxError)
                continue
            self.ev.random.seed(math.trunc(v))

    def skip(self, st: A.Command) -> None:
        for a in st.args:
            if not isinstance(a.value, (float, bool, str)):
                self._check_random(a.value, a.pos or st.pos,
                                   f"the skipped command {st.name.upper()}")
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
        """USE: the sequence (or line) to expand, and its ``range=a/b``: MAD-X's
        ``use_sequ`` and ``set_range`` (mad_seq.c, mad_select.c) keep the range of the
        USE that names a sequence (the next such USE drops it); TWISS then runs over the
        range alone (the lattice is the range: periodic over it, ``s`` from its start)."""
        self.node_errors = None   # MAD-X expands the sequence again, without its errors
        named = None
        text = None
        for a in st.args:
            if a.name in ("sequence", "period") or a.name is None:
                self.used = named = _name_arg(a)
            elif a.value is True and (a.name in self.sequences or a.name in self.lines):
                self.used = named = a.name  # ``use, lhcb1;``
            elif a.name == "range":
                text = _name_arg(a)
            elif a.name in ("survey", "survtest"):
                self.warn(f"USE, {a.name}= is ignored by madcrab", st.pos,
                          MadxUnsupportedError)
        if named is not None:
            self.use_range = (named, text, st.pos) if text else None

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
            return self._deferred(v, a.pos)
        return self.ev.eval(v)

    def _set_attr(self, d: ElemDef, attr: str, value, pos) -> None:
        """Set an attribute MAD-X's class of ``d`` has (the statement's keywords are
        checked before, :meth:`check_keywords`); warn once per class and attribute when
        no madcrab element reads it and it is not known to be without physics
        (:func:`~madcrab.madx.dictionary.kept_silently`)."""
        d.attrs[attr] = value
        key = (d.base, attr)
        if key in self._checked_attrs:
            return
        self._checked_attrs.add(key)
        cls = element_class(d.base)
        if cls is not None and attr not in cls.parameters and attr != "l" \
                and not kept_silently(d.base, attr):
            self.warn(f"attribute {attr!r} of {d.base.upper()} {d.name!r} is MAD-X's but "
                      "madcrab does not model it: kept, without its physics (warned once "
                      "per class and attribute)", pos, MadxElementError)

    def define_element(self, st: A.Command, seq: SeqDef | None, unknown: bool = False,
                       checked: bool = True) -> None:
        """Define (or re-state) the element of ``label: class, ...`` and place it when in
        a sequence; ``checked``: its keywords are MAD-X's check (False: a bare class in a
        sequence, which MAD-X skips, "statement illegal in this context")."""
        label, cls_name = st.label, st.name
        place_args = st.args
        if checked and not unknown:
            parent = self.elements.get(cls_name)
            base = parent.base if parent is not None else cls_name
            self.check_keywords(st, element_keywords(base), base,
                                lambda: f"the definition of {label!r}, a {base.upper()}")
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
                if a.name in _PLACEMENT_ARGS:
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
            if d.base == "solenoid" and d is not parent:
                self._solenoid_as_defined(d)
            if not unknown:
                self.check_length_rule(d, pos=st.pos)
            self.elements[label] = d
            self.ev.invalidate()
        if seq is not None:
            self.place(seq, d, st, args=place_args)

    def _solenoid_as_defined(self, d: ElemDef) -> None:
        """What MAD-X 5.09 makes of a SOLENOID when it is defined (``make_element``'s
        ``check_set_consistent_solenoid``, mad_elem.c, MAD-X pull request 1179), from
        the values at the definition (a parent's included):

        - thick (``l != 0``): ``ks`` becomes a value, its ``:=`` expression is dropped
          (``s: solenoid, l=1, ks:=a; a=2;`` keeps the old ``a``); ``ks = ksi / l`` when
          ``ks`` is 0 (``l=2, ksi=0.4`` is ``ks = 0.2``);
        - thin (``l = 0``) with ``ksi``: ``ks = ksi / lrad`` when ``lrad > 0`` (a given
          ``ks`` is replaced), ``lrad = ksi / ks`` when ``lrad`` is 0 (``ks`` keeps its
          expression), nothing for ``lrad < 0``; the thin map reads ``ks`` and ``ksi``.

        Measured with MAD-X 5.09.03 (cpymad): the values of ``ks``, ``ksi``, ``lrad``
        and the tunes (tests/test_other_labs.py). A later update (``s, ks:=a;``) keeps
        its expression: it is no definition.
        """
        attrs = d.attrs
        ev = self.ev

        def value(name: str) -> float:
            v = attrs.get(name, 0.0)
            v = ev.eval(v.expr) if type(v) is Deferred else v
            return float(v) if isinstance(v, (int, float)) else 0.0

        length, ks, ksi, lrad = value("l"), value("ks"), value("ksi"), value("lrad")
        if length != 0.0:
            if type(attrs.get("ks")) is Deferred and not self._warned_solenoid_ks:
                self._warned_solenoid_ks = True
                self.warn(f"SOLENOID {d.name!r}: its ks := expression is taken at its value "
                          f"at the definition ({ks:g}), as MAD-X 5.09 does (a later "
                          f"'{d.name}, ks := ...' keeps an expression; warned once)", d.pos,
                          MadxElementError)
            attrs["ks"] = ks if ks != 0.0 else ksi / length
        elif ksi != 0.0 and lrad > 0.0:
            attrs["ks"] = ksi / lrad
        elif ksi != 0.0 and ks != 0.0 and lrad == 0.0:
            attrs["lrad"] = ksi / ks

    def place(self, seq: SeqDef, target, st: A.Command, is_sequence: bool = False,
              args: list | None = None) -> None:
        """Place ``target`` in ``seq`` at the ``at`` (and ``from``) of ``args`` (default:
        all of ``st``'s)."""
        at = 0.0
        frm = None
        for a in st.args if args is None else args:
            if a.name == "at":
                v = a.value
                if type(v) is float:
                    at = v
                elif a.deferred:
                    at = self._deferred(v, a.pos or st.pos)
                else:
                    at = self.ev.eval_position(v, a.pos or st.pos)
            elif a.name == "from":
                frm = _name_arg(a)
                keywords = None if is_sequence else element_keywords(target.base)
                if keywords is not None and type(a.value) is not str and frm in keywords:
                    # decode_par ends a string value at a word that is a keyword of the
                    # class: FROM is read empty (measured, MAD-X 5.09: `p: q, at=7,
                    # from=e1;` stops at USE; from="e1" is read)
                    self.warn(f"from={frm}: {frm!r} is also an attribute of "
                              f"{target.base.upper()}, so MAD-X {MADX_VERSION} reads this "
                              "FROM as empty and stops when the sequence is expanded "
                              "(\"'from' reference to unknown element\"); madcrab too. Quote "
                              f"the name (from=\"{frm}\") or rename the element",
                              a.pos or st.pos, MadxNameError)
                    frm = ""
        if not is_sequence:
            self.check_length_rule(target, pos=st.pos)
            # MAD-X keeps the placement's at (and from) on the element: ``q->at``.
            target.attrs["at"] = at
            if frm is not None:
                target.attrs["from"] = frm
        seq.placements.append(Placement(target, at, frm, st.pos, is_sequence))
        seq.edited()
        seq.from_names = None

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


_COMPARISONS = frozenset({"==", "<>", "<", ">", "<=", ">="})
#: the arguments of an element statement in a sequence that place it
_PLACEMENT_ARGS = frozenset({"at", "from", "refpos"})


def _logic_tokens(x, out: list) -> None:
    """The tokens of a condition as MAD-X's ``logic_expr`` sees them: ``&&``, ``||``,
    comparisons, the parentheses written around them (``BinOp.paren``), and operands
    as 1-tuples ``(expression,)``, in source order."""
    if type(x) is A.BinOp and (x.op in _COMPARISONS or x.op in ("&&", "||")):
        if x.paren:
            out.append("(")
        _logic_tokens(x.left, out)
        out.append(x.op)
        _logic_tokens(x.right, out)
        if x.paren:
            out.append(")")
    else:
        out.append((x,))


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
    "extract": Interpreter.edit_extract,   # MAD-X reads it outside a SEQEDIT too
    "system": Interpreter.cmd_system,
    "eoption": Interpreter.cmd_eoption,
    "ealign": Interpreter.cmd_ealign,
    "efcomp": Interpreter.cmd_efcomp,
    "makethin": Interpreter.cmd_makethin,
}


__all__ = ["Interpreter"]


def __getattr__(name: str):
    """``load``/``loads`` live in :mod:`madcrab.madx.api`; still importable from here
    (imported on first use: ``api`` imports this module)."""
    if name in ("load", "loads"):
        from . import api

        return getattr(api, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
