"""Fast path of the MAD-X front end: lark's own tables and callbacks, replayed per shape.

Why: a plain ``Lark.parse`` of the 2.8 MB LHC sequence takes ~5 s here, more than the
whole load may cost. Most of that is per-token overhead in lark's lexer and parser loop,
and most statements of a lattice file share a handful of *shapes* (the sequence of token
types, e.g. every ``name: class, at=number, from=name;`` placement).

How, exactly:

1. Tokens come from the grammar's own terminals, in lark's order (see
   ``_scanner_regex`` for the three changes that leave the tokens as they are), with
   lark's line/column counting; they are plain tuples ``(type, value, start_pos, line,
   column)``, which the callbacks index (lark's engine gets tokens that index alike).
   The grammar uses the basic (context-free) lexer, so a token never depends on the
   parser state.
2. The token stream is cut into chunks at every ``;`` outside braces. Every chunk is a
   whole number of ``item`` of the grammar (``start: stmt_list?``), so it can be parsed on
   its own from lark's start state.
3. The first chunk of each shape runs through lark's LALR algorithm (the same loop as
   ``lark.parsers.lalr_parser_state.ParserState.feed_token``, on lark's parse table and
   with the callbacks lark built around the transformer), recording its actions. The
   LALR actions depend only on the token types, so every later chunk of that shape
   replays the recorded actions: the same callbacks on the same children, minus the
   reductions that only pass a single child through (``?rule`` chains). A shape seen a
   few times is compiled to straight-line Python (``_compile``): lark's child filters are
   applied at compile time and the one-expression callbacks (``parser._TEMPLATES``, from
   which the transformer's methods are also made) are inlined.
4. lark's one lexer callback (the position of ``;`` and ``}``, see ``parser._ToAst``) is
   replayed at the same moment.

The result is the same statements as ``Lark.parse`` (``tests/test_grammar.py`` checks
this on the whole corpus and the fuzz test on mutated files, errors included).
"""

from __future__ import annotations

import re
from operator import itemgetter

from lark.exceptions import UnexpectedCharacters, UnexpectedToken
from lark.parse_tree_builder import (
    ChildFilter,
    ChildFilterLALR_NoPlaceholders,
    ExpandSingleChild,
)
from lark.parsers.lalr_analysis import Shift

_SHIFT = 0
_SETEND = 1
# A keyword terminal of the grammar: the word not followed by a NAME character.
# Optionally with a look-ahead of what must follow (the declaration qualifiers).
_KEYWORD_PATTERN = re.compile(r"^([a-z]+)\(\?!\[a-z0-9_\.\$%\]\)(?:\(\?=(.*)\))?$",
                              re.IGNORECASE | re.DOTALL)
# Shapes seen this often get their replay compiled to a Python function.
_COMPILE_AFTER = 4


class Tok(tuple):
    """A token ``(type, value, start_pos, line, column)`` with ``lark.Token``'s attribute
    names. The fast front end uses plain tuples; lark's lexer (the reference engine)
    makes these, which its parser can read (``.type``) and the callbacks index."""

    __slots__ = ()

    type = property(itemgetter(0))
    value = property(itemgetter(1))
    start_pos = property(itemgetter(2))
    line = property(itemgetter(3))
    column = property(itemgetter(4))

    @property
    def end_pos(self):
        return self[2] + len(self[1])

    # tokens never span lines
    end_line = line

    @property
    def end_column(self):
        return self[4] + len(self[1])

    def __repr__(self):
        return f"Tok({self[0]}, {self[1]!r}, {self[3]}:{self[4]})"


def accepted_terminals(states, end_state, state_stack) -> set:
    """The terminals that can really come next (LALR's merged states list more).

    Each candidate is tried on a copy of the state stack, reductions included, without
    running any callback.
    """
    accepted = set()
    for term in [s for s in states[state_stack[-1]] if s.isupper()]:
        stack = list(state_stack)
        while True:
            entry = states[stack[-1]].get(term)
            if entry is None:
                break
            action, arg = entry
            if action is Shift:
                accepted.add(term)
                break
            size = len(arg.expansion)
            if size:
                del stack[-size:]
            stack.append(states[stack[-1]][arg.origin.name][1])
            if term == "$END" and stack[-1] == end_state:
                accepted.add(term)
                break
    return accepted


class FastFrontEnd:
    """Tokenize with a lark grammar's scanner and parse with its tables, memoised by shape.

    Parameters
    ----------
    lark_parser : lark.Lark
        Built with ``parser="lalr"``, ``lexer="basic"`` and a transformer.
    end_callback : callable
        The lexer callback of the ``SEMICOLON`` and ``RBRACE`` terminals.
    """

    def __init__(self, lark_parser, end_callback, transformer=None):
        frontend = lark_parser.parser
        lexer = frontend.lexer
        scanner = lexer.scanner
        self.ignore = set(lexer.ignore_types)
        self.terminal_names = [t.name for t in lark_parser.terminals]
        self.keywords = {}  # word -> terminal name
        self.follows = {}  # keyword terminal -> what must follow it, else it is a NAME
        for term in scanner.terminals:
            m = _KEYWORD_PATTERN.match(term.pattern.value)
            if m and term.priority > 1:
                self.keywords[m.group(1).lower()] = term.name
                if m.group(2):
                    self.follows[term.name] = re.compile(m.group(2),
                                                         lark_parser.options.g_regex_flags)
        self.regex = self._scanner_regex(scanner, lark_parser.options.g_regex_flags)
        lalr = frontend.parser.parser
        table = lalr.parse_table
        self.states = table.states
        self.start_state = table.start_states["start"]
        self.end_state = table.end_states["start"]
        self.callbacks = lalr.callbacks
        if any(isinstance(k, str) for k in self.callbacks):  # pragma: no cover
            raise RuntimeError("terminal callbacks on the parser side are not replayed")
        self.end_callback = end_callback
        self.transformer = transformer
        self.templates = getattr(transformer, "TEMPLATES", {})
        self.template_namespace = getattr(transformer, "TEMPLATE_NAMESPACE", {})
        self.decoded: dict = {}
        self.memo: dict = {}
        self.max_memo = 200_000  # shapes; a safety bound for long sessions

    def _scanner_regex(self, scanner, flags):
        """lark's scanner alternation (same terminals) with changes that do not change
        which tokens it finds, only how fast:

        - runs of consecutive plain-string terminals (punctuation) are one group ``_STR``
          (same alternatives, same order; the type comes from ``self.strings``);
        - NAME and NUMBER are tried first: they are the most frequent tokens and no
          terminal lark tries before them can match where they start (a NAME starts with
          a letter, ``_ $ #`` or a ``.`` not followed by a digit, a NUMBER with a digit or
          ``.digit``; whitespace, comments and punctuation start otherwise);
        - a last-resort single character, ``_ERROR``: the lexer error;
        - blanks (spaces, tabs) before a token are part of its match.

        Keywords (``IF: /if(?![a-z0-9_.$%])/``, tried before NAME) are not in the regex:
        a NAME whose text spells one (in any case) is that keyword, which is the same.
        """
        from itertools import product

        from lark.lexer import PatternStr

        self.strings = {}
        self.keyword_cases = {}
        for word, name in self.keywords.items():
            for letters in product(*[(c.lower(), c.upper()) for c in word]):
                self.keyword_cases["".join(letters)] = name
        parts = {}
        order = []
        run = []

        def close_run():
            if run:
                order.append("_STR")
                parts["_STR"] = "(?P<_STR>" + "|".join(run) + ")"
                run.clear()

        keyword_terms = set(self.keywords.values())
        for term in scanner.terminals:
            if term.name in keyword_terms:
                continue  # found as a NAME spelling the keyword, see above
            if isinstance(term.pattern, PatternStr) and not term.pattern.flags:
                if "_STR" in parts:  # pragma: no cover - the grammar has one run
                    raise RuntimeError("punctuation terminals are not consecutive")
                self.strings[term.pattern.value] = term.name
                run.append(term.pattern.to_regexp())
                continue
            close_run()
            order.append(term.name)
            parts[term.name] = f"(?P<{term.name}>{term.pattern.to_regexp()})"
        close_run()
        first = [name for name in ("NAME", "NUMBER") if name in parts]
        order = first + [name for name in order if name not in first]
        # Blanks before a token are skipped by the same match (lark makes them an ignored
        # token, which yields nothing): fewer matches. Newlines stay in the ignored
        # terminal, where the line counting sees them.
        regex = re.compile("[ \t]*(?:" + "|".join([parts[n] for n in order]
                                                  + ["(?P<_ERROR>(?s:.))"]) + ")", flags)
        names = [None] * (regex.groups + 1)
        for name, index in regex.groupindex.items():
            names[index] = name
        self.group_names = names
        return regex

    # ---------------------------------------------------------------------------- lex
    def parse(self, text: str) -> list:
        """All statements of ``text`` (a list), as ``Lark.parse`` would return them."""
        out = []
        keywords = self.keyword_cases
        follows = self.follows
        strings = self.strings
        ignore = self.ignore
        depth = 0
        line = 1
        line_start = 0  # offset of the first character of the line (lark's counting)
        toks = []
        append = toks.append
        flush = self._flush
        names = self.group_names
        for m in self.regex.finditer(text):
            i = m.lastindex
            kind = names[i]
            if kind in ignore:
                value = m.group()
                if "\n" in value:
                    line += value.count("\n")
                    line_start = m.start() + value.rindex("\n") + 1
                continue
            value = m.group(i)
            start = m.start(i)
            if kind == "_STR":
                kind = strings[value]
                append((kind, value, start, line, start - line_start + 1))
                if kind == "SEMICOLON":
                    if depth <= 0:
                        flush(toks, out)
                        toks = []
                        append = toks.append
                elif kind == "LBRACE":
                    depth += 1
                elif kind == "RBRACE":
                    depth -= 1
                continue
            if kind == "NAME":
                keyword = keywords.get(value)
                if keyword is not None and (keyword not in follows
                                            or follows[keyword].match(text, m.end())):
                    kind = keyword
            elif kind == "_ERROR":
                self._lex_error(text, start, line, start - line_start + 1, toks)
            elif "\n" in value:  # `:` and `=`, or a number, over two lines
                append((kind, value, start, line, start - line_start + 1))
                line += value.count("\n")
                line_start = start + value.rindex("\n") + 1
                continue
            append((kind, value, start, line, start - line_start + 1))
        if toks:
            flush(toks, out)
        return out

    def _lex_error(self, text, pos, line, column, toks):
        # A parse error before the bad character comes first, as in lark's lazy lexer.
        if toks:
            self._run(toks, None, end=False)
        raise UnexpectedCharacters(text, pos, line, column, allowed=None)

    # -------------------------------------------------------------------------- parse
    def _flush(self, toks, out):
        key = tuple([t[0] for t in toks])
        entry = self.memo.get(key)
        if entry is None:
            program = []
            result = self._run(toks, program, end=True)
            if len(self.memo) >= self.max_memo:
                self.memo.clear()
            self.memo[key] = [program, 1]
        elif type(entry) is list:
            program = entry[0]
            result = self._replay(program, toks)
            entry[1] += 1
            if entry[1] >= _COMPILE_AFTER:
                self.memo[key] = self._compile(program)
        else:
            result = entry(toks)
        out.extend(result)

    def _decode(self, callback):
        """Unwrap lark's callback for a rule: ``(steps, user_function)``, or None.

        lark wraps the transformer method in a ChildFilter (drop the anonymous tokens, add
        None for missing ``[optional]`` parts) and, for ``?rule``, ExpandSingleChild (one
        child is passed through). Both depend on positions only, so they can be applied
        when compiling; a filter that splices an inlined subtree cannot, and gives None.
        """
        if callback in self.decoded:
            return self.decoded[callback]
        steps = []
        f = callback
        result = None
        while True:
            if isinstance(f, ChildFilterLALR_NoPlaceholders):
                steps.append(("filter", [(i, e, 0) for i, e in f.to_include], 0))
            elif isinstance(f, ChildFilter):
                steps.append(("filter", list(f.to_include), f.append_none))
            elif isinstance(f, ExpandSingleChild):
                steps.append(("expand",))
            else:
                break
            f = f.node_builder
        if not any(step[0] == "filter" and any(e for _, e, _ in step[1]) for step in steps):
            result = (steps, f)
        self.decoded[callback] = result
        return result

    def _compile(self, program):
        """The replay of ``program`` as straight-line Python: no stack, no dispatch, lark's
        child filters applied at compile time and one-expression callbacks inlined."""
        names = {}
        namespace = dict(self.template_namespace)
        namespace["end"] = self.end_callback
        lines = ["def replay(t):"]
        stack = []
        i = 0
        n = 0

        def ref(obj, prefix):
            name = names.get(id(obj))
            if name is None:
                name = names[id(obj)] = f"{prefix}{len(names)}"
                namespace[name] = obj
            return name

        for op in program:
            if op is _SHIFT:
                stack.append(f"t[{i}]")
                i += 1
                continue
            if op is _SETEND:
                lines.append(f"    end(t[{i}])")
                continue
            callback, size = op
            if size:
                children = stack[-size:]
                del stack[-size:]
            else:
                children = []
            decoded = self._decode(callback)
            if decoded is None:
                lines.append(f"    v{n} = {ref(callback, 'c')}([{', '.join(children)}])")
                stack.append(f"v{n}")
                n += 1
                continue
            steps, user = decoded
            passed = None
            for step in steps:
                if step[0] == "filter":
                    kept = []
                    for index, _expand, add_none in step[1]:
                        kept += ["None"] * add_none
                        kept.append(children[index])
                    kept += ["None"] * step[2]
                    children = kept
                elif len(children) == 1:  # ExpandSingleChild
                    passed = children[0]
                    break
            if passed is not None:
                stack.append(passed)
                continue
            name = getattr(user, "__name__", None)
            template = self.templates.get(name) if getattr(user, "__self__", None) is \
                self.transformer else None
            if template is not None:
                expr = template.format(*children)
            else:
                expr = f"{ref(user, 'u')}([{', '.join(children)}])"
            lines.append(f"    v{n} = {expr}")
            stack.append(f"v{n}")
            n += 1
        lines.append(f"    return {stack[-1]}")
        exec(compile("\n".join(lines), "<madcrab replay>", "exec"), namespace)
        return namespace["replay"]

    def _replay(self, program, toks):
        stack = []
        push = stack.append
        i = 0
        end_callback = self.end_callback
        for op in program:
            if op is _SHIFT:
                push(toks[i])
                i += 1
            elif op is _SETEND:
                end_callback(toks[i])
            else:
                callback, size = op
                if size:
                    children = stack[-size:]
                    del stack[-size:]
                else:
                    children = []
                push(callback(children))
        return stack[-1]

    def _run(self, toks, program, end=True):
        """lark's LALR loop on ``toks`` (then ``$END``), recording actions in ``program``."""
        states = self.states
        callbacks = self.callbacks
        end_state = self.end_state
        end_callback = self.end_callback
        state_stack = [self.start_state]
        value_stack = []
        record = program.append if program is not None else (lambda op: None)
        last = toks[-1] if toks else None
        stream = list(toks)
        if end:
            if last is not None:
                stream.append(("$END", "", last[2], last[3], last[4]))
            else:
                stream.append(("$END", "", 0, 1, 1))
        for token in stream:
            kind = token[0]
            is_end = kind == "$END"
            if kind in ("SEMICOLON", "RBRACE"):
                end_callback(token)
                record(_SETEND)
            while True:
                state = state_stack[-1]
                try:
                    action, arg = states[state][kind]
                except KeyError:
                    expected = {s for s in states[state].keys() if s.isupper()}
                    err = UnexpectedToken(Tok(token), expected)
                    err.madcrab_accepts = accepted_terminals(states, end_state, state_stack)
                    raise err from None
                if action is Shift:
                    state_stack.append(arg)
                    value_stack.append(token)
                    record(_SHIFT)
                    break
                rule = arg
                size = len(rule.expansion)
                if size:
                    children = value_stack[-size:]
                    del state_stack[-size:]
                    del value_stack[-size:]
                else:
                    children = []
                callback = callbacks[rule]
                value = callback(children)
                if not (size == 1 and value is children[0]):
                    record((callback, size))
                _action, new_state = states[state_stack[-1]][rule.origin.name]
                state_stack.append(new_state)
                value_stack.append(value)
                if is_end and state_stack[-1] == end_state:
                    return value_stack[-1]
        return value_stack
