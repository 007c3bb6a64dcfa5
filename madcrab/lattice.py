"""A Lattice: the beam and the ordered elements of one expanded sequence, with ``s``.

The interpreter (:mod:`madcrab.madx.interpreter`) builds it; optics code reads
``elements`` and ``beam`` only. ``vars`` gives read and write access to the MAD-X
variables it was built from: setting one re-evaluates every element attribute (and
position) that depends on it.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator, MutableMapping

import numpy as np
import pandas as pd

from .beam import Beam
from .elements._core import batch_memo
from .elements.base import Element, physics_keys
from .errors import MadcrabError


def _cell(v: object, is_list: bool) -> object:
    """A table cell: a tuple for a list attribute, a float (or the value) otherwise."""
    if is_list:
        return tuple(v) if isinstance(v, (list, tuple)) else (v,)
    if isinstance(v, bool):
        return float(v)
    return v


class Lattice:
    """An expanded beam line (drifts included) and its reference particle.

    Parameters
    ----------
    elements : list of Element
        In order along ``s``; implicit drifts included.
    beam : Beam
    name : str
        Sequence (or line) name.
    vars : MutableMapping, optional
        The variables of the MAD-X session (see :attr:`vars`).
    warnings : list of str, optional
        Warnings raised while building it (also emitted as ``MadxWarning``).
    """

    def __init__(self, elements: list[Element], beam: Beam | None = None, name: str = "",
                 vars: MutableMapping | None = None, warnings: list[str] | None = None):
        self.elements = list(elements)
        self.beam = beam if beam is not None else Beam()
        self.name = name
        self._vars = vars if vars is not None else {}
        self.warnings = list(warnings or [])
        self._rebuild = None  # set by the interpreter: callable returning new elements
        self._madx_text = None  # set by the interpreter: callable giving the MAD-X text
        #: names of every SEQUENCE (and LINE) the input defined
        self.sequence_names: list[str] = []
        self.line_names: list[str] = []
        #: the declared ``L`` of the sequence [m] (MAD-X's TWISS summary LENGTH); the sum
        #: of the element lengths (:attr:`length`) can differ from it by the gaps below
        #: 1e-6 m that MAD-X drops
        self.sequence_length: float | None = None
        #: options of the element maps every optics call on this lattice uses (see
        #: ``madcrab.elements._core.MAP_OPTIONS``: ``{"madx_chromatic": False}`` for
        #: madcrab's exact off-momentum bends); they travel with the lattice
        self.options: dict[str, object] = {}
        #: MAD-X EALIGN's misalignment of each node, ``(n, 6)``: ``dx, dy, ds`` [m],
        #: ``dphi, dtheta, dpsi`` [rad] (:data:`~madcrab.elements.misalign.MISALIGNMENTS`),
        #: or None (none assigned). The elements' own misalignment attributes add to it
        #: (:meth:`misalignments`); rows follow :attr:`elements`
        self.align_errors: np.ndarray | None = None
        self._field_errors: np.ndarray | None = None
        self._nominal: list[Element] | None = None

    # ------------------------------------------------------------------ field errors
    @property
    def field_errors(self) -> np.ndarray | None:
        """MAD-X EFCOMP's field errors of each node, ``(n, 2, m)``: ``[i, 0, j]`` the
        normal and ``[i, 1, j]`` the skew integrated strength error of order ``j``
        (``knl`` units, 1/m^j), or None (none assigned). Rows follow :attr:`elements`.

        They are applied: a node with errors is, in :attr:`elements`, a copy of its
        element with the strengths MAD-X's TWISS gives it
        (:func:`~madcrab.elements.field_errors.with_field_errors`), so every map, orbit
        search and tracker sees them; :attr:`nominal_elements` are the elements without
        them. Setting this attribute (None removes the errors) applies the new errors to
        the nominal elements.

        Raises
        ------
        MadcrabError
            (on setting) not one row per element.
        """
        return self._field_errors

    @field_errors.setter
    def field_errors(self, errors: np.ndarray | None) -> None:
        nominal = self.nominal_elements
        if errors is not None:
            errors = np.array(errors, dtype=float)
            if errors.ndim != 3 or errors.shape[:2] != (len(nominal), 2):
                raise MadcrabError(
                    f"lattice {self.name!r}: field_errors has shape {errors.shape}, not "
                    f"({len(nominal)}, 2, m) (one row per element, normal and skew: were "
                    "elements added or removed after the errors were assigned?)")
            if not np.any(errors):
                errors = None
        self._field_errors = errors
        self._set_nominal(nominal)

    @property
    def nominal_elements(self) -> list[Element]:
        """The elements without the :attr:`field_errors` (:attr:`elements` when there
        are none)."""
        return self.elements if self._nominal is None else self._nominal

    def _set_nominal(self, nominal: list[Element]) -> None:
        """Make :attr:`elements` the ``nominal`` elements with :attr:`field_errors`
        applied (after the nominal ones were rebuilt or changed)."""
        if self._field_errors is None:
            self._nominal = None
            self.elements = list(nominal)
            return
        from .elements.field_errors import apply_field_errors

        self._nominal = list(nominal)
        self.elements = apply_field_errors(self._nominal, self._field_errors)

    # ------------------------------------------------------------------ derived data
    def parameters_key(self) -> tuple:
        """What everything derived from the lattice depends on: the beam, the elements
        and their parameters (the key of the element map caches) and extra attributes
        (fringe switches ...). Made once within
        :func:`~madcrab.elements._core.fixed_parameters` (one optics computation)."""
        def compute():
            b = self.beam
            errors = self.align_errors
            return ((b.mass, b.energy, b.charge, float(getattr(b, "bv", 1.0))),
                    tuple(id(e) for e in self.elements),
                    tuple((e._param_key() if hasattr(e, "_param_key") else e._bv_key(),
                           tuple(e.extra.values())) for e in self.elements),
                    None if errors is None else np.asarray(errors, dtype=float).tobytes())
        return batch_memo("parameters key", [self], compute)

    def derived(self, what: str, compute: Callable[[], object]) -> object:
        """``compute()``, kept on the lattice under ``what`` until
        :meth:`parameters_key` changes (an orbit plan, the strength columns of a
        table ...); the caller must not change what it returns."""
        store = self.__dict__.setdefault("_derived", {})
        key = self.parameters_key()
        got = store.get(what)
        if got is not None and got[0] == key:
            return got[1]
        value = compute()
        store[what] = (key, value)
        return value

    def alike(self, misaligned_apart: bool = True) -> np.ndarray:
        """For each element, the index of the first element that acts alike on any
        particle (equal :meth:`~madcrab.elements.base.Element.physics_key` and beam
        direction ``bv``): the elements whose orbit operations and tables can be
        computed once. A misaligned node (:meth:`misalignments`) acts like no other;
        with ``misaligned_apart=False`` it is grouped by its element alone (what the
        element does in its own frame: its strengths, its step between the frame
        changes). Kept as :meth:`derived` data (the keys themselves are not kept:
        tens of thousands of tuples the cycle collector would scan again and again)."""
        def by_element():
            first: dict[tuple, int] = {}
            keys = physics_keys(self.elements)
            return np.array([first.setdefault((k, e.bv), i) for i, (k, e) in
                             enumerate(zip(keys, self.elements, strict=True))], dtype=np.int64)
        own = self.derived("alike elements", by_element)
        if not misaligned_apart:
            return own

        def compute():
            index, _ = self.misalignments()
            if not len(index):
                return own
            alike = own.copy()
            alike[index] = index   # a misaligned node acts like no other
            return alike
        return self.derived("alike", compute)

    def misalignments(self) -> tuple[np.ndarray, np.ndarray]:
        """The misaligned nodes and their misalignments, ``(index (k,), errors (k, 6))``
        (``dx, dy, ds`` [m], ``dphi, dtheta, dpsi`` [rad]): :attr:`align_errors` (MAD-X's
        EALIGN) plus each element's own attributes of those names, as MAD-X 5.09 adds
        them. Kept as :meth:`derived` data.

        Raises
        ------
        MadcrabError
            :attr:`align_errors` does not have one row of six per element.
        """
        def compute():
            from .elements.misalign import permanent_misalignment

            n = len(self.elements)
            total = np.zeros((n, 6))
            if self.align_errors is not None:
                errors = np.asarray(self.align_errors, dtype=float)
                if errors.shape != (n, 6):
                    raise MadcrabError(
                        f"lattice {self.name!r}: align_errors has shape {errors.shape}, "
                        f"not ({n}, 6) (one row per element: were elements added or "
                        "removed after the errors were assigned?)")
                total += errors
            for i, e in enumerate(self.elements):
                own = permanent_misalignment(e)
                if own is not None:
                    total[i] += own
            index = np.flatnonzero(np.any(total != 0.0, axis=1))
            return index, total[index]
        return self.derived("misalignments", compute)

    # ------------------------------------------------------------------ geometry
    @property
    def s(self) -> np.ndarray:
        """``s`` at each element's exit [m], as MAD-X's TWISS ``s`` column."""
        return np.cumsum([e.length for e in self.elements]) if self.elements else np.zeros(0)

    @property
    def length(self) -> float:
        """Sum of the element lengths [m] (the last ``s``, as MAD-X's TWISS table)."""
        return float(sum(e.length for e in self.elements))

    def table(self, strengths: bool = False) -> pd.DataFrame:
        """One row per element: ``name keyword s l`` (``s`` at the exit, m) and
        ``parent`` (the user class it inherits from, if any).

        ``keyword`` is the MAD-X class as written (``hkicker``, ``rcollimator``), as in
        MAD-X's TWISS table; the element's ``keyword`` attribute names its family.

        Parameters
        ----------
        strengths : bool
            Also one column per physics attribute of any element present, as MAD-X's
            element table lists them: MAD-X names and units (``k1`` m^-2, ``angle``
            rad, ``volt`` MV, ``freq`` MHz, ``lag`` 2pi, ``tilt`` rad, ...), the current
            (evaluated) values. An attribute the element's family does not have is NaN.
            List attributes (``knl``, ``ksl`` of a MULTIPOLE) are one column holding a
            tuple per element (``()`` where the family has none). ``l`` stays the path
            length of :attr:`s` (an RBEND's arc), as in the table without strengths.
        """
        cols = {
            "name": [e.name for e in self.elements],
            "keyword": [getattr(e, "madx_keyword", e.keyword) for e in self.elements],
            "s": self.s,
            "l": [e.length for e in self.elements],
            "parent": [e.parent for e in self.elements],
        }
        if strengths:
            params = [e.params() for e in self.elements]
            names: dict[str, bool] = {}  # attribute -> holds lists
            for p in params:
                for k, v in p.items():
                    if k != "l":
                        names[k] = names.get(k, False) or isinstance(v, (list, tuple))
            for k, is_list in names.items():
                missing = () if is_list else np.nan
                cols[k] = [_cell(p.get(k, missing), is_list) for p in params]
        return pd.DataFrame(cols)

    def to_madx(self, path: str | os.PathLike) -> None:
        """Write the lattice as a MAD-X file that MAD-X and madcrab read back to the same
        lattice (see :mod:`madcrab.madx.writer` for what it holds).

        The variables keep their deferred expressions (``:=``) and every element
        attribute set with ``:=`` is written as its expression, so changing a variable
        in the written file changes what depends on it; element positions are written as
        numbers (``at`` of the centre, ``refer=centre``), so a position or a length that
        depended on a variable is frozen at its current value.

        Parameters
        ----------
        path : str or os.PathLike
            File to write (overwritten).

        Raises
        ------
        MadcrabError
            For a lattice not built by ``madcrab.load`` / ``loads`` (nothing to write
            the expressions from).
        """
        if self._madx_text is None:
            raise MadcrabError(f"lattice {self.name!r} was not built from MAD-X input: "
                               "to_madx writes the variables and definitions the "
                               "interpreter keeps (load it with madcrab.load)")
        with open(path, "w") as f:
            f.write(self._madx_text())

    # ------------------------------------------------------------------ access
    @property
    def vars(self) -> MutableMapping:
        """MAD-X variables by lower-case name; assigning re-evaluates what depends on it."""
        return self._vars

    def __len__(self) -> int:
        return len(self.elements)

    def __iter__(self) -> Iterator[Element]:
        return iter(self.elements)

    def __getitem__(self, key: str | int) -> Element:
        """An element by position or by name (first occurrence; ``"name:2"`` for the
        second, as in MAD-X tables)."""
        if isinstance(key, (int, np.integer)):
            return self.elements[key]
        return self.elements[self.index(key)]

    def index(self, name: str) -> int:
        """Index of an element by name (``"name:n"`` for its n-th occurrence)."""
        name = name.lower()
        occurrence = 1
        if ":" in name:
            base, _, num = name.rpartition(":")
            if num.isdigit():
                name, occurrence = base, int(num)
        count = 0
        for i, e in enumerate(self.elements):
            if e.name == name:
                count += 1
                if count == occurrence:
                    return i
        raise KeyError(f"no element {name!r} (occurrence {occurrence}) in {self.name!r}")

    def __repr__(self) -> str:
        return (f"<Lattice {self.name!r}: {len(self.elements)} elements, "
                f"{self.length:.6f} m, {self.beam.particle} {self.beam.energy:g} GeV>")
