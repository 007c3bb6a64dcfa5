"""Plain data produced by the MAD-X front end (:mod:`madcrab.madx.parser`).

The front end knows syntax only. It turns text into a flat list of statements; each
carries ``pos = (file, line, column)`` (1-based) so that any later error can point at the
source. Names are lower-cased (MAD-X is case-insensitive); string literals keep their case.

Expressions are trees of the node types below, or plain Python ``float`` for a number
literal (the common case, kept cheap), or ``str`` for a string literal.

Blocks that MAD-X keeps open across statements (``SEQUENCE ... ENDSEQUENCE``,
``SEQEDIT ... ENDEDIT``) are *not* nested here: they are ordinary commands in order and
the interpreter keeps the state. Only ``if``/``while`` bodies are nested, and macro bodies
are kept as raw text, because MAD-X substitutes macro arguments textually.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

Pos = tuple  # (file: str, line: int, column: int)

# a string (kept), a comment or a continuation mark ``&`` (each dropped)
_COMMENT_IN_TEXT = re.compile(r'("[^"\n]*"|\'[^\'\n]*\')|!.*|//.*|/\*[\s\S]*?\*/|&')


def clean_text(s: str) -> str:
    """Source text as MAD-X reads a value: comments and ``&`` removed (not inside a
    string), blanks stripped at both ends."""
    if "!" in s or "//" in s or "/*" in s or "&" in s:
        s = _COMMENT_IN_TEXT.sub(lambda m: m.group(1) or " ", s)
    return s.strip()


# --------------------------------------------------------------------------- expressions
@dataclass(slots=True)
class Var:
    """A variable, or a constant like ``pi``; ``name`` lower-case."""
    name: str
    pos: Pos | None = None


@dataclass(slots=True)
class Attr:
    """``obj->attr``: an attribute of an element, of a command (``beam->energy``) or
    ``beam%lhcb1->...``; both names lower-case."""
    obj: str
    attr: str
    pos: Pos | None = None


@dataclass(slots=True)
class Call:
    """A function call ``func(arg, ...)``: ``sqrt(x)``, ``table(twiss, ip1, betx)``."""
    func: str
    args: list
    pos: Pos | None = None


@dataclass(slots=True)
class BinOp:
    """``left op right``; op is one of ``+ - * / ^`` or, in conditions,
    ``< > <= >= == <> && ||``."""
    op: str
    left: object
    right: object
    #: a comparison or ``&&``/``||`` written inside its own parentheses (``(a < b)``):
    #: MAD-X's conditions (``logic_expr``) read those differently
    paren: bool = False


@dataclass(slots=True)
class Neg:
    """Unary minus (a unary plus is dropped by the front end)."""
    operand: object


@dataclass(slots=True)
class Array:
    """``{a, b, c}``: a list of expressions (``knl := {0, k1l}``)."""
    items: list


Expr = float | str | Var | Attr | Call | BinOp | Neg | Array


# --------------------------------------------------------------------------- statements
@dataclass(slots=True)
class Assign:
    """``[const|real|int|shared] name = expr;`` or ``name := expr;`` (deferred)."""
    name: str
    value: Expr
    deferred: bool
    qualifiers: tuple = ()
    pos: Pos | None = None


@dataclass(slots=True)
class AttrAssign:
    """``obj->attr = expr;`` or ``obj->attr := expr;``."""
    obj: str
    attr: str
    value: Expr
    deferred: bool
    pos: Pos | None = None


@dataclass(slots=True, eq=False, repr=False)
class Arg:
    """One argument of a command.

    - ``name=value`` / ``name:=value``: ``name`` set, ``deferred`` as written;
    - a bare flag ``chrom`` -> ``Arg("chrom", True)``, ``-rbarc`` -> ``Arg("rbarc", False)``
      (``flag=true/false`` also gives a bool);
    - a positional value (``value, a+b;``, ``system, "ls";``, ``exec, mymacro(1)``):
      ``name`` is None.

    ``text`` is the raw source text of the value as written (for file paths, ranges like
    ``#s/#e``, patterns and class names, where the expression form is not what is meant),
    :func:`clean_text` of it. The front end may leave it as ``written = (source, start,
    stop)``, the span of the file it comes from, cut when ``text`` is first read: few
    commands read it, and a big lattice has ~10^5 arguments.
    """
    name: str | None
    value: object
    deferred: bool = False
    written: object = None
    pos: Pos | None = None

    @property
    def text(self) -> str | None:
        w = self.written
        if type(w) is tuple:
            source, start, stop = w
            w = self.written = clean_text(source[start:stop])
        return w

    @text.setter
    def text(self, value: str | None) -> None:
        self.written = value

    def _fields(self) -> tuple:
        return (self.name, self.value, self.deferred, self.text, self.pos)

    def __eq__(self, other: object) -> bool:
        if other.__class__ is not Arg:
            return NotImplemented
        return self._fields() == other._fields()

    __hash__ = None  # mutable, as the other statements

    def __repr__(self) -> str:
        return ("Arg(name={!r}, value={!r}, deferred={!r}, text={!r}, pos={!r})"
                .format(*self._fields()))

    # pickled (the parse cache) and copied with the text cut, not the whole file
    def __getstate__(self) -> tuple:
        return self._fields()

    def __setstate__(self, state: tuple) -> None:
        self.name, self.value, self.deferred, self.written, self.pos = state


@dataclass(slots=True)
class Command:
    """``[label:] [qualifiers] name [, arg]* ;``.

    ``name`` is whatever stands after the label: a MAD-X class or command keyword
    (``quadrupole``, ``sequence``, ``endsequence``, ``beam``, ``call``, ``use``,
    ``twiss``, ``install``, ``system``, ...) or a user-defined element name (class
    inheritance ``qf1: qf, k1=...``, attribute update ``qf, k1=...`` or a placement
    ``qf, at=3;`` inside a sequence). The interpreter decides which.
    ``qualifiers`` holds ``shared`` / ``const`` / ... written before the name.
    """
    label: str | None
    name: str
    args: list = field(default_factory=list)
    qualifiers: tuple = ()
    pos: Pos | None = None


@dataclass(slots=True)
class LineItem:
    """One member of a LINE: ``name`` (or a nested list ``items``), repeated
    ``repeat`` times (``3*name``), reflected (``-name``), with arguments
    (``name(a, b)`` for a LINE with formal arguments)."""
    name: str | None
    items: list | None = None
    repeat: int = 1
    reflect: bool = False
    args: list | None = None


@dataclass(slots=True)
class LineDef:
    """``label[(params)]: line = (item, ...);``."""
    label: str
    params: tuple
    items: list
    pos: Pos | None = None


@dataclass(slots=True)
class If:
    """``if (c) {..} elseif (c) {..} else {..}``: ``branches`` is a list of
    ``(condition or None for else, [statements])``."""
    branches: list
    pos: Pos | None = None


@dataclass(slots=True)
class While:
    """``while (c) { body }``."""
    cond: Expr
    body: list
    pos: Pos | None = None


@dataclass(slots=True)
class MacroDef:
    """``name(p1, p2): macro = { body };``; the body is raw text (MAD-X substitutes
    arguments textually), ``body_pos`` the position of its first character."""
    name: str
    params: tuple
    body: str
    body_pos: Pos | None = None
    pos: Pos | None = None


@dataclass(slots=True)
class MacroCall:
    """``exec, name(args);`` or ``exec name(args);``; ``args`` are the raw texts."""
    name: str
    args: list
    pos: Pos | None = None


@dataclass(slots=True)
class Ignored:
    """A statement that MAD-X reads and does not execute, with the warning MAD-X gives
    (an illegal expression "NOT updated", an unclosed quote, a comment mark MAD-X reads
    as text, ``a -> b = 1`` with blanks): the interpreter warns with ``message``."""
    message: str
    pos: Pos | None = None


Statement = Ignored | Assign | AttrAssign | Command | LineDef | If | While | MacroDef | MacroCall
