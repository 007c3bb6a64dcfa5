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
   which the transformer's methods are also made) are inlined; a left-recursive list
   rule (``parser._SPLICED``: the argument list) becomes one list display.
4. lark's one lexer callback (the position of ``;`` and ``}``, see ``parser._ToAst``) is
   replayed at the same moment.
5. A shape seen often (``_MATCH_AFTER``) also gets one regular expression for the whole
   statement (``_add_matcher``): the statement's tokens one after the other, each as the
   scanner finds it (see ``_token_pieces``). One match of it gives all tokens of a
   statement written on one line, instead of one scanner match and a few Python steps
   per token (tokenizing was half of the front end's time on the LHC sequence).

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

from ._kept import KeptCompilations

_SHIFT = 0
_SETEND = 1
# A keyword terminal of the grammar: the word not followed by a NAME character.
# Optionally with a look-ahead of what must follow (the declaration qualifiers).
_KEYWORD_PATTERN = re.compile(r"^([a-z]+)\(\?!\[a-z0-9_\.\$%\]\)(?:\(\?=(.*)\))?$",
                              re.IGNORECASE | re.DOTALL)
# Shapes seen this often get their replay compiled to a Python function.
_COMPILE_AFTER = 4
# Shapes seen this often get a whole-statement regular expression: compiling one costs
# about 2 ms (24 tokens), what ~100 statements of that shape save; one kept by an earlier
# process (``_kept``) costs ~0.1 ms, and is taken after _MATCH_AFTER_KEPT statements
# (the LHC sequence parsed in 0.71 s with 8, 0.67-0.68 s with 2 or 4, best of 5).
_MATCH_AFTER = 32
_MATCH_AFTER_KEPT = 4
# Whole-statement expressions tried at a statement's start, most recently matched first.
_RECENT = 8
# In a matcher's source: a field of token i (``T12[1]``), token i whole, its start
_TOKEN_FIELD = re.compile(r"\bT(\d+)\[(\d)\]")
_TOKEN = re.compile(r"\bT(\d+)\b")
_START = re.compile(r"\bs(\d+)\b")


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


def _balanced_braces(key) -> bool:
    """Every brace of the shape closed within it (``knl := {0, k1l};``): a statement
    of that shape leaves the brace depth as it found it, so its ``;`` (the last token)
    ends it as in :meth:`FastFrontEnd._lex_chunk`."""
    depth = 0
    for kind in key:
        if kind == "LBRACE":
            depth += 1
        elif kind == "RBRACE":
            depth -= 1
            if depth < 0:
                return False
    return depth == 0


_ASCII = frozenset(map(chr, range(128)))


def first_characters(pattern: str, flags: int = 0) -> frozenset | None:
    """The ASCII characters a match of ``pattern`` can start with, or None for "any"
    (also when it can match the empty string, or when unsure): a superset, read from
    the regular expression's parse tree (``re._parser``)."""
    try:
        from re import _constants as sre
        from re import _parser
        tree = _parser.parse(pattern, flags)
        chars, nullable = _first_of_sequence(list(tree), sre)
    except Exception:  # noqa: BLE001 - not analysable: any character
        return None
    if chars is None or nullable:
        return None
    if flags & re.IGNORECASE:
        chars = chars | {c.swapcase() for c in chars}
    return frozenset(chars) & _ASCII


def _first_of_sequence(items, sre):
    """(characters, nullable) of a sequence of parse-tree items; characters None: any."""
    chars = set()
    for op, av in items:
        first, nullable = _first_of_item(op, av, sre)
        if first is None:
            return None, False
        chars |= first
        if not nullable:
            return chars, False
    return chars, True


_CATEGORIES = {"CATEGORY_DIGIT": "0123456789", "CATEGORY_SPACE": " \t\n\r\f\v",
               "CATEGORY_WORD": "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ"
                                "0123456789_"}


def _first_of_item(op, av, sre):
    if op is sre.LITERAL:
        return {chr(av)}, False
    if op is sre.IN:
        chars = set()
        for kind, value in av:
            if kind is sre.LITERAL:
                chars.add(chr(value))
            elif kind is sre.RANGE:
                chars |= {chr(c) for c in range(value[0], min(value[1], 127) + 1)}
            elif kind is sre.CATEGORY and str(value) in _CATEGORIES:
                chars |= set(_CATEGORIES[str(value)])
            else:  # NEGATE, other categories: any
                return None, False
        return chars, False
    if op is sre.SUBPATTERN:
        return _first_of_sequence(list(av[3]), sre)
    if op is sre.ATOMIC_GROUP:
        return _first_of_sequence(list(av), sre)
    if op is sre.BRANCH:
        chars = set()
        nullable = False
        for branch in av[1]:
            first, empty = _first_of_sequence(list(branch), sre)
            if first is None:
                return None, False
            chars |= first
            nullable = nullable or empty
        return chars, nullable
    if op in (sre.MAX_REPEAT, sre.MIN_REPEAT, sre.POSSESSIVE_REPEAT):
        first, empty = _first_of_sequence(list(av[2]), sre)
        return first, empty or av[0] == 0
    if op in (sre.ASSERT, sre.ASSERT_NOT, sre.AT):  # zero width
        return set(), True
    return None, False  # any character (ANY, NOT_LITERAL, group references, ...)


class _ListDisplay(list):
    """At compile time: the element expressions of a list built by a spliced list rule
    (``parser._SPLICED``); written as one list display where it is used."""

    def __str__(self):
        return f"[{', '.join(map(str, self))}]"


class FastFrontEnd:
    """Tokenize with a lark grammar's scanner and parse with its tables, memoised by shape.

    Parameters
    ----------
    lark_parser : lark.Lark
        Built with ``parser="lalr"``, ``lexer="basic"`` and a transformer.
    end_callback : callable
        The lexer callback of the ``SEMICOLON`` and ``RBRACE`` terminals.
    transformer : lark.Transformer, optional
        The callbacks' owner, whose one-expression methods are inlined.
    kept : KeptCompilations, optional
        Where the generated regular expressions and functions are compiled (and kept
        across processes); default: in this process only.
    """

    def __init__(self, lark_parser, end_callback, transformer=None, kept=None):
        #: the compiled matchers and replays of earlier processes (``_kept``)
        self.kept = kept if kept is not None else KeptCompilations(None)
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
        self.spliced = getattr(transformer, "SPLICED", frozenset())
        self.decoded: dict = {}
        self.memo: dict = {}
        self.max_memo = 200_000  # shapes; a safety bound for long sessions
        self.flags = lark_parser.options.g_regex_flags
        self.seen: dict = {}  # shape -> statements of it tokenized one token at a time
        self.programs: dict = {}  # shape -> its recorded LALR actions (compiled shapes)
        self.recent: list = []  # whole-statement matchers, most recently matched first
        self.matchers: dict = {}  # shape -> its matcher, or None (shape not eligible)
        self.unkept: set = set()  # shapes whose expression no earlier process kept
        self._pieces = None  # terminal -> its pattern inside a whole-statement expression
        self._skip = None  # the ignored text before a token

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
        self.term_regex = {}  # terminal -> its pattern (keywords excepted)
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
                self.term_regex[term.name] = term.pattern.to_regexp()
                run.append(term.pattern.to_regexp())
                continue
            close_run()
            order.append(term.name)
            self.term_regex[term.name] = term.pattern.to_regexp()
            parts[term.name] = f"(?P<{term.name}>{term.pattern.to_regexp()})"
        close_run()
        first = [name for name in ("NAME", "NUMBER") if name in parts]
        order = first + [name for name in order if name not in first]
        # the terminals in the order the scanner tries them (the punctuation run expanded)
        self.scan_order = [t for name in order
                           for t in (self.strings.values() if name == "_STR" else [name])]
        # Blanks before a token are skipped by the same match (lark makes them an ignored
        # token, which yields nothing): fewer matches. Newlines stay in the ignored
        # terminal, where the line counting sees them.
        regex = self.kept.regex("[ \t]*(?:" + "|".join([parts[n] for n in order]
                                                         + ["(?P<_ERROR>(?s:.))"]) + ")",
                                flags)
        names = [None] * (regex.groups + 1)
        for name, index in regex.groupindex.items():
            names[index] = name
        self.group_names = names
        return regex

    # ---------------------------------------------------------------------------- lex
    def parse(self, text: str) -> list:
        """All statements of ``text`` (a list), as ``Lark.parse`` would return them."""
        out = []
        n = len(text)
        pos = 0
        line = 1
        line_start = 0  # offset of the first character of the line (lark's counting)
        depth = 0  # of braces
        recent = self.recent
        count = text.count
        while pos < n:
            if recent and depth <= 0:
                # At a statement's start: the ignored text, then a known shape's matcher.
                end = self._skip(text, pos).end()
                if end != pos:
                    newlines = count("\n", pos, end)
                    if newlines:
                        line += newlines
                        line_start = text.rindex("\n", pos, end) + 1
                    pos = end
                    if pos >= n:
                        break
                for i, (match, build) in enumerate(recent):
                    m = match(text, pos)
                    if m is not None:
                        result = build(m, line, line_start - 1)
                        if result is not None:
                            out.extend(result)
                            pos = m.end()
                            if i:
                                recent.insert(0, recent.pop(i))
                        break
                else:
                    result = None
                if result is not None:
                    continue
            pos, line, line_start, depth = self._lex_chunk(text, pos, line, line_start,
                                                           depth, out)
        self.kept.save()
        return out

    def _lex_chunk(self, text, pos, line, line_start, depth, out):
        """Tokenize from ``pos`` to the end of the chunk (a ``;`` outside braces) or of the
        text, one scanner match per token, and parse the chunk. Returns the state after
        it: ``(pos, line, line_start, depth)``."""
        keywords = self.keyword_cases
        follows = self.follows
        strings = self.strings
        ignore = self.ignore
        toks = []
        append = toks.append
        names = self.group_names
        for m in self.regex.finditer(text, pos):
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
                        self._flush(toks, out)
                        return m.end(), line, line_start, depth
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
            self._flush(toks, out)
        return len(text), line, line_start, depth

    # ---------------------------------------------------- whole-statement matchers
    def _token_pieces(self) -> dict:
        """Each terminal's pattern as one token of a whole-statement expression.

        The scanner tries its terminals in order and takes the first that matches
        (``_scanner_regex``). For terminal T to be what it finds at a position, no
        terminal it tries before T may match there: T's piece is ``(?!E1|E2..)(?>T)``
        over the earlier terminals E that can start with a character T starts with
        (``first_characters``; an atomic group, as the scanner does not backtrack into a
        token; a string needs none). With this grammar the lookaheads only ever refuse
        what would be a syntax error (``: =`` read as ``:`` ``=``), and such a shape never
        gets a matcher; they keep the construction exact for any grammar. The ignored
        terminals are guarded alike (``self._skip``). Keywords are not pieces; a name
        that spells one is refused by the matcher (``_add_matcher``). With ``re.ASCII``
        added (compiling without it takes 3x as long), the pieces match as the scanner
        only on ASCII text: the matcher refuses any other.
        """
        if self._pieces is None and not all(p.isascii() for p in self.term_regex.values()):
            # the characters and their cases are read for ASCII only
            self._pieces = {}  # pragma: no cover - no matchers for such a grammar
        if self._pieces is None:
            order = self.scan_order
            first = {name: first_characters(self.term_regex[name], self.flags)
                     for name in order}
            literals = set(self.strings.values())
            guards, tokens = {}, {}
            for k, name in enumerate(order):
                mine = first[name]
                earlier = [self.term_regex[e] for e in order[:k]
                           if mine is None or first[e] is None or mine & first[e]]
                guards[name] = f"(?!{'|'.join(earlier)})" if earlier else ""
                tokens[name] = self.term_regex[name]
                if name not in literals:  # a string needs no atomic group (cheaper)
                    tokens[name] = f"(?>{tokens[name]})"
            self._pieces = {name: f"{guards[name]}({tokens[name]})" for name in order}
            # the ignored text (and blanks) before a token, as the scanner skips it
            ignored = "|".join(guards[name] + tokens[name] for name in sorted(self.ignore))
            self._skip = self.kept.regex(f"(?:[ \t]*+(?:{ignored}))*+[ \t]*+",
                                         self.flags).match
        return self._pieces

    def _matcher_pattern(self, key) -> str | None:
        """The whole-statement regular expression of shape ``key`` (one statement on one
        line), or None when the shape cannot have one."""
        pieces = self._token_pieces()
        if key.count("SEMICOLON") != 1 or key[-1] != "SEMICOLON" \
                or not _balanced_braces(key) or not all(kind in pieces for kind in key):
            return None
        return "[ \t]*+".join(pieces[kind] for kind in key)

    def _matcher_kept(self, key) -> bool:
        """Whether an earlier process kept the compiled expression of shape ``key``
        (asked once per shape: the answer is remembered in :attr:`unkept`)."""
        if key in self.unkept:
            return False
        pattern = self._matcher_pattern(key)
        if pattern is not None and self.kept.has_regex(pattern, self.flags | re.ASCII):
            return True
        self.unkept.add(key)
        return False

    def _add_matcher(self, key):
        """Make the whole-statement matcher of shape ``key``: its regular expression and
        a function of the match that parses the statement (:meth:`_compile`'s replay
        with each token's fields read from the match; a token is made as a tuple only
        where a callback takes it whole)."""
        self.matchers[key] = None
        pattern = self._matcher_pattern(key)
        if pattern is None:
            return
        try:
            regex = self.kept.regex(pattern, self.flags | re.ASCII)
        except re.error:  # pragma: no cover - the terminals compile alone
            return
        if regex.groups != len(key):  # pragma: no cover - a terminal with a group
            return
        body, namespace = self._replay_source(self.programs[key], "T{}")
        # token i's fields (type, value, start, line, column), from the match
        fields = ["{kind!r}", "v[{i}]", "s{i}", "line", "(s{i} - ls)"]
        body = [_TOKEN_FIELD.sub(lambda f: fields[int(f.group(2))].format(
            kind=key[int(f.group(1))], i=f.group(1)), line) for line in body]
        whole = {int(i) for line in body for i in _TOKEN.findall(line)}
        starts = whole | {int(i) for line in body for i in _START.findall(line)}
        names = [f"v[{i}]" for i, kind in enumerate(key) if kind == "NAME"]
        lines = ["def build(m, line, ls):",
                 "    text = m.group()",
                 "    if '\\n' in text or not text.isascii():",
                 "        return None",
                 "    v = m.groups()"]
        if names:  # a name that spells a keyword is that keyword for the scanner
            lines += [f"    if not keywords.isdisjoint(({', '.join(names)},)):",
                      "        return None"]
        # the starts read one by one: m.regs makes a tuple per group (~2x the time)
        lines.append("    st = m.start")
        lines += [f"    s{i} = st({i + 1})" for i in sorted(starts)]
        lines += [f"    T{i} = ({key[i]!r}, v[{i}], s{i}, line, s{i} - ls)"
                  for i in sorted(whole)]
        namespace["keywords"] = self.keyword_cases.keys()  # every spelling of a keyword
        exec(self.kept.code("\n".join(lines + body), "<madcrab matcher>"), namespace)
        self.matchers[key] = (regex.match, namespace["build"])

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
                self.seen.clear()
                self.programs.clear()
            self.memo[key] = [program, 1]
        elif type(entry) is list:
            program = entry[0]
            result = self._replay(program, toks)
            entry[1] += 1
            if entry[1] >= _COMPILE_AFTER:
                self.memo[key] = self._compile(program)
                self.programs[key] = program
        else:
            result = entry(toks)
            seen = self.seen[key] = self.seen.get(key, 0) + 1
            if seen >= _MATCH_AFTER_KEPT:
                self._take_matcher(key, seen)
        out.extend(result)

    def _take_matcher(self, key, seen: int) -> None:
        """Put shape ``key``'s matcher among the recent ones, made first if ``seen``
        (its statements tokenized one at a time) is enough."""
        if key not in self.matchers:
            if seen < _MATCH_AFTER and not self._matcher_kept(key):
                return
            self._add_matcher(key)
        matcher = self.matchers[key]
        if matcher is not None and matcher not in self.recent:
            self.recent.insert(0, matcher)  # new, or back among the recent ones
            del self.recent[_RECENT:]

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
        lines, namespace = self._replay_source(program, "t[{}]")
        exec(self.kept.code("\n".join(["def replay(t):"] + lines), "<madcrab replay>"),
             namespace)
        return namespace["replay"]

    def _replay_source(self, program, token):
        """The body of :meth:`_compile`'s function (its lines, ending with the ``return``)
        and the names it uses; token ``i`` is written ``token.format(i)``."""
        names = {}
        namespace = dict(self.template_namespace)
        namespace["end"] = self.end_callback
        lines = []
        stack = []  # expressions; a spliced list rule's result is a _ListDisplay of them
        tokens = set()  # the expressions that are a token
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
                stack.append(token.format(i))
                tokens.add(stack[-1])
                i += 1
                continue
            if op is _SETEND:
                lines.append(f"    end({token.format(i)})")
                continue
            callback, size = op
            if size:
                children = stack[-size:]
                del stack[-size:]
            else:
                children = []
            decoded = self._decode(callback)
            if decoded is None:
                children = [str(c) for c in children]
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
            mine = getattr(user, "__self__", None) is self.transformer
            if mine and name in self.spliced and children:
                # the list is known here: its own earlier result, or a token, first
                first = children[0]
                if type(first) is _ListDisplay:
                    stack.append(_ListDisplay(first + children[1:]))
                    continue
                if first in tokens:
                    stack.append(_ListDisplay(children))
                    continue
            children = [str(c) for c in children]
            template = self.templates.get(name) if mine else None
            if template is not None:
                expr = template.format(*children)
            else:
                expr = f"{ref(user, 'u')}([{', '.join(children)}])"
            lines.append(f"    v{n} = {expr}")
            stack.append(f"v{n}")
            n += 1
        lines.append(f"    return {stack[-1]}")
        return lines, namespace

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
