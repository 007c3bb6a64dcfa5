"""Closed orbits: 4-D at fixed momentum offset, and 6-D with RF.

Newton iteration: the orbit is tracked through the elements' own ``track`` kicks (so
sextupole feed-down, kickers and bumps are those of the element layer) and the Jacobian
is the one-turn map of the elements' linear maps about the tracked orbit, which makes
the iteration quadratic. Several momentum offsets are solved in one tracking pass
(particles are tracked as columns of a ``(6, k)`` array).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..errors import LostParticleError, MadcrabError, UnstableLatticeError
from ..lattice import Lattice
from ..tracking.orbit import ORBIT_LIMIT, orbit_plan, track_orbit  # noqa: F401
from .maps import cumulative_maps, element_maps


@dataclass
class ClosedOrbit:
    """A closed orbit and what was computed on the way.

    Attributes
    ----------
    start : array (6,)
        Orbit at the start of the lattice ``(x, px, y, py, z, delta)``.
    entrance : array (n + 1, 6)
        Orbit at the entrance of every element; the last row is the end of the lattice.
    residual : float
        ``max |T(x) - x|`` over the solved coordinates at the last iteration.
    iterations : int
        Number of Newton steps taken.
    maps : array (n, 6, 6) or None
        Element maps linearised about (within the last step of) this orbit, if computed.
    """

    start: np.ndarray
    entrance: np.ndarray
    residual: float
    iterations: int
    maps: np.ndarray | None = None


def rf_kicks_reference(lattice: Lattice) -> bool:
    """True when an active RF cavity kicks the reference particle (``sin(2 pi lag) != 0``),
    so that MAD-X's closed orbit moves in ``z`` (its 6-D search)."""
    return any(e.kicks_reference for e in lattice.elements)


def has_active_rf(lattice: Lattice) -> bool:
    """True when some RF cavity (not a crab cavity) has a nonzero ``volt``."""
    return any(e.is_active_cavity for e in lattice.elements)


def has_momentum_focusing(lattice: Lattice) -> bool:
    """MAD-X's dynamic case of the closed orbit (tmclor: the one-turn map changes
    ``pt``, m66sta): an active RF cavity, or an element whose map changes the momentum
    with the coordinates (:attr:`~madcrab.elements.base.Element.changes_momentum`, a
    MATRIX); MAD-X's TWISS then closes the orbit in 6-D."""
    return has_active_rf(lattice) or any(e.changes_momentum for e in lattice.elements)


#: Families whose transverse motion at fixed momentum is linear with no kick on the axis
#: (no dipole field): at fixed ``delta`` their ``track`` is their linear map, so the 4-D
#: orbit search applies the (batched) map instead of calling ``track`` one by one.
LINEAR_ON_AXIS = frozenset({"drift", "marker", "monitor", "collimator", "quadrupole",
                            "solenoid"})
_MISALIGNMENTS = ("dx", "dy", "ds", "dphi", "dtheta", "dpsi")


def _is_linear_on_axis(e) -> bool:
    if e.keyword not in LINEAR_ON_AXIS:
        return False
    extra = getattr(e, "extra", {}) or {}
    return not any(float(extra.get(k, 0.0) or 0.0) for k in _MISALIGNMENTS)


def fast_maps(lattice: Lattice, deltas: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Indices and maps ``(k, m, 6, 6)`` (one set per momentum offset) of the elements
    that :func:`track_orbit` may apply as matrices at fixed momentum."""
    misaligned = set(lattice.misalignments()[0].tolist())
    idx = np.array([i for i, e in enumerate(lattice.elements)
                    if _is_linear_on_axis(e) and i not in misaligned], dtype=int)
    if len(idx) == 0:
        return idx, np.zeros((len(deltas), 0, 6, 6))
    sub = Lattice([lattice.elements[i] for i in idx], lattice.beam)
    maps = np.stack([element_maps(sub, delta=float(d)) for d in deltas])
    return idx, maps


def _orbit_maps(lattice: Lattice, entrance: np.ndarray, **options: object) -> np.ndarray:
    """Element maps linearised about the entrance orbits ``(n + 1, 6)``."""
    return element_maps(lattice, orbits=entrance[:-1], **options)


def _converged(residual: float, previous: float, x: np.ndarray, tol: float) -> bool:
    """Converged when the residual is below ``tol`` (relative to ``max(1, |x|)``), or
    when it has reached the round-off floor (below 1e-12 and no longer decreasing)."""
    scale = max(1.0, float(np.abs(x).max()))
    if residual <= tol * scale:
        return True
    return residual < 1e-12 * scale and residual >= 0.25 * previous


def _newton_step(m: np.ndarray, f: np.ndarray, what: str) -> np.ndarray:
    """Newton step ``(M - 1)^-1 (-f)`` for the fixed point of the one-turn map."""
    try:
        return np.linalg.solve(m - np.eye(len(m)), -f)
    except np.linalg.LinAlgError:
        raise UnstableLatticeError(
            f"{what} closed orbit: the one-turn map minus identity is singular "
            "(integer tune?)", plane="closed orbit") from None


def closed_orbit_4d(lattice: Lattice, delta: float | np.ndarray = 0.0,
                    guess: np.ndarray | None = None, tol: float = 1e-15,
                    max_iter: int = 30, linear_finish: float = 1e-9,
                    check: Callable[[np.ndarray, float], object] | None = None
                    ) -> ClosedOrbit | list[ClosedOrbit]:
    """Transverse closed orbit at fixed momentum offset (MAD-X's 4-D TWISS orbit).

    Each Newton step tracks the particles once through the elements' ``track`` and
    takes the Jacobian from the elements' linear maps about the tracked orbit. When the
    residual is below ``linear_finish`` the last step is not tracked again: the orbit
    along the lattice is corrected with the cumulative linear maps (its error is second
    order in a step of that size), which saves a full tracking pass.

    Parameters
    ----------
    lattice : Lattice
    delta : float or array of k floats
        Momentum offset(s) dp/p0; several are solved in the same tracking passes.
    guess : array (6,) or (6, k), optional
        Start guesses; their ``delta`` is replaced by ``delta``, their ``z`` is kept
        (it sets the RF phase seen by the orbit: MAD-X's 6-D orbit with active RF).
    tol : float
        Convergence when ``max |T(x) - x| <= tol * max(1, |x|)`` [m, rad].
    max_iter : int
    linear_finish : float
        Residual [m, rad] below which the last Newton step is applied linearly.
    check : callable, optional
        Called as ``check(one_turn_map, delta)`` on each Jacobian before it is used
        (the twiss passes its stability test). An :class:`UnstableLatticeError` it
        raises is kept, not raised: a Jacobian about a Newton iterate far from the
        orbit can fail the test where the ring is stable about its orbit (a coupled
        ring near a half-integer tune did). If the search then fails (no convergence,
        a singular Jacobian, a lost particle) the kept error is raised, so that an
        unstable ring is reported as such rather than as a diverging orbit.

    Returns
    -------
    ClosedOrbit, or a list of them when ``delta`` is an array. ``maps`` holds the element
    maps linearised about the orbit (reused by the twiss).

    Raises
    ------
    UnstableLatticeError
        No convergence within ``max_iter`` steps (the message gives the residual) or a
        singular Jacobian (integer tune).
    LostParticleError
        The particle is lost while tracking.
    """
    deltas = np.atleast_1d(np.asarray(delta, dtype=float))
    k = len(deltas)
    x = np.zeros((6, k))
    if guess is not None:
        x[:] = np.asarray(guess, dtype=float).reshape(6, -1)
    else:
        x[4] = 0.0
    x[5] = deltas
    done = np.zeros(k, dtype=bool)
    results: list[ClosedOrbit | None] = [None] * k
    residual = np.full(k, np.inf)
    previous = np.full(k, np.inf)
    plan = orbit_plan(lattice)
    # the NumPy engine applies the linear elements as matrices (the compiled one needs not)
    fidx, fmaps = fast_maps(lattice, deltas) if plan is None else (None, None)
    # The Jacobian (one-turn map about the orbit) is computed once and reused by all
    # momentum offsets and steps while the residual keeps falling (the maps of a
    # 13,000-element ring are the expensive part); it is recomputed when a step stalls.
    jac: np.ndarray | None = None
    jac_cum = np.zeros((0, 6, 6))
    verdict: UnstableLatticeError | None = None   # the last failed check
    for it in range(max_iter + 1):
        active = np.flatnonzero(~done)
        try:
            orb = track_orbit(lattice, x[:, active], fixed_momentum=True, plan=plan,
                              fast=None if plan is not None else (fidx, fmaps[active]))
        except LostParticleError as err:
            if verdict is not None:
                raise verdict from err
            raise
        for j, col in enumerate(active):
            f = orb[-1, :4, j] - x[:4, col]
            previous[col], residual[col] = residual[col], float(np.abs(f).max())
            entrance = orb[:, :, j]
            if _converged(residual[col], previous[col], x[:4, col], tol):
                done[col] = True
                maps = _orbit_maps(lattice, entrance)
                results[col] = ClosedOrbit(x[:, col].copy(), entrance.copy(),
                                           residual[col], it, maps=maps)
                if jac is None:  # a good Jacobian for the other momentum offsets
                    jac_cum = cumulative_maps(maps)
                    jac = jac_cum[-1][:4, :4]
                continue
            if it == max_iter:
                continue
            # the linear finish errs by about the convergence rate times the residual:
            # only in the quadratic regime (a Jacobian about a near orbit)
            finish = (residual[col] <= linear_finish
                      and residual[col] <= 1e-3 * previous[col])
            if residual[col] > 1e-3 * previous[col]:
                # not quadratic: the reused Jacobian is too far off (one taken on axis
                # for a ring with a cm orbit converged at a rate of 0.43, and its
                # linear finish left the orbit off by 2e-9 m; the LHC's crossing
                # bumps at 0.03). New maps cost a tenth of a tracking pass there.
                jac = None
            if jac is None:
                jac_cum = cumulative_maps(_orbit_maps(lattice, entrance))
                if check is not None:
                    try:
                        check(jac_cum[-1], float(deltas[col]))
                    except UnstableLatticeError as err:
                        verdict = err
                jac = jac_cum[-1][:4, :4]
            try:
                step = _newton_step(jac, f, "4-D")
            except UnstableLatticeError as err:
                if verdict is not None:
                    raise verdict from err
                raise
            x[:4, col] += step
            if finish:
                # the last step is applied through the linear maps instead of tracking
                # again (its error is second order in a step this small); the element
                # maps are then taken about the corrected orbit
                dx = np.zeros(6)
                dx[:4] = step
                entrance = entrance.copy()
                entrance[0] += dx
                entrance[1:] += jac_cum @ dx
                entrance[:, 4:6] = orb[:, 4:6, j]
                done[col] = True
                results[col] = ClosedOrbit(x[:, col].copy(), entrance, residual[col],
                                           it + 1, maps=_orbit_maps(lattice, entrance))
        if done.all():
            break
    if not done.all():
        if verdict is not None:
            raise verdict
        bad = int(np.flatnonzero(~done)[0])
        raise UnstableLatticeError(
            f"4-D closed orbit at delta = {deltas[bad]:.3e} did not converge in {max_iter} "
            f"Newton steps: residual max|T(x) - x| = {residual[bad]:.3e}",
            plane="closed orbit", value=float(residual[bad]))
    return results if np.ndim(delta) else results[0]


def closed_orbit_6d(lattice: Lattice, guess: np.ndarray | None = None,
                    tol: float = 1e-15, max_iter: int = 30,
                    linear_finish: float = 1e-9) -> ClosedOrbit:
    """Full 6-D closed orbit (needs active RF, or a MATRIX that changes ``pt``:
    otherwise ``z`` has no fixed point, :func:`has_momentum_focusing`).

    Newton steps with one Jacobian (recomputed only when a step stalls); below a
    residual of ``linear_finish`` the last step is applied through the linear maps.

    Raises
    ------
    MadcrabError
        No RF cavity with nonzero voltage.
    UnstableLatticeError
        No convergence (the message gives the residual) or a singular Jacobian.
    """
    if not has_momentum_focusing(lattice):
        raise MadcrabError("6-D closed orbit needs an RF cavity with nonzero VOLT (or a "
                           "MATRIX that changes PT); use the 4-D closed orbit (fixed "
                           "delta) instead")
    x = np.zeros(6) if guess is None else np.asarray(guess, dtype=float).reshape(6).copy()
    residual = previous = np.inf
    jac = jac_cum = None
    plan = orbit_plan(lattice)
    for it in range(max_iter + 1):
        orb = track_orbit(lattice, x, plan=plan)
        f = orb[-1] - x
        previous, residual = residual, float(np.abs(f).max())
        if _converged(residual, previous, x, tol):
            return ClosedOrbit(x.copy(), orb, residual, it)
        if it == max_iter:
            break
        if jac is None or residual > 0.05 * previous:
            # the Jacobian is reused while the steps converge fast (the maps are
            # expensive); the RF makes the 6-D problem more nonlinear than the 4-D one
            # (MAD-X's maps at deltap = 0, the orbit's delta a coordinate)
            jac_cum = cumulative_maps(_orbit_maps(lattice, orb, probe_delta=0.0))
            jac = jac_cum[-1]
        step = _newton_step(jac, f, "6-D")
        x += step
        if residual <= linear_finish:
            # last step through the linear maps (second-order error), no more tracking
            entrance = orb.copy()
            entrance[0] += step
            entrance[1:] += jac_cum @ step
            return ClosedOrbit(x.copy(), entrance, residual, it + 1)
    raise UnstableLatticeError(
        f"6-D closed orbit did not converge in {max_iter} Newton steps: residual "
        f"max|T(x) - x| = {residual:.3e}", plane="closed orbit", value=residual)
