"""Tolerance checks of a local crab-crossing IR: :func:`check_ir` -> :class:`IRReport`.

Every number of the report is computed from the lattice (its element maps, linearised
about the ring's closed orbit, see :class:`madcrab.optics.ring_maps.RingMaps`), not
typed in: the optics at the IP and at the crab cavities, the momentum dispersion at the
crab cavities with the crab cavities off, the ``r56`` of the two IR halves, the crab
strengths, the crab dispersion at the IP, the leakage of the crab bump (``k_eta``,
``k_zeta``) and the closed-orbit crab and momentum dispersion. Two sets of criteria are
evaluated on them: the paper's (:mod:`madcrab.ir.criteria`, first order in the leakage)
and the exact ones on the closed-orbit quantities themselves (the crab tilt and the
momentum dispersion at the IP with the crab cavities on, and the leaked ``zeta_x``,
``eta_x`` at every element outside the crab bump against the beam size there).

Conventions (paper Sec. applications without beam-beam): "b" is before the IP (CCB -> IP),
"a" after it (IP -> CCA). ``theta_c`` is the HALF crossing angle [rad]. Each side may
have several crab cavities (a group, :mod:`madcrab.ir.layout`); the bump runs from the
entrance of the outer cavity before the IP to the exit of the outer cavity after it,
and the group's total kick is what enters ``theta_c``, closure and the strengths.
Scalar quantities of a side (``beta_ccb``, ``psi_b``, ``d_ccb``, ...) are those of its
outer cavity; ``lambda_b`` is the group's strength referred to that cavity,
``theta_c_b / (Lambda_b sin psi_b)``.

Frames. The paper's one-turn maps ``R_t2``, ``R_t3`` are taken at the IP with the crab
kicks folded into it: ``R_t = R_b M_CCB R_b^-1`` where ``M_CCB`` is the one-turn map
(crab cavities on) at the bump's start and ``R_b`` the map from there to the IP with the
crab cavities off. Its closed-orbit ``zeta``, ``eta`` (``zeta_co_x``, ``eta_co_x``) are
the leakage outside the crab bump seen with the IP optics; the crab dispersion at the IP
itself (``zeta_ip``) is the closed-orbit value of the real one-turn map at the IP, which
should be ``(-theta_c, 0, 0, 0)`` (Eq. headOnCollisionCondition).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import IRCheckError, MadcrabError, UnstableLatticeError
from ..lattice import Lattice
from ..optics.dispersion import (
    closed_orbit_dispersion,
    decoupled_map,
    propagate_dispersion,
    propagate_dispersion_along,
)
from ..optics.ring_maps import RingMaps
from ..symplectic import symplectic_inverse
from . import criteria as cr
from . import formulas as cf
from .layout import IRLayout, find_ip, find_layout
from .report import IRReport, Quantity

__all__ = ["IRCheckError", "IRReport", "Quantity", "check_ir"]


# ---------------------------------------------------------------------- helpers
def _closed(ring: RingMaps, p: int, crab: bool, what: str):
    try:
        return ring.closed(p, crab)
    except UnstableLatticeError as exc:
        raise UnstableLatticeError(f"{what}: {exc}", plane=exc.plane, value=exc.value) from exc


def _twiss_2x2(m: np.ndarray, mu: float) -> tuple[float, float]:
    """``beta`` [m], ``alpha`` of a one-turn 2x2 block with phase ``mu`` [rad]."""
    s = math.sin(mu)
    return float(m[0, 1] / s), float((m[0, 0] - m[1, 1]) / (2 * s))


def _phase_advance(m: np.ndarray, beta1: float, alpha1: float) -> float:
    """Betatron phase advance [rad, in (0, 2 pi)] of a section 2x2 map from Twiss
    ``beta1``, ``alpha1`` at its entrance."""
    return float(math.atan2(m[0, 1], beta1 * m[0, 0] - alpha1 * m[0, 1]) % (2 * math.pi))


def _decoupled(r: np.ndarray, co1, co2) -> np.ndarray:
    return decoupled_map(r, co1.zeta, co1.eta, co2.zeta, co2.eta)


# ---------------------------------------------------------------------- stage results
@dataclass
class Cavity:
    """One crab cavity of a group, crab cavities off except ``lam``.

    ``point`` is where its optics is taken (entrance before the IP, exit after it);
    ``lam`` [1/m] its linear kick ``Delta px = -lam z`` (Eq. pxpz linearised), ``beta``
    [m], ``psi`` [rad] the phase to (before) or from (after) the IP, ``d`` [m], ``dp``
    the momentum dispersion, ``volt`` [MV] its VOLT."""

    name: str
    index: int
    point: int
    lam: float
    volt: float
    beta: float = 0.0
    alfa: float = 0.0
    psi: float = 0.0
    d: float = 0.0
    dp: float = 0.0

    def theta_c(self, beta_star: float) -> float:
        """Its share of the crossing angle, ``lambda sqrt(beta beta*) sin psi`` (Eq.
        CCstrength)."""
        return self.lam * math.sqrt(self.beta * beta_star) * math.sin(self.psi)


@dataclass
class BareOptics:
    """The paper's R_t1, R_b, R_a (crab cavities off) and each cavity's optics."""

    nu_x: float
    nu_y: float
    nu_z: float
    beta_star: float
    alfa_star: float
    beta_star_y: float
    beta_z: float
    eta_x_star_off: float
    r56_b: float
    r56_a: float
    b_off: np.ndarray
    a_off: np.ndarray
    before: list[Cavity]
    after: list[Cavity]
    coupled: float

    @property
    def mu_x(self) -> float:
        return 2 * math.pi * self.nu_x

    @property
    def mu_y(self) -> float:
        return 2 * math.pi * self.nu_y

    @property
    def mu_z(self) -> float:
        return 2 * math.pi * self.nu_z


@dataclass
class Crossing:
    """``theta_c`` given or inferred, and each side's share (Eq. CCstrength summed over
    the group)."""

    theta_c: float
    theta_c_b: float
    theta_c_a: float
    inferred: bool

    @property
    def theta(self) -> float:
        return abs(self.theta_c)


@dataclass
class Bump:
    """The crab bump at the IP: each side's zeta, eta and their sum (the leakage)."""

    zeta_b: np.ndarray
    eta_b: np.ndarray
    zeta_a: np.ndarray
    eta_a: np.ndarray
    leakage_zeta: np.ndarray
    leakage_eta: np.ndarray

    @property
    def k_eta(self) -> float:
        return float(self.leakage_eta[0])

    @property
    def k_zeta(self) -> float:
        return float(self.leakage_zeta[1])


@dataclass
class ClosedOn:
    """Crab cavities on: closed-orbit zeta, eta at the IP, in the R_t frame, and their
    leak along the ring outside the bump (element exits; crabs on minus crabs off) with
    the crab-off beta and momentum dispersion there."""

    zeta_ip: np.ndarray
    eta_ip: np.ndarray
    zeta_co_x: float
    eta_co_x: float
    outside_names: list[str]
    outside_zeta_x: np.ndarray
    outside_eta_x: np.ndarray
    outside_beta_x: np.ndarray
    outside_d_x: np.ndarray


@dataclass
class BeamSizes:
    sigma_x: float
    sigma_z: float
    sigma_delta: float
    #: betatron emittance that gives ``sigma_x`` at the IP [m]
    ex: float

    def sigma_x_at(self, beta: np.ndarray, d: np.ndarray) -> np.ndarray:
        """``sqrt(ex beta + (d sigma_delta)^2)`` [m] (crab cavities off)."""
        return np.sqrt(self.ex * beta + (d * self.sigma_delta) ** 2)


@dataclass
class BeamBeam:
    xi_x: float | None
    xi_y: float | None
    mu_x_bar: float | None
    beta_star_bar: float | None
    nu_y_bar: float | None


# ---------------------------------------------------------------------- stages
def _strengths(lattice: Lattice, ring: RingMaps) -> dict[int, float]:
    """``lambda`` [1/m] of every crab cavity from its maps on and off: the linear kick
    ``Delta px = -lambda z`` (Eq. pxpz linearised; ``lambda cos phi_c`` of the full kick)."""
    on, off = ring.maps(True), ring.maps(False)
    return {i: -float(on[i][1, 4] - off[i][1, 4]) for i, e in enumerate(lattice.elements)
            if e.keyword == "crabcavity"}


def _bare_optics(ring: RingMaps, lay: IRLayout, lam: dict[int, float],
                 lattice: Lattice) -> BareOptics:
    """Tunes, betas, phases, ``(d, d')`` at every cavity, ``r56`` of both IR halves."""
    off = "ring with the crab cavities off"
    co_ip = _closed(ring, lay.p_ip, False, f"{off}, at the IP")
    nu_x, nu_y, nu_z = (float(t) for t in co_ip.tunes)
    mu_x, mu_y, mu_z = (2 * math.pi * t for t in (nu_x, nu_y, nu_z))
    rbar_ip = _decoupled(ring.one_turn(lay.p_ip, False), co_ip, co_ip)
    beta_star, alfa_star = _twiss_2x2(rbar_ip[0:2, 0:2], mu_x)
    xy = max(np.abs(rbar_ip[0:2, 2:4]).max(), np.abs(rbar_ip[2:4, 0:2]).max())
    beta_star_y, _ = _twiss_2x2(rbar_ip[2:4, 2:4], mu_y)
    beta_z, _ = _twiss_2x2(rbar_ip[4:6, 4:6], mu_z)
    elements = lattice.elements

    def cavity(i: int, side: str) -> Cavity:
        p = i if side == "before" else i + 1
        co = _closed(ring, p, False, f"{off}, at {elements[i].name}")
        beta, alfa = _twiss_2x2(_decoupled(ring.one_turn(p, False), co, co)[0:2, 0:2], mu_x)
        if side == "before":
            sec = _decoupled(ring.section(p, lay.p_ip, False), co, co_ip)
            psi = _phase_advance(sec[0:2, 0:2], beta, alfa)
        else:
            sec = _decoupled(ring.section(lay.p_ip, p, False), co_ip, co)
            psi = _phase_advance(sec[0:2, 0:2], beta_star, alfa_star)
        return Cavity(elements[i].name, i, p, lam[i], float(getattr(elements[i], "volt", 0.0)),
                      beta, alfa, psi, float(co.eta[0]), float(co.eta[1]))

    before = [cavity(i, "before") for i in lay.before.indices]
    after = [cavity(i, "after") for i in lay.after.indices]
    for name, b in [("beta*", beta_star), ("longitudinal beta", beta_z)] + [
            (f"beta at {c.name}", c.beta) for c in before + after]:
        if not (math.isfinite(b) and b > 0):
            raise UnstableLatticeError(
                f"{off}: {name} = {b:.6g} m from the one-turn map (tunes nu_x = {nu_x:.6g}, "
                f"nu_y = {nu_y:.6g}, nu_z = {nu_z:.6g}): the modes cannot be separated, "
                f"probably degenerate tunes (nu_x = nu_z or 1 - nu_z); move the working point",
                plane="x-z", value=b)
    b_off = ring.section(lay.p_b, lay.p_ip, False)
    a_off = ring.section(lay.p_ip, lay.p_a, False)
    return BareOptics(nu_x, nu_y, nu_z, beta_star, alfa_star, beta_star_y, beta_z,
                      float(co_ip.eta[0]), float(b_off[4, 5]), float(a_off[4, 5]), b_off,
                      a_off, before, after, float(xy) / max(1.0, np.abs(rbar_ip).max()))


def _crossing_angle(bare: BareOptics, theta_c: float | None, notes: list[str]) -> Crossing:
    """``theta_c`` given, or inferred as the mean of the two sides' ``sum lambda Lambda
    sin Psi`` (Eq. CCstrength)."""
    tb = sum(c.theta_c(bare.beta_star) for c in bare.before)
    ta = sum(c.theta_c(bare.beta_star) for c in bare.after)
    inferred = theta_c is None
    if inferred:
        theta_c = 0.5 * (tb + ta)
        notes.append(f"theta_c not given: inferred from the crab strengths, the sum of "
                     f"lambda Lambda sin(Psi) over each side's cavities (Eq. CCstrength): "
                     f"{tb:.6g} rad (before), {ta:.6g} rad (after), mean {theta_c:.6g} rad; "
                     f"the closure check then compares the two sides")
    return Crossing(float(theta_c), tb, ta, inferred)


def _crab_bump(ring: RingMaps, lay: IRLayout, bare: BareOptics) -> Bump:
    """``zeta_b, eta_b`` (the before group's bump at the IP), ``zeta_a, eta_a`` (the after
    group's, projected back) and their sum, the leakage: the paper's
    ``(R_a^-1 C_a R_a)(R_b C_b R_b^-1)`` from the lattice's maps with crabs on and off."""
    zero = np.zeros(4)
    fold_b = ring.section(lay.p_b, lay.p_ip, True) @ symplectic_inverse(bare.b_off)
    fold_a = symplectic_inverse(bare.a_off) @ ring.section(lay.p_ip, lay.p_a, True)
    zeta_b, eta_b = propagate_dispersion(fold_b, zero, zero)
    zeta_a, eta_a = propagate_dispersion(fold_a, zero, zero)
    # the before side acts first: fold_a @ fold_b (R_t = R_t1 fold_a fold_b)
    lz, le = propagate_dispersion(fold_a @ fold_b, zero, zero)
    return Bump(zeta_b, eta_b, zeta_a, eta_a, lz, le)


def _closed_orbit_on(ring: RingMaps, lay: IRLayout, bare: BareOptics, bump: Bump,
                     lattice: Lattice) -> ClosedOn:
    """Crab cavities on: closed-orbit zeta, eta at the IP, in the paper's R_t frame
    (exact), and along the ring outside the bump with the crab-off beta and D there."""
    try:
        co_ip = _closed(ring, lay.p_ip, True, "ring with the crab cavities on, at the IP")
    except UnstableLatticeError as exc:
        lhs_m, lhs_c = _stability_lhs(bare, bump)
        raise UnstableLatticeError(
            f"{exc}. With the crab cavities off the ring is stable (nu_x = {bare.nu_x:.6g}, "
            f"nu_z = {bare.nu_z:.6g}); the leakage of the crab bump, k_eta = {bump.k_eta:.6g}"
            f" m, k_zeta = {bump.k_zeta:.6g} 1/m, couples x and z: paper Eq. "
            f"stabilityCriterion gives {lhs_m:.6g} (momentum leakage) and {lhs_c:.6g} (crab "
            f"leakage), unstable when < 0; move nu_x away from nu_z (or 1 - nu_z) or reduce "
            f"the leakage", plane=exc.plane, value=exc.value) from exc
    r_t = bare.b_off @ ring.one_turn(lay.p_b, True) @ symplectic_inverse(bare.b_off)
    co_t = _closed_of(r_t)
    # along the ring outside the bump: element exits from the bump's end to its start
    idx = ring._indices(lay.p_a, lay.p_b)
    names = [lattice.elements[i].name for i in idx]
    if len(idx) == 0:
        empty = np.zeros(0)
        return ClosedOn(co_ip.zeta, co_ip.eta, float(co_t.zeta[0]), float(co_t.eta[0]),
                        names, empty, empty, empty, empty)
    co_on = _closed(ring, lay.p_a, True, "ring with the crab cavities on, after the IR")
    z_on, e_on, _, _ = propagate_dispersion_along(ring.maps(True)[idx], co_on.zeta, co_on.eta)
    co_off = _closed(ring, lay.p_a, False, "ring with the crab cavities off, after the IR")
    z_off, e_off, _, _ = propagate_dispersion_along(ring.maps(False)[idx], co_off.zeta,
                                                    co_off.eta)
    c = ring.cumulative(False)
    pts = idx + 1
    one_turn = c[pts] @ c[-1] @ symplectic_inverse(c[pts])
    rbar = decoupled_map(one_turn, z_off, e_off, z_off, e_off)
    beta = rbar[:, 0, 1] / math.sin(bare.mu_x)
    # the leak: what the crab cavities add to the crab-off zeta, eta (RF, design bends)
    return ClosedOn(co_ip.zeta, co_ip.eta, float(co_t.zeta[0]), float(co_t.eta[0]), names,
                    z_on[:, 0] - z_off[:, 0], e_on[:, 0] - e_off[:, 0], beta, e_off[:, 0])


def _closed_of(r_t: np.ndarray):
    """Closed-orbit zeta, eta of the paper's R_t (the one-turn map outside the bump)."""
    try:
        return closed_orbit_dispersion(r_t)
    except UnstableLatticeError as exc:
        raise UnstableLatticeError(f"ring with the crab cavities on (outside the crab bump): "
                                   f"{exc}", plane=exc.plane, value=exc.value) from exc


def _stability_lhs(bare: BareOptics, bump: Bump) -> tuple[float, float]:
    """Left sides of Eq. stabilityCriterion and its crab-leakage form, with the lattice's
    longitudinal beta for ``sigma_z / sigma_delta``."""
    return (cf.stability_criterion_momentum_leakage(bare.mu_x, bare.mu_z, bump.k_eta,
                                                    bare.beta_star, bare.beta_z, 1.0),
            cf.stability_criterion_crab_leakage(bare.mu_x, bare.mu_z, bump.k_zeta,
                                                bare.beta_star, bare.beta_z, 1.0))


def _beam_sizes(beam, bare: BareOptics, sigma_x: float | None, sigma_z: float | None,
                sigma_delta: float | None, notes: list[str]) -> BeamSizes:
    """Beam sizes at the IP: given, or from the BEAM command."""
    if sigma_z is None:
        sigma_z = float(beam.sigt)
        notes.append(f"sigma_z = sigt = {sigma_z:.6g} m from the BEAM command")
        if sigma_z == 1.0:
            notes.append("BEAM sigt = 1 m is MAD-X's default: give sigt or sigma_z")
    if sigma_delta is None:
        sigma_delta = float(beam.sige) / beam.beta ** 2
        notes.append(f"sigma_delta = sige / beta0^2 = {sigma_delta:.6g} from the BEAM command")
    disp = (bare.eta_x_star_off * sigma_delta) ** 2
    if sigma_x is None:
        # the crab-off momentum dispersion at the IP adds in quadrature (zero by design)
        sigma_x = math.sqrt(beam.ex * bare.beta_star + disp)
        notes.append(f"sigma_x = sqrt(ex beta* + (eta_x* sigma_delta)^2) from the BEAM "
                     f"command: ex = {beam.ex:.6g} m, eta_x* = {bare.eta_x_star_off:.3g} m "
                     f"(crab cavities off)")
        if beam.ex == 1.0:
            notes.append("BEAM ex = 1 m is MAD-X's default: give the emittance or sigma_x")
        ex = float(beam.ex)
    else:
        ex = max(float(sigma_x) ** 2 - disp, 0.0) / bare.beta_star
    return BeamSizes(float(sigma_x), float(sigma_z), float(sigma_delta), ex)


def _beam_beam(bare: BareOptics, cav_b: Cavity, theta: float, xi_x: float | None,
               xi_y: float | None) -> BeamBeam:
    """Dynamical tune and beta* (Eq. dynamicalTuneAndBeta) when ``xi_x`` is given."""
    mu_x_bar = beta_star_bar = nu_y_bar = None
    if xi_x:
        lam_b = math.sqrt(cav_b.beta * bare.beta_star)
        mu_x_bar, beta_star_bar = cr.dynamical_tune_and_beta(
            bare.mu_x, bare.beta_star, xi_x, lam_b, theta, cav_b.dp)
    if xi_y:
        # vertical: the same thin lens without crossing (no paper equation: a_y = 0)
        mu_y_bar, _ = cr.dynamical_tune_and_beta(bare.mu_y, bare.beta_star_y, xi_y)
        nu_y_bar = cr.tune_from_phase(mu_y_bar)
    return BeamBeam(xi_x, xi_y, mu_x_bar, beta_star_bar, nu_y_bar)


# ---------------------------------------------------------------------- criteria
@dataclass
class _Side:
    """A side's group summary: outer cavity optics and the group's effective strength."""

    outer: Cavity
    Lambda: float
    lam: float
    psi: float


def _side(cavities: list[Cavity], beta_star: float) -> _Side:
    outer = cavities[-1]
    lam_ir = math.sqrt(outer.beta * beta_star)
    total = sum(c.theta_c(beta_star) for c in cavities)
    s = math.sin(outer.psi)
    lam = total / (lam_ir * s) if s else sum(c.lam for c in cavities)
    return _Side(outer, lam_ir, lam, outer.psi)


def _paper_criteria(bare: BareOptics, bump: Bump, x: Crossing, beam: BeamSizes,
                    bb: BeamBeam, factor: float, notes: list[str]) -> list[cr.Criterion]:
    """The paper's criteria on the lattice's numbers (their names say which equation)."""
    lhs_m, lhs_c = _stability_lhs(bare, bump)
    mu_x, mu_z = bare.mu_x, bare.mu_z
    crit = [
        cr.stability_criterion(
            "stability, momentum leakage", lhs_m, mu_x, mu_z, "Eq. stabilityCriterion",
            dict(k_eta=bump.k_eta, nu_x=bare.nu_x, nu_z=bare.nu_z, beta_star=bare.beta_star,
                 beta_z=bare.beta_z)),
        cr.stability_criterion(
            "stability, crab leakage", lhs_c, mu_x, mu_z,
            "Eq. stabilityCriterion (crab-leakage form)",
            dict(k_zeta=bump.k_zeta, nu_x=bare.nu_x, nu_z=bare.nu_z, beta_star=bare.beta_star,
                 beta_z=bare.beta_z)),
        cr.constraint_given_by_crab(bump.k_eta, beam.sigma_x, beam.sigma_delta, mu_x, mu_z,
                                    factor),
        cr.constraint_given_by_momentum(bump.k_eta, beam.sigma_x, beam.sigma_delta, factor),
        # with beam-beam the paper replaces the bare phase by the dynamical one (Eq.
        # zetaConstraintFromCrabLeakageBB); run without xi_x for the bare-lattice form
        cr.zeta_constraint_from_crab_leakage(bump.k_zeta, beam.sigma_x, beam.sigma_z,
                                             bare.beta_star, mu_x, mu_z, factor, bb.mu_x_bar),
    ]
    if bb.mu_x_bar is not None:
        notes.append("xi_x given: the crab-leakage constraint is the beam-beam form (Eq. "
                     "zetaConstraintFromCrabLeakageBB, dynamical phase); Eq. "
                     "constraintGivenByCrab has no beam-beam form in the paper and is kept "
                     "with the bare tunes (the paper, Sec. weak-strong A, argues the "
                     "dynamical tune makes that closed orbit negligible)")
    crit.append(_closure_criterion(bump, x, beam, factor, notes))
    if cr.stability_can_fail(mu_x, mu_z):
        notes.append(f"sin mu_x sin mu_z < 0 (nu_x = {bare.nu_x:.6g}, nu_z = {bare.nu_z:.6g}):"
                     f" in the paper's parametrisation the longitudinal motion turns the "
                     f"other way (R56 of the one-turn map < 0, as above transition with z > 0"
                     f" ahead); nu_x near 1 - nu_z is then a sum resonance and the stability "
                     f"criteria are real tests")
    else:
        notes.append(f"the paper's stability criteria cannot fail for sin mu_x sin mu_z > 0 "
                     f"(nu_x = {bare.nu_x:.6g}, nu_z = {bare.nu_z:.6g}: both in (0, 0.5) or "
                     f"both in (0.5, 1); their second term is >= 0): reported N/A; the exact "
                     f"one-turn map was found stable (eigenvalues on the unit circle)")
    if math.cos(mu_x) > math.cos(mu_z):
        notes.append("cos mu_x > cos mu_z: the paper's weak-coupling zeta_co,x and eta_co,x "
                     "(zeta_co_x_weak, eta_co_x_weak) have the wrong sign on this side of the "
                     "resonance (its W lacks Sagan & Rubin's -sgn(cos mu_x - cos mu_z), "
                     "docs/physics.md); their magnitudes, and so the criteria, hold; the "
                     "exact zeta_co_x, eta_co_x have the right sign")
    return crit


def _closure_criterion(bump: Bump, x: Crossing, beam: BeamSizes, factor: float,
                       notes: list[str]) -> cr.Criterion:
    """Closure of the design bump: the crab dispersion each side's group puts at the IP
    (paper zeta_b, zeta_a, Eqs. dispersionBeforeCollision / AfterCollision) against
    -theta_c and +theta_c, Eq. headOnCollisionCondition; the worse side counts. Limit
    ``factor sigma_x / sigma_z`` (a tilt error times sigma_z within factor sigma_x)."""
    bound = factor * beam.sigma_x / beam.sigma_z
    zb_x, za_x = float(bump.zeta_b[0]), float(bump.zeta_a[0])
    if zb_x * za_x > 0:
        notes.append("zeta_b,x and zeta_a,x have the same sign: the two crab-cavity groups "
                     "do not close the bump (one of them has the wrong sign of VOLT or LAG)")
    if x.inferred:
        return cr.upper_bound(
            "closure |zeta_b,x + zeta_a,x|", abs(zb_x + za_x), bound,
            "Eq. headOnCollisionCondition (two sides)", "1",
            note="theta_c inferred: only the two sides can be compared; limit "
                 "factor*sigma_x/sigma_z",
            inputs=dict(zeta_b_x=zb_x, zeta_a_x=za_x, factor=factor))
    if zb_x * x.theta_c > 0:
        notes.append("zeta_b,x has the sign of theta_c (the head-on condition is zeta* = "
                     "-theta_c): the crab cavities tilt the other way than theta_c's sign "
                     "says; magnitudes compared")
    # the before side is compared in magnitude (theta_c's sign is a convention); the after
    # side must undo it: zeta_a,x against +theta_c in the sign the before side set, so a
    # group with the wrong sign of VOLT or LAG fails by 2 theta_c, not passes
    after_sign = -1.0 if zb_x > 0 else 1.0
    return cr.upper_bound(
        "closure |zeta_b,x|, |zeta_a,x| vs theta_c",
        max(abs(abs(zb_x) - x.theta), abs(after_sign * za_x - x.theta)), bound,
        "Eq. headOnCollisionCondition", "1",
        note="crab tilt at the IP from each side against theta_c, the worse side (the "
             "after side with the opposite sign of the before side's); limit "
             "factor*sigma_x/sigma_z (tilt error times sigma_z within factor*sigma_x)",
        inputs=dict(zeta_b_x=zb_x, zeta_a_x=za_x, theta_c=x.theta_c, factor=factor))


def _tilt_error(zeta_x: float, theta_c: float) -> float:
    """``|zeta*_x + theta_c|``, magnitudes compared when the signs disagree."""
    if zeta_x * theta_c > 0:
        return abs(abs(zeta_x) - abs(theta_c))
    return abs(zeta_x + theta_c)


def _exact_criteria(co: ClosedOn, x: Crossing, beam: BeamSizes,
                    factor: float) -> list[cr.Criterion]:
    """The exact closed-orbit quantities against the beam size (crab cavities on)."""
    limit_ip = factor * beam.sigma_x
    crit = [
        cr.upper_bound(
            "exact tilt at IP |zeta*_x + theta_c| sigma_z",
            _tilt_error(float(co.zeta_ip[0]), x.theta_c) * beam.sigma_z, limit_ip,
            "closed orbit, crabs on; Eq. headOnCollisionCondition", "m",
            note=f"zeta*_x = {float(co.zeta_ip[0]):.6g} vs -theta_c = {-x.theta_c:.6g}; limit "
                 f"factor*sigma_x*",
            inputs=dict(zeta_x_ip=float(co.zeta_ip[0]), theta_c=x.theta_c,
                        sigma_z=beam.sigma_z, sigma_x=beam.sigma_x, factor=factor)),
        cr.upper_bound(
            "exact eta at IP |eta*_x| sigma_delta",
            abs(float(co.eta_ip[0])) * beam.sigma_delta, limit_ip,
            "closed orbit, crabs on; Eq. headOnCollisionCondition", "m",
            note=f"eta*_x = {float(co.eta_ip[0]):.6g} m; limit factor*sigma_x*",
            inputs=dict(eta_x_ip=float(co.eta_ip[0]), sigma_delta=beam.sigma_delta,
                        sigma_x=beam.sigma_x, factor=factor)),
    ]
    for what, values, sigma, sym in (("zeta_x sigma_z", co.outside_zeta_x, beam.sigma_z,
                                      "zeta_x"),
                                     ("eta_x sigma_delta", co.outside_eta_x,
                                      beam.sigma_delta, "eta_x")):
        name = f"exact leak outside bump {what}"  # crabs on minus off
        if len(values) == 0:
            crit.append(cr.Criterion(name, 0.0, 0.0, 0.0, cr.NOT_APPLICABLE,
                                     "closed orbit, crabs on", "m",
                                     "no element outside the crab bump"))
            continue
        sig = beam.sigma_x_at(co.outside_beta_x, co.outside_d_x)
        val = np.abs(values) * sigma
        lim = factor * sig
        k = int(np.argmax(val / lim))
        crit.append(cr.upper_bound(
            name, float(val[k]), float(lim[k]), "closed orbit, crabs on", "m",
            note=f"worst element {co.outside_names[k]}: leaked {sym} = {float(values[k]):.6g}, "
                 f"sigma_x there = {float(sig[k]):.6g} m (crabs off); limit factor*sigma_x(s)",
            inputs=dict(element=co.outside_names[k], value=float(values[k]),
                        sigma_x_s=float(sig[k]), factor=factor,
                        max_abs=float(np.abs(values).max()))))
    return crit


# ---------------------------------------------------------------------- advice
def _closing_volts(cavities: list[Cavity], tilt: float, target: float) -> list[float]:
    """VOLT [MV] of each cavity of a group, all scaled by one factor, that makes the
    group's tilt at the IP ``target`` (the tilt is linear in the voltage to first order,
    Eq. dispersionBeforeCollision)."""
    if tilt == 0:
        return [math.inf for _ in cavities]
    return [c.volt * target / abs(tilt) for c in cavities]


def _advice(crit: list[cr.Criterion], paper: list[cr.Criterion], exact: list[cr.Criterion],
            bare: BareOptics, bump: Bump, x: Crossing, allowed_dd: float,
            volts: tuple[list[float], list[float]], notes: list[str]) -> None:
    """What to change, for each failing criterion, and where paper and exact differ."""
    closure = next(c for c in crit if c.name.startswith("closure"))
    if not closure.passed:
        parts = [f"{c.name} {c.volt:.6g} -> {v:.6g} MV" for c, v in
                 zip(bare.before + bare.after, volts[0] + volts[1], strict=True)]
        notes.append("closure fails: the VOLT that closes the bump (each group scaled to a "
                     f"tilt of {x.theta:.6g} rad at the IP): " + "; ".join(parts))
    dd_b = bare.before[-1].d * bare.before[-1].dp + bare.r56_b
    dd_a = bare.r56_a - bare.after[-1].d * bare.after[-1].dp
    disp = [c for c in crit if ("constraintGivenBy" in c.name or c.name.startswith("exact eta"))
            and not c.passed]
    if disp:
        notes.append(f"dispersion fails ({', '.join(c.name for c in disp)}): d d' + r56 = "
                     f"{dd_b:.6g} m before the IP, r56 - d d' = {dd_a:.6g} m after it; allowed "
                     f"|d d' + r56| <= {allowed_dd:.6g} m (Eqs. constraintGivenByCrab, "
                     f"constraintGivenByMomentum with Eq. ketaDef)")
    paper_ok = all(c.passed for c in paper)
    exact_ok = all(c.passed for c in exact)
    if paper_ok != exact_ok:
        failed = [c.name for c in (exact if paper_ok else paper) if not c.passed]
        causes = []
        if abs(bare.eta_x_star_off) > 1e-6:
            causes.append(f"momentum dispersion at the IP with the crab cavities off, eta_x* "
                          f"= {bare.eta_x_star_off:.4g} m (the paper's model has none)")
        for c in bare.before + bare.after:
            if abs(c.d) > 1e-6 or abs(c.dp) > 1e-6:
                causes.append(f"(d, d') = ({c.d:.4g} m, {c.dp:.4g}) at {c.name}")
        if len(bare.before) + len(bare.after) > 2:
            causes.append("several cavities per side")
        notes.append(f"the paper's first-order criteria {'PASS' if paper_ok else 'FAIL'}, the "
                     f"exact closed-orbit ones {'PASS' if exact_ok else 'FAIL'} "
                     f"({', '.join(failed)}): "
                     + ("; ".join(causes) if causes else "leakage beyond first order")
                     + (" -- the paper's k_eta = 2 theta_c (d d' + r56) does not see it"
                        if paper_ok else ""))


def _orbit_notes(ring: RingMaps, lattice: Lattice, lay: IRLayout, bare: BareOptics,
                 beam: BeamSizes, allowed_dd: float, factor: float,
                 notes: list[str]) -> dict[str, float]:
    """With a closed-orbit distortion: the dispersion the orbit makes at the cavities
    (closed-orbit minus design-orbit linearisation, crab cavities off), said when it
    exceeds the allowed ``d d' + r56`` or the beam-size limit."""
    notes.append(f"maps linearised about the {ring.orbit_kind(True)} (crab cavities on) and "
                 f"the {ring.orbit_kind(False)} (off)")
    if not np.any(ring.orbit(True).entrance) and not np.any(ring.orbit(False).entrance):
        return {}
    design = RingMaps(lattice, orbit="design")
    out = {}
    for side, cav, r56 in (("b", bare.before[-1], bare.r56_b), ("a", bare.after[-1],
                                                               bare.r56_a)):
        co = design.closed(cav.point, False)
        p, q = (cav.point, lay.p_ip) if side == "b" else (lay.p_ip, cav.point)
        r56_design = float(design.section(p, q, False)[4, 5])
        sign = 1.0 if side == "b" else -1.0
        dd = sign * cav.d * cav.dp + r56
        dd_design = sign * float(co.eta[0]) * float(co.eta[1]) + r56_design
        made_d = cav.d - float(co.eta[0])
        out[f"d_orbit_{side}"] = made_d
        out[f"dd_r56_orbit_{side}"] = dd - dd_design
        sig = float(beam.sigma_x_at(np.array(cav.beta), np.array(cav.d)))
        if abs(dd - dd_design) > allowed_dd or abs(made_d) * beam.sigma_delta > factor * sig:
            notes.append(f"the closed orbit matters: at {cav.name} it makes d = {made_d:.4g} m "
                         f"of momentum dispersion (d d' + r56 moves by {dd - dd_design:.4g} m; "
                         f"allowed |d d' + r56| <= {allowed_dd:.4g} m, d sigma_delta against "
                         f"factor sigma_x = {factor * sig:.4g} m there); check with "
                         f"orbit='design' to see the bare design")
    return out


# ---------------------------------------------------------------------- quantities
def _quantities(lay: IRLayout, ring: RingMaps, bare: BareOptics, x: Crossing, bump: Bump,
                co: ClosedOn, beam: BeamSizes, bb: BeamBeam, factor: float,
                allowed_dpsi: float, allowed_dd: float, volts, orbit_made: dict,
                beam_cmd, lattice: Lattice) -> dict[str, Quantity]:
    """The report's quantities, named as its attributes and JSON keys."""
    q: dict[str, Quantity] = {}

    def put(name: str, value: object, unit: str, equation: str, note: str = ""):
        q[name] = Quantity(value, unit, equation, note)

    sb, sa = _side(bare.before, bare.beta_star), _side(bare.after, bare.beta_star)
    put("ip", lay.ip, "", "IP")
    put("crab_before", lay.before.names, "", "crab cavities before the IP (CCB group), "
        "nearest the IP first")
    put("crab_after", lay.after.names, "", "crab cavities after the IP (CCA group), nearest "
        "the IP first")
    put("crab_excluded", [f"{n}: {why}" for n, why in lay.excluded], "",
        "crab cavities of the ring left out, and why")
    put("orbit", ring.orbit_kind(True), "", "what the maps are linearised about (crabs on)")
    orb_on = ring.orbit(True)
    put("orbit_ip", orb_on.at(lay.p_ip), "m, 1, m, 1, m, 1",
        "closed orbit (x, px, y, py, z, delta) at the IP, crabs on")
    put("orbit_max", orb_on.max_abs, "m, 1, m, 1, m, 1",
        "max |closed orbit| along the ring, crabs on")
    put("orbit_ip_off", ring.orbit(False).at(lay.p_ip), "m, 1, m, 1, m, 1",
        "closed orbit at the IP, crabs off")
    for k, v in orbit_made.items():
        put(k, v, "m", "closed-orbit minus design-orbit linearisation, crabs off")
    put("theta_c", x.theta_c, "rad",
        "inferred, Eq. CCstrength (sum over each group)" if x.inferred else
        "given (half angle)")
    put("beta_ccb", sb.outer.beta, "m", "twiss at the outer cavity before the IP, crabs off")
    put("beta_cca", sa.outer.beta, "m", "twiss at the outer cavity after the IP, crabs off")
    put("beta_star", bare.beta_star, "m", "twiss, crab cavities off")
    put("alfa_star", bare.alfa_star, "1", "twiss, crab cavities off")
    put("Lambda_b", sb.Lambda, "m", "Lambda = sqrt(beta beta*)")
    put("Lambda_a", sa.Lambda, "m", "Lambda = sqrt(beta beta*)")
    put("psi_b", sb.psi, "rad", "phase CCB -> IP")
    put("psi_a", sa.psi, "rad", "phase IP -> CCA")
    put("delta_psi_b", math.pi / 2 - sb.psi, "rad", "pi/2 - psi_b",
        f"{math.degrees(math.pi / 2 - sb.psi):.4g} deg")
    put("delta_psi_a", math.pi / 2 - sa.psi, "rad", "pi/2 - psi_a",
        f"{math.degrees(math.pi / 2 - sa.psi):.4g} deg")
    put("d_ccb", sb.outer.d, "m", "eta_x at CCB, crab cavities off")
    put("dp_ccb", sb.outer.dp, "1", "eta_px at CCB, crab cavities off")
    put("d_cca", sa.outer.d, "m", "eta_x at CCA, crab cavities off")
    put("dp_cca", sa.outer.dp, "1", "eta_px at CCA, crab cavities off")
    put("r56_b", bare.r56_b, "m", "R56 CCB -> IP (paper R_b)")
    put("r56_a", bare.r56_a, "m", "R56 IP -> CCA (paper R_a)")
    put("eta_x_star_off", bare.eta_x_star_off, "m", "eta_x at the IP, crab cavities off")
    put("lambda_b", sb.lam, "1/m", "group strength at CCB: theta_c_b / (Lambda_b sin psi_b), "
        "lattice, Eq. pxpz (linear)")
    put("lambda_a", sa.lam, "1/m", "group strength at CCA: theta_c_a / (Lambda_a sin psi_a), "
        "lattice, Eq. pxpz (linear)")
    for side, cavs in (("before", bare.before), ("after", bare.after)):
        put(f"crab_{side}_lambda", [c.lam for c in cavs], "1/m",
            "each cavity's linear kick, Eq. pxpz")
        put(f"crab_{side}_volt", [c.volt for c in cavs], "MV", "each cavity's VOLT")
        put(f"crab_{side}_beta", [c.beta for c in cavs], "m", "beta at each cavity, crabs off")
        put(f"crab_{side}_psi", [c.psi for c in cavs], "rad",
            "phase between each cavity and the IP")
        put(f"crab_{side}_theta_c", [c.theta_c(bare.beta_star) for c in cavs], "rad",
            "each cavity's lambda Lambda sin psi (Eq. CCstrength)")
    put("volt_to_close_before", volts[0], "MV", "VOLT of the before group that gives a tilt "
        "theta_c at the IP (Eq. headOnCollisionCondition)")
    put("volt_to_close_after", volts[1], "MV", "VOLT of the after group that gives a tilt "
        "theta_c at the IP (Eq. headOnCollisionCondition)")
    for key, cav in (("b", sb.outer), ("a", sa.outer)):
        e = lattice.elements[cav.index]
        ks = getattr(e, "kick_strength", None)
        if callable(ks):
            _, k_c, phi_c = ks(beam_cmd)
            put(f"k_c_{key}", k_c, "1/m", "k_c = 2 pi FREQ / (beta0 c), Eq. pxpz")
            put(f"phi_c_{key}", phi_c, "rad", "phi_c = -2 pi LAG, Eq. pxpz (linear lambda = "
                "lambda_c cos phi_c)")
    put("lambda_b_needed", cf.crab_strength_needed(x.theta_c, sb.Lambda, sb.psi), "1/m",
        "Eq. CCstrength")
    put("lambda_a_needed", cf.crab_strength_needed(x.theta_c, sa.Lambda, sa.psi), "1/m",
        "Eq. CCstrength")
    put("theta_c_b", x.theta_c_b, "rad", "sum of lambda Lambda sin psi before the IP "
        "(Eq. CCstrength)")
    put("theta_c_a", x.theta_c_a, "rad", "sum of lambda Lambda sin psi after the IP "
        "(Eq. CCstrength)")
    zu, eu = "1, 1/m, 1, 1/m", "m, 1, m, 1"
    put("zeta_ip", co.zeta_ip, zu, "closed orbit at the IP (bump + leakage) vs (-theta_c, 0, "
        "0, 0), Eq. headOnCollisionCondition")
    put("eta_ip", co.eta_ip, eu, "closed orbit at the IP (bump + leakage) vs 0, "
        "Eq. headOnCollisionCondition")
    put("zeta_b", bump.zeta_b, zu, "crab dispersion at the IP from the before group, Eq. "
        "dispersionBeforeCollision")
    put("eta_b", bump.eta_b, eu, "momentum dispersion at the IP from the before group, Eq. "
        "dispersionBeforeCollision")
    put("zeta_a", bump.zeta_a, zu, "crab dispersion at the IP from the after group, Eq. "
        "dispersionAfterCollision")
    put("eta_a", bump.eta_a, eu, "momentum dispersion at the IP from the after group, Eq. "
        "dispersionAfterCollision")
    put("leakage_zeta", bump.leakage_zeta, zu, "zeta_a + zeta_b: bump with crabs on / off, "
        "at the IP")
    put("leakage_eta", bump.leakage_eta, eu, "eta_a + eta_b: bump with crabs on / off, at "
        "the IP")
    put("zeta_x_outside_max", float(np.abs(co.outside_zeta_x).max()) if len(co.outside_zeta_x)
        else 0.0, "1", "max |zeta_x| leaked outside the crab bump (closed orbit, crabs on "
        "minus off)")
    put("eta_x_outside_max", float(np.abs(co.outside_eta_x).max()) if len(co.outside_eta_x)
        else 0.0, "m", "max |eta_x| leaked outside the crab bump (closed orbit, crabs on "
        "minus off)")
    put("k_eta", bump.k_eta, "m", "Eq. ketaDef (leakage eta_x, from the lattice)")
    # per side (Eqs. dispersionBefore/AfterCollision1stOrder): theta_c (d d' + r56) before,
    # theta_c (r56 - d d') after with CCA's own (d, d'); symmetric IR: Eq. ketaDef
    put("k_eta_first_order",
        0.5 * (cf.k_eta(x.theta, sb.outer.d, sb.outer.dp, bare.r56_b)
               + cf.k_eta(x.theta, sa.outer.d, -sa.outer.dp, bare.r56_a)), "m",
        "Eq. ketaDef: 2 theta_c (d d' + r56), lattice d, d', r56 (mean of the two sides)")
    put("k_zeta", bump.k_zeta, "1/m", "Eq. kzetaDef (leakage zeta_px, from the lattice)")
    put("k_zeta_first_order", cf.k_zeta(x.theta, sa.psi, sb.psi, bare.beta_star), "1/m",
        "Eq. kzetaDef: -theta_c (cot psi_a + cot psi_b) / beta*")
    put("nu_x", bare.nu_x, "1", "eigen-tune, crab cavities off (mu_x of R_t1)")
    put("nu_y", bare.nu_y, "1", "eigen-tune, crab cavities off")
    put("nu_z", bare.nu_z, "1", "eigen-tune, crab cavities off (mu_z of R_t1)")
    put("beta_z", bare.beta_z, "m", "longitudinal beta (sigma_z/sigma_delta of R_t1)")
    put("zeta_co_x", co.zeta_co_x, "1", "exact, one-turn map R_t (eigen-mode)")
    put("eta_co_x", co.eta_co_x, "m", "exact, one-turn map R_t (eigen-mode)")
    # weak coupling (paper), the lattice's longitudinal beta for sigma_z / sigma_delta
    put("zeta_co_x_weak",
        cf.zeta_co_x(bare.mu_x, bare.mu_z, k_eta=bump.k_eta, k_zeta=bump.k_zeta,
                     beta_star=bare.beta_star, sigma_z=bare.beta_z, sigma_delta=1.0), "1",
        "weak coupling, Eqs. (53) (after stabilityCriterion) and "
        "closedOrbitDispersionFromCrabLeakage")
    put("eta_co_x_weak", cf.eta_co_x(bare.mu_x, bare.mu_z, k_eta=bump.k_eta,
                                     k_zeta=bump.k_zeta), "m",
        "weak coupling, Eq. (53) (after stabilityCriterion)")
    put("sigma_x", beam.sigma_x, "m", "horizontal size at the IP")
    put("sigma_z", beam.sigma_z, "m", "bunch length")
    put("sigma_delta", beam.sigma_delta, "1", "momentum spread")
    put("factor", factor, "1", "safety factor of the beam-size constraints")
    if bb.xi_x:
        put("xi_x", bb.xi_x, "1", "beam-beam parameter")
        put("nu_x_bar", cr.tune_from_phase(bb.mu_x_bar), "1", "Eq. dynamicalTuneAndBeta")
        put("beta_star_bar", bb.beta_star_bar, "m", "Eq. dynamicalTuneAndBeta (frame of R_t1 "
            "R_bb: crab kicks folded into the IP)")
    if bb.xi_y:
        put("xi_y", bb.xi_y, "1", "beam-beam parameter")
        put("nu_y_bar", bb.nu_y_bar, "1", "thin beam-beam lens (Eq. linearBB in y)")
    tag = "BB" if bb.mu_x_bar is not None else ""
    put("allowed_delta_psi", allowed_dpsi, "rad", f"Eq. zetaConstraintFromCrabLeakage{tag} "
        f"with Psi_a = Psi_b = pi/2 - Delta Psi", f"{math.degrees(allowed_dpsi):.4g} deg")
    put("allowed_dd_r56", allowed_dd, "m", "Eqs. constraintGivenByCrab, "
        "constraintGivenByMomentum with Eq. ketaDef")
    return q


# ---------------------------------------------------------------------- the check
def _names(v: str | Sequence[str] | None) -> list[str] | None:
    if v is None:
        return None
    return [v] if isinstance(v, str) else list(v)


def check_ir(lattice: Lattice, ip: str | None = None,
             crab_before: str | Sequence[str] | None = None,
             crab_after: str | Sequence[str] | None = None, *, theta_c: float | None = None,
             sigma_x: float | None = None, sigma_z: float | None = None,
             sigma_delta: float | None = None, xi_x: float | None = None,
             xi_y: float | None = None, factor: float = 0.1,
             orbit: str = "closed") -> IRReport:
    """Check a local crab-crossing IR against the paper's criteria and the exact ones.

    Parameters
    ----------
    lattice : madcrab.Lattice
        A ring (the one-turn map must be stable, crab cavities on and off).
    ip : str, optional
        IP element name; default the MARKER named ``ip*`` or the only BEAMBEAM element.
    crab_before, crab_after : str or list of str, optional
        The crab cavities of a side; default every crabbing CRABCAVITY between the IP and
        the neighbouring IP (or the ring's end) on that side (:mod:`madcrab.ir.layout`).
    theta_c : float, optional
        Design HALF crossing angle [rad]. Without it, it is inferred from the crab
        strengths (``theta_c = sum lambda Lambda sin Psi`` per side, Eq. (63) CCstrength;
        the mean of the two sides) and the closure check compares the two sides only.
    sigma_x, sigma_z, sigma_delta : float, optional
        Horizontal size at the IP [m], bunch length [m], momentum spread; default from the
        BEAM command: ``sqrt(ex beta*)``, ``sigt``, ``sige / beta0^2``.
    xi_x, xi_y : float, optional
        Beam-beam parameters: switch on the dynamical tune and beta (Eq. (77)
        dynamicalTuneAndBeta) and the beam-beam form of the crab-leakage constraint (Eq.
        (80) zetaConstraintFromCrabLeakageBB).
    factor : float
        Safety factor of the beam-size constraints ``value <= factor * bound`` (the paper
        uses 1/10).
    orbit : {"closed", "design"}
        Linearise about the closed orbit (default; crab cavities on and off each about
        their own) or the design orbit (the paper's idealised models); the report says
        which.

    Returns
    -------
    IRReport

    Raises
    ------
    IRCheckError
        No IP, several candidate IPs, no crab cavity on one side, crab cavities off.
    MadxNameError
        A named element does not exist.
    UnstableLatticeError
        The ring has no stable one-turn map (crab cavities off or on), or the beam-beam
        kick makes it unstable.
    """
    if not factor > 0:
        raise MadcrabError(f"factor must be positive, got {factor!r}")
    if not lattice.elements:
        raise IRCheckError(f"sequence {lattice.name!r} has no elements")
    notes: list[str] = []
    i_ip = find_ip(lattice, ip)
    ring = RingMaps(lattice, orbit=orbit)
    lam = _strengths(lattice, ring)
    lay = find_layout(lattice, i_ip, _names(crab_before), _names(crab_after),
                      lambda i: True if lam.get(i, 0.0) != 0.0 else
                      "off (no linear horizontal kick: VOLT = 0, LAG at a zero crossing, or "
                      "a TILT that crabs vertically)")
    for i in lay.before.indices + lay.after.indices:
        if lam[i] == 0.0:
            raise IRCheckError(f"crab cavity {lattice.elements[i].name} is off (no linear "
                               f"horizontal kick: VOLT = 0, a LAG at the zero crossing of "
                               f"the cosine, or a TILT that crabs vertically)")
    for name, why in lay.excluded:
        notes.append(f"crab cavity {name} left out: {why}")
    bare = _bare_optics(ring, lay, lam, lattice)
    if bare.coupled > 1e-9:
        notes.append(f"the one-turn map couples x and y (max |R_xy| = {bare.coupled:.3g} "
                     f"relative): the horizontal optics is taken from its x block, as the "
                     f"paper's 4-D model")
    x = _crossing_angle(bare, theta_c, notes)
    bump = _crab_bump(ring, lay, bare)
    co = _closed_orbit_on(ring, lay, bare, bump, lattice)
    beam = _beam_sizes(lattice.beam, bare, sigma_x, sigma_z, sigma_delta, notes)
    bb = _beam_beam(bare, bare.before[-1], x.theta, xi_x, xi_y)
    paper = _paper_criteria(bare, bump, x, beam, bb, factor, notes)
    exact = _exact_criteria(co, x, beam, factor)
    allowed_dpsi = cr.allowed_phase_error(beam.sigma_x, beam.sigma_z, x.theta, bare.mu_x,
                                          bare.mu_z, factor, bb.mu_x_bar)
    phase = next(c for c in paper if c.name.startswith("zetaConstraint"))
    dpsi_b, dpsi_a = (math.pi / 2 - bare.before[-1].psi, math.pi / 2 - bare.after[-1].psi)
    phase.note = (f"Delta Psi_b = {math.degrees(dpsi_b):.4g} deg, Delta Psi_a = "
                  f"{math.degrees(dpsi_a):.4g} deg; allowed |Delta Psi| = "
                  f"{math.degrees(allowed_dpsi):.4g} deg (Psi_a = Psi_b = pi/2 - Delta Psi)")
    phase_formula = cr.allowed_phase_error_formula(beam.sigma_x, beam.sigma_z, x.theta,
                                                   bare.mu_x, bare.mu_z, factor, bb.mu_x_bar)
    allowed_dd = cr.allowed_dispersion_product(beam.sigma_x, beam.sigma_delta, x.theta,
                                               bare.mu_x, bare.mu_z, factor)
    target = x.theta if not x.inferred else 0.5 * (abs(bump.zeta_b[0]) + abs(bump.zeta_a[0]))
    volts = (_closing_volts(bare.before, float(bump.zeta_b[0]), target),
             _closing_volts(bare.after, float(bump.zeta_a[0]), target))
    crit = paper + exact
    _advice(crit, paper, exact, bare, bump, x, allowed_dd, volts, notes)
    orbit_made = _orbit_notes(ring, lattice, lay, bare, beam, allowed_dd, factor, notes)
    quantities = _quantities(lay, ring, bare, x, bump, co, beam, bb, factor, allowed_dpsi,
                             allowed_dd, volts, orbit_made, lattice.beam, lattice)
    return IRReport(lattice.name or "<lattice>", quantities, crit, notes, phase_formula)
