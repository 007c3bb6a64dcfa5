"""MAD-X front end: text -> flat list of :mod:`madcrab.madx.ast` statements.

How command argument values are represented (``Arg.value`` / ``Arg.text``)
---------------------------------------------------------------------------
Every argument of a :class:`~madcrab.madx.ast.Command` is an :class:`~madcrab.madx.ast.Arg`.
``Arg.name`` is lower-case (or None for a positional value). ``Arg.text`` is the source
text of the value, as written, with surrounding blanks and comments removed and the case
kept; for a string literal it is the string's content without the quotes.

=====================  ===============================================  ===================
written                ``Arg.value``                                    ``Arg.text``
=====================  ===============================================  ===================
``l=1.5``              ``1.5``                                          ``"1.5"``
``k1:=kqf*2``          ``BinOp("*", Var("kqf"), 2.0)``, deferred=True   ``"kqf*2"``
``at=-3``              ``-3.0`` (a minus before a number is folded)     ``"-3"``
``file="dir/X.madx"``  ``"dir/X.madx"`` (str)                           ``"dir/X.madx"``
``file=lhc.seq``       ``Var("lhc.seq")``                               ``"lhc.seq"``
``class=quadrupole``   ``Var("quadrupole")``                            ``"quadrupole"``
``pattern="^mb\\."``   ``"^mb\\."`` (str)                               ``"^mb\\."``
``range=#s/#e``        ``BinOp("/", Var("#s"), Var("#e"))``             ``"#s/#e"``
``range=ip1/ip5``      ``BinOp("/", Var("ip1"), Var("ip5"))``           ``"ip1/ip5"``
``chrom`` (flag)       ``True``, name ``"chrom"``                       ``"chrom"``
``-rbarc``             ``False``, name ``"rbarc"``                      ``"-rbarc"``
``flag=true``          ``Var("true")`` (MAD-X: the interpreter decides)  ``"true"``
``value, a+b``         ``BinOp("+", ...)``, name None                   ``"a+b"``
``system, "ls"``       ``"ls"``, name None                              ``"ls"``
``column=name,s,betx`` ``["name", "s", "betx"]`` (list of str)          ``"name,s,betx"``
``deltap=-1e-3:1e-3``  ``None`` (not one expression)                    ``"-1e-3:1e-3"``
``expr= a = b``        ``None`` (a MATCH constraint equation)           ``"a = b"``
=====================  ===============================================  ===================

- Bare names are expressions (``Var``): the interpreter decides whether ``lhc.seq``,
  ``quadrupole`` or ``true`` is a variable, a file, a class or a boolean; ``text`` keeps
  the written form (MAD-X itself lower-cases unquoted text: use ``value.name`` for that).
- ``#s`` and ``#e`` are names (``Var("#s")``) so that ranges are ordinary expressions.
- List-valued parameters: ``column``, ``vaxis``, ``vaxis1`` .. ``vaxis4`` take the
  comma-separated names after them (as MAD-X does, up to the next ``name=``): the value is
  the list of lower-cased names (string literals keep their case), ``text`` joins their
  texts with ``,``. Everywhere else ``a, b`` are two arguments.
- Flags: a positional bare name is ``Arg(name, True)``, ``-name`` is ``Arg(name, False)``.

Other conventions
-----------------
- ``LineItem.args`` (``f(x, -y)`` in a LINE) is a list of ``LineItem``.
- ``MacroCall.args`` are the raw texts between the commas (case kept, stripped).
- ``MacroDef.body`` is the exact text between the outer braces.
- ``pos`` is ``(file, line, column)``, 1-based, on every statement and on ``Var``,
  ``Attr``, ``Call``; a Command's pos is that of its first token (label or name).
- ``if``: ``If.pos`` is the ``if`` keyword; ``while`` likewise.
- Statements that end with a closing brace (``if``/``while`` blocks, macro definitions)
  need no ``;`` after it (MAD-X accepts both); a ``;`` alone is an empty statement.

Syntax notes (checked against MAD-X 5.09 through cpymad)
---------------------------------------------------------
- A sign only starts an expression or a parenthesis: ``2*-3``, ``2^-1``, ``a+-b`` are
  syntax errors, as MAD-X refuses them; ``-2^2`` is -4 and ``2^3^2`` is 64 (left
  associative). ``1.d-3`` is 0.001; an exponent letter without digits is ignored
  (``1.5e`` is 1.5, which MAD-X does with a number broken across lines).
- ``line macro exec if elseif else while`` are reserved words; ``const real int shared``
  are keywords only before a declared name (else names, as in MAD-X).
- MAD-X's reading rules that are not the grammar's are in :func:`_parse`: lines read as
  ``get_stmt`` reads them (its comment rules, lines joined without a blank, an unclosed
  quote dropping input; :func:`_read_as_madx`), the incomplete last statement of a file,
  skipped commands read to their ``;``, an assignment whose value is not an expression
  ("NOT updated"). What MAD-X reads and does not execute becomes an
  :class:`~madcrab.madx.ast.Ignored` statement with MAD-X's warning. The first comma,
  ``: =`` and an exponent over two lines are in the grammar.
- ``a->b`` is an attribute only without blanks (MAD-X's ``pre_split``): ``a -> b`` in an
  expression is ``a - b``, ``a-> b`` an illegal expression; ``a -> b = 1;`` is ignored.
- ``BinOp.paren`` marks a comparison or ``&&``/``||`` written in its own parentheses
  (MAD-X's conditions read those as invalid).

Engines
-------
``parse`` uses the fast front end of :mod:`madcrab.madx._front_fast` (the grammar's own
scanner, lark's LALR tables and lark's callbacks around the transformer, replayed per
statement shape); ``MADCRAB_PURE_LARK=1`` switches to a plain ``Lark.parse`` with the
same grammar and transformer. Both give the same statements and the same error
positions (tests/test_grammar.py, tests/test_grammar_fuzz.py). CPU seconds for the
2.8 MB LHC ``lhc.seq`` (624k tokens) on the 2-core test machine (loaded, +-15%): lark
LALR building a tree 5.1; lark with this transformer during parsing 3.7; the same with
lark-cython 2.9; ``parse_file`` with the fast front end 0.7 (1.0 without pausing the
cyclic garbage collector; 72 shapes, so the shape memo being cold or warm hardly
matters). lark-cython is not used: the fast path does not run lark's loops, and
lark-cython needs its own token class.

Deviations from ast.py: none.
"""

from __future__ import annotations

import bisect
import hashlib
import io
import os
import pickle
import re
import threading
from pathlib import Path

import lark
from lark import Lark, Token, Transformer
from lark.exceptions import UnexpectedCharacters, UnexpectedEOF, UnexpectedInput, UnexpectedToken

from .._jit_cache import paused_gc
from ..errors import MadxFileError, MadxSyntaxError
from ._front_fast import FastFrontEnd, accepted_terminals
from ._kept import KeptCompilations
from ._kept import default_path as kept_compilations_path
from ._session import STRING_ATTRS
from .ast import (
    Arg,
    Array,
    Assign,
    Attr,
    AttrAssign,
    BinOp,
    Call,
    Command,
    If,
    Ignored,
    LineDef,
    LineItem,
    MacroCall,
    MacroDef,
    Neg,
    Var,
    While,
    clean_text,
)
from .commands import is_skipped_command

__all__ = ["parse", "parse_file", "grammar_path"]

# Parameters whose value is a comma-separated list of names (see the module docstring).
LIST_PARAMETERS = frozenset({"column", "vaxis", "vaxis1", "vaxis2", "vaxis3", "vaxis4"})


# ------------------------------------------------------------------------------ grammar
def grammar_path() -> Path:
    """Path of ``madx.lark``: inside the installed package, else the source tree's."""
    here = Path(__file__).resolve().parent.parent  # .../madcrab
    installed = here / "grammar" / "madx.lark"
    if installed.is_file():
        return installed
    return here.parent / "grammar" / "madx.lark"


# --------------------------------------------------------------------------- pre-scan
# Macro bodies nest braces: find them here, keep their text aside and blank them (keeping
# newlines so lines stay right); the grammar then sees `macro = {   }`.
_SKIP = r'"[^"\n]*"|\'[^\'\n]*\'|/\*[\s\S]*?\*/|//[^\n]*|![^\n]*'
# `name[(params)]: macro [=] {`: the MACRO keyword (group 1) right after the colon
_MACRO_START = re.compile(_SKIP + r"|:\s*(macro)(?![a-z0-9_.$%])\s*=?\s*\{", re.IGNORECASE)
_BRACES = re.compile(_SKIP + r"|([{}])")
_OPEN_COMMENT = re.compile(_SKIP + r"|(/\*)")
_NOT_NEWLINE = re.compile(r"[^\n]")


def _line_col(text: str, offset: int) -> tuple[int, int]:
    line = text.count("\n", 0, offset) + 1
    return line, offset - text.rfind("\n", 0, offset)


def _source_line(text: str, line: int) -> str:
    lines = text.split("\n")
    return lines[line - 1] if 0 < line <= len(lines) else ""


def _blank_macro_bodies(text: str, filename: str) -> tuple[str, dict]:
    """Return the text with macro bodies blanked and ``{offset of 'macro': (body, body_pos)}``."""
    bodies: dict = {}
    if "macro" not in text.lower():  # 7x faster than a case-blind search of the word
        return text, bodies
    pieces = []
    last = 0
    pos = 0
    while True:
        m = _MACRO_START.search(text, pos)
        if m is None:
            break
        if m.group(1) is None:  # a string or comment: skip it
            pos = m.end()
            continue
        open_at = m.end() - 1
        depth = 0
        close_at = None
        for b in _BRACES.finditer(text, open_at):
            brace = b.group(1)
            if brace == "{":
                depth += 1
            elif brace == "}":
                depth -= 1
                if depth == 0:
                    close_at = b.start()
                    break
        if close_at is None:
            line, col = _line_col(text, open_at)
            raise MadxSyntaxError("unclosed '{' of a macro body: no matching '}'",
                                  filename, line, col, _source_line(text, line))
        body = text[open_at + 1:close_at]
        line, col = _line_col(text, open_at + 1)
        bodies[m.start(1)] = (body, (filename, line, col))
        pieces.append(text[last:open_at + 1])
        pieces.append(_NOT_NEWLINE.sub(" ", body))
        last = close_at
        pos = close_at + 1
    pieces.append(text[last:])
    return "".join(pieces), bodies


# ------------------------------------------------------------------------ transformer
class _Names(tuple):
    """The names of ``quals`` and ``params`` (a type of its own: tokens are tuples too)."""

    __slots__ = ()


class _NotExpr:
    """A command value that is not one expression (kept as raw text only)."""

    __slots__ = ()


_NOT_EXPR = _NotExpr()


def _to_float(s: str) -> float:
    try:
        return float(s)
    except ValueError:  # Fortran exponent 1.d-3; a bare exponent letter 1.5e is ignored;
        # an exponent over two lines (1.5e / -3)
        s = "".join(s.split()).lower().replace("d", "e")
        return float(s[:-1] if s.endswith("e") else s)


def _unquoted(text: str, start: int = 0):
    """``(offset, character, depth)`` of each character of ``text[start:]`` outside
    strings (quotes not included); ``depth`` counts the parentheses open after the
    character (a ``(`` counted, a ``)`` already closed)."""
    depth, quote = 0, None
    for k in range(start, len(text)):
        c = text[k]
        if quote:
            if c == quote:
                quote = None
            continue
        if c in "\"'":
            quote = c
            continue
        if c == "(":
            depth += 1
        elif c == ")":
            depth -= 1
        yield k, c, depth


def _split_macro_args(raw: str) -> list:
    inner = raw[1:-1]
    if not inner.strip():
        return []
    args, start = [], 0
    for i, c, depth in _unquoted(inner):
        if c == "," and depth == 0:
            args.append(inner[start:i].strip())
            start = i + 1
    args.append(inner[start:].strip())
    return args


class _Current:
    """Per-parse state shared by the callbacks (set by :func:`_parse` under the lock)."""

    file = "<string>"


def _members(items) -> list:
    """A LINE's members without the tokens MAD-X drops (``li_number``)."""
    return [it for it in items if it is not None]


def _pos(tok) -> tuple:
    """``(file, line, column)`` of a token, 1-based (lark's line/column convention)."""
    return (_Current.file, tok[3], tok[4])


def _expr_or_none(v):
    return None if v is _NOT_EXPR else v


def _neg(x):
    # A minus before a number literal is folded into the number.
    if type(x) is float:
        return -x
    return Neg(x)


class _IllegalExpression(Exception):
    """An expression MAD-X reads as illegal (raised by a callback at ``offset``)."""

    def __init__(self, offset: int, message: str):
        super().__init__(message)
        self.offset = offset


def _glued(a, b) -> bool:
    """Token ``b`` follows token ``a`` without a blank."""
    return a[2] + len(a[1]) == b[2]


def _attr(name, arrow, attr):
    """``name->attr``. MAD-X (pre_split, mad_parse.c) keeps ``name->attr`` one token only
    without blanks; ``name -> attr`` is the token ``->``, read as a minus (checked with
    cpymad: ``x = q1 -> k1`` is ``q1 - k1``); with a blank on one side only the
    expression is illegal (``q1-> k1`` is two operands in a row)."""
    before = _glued(name, arrow)
    after = _glued(arrow, attr)
    if before and after:
        return Attr(name[1].lower(), attr[1].lower(), (_Current.file, name[3], name[4]))
    if not before and not after:
        return BinOp("-", Var(name[1].lower(), (_Current.file, name[3], name[4])),
                     Var(attr[1].lower(), (_Current.file, attr[3], attr[4])))
    raise _IllegalExpression(arrow[2], "'->' with a blank on one side only")


_LOGIC_OPS = frozenset({"<", ">", "<=", ">=", "==", "<>", "&&", "||"})


def _paren(x):
    """``( x )``: a comparison or ``&&``/``||`` is marked as written in parentheses."""
    if type(x) is BinOp and x.op in _LOGIC_OPS:
        return BinOp(x.op, x.left, x.right, True)
    return x


# Callbacks that are one expression of their children ``{0}``, ``{1}``, ...: the fast
# front end inlines them in its compiled replays; the methods below are made from the
# same text, so both engines run the same code.
_TEMPLATES = {
    "number": "_to_float({0}[1])",
    "string": "{0}[1][1:-1]",
    "var": "Var({0}[1].lower(), (_Current.file, {0}[3], {0}[4]))",
    "attr": "_attr({0}, {1}, {2})",
    "paren": "_paren({0})",
    "neg": "_neg({0})",
    "op_add": "BinOp('+', {0}, {1})",
    "op_sub": "BinOp('-', {0}, {1})",
    "op_mul": "BinOp('*', {0}, {1})",
    "op_div": "BinOp('/', {0}, {1})",
    "op_pow": "BinOp('^', {0}, {1})",
    "op_cmp": "BinOp({1}[1], {0}, {2})",
    "op_and": "BinOp('&&', {0}, {1})",
    "op_or": "BinOp('||', {0}, {1})",
    "empty": "None",
    # name=value: Arg.written temporarily holds the offset where the value starts (filled
    # in by _fill_args)
    "arg_named": "Arg({0}[1].lower(), _expr_or_none({2}), {1}[0] == 'DEFER', "
                 "{1}[2] + len({1}[1]), (_Current.file, {0}[3], {0}[4]))",
}


def _template_namespace() -> dict:
    return {"_to_float": _to_float, "_Current": _Current, "_neg": _neg, "Var": Var, "Attr": Attr,
            "BinOp": BinOp, "Arg": Arg, "_expr_or_none": _expr_or_none, "_attr": _attr,
            "_paren": _paren}


# Callbacks of the left-recursive list rules (``arglist: COMMA arg? | arg0 | arglist
# COMMA arg?``): the result is the children in order, with a first child made by the
# same callback spliced in. The fast front end builds such a list at compile time, as one
# list display of the statement's children, instead of one call per element.
_SPLICED = ("arglist",)


_SPLICED_BODY = """
    first = c[0]
    if type(first) is list:  # the rule's own result: the list so far
        first.extend(c[1:])
        return first
    return c
"""


def _template_methods(cls):
    """Add a method ``name(self, c)`` for each template (children ``c[0]``, ``c[1]``...)
    and each spliced list rule."""
    namespace = _template_namespace()
    for name, template in _TEMPLATES.items():
        arity = len(set(re.findall(r"\{(\d+)\}", template)))
        body = template.format(*[f"c[{i}]" for i in range(arity)])
        exec(f"def {name}(self, c):\n    return {body}\n", namespace)
        setattr(cls, name, namespace[name])
    for name in _SPLICED:
        exec(f"def {name}(self, c):{_SPLICED_BODY}", namespace)
        setattr(cls, name, namespace[name])
    cls.TEMPLATES = _TEMPLATES
    cls.TEMPLATE_NAMESPACE = _template_namespace()
    cls.SPLICED = frozenset(_SPLICED)
    return cls


@_template_methods
class _ToAst(Transformer):
    """Callbacks run by the LALR parser at each reduction (no parse tree is built).

    Per-parse state (``src``, ``bodies``, ``end``, and :class:`_Current`) is set by
    :func:`_parse` under a lock. Tokens are accessed through ``.type``, ``.value`` and
    ``.start_pos``, ``.line``, ``.column`` only, which lark's ``Token`` and the fast front
    end's ``Tok`` share.
    """

    def __init__(self):
        super().__init__(visit_tokens=False)
        self.src = ""
        self.bodies = {}
        self.end = 0

    @property
    def file(self):
        return _Current.file

    # -- lexer callback ---------------------------------------------------------------
    def on_end_token(self, tok):
        """Record where a ';' or '}' starts: the end of a command's last argument.

        LALR reduces a command when this token is the look-ahead, so the lexer has just
        produced it (parser-side terminal callbacks would run only after the reduction).
        """
        self.end = tok[2]
        return tok

    def on_end_lark_token(self, tok):
        """:meth:`on_end_token` for lark's own lexer (makes the Tok first)."""
        self.end = tok.start_pos
        return _to_tok(tok)

    # -- expressions (the simple ones are _TEMPLATES) -----------------------------------
    def exprlist(self, c):
        if len(c) == 1:
            return c
        items = c[0]
        items.append(c[2])
        return items

    def call(self, c):
        t = c[0]
        return Call(t[1].lower(), c[1] if len(c) > 1 else [], _pos(t))

    def array(self, c):
        return Array(c[0] if c else [])

    # -- statements -------------------------------------------------------------------
    def start(self, c):
        return c[0] if c else []

    def stmt_list(self, c):
        if len(c) == 1:
            return [] if c[0] is None else c
        items = c[0]
        if c[1] is not None:
            items.append(c[1])
        return items

    def empty(self, c):
        return None

    def quals(self, c):
        return _Names(t[1].lower() for t in c)

    def assign(self, c):
        if len(c) == 4:
            quals, t, eq, value = c
        else:
            quals = ()
            t, eq, value = c
        if type(value) is str:  # MAD-X (enter_variable, mad_var.c): a string is illegal
            return Ignored(_not_updated(self.src[t[2]:self.end]), _pos(t))
        return Assign(t[1].lower(), value, eq[0] == "DEFER", tuple(quals), _pos(t))

    def attr_assign(self, c):
        t, arrow, attr = c[0], c[1], c[2]
        if not (_glued(t, arrow) and _glued(arrow, attr)):
            # MAD-X: `q1 -> k1 = 1` is not `q1->k1` (pre_split): "statement not recognised"
            return Ignored("statement not recognised: "
                           f"{' '.join(self.src[t[2]:self.end].split())} (MAD-X reads "
                           "'->' as one name only without blanks)", _pos(t))
        return AttrAssign(t[1].lower(), attr[1].lower(), c[4], c[3][0] == "DEFER",
                          _pos(t))

    def arg_pos(self, c):
        v = c[0]
        tv = type(v)
        if tv is Var:
            return Arg(v.name, True, False, None, v.pos)
        if tv is Neg and type(v.operand) is Var:
            return Arg(v.operand.name, False, False, None, v.operand.pos)
        return Arg(None, v, False, None, None)

    # the first argument written without its comma (see the grammar): Arg.written holds the
    # offset where the argument starts, as for arg_named (filled in by _fill_args)
    def arg0_flag(self, c):
        t = c[0]
        return Arg(t[1].lower(), True, False, t[2], _pos(t))

    def arg0_off(self, c):
        t = c[0]
        return Arg(t[1].lower(), False, False, t[2] - 1, _pos(t))

    def arg0_string(self, c):
        t = c[0]
        return Arg(None, t[1][1:-1], False, t[2], _pos(t))

    def arg0_number(self, c):
        t = c[0]
        return Arg(None, _to_float(t[1]), False, t[2], _pos(t))

    def value_colon(self, c):
        return _NOT_EXPR

    def value_equation(self, c):
        return _NOT_EXPR

    def _fill_args(self, c):
        """Arguments from ``c`` = COMMA, arg, COMMA, arg, ... (``,,`` allowed; the first
        argument may come without its comma): fill in their texts, each from where it
        starts to the next comma (the last one: to the end of the statement)."""
        src = self.src
        args = []
        comma = last = None
        start = 0
        for a in c:
            if type(a) is not Arg:  # a comma: it ends the text of the argument before it
                if last is not None:
                    _set_text(last, src, start, a[2])
                    last = None
                comma = a
                continue
            start = a.written
            if start is None:  # positional: from after the comma
                start = comma[2] + len(comma[1])
                if a.pos is None:
                    a.pos = _pos_after(comma)
            last = a
            args.append(a)
        if last is not None:
            _set_text(last, src, start, self.end)
        if len(args) > 1:
            for a in args:
                if a.name in LIST_PARAMETERS and a.value is not None:
                    return _merge_lists(args)
        return args

    def command(self, c):
        n = len(c)
        if type(c[0]) is _Names:  # qualifiers
            quals, t = c[0], c[1]
            args = c[2] if n == 3 else None
        else:
            quals, t = (), c[0]
            args = c[1] if n == 2 else None
        return Command(None, t[1].lower(), self._fill_args(args) if args else [],
                       tuple(quals), _pos(t))

    def labelled(self, c):
        # [quals] label ":" [quals] name [arglist]
        quals = ()
        i = 0
        if type(c[0]) is _Names:
            quals = c[0]
            i = 1
        label = c[i]
        if type(c[i + 1]) is not _Names and c[i + 1][0] == "COMMA":  # `label, : name`
            i += 1
        if type(c[i + 1]) is _Names:
            quals = quals + c[i + 1]
            i += 1
        t = c[i + 1]
        args = c[i + 2] if len(c) > i + 2 else None
        return Command(label[1].lower(), t[1].lower(),
                       self._fill_args(args) if args else [], tuple(quals), _pos(label))

    def params(self, c):
        return _Names(t[1].lower() for t in c)

    def line_def(self, c):
        t = c[0]
        if type(c[1]) is _Names:
            params, items = c[1], c[4:]  # name params LINE (= or :=) items
        else:
            params, items = (), c[3:]
        return LineDef(t[1].lower(), tuple(params), _members(items), _pos(t))

    def li_name(self, c):
        return LineItem(c[0][1].lower())

    def li_call(self, c):
        return LineItem(c[0][1].lower(), None, 1, False, _members(c[1:]))

    def li_group(self, c):
        return LineItem(None, _members(c))

    def li_number(self, c):
        # expand_line (mad_seq.c) keeps only the tokens that start with a letter: a number
        # that is no repetition count is dropped, as MAD-X 5.09 does (without a message)
        return None

    def li_reflect(self, c):
        # expand_line inverts a bracket when the token before it is `-`: `--x` is `-x`
        # (the bracket of `-(-x)` is another one: that is `x`)
        item = c[0]
        if item is not None:   # `-3`: the dropped number
            item.reflect = True
        return item

    def li_repeat(self, c):
        tok, item = c
        if item is None:   # `2*3`: the count and the dropped number
            return None
        if not item.reflect and item.repeat == 1:
            # the simple repetition of expand_line copies the one token after `*`: in
            # `n*-x` the `-` (the reflected item is there once), in `n*m*x` the `m` (x is
            # there m times)
            item.repeat = int(_to_float(tok[1]))
        return item

    def macro_def(self, c):
        t = c[0]
        has_params = type(c[1]) is _Names
        params = tuple(c[1]) if has_params else ()
        kw = c[2] if has_params else c[1]  # MACRO keyword: the pre-scan keyed the body by it
        # (not found by the pre-scan only if a comment hides it, so the body is `{}`)
        body, body_pos = self.bodies.get(kw[2], ("", None))
        return MacroDef(t[1].lower(), params, body, body_pos, _pos(t))

    def exec_call(self, c):
        t = c[0]
        name = c[1]
        raw = clean_text(self.src[(name[2] + len(name[1])):self.end])
        args = _split_macro_args(raw) if raw.startswith("(") else []
        return MacroCall(name[1].lower(), args, _pos(t))

    def body(self, c):
        if not c:
            return []
        if type(c[0]) is list:
            items = c[0]
            if len(c) == 2:
                items.append(c[1])
            return items
        return c

    def if_block(self, c):
        t = c[0]
        branches = []
        i = 0
        n = len(c)
        while i < n:
            kind = c[i][0]
            if kind == "ELSE":
                branches.append((None, c[i + 1]))
                i += 2
            else:  # IF / ELSEIF
                branches.append((c[i + 1], c[i + 2]))
                i += 3
        return If(branches, _pos(t))

    def while_block(self, c):
        t = c[0]
        return While(c[1], c[2], _pos(t))


def _set_text(a: Arg, src: str, start: int, stop: int) -> None:
    """The text of argument ``a``, written at ``src[start:stop]``: left as that span,
    cut when read (``Arg.text``); a string's now, as it is the string itself when
    written with its quotes."""
    if type(a.value) is str:
        text = clean_text(src[start:stop])
        a.written = a.value if text[:1] in "\"'" else text
    else:
        a.written = (src, start, stop)


def _pos_after(tok) -> tuple:
    file, line, column = _pos(tok)
    return (file, line, column + 1)


def _merge_lists(args: list) -> list:
    """``column=name,s,betx``: fold the positional names after a list parameter into it."""
    out = []
    current = None
    for a in args:
        if a.name is not None and a.name in LIST_PARAMETERS and a.value is not None:
            v = a.value
            item = v.name if type(v) is Var else v if type(v) is str else None
            if item is None:
                out.append(a)
                current = None
                continue
            a.value = [item]
            current = a
            out.append(a)
        elif current is not None and (a.value is True or (a.name is None
                                                           and type(a.value) is str)):
            current.value.append(a.name if a.value is True else a.value)
            current.text += "," + a.text
        else:
            current = None
            out.append(a)
    return out


# ----------------------------------------------------------------------------- parser
_lock = threading.Lock()
_engines: dict = {}


#: lark's options for the grammar (both engines)
_LARK_OPTIONS = dict(parser="lalr", lexer="basic", g_regex_flags=re.IGNORECASE,
                     maybe_placeholders=True, cache=False)


def tables_path() -> Path:
    """Path of the LALR tables shipped next to the grammar (:func:`write_lalr_tables`)."""
    return grammar_path().with_name("madx_lalr.pickle")


def _tables_key(grammar: str) -> str:
    """What LALR tables are made from: the grammar's text, lark's version, the options."""
    made_from = f"{grammar}\0lark {lark.__version__}\0{sorted(_LARK_OPTIONS.items())}"
    return hashlib.sha256(made_from.encode()).hexdigest()


def write_lalr_tables(path: str | os.PathLike | None = None) -> Path:
    """Compute lark's LALR tables of the grammar and write them (default
    :func:`tables_path`), keyed by :func:`_tables_key`.

    The package ships them so that a process reads them (5 ms) instead of computing
    them (80-100 ms of every process's first parse). ``tests/test_grammar.py`` checks
    that the shipped ones are the grammar's; after editing the grammar, run
    ``python -c "from madcrab.madx.parser import write_lalr_tables as w; w()"``.
    """
    grammar = grammar_path().read_text()
    saved = io.BytesIO()
    Lark(grammar, **_LARK_OPTIONS).save(saved)
    path = Path(path) if path is not None else tables_path()
    path.write_bytes(pickle.dumps({"key": _tables_key(grammar), "lark": saved.getvalue()},
                                  protocol=4))
    return path


def _lark_parser(grammar: str, transformer) -> Lark:
    """lark's parser of ``grammar`` with ``transformer``: from the shipped tables if they
    were made from this grammar, lark and options, else computed."""
    try:
        shipped = pickle.loads(tables_path().read_bytes())
        if shipped["key"] == _tables_key(grammar):
            # lark's own way of reading saved tables (Lark.load, with a transformer)
            return Lark.__new__(Lark)._load(io.BytesIO(shipped["lark"]),
                                            transformer=transformer)
    except Exception:  # noqa: BLE001 - missing or unreadable: computed below
        pass
    return Lark(grammar, transformer=transformer, **_LARK_OPTIONS)


def _build() -> tuple:
    """The process-wide lark parser, its transformer and the fast front end (built once).

    The fast front end reads the grammar's terminals, LALR table and callbacks from this
    Lark object; the plain-lark engine (the reference) is built on first use only.
    """
    if not _engines:
        grammar = grammar_path().read_text()
        transformer = _ToAst()
        lark_parser = _lark_parser(grammar, transformer)
        _engines["grammar"] = grammar
        _engines["transformer"] = transformer
        _engines["fast"] = FastFrontEnd(lark_parser, transformer.on_end_token, transformer,
                                        KeptCompilations(kept_compilations_path()))
        _name_anonymous_terminals(lark_parser.terminals)
    return _engines["transformer"], _engines["fast"]


def _lark_engine():
    """``Lark.parse`` with the same grammar and transformer (built on first use)."""
    if "lark" not in _engines:
        transformer = _engines["transformer"]
        fast = _engines["fast"]
        # The callbacks index tokens as tuples (type, value, start, line, column): the
        # fast front end makes plain tuples; lark's lexer gets a callback making tokens
        # that index the same way.
        callbacks = {name: _to_tok for name in fast.terminal_names}
        callbacks["SEMICOLON"] = callbacks["RBRACE"] = transformer.on_end_lark_token
        _engines["lark"] = Lark(_engines["grammar"], transformer=transformer,
                                lexer_callbacks=callbacks, **_LARK_OPTIONS)
    return _engines["lark"]


class _LarkTok(Token):
    """lark's Token (its lexer insists on one) that indexes like the fast front end's
    token tuples ``(type, value, start_pos, line, column)``, which the callbacks use."""

    __slots__ = ()

    def __getitem__(self, i):
        return (self.type, self.value, self.start_pos, self.line, self.column)[i]


def _to_tok(t) -> _LarkTok:
    return _LarkTok.new_borrow_pos(t.type, t.value, t)


def _default_engine() -> str:
    return "lark" if os.environ.get("MADCRAB_PURE_LARK") else "fast"


def parse(text: str, filename: str = "<string>", whole_file: bool = False) -> list:
    """Parse MAD-X text into a flat list of statements (:mod:`madcrab.madx.ast`).

    Parameters
    ----------
    text : str
        MAD-X source.
    filename : str
        Name used in positions and error messages.
    whole_file : bool
        The text is a whole file, read as MAD-X reads a file: an incomplete last
        statement (no ``;`` on or after its last line) is dropped, not an error.

    Returns
    -------
    list of Statement

    Raises
    ------
    MadxSyntaxError
        On any syntax error, with file, line, column, the source line and what was
        expected there.
    """
    return _parse(text, filename, _default_engine(), whole_file)


def _parse(text: str, filename: str, engine: str, whole_file: bool = False) -> list:
    """:func:`parse` with a chosen engine: ``"fast"`` (shape replay) or ``"lark"``
    (plain ``Lark.parse``); both give the same statements and errors.

    MAD-X's reading rules that are not a grammar's (the same for both engines):

    - lines are read as ``get_stmt`` (mad_cmd.c) reads them, see :func:`_read_as_madx`:
      its comment rules (quirks included), physical lines joined without a blank, an
      unclosed quote dropping the input to the end of the line that ends the input
      buffer;
    - ``whole_file``: text after the last line that completes a statement (ends with
      ``;`` or ``}``) is dropped, as ``get_stmt`` drops an incomplete buffer at the end
      of a file (``return`` without ``;`` on the last line is not read);
    - a skipped command (:data:`~madcrab.madx.commands.SKIPPED_COMMANDS`, not a SEQEDIT
      ``select``) whose arguments do not parse is read to its ``;`` and kept without
      arguments: MAD-X reads what such commands take (``pattern=MB\\.``, ``title=IP1:
      beta* = ...``, ``format=28.16g``), which madcrab never executes;
    - an assignment whose value is not an expression (``x = 1 y = 2;``, two statements
      fused by a missing ``;``; ``x = 2 ** 3;``; ``x = "abc";``) is not executed: MAD-X
      warns "illegal expression, expression NOT updated" (``enter_variable``,
      mad_var.c) and goes on; the statement becomes an :class:`~madcrab.madx.ast.Ignored`.

    What MAD-X reads and does not execute is kept as ``Ignored`` statements (the
    interpreter gives MAD-X's warning); at the top level they stand in source order.
    """
    if not isinstance(text, str):
        raise MadxSyntaxError(f"MAD-X text must be a str, not {type(text).__name__}",
                              filename)
    if "\x00" in text:
        at = text.index("\x00")
        raise MadxSyntaxError("not a text file (it holds binary data: NUL bytes)", filename,
                              *_line_col(text, at))
    original = text
    text, ignored = _read_as_madx(text, filename)
    if whole_file:
        text = _complete_statements(text)
    for _ in range(_MAX_RETRIES):
        try:
            statements = _parse_once(text, filename, engine, original)
            break
        except _Retry as retry:
            text = retry.text
            if retry.ignored is not None:
                ignored.append(retry.ignored)
    else:
        statements = _parse_once(text, filename, engine, original)
    if "-#" in text and _DANGLING_HOLE.search(text):
        statements = [_fill_holes(st) for st in statements]
    if ignored:
        statements = _merge_ignored(statements, ignored)
    return statements


class _Retry(Exception):
    """A syntax error that MAD-X's reading rules resolve: parse ``text`` instead (and
    keep the ``Ignored`` statement, if any)."""

    def __init__(self, text: str, ignored=None):
        super().__init__()
        self.text = text
        self.ignored = ignored


def _merge_ignored(statements: list, ignored: list) -> list:
    """``statements`` with the ``Ignored`` ones put in source order (by line, column)."""
    def key(st):
        pos = getattr(st, "pos", None)
        return (pos[1] or 0, pos[2] or 0) if pos else (0, 0)

    ignored = sorted(ignored, key=key)
    out = []
    k = 0
    for st in statements:
        here = key(st)
        while k < len(ignored) and key(ignored[k]) < here:
            out.append(ignored[k])
            k += 1
        out.append(st)
    out.extend(ignored[k:])
    return out


def _not_updated(statement: str) -> str:
    return ("illegal expression, expression NOT updated for the following : "
            + " ".join(statement.split()))


# ------------------------------------------------------------------ reading like get_stmt
_WORD_CHARS = frozenset("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_.$%")
_QUOTE = r'"[^"]*(?:"|$)|\'[^\']*(?:\'|$)'
_OUTSIDE_QUOTES = {mark: re.compile(_QUOTE + "|(" + re.escape(mark) + ")")
                   for mark in ("//", "!", "/*", "*/")}
_MARKS = re.compile(_QUOTE + r"|(//|!|/\*|\*/)")
_ANY_QUOTE = re.compile("[\"']")
_LEADING_WORD = re.compile(r"[ \t]*([a-z0-9_.$%]+)", re.IGNORECASE)


def _find(line: str, mark: str) -> int:
    """MAD-X's ``mystrstr``/``mystrchr`` (mad_str.c): ``mark`` outside quotes, or -1."""
    if '"' not in line and "'" not in line:
        return line.find(mark)
    for m in _OUTSIDE_QUOTES[mark].finditer(line):
        if m.group(1):
            return m.start(1)
    return -1


def _strip_comments(line: str, in_comment: bool) -> tuple[str, bool]:
    """One physical line as ``get_stmt`` (mad_cmd.c) keeps it: comments blanked (same
    length), and whether a ``/*`` comment is still open after it.

    MAD-X's rules, quirks included: the first ``//`` or ``!`` cuts the line if both are
    there (wherever a ``/*`` is), else the one before any ``/*``; only the first
    ``/* */`` of a line is removed, and the ``/*`` and ``*/`` are then found without
    regard to quotes (``remove_range``); closing a comment does not look for another
    ``/*`` on that line.
    """
    n = len(line)
    cc, ex, st = _find(line, "//"), _find(line, "!"), _find(line, "/*")
    if cc >= 0 and ex >= 0:
        line = line[:min(cc, ex)]
    elif cc >= 0 and (st < 0 or cc < st):
        line = line[:cc]
    elif ex >= 0 and (st < 0 or ex < st):
        line = line[:ex]
    if in_comment:
        if _find(line, "*/") < 0:
            return " " * n, True
        k = line.find("*/") + 2
        line = " " * k + line[k:]
        in_comment = False
    elif _find(line, "/*") >= 0:
        if _find(line, "*/") < 0:
            line = line[:_find(line, "/*")]
            in_comment = True
        else:
            a, b = line.find("/*"), line.find("*/")
            if 0 <= a < b:
                line = line[:a] + " " * (b + 2 - a) + line[b + 2:]
    return line.ljust(n), in_comment


def _scan_quotes(line: str, carry: str | None) -> tuple[str | None, int]:
    """The quote character a line leaves open (``carry``: the one open before it, MAD-X
    joins the lines), and the column where it opened on this line (-1: before)."""
    i = 0
    if carry:
        k = line.find(carry)
        if k < 0:
            return carry, -1
        i = k + 1
    while True:
        m = _ANY_QUOTE.search(line, i)
        if m is None:
            return None, -1
        k = line.find(m.group(), m.end())
        if k < 0:
            return m.group(), m.start()
        i = k + 1


def _read_as_madx(text: str, filename: str) -> tuple[str, list]:
    """``text`` as MAD-X's ``get_stmt`` and ``pro_input`` (mad_cmd.c, mad_eval.c) read it,
    in text of the same lines and columns for the grammar, and the ``Ignored``
    statements that this makes:

    - comments are blanked by MAD-X's rules (:func:`_strip_comments`); a comment mark
      that MAD-X then reads as text (a ``!`` or ``//`` after a ``/* */`` on the same
      line, a second ``/* */``) makes its statement (to the next ``;``) one MAD-X does not
      execute ("statement not recognised" or an illegal expression): it is blanked and
      warned about; a ``/*`` never closed makes the rest of the text a comment (warned);
    - a quote left open on a line: MAD-X finds no ``;`` outside quotes in the rest of
      the input buffer, which ends with the first line that ends with ``;``, and drops
      it from the start of that statement (``pro_input``); so does madcrab, with a
      warning (a string continued on the next line is not read: an error as before);
    - physical lines are joined without a blank (``supp_lt``, mad_str.c): where a line
      ends with a name or number character and the next non-blank line starts with one,
      they are one token (``real`` / ``const x = 1`` is ``realconst x = 1``; ``x = a`` /
      ``b`` is ``x = ab``); the joined piece is moved to the end of the first line.
    """
    ignored: list = []
    if "!" not in text and "/" not in text and '"' not in text and "'" not in text:
        lines = None
    else:
        lines = text.split("\n")
        in_comment = False
        opened_at = None
        marks = []  # (line index, column) of comment marks MAD-X reads as text
        quotes = []  # (line, column) of a quote left open, line ending the buffer
        carry = None  # the quote character left open by the lines before
        carry_at = None
        joins = []  # (line opening a string, line closing it, column of the close)
        for i, line in enumerate(lines):
            if in_comment or "!" in line or "/" in line:
                was_open = in_comment
                kept, in_comment = _strip_comments(line, in_comment)
                if in_comment and not was_open:
                    opened_at = (i, _find(line, "/*"))
                if "!" in kept or "/" in kept:
                    for m in _MARKS.finditer(kept):
                        if m.group(1):
                            marks.append((i, m.start(1), m.group(1)))
                lines[i] = kept
                line = kept
            if carry or '"' in line or "'" in line:
                before = carry
                carry, col = _scan_quotes(line, carry)
                if before and not (carry == before and col < 0):
                    # the string open since line carry_at closes on this line
                    joins.append((carry_at[0], i, line.find(before)))
                if col >= 0:
                    carry_at = (i, col)
            if carry and line.rstrip().endswith(";"):  # the input buffer ends here
                quotes.append((carry_at[0], carry_at[1], i))
                carry = None
        if in_comment and opened_at is not None:
            # get_stmt reaches the end of the file inside the comment: the input buffer
            # (from the line after the last one that ended with ';') is never processed
            j = opened_at[0]
            k = j - 1
            while k >= 0 and not lines[k].rstrip().endswith(";"):
                k -= 1
            dropped = any(lines[m].strip() for m in range(k + 1, j + 1))
            for m in range(k + 1, j + 1):
                lines[m] = " " * len(lines[m])
            ignored.append(Ignored(
                "unclosed comment: '/*' without '*/'; MAD-X reads the rest as a comment"
                + (f" and drops the statements from line {k + 2} on" if dropped else ""),
                (filename, opened_at[0] + 1, opened_at[1] + 1)))
        if marks or quotes:
            _drop_statements(lines, marks, quotes, ignored, filename)
        for i, j, close in joins:
            _join_string(lines, i, j, close)
    if lines is None:
        if "\n" not in text:
            return text, ignored
        lines = text.split("\n")
    _join_lines(lines)
    return "\n".join(lines), ignored


_CONDITION_HEAD = re.compile(r"(?:if|elseif|else|while)(?![a-z0-9_.$%])", re.IGNORECASE)
_SEPARATORS_Q = re.compile(r'"[^"\n]*"|\'[^\'\n]*\'|([;{}])')


def _drop_statements(lines: list, marks: list, quotes: list, ignored: list,
                     filename: str) -> None:
    """Blank the statements that a comment mark read as text or an open quote makes
    MAD-X skip (see :func:`_read_as_madx`), and warn."""
    text = "\n".join(lines)
    starts = [0]
    for line in lines[:-1]:
        starts.append(starts[-1] + len(line) + 1)
    seps = [m.start(1) for m in _SEPARATORS_Q.finditer(text) if m.group(1)]

    def statement_start(at: int) -> int:
        k = bisect.bisect_left(seps, at)
        return seps[k - 1] + 1 if k else 0

    regions = []
    edits = []  # (start, end, same-length replacement)
    for i, col, mark in marks:
        at = starts[i] + col
        k = bisect.bisect_right(seps, at)
        end = seps[k] if k < len(seps) and text[seps[k]] == ";" else None
        begin = statement_start(at)
        begin += len(text[begin:at]) - len(text[begin:at].lstrip())
        if _CONDITION_HEAD.match(text, begin):
            edit = _mark_in_condition(text, begin, at, len(mark))
            if edit is not None:
                edits.append(edit)
                line, col = _line_col(text, begin)
                ignored.append(Ignored(
                    f"'{mark}' after a '/* */' on line {i + 1} is not a comment for MAD-X "
                    "(get_stmt): in the condition, its comparison is illegal (MAD-X: "
                    "\"illegal if construct set false\")", (filename, line, col)))
            # after the condition's ')' MAD-X reads the text as nothing: a comment
            continue
        line_def = _LINE_HEAD.match(text, begin)
        if line_def is not None and end is not None:
            close = _matching_paren(text, line_def.end() - 1)
            if close is not None and at < close:
                # inside a LINE's list, make_line reads the mark as a separator
                edits.append((at, at + len(mark), "," + " " * (len(mark) - 1)))
            elif close is not None:
                # after the list: MAD-X warns "statement not recognised: !" and reads the
                # names after it as more members of the LINE: the ')' moves to the end
                rest = text[close + 1:at] + text[at + len(mark):end]
                new_text = ("," + rest.rstrip() + ")").ljust(end - close)
                edits.append((close, end, new_text))
                line, col = _line_col(text, at)
                ignored.append(Ignored(f"statement not recognised: {mark} ('{mark}' after "
                                       f"a '/* */' on line {i + 1} is not a comment for "
                                       "MAD-X, get_stmt; the names after it are members "
                                       "of the LINE, as MAD-X's make_line reads them)",
                                       (filename, line, col)))
            continue
        if end is None:
            continue  # to the end of the text: the incomplete last statement
        if _stops_madx(text, begin, at):
            line, col = _line_col(text, at)
            raise MadxSyntaxError(
                f"'{mark}' after a '/* */' on this line is not a comment for MAD-X "
                "(get_stmt): it is read into the arguments of this statement (an "
                "element's or OPTION), where MAD-X 5.09 stops (\"illegal format\", "
                "\"illegal keyword\")", filename,
                line, col, lines[line - 1] if line - 1 < len(lines) else None)
        regions.append((begin, end, f"'{mark}' after a '/* */' on line {i + 1} is not a "
                        "comment for MAD-X (get_stmt): statement not recognised, "
                        "skipped: " + " ".join(text[begin:end].split())))
    for i, col, j in quotes:
        at = starts[i] + col
        end = starts[j] + len(lines[j].rstrip())
        begin = statement_start(at)
        begin += len(text[begin:at]) - len(text[begin:at].lstrip())
        regions.append((begin, end, f"unclosed quote on line {i + 1}: MAD-X drops the "
                        f"input from this statement to the end of line {j + 1}"))
    regions.sort()
    chars = list(text)
    for a, b, repl in edits:
        chars[a:b] = list(repl)
    done = -1
    for begin, end, message in regions:
        if begin < done:
            continue
        for k in range(begin, end):
            if chars[k] != "\n":
                chars[k] = " "
        done = end
        line, col = _line_col(text, begin)
        ignored.append(Ignored(message, (filename, line, col)))
    lines[:] = "".join(chars).split("\n")


_LINE_HEAD = re.compile(r"[a-z_.$][a-z0-9_.$%]*\s*(?:\([^()]*\)\s*)?:\s*line\s*:?\s*=\s*\(",
                        re.IGNORECASE)
_LOGIC_SPLIT = re.compile(r"&&|\|\|")
_COMPARISON = re.compile(r"==|<>|<=|>=|<|(?<!-)>")


def _matching_paren(text: str, open_at: int) -> int | None:
    """Offset of the ``)`` closing the ``(`` at ``open_at`` (strings skipped), or None."""
    for k, c, depth in _unquoted(text, open_at):
        if c == ")" and depth == 0:
            return k
    return None


#: MAD-X commands that are not elements (for :func:`_stops_madx`)
_COMMAND_WORDS = frozenset("""
call return exit stop quit use beam resbeam sequence endsequence seqedit endedit system
flatten cycle reflect install remove move replace extract exec macro if elseif else while
""".split())
_STATEMENT_HEAD = re.compile(
    r"(?:([a-z_.$][a-z0-9_.$%]*)\s*,?\s*:(?!\s*=)\s*)?([a-z_.$][a-z0-9_.$%]*)",
    re.IGNORECASE)


def _stops_madx(text: str, begin: int, at: int) -> bool:
    """A comment mark MAD-X reads as text at ``at`` in the statement at ``begin`` makes
    MAD-X 5.09 stop when the statement is an element's (a definition ``q:
    quadrupole, ... ! x``, an update ``q, k1 = 1 ! x``, a placement ``q, at = 2 ! x``
    in a sequence) or an OPTION: the text lands in a parameter's value ("illegal format
    near: k1", measured with cpymad). Not for assignments (MAD-X: "NOT updated") and
    other commands (a BEAM reads ``particle=proton ! x`` as the name ``proton!x``)."""
    if _ASSIGN_HEAD.match(text, begin):
        return False
    m = _STATEMENT_HEAD.match(text, begin)
    if m is None or m.end() > at:
        return False
    label, word = m.group(1), m.group(2).lower()
    if word in ("line", "macro") or (label is None and (word in _COMMAND_WORDS
                                                        or is_skipped_command(word))):
        return False
    return True


def _mark_in_condition(text: str, begin: int, at: int, width: int):
    """A comment mark MAD-X reads as text at ``at`` inside the condition of the
    ``if``/``while`` at ``begin``: its tokens make the simple expression they stand in
    illegal (``logic_expr``: "illegal if construct set false"). The same-length edit
    ``(start, end, text)`` that makes madcrab read it so (the comparison becomes a
    ``+``, the text from the mark to the next ``&&``, ``||`` or the closing ``)`` is
    blanked: an expression without a comparison, invalid), or None when the mark is
    not inside the condition's parentheses."""
    open_at = text.find("(", begin)
    close = _matching_paren(text, open_at) if open_at >= 0 else None
    if close is None or not open_at < at < close:
        return None
    seg_start = open_at + 1
    for m in _LOGIC_SPLIT.finditer(text, open_at + 1, at):
        seg_start = m.end()
    nxt = _LOGIC_SPLIT.search(text, at, close)
    seg_end = nxt.start() if nxt else close
    piece = list(text[seg_start:seg_end])
    for k in range(at - seg_start, len(piece)):
        if piece[k] != "\n":
            piece[k] = " "
    head = text[seg_start:at]
    depth = 0
    for k, c in enumerate(head):
        depth += (c == "(") - (c == ")")
        if depth == 0:
            m = _COMPARISON.match(head, k)
            if m:
                piece[k:m.end()] = list("+" + " " * (m.end() - k - 1))
                break
    return seg_start, seg_end, "".join(piece)


def _join_string(lines: list, i: int, j: int, close: int) -> None:
    """A string opened on line ``i`` and closed at column ``close`` of line ``j``: MAD-X
    joins the lines without the blanks at their ends (``get_stmt``, ``supp_lt``:
    ``"rect`` / ``angle"`` is ``"rectangle"``); the continuation is moved to line ``i``
    and blanked where it was (the rest of line ``j`` keeps its columns)."""
    pieces = [lines[k].strip() for k in range(i + 1, j)]
    pieces.append(lines[j][:close + 1].lstrip())
    for k in range(i + 1, j):
        lines[k] = " " * len(lines[k])
    lines[j] = " " * (close + 1) + lines[j][close + 1:]
    lines[i] = lines[i].rstrip() + "".join(pieces)


def _join_lines(lines: list) -> None:
    """MAD-X joins physical lines without a blank (``supp_lt``): a name or number at the
    end of a line continues on the next non-blank line; that piece is moved up."""
    prev = None  # the last line with content, if it ends with a name or number character
    for i, line in enumerate(lines):
        stripped = line.strip()
        if not stripped:
            continue
        if prev is not None and stripped[0] in _WORD_CHARS:
            m = _LEADING_WORD.match(line)
            word = m.group(1)
            lines[prev] = lines[prev].rstrip() + word
            line = lines[i] = line[:m.start(1)] + " " * len(word) + line[m.end(1):]
            stripped = line.strip()
            if not stripped:
                continue  # the whole line moved up: the previous line goes on
        prev = i if stripped[-1] in _WORD_CHARS else None


_MAX_RETRIES = 1000
_COMMENT_OR_STRING = r'"[^"\n]*"|\'[^\'\n]*\'|/\*[\s\S]*?\*/|//[^\n]*|![^\n]*'
_LINE_COMMENT = re.compile(r'("[^"\n]*"|\'[^\'\n]*\')|!.*|//.*|/\*.*?\*/')
_SEPARATOR = re.compile(_COMMENT_OR_STRING + r"|([;{}])")
_GAP = re.compile(r"(?:\s+|!.*|//.*|/\*[\s\S]*?\*/)*")
_HEAD = re.compile(r"(?:[a-z_$#.][a-z0-9_.$%]*\s*,?\s*:(?!\s*=)\s*)?([a-z_][a-z0-9_.$%]*)",
                   re.IGNORECASE)


def _complete_statements(text: str) -> str:
    """``text`` without what follows its last complete statement line (see :func:`_parse`)."""
    end = len(text)
    while end > 0:
        start = text.rfind("\n", 0, end) + 1
        content = text[start:end]
        if "!" in content or "/" in content:
            content = _LINE_COMMENT.sub(lambda m: m.group(1) or "", content)
        content = content.rstrip()
        if content:
            if content[-1] in ";}":
                break
        end = start - 1
    end = max(end, 0)
    if end >= len(text) or not text[end:].strip():
        return text
    kept = text[:end]
    if "*/" in text[end:] and _unclosed_comment(kept) is not None:
        return text  # the cut would fall inside a /* */ comment: keep all
    return kept + _NOT_NEWLINE.sub(" ", text[end:])


def _statement_start(text: str, where: int) -> int:
    """Offset after the last ``;``, ``{`` or ``}`` before ``where`` (strings, comments
    skipped)."""
    start = 0
    for m in _SEPARATOR.finditer(text, 0, where):
        if m.group(1):
            start = m.end()
    return start


def _statement_end(text: str, start: int):
    for m in _SEPARATOR.finditer(text, start):
        if m.group(1) == ";":
            return m.start()
        if m.group(1):
            return None
    return None


_ASSIGN_HEAD = re.compile(r"(?:(?:const|real|int|shared)\s+)*[a-z_$][a-z0-9_.$%]*"
                          r"(?:->[a-z_][a-z0-9_.$%]*)?\s*(?::\s*)?=(?!=)", re.IGNORECASE)


#: ``->name`` after a blank, glued to the name, then the end of an operand list
_DANGLING = re.compile(r"(?<=[ \t])->(?=[a-z_][a-z0-9_.$%]*\s*(?:[;)]|$))",
                       re.IGNORECASE)
#: the hole a dangling ``->`` leaves in the text (``-#name``, same length)
_DANGLING_HOLE = re.compile(r"(?<=[ \t])-#[a-z_][a-z0-9_.$%]*", re.IGNORECASE)


def _dangling_arrow(text: str, where: int) -> str | None:
    """``x = a ->b;`` (a blank before ``->`` only): MAD-X's pre_split makes ``->b`` a
    token that its expression reader (polish_expr, mad_eval.c) takes as a binary minus
    with no right operand; its stack evaluation (polish_value) then gives ``-a`` (an
    operator that finds one operand takes 0 as the other: ``10 + a ->b`` is
    ``-(10 + a)``, ``1 + (a ->b)`` is ``0 + (1 - a)``; checked with MAD-X 5.09). Where
    such an arrow stands at ``where`` and ends its operand list, the text with the hole
    ``-#b`` (same length) in its place, which :func:`_fill_holes` evaluates as MAD-X
    does; else None (followed by an operator or operand, MAD-X's expression is illegal:
    "NOT updated")."""
    if text.startswith("->", where) and _DANGLING.match(text, where):
        return text[:where] + "-#" + text[where + 2:]
    return None


def _is_hole(x) -> bool:
    return type(x) is Var and x.name.startswith("#")


def _has_hole(x) -> bool:
    if _is_hole(x):
        return True
    if type(x) is BinOp:
        return _has_hole(x.left) or _has_hole(x.right)
    if type(x) is Neg:
        return _has_hole(x.operand)
    if type(x) is Call:
        return any(_has_hole(a) for a in x.args)
    return False


def _holes_evaluated(x):
    """An expression with holes (:func:`_dangling_arrow`) as MAD-X's polish_value
    evaluates it: its operators in reverse Polish order on a stack, a hole pushing
    nothing and an operator that finds fewer operands than it takes using 0."""
    ops: list = []

    def post(node):
        if type(node) is BinOp:
            post(node.left)
            post(node.right)
            ops.append(node)
        elif type(node) is Neg:
            post(node.operand)
            ops.append(node)
        elif type(node) is Call:
            for a in node.args:
                post(a)
            ops.append(node)
        elif not _is_hole(node):
            ops.append(("value", node))

    post(x)
    stack: list = []

    def pop():
        return stack.pop() if stack else 0.0

    for op in ops:
        if type(op) is tuple:
            stack.append(op[1])
        elif type(op) is BinOp:
            right = pop()
            stack.append(BinOp(op.op, pop(), right))
        elif type(op) is Neg:
            stack.append(Neg(pop()))
        else:
            args = [pop() for _ in op.args][::-1]
            stack.append(Call(op.func, args, op.pos))
    return pop()


def _fill_holes(node):
    """``node`` (a statement or expression) with every expression that holds a hole of
    :func:`_dangling_arrow` replaced by its MAD-X evaluation (:func:`_holes_evaluated`)."""
    if type(node) in (BinOp, Neg, Call, Var):
        return _holes_evaluated(node) if _has_hole(node) else node
    if isinstance(node, list):
        return [_fill_holes(v) for v in node]
    if isinstance(node, tuple):
        return tuple(_fill_holes(v) for v in node)
    if hasattr(node, "__dataclass_fields__"):
        for f in node.__dataclass_fields__:
            v = getattr(node, f)
            if isinstance(v, (list, tuple)) or hasattr(v, "__dataclass_fields__"):
                setattr(node, f, _fill_holes(v))
    return node


_BARE_PATTERN = re.compile(r"(pattern\s*=\s*)([^\"'\s,;][^,;\s]*)", re.IGNORECASE)
_BLANKS = re.compile(r"[ \t]")


def _quoted_pattern(args: str) -> str | None:
    """The arguments of a SELECT whose PATTERN is a bare regular expression (``pattern=
    mqy\\.``, as MAD-X reads it: a string to the comma) with the pattern quoted, two
    blanks after it dropped so that the text keeps its length (offsets and lines), or
    None (no bare pattern, or no two blanks to drop). SELECT, FLAG=MAKETHIN and
    FLAG=ERROR execute it."""
    m = _BARE_PATTERN.search(args)
    if m is None:
        return None
    rest = args[m.end():]
    blanks = [b.start() for b in _BLANKS.finditer(rest)][:2]
    if len(blanks) < 2:
        return None
    for i in reversed(blanks):
        rest = rest[:i] + rest[i + 1:]
    return args[:m.start()] + m.group(1) + '"' + m.group(2) + '"' + rest


def _recover(text: str, where: int, filename: str):
    """The text MAD-X's reading rules make of ``text`` with a syntax error at offset
    ``where`` (or None: the error stands), and the ``Ignored`` statement it makes."""
    start = _statement_start(text, where)
    head_at = _GAP.match(text, start).end()
    head = _HEAD.match(text, head_at)
    if head is not None and head.end(1) <= where:
        name = head.group(1).lower()
        stop = _statement_end(text, head.end(1))
        if name == "select" and stop is not None and \
                (quoted := _quoted_pattern(text[head.end(1):stop])) is not None:
            return text[:head.end(1)] + quoted + text[stop:], None
        if is_skipped_command(name) and stop is not None and \
                not (name == "select" and "seqedit" in text[head.end(1):stop].lower()):
            return (text[:head.end(1)] + _NOT_NEWLINE.sub(" ", text[head.end(1):stop])
                    + text[stop:]), None
    # a quoted string value ends where the next argument begins, comma or not
    if (fixed := _after_string_value(text, start, where)) is not None:
        return fixed, None
    # a string value of several words, unquoted: MAD-X joins them
    if (fixed := _joined_words_value(text, start, where)) is not None:
        return fixed, None
    # an assignment whose value is not an expression: MAD-X's "NOT updated"
    assign = _ASSIGN_HEAD.match(text, head_at)
    if assign is not None and assign.end() <= where:
        stop = _statement_end(text, assign.end())
        if stop is not None and stop >= where:
            line, col = _line_col(text, head_at)
            return (text[:head_at] + _NOT_NEWLINE.sub(" ", text[head_at:stop]) + text[stop:],
                    Ignored(_not_updated(text[head_at:stop]), (filename, line, col)))
    return None, None


#: ``name = "string"`` (or ``:=``) ending right before offset ``where``: a string-valued
#: argument, then what follows it (anchored at the end by :func:`_after_string_value`)
_STRING_ARG_BEFORE = re.compile(
    r"[,\s][a-z_][a-z0-9_.$%]*\s*:?\s*=\s*(?:\"[^\"\n]*\"|'[^'\n]*')\s*$", re.IGNORECASE)
#: the argument after it: ``name =`` or ``name :=``
_NAMED_ARG_AT = re.compile(r"[a-z_][a-z0-9_.$%]*\s*(?::\s*)?=(?!=)", re.IGNORECASE)


def _after_string_value(text: str, start: int, where: int) -> str | None:
    """``text`` with a comma put before offset ``where`` when a quoted string value ends
    there and the next argument (``name =`` or ``name :=``) follows without a comma
    (``type="H20"E1:=0``), or None.

    MAD-X reads a string parameter's value up to the next token that is one of the
    command's parameter names, dropping the commas before it (``decode_par``, string
    case, mad_cmdpar.c); the commas between parameters are optional (``scan_in_cmd``,
    mad_cmdin.c). A number parameter's value must end at a comma (``l=1 k1=2`` is
    MAD-X's "illegal format"), so only a string value ends this way. madcrab knows no
    command's parameters here: it takes ``name =`` after the closing quote for one (a
    name that is no parameter MAD-X would append to the string: left an error).
    """
    if not _NAMED_ARG_AT.match(text, where):
        return None
    if not _STRING_ARG_BEFORE.search(text, start, where):
        return None
    return text[:where] + "," + text[where:]


#: ``name = word`` (or ``:=``) of a string attribute (``STRING_ATTRS``), its value
#: unquoted, ending right before offset ``where`` with a blank (a second word follows)
_WORDS_ARG_BEFORE = re.compile(
    r"[,\s]([a-z_][a-z0-9_.$%]*)\s*:?\s*=\s*([^\s\"',;=:]+)[ \t]+$", re.IGNORECASE)
#: where the words end: ``;``, a quote or comment mark, the next argument (``name =``,
#: ``name :=``, the comma before it included), or the end of the text
_WORDS_END = re.compile(r"\s*,?\s*[a-z_][a-z0-9_.$%]*\s*(?::\s*)?=(?!=)|[;\"'!{}]|//|/\*|$",
                        re.IGNORECASE)
_WHOLE_NAME = re.compile(r"(?:[a-z_$#]|\.(?![0-9]))[a-z0-9_.$%]*", re.IGNORECASE)


def _joined_words_value(text: str, start: int, where: int) -> str | None:
    """``text`` with the unquoted words of a string attribute's value joined into one
    value (``type=high gradient`` is ``type=highgradient``), or None.

    MAD-X reads a string parameter's value as its tokens up to the next token that is one
    of the command's parameter names, joined without blanks, the commas before that name
    dropped (``decode_par``, string case, mad_cmdpar.c; the statement is lower-cased
    outside quotes): ``type=a b, c, tilt=0.1`` is ``"ab,c"``. madcrab knows no command's
    parameters here: the next parameter is a ``name =`` (or ``name :=``), and only the
    attributes that are strings (``STRING_ATTRS``) read words; the text keeps its length.
    """
    m = _WORDS_ARG_BEFORE.search(text, start, where)
    if m is None or m.group(1).lower() not in STRING_ATTRS:
        return None
    vstart = m.start(2)
    end = _WORDS_END.search(text, where)
    vend = end.start() if end is not None else len(text)
    words = text[vstart:vend]
    if "\n" in words.rstrip():
        return None   # a statement over lines: left to the error
    joined = "".join(words.split()).rstrip(",").lower()
    value = joined if _WHOLE_NAME.fullmatch(joined) else '"' + joined + '"'
    if end is not None and end.group()[:1] not in ";\"'!{}/" and end.group() and \
            "," not in end.group():
        value += ","   # the next argument, written without its comma
    # the value takes the room of the words and of the blanks after them; only where it
    # is longer (quotes, a comma) does the rest of the line move
    rest = text[vend:]
    room = len(words) + len(rest) - len(rest.lstrip(" \t"))
    if len(value) > room:
        return text[:vstart] + value + rest.lstrip(" \t")
    return text[:vstart] + value.ljust(room) + rest.lstrip(" \t")


def _parse_once(text: str, filename: str, engine: str, original: str | None = None) -> list:
    # The statements are acyclic (reference counting frees them), but creating ~10^6
    # objects makes the cyclic collector run often over the growing tree: 0.3 of 1.1 s
    # on the LHC sequence. It is paused while parsing and restored after.
    with paused_gc():
        return _parse_once_unpaused(text, filename, engine, original)


def _parse_once_unpaused(text: str, filename: str, engine: str, original: str | None) -> list:
    try:
        with _lock:
            tr, fast = _build()
            lark_parser = _lark_engine() if engine == "lark" else None
            blanked, bodies = _blank_macro_bodies(text, filename)
            _Current.file = filename
            tr.src = blanked
            tr.bodies = bodies
            tr.end = 0
            try:
                if engine == "fast":
                    return fast.parse(blanked)
                return lark_parser.parse(blanked)
            finally:
                tr.src = ""
                tr.bodies = {}
    except MadxSyntaxError:
        raise
    except UnexpectedInput as err:
        where = _error_offset(err, text)
        if where is not None and (hole := _dangling_arrow(text, where)) is not None:
            raise _Retry(hole) from None
        fixed, ignored = _recover(text, where, filename) if where is not None else (None, None)
        if fixed is not None and fixed != text:
            raise _Retry(fixed, ignored) from None
        raise _syntax_error(err, text, filename, original) from None
    except _IllegalExpression as err:
        if (hole := _dangling_arrow(text, err.offset)) is not None:
            raise _Retry(hole) from None
        fixed, ignored = _recover(text, err.offset, filename)
        if fixed is not None and fixed != text:
            raise _Retry(fixed, ignored) from None
        line, col = _line_col(text, err.offset)
        raise MadxSyntaxError(f"illegal expression: {err}", filename, line, col,
                              _source_line(original or text, line)) from None
    except RecursionError:
        raise MadxSyntaxError("expression nested too deeply", filename) from None
    except Exception as err:  # never let a lark or internal error escape
        line = getattr(err, "line", None)
        col = getattr(err, "column", None)
        raise MadxSyntaxError(f"cannot parse: {err}", filename,
                              line if isinstance(line, int) and line > 0 else None,
                              col if isinstance(col, int) and col > 0 else None) from None


def _error_offset(err, text: str):
    tok = getattr(err, "token", None)
    if tok is not None and getattr(tok, "type", None) != "$END":
        return tok.start_pos
    pos = getattr(err, "pos_in_stream", None)
    if isinstance(pos, int) and 0 <= pos < len(text):
        return pos
    return None


def parse_file(path) -> list:
    """Read and parse a MAD-X file; positions carry ``str(path)`` as the file name.

    Raises
    ------
    MadxFileError
        The file cannot be read.
    MadxSyntaxError
        The text is not MAD-X.
    """
    try:
        with open(path, encoding="utf-8", errors="replace") as f:
            text = f.read()
    except OSError as err:
        raise MadxFileError(f"cannot read file: {err.strerror or err}", str(path)) from None
    return parse(text, str(path), whole_file=True)


# ------------------------------------------------------------------------------ errors
_READABLE = {
    "SEMICOLON": "';'", "COMMA": "','", "COLON": "':'", "SET": "'='", "DEFER": "':='",
    "LPAR": "'('", "RPAR": "')'", "LBRACE": "'{'", "RBRACE": "'}'", "MINUS": "'-'",
    "PLUS": "'+'", "STAR": "'*'", "SLASH": "'/'", "CIRCUMFLEX": "'^'",
    "ARROW": "'->'", "CMP": "a comparison",
    "NAME": "a name", "NUMBER": "a number", "STRING": "a string",
    "CONST": "'const'", "REAL": "'real'", "INT": "'int'", "SHARED": "'shared'",
    "LINE": "'line'", "MACRO": "'macro'", "EXEC": "'exec'", "IF": "'if'",
    "ELSEIF": "'elseif'", "ELSE": "'else'", "WHILE": "'while'",
    "$END": "the end of the input",
}
_OPERATORS = {"PLUS", "MINUS", "STAR", "SLASH", "CIRCUMFLEX", "CMP"}


def _name_anonymous_terminals(terminals) -> None:
    """lark names ``||`` and ``&&`` ``__ANON_n``: say what they are in messages."""
    for t in terminals:
        if t.name.startswith("__ANON") and t.pattern.value in ("||", "&&"):
            _READABLE[t.name] = f"'{t.pattern.value}'"
            _OPERATORS.add(t.name)
_EXPR_START = {"NAME", "NUMBER", "STRING", "LPAR", "LBRACE", "MINUS", "PLUS"}


def _readable_expected(expected) -> str:
    names = set(expected)
    parts = []
    if len(names & _OPERATORS) >= 3:
        names -= _OPERATORS
        parts.append("an operator")
    if len(names & _EXPR_START) >= 4:
        names -= _EXPR_START
        parts.append("an expression")
    order = ["SEMICOLON", "COMMA", "RPAR", "RBRACE", "SET", "DEFER", "COLON"]
    ordered = [n for n in order if n in names] + sorted(n for n in names if n not in order)
    parts += [_READABLE.get(n, n) for n in ordered if not n.startswith("_")]
    if not parts:
        return "nothing"
    if len(parts) == 1:
        return parts[0]
    return ", ".join(parts[:-1]) + " or " + parts[-1]


def _found(tok) -> str:
    kind = tok.type
    if kind == "$END":
        return "the end of the input"
    value = tok.value
    if kind == "NAME":
        return f"the name '{value}'"
    if kind == "NUMBER":
        return f"the number {value}"
    if kind == "STRING":
        return f"the string {value}"
    return f"'{value}'"


def _accepts(err) -> set:
    """What could really come next at a parse error (both engines)."""
    accepts = getattr(err, "madcrab_accepts", None)
    if accepts is None:
        expected = set(getattr(err, "expected", None) or ())
        state = getattr(err, "state", None)  # lark's ParserState, with its own table
        stack = getattr(state, "state_stack", None)
        conf = getattr(state, "parse_conf", None)
        if stack and conf is not None:
            try:
                accepts = accepted_terminals(conf.states, conf.end_state, stack)
            except Exception:  # a partial stack: fall back to lark's list
                accepts = None
        if not accepts:
            accepts = expected
    return set(accepts)


def _unclosed_comment(text: str):
    """Offset of the first '/*' that no '*/' closes (strings and other comments skipped)."""
    for m in _OPEN_COMMENT.finditer(text):
        if m.group(1):
            return m.start(1)
    return None


def _syntax_error(err: UnexpectedInput, text: str, filename: str,
                  original: str | None = None) -> MadxSyntaxError:
    """Translate a lark error into MAD-X user terms (``original``: the text as written,
    for the source line shown)."""
    line = getattr(err, "line", None)
    col = getattr(err, "column", None)
    is_end = isinstance(err, UnexpectedEOF) or (
        isinstance(err, UnexpectedToken) and err.token.type == "$END")
    where = getattr(err, "pos_in_stream", None)
    if is_end:
        where = len(text)
    comment = _unclosed_comment(text)
    if comment is not None and where is not None and comment <= where + 1:
        line, col = _line_col(text, comment)
        msg = "unclosed comment: '/*' without a matching '*/'"
    elif isinstance(err, UnexpectedCharacters):
        pos = err.pos_in_stream
        ch = text[pos] if 0 <= pos < len(text) else ""
        if ch in "\"'":
            msg = f"unclosed string: {ch} without a closing {ch}"
        else:
            msg = f"unexpected character {ch!r}"
    elif not is_end:
        tok = err.token
        expected = _accepts(err)
        msg = f"found {_found(tok)} where {_readable_expected(expected)} was expected"
        hint = _hint(tok, expected, text)
        at = tok.start_pos
        if tok.type == "NAME" and at > 0 and (text[at - 1].isdigit() or text[at - 1] == "."):
            hint = ("a number directly followed by letters; a text value such as "
                    "format=\"28.16g\" needs quotes")
        if hint:
            msg += f" ({hint})"
    else:
        # end of input: report at the last character
        expected = _accepts(err)
        stripped = text.rstrip()
        line, col = _line_col(text, max(len(stripped) - 1, 0))
        opened = _unclosed_brace(text)
        if "RBRACE" in expected and opened is not None:
            line, col = _line_col(text, opened)
            msg = "unclosed '{': no matching '}' before the end of the input"
        elif "SEMICOLON" in expected:
            msg = "unexpected end of the input: missing ';' at the end of the last statement"
        elif "RPAR" in expected:
            msg = "unexpected end of the input: unbalanced parentheses, ')' expected"
        else:
            msg = f"unexpected end of the input, expected {_readable_expected(expected)}"
    if not isinstance(line, int) or line < 1:
        line, col = None, None
    source = _source_line(original or text, line) if line else None
    return MadxSyntaxError(msg, filename, line, col, source)


_NAMED_VALUE = re.compile(r"\s*:?\s*=")


def _hint(tok, expected: set, text: str = "") -> str:
    kind = tok.type
    if "COMMA" in expected and kind == "NAME" and \
            _NAMED_VALUE.match(text, tok.start_pos + len(tok.value)):
        return "missing ',' before this argument?"
    if "RPAR" in expected and kind in ("SEMICOLON", "COMMA", "RBRACE") and \
            "SEMICOLON" not in expected:
        return "unbalanced parentheses: a '(' is not closed"
    if kind == "RPAR" and "RPAR" not in expected:
        return "unbalanced parentheses: this ')' has no matching '('"
    if "SEMICOLON" in expected and kind in ("NAME", "NUMBER", "STRING", "IF", "WHILE",
                                            "EXEC", "CONST", "REAL", "INT", "SHARED"):
        return "missing ';' at the end of the previous statement?"
    return ""


def _unclosed_brace(text: str):
    """Offset of the outermost '{' left open at the end (comments and strings skipped)."""
    stack = []
    for m in _BRACES.finditer(text):
        b = m.group(1)
        if b == "{":
            stack.append(m.start())
        elif b == "}" and stack:
            stack.pop()
    return stack[0] if stack else None
