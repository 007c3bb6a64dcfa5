"""Mutations of real MAD-X text for property tests (parser- and load-level).

``mutate(text, edits)`` applies a list of edits; ``mutated_texts(texts)`` is a hypothesis
strategy drawing a slice of one of ``texts`` and a few edits: deleted, duplicated or
inserted characters, inserted MAD-X tokens, swapped lines, truncation. Slices keep each
example small (and fast) even when the source is a 3 MB file.
"""

from __future__ import annotations

from hypothesis import strategies as st

# Pieces of MAD-X that, inserted anywhere, make typical mistakes (unclosed comment or
# string, missing or extra punctuation) or reach rare grammar paths.
TOKENS = (
    ";", ",", "(", ")", "{", "}", "=", ":=", ":", "->", "-", "+", "*", "/", "^", "&&", "||",
    "<", ">=", "<>", "==", '"', "'", "!", "/*", "*/", "//", "&\n", "\n", " ", "#", "$", "%",
    "@", "\\", ".", "1e", "1.d-3", "1e400", "0", "q", "at=", "from=", "l=", "line",
    "macro", "exec", "if", "elseif", "else", "while", "const", "shared", "real", "int",
    "sequence", "endsequence", "call, file=", "return", "{1,2}", "a->b", "f(x)",
    "m(a): macro = {x;};", "if (a>1) {b=2;}", "l: line=(a,-b,2*c);", "exec, m(1);",
)

EDIT_KINDS = ("delete", "insert_token", "insert_char", "duplicate", "swap_lines",
              "truncate")


def mutate(text: str, edits: list) -> str:
    """Apply ``edits``: tuples ``(kind, i, j, payload)`` with 0 <= i, j (clipped to the
    text); ``payload`` is the inserted string for the insert kinds."""
    for kind, i, j, payload in edits:
        n = len(text)
        i = min(i, n)
        j = min(max(j, i), n)
        if kind == "delete":
            text = text[:i] + text[j:]
        elif kind in ("insert_token", "insert_char"):
            text = text[:i] + payload + text[i:]
        elif kind == "duplicate":
            text = text[:j] + text[i:j] + text[j:]
        elif kind == "swap_lines":
            lines = text.split("\n")
            if lines:
                a, b = i % len(lines), j % len(lines)
                lines[a], lines[b] = lines[b], lines[a]
            text = "\n".join(lines)
        elif kind == "truncate":
            text = text[:i]
        else:  # pragma: no cover
            raise ValueError(f"unknown edit {kind!r}")
    return text


@st.composite
def edits(draw, size: int, max_edits: int = 5) -> list:
    """A list of edits for a text of ``size`` characters."""
    out = []
    for _ in range(draw(st.integers(1, max_edits))):
        kind = draw(st.sampled_from(EDIT_KINDS))
        i = draw(st.integers(0, max(size, 0)))
        j = i + draw(st.integers(0, 60))
        payload = ""
        if kind == "insert_token":
            payload = draw(st.sampled_from(TOKENS))
        elif kind == "insert_char":
            payload = draw(st.characters(codec="utf-8"))
        out.append((kind, i, j, payload))
    return out


@st.composite
def mutated_texts(draw, texts: list, max_slice: int = 4000, max_edits: int = 5) -> str:
    """A slice (at most ``max_slice`` characters, cut at line starts) of one of ``texts``
    with up to ``max_edits`` edits."""
    text = draw(st.sampled_from(texts))
    if len(text) > max_slice:
        start = draw(st.integers(0, len(text) - max_slice))
        start = text.rfind("\n", 0, start) + 1
        text = text[start:start + max_slice]
    return mutate(text, draw(edits(len(text), max_edits)))
