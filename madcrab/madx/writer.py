"""Write a built lattice back as a MAD-X file: ``Lattice.to_madx(path)``.

The file holds, in this order:

1. the variables of the session: plain values as ``name = value;`` and deferred
   expressions as ``name := expression;`` (the expression trees the interpreter keeps,
   written back as text, fully parenthesised);
2. ``option, rbarc=false;``, ``option, sympl=false;`` when the source turned
   RBARC, SYMPL off;
3. one definition per distinct element of the expanded sequence (and of the elements an
   expression reads with ``name->attr``): its MAD-X class and attributes with their MAD-X
   names and units as the source gave them; an attribute set with ``:=`` is written as
   its expression, so changing a variable in the written file changes it;
4. one ``SEQUENCE`` with ``refer=centre``, the declared ``l`` and each element placed at
   its centre ``at`` [m] as the expansion computed it (nested sequences flattened; a
   LINE becomes a sequence of its elements end to end), as numbers: positions that
   were expressions of variables are frozen at their current values; implicit drifts
   are not written (the positions imply them), nor the sequence's own
   ``$start``/``$end`` markers (MAD-X adds them);
5. the ``BEAM`` command, with the attributes the source gave it (expressions kept).

Numbers are written with ``repr`` (17 significant digits): reading the file back gives
the same floats.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from ..errors import MadxError
from . import ast as A
from .evaluator import CONSTANTS, Deferred
from .sequence import ELEMENT_TOLERANCE

if TYPE_CHECKING:  # pragma: no cover
    from .live import LatticeState

#: Placement attributes the interpreter keeps on a definition; the sequence says them.
_PLACEMENT = frozenset({"at", "from", "refpos"})

#: MAD-X's logical attributes (of elements and BEAM): MAD-X reads ``true``/``false`` only, and the
#: interpreter keeps ``entrance=true`` as the number 1.
_LOGICAL = frozenset({"kill_ent_fringe", "kill_exi_fringe", "thick", "no_cavity_totalpath",
                      "entrance", "exit", "bunched", "radiate"})

_LINE = 100  # wrap long statements near this many characters


def number_text(x: float) -> str:
    """A float as MAD-X reads it back to the same value (``repr``, 17 digits)."""
    x = float(x)
    if not math.isfinite(x):
        raise MadxError(f"cannot write the non-finite number {x!r} to a MAD-X file")
    return repr(x)


def expr_text(x: object) -> str:
    """MAD-X text of an expression tree of :mod:`madcrab.madx.ast` (or a value).

    Binary operations are fully parenthesised and negative numbers bracketed, so that the
    text reads back to the same tree whatever MAD-X's precedence rules."""
    t = type(x)
    if t is bool:
        return "true" if x else "false"
    if t is float or t is int:
        s = number_text(x)
        return f"({s})" if s.startswith("-") else s
    if t is str:
        return f'"{x}"'
    if t is A.Var:
        return x.name
    if t is A.Attr:
        return f"{x.obj}->{x.attr}"
    if t is A.Call:
        return f"{x.func}({', '.join(expr_text(a) for a in x.args)})"
    if t is A.BinOp:
        return f"({expr_text(x.left)} {x.op} {expr_text(x.right)})"
    if t is A.Neg:
        return f"(-{expr_text(x.operand)})"
    if t is A.Array or isinstance(x, (list, tuple)):
        items = x.items if t is A.Array else x
        return "{" + ", ".join(expr_text(a) for a in items) + "}"
    if t is Deferred:
        return expr_text(x.expr)
    try:
        return expr_text(float(x))  # numpy scalars
    except (TypeError, ValueError):
        raise MadxError(f"cannot write {x!r} ({t.__name__}) to a MAD-X file") from None


def _assign(name: str, v: object) -> str:
    """``name=value`` or ``name:=expression`` (an attribute or a variable)."""
    if type(v) is Deferred:
        return f"{name}:={expr_text(v.expr)}"
    if name in _LOGICAL and isinstance(v, (bool, int, float)):
        return f"{name}={'true' if v else 'false'}"
    return f"{name}={expr_text(v)}"


def _statement(head: str, parts: list[str]) -> str:
    """``head, a, b, ...;`` wrapped at about :data:`_LINE` characters."""
    lines = [head]
    for p in parts:
        if len(lines[-1]) + len(p) + 2 > _LINE:
            lines[-1] += ","
            lines.append("  " + p)
        else:
            lines[-1] += ", " + p
    return "\n".join(lines) + ";"


def _attr_refs(x: object, out: set[str]) -> set[str]:
    """Objects an expression reads with ``obj->attr``."""
    t = type(x)
    if t is A.Attr:
        out.add(x.obj)
    elif t is A.Call:
        for a in x.args:
            _attr_refs(a, out)
    elif t is A.BinOp:
        _attr_refs(x.left, out)
        _attr_refs(x.right, out)
    elif t is A.Neg:
        _attr_refs(x.operand, out)
    elif t is A.Array:
        for a in x.items:
            _attr_refs(a, out)
    elif t is Deferred:
        _attr_refs(x.expr, out)
    return out


def madx_text(state: LatticeState) -> str:
    """The MAD-X text of the lattice that ``state`` (the interpreter's live state of a
    built lattice) describes; see the module docstring for what it holds."""
    interp, lat = state.interp, state.lat
    ev = interp.ev
    seq_name = state.name
    own_markers = {f"{seq_name}$start", f"{seq_name}$end"}
    out: list[str] = [f"! {seq_name}: written by madcrab (Lattice.to_madx)", ""]

    # 1. variables
    out.append("! variables")
    for name, v in ev.values.items():
        if name in CONSTANTS or isinstance(v, str):
            continue
        out.append(f"{name} = {expr_text(v)};")
    for name, d in ev.deferred.items():
        if name in CONSTANTS:
            continue
        out.append(f"{name} := {expr_text(d.expr)};")

    # 2. options that change how a file is read
    for option in ("rbarc", "sympl"):
        if not interp.options.get(option, True):
            out += ["", f"option, {option}=false;"]

    # 3. elements: those placed, then those an expression reads
    placed = []  # (definition, centre [m])
    reach = 0.0   # the exit of the last node written [m]
    if seq_name in interp.sequences and state.use_range is None:
        # the centres as the expansion computed them (not the sum of the lengths, which
        # drops the gaps below 1e-6 m: they would add up into a drift before $end)
        nodes = interp._expander().nodes(interp.sequences[seq_name])
        # after a CYCLE on a thick element the first one reaches before s = 0 (MAD-X
        # counts from its centre): written from its entry, as the lattice lays it out
        shift = max(0.0, -(nodes[0].centre - 0.5 * nodes[0].length)) if nodes else 0.0
        for n in nodes:
            reach = max(reach, n.centre + 0.5 * n.length + shift)
            if n.target.name not in own_markers:
                placed.append((n.target, n.centre + shift))
    else:  # a LINE or the range of a USE: the elements end to end
        by_obj = {id(d.obj): d for d in state.defs if d.obj is not None}
        for e, s_exit in zip(lat.nominal_elements, lat.s.tolist(), strict=True):
            d = by_obj.get(id(e))
            if d is not None and d.name not in own_markers:  # not an implicit drift
                placed.append((d, s_exit - 0.5 * e.length))
    defs: dict[str, object] = {}
    for d, _ in placed:
        defs.setdefault(d.name, d)
    reads: set[str] = set()
    for d in ev.deferred.values():
        _attr_refs(d, reads)
    todo = list(defs.values())
    while todo:
        for v in todo.pop().attrs.values():
            _attr_refs(v, reads)
        for r in sorted(reads):
            if r not in defs and r in interp.elements:
                defs[r] = interp.elements[r]
                todo.append(defs[r])
    out += ["", "! elements"]
    for d in defs.values():
        parts = [_assign(k, v) for k, v in d.attrs.items() if k not in _PLACEMENT]
        out.append(_statement(f"{d.name}: {d.base}", parts))

    # 4. the sequence
    # the declared length, unless the nodes reach further than MAD-X's tolerance of an
    # overlap (a CYCLE on a thick element puts a copy of it after the end)
    # (the range of a USE is written as its own sequence: its length)
    length = lat.length if lat.sequence_length is None or state.use_range is not None \
        else lat.sequence_length
    if lat.sequence_length is not None and reach > length + ELEMENT_TOLERANCE:
        length = reach
    out += ["", f"{seq_name}: sequence, l={number_text(length)}, refer=centre;"]
    for d, centre in placed:
        out.append(f"  {d.name}, at={number_text(centre)};")
    out.append("endsequence;")

    # 5. the beam
    params = dict(interp.beams.get(None, {}))
    own = interp.beams.get(seq_name, {})
    if any(k in own for k in ("energy", "pc", "gamma", "beta", "brho")):
        for k in ("energy", "pc", "gamma", "beta", "brho"):
            params.pop(k, None)
    params.update(own)
    parts = []
    for k, v in params.items():
        if k == "sequence":
            continue
        parts.append(f"{k}={v}" if k == "particle" else _assign(k, v))
    out += ["", _statement("beam", parts), ""]

    # 6. EALIGN's misalignments, node by node (``name[k]``: the k-th node of that name)
    errors = lat.align_errors
    if errors is not None and np.any(errors):
        from ..elements.misalign import MISALIGNMENTS

        out += ["! EALIGN errors", f"use, sequence={seq_name};"]
        seen: dict[str, int] = {}
        for e, row in zip(lat.elements, np.asarray(errors, dtype=float).tolist(), strict=True):
            seen[e.name] = k = seen.get(e.name, 0) + 1
            if not any(row) or e.name in own_markers:
                continue
            values = ", ".join(f"{a}={number_text(v)}" for a, v in zip(MISALIGNMENTS, row,
                                                                       strict=True) if v)
            out += ["select, flag=error, clear;",
                    f"select, flag=error, range={e.name}[{k}];", f"ealign, {values};"]
        out += ["select, flag=error, clear;", ""]

    # 7. EFCOMP's field errors, node by node, as absolute integrated errors
    field = lat.field_errors
    if field is not None and np.any(field):
        out += ["! EFCOMP errors", f"use, sequence={seq_name};"] if errors is None or \
            not np.any(errors) else ["! EFCOMP errors"]
        seen = {}
        for e, row in zip(lat.elements, np.asarray(field, dtype=float), strict=True):
            seen[e.name] = k = seen.get(e.name, 0) + 1
            if not np.any(row) or e.name in own_markers:
                continue
            parts = [f"{a}={{{', '.join(number_text(v) for v in row[p])}}}"
                     for p, a in enumerate(("dkn", "dks")) if np.any(row[p])]
            out += ["select, flag=error, clear;",
                    f"select, flag=error, range={e.name}[{k}];",
                    f"efcomp, {', '.join(parts)};"]
        out += ["select, flag=error, clear;", ""]
    return "\n".join(out)
