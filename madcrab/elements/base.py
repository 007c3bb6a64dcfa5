"""The element interface every element family implements.

An element knows its parameters (MAD-X attribute names and units, already evaluated to
numbers), its linear 6x6 map in ``(x, px, y, py, z, delta)`` and its tracking kick.
It knows nothing about syntax: the interpreter builds elements from evaluated attributes.
"""

from __future__ import annotations

import copy
import functools
import operator
from collections.abc import Callable, Iterable
from typing import ClassVar

import numpy as np

from ..beam import Beam
from ..errors import MadxError

#: Extra attributes that only place or label an element: no element computation reads
#: them, so two elements that differ only in these act alike (:meth:`Element.physics_key`).
BOOKKEEPING_ATTRIBUTES: frozenset[str] = frozenset({
    "at", "from", "slot_id", "assembly_id", "mech_sep", "v_pos", "magnet", "kmax", "kmin",
    "calib", "polarity", "type", "comments", "mad8_type", "sequence",
})


class Element:
    """Base class of all elements.

    Parameters
    ----------
    name : str
        Element name (lower case, as MAD-X prints it).
    **params
        Evaluated attributes with MAD-X names and units (``l`` in m, ``k1`` in m^-2,
        ``angle`` in rad, ``volt`` in MV, ``freq`` in MHz, ``lag`` in units of 2 pi, ...).

    Class attributes
    ----------------
    keyword : str
        The MAD-X base class (``"quadrupole"``), as MAD-X's TWISS ``keyword`` column.
    aliases : tuple of str
        Other MAD-X class names handled by the same class (``"hkicker"`` ...).
    parameters : dict
        The physics attributes this family accepts, with their MAD-X defaults.
    bv_attributes : tuple of str
        The attributes MAD-X multiplies by the beam's ``BV`` (``BEAM, BV = -1``, LHC
        beam 2): its magnetic strengths (see :meth:`seen_by`).

    Beam direction
    --------------
    MAD-X applies ``BEAM, BV`` inside each element routine of TWISS and TRACK (the
    node's ``other_bv``, set from the beam for every node by ``set_node_bv``). madcrab
    does it in one place: every ``linear_map``, ``_maps``, ``track`` and ``orbit_step`` a
    family defines is wrapped (``__init_subclass__``) so that, for a beam with
    ``bv = -1``, it runs on
    :meth:`seen_by`, the element as that beam sees it. Families never read ``beam.bv``.
    """

    keyword: ClassVar[str] = "element"
    aliases: ClassVar[tuple[str, ...]] = ()
    parameters: ClassVar[dict[str, object]] = {}
    bv_attributes: ClassVar[tuple[str, ...]] = ()
    #: the beam direction this object represents (``-1``: a :meth:`seen_by` view)
    bv: float = 1.0
    #: True when the family's :meth:`track` is its :meth:`kernel` (so the operations of
    #: the kernel are also its :meth:`orbit_step`, see :meth:`orbit_ops`)
    track_is_kernel: ClassVar[bool] = False
    #: True when :meth:`orbit_ops` is :meth:`orbit_step` on momentum only: off momentum
    #: the family's classmethod ``_orbit_affine(elems, beam, delta) -> (E, A, T)`` gives
    #: the transverse orbit after the operations, ``X -> E + A X0 + T X0 X0`` about the
    #: entrance ``X0`` (``z``, ``delta`` from the operations), or the orbit search calls
    #: :meth:`orbit_step`
    orbit_ops_on_momentum: ClassVar[bool] = False

    @property
    def orbit_affine_on_momentum(self) -> bool:
        """True when, at fixed momentum, the orbit after :meth:`orbit_ops` is its
        family's ``_orbit_affine`` map on momentum too (see
        :attr:`orbit_ops_on_momentum`; a bend whose field is not its curvature)."""
        return False

    def __init_subclass__(cls, **kwargs: object) -> None:
        super().__init_subclass__(**kwargs)
        if "linear_map" in cls.__dict__:
            cls.linear_map = _map_for_beam_direction(cls.__dict__["linear_map"])
        if "track" in cls.__dict__:
            cls.track = _track_for_beam_direction(cls.__dict__["track"])
        if "orbit_step" in cls.__dict__:
            cls.orbit_step = _track_for_beam_direction(cls.__dict__["orbit_step"])
        for name in ("kernel", "orbit_ops"):  # plans: parameters as the beam sees them
            if name in cls.__dict__:
                setattr(cls, name, _map_for_beam_direction(cls.__dict__[name]))
        for name in ("_maps", "_orbit_prepare", "_orbit_affine"):  # batches: as the
            # beam sees them
            if isinstance(cls.__dict__.get(name), classmethod):
                setattr(cls, name, classmethod(
                    _maps_for_beam_direction(cls.__dict__[name].__func__)))

    def __init__(self, name: str, keyword: str | None = None, parent: str | None = None,
                 **params: object):
        self.name = name
        #: the MAD-X class written in the file, when it is an alias (``hkicker``)
        self.madx_keyword = keyword or self.keyword
        #: the user-defined class it inherits from (``mb`` for ``mb.a8r1.b1: mb``)
        self.parent = parent
        self.l = 0.0
        defaults, lists = _defaults(type(self))
        self.__dict__.update(defaults)  # one update: a big lattice makes 10^4 elements
        for key in lists:  # each element its own lists (knl, ...)
            self.__dict__[key] = list(defaults[key])
        self.extra: dict[str, object] = {}
        for key, value in params.items():
            self.set(key, value)

    # ------------------------------------------------------------------ parameters
    def set(self, attr: str, value: object) -> None:
        """Set one evaluated attribute; attributes outside :attr:`parameters` are kept
        in :attr:`extra`."""
        if attr == "l" or attr in self.parameters:
            setattr(self, attr, value)
        else:
            self.extra[attr] = value

    @property
    def length(self) -> float:
        """Path length along the reference orbit [m], the one that sets ``s``."""
        return float(self.l)

    def params(self) -> dict[str, object]:
        """The physics attributes and their current values."""
        out = {"l": self.l}
        out.update({k: getattr(self, k) for k in self.parameters})
        return out

    def __repr__(self) -> str:
        nondefault = {k: v for k, v in self.params().items()
                      if k == "l" or v != self.parameters.get(k)}
        body = ", ".join(f"{k}={v!r}" for k, v in nondefault.items())
        return f"{type(self).__name__}({self.name!r}, {body})"

    # ------------------------------------------------------------------ questions
    # What the optics asks of an element, answered by its family (RF cavities override).
    #: True for a crab cavity (MAD-X CRABCAVITY), whatever its ``volt``
    is_crab_cavity: ClassVar[bool] = False

    @property
    def is_active_cavity(self) -> bool:
        """True for an accelerating RF cavity (MAD-X RFCAVITY) with nonzero ``volt``: it
        gives the ring a longitudinal focusing (6-D closed orbit and optics)."""
        return False

    @property
    def changes_momentum(self) -> bool:
        """True when the element's map changes the momentum with the coordinates
        without being an RF cavity (a MATRIX whose ``pt`` row is not the identity's):
        MAD-X's TWISS then closes the orbit in 6-D (tmclor: the one-turn map is not
        static, m66sta), as with an active cavity."""
        return False

    @property
    def is_active_crab_cavity(self) -> bool:
        """True for a crab cavity (MAD-X CRABCAVITY) with nonzero ``volt``."""
        return False

    @property
    def kicks_momentum(self) -> bool:
        """True when the element can change a particle's momentum (an active RF or crab
        cavity, an RF multipole with a field, a MATRIX that changes ``pt``): an orbit
        through it is not one at fixed momentum (a line's TWISS orbit, MAD-X's
        ``tmtrak`` with all six coordinates)."""
        return self.is_active_cavity or self.is_active_crab_cavity or self.changes_momentum

    @property
    def kicks_reference(self) -> bool:
        """True when the element changes the momentum of the reference particle on the
        design orbit (an active RFCAVITY with ``sin(2 pi lag) != 0``), so that the closed
        orbit moves in ``z`` (MAD-X's 6-D orbit search)."""
        return False

    # ------------------------------------------------------------------ parts
    #: True when the element from its entrance to a fraction ``f`` of its length is the
    #: same element made ``f`` times shorter (drifts, straight magnets, solenoids: MAD-X's
    #: ``tmdrf, tmquad, tmsext, tmsol, tmsep`` at the slice length ``dl``)
    cuttable: ClassVar[bool] = False

    def _part(self, **values: object) -> Element:
        """A :meth:`copy` with ``values`` set, without the misalignment attributes: a
        part of an element lives in the element's own frame (the frame change is the
        element's)."""
        from .misalign import MISALIGNMENTS

        part = self.copy()
        part.__dict__.update(values)
        for k in MISALIGNMENTS:
            if k not in self.parameters:
                part.extra.pop(k, None)
        return part

    def entrance_part(self, fraction: float) -> Element | None:
        """The element from its entrance to ``fraction`` of its length as one element
        of the same family, or None when the family cannot be cut so (thin elements,
        MATRIX: their optics are known at the ends only). The default: a
        :attr:`cuttable` thick element with ``l`` scaled."""
        if not self.cuttable or not self.length:
            return None
        return self._part(l=float(self.l) * fraction)

    def entrance_pieces(self, fraction: float) -> list[Element] | None:
        """What lies between the entrance and ``fraction`` of the length, as elements
        to apply in order (:func:`madcrab.optics.twiss.optics_inside`), or None when
        the element cannot be cut. The default: :meth:`entrance_part`; families whose
        thin kicks sit at the ends or the middle (kickers, octupoles, cavities) put
        them where they act. Asked of the element as the beam sees it
        (:meth:`seen_by`), so that the pieces of a ``BV = -1`` view are views too."""
        part = self.entrance_part(fraction)
        return None if part is None else [part]

    def centre_pieces(self) -> list[Element] | None:
        """What MAD-X's ``TWISS, CENTRE`` puts between the entrance and the centre row
        of this element (twiss.f90: ``tmmap(..., fcentre=.true., el/2)``, the element
        routine at half length with the exit effects dropped), as elements to apply
        in order; None where MAD-X does not cut the element (its centre row is its exit
        row: thin elements, MATRIX, WIRE). The default: :meth:`entrance_pieces` at
        0.5 (a crab cavity has MAD-X's own rule)."""
        return self.entrance_pieces(0.5)

    def centre_orbit_tilt(self) -> float:
        """The angle [rad] by which MAD-X's ``TWISS, CENTRE`` orbit at this element's
        centre is turned: tmquad, tmsext and tmsep turn the orbit into the element's
        tilted frame at the entrance and return at the centre before turning it back,
        so MAD-X prints the centre orbit in that frame (the optics stay in the lab's:
        their maps are tilted). 0 for the other families."""
        return 0.0

    # ------------------------------------------------------------------ beam direction
    def _apply_bv(self, bv: float) -> None:
        """Turn this (copied) element into what a beam with ``BV = bv`` sees: MAD-X
        multiplies the :attr:`bv_attributes` by ``bv`` (lists element by element).
        Families with another rule (RF phases) extend this."""
        for k in self.bv_attributes:
            v = getattr(self, k)
            if isinstance(v, (list, tuple)):
                setattr(self, k, [bv * float(x) for x in v])
            else:
                setattr(self, k, bv * float(v))

    def _bv_key(self) -> tuple:
        return (float(self.l),
                tuple(_frozen(getattr(self, k)) for k in self.parameters),
                tuple(sorted((k, _frozen(v)) for k, v in self.extra.items())))

    def physics_key(self) -> tuple:
        """Class, length, parameters and the extra attributes that are not
        :data:`BOOKKEEPING_ATTRIBUTES`: elements with equal keys act alike on any
        particle (their maps and tracking can be computed once for all of them).
        :func:`physics_keys` gives those of many elements."""
        return physics_keys([self])[0]

    def copy(self) -> Element:
        """An independent copy (its own lists and extra attributes, none of the caches
        of this element): changing one's attributes leaves the other alone."""
        out = copy.copy(self)
        for attr in ("_bv_view", "_mcache", "_te_cache"):
            out.__dict__.pop(attr, None)
        out.extra = dict(self.extra)
        for k, v in self.__dict__.items():
            if isinstance(v, list):
                setattr(out, k, list(v))
        return out

    def seen_by(self, beam: Beam) -> Element:
        """The element as a beam with ``beam.bv`` sees it.

        ``bv = 1`` (the default): the element itself. ``bv = -1`` (``BEAM, BV = -1``):
        a copy whose :attr:`bv_attributes` are multiplied by ``-1`` as MAD-X's element
        routines do with the node's ``other_bv`` (magnetic strengths, kicks, bend angle
        and edge angles; not tilts, not electric fields); RF phases see ``-z``
        (:meth:`_apply_bv` of the RF families). The copy is cached and rebuilt when an
        attribute changes.

        Raises
        ------
        MadxError
            ``bv`` other than 1 or -1.
        """
        bv = float(getattr(beam, "bv", 1.0))
        if bv == 1.0 or self.bv != 1.0:
            return self
        if bv != -1.0:
            raise MadxError(f"BEAM, BV = {bv:g}: MAD-X's beam direction must be 1 or -1")
        key = (bv, self._bv_key())
        cached = self.__dict__.get("_bv_view")
        if cached is not None and cached[0] == key:
            return cached[1]
        view = self.copy()
        view._apply_bv(bv)
        view.bv = bv
        self._bv_view = (key, view)
        return view

    # ------------------------------------------------------------------ physics
    def linear_map(self, beam: Beam, delta: float = 0.0,
                   orbit: np.ndarray | None = None, **options: object) -> np.ndarray:
        """Linear transfer map, a 6x6 array in ``(x, px, y, py, z, delta)``.

        Parameters
        ----------
        beam : Beam
            Reference particle (sets ``beta0``, ``gamma0``, rigidity).
        delta : float
            Momentum offset dp/p0 of the particle about which the map is taken.
        orbit : array of 6, optional
            Entrance coordinates about which to linearise (closed orbit); ``None`` is
            the reference orbit (with ``delta`` in its last entry).
        **options
            Map options (``madcrab.elements._core.MAP_OPTIONS``).
        """
        raise NotImplementedError(f"{type(self).__name__} has no linear map yet")

    def track(self, coords: np.ndarray, beam: Beam) -> None:
        """Advance particles in place; ``coords`` has shape ``(6, n)``."""
        raise NotImplementedError(f"{type(self).__name__} cannot be tracked yet")

    def orbit_step(self, coords: np.ndarray, beam: Beam, fixed_momentum: bool = True) -> None:
        """Advance orbits ``(6, n)`` in place as MAD-X's TWISS moves its closed orbit
        through the element (the closed-orbit searches use it). The default is
        :meth:`track`; a family whose TWISS orbit MAD-X takes from a second-order map
        (``tmtrak``, twiss.f90) overrides it.

        ``fixed_momentum``: each orbit's ``delta`` is the fixed momentum offset of a
        4-D search (MAD-X's ``deltap``, at which MAD-X builds its maps); False in a
        6-D search, where ``delta`` is a coordinate of the orbit and MAD-X's maps stay
        those of the command's ``deltap``."""
        self.track(coords, beam)

    def orbit_ops(self, beam: Beam) -> tuple[list, np.ndarray | None] | None:
        """:meth:`orbit_step` as a compiled closed-orbit search runs it
        (:func:`madcrab.tracking.orbit.track_orbit`): ``(ops, T)``, the operations
        ``(code, p)`` of :mod:`madcrab.elements._steps` and, or None, the transverse
        second-order terms ``T[i, j, k]`` (4x4x4) added after them as ``T x0 x0`` about
        the entrance orbit ``x0`` (MAD-X's ``tmtrak``, where ``max |x0| > 1e-7``).

        None when the family's orbit step is not made of operations (the search then
        calls :meth:`orbit_step`). The default: the kernel's operations for a family
        whose :meth:`track` is its kernel (:attr:`track_is_kernel`)."""
        if not self.track_is_kernel:
            return None
        ops = getattr(self.kernel(beam), "ops", None)
        return None if ops is None else (ops, None)

    def drift_length(self) -> float | None:
        """The length [m] when this element is a field-free drift (a tracker may merge
        consecutive drifts into one), else None."""
        return None

    def kernel(self, beam: Beam, *, crab_linear: bool = False) -> Callable[[np.ndarray], None]:
        """The tracking map with its parameters evaluated now: a function that advances
        particles ``(6, n)`` in place (the same map as :meth:`track`).

        A tracker builds the kernels once (its plan); a change of an attribute is seen
        by the next plan. ``crab_linear`` asks crab cavities for their linearised kick.
        Families with a faster kernel override this; the default calls :meth:`track`.
        """
        return lambda coords: self.track(coords, beam)


def values_getter(cls: type[Element], names: tuple[str, ...]) -> Callable[[Element], tuple]:
    """A function giving the attributes ``names`` of an element of family ``cls`` as a
    tuple, those whose MAD-X default is a list (``knl``, ``ksl`` ...) as tuples: one
    ``attrgetter``, made once per family by its users (the keys of elements that act
    alike, of the map caches), which ask it for every element of a lattice."""
    lists = [i for i, k in enumerate(names) if isinstance(cls.parameters.get(k), list)]
    if not names:
        return lambda e: ()
    if len(names) == 1:
        one = operator.attrgetter(names[0])
        plain = lambda e: (one(e),)  # noqa: E731
    else:
        plain = operator.attrgetter(*names)
    if not lists:
        return plain

    def getter(e: Element) -> tuple:
        values = list(plain(e))
        for i in lists:
            values[i] = tuple(values[i])
        return tuple(values)
    return getter


def physics_keys(elements: Iterable[Element]) -> list[tuple]:
    """:meth:`Element.physics_key` of each of ``elements``, in order (a lattice asks
    for all of its elements' at once: :meth:`~madcrab.lattice.Lattice.alike`)."""
    getters = _PARAMETER_GETTERS
    bookkeeping = BOOKKEEPING_ATTRIBUTES
    keys = []
    for e in elements:
        cls = type(e)
        getter = getters.get(cls)
        if getter is None:
            getter = getters[cls] = values_getter(cls, tuple(cls.parameters))
        values = getter(e)
        try:
            hash(values)    # numbers, flags, lists as tuples (_frozen would not change them)
        except TypeError:   # a list where the family's default is not one, nested lists
            values = tuple(_frozen(v) for v in values)
        extra = e.extra
        if bookkeeping.issuperset(extra):   # mostly (no set is built)
            keys.append((cls, float(e.l), values, ()))
        else:
            keys.append((cls, float(e.l), values,
                         tuple(sorted((k, _frozen(extra[k])) for k in extra.keys() - bookkeeping))))
    return keys


_PARAMETER_GETTERS: dict[type, Callable[[Element], tuple]] = {}


def _defaults(cls: type[Element]) -> tuple[dict, tuple]:
    """A family's :attr:`~Element.parameters` as the attributes of a new element, and
    the names among them whose default is a list (copied per element)."""
    entry = _DEFAULTS.get(cls)
    if entry is None:
        defaults = dict(cls.parameters)
        lists = tuple(k for k, v in defaults.items() if isinstance(v, list))
        entry = _DEFAULTS[cls] = (defaults, lists)
    return entry


_DEFAULTS: dict[type, tuple[dict, tuple]] = {}


def _frozen(v: object) -> object:
    """A hashable, comparable stand-in for an attribute value (lists become tuples)."""
    if isinstance(v, (list, tuple, np.ndarray)):
        return tuple(_frozen(x) for x in v)
    return v


def _map_for_beam_direction(method):
    """Wrap ``linear_map(self, beam, ...)`` (or ``kernel(self, beam, ...)``): run it on
    ``self.seen_by(beam)``."""
    @functools.wraps(method)
    def wrapper(self, beam, *args, **kwargs):
        return method(self.seen_by(beam), beam, *args, **kwargs)
    return wrapper


def _track_for_beam_direction(method):
    """Wrap ``track(self, coords, beam, ...)``: run it on ``self.seen_by(beam)``."""
    @functools.wraps(method)
    def wrapper(self, coords, beam, *args, **kwargs):
        return method(self.seen_by(beam), coords, beam, *args, **kwargs)
    return wrapper


def _maps_for_beam_direction(func):
    """Wrap the batch ``_maps(cls, elems, beam, ...)``: the elements as the beam sees them."""
    @functools.wraps(func)
    def wrapper(cls, elems, beam, *args, **kwargs):
        if getattr(beam, "bv", 1.0) != 1.0:
            elems = [e.seen_by(beam) for e in elems]
        return func(cls, elems, beam, *args, **kwargs)
    return wrapper


#: MAD-X class keyword (and aliases) -> element class. Filled by :func:`register`.
ELEMENT_TYPES: dict[str, type[Element]] = {}


def register(cls: type[Element]) -> type[Element]:
    """Class decorator: make ``cls`` the class of its MAD-X keyword and aliases."""
    ELEMENT_TYPES[cls.keyword] = cls
    for alias in cls.aliases:
        ELEMENT_TYPES[alias] = cls
    return cls


def element_class(keyword: str) -> type[Element] | None:
    """The element class for a MAD-X base class keyword, or None if unknown."""
    return ELEMENT_TYPES.get(keyword.lower())
