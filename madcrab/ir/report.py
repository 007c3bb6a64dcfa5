"""The IR check's report: :class:`Quantity` (one number with its unit and source) and
:class:`IRReport` (quantities, criteria, notes; text and JSON)."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass

import numpy as np

from . import criteria as cr
from .equations import number_citations

__all__ = ["IRReport", "Quantity"]


@dataclass
class Quantity:
    """One reported number (or vector, or name, or list of names) with its unit and the
    paper equation (or method) it comes from (cited ``Eq. (63) CCstrength``)."""

    value: object
    unit: str = ""
    equation: str = ""
    note: str = ""

    def __post_init__(self):
        self.value = _plain(self.value)
        self.equation = number_citations(self.equation)
        self.note = number_citations(self.note)

    def to_dict(self) -> dict:
        out = {"value": _plain(self.value), "unit": self.unit, "equation": self.equation}
        if self.note:
            out["note"] = self.note
        return out


def _plain(v: object) -> object:
    """JSON-friendly copy: numpy scalars and arrays to floats and lists."""
    if isinstance(v, np.ndarray):
        return [_plain(x) for x in v.tolist()]
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    if isinstance(v, dict):
        return {k: _plain(x) for k, x in v.items()}
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return str(v)
    return v


def _fmt(v: object) -> str:
    if isinstance(v, str):
        return v
    if isinstance(v, (list, tuple, np.ndarray)):
        if all(isinstance(x, str) for x in v):
            return ", ".join(v)
        return "[" + ", ".join(f"{float(x):.4g}" for x in v) + "]"
    if isinstance(v, bool) or v is None:
        return str(v)
    try:
        return f"{float(v):.6g}"
    except (TypeError, ValueError):
        return str(v)


class IRReport:
    """The result of :func:`madcrab.check_ir`.

    Every reported quantity is an attribute of the same name as its JSON key, a
    :class:`Quantity` (``value``, ``unit``, ``equation``): e.g. ``report.k_eta.value``.
    ``criteria`` is a list of :class:`madcrab.ir.criteria.Criterion`, the paper's (their
    names start with the paper's equation) and the exact ones (names start with
    ``exact``); ``passed`` is True when none of them FAILs (``N/A`` criteria, which
    cannot fail, do not count). ``notes`` says what was inferred, assumed, or what to
    change. ``str(report)`` is the verdict table and the notes; ``report.text(True)``
    adds every quantity.
    """

    def __init__(self, lattice_name: str, quantities: dict[str, Quantity],
                 criteria: list[cr.Criterion], notes: list[str], phase_formula: str):
        self.lattice = lattice_name
        self.quantities = dict(quantities)
        self.criteria = list(criteria)
        for c in self.criteria:
            c.equation = number_citations(c.equation)
            c.note = number_citations(c.note)
        self.notes = [number_citations(n) for n in notes]
        #: the formula and every input of the allowed phase error, as text
        self.allowed_delta_psi_formula = number_citations(phase_formula)

    def __getattr__(self, name: str) -> Quantity:
        q = self.__dict__.get("quantities", {})
        if name in q:
            return q[name]
        raise AttributeError(f"IRReport has no quantity {name!r}")

    def __dir__(self):
        return sorted(set(super().__dir__()) | set(self.quantities))

    @property
    def passed(self) -> bool:
        """True when no criterion FAILs."""
        return all(c.passed for c in self.criteria)

    def criterion(self, name: str) -> cr.Criterion:
        """The criterion whose name or equation label contains ``name``."""
        for c in self.criteria:
            if name == c.name or name in c.name or name in c.equation:
                return c
        raise KeyError(f"no criterion {name!r}: {[c.name for c in self.criteria]}")

    def to_dict(self) -> dict:
        out = {"lattice": self.lattice, "passed": self.passed}
        out.update({k: q.to_dict() for k, q in self.quantities.items()})
        # the cavity groups as plain lists of names (also under their Quantity keys)
        for side in ("crab_before", "crab_after"):
            if side in self.quantities:
                out[side] = list(self.quantities[side].value)
        out["criteria"] = [_plain(c.to_dict()) for c in self.criteria]
        out["allowed_delta_psi_formula"] = self.allowed_delta_psi_formula
        out["notes"] = list(self.notes)
        return out

    def to_json(self, path: str | None = None, indent: int = 2) -> str:
        """The whole report as JSON (written to ``path`` too when given)."""
        text = json.dumps(self.to_dict(), indent=indent, allow_nan=False)
        if path is not None:
            with open(path, "w") as f:
                f.write(text + "\n")
        return text

    def text(self, verbose: bool = False) -> str:
        """The verdict table (value beside limit), the notes, the result; with
        ``verbose`` every quantity and the allowed-phase formula too."""
        lines = [f"madcrab check: {self.lattice}"]
        lines.append(f"{'criterion':<50} {'value':>11} {'limit':>11} {'unit':<5} "
                     f"{'value/limit':>11} {'verdict':<7} equation")
        for c in self.criteria:
            ratio = "" if c.ratio is None else f"{c.ratio:.4g}"
            lines.append(f"{c.name:<50} {_fmt(c.value):>11} {_fmt(c.limit):>11} "
                         f"{c.unit:<5} {ratio:>11} {c.verdict:<7} {c.equation}")
            if c.verdict == cr.NOT_APPLICABLE or c.note:
                lines.append(f"    ({c.note})")
        if self.notes:
            lines.append("")
            lines.append("notes:")
            lines.extend(f"  - {n}" for n in self.notes)
        if verbose:
            lines.append("")
            lines.append(f"{'quantity':<22} {'value':>34} {'unit':<6} equation")
            for k, q in self.quantities.items():
                lines.append(f"{k:<22} {_fmt(q.value):>34} {q.unit:<6} {q.equation}")
                if q.note:
                    lines.append(f"{'':<22} ({q.note})")
            lines.append("")
            lines.append("allowed phase error:")
            lines.extend("  " + s for s in self.allowed_delta_psi_formula.splitlines())
        lines.append("")
        lines.append("RESULT: " + ("PASS" if self.passed else "FAIL") + " ("
                     + ", ".join(f"{v} {sum(c.verdict == v for c in self.criteria)}"
                                 for v in (cr.PASS, cr.FAIL, cr.NOT_APPLICABLE)) + ")")
        return "\n".join(lines)

    def __str__(self) -> str:
        return self.text(verbose=False)

    def __repr__(self) -> str:
        return f"<IRReport {self.lattice!r}: {'PASS' if self.passed else 'FAIL'}>"
