"""Machinery shared by the element families: vectorised maps, caching, tilts, units.

Every family computes its linear maps for *many* elements at once
(:meth:`MapElement._maps`, numpy arrays of shape ``(n,)`` in, ``(n, 6, 6)`` out), so the
single-element :meth:`~madcrab.elements.base.Element.linear_map` and the batch
:func:`linear_maps` used by the optics code share one code path.

MAD-X works in ``(x, px, y, py, t, pt)``; madcrab in ``(x, px, y, py, z, delta)`` with
``z = beta0 t`` and, to first order, ``delta = pt / beta0`` (``docs/physics.md``).
A map ``R`` written in MAD-X's coordinates becomes ``S R S^-1`` with
``S = diag(1, 1, 1, 1, beta0, 1/beta0)``.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from contextvars import ContextVar
from typing import ClassVar

import numpy as np

from ..beam import Beam
from ..errors import MadcrabError, MadxElementError
from ._steps import (
    BODY,
    body_parameters,
    body_transfer,
    focus_series,
    ops_kernel,
    path_slip,
    rotation_op,
)
from .base import Element, values_getter

_EYE6 = np.eye(6)

#: the memo of :func:`fixed_parameters` (None outside one)
_FIXED: ContextVar[dict | None] = ContextVar("madcrab_fixed_parameters", default=None)


@contextmanager
def fixed_parameters() -> Iterator[None]:
    """Within: the element parameters do not change (one optics computation, e.g. a
    ``twiss``): what :func:`batch_memo` computes from them alone, for a batch of
    elements, is computed once and reused by the element maps about every orbit and
    momentum the computation asks for. Nested uses share the outer memo; it is dropped
    at the end of the outermost one."""
    token = _FIXED.set({}) if _FIXED.get() is None else None
    try:
        yield
    finally:
        if token is not None:
            _FIXED.reset(token)


def batch_memo(what: object, elems: list, compute: Callable[[], object]) -> object:
    """``compute()`` for the batch ``elems`` (its result must depend only on their
    parameters and not be changed by the caller), remembered under ``what`` within
    :func:`fixed_parameters`; outside one it is simply computed."""
    memo = _FIXED.get()
    if memo is None:
        return compute()
    key = (what, tuple(map(id, elems)))
    got = memo.get(key)
    if got is None:
        got = memo[key] = compute()
    return got


def madx_scales(beta0: float) -> np.ndarray:
    """``S = diag(1, 1, 1, 1, beta0, 1/beta0)``: MAD-X's ``(x, px, y, py, t, pt)`` to
    madcrab's ``(x, px, y, py, z, delta)`` to first order (a vector: ``S v``)."""
    return np.array([1.0, 1.0, 1.0, 1.0, beta0, 1.0 / beta0])


def from_madx_map(r: np.ndarray, beta0: float) -> np.ndarray:
    """A 6x6 (or ``(..., 6, 6)``) map in MAD-X ``(x, px, y, py, t, pt)`` converted to
    ``(x, px, y, py, z, delta)``: ``S R S^-1`` (:func:`madx_scales`)."""
    s = madx_scales(beta0)
    return r * s[:, None] / s[None, :]


def to_madx_map(m: np.ndarray, beta0: float) -> np.ndarray:
    """Inverse of :func:`from_madx_map`: ``S^-1 M S``."""
    s = madx_scales(beta0)
    return m / s[:, None] * s[None, :]


def eye_maps(n: int) -> np.ndarray:
    """``n`` identity maps, shape ``(n, 6, 6)``."""
    return np.broadcast_to(_EYE6, (n, 6, 6)).copy()


class ThinIdentity:
    """Mixin of the zero-length elements whose linear map is the identity (MARKER;
    TRANSLATION keeps the zero length and gives its own map, the drift of its ``ds``):
    MAD-X ignores an ``l`` given to them."""

    @property
    def length(self) -> float:
        """Zero: these elements are thin whatever ``l`` the file gives."""
        return 0.0

    @classmethod
    def _maps(cls, elems, beam, delta, orbits):
        return eye_maps(len(elems))


def rotation_maps(angle: np.ndarray) -> np.ndarray:
    """Maps of a rotation of the transverse frame by ``angle`` [rad] about ``s``:
    ``x' = x cos + y sin``, ``y' = -x sin + y cos`` (same for the momenta).

    This is MAD-X's SROTATION; an element tilted by ``tilt`` is
    ``R(-tilt) M R(tilt)``."""
    angle = np.asarray(angle, dtype=float)
    c, s = np.cos(angle), np.sin(angle)
    m = eye_maps(angle.size)
    for i in (0, 1):
        m[:, i, i] = c
        m[:, i + 2, i + 2] = c
        m[:, i, i + 2] = s
        m[:, i + 2, i] = -s
    return m


def tilted(maps: np.ndarray, tilt: np.ndarray) -> np.ndarray:
    """``R(-tilt) M R(tilt)`` for a batch; untouched where ``tilt == 0``."""
    tilt = np.asarray(tilt, dtype=float)
    if not np.any(tilt):
        return maps
    r = rotation_maps(tilt)
    rinv = rotation_maps(-tilt)
    return rinv @ maps @ r


def rotate_coords(coords: np.ndarray, angle: float) -> None:
    """Rotate the transverse frame of particles ``(6, n)`` in place (see
    :func:`rotation_maps`)."""
    if angle == 0.0:
        return
    ops_kernel(rotation_op(angle))(coords)


def as_float(value: object, name: str = "value") -> float:
    """Convert an evaluated attribute to float with a clear error."""
    if isinstance(value, str):
        raise MadxElementError(f"attribute {name} must be a number, got the string {value!r}")
    try:
        return float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise MadxElementError(f"attribute {name} must be a number, got {value!r}") from None


#: Options of the linear maps and their defaults: keyword arguments of
#: :meth:`MapElement.linear_map`, :func:`linear_maps` and
#: :func:`madcrab.optics.maps.element_maps`, or entries of ``Lattice.options``. They
#: travel with the call (or the pickled lattice), never through class state, so that a
#: worker process computes what the caller asked for.
#:
#: ``madx_chromatic`` (bool, default True): off momentum, bends and dipole edges use
#: MAD-X's TWISS model of their transverse map (strengths at ``k/(1+delta)`` with
#: first-order dipole-error terms, edges whose ``x'`` kick does not scale with
#: ``1/(1+delta)``), and MATRIX, XROTATION, YROTATION apply their ``R`` in the probe's
#: momenta ``px/(1+delta)``, so that chromaticities are MAD-X's; False: the exact
#: linearisation of madcrab's expanded Hamiltonian (the Jacobian of ``track``).
#:
#: ``probe_delta`` (float or None, default None): the ``delta`` of MAD-X's probe, about
#: which the MATRIX's given map acts (MAD-X's TWISS at ``deltap``); None: each orbit's
#: own ``delta`` (a 4-D orbit at fixed momentum). A 6-D orbit (RF) and a line's orbit
#: have their own ``delta`` about the probe at the command's ``deltap``.
MAP_OPTIONS: dict[str, object] = {"madx_chromatic": True, "probe_delta": None}


def map_options(*given: dict | None, **options: object) -> dict[str, object]:
    """:data:`MAP_OPTIONS` updated by the dicts ``given`` then by ``options`` (later
    wins); an unknown name is a :class:`~madcrab.errors.MadcrabError`."""
    out = dict(MAP_OPTIONS)
    for d in (*given, options):
        for k, v in (d or {}).items():
            if k not in MAP_OPTIONS:
                raise MadcrabError(f"unknown map option {k!r}; known: {sorted(MAP_OPTIONS)}")
            out[k] = v
    return out


#: per element class: the getter of ``l`` and its :attr:`MapElement.map_params`
_KEY_GETTERS: dict[type, Callable[[Element], tuple]] = {}


#: ``parameters.get`` of an attribute that is none (it goes to ``extra``)
_NOT_A_PARAMETER = object()


class MapElement(Element):
    """An element whose linear map is computed by the vectorised :meth:`_maps`.

    Subclasses set :attr:`map_params` (the attributes the map depends on, besides
    ``l``) and implement :meth:`_maps`. ``linear_map`` caches its result keyed on the
    beam, ``delta``, ``orbit`` and the current values of :attr:`map_params`, so that
    changing an attribute (e.g. through ``Lattice.vars``) is always seen.
    """

    #: attributes (besides ``l``) that enter the linear map
    map_params: ClassVar[tuple[str, ...]] = ()
    #: True when the map depends on the entrance orbit (feed-down, RF phase, ...)
    orbit_dependent: ClassVar[bool] = False
    #: True when MAD-X's TWISS map of the family about an orbit has the orbit's
    #: feed-down in ``RE(5,6)`` (second-order ``TE(5,6,k)``, ``k <= 4``: tmsect's bends,
    #: tmsep's separator); for the other families MAD-X's ``RE(5,6)`` is the one on
    #: the axis whatever the orbit (measured, MAD-X 5.09), while madcrab's ``dz/ddelta``
    #: about an orbit has its path terms (a drift's ``l (px^2 + py^2) / (1 + delta)^3``)
    madx_dz_ddelta_feed_down: ClassVar[bool] = False
    #: the :data:`MAP_OPTIONS` this family's :meth:`_maps` takes as keyword arguments
    map_options: ClassVar[tuple[str, ...]] = ()

    _mcache: tuple | None = None

    def set(self, attr: str, value: object) -> None:
        """Set one evaluated attribute, checked against the type of its MAD-X default
        (numbers, flags, lists of numbers); a wrong type is a
        :class:`~madcrab.errors.MadxElementError` naming the element and attribute."""
        default = 0.0 if attr == "l" else self.parameters.get(attr, _NOT_A_PARAMETER)
        if default is not _NOT_A_PARAMETER:
            if isinstance(default, bool):
                if not isinstance(value, bool):
                    value = bool(as_float(value, f"{self.name}->{attr}"))
            elif isinstance(default, float):
                if type(value) is not float:  # a float is kept as it is (as float() does)
                    value = as_float(value, f"{self.name}->{attr}")
            elif isinstance(default, list):
                label = f"{self.name}->{attr}"
                iterable = hasattr(value, "__iter__") and not isinstance(value, str)
                seq = list(value) if iterable else [value]
                value = [as_float(v, label) for v in seq]
            setattr(self, attr, value)  # what Element.set does with a parameter
            return
        self.extra[attr] = value  # what Element.set does with any other attribute

    # ------------------------------------------------------------------ caching
    def _param_key(self) -> tuple:
        """``(l, *map_params)`` with sequences as tuples: the key of the map caches."""
        getter = _KEY_GETTERS.get(type(self))
        if getter is None:
            getter = _KEY_GETTERS[type(self)] = values_getter(type(self),
                                                              ("l", *self.map_params))
        return getter(self)

    def linear_map(self, beam: Beam, delta: float = 0.0,
                   orbit: np.ndarray | None = None, **options: object) -> np.ndarray:
        """Linear transfer map, 6x6 in ``(x, px, y, py, z, delta)``.

        Parameters
        ----------
        beam : Beam
            Reference particle (``beta0``, ``gamma0``).
        delta : float
            Momentum offset dp/p0 about which to linearise (used when ``orbit`` is None).
        orbit : array of 6, optional
            Entrance coordinates about which to linearise; its last entry is the
            ``delta`` used (the ``delta`` argument is then ignored).
        **options
            Map options (:data:`MAP_OPTIONS`, e.g. ``madx_chromatic=False``).
        """
        opts = map_options(options)
        own = {k: opts[k] for k in self.map_options}
        if orbit is not None:
            orbit = np.asarray(orbit, dtype=float).reshape(6)
            delta = float(orbit[5])
            okey = tuple(orbit) if self.orbit_dependent else None
        else:
            okey = None
        key = (beam.mass, beam.energy, beam.charge, float(delta), okey, self._param_key(),
               tuple(own.values()))
        cache = self._mcache
        if cache is not None and cache[0] == key:
            return cache[1].copy()
        orbits = None
        if orbit is not None:
            orbits = orbit[None, :]
        m = type(self)._maps([self], beam, np.array([float(delta)]), orbits, **own)[0]
        self._mcache = (key, m)
        return m.copy()

    @classmethod
    def _maps(cls, elems: list, beam: Beam, delta: np.ndarray,
              orbits: np.ndarray | None) -> np.ndarray:
        """Maps of ``elems`` (all of this class), ``(n, 6, 6)``; ``delta`` shape
        ``(n,)``; ``orbits`` ``(n, 6)`` entrance orbits or None (reference orbit); the
        options named in :attr:`map_options` come as keyword arguments."""
        raise NotImplementedError(f"{cls.__name__} has no linear map yet")

    @staticmethod
    def _gather(elems: list, names: tuple[str, ...] | list[str]) -> dict[str, np.ndarray]:
        """Attribute arrays ``(n,)`` of float for a batch of elements."""
        return {k: np.array([float(getattr(e, k)) for e in elems]) for k in names}


def linear_maps(elements: list[Element], beam: Beam, delta: float | np.ndarray = 0.0,
                orbits: np.ndarray | None = None, **options: object) -> np.ndarray:
    """Linear maps of many elements at once, ``(n, 6, 6)`` in ``(x, px, y, py, z, delta)``.

    Elements are grouped by class and each family computes its maps vectorised, so a
    13,000-element ring takes a few tens of ms.

    Parameters
    ----------
    elements : list of Element
    beam : Beam
    delta : float or array (n,)
        Momentum offset dp/p0 about which to linearise (ignored where ``orbits`` given).
    orbits : array (n, 6), optional
        Entrance orbit of each element (``orbits[:, 5]`` is then the delta used).
    **options
        Map options (:data:`MAP_OPTIONS`).
    """
    opts = map_options(options)
    n = len(elements)
    out = np.empty((n, 6, 6))
    if orbits is not None:
        orbits = np.asarray(orbits, dtype=float).reshape(n, 6)
        deltas = orbits[:, 5].copy()
    else:
        deltas = np.broadcast_to(np.asarray(delta, dtype=float), (n,)).copy()
    for cls, (elems, ia) in batch_memo("families", elements,
                                       lambda: _families(elements)).items():
        if issubclass(cls, MapElement):
            sub = None if orbits is None else orbits[ia]
            out[ia] = cls._maps(elems, beam, deltas[ia], sub,
                                **{k: opts[k] for k in cls.map_options})
        else:
            for j, e in zip(ia, elems, strict=True):
                orb = None if orbits is None else orbits[j]
                out[j] = e.linear_map(beam, float(deltas[j]), orb)
    return out


def _families(elements: list[Element]) -> dict[type, tuple[list[Element], np.ndarray]]:
    """The elements of each class and their indices."""
    groups: dict[type, list[int]] = {}
    for i, e in enumerate(elements):
        groups.setdefault(type(e), []).append(i)
    return {cls: ([elements[i] for i in idx], np.array(idx)) for cls, idx in groups.items()}


# --------------------------------------------------------------------------- thick bodies
#: imaginary step of the complex-step derivative d/ddelta (exact to machine precision)
CSTEP = 1e-30


def beta_ratio(beam: Beam, delta: np.ndarray) -> np.ndarray:
    """``beta0 / beta(delta)`` of a particle with momentum ``p0 (1 + delta)``; accepts
    complex ``delta`` (complex-step derivatives)."""
    p = 1.0 + delta
    bg0 = beam.beta * beam.gamma
    return beam.beta * np.sqrt(p * p + 1.0 / (bg0 * bg0)) / p


def beta_slip(beam: Beam, delta: np.ndarray) -> np.ndarray:
    """``1 - beta0/beta(delta)``, the path-length slip per metre, exactly 0 on momentum
    (:func:`madcrab.elements._steps.path_slip`); accepts complex ``delta``."""
    rpp = 1.0 / (1.0 + delta)
    bg0 = beam.beta * beam.gamma
    a = 1.0 / (bg0 * bg0)
    return path_slip(delta, rpp, beam.beta * np.sqrt(1.0 + a * rpp * rpp), beam.beta, a)


def drift_factor(beam: Beam, delta: np.ndarray | float) -> np.ndarray:
    """``dz/ddelta`` per metre of drift at momentum offset ``delta``,
    ``beta0 m^2 p0 / (P^2 E)`` = ``-d(beta0/beta)/ddelta`` (``1/gamma0^2`` at
    ``delta = 0``; MAD-X's ``1/(beta0 gamma0)^2`` in ``(t, pt)``)."""
    delta = np.asarray(delta, dtype=float)
    p = 1.0 + delta
    bg0 = beam.beta * beam.gamma
    e = np.sqrt(p * p + 1.0 / (bg0 * bg0))     # E / (p0 c)
    return beam.beta / (bg0 * bg0) / (p * p * e)


def focus_functions(k: np.ndarray, length: np.ndarray):
    """``C, S, D, F`` of the focusing equation ``u'' = -k u`` over ``length``:
    ``C = cos(sqrt(k) l)``, ``S = sin(sqrt(k) l)/sqrt(k)``, ``D = (1 - C)/k``,
    ``F = (l - S)/k`` (MAD-X's tmfoc), any sign of ``k``, real or complex. A series
    is used for ``|k l^2| < 1e-2`` (accurate to ~1e-17, unlike MAD-X's tmsect series
    which is truncated and off by up to ~1e-9 there)."""
    k = np.asarray(k)
    length = np.asarray(length, dtype=float)
    u = k * length * length
    small = np.abs(u) < 1e-2
    if np.all(small):
        return focus_series(u, length)
    with np.errstate(all="ignore"):
        if np.iscomplexobj(k):
            sq = np.sqrt(k)
            c_b = np.cos(sq * length)
            s_b = np.sin(sq * length) / sq
        else:
            sq = np.sqrt(np.abs(k))
            a = sq * length
            pos = k > 0
            c_b = np.where(pos, np.cos(a), np.cosh(a))
            s_b = np.where(pos, np.sin(a), np.sinh(a)) / sq
        d_b = (1.0 - c_b) / k
        f_b = (length - s_b) / k
    if not np.any(small):
        return c_b, s_b, d_b, f_b
    c_s, s_s, d_s, f_s = focus_series(u, length)
    return (np.where(small, c_s, c_b), np.where(small, s_s, s_b),
            np.where(small, d_s, d_b), np.where(small, f_s, f_b))



def integral_s2(k: np.ndarray, length: np.ndarray) -> np.ndarray:
    """``int_0^l S(s)^2 ds = 2 F(4k, l)`` (``S``, ``F`` of :func:`focus_functions`)."""
    return 2.0 * focus_functions(4.0 * np.asarray(k), length)[3]


def thick_linear_transfer(coords: np.ndarray, length, h, k0, k1, beam: Beam) -> np.ndarray:
    """Exit coordinates ``(6, n)`` of particles ``coords`` (real or complex) through
    sector-bend/quadrupole bodies (no edges, no tilt), each particle at its own ``delta``.

    Model (the expanded Hamiltonian of MAD-X's TRANSPORT maps, linear in the transverse
    coordinates, exact in ``delta``), with ``P = 1 + delta``::

        x' = px / P,  px' = (P h - k0) - (h k0 + k1) x,
        y' = py / P,  py' = k1 y,
        z' = (1 - beta0/beta(delta)) - h x - (x'^2 + y'^2) / 2,

    solved exactly (``int x'^2 ds`` in closed form: ``C^2 + k S^2 = 1``,
    ``int C S = S(l)^2 / 2``, ``int S^2 = 2 F(4k)``) by
    :func:`madcrab.elements._steps.body_transfer`, the body of both tracking engines,
    here on arrays of elements (one strength and length per particle column).

    This is the flow of ``H = px^2/(2P) + (h k0 + k1) x^2/2 - (P h - k0) x + ... + f(delta)``
    with ``z`` the canonical conjugate of ``delta``: the path-length terms ``h x`` and
    ``x'^2/2`` are *not* multiplied by ``beta0/beta`` (that would be the time-of-flight
    ``beta0 T``, whose pair with ``delta`` is not canonical off momentum: ``M^T J M - J``
    of order ``(1 - beta0/beta) px l``, 1e-7 to 1e-5 at ``delta = 1e-3``). Both agree to
    first order about the reference (``delta = 0``), where MAD-X's maps are defined.

    Parameters
    ----------
    length, h, k0, k1 : float or arrays (n,)
        Arc length [m], curvature of the reference orbit [1/m], dipole field
        ``k0 = B / (B rho)`` [1/m] and gradient ``k1`` [1/m^2], normalised to ``p0``.
    """
    x, px, y, py, z, d = coords
    rpp = 1.0 / (1.0 + d)
    planes = []
    for kn in (h * k0 + k1, -k1):   # the arrays' twin of _steps.plane_functions
        k = kn * rpp
        planes.append((k, *focus_functions(k, length), integral_s2(k, length)))
    p = (length, h, k0, k1, beam.beta, 1.0 / (beam.beta * beam.gamma) ** 2) + (0.0,) * 6
    return np.stack(np.broadcast_arrays(*body_transfer(x, px, y, py, z, d, p + (1.0,),
                                                       *planes)))


def complex_step_jacobian(transfer, orbits: np.ndarray) -> np.ndarray:
    """Jacobians ``(n, 6, 6)`` of ``transfer((6, n) complex) -> (6, n)`` at ``orbits``
    ``(n, 6)``, by complex steps (exact to rounding for analytic ``transfer``)."""
    n = orbits.shape[0]
    base = orbits.T.astype(complex)
    m = np.empty((n, 6, 6))
    for j in range(6):
        c = base.copy()
        c[j] += 1j * CSTEP
        m[:, :, j] = (transfer(c).imag / CSTEP).T
    return m


def thick_linear_maps(length: np.ndarray, h: np.ndarray, k0: np.ndarray, k1: np.ndarray,
                      beam: Beam, delta: np.ndarray,
                      orbits: np.ndarray | None = None) -> np.ndarray:
    """Linear maps ``(n, 6, 6)``: the exact Jacobian of :func:`thick_linear_transfer`
    about ``orbits`` (entrance, ``(n, 6)``; default on axis at ``delta``). At
    ``delta = 0``, ``k0 = h`` and on axis this is MAD-X's tmsect/qdbody in
    ``(x, px, y, py, z, delta)``."""
    length = np.asarray(length, dtype=float)
    n = length.size
    if orbits is None:
        orbits = np.zeros((n, 6))
        orbits[:, 5] = delta
    return complex_step_jacobian(
        lambda c: thick_linear_transfer(c, length, h, k0, k1, beam), np.asarray(orbits))


def thick_body_kernel(length: float, h: float, k0: float, k1: float, beam: Beam):
    """:func:`thick_linear_transfer` as a kernel ``coords (6, n) -> None`` (in place)
    with the element's constants evaluated once: the exact solution of the expanded,
    linear-in-``x, y`` Hamiltonian of a sector body at each particle's ``delta``
    (symplectic at any ``delta``; see :func:`thick_linear_transfer` for the model;
    the step is :func:`madcrab.elements._steps.body_step`)."""
    length, h, k0, k1 = float(length), float(h), float(k0), float(k1)
    if length == 0.0:
        return ops_kernel()
    return ops_kernel((BODY, body_parameters(length, h, k0, k1, beam)))


def thick_linear_track(coords: np.ndarray, length: float, h: float, k0: float, k1: float,
                       beam: Beam) -> None:
    """Track particles ``(6, n)`` in place with :func:`thick_linear_transfer` (through
    :func:`thick_body_kernel`)."""
    if length == 0.0:
        return
    thick_body_kernel(length, h, k0, k1, beam)(coords)
