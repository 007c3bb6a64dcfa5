"""What the parts of the MAD-X interpreter share: element definitions, the signals of
``return``/``exit``, argument helpers and limits."""

from __future__ import annotations

import re
import weakref
from collections.abc import Callable

from ..elements import Element
from ..errors import MadxError
from . import ast as A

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


def _gone() -> None:
    return None


def weak_reference(obj: object | None) -> Callable[[], object | None]:
    """``weakref.ref(obj)``; for None (an object already gone when its holder was
    pickled or copied) a reference that gives None. The session's back-references are
    weak (:class:`OwnerMethod`, ``live.LatticeState``), so that a dropped lattice and its
    interpreter are freed without the cycle collector."""
    return weakref.ref(obj) if obj is not None else _gone


class OwnerMethod:
    """``getattr(owner, name)``, called through a weak reference to ``owner``: a
    callback that does not keep its owner alive. The evaluator's warnings and ``a->b``
    reads go to the interpreter that owns it this way, so that there is no cycle
    between the two and a dropped session is freed at once, not by a pass of the cycle
    collector over every object of the process. It pickles and copies with its owner."""

    __slots__ = ("_owner", "_name")

    def __init__(self, owner: object, name: str):
        self._owner = weak_reference(owner)
        self._name = name

    def __call__(self, *args, **kwargs):
        owner = self._owner()
        if owner is None:
            raise MadxError(f"the MAD-X session is gone (its {self._name} was called)")
        return getattr(owner, self._name)(*args, **kwargs)

    def __reduce__(self):
        return OwnerMethod, (self._owner(), self._name)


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


def select_criteria(args: dict, error: Callable[[str], Exception]) -> dict:
    """What a SELECT (``args``: name -> argument) chooses by: ``class``, ``pattern`` (a
    regular expression of the lower-case text; ``error(message)`` is raised when it is
    none) and ``range_text`` (``a/b``, lower case), those it names."""
    sel: dict = {}
    if "class" in args:
        sel["class"] = _name_arg(args["class"])
    if "pattern" in args:
        text = (_string_arg(args["pattern"]) or "").lower()
        try:
            sel["pattern"] = re.compile(text)
        except re.error as exc:
            raise error(f"select pattern {text!r} is not a regular expression: "
                        f"{exc}") from None
    if "range" in args:
        sel["range_text"] = (_string_arg(args["range"]) or "").lower()
    return sel
