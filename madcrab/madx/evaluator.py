"""MAD-X expressions: constants, functions, variables and deferred expressions.

MAD-X semantics, checked against MAD-X 5.09.03 through cpymad:

- ``a = expr`` evaluates ``expr`` now; ``a := expr`` stores it and evaluates it each time
  ``a`` is read, with the values current then. A deferred value is cached until the next
  assignment of anything (so repeated reads during a load cost one evaluation).
- An undefined variable reads as 0 (MAD-X: silently). madcrab warns once per name with the
  file and line of the first use; ``strict=True`` raises :class:`~madcrab.MadxNameError`.
  In an element position (``at=``, ``from=``) an undefined name is always an error.
- Division by zero gives 0 in MAD-X; madcrab does the same with a warning.
- ``round`` rounds half to even (MAD-X: ``round(2.5) = 2``); ``frac(-1.7) = -0.7``.
- Deferred expressions that depend on each other in a cycle raise
  :class:`~madcrab.MadxCycleError` naming the chain and where it was defined.
- ``ranf()``, ``gauss()``, ``tgauss(cut)`` draw from MAD-X's own generator
  (:mod:`madcrab.madx.rng`, seeded as MAD-X and by ``EOPTION, SEED``): immediate
  expressions get MAD-X's numbers. MAD-X draws again at every evaluation of a deferred
  one, and in the commands madcrab skips; after those the numbers differ (warned).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator

import numpy as np

from ..errors import MadxCycleError, MadxError, MadxNameError
from .ast import Array, Attr, BinOp, Call, Neg, Var
from .rng import MadxRandom

#: MAD-X's ``version`` variable: cpymad's MAD-X 5.09.03 reports 50902.
MADX_VERSION = 50902.0

#: MAD-X's symbolic constants (values read from MAD-X 5.09.03).
CONSTANTS: dict[str, float] = {
    "pi": math.pi,
    "twopi": 2 * math.pi,
    "degrad": 180.0 / math.pi,
    "raddeg": math.pi / 180.0,
    "e": math.e,
    "amu0": 4e-7 * math.pi,
    "emass": 0.51099895e-3,
    "mumass": 0.1056583755,
    "nmass": 0.93956542052,
    "pmass": 0.93827208816,
    "umass": 0.93149410242,
    "clight": 299792458.0,
    "qelect": 1.602176634e-19,
    "hbar": 6.582119569e-25,
    "erad": 2.8179403262e-15,
    "prad": 2.8179403262e-15 * 0.51099895e-3 / 0.93827208816,
    "version": MADX_VERSION,
    "true": 1.0,
    "false": 0.0,
}


def _frac(x: float) -> float:
    return math.fmod(x, 1.0)


def _integral(f: Callable) -> Callable[[float], float]:
    """``floor``, ``ceil``, ``round``, ``trunc`` as C's: an infinity or nan is returned
    as it is (Python's raise)."""
    def g(x: float) -> float:
        return float(f(x)) if math.isfinite(x) else float(x)
    return g


def _sinc(x: float) -> float:
    return math.sin(x) / x if x != 0 else 1.0


def _sqrt(x: float) -> float:
    return math.sqrt(x) if x >= 0 else math.nan


def _log(x: float) -> float:
    if x > 0:
        return math.log(x)
    return -math.inf if x == 0 else math.nan


def _log10(x: float) -> float:
    if x > 0:
        return math.log10(x)
    return -math.inf if x == 0 else math.nan


def _safe(f: Callable) -> Callable:
    """Wrap a math function so a domain error gives nan and an overflow +-inf, as C's
    libm does in MAD-X (``exp(1000)`` is inf)."""
    def g(*args):
        try:
            return f(*args)
        except ValueError:
            return math.nan
        except OverflowError:
            twin = getattr(np, f.__name__, None)
            if twin is None:
                return math.nan
            with np.errstate(all="ignore"):
                return float(twin(*args))
    return g


#: One- and two-argument functions of MAD-X expressions.
FUNCTIONS: dict[str, Callable[..., float]] = {
    "sqrt": _sqrt, "exp": _safe(math.exp), "log": _log, "log10": _log10,
    "sin": _safe(math.sin), "cos": _safe(math.cos), "tan": _safe(math.tan),
    "asin": _safe(math.asin), "acos": _safe(math.acos), "atan": math.atan,
    "sinh": _safe(math.sinh), "cosh": _safe(math.cosh), "tanh": math.tanh,
    "asinh": math.asinh, "acosh": _safe(math.acosh), "atanh": _safe(math.atanh),
    "sinc": _sinc, "abs": abs, "erf": math.erf, "erfc": math.erfc,
    "floor": _integral(math.floor), "ceil": _integral(math.ceil),
    "round": _integral(round), "frac": _frac,
    "int": _integral(math.trunc), "trunc": _integral(math.trunc),
    "atan2": math.atan2, "max": max, "min": min, "mod": _safe(math.fmod),
}

#: Random functions: drawn from MAD-X's generator (:class:`~madcrab.madx.rng.MadxRandom`)
RANDOM_FUNCTIONS = ("ranf", "gauss", "tgauss")

_COMPARE = {
    "<": lambda a, b: a < b, ">": lambda a, b: a > b, "<=": lambda a, b: a <= b,
    ">=": lambda a, b: a >= b, "==": lambda a, b: a == b, "<>": lambda a, b: a != b,
    "!=": lambda a, b: a != b,
}


class Deferred:
    """A deferred expression ``name := expr`` with the position it was written at."""

    __slots__ = ("expr", "pos")

    def __init__(self, expr: object, pos: tuple | None):
        self.expr = expr
        self.pos = pos


def free_names(expr: object, out: set | None = None) -> set:
    """Variable names (and ``"obj->attr"`` references) an expression reads."""
    if out is None:
        out = set()
    # A loop, not recursion: a sum of thousands of terms is a tree that deep.
    todo = [expr]
    while todo:
        x = todo.pop()
        t = type(x)
        if t is float or t is str or t is int or x is None or t is bool:
            continue
        if t is Var:
            out.add(x.name)
        elif t is BinOp:
            todo.append(x.right)
            todo.append(x.left)
        elif t is Neg:
            todo.append(x.operand)
        elif t is Call:
            todo.extend(x.args)
        elif t is Array:
            todo.extend(x.items)
        elif t is Attr:
            out.add(f"{x.obj}->{x.attr}")
    return out


def calls_random(expr: object, without_arguments: bool = False) -> bool:
    """True when an expression calls one of :data:`RANDOM_FUNCTIONS` (``ranf()`` or
    ``gauss()``, without an argument, if ``without_arguments``)."""
    todo = [expr]
    while todo:
        x = todo.pop()
        t = type(x)
        if t is BinOp:
            todo.append(x.right)
            todo.append(x.left)
        elif t is Neg:
            todo.append(x.operand)
        elif t is Call:
            if x.func in RANDOM_FUNCTIONS and not (without_arguments and x.args):
                return True
            todo.extend(x.args)
        elif t is Array:
            todo.extend(x.items)
    return False


def _where(pos: tuple | None) -> tuple:
    if pos is None:
        return None, None, None
    return (pos + (None, None, None))[:3]


class Evaluator:
    """The variables of one MAD-X session and the evaluation of expressions.

    Parameters
    ----------
    warn : callable
        ``warn(message, pos, error_class)``: emit a warning (or raise in strict mode).
    attr_lookup : callable, optional
        ``attr_lookup(obj, attr, pos) -> float`` for ``obj->attr``.
    """

    def __init__(self, warn: Callable, attr_lookup: Callable | None = None):
        self.values: dict[str, float] = {}
        self.deferred: dict[str, Deferred] = {}
        self.cache: dict[str, float] = {}
        #: names that keep their first value: MAD-X's predefined constants (``pi``,
        #: ``clight``, the masses, ``version``; not ``true``/``false``, which MAD-X 5.09
        #: lets a file define, measured) and those declared ``const``
        self.const: set[str] = set(CONSTANTS) - {"true", "false"}
        self.defined_at: dict[str, tuple] = {}
        self.warn = warn
        self.attr_lookup = attr_lookup
        self.warned_undefined: set[str] = set()
        self._stack: list[str] = []
        #: what is being computed (a variable, or ``("qf", "k1")`` for ``qf->k1``),
        #: named in warnings
        self.reader: str | tuple[str, str] | None = None
        #: MAD-X's random stream (``ranf``, ``gauss``, ``tgauss``; ``EOPTION, SEED``)
        self.random = MadxRandom()
        self.position_context = False
        self.attr_read = False

    # ------------------------------------------------------------------ variables
    def set_value(self, name: str, value: object, pos: tuple | None = None) -> None:
        """``name = value`` (already evaluated)."""
        self.deferred.pop(name, None)
        self.values[name] = value
        self.defined_at[name] = pos
        if self.cache:
            self.cache.clear()

    def set_deferred(self, name: str, expr: object, pos: tuple | None = None) -> None:
        """``name := expr``; a plain number is stored as a value."""
        if type(expr) is float:
            self.set_value(name, expr, pos)
            return
        self.values.pop(name, None)
        self.deferred[name] = Deferred(expr, pos)
        self.defined_at[name] = pos
        if self.cache:
            self.cache.clear()

    def invalidate(self) -> None:
        """Forget cached deferred values after an element attribute changed: only needed
        when a cached value read an attribute (``->``) since the last clearing."""
        if self.attr_read:
            self.attr_read = False
            self.cache.clear()

    def is_defined(self, name: str) -> bool:
        return name in self.values or name in self.deferred or name in CONSTANTS

    def names(self) -> Iterator[str]:
        yield from self.values
        yield from self.deferred

    def lookup(self, name: str, pos: tuple | None = None) -> float:
        """The current value of a variable (0 with a warning if undefined)."""
        v = self.values.get(name)
        if v is not None:
            return v
        v = self.cache.get(name)
        if v is not None:
            return v
        d = self.deferred.get(name)
        if d is not None:
            return self._eval_deferred(name, d)
        v = CONSTANTS.get(name)
        if v is not None:
            return v
        return self._undefined(name, pos)

    def _eval_deferred(self, name: str, d: Deferred) -> float:
        stack = self._stack
        if name in stack:
            chain = stack[stack.index(name):] + [name]
            file, line, col = _where(d.pos)
            raise MadxCycleError(
                "deferred expressions form a cycle: " + " -> ".join(chain),
                file, line, col)
        stack.append(name)
        try:
            v = self.eval(d.expr)
        finally:
            stack.pop()
        self.cache[name] = v
        return v

    def reader_text(self) -> str:
        """``"; read by NAME"``: the variable (deferred, or being assigned) or element
        attribute whose value is being computed, for warnings; else ``""``."""
        who = self._stack[-1] if self._stack else self.reader
        if type(who) is tuple:   # (element, attribute)
            who = "->".join(who)
        return f"; read by {who}" if who else ""

    def _undefined(self, name: str, pos: tuple | None) -> float:
        if self.position_context:
            file, line, col = _where(pos)
            raise MadxNameError(f"undefined variable {name!r} in an element position",
                                file, line, col)
        if name not in self.warned_undefined:
            self.warned_undefined.add(name)
            self.warn(f"undefined variable {name!r} taken as 0 (as MAD-X does)"
                      + self.reader_text(), pos, MadxNameError)
        return 0.0

    # ------------------------------------------------------------------ evaluation
    def eval(self, x: object) -> object:
        """Evaluate an expression tree to a float (a list for an array, a str for a string)."""
        t = type(x)
        if t is float:
            return x
        if t is Var:
            return self.lookup(x.name, x.pos)
        if t is BinOp:
            op = x.op
            a = self.eval(x.left)
            if op == "&&":
                return 1.0 if (a and self.eval(x.right)) else 0.0
            if op == "||":
                return 1.0 if (a or self.eval(x.right)) else 0.0
            b = self.eval(x.right)
            try:
                if op == "+":
                    return a + b
                if op == "-":
                    return a - b
                if op == "*":
                    return a * b
                if op == "/":
                    if b == 0:
                        self.warn("division by zero gives 0 (as MAD-X does)", _first_pos(x),
                                  MadxError)
                        return 0.0
                    return a / b
                if op == "^":
                    try:
                        r = a ** b
                    except ZeroDivisionError:
                        return math.inf
                    return r if type(r) is float else math.nan
                cmp = _COMPARE.get(op)
                if cmp is not None:
                    return 1.0 if cmp(a, b) else 0.0
            except TypeError:
                file, line, col = _where(_first_pos(x))
                raise MadxError(f"operator {op!r} cannot combine {a!r} and {b!r}",
                                file, line, col) from None
            except OverflowError:
                return math.inf
            raise MadxError(f"unknown operator {op!r}")
        if t is Neg:
            v = self.eval(x.operand)
            if isinstance(v, list):
                return [-e for e in v]
            try:
                return -v
            except TypeError:
                raise MadxError(f"cannot negate {v!r}") from None
        if t is Call:
            return self._call(x)
        if t is Attr:
            self.attr_read = True
            if self.attr_lookup is None:
                return self._undefined(f"{x.obj}->{x.attr}", x.pos)
            return self.attr_lookup(x.obj, x.attr, x.pos)
        if t is Array:
            return [self.eval(e) for e in x.items]
        if t is str:
            return x
        if t is int or t is bool:
            return float(x)
        if x is None:
            return 0.0
        raise MadxError(f"cannot evaluate {x!r}")

    def eval_number(self, x: object, pos: tuple | None = None) -> float:
        """Evaluate and insist on a number."""
        v = self.eval(x)
        if type(v) is float:
            return v
        if isinstance(v, (int, bool)):
            return float(v)
        file, line, col = _where(pos)
        raise MadxError(f"expected a number, got {v!r}", file, line, col)

    def eval_position(self, x: object, pos: tuple | None = None) -> float:
        """Evaluate an element position: an undefined name is an error."""
        if type(x) is float:
            return x
        self.position_context = True
        try:
            return self.eval_number(x, pos)
        finally:
            self.position_context = False

    def _call(self, x: Call) -> float:
        name = x.func
        f = FUNCTIONS.get(name)
        file, line, col = _where(x.pos)
        if f is not None:
            args = [self.eval(a) for a in x.args]
            if not all(type(a) is float for a in args):
                raise MadxError(f"{name}() expects numbers, got {args!r}", file, line, col)
            try:
                return float(f(*args))
            except TypeError:
                raise MadxError(f"{name}() takes a different number of arguments "
                                f"than {len(args)}", file, line, col) from None
        if name in RANDOM_FUNCTIONS:
            if name == "ranf":
                return self.random.ranf()
            if name == "gauss":
                return self.random.gauss()
            if len(x.args) != 1:
                raise MadxError("tgauss() takes one argument, the cut in sigmas",
                                file, line, col)
            return self.random.tgauss(self.eval_number(x.args[0]))
        if name == "table":
            self.warn("table() reads a table that madcrab does not compute; taken as 0"
                      + self.reader_text(), x.pos, MadxNameError)
            return 0.0
        if name == "exist":
            return 1.0 if x.args and isinstance(x.args[0], Var) and \
                self.is_defined(x.args[0].name) else 0.0
        raise MadxNameError(f"unknown function {name!r}", file, line, col)


def _first_pos(x: object) -> tuple | None:
    """The source position of the first named thing in an expression, if any."""
    t = type(x)
    if t in (Var, Attr, Call):
        return x.pos
    if t is BinOp:
        return _first_pos(x.left) or _first_pos(x.right)
    if t is Neg:
        return _first_pos(x.operand)
    if t is Array:
        for e in x.items:
            p = _first_pos(e)
            if p:
                return p
    return None
