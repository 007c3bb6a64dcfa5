"""A seeded generator of small random MAD-X programs, and both readers run on them.

Used by ``tests/test_madx_differential.py``: each program is run by MAD-X (cpymad, the
oracle) and by madcrab, and every variable, every element attribute the program set and
the expanded sequence or line (names, ``s``, ``l``) are compared. The programs use what
MAD-X reads (checked in MAD-X 5.09): ``=``, ``:=`` and ``: =`` with reassignment,
functions, ``const`` (and attempts to redefine it), comparisons and ``&&``/``||`` inside
``if``/``elseif``/``else`` and ``while`` conditions, element definitions with and without
the first comma (also ``label, : class``), inheritance, attribute updates ``a, k1=..;``
and ``a->k1 = ..;``, sequences with ``refer``/``from``/labels, LINEs with repetition and
reflection, the three kinds of comments and blanks and line breaks between tokens, mixed
case, ``real``/``int`` used as names, skipped commands with free text, and an incomplete
last statement. Every name a program defines carries its own prefix (``p17...``), so one
MAD-X process can run many programs one after the other.

Also, rarely (MAD-X then skips a statement, or the program is rejected and not counted):
a line break between two words (MAD-X joins them), MAD-X's comment quirks (a ``!`` or
``//`` after a ``/* */`` on the same line, a second ``/* */``), ``a -> b`` with blanks
(in expressions and as a statement), comparisons in parentheses inside conditions, a
missing ``;`` that fuses two assignments ("NOT updated"), an unclosed quote, ``x = a
->b`` (a blank before the arrow only), a string continued on the next line and a
comment mark read as text in a condition.
"""

from __future__ import annotations

import random
from dataclasses import dataclass, field

#: Functions of MAD-X expressions, with arguments kept in their domain.
_FUNCS = ["sin({})", "cos({})", "sqrt(abs({}))", "abs({})", "floor({})", "ceil({})",
          "exp({}/100)", "atan({})", "tanh({})", "round({})"]
_CMP = ["<", "<=", ">", ">=", "==", "<>"]


@dataclass
class Program:
    """One generated program: the text and what to compare after running it."""

    text: str
    variables: list = field(default_factory=list)
    elements: dict = field(default_factory=dict)  # name -> attributes set
    expand: str | None = None  # sequence or line to expand


class Generator:
    """Writes random MAD-X programs; ``Generator(seed).program(i)`` is reproducible."""

    def __init__(self, seed: int):
        self.rng = random.Random(seed)

    # ---------------------------------------------------------------- tokens
    def case(self, word: str) -> str:
        r = self.rng.random()
        if r < 0.15:
            return word.upper()
        if r < 0.25:
            return "".join(c.upper() if self.rng.random() < 0.5 else c for c in word)
        return word

    def gap(self, word_both_sides: bool = False) -> str:
        """What stands between two tokens: nothing, blanks, comments, line breaks."""
        r = self.rng.random()
        if r < 0.45:
            return " " if word_both_sides else ""
        if r < 0.65:
            return " "
        if r < 0.72:
            return " /* c; x=1; */ "
        if word_both_sides and self.rng.random() < 0.97:  # a line break joins two words
            return "  "
        if r < 0.82:
            return "\n   "
        if r < 0.9:
            return " ! note; y=2\n"
        return " // note\n  "

    def join(self, tokens: list) -> str:
        """The tokens with random gaps (comments, blanks, line breaks)."""
        out = [tokens[0]]
        block_on_line = False
        for a, b in zip(tokens, tokens[1:], strict=False):
            words = (a[-1:].isalnum() or a[-1:] in "_.") and (b[:1].isalnum() or b[:1] in "_.")
            if a in ("->", " -> ", "-> ", " ->") or b in ("->", " -> ", "-> ", " ->"):
                out.append(b)  # the blanks around `->` are the token's own
                continue
            g = self.gap(words)
            # MAD-X (get_stmt): a `!` or `//` after a `/* */` on the same line is not a
            # comment (and the statement is then fatal); such programs are not written,
            # nor a second `/* */` on one line (only the first is removed)
            while block_on_line and ("!" in g or "//" in g or "/*" in g):
                g = self.gap(words)
            if "/*" in g:
                block_on_line = True
            if "\n" in g:
                block_on_line = "/*" in g.rsplit("\n", 1)[1]
            out.append(g)
            out.append(b)
        return "".join(out)

    # ---------------------------------------------------------------- expressions
    def expr(self, names: list, depth: int = 0) -> list:
        """Tokens of an expression over ``names`` (a sign only at the start)."""
        rng = self.rng
        r = rng.random()
        if depth > 2 or r < 0.35:
            if names and rng.random() < 0.6:
                return [self.case(rng.choice(names))]
            return [rng.choice(["1", "2", "0.5", "3.25", "1e-1", "2.5E1", "10", ".75"])]
        if r < 0.55:
            f = rng.choice(_FUNCS)
            inner = self.expr(names, depth + 1)
            head, tail = f.split("{}")
            return [self.case(head)] + inner + [tail]
        if r < 0.65:
            return ["("] + self.expr(names, depth + 1) + [")"]
        op = rng.choice(["+", "-", "*", "/", "^"])
        left = self.expr(names, depth + 1)
        right = self.expr(names, depth + 1)
        if op == "^":
            right = [rng.choice(["2", "3", "0.5"])]
            left = ["(", "abs", "("] + left + [")", ")"]
        if op == "/":
            right = ["(", "1", "+", "abs", "("] + right + [")", ")"]
        return left + [op] + right

    def cond(self, names: list) -> list:
        rng = self.rng
        if rng.random() < 0.1:  # not a comparison: MAD-X's logic_expr calls it invalid
            return self.expr(names, 1)
        c = self.expr(names, 1) + [rng.choice(_CMP)] + self.expr(names, 1)
        if rng.random() < 0.15:  # a comparison in its own parentheses: invalid for MAD-X
            c = ["("] + c + [")"]
        for _ in range(rng.choice([0, 0, 1, 1, 2])):  # `simple1 op rest`
            rest = self.expr(names, 2)
            if rng.random() < 0.9:
                rest = rest + [rng.choice(_CMP)] + self.expr(names, 2)
                if rng.random() < 0.1:
                    rest = ["("] + rest + [")"]
            c = c + [rng.choice(["&&", "||"])] + rest
        if rng.random() < 0.05:
            c = ["("] + c + [")"]
        return c

    # ---------------------------------------------------------------- program
    def program(self, index: int) -> Program:
        rng = self.rng
        p = f"p{index}"
        prog = Program("")
        stmts: list[str] = []
        names: list[str] = []

        def stmt(tokens):
            stmts.append(self.join(tokens) + ";")

        # variables
        for i in range(rng.randint(2, 6)):
            v = f"{p}v{i}"
            eq = rng.choice(["=", ":=", ":=", ": ="])
            stmt([self.case(v), eq] + self.expr(names))
            names.append(v)
            prog.variables.append(v)
        if rng.random() < 0.5:  # reassignment
            v = rng.choice(names)
            if rng.random() < 0.5:
                stmt([self.case(v), "="] + self.expr(names))
            else:  # a deferred expression must not read itself (MAD-X: circular call)
                stmt([self.case(v), ":="] + self.expr([n for n in names if n != v]))
        if rng.random() < 0.3:  # a line break inside a number or a name: MAD-X joins
            v = f"{p}j"
            if rng.random() < 0.5:
                stmts.append(f"{v} = 1\n5 + 1;")
            else:
                stmts.append(f"{v} = {names[0][:-1]}\n{names[0][-1]} * 2;")
            prog.variables.append(v)
        if rng.random() < 0.1:  # a missing `;` fuses two assignments: "NOT updated"
            v, w = f"{p}u", f"{p}t"
            stmts.append(self.join([self.case(v), "="] + self.expr(names)))
            stmt([self.case(w), "="] + self.expr(names))
            prog.variables += [v, w]
        if rng.random() < 0.08:  # MAD-X's comment quirks: the marks are read as text
            v, w, u = f"{p}k0", f"{p}k1", f"{p}k2"
            stmts.append(rng.choice([
                f"{v} = 1; /* c */ {w} = 2; ! note\n{u} = 3;",
                f"{v} = 1; /* c */ {w} = 2; // note\n{u} = 3;",
                f"{v} = 1; /* c */ {w} = 2; /* d */ {u} = 3;",
                f"{v} = 1; /* c\n */ {w} = 2; /* d */ {u} = 3;",
                f'{v} = 1; title, "a/*b"; {w} = 2; /* e */ {u} = 3;\n']))
            prog.variables += [v, w, u]
        if rng.random() < 0.06:  # `x = a ->b`: a minus without its right operand
            v = f"{p}n"
            value = rng.choice([self.expr(names), ["1", "+", "("] + self.expr(names)])
            close = ")" if value[0] == "1" else ""
            stmts.append(" ".join([self.case(v), "="] + value) + rng.choice([" ->", "  ->"])
                         + rng.choice(names) + close + ";")
            prog.variables.append(v)
        if rng.random() < 0.05:  # a string continued on the next line
            v, w = f"{p}g0", f"{p}g1"
            stmts.append(f'{v} = 1; title, "two  \n  lines"; {w} = 2;')
            prog.variables += [v, w]
        if rng.random() < 0.05:  # a comment mark read as text in a condition
            v = f"{p}h"
            c = " ".join(self.cond(names))
            stmts.append(rng.choice([
                f"/* c */ if ({c} ! x) {{ {v} = 1; }} else {{ {v} = 2; }}",
                f"/* c */ if ({c} // x || {c}) {{ {v} = 1; }} else {{ {v} = 2; }}",
                f"/* c */ if ({c}) ! x\n{{ {v} = 1; }} else {{ {v} = 2; }}"]))
            prog.variables.append(v)
        if rng.random() < 0.05:  # an unclosed quote drops the input to the next `;` line
            v = f"{p}q"
            stmts.append(f'{v} = 1\ntitle, "open;')
            prog.variables.append(v)
        if rng.random() < 0.4:  # a constant, and an attempt to redefine it
            c = f"{p}c"
            stmt([self.case("real"), self.case("const"), self.case(c), "="] + self.expr(names))
            stmt([self.case(c), "="] + self.expr(names))
            if rng.random() < 0.5:
                stmt([self.case("const"), self.case(c), "=", "7"])
            names.append(c)
            prog.variables.append(c)
        if rng.random() < 0.3:  # a qualifier word used as a name: reads 0
            v = f"{p}r"
            stmt([self.case(v), "=", self.case(rng.choice(["real", "int", "shared"])),
                  "+", "1"])
            prog.variables.append(v)
        # if / while with comparisons
        if rng.random() < 0.7:
            v = f"{p}f"
            branches = [[self.case("if"), "("] + self.cond(names) + [")", "{",
                        self.case(v), "=", "1", ";", "}"]]
            if rng.random() < 0.5:
                branches.append([self.case("elseif"), "("] + self.cond(names) + [")", "{",
                                 self.case(v), "=", "2", ";", "}"])
            branches.append([self.case("else"), "{", self.case(v), "=", "3", ";", "}"])
            stmts.append(self.join([t for b in branches for t in b]))
            prog.variables.append(v)
        if rng.random() < 0.5:
            w, n = f"{p}w", f"{p}n"
            stmt([w, "=", "0"])
            stmt([n, "=", "0"])
            limit = rng.choice(["2", "3", "3.5", "4"])
            stmts.append(self.join([self.case("while"), "(", w, rng.choice(["<", "<="]),
                                    limit, ")", "{", w, "=", w, "+", "1", ";", n, "=", n,
                                    "+", w, ";", "}"]))
            prog.variables += [w, n]
        # elements
        classes = [("quadrupole", "k1"), ("sextupole", "k2"), ("sbend", "angle"),
                   ("drift", None), ("marker", None), ("instrument", None)]
        elems: list[tuple[str, str | None]] = []
        for i in range(rng.randint(1, 4)):
            e = f"{p}e{i}"
            cls, strength = rng.choice(classes)
            attrs = []
            if cls != "marker":
                attrs.append(("l", [rng.choice(["0.5", "1", "0.25", "0.75"])]))
            if strength:
                attrs.append((strength, self.expr(names)))
            toks = [self.case(e)]
            if rng.random() < 0.15:
                toks.append(",")  # `label, : class` (the first comma)
                toks += [":", self.case(cls)]
                first = False
            else:
                toks += [":", self.case(cls)]
                first = rng.random() < 0.7
            for k, (a, val) in enumerate(attrs):
                if k > 0 or first:
                    toks.append(",")
                toks += [self.case(a), rng.choice(["=", ":="])] + val
            stmt(toks)
            prog.elements[e] = [a for a, _ in attrs]
            elems.append((e, strength))
        if rng.random() < 0.5:  # inheritance
            parent, strength = rng.choice(elems)
            e = f"{p}h"
            toks = [self.case(e), ":", self.case(parent)]
            attrs = list(prog.elements[parent])
            if strength:
                toks += [",", strength, "="] + self.expr(names)
            stmt(toks)
            prog.elements[e] = attrs
            elems.append((e, strength))
        for e, strength in elems:  # attribute updates
            if strength and rng.random() < 0.4:
                if rng.random() < 0.5:
                    stmt([self.case(e), ",", strength, "="] + self.expr(names))
                else:  # `a -> b = ...` with blanks: not recognised by MAD-X (rarely)
                    arrow = "->" if rng.random() < 0.9 else rng.choice([" -> ", " ->",
                                                                        "-> "])
                    stmt([self.case(e), arrow, strength, rng.choice(["=", ":="])]
                         + self.expr(names))
        if rng.random() < 0.3:  # `e->l` in an expression, with blanks rarely
            e = rng.choice(elems)[0]
            v = f"{p}a"
            arrow = "->" if rng.random() < 0.6 else rng.choice([" -> ", "-> "])
            stmt([self.case(v), "=", self.case(e), arrow, "l", "+", "1"])
            prog.variables.append(v)
        if rng.random() < 0.2:  # an element named like a qualifier
            stmt([self.case("int"), ":", self.case("instrument"), ",", "l", "=", "0.5"])
            prog.elements["int"] = ["l"]
        # skipped commands with their free text
        for _ in range(rng.randint(0, 2)):
            stmts.append(rng.choice([
                "select, flag=twiss, pattern=" + p + r"e\.;",
                "select, flag=twiss, class=quadrupole, column=name,s,betx;",
                f"value, {p}v0 * 2;",
                f'printf, text="%g", value={p}v0;',
                "set, format=22.14g;",
                'title, "A test: beta* = 1";',
                "show, " + p + "e0;",
                "option, -info;",
            ]))
        # a sequence or a line
        lengths = [e for e, _ in elems]
        if rng.random() < 0.6:
            s = f"{p}s"
            refer = rng.choice([None, "entry", "centre", "exit"])
            head = [self.case(s), ":", self.case("sequence"), ",", "l", "=", "20"]
            if refer:
                head += [",", "refer", "=", refer]
            stmt(head)
            at = 1.0
            marker = f"{p}m"
            stmt([self.case(marker), ":", self.case("marker"), ",", "at", "=", "0.5"])
            for k in range(rng.randint(1, 4)):
                e = rng.choice(lengths)
                at += 2.0
                toks = []
                if rng.random() < 0.3:
                    toks = [self.case(f"{p}lab{k}"), ":", self.case(e)]
                else:
                    toks = [self.case(e)]
                if rng.random() < 0.3:
                    toks += ([] if rng.random() < 0.5 else [","]) + ["at", "=",
                             f"{at - 0.5:g}", ",", "from", "=", marker]
                else:
                    toks += [",", "at", "=", f"{at:g}"]
                stmt(toks)
            stmt([self.case("endsequence")])
            prog.expand = s
        else:
            ln = f"{p}l"
            items = [rng.choice(lengths) for _ in range(rng.randint(1, 3))]
            toks = [self.case(ln), ":", self.case("line"), rng.choice(["=", ":=", ": ="]),
                    "("]
            for k, it in enumerate(items):
                if k:
                    toks.append(",")
                r = rng.random()
                if r < 0.2:
                    toks += ["2", "*", it]
                elif r < 0.35:
                    toks += ["-", "(", it, ",", items[0], ")"]
                else:
                    toks.append(it)
            stmt(toks + [")"])
            prog.expand = ln
        text = "\n".join(stmts) + "\n"
        if rng.random() < 0.3:  # an incomplete last statement: MAD-X does not read it
            text += rng.choice([f"{p}v0 = 99", "return", f"{p}v1 := 5 ! no end"])
        prog.text = text
        return prog
