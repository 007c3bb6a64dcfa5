"""The paper's tolerance criteria for a local crab-crossing IR, as small functions.

Every function works on plain numbers (SI units: m, rad) and names the paper equation it
comes from. Phases ``mu_x``, ``mu_z`` are one-turn phase advances in rad in the paper's
parametrisation of the one-turn map at the IP (Eq. (48) Rt2: ``R12 = beta* sin mu_x``,
longitudinal ``R56 = (sigma_z / sigma_delta) sin mu_z``), so ``sin mu`` carries the sign
of the off-diagonal element.

The beam-size constraints of the paper are written as ``value << bound``; madcrab makes
them ``value <= factor * bound`` with a safety ``factor`` (the paper uses 1/10 in Sec.
weak-strong, Eq. (80) zetaConstraintFromCrabLeakageBB).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from ..errors import UnstableLatticeError
from .equations import cite

# The left-hand sides of the stability criteria are H5's paper formulas; re-exported here
# so that every criterion can be found in one module.
from .formulas import (  # noqa: F401
    stability_criterion_crab_leakage,
    stability_criterion_momentum_leakage,
)

#: verdicts a :class:`Criterion` can carry
PASS, FAIL, NOT_APPLICABLE = "PASS", "FAIL", "N/A"


@dataclass
class Criterion:
    """One tolerance criterion: ``value <= limit`` (or ``value > limit`` for stability).

    Attributes
    ----------
    name : str
    value, limit : float
        In ``unit``.
    margin : float
        ``limit - value`` for an upper bound, ``value - limit`` for a lower bound: positive
        when the criterion holds, in ``unit``.
    verdict : str
        ``"PASS"``, ``"FAIL"`` or ``"N/A"`` (a criterion that cannot fail for these inputs;
        ``note`` says why).
    equation : str
        The paper's equation label.
    unit : str
    note : str
    inputs : dict
        The numbers the value and the limit were computed from.
    ratio : float or None
        ``value / limit`` for an upper bound (``<= 1`` passes): by how much.
    """

    name: str
    value: float
    limit: float
    margin: float
    verdict: str
    equation: str
    unit: str = ""
    note: str = ""
    inputs: dict = field(default_factory=dict)
    ratio: float | None = None

    @property
    def passed(self) -> bool:
        """False only for a ``FAIL``; an ``N/A`` criterion does not fail a design."""
        return self.verdict != FAIL

    def to_dict(self) -> dict:
        return asdict(self)


def upper_bound(name: str, value: float, limit: float, equation: str, unit: str = "",
                note: str = "", inputs: dict | None = None) -> Criterion:
    """A criterion ``value <= limit`` (PASS when it holds)."""
    value, limit = float(value), float(limit)
    verdict = PASS if value <= limit else FAIL
    ratio = value / limit if limit > 0 and math.isfinite(limit) else None
    return Criterion(name, value, limit, limit - value, verdict, equation, unit, note,
                     dict(inputs or {}), ratio)


# ---------------------------------------------------------------------- helpers
def phase_from_tune(nu: float) -> float:
    """One-turn phase advance ``mu = 2 pi nu`` [rad] from a tune."""
    return 2.0 * math.pi * nu


def tune_from_phase(mu: float) -> float:
    """Fractional tune in [0, 1) from a phase advance [rad]."""
    return (mu / (2.0 * math.pi)) % 1.0


def focal_length_beam_beam(xi_x: float, beta_star: float) -> float:
    """Focal length of the linearised beam-beam kick, ``f_x = beta* / (4 pi xi_x)`` [m].

    Paper Eq. (71) linearBB and the equation after it (``1/f_x = 4 pi xi_x / beta*``).
    ``xi_x`` is the beam-beam parameter, ``beta_star`` [m].
    """
    if xi_x == 0:
        return math.inf
    return beta_star / (4.0 * math.pi * xi_x)


def linear_beam_beam_map(xi_x: float, beta_star: float, theta_c: float) -> np.ndarray:
    """The linearised beam-beam kick seen in the lab frame, ``L^-1 B L``: paper Eq. (73)
    linearBB2, as a 6x6 map in ``(x, px, y, py, z, delta)`` (vertical identity).

    ``B`` is the thin horizontal lens ``1/f_x = 4 pi xi_x / beta*`` of Eq. (71) linearBB
    in the head-on frame, ``L`` the linearised Lorentz boost by the HALF crossing angle
    ``theta_c`` [rad]; ``beta_star`` [m]. Placed after the one-turn map at the IP it gives
    the linear model of the paper's dynamical tune and beta, without its approximations
    (Eq. (77) dynamicalTuneAndBeta).
    """
    inv_f = 1.0 / focal_length_beam_beam(xi_x, beta_star)
    m = np.eye(6)
    m[1, 0] = -inv_f
    m[1, 4] = -theta_c * inv_f
    m[5, 0] = -theta_c * inv_f
    m[5, 4] = -theta_c * theta_c * inv_f
    return m


def a_x(Lambda: float, theta_c: float, d_prime: float, f_x: float) -> float:
    """``a_x = 2 Lambda theta_c d' / f_x`` (dimensionless), paper Sec. weak-strong, the
    definition under the linear beam-beam map ``R_bb``.

    ``Lambda = sqrt(beta beta*)`` [m], ``theta_c`` half crossing angle [rad], ``d'`` the
    momentum dispersion slope at CCB with the crab cavities off, ``f_x`` [m].
    """
    if math.isinf(f_x):
        return 0.0
    return 2.0 * Lambda * theta_c * d_prime / f_x


# ---------------------------------------------------------------------- stability
# Eq. (51) stabilityCriterion and its crab-leakage form: the left-hand sides are
# ``stability_criterion_momentum_leakage`` and ``stability_criterion_crab_leakage``
# (madcrab.ir.formulas); the functions below turn them into criteria.
def stability_can_fail(mu_x: float, mu_z: float) -> bool:
    """Whether the paper's stability criteria can fail at all.

    Their second term has the sign of ``sin mu_x sin mu_z``: it is >= 0 for fractional
    tunes both in (0, 0.5) (or both in (0.5, 1)), and then the criterion holds whatever
    the leakage. Only a sum-resonance-like sign (``sin mu_x sin mu_z < 0``) can fail it.
    """
    return math.sin(mu_x) * math.sin(mu_z) < 0


def stability_criterion(name: str, lhs: float, mu_x: float, mu_z: float, equation: str,
                        inputs: dict | None = None) -> Criterion:
    """A stability criterion ``lhs > 0`` as a :class:`Criterion`, with the verdict
    ``N/A`` when it cannot fail (see :func:`stability_can_fail`)."""
    if stability_can_fail(mu_x, mu_z):
        verdict = PASS if lhs > 0 else FAIL
        note = "sin(mu_x) sin(mu_z) < 0: the criterion is a real test here"
    else:
        verdict = NOT_APPLICABLE
        note = ("cannot fail: sin(mu_x) sin(mu_z) >= 0 (fractional tunes on the same side of "
                "0.5), so the second term is >= 0 whatever the leakage")
    return Criterion(name, float(lhs), 0.0, float(lhs), verdict, equation, "", note,
                     dict(inputs or {}))


# ---------------------------------------------------------------------- beam-size bounds
def crab_constraint_bound(sigma_x: float, sigma_delta: float, mu_x: float, mu_z: float,
                          factor: float = 0.1) -> float:
    """Bound on ``|k_eta / 2|`` [m] from paper Eq. (56) constraintGivenByCrab, times ``factor``:

    ``factor * sigma_x |cos mu_x - cos mu_z| / (sigma_delta |sin mu_z|)``.

    It is ``|zeta_co,x| <= factor * sigma_x / sigma_z`` with the weak-coupling closed-orbit
    crab dispersion. ``sigma_x`` [m] at the IP, ``sigma_delta`` [1].
    """
    s = abs(math.sin(mu_z))
    if s == 0:
        return math.inf
    return factor * sigma_x * abs(math.cos(mu_x) - math.cos(mu_z)) / (sigma_delta * s)


def momentum_constraint_bound(sigma_x: float, sigma_delta: float, factor: float = 0.1) -> float:
    """Bound on ``|k_eta / 2|`` [m] from paper Eq. (57) constraintGivenByMomentum, times
    ``factor``: ``factor * sigma_x / sigma_delta``."""
    return factor * sigma_x / sigma_delta


def crab_leakage_constraint_bound(sigma_x: float, sigma_z: float, beta_star: float,
                                  mu_x: float, mu_z: float, factor: float = 0.1,
                                  mu_x_bar: float | None = None) -> float:
    """Bound on ``|k_zeta / 2|`` [1/m] from paper Eq. (69) zetaConstraintFromCrabLeakage, times
    ``factor``:

    ``factor * sigma_x |cos mu_x - cos mu_z| / (beta* sigma_z |sin mu_x|)``.

    With ``mu_x_bar`` (the dynamical phase, Eq. (77) dynamicalTuneAndBeta) it is the beam-beam
    form, Eq. (80) zetaConstraintFromCrabLeakageBB: ``cos mu_x`` in the numerator becomes
    ``cos mu_x_bar``; the paper keeps the bare ``sin mu_x`` in the denominator, and so does
    madcrab.
    """
    s = abs(math.sin(mu_x))
    if s == 0:
        return math.inf
    mu_num = mu_x if mu_x_bar is None else mu_x_bar
    return factor * sigma_x * abs(math.cos(mu_num) - math.cos(mu_z)) / (beta_star * sigma_z * s)


def constraint_given_by_crab(k_eta: float, sigma_x: float, sigma_delta: float, mu_x: float,
                             mu_z: float, factor: float = 0.1) -> Criterion:
    """Paper Eq. (56) constraintGivenByCrab as a criterion: ``|k_eta/2| <= bound`` [m]."""
    limit = crab_constraint_bound(sigma_x, sigma_delta, mu_x, mu_z, factor)
    return upper_bound("constraintGivenByCrab |k_eta/2|", abs(k_eta) / 2, limit,
                       "Eq. (56) constraintGivenByCrab", "m",
                       inputs=dict(k_eta=k_eta, sigma_x=sigma_x, sigma_delta=sigma_delta,
                                   nu_x=tune_from_phase(mu_x), nu_z=tune_from_phase(mu_z),
                                   factor=factor))


def constraint_given_by_momentum(k_eta: float, sigma_x: float, sigma_delta: float,
                                 factor: float = 0.1) -> Criterion:
    """Paper Eq. (57) constraintGivenByMomentum as a criterion: ``|k_eta/2| <= bound`` [m]."""
    limit = momentum_constraint_bound(sigma_x, sigma_delta, factor)
    return upper_bound("constraintGivenByMomentum |k_eta/2|", abs(k_eta) / 2, limit,
                       "Eq. (57) constraintGivenByMomentum", "m",
                       inputs=dict(k_eta=k_eta, sigma_x=sigma_x, sigma_delta=sigma_delta,
                                   factor=factor))


def zeta_constraint_from_crab_leakage(k_zeta: float, sigma_x: float, sigma_z: float,
                                      beta_star: float, mu_x: float, mu_z: float,
                                      factor: float = 0.1,
                                      mu_x_bar: float | None = None) -> Criterion:
    """Paper Eq. (69) zetaConstraintFromCrabLeakage (or, with ``mu_x_bar``, Eq.
    zetaConstraintFromCrabLeakageBB) as a criterion: ``|k_zeta/2| <= bound`` [1/m]."""
    limit = crab_leakage_constraint_bound(sigma_x, sigma_z, beta_star, mu_x, mu_z, factor,
                                          mu_x_bar)
    bb = mu_x_bar is not None
    label = "zetaConstraintFromCrabLeakageBB" if bb else "zetaConstraintFromCrabLeakage"
    inputs = dict(k_zeta=k_zeta, sigma_x=sigma_x, sigma_z=sigma_z, beta_star=beta_star,
                  nu_x=tune_from_phase(mu_x), nu_z=tune_from_phase(mu_z), factor=factor)
    if bb:
        inputs["nu_x_bar"] = tune_from_phase(mu_x_bar)
    return upper_bound(f"{label} |k_zeta/2|", abs(k_zeta) / 2, limit, cite(label), "1/m",
                       inputs=inputs)


# ---------------------------------------------------------------------- beam-beam
def dynamical_tune_and_beta(mu_x: float, beta_star: float, xi_x: float, Lambda: float = 0.0,
                            theta_c: float = 0.0, d_prime: float = 0.0) -> tuple[float, float]:
    """Dynamical horizontal phase and beta* with the linearised beam-beam kick, paper Eq.
    dynamicalTuneAndBeta:

    ``cos mu_bar = cos mu_x - (beta*/f_x + a_x^2 f_x / beta*) sin mu_x / 2``,
    ``beta*_bar sin mu_bar = a_x^2 f_x cos mu_x + beta* (1 + a_x) sin mu_x``,

    with ``1/f_x = 4 pi xi_x / beta*`` and ``a_x = 2 Lambda theta_c d' / f_x``.

    Parameters
    ----------
    mu_x : float
        Bare one-turn horizontal phase advance [rad].
    beta_star : float
        Bare horizontal beta at the IP [m].
    xi_x : float
        Horizontal beam-beam parameter.
    Lambda, theta_c, d_prime : float
        ``sqrt(beta beta*)`` [m], half crossing angle [rad], ``d'`` at CCB with the crab
        cavities off; they only enter through ``a_x`` (zero without momentum dispersion).

    Returns
    -------
    mu_x_bar : float
        Dynamical phase advance [rad], on the same side of pi as ``mu_x``.
    beta_star_bar : float
        Dynamical beta at the IP [m].

    Raises
    ------
    UnstableLatticeError
        When ``|cos mu_bar| >= 1``: the linearised beam-beam kick makes the motion unstable.
    """
    if xi_x == 0:
        return mu_x, beta_star
    f_x = focal_length_beam_beam(xi_x, beta_star)
    a = a_x(Lambda, theta_c, d_prime, f_x)
    cos_bar = math.cos(mu_x) - 0.5 * (beta_star / f_x + a * a * f_x / beta_star) * math.sin(mu_x)
    if abs(cos_bar) >= 1:
        raise UnstableLatticeError(
            f"horizontal motion is unstable with the beam-beam kick (Eq. (77) "
            f"dynamicalTuneAndBeta):"
            f" cos(mu_x_bar) = {cos_bar:.6g} for nu_x = {tune_from_phase(mu_x):.6g}, "
            f"xi_x = {xi_x:g}, beta* = {beta_star:g} m, a_x = {a:.6g}",
            plane="x (beam-beam)", value=cos_bar)
    mu_bar = math.acos(cos_bar)
    if math.sin(mu_x) < 0:
        mu_bar = 2.0 * math.pi - mu_bar
    beta_bar = (a * a * f_x * math.cos(mu_x)
                + beta_star * (1.0 + a) * math.sin(mu_x)) / math.sin(mu_bar)
    return mu_bar, beta_bar


# ---------------------------------------------------------------------- allowed errors
def allowed_phase_error(sigma_x: float, sigma_z: float, theta_c: float, mu_x: float,
                        mu_z: float, factor: float = 0.1,
                        mu_x_bar: float | None = None) -> float:
    """Largest ``|Delta Psi|`` [rad] with ``Psi_b = Psi_a = pi/2 - Delta Psi`` that meets
    paper Eq. (69) zetaConstraintFromCrabLeakage (Eq. (80) zetaConstraintFromCrabLeakageBB with
    ``mu_x_bar``; its numerical form is Eq. (82) numericalCriterion).

    With ``Psi_a = Psi_b = pi/2 - Delta Psi``, Eq. (65) kzetaDef gives
    ``|k_zeta/2| = theta_c |tan Delta Psi| / beta*``, so

    ``|Delta Psi| <= atan(factor sigma_x |cos mu_x_bar - cos mu_z| / (sigma_z theta_c
    |sin mu_x|))``.

    ``beta*`` cancels. Note (docs/physics.md): the paper's 0.80 / 0.58 deg are not reproduced
    by this, its own formula, with its stated inputs (1.37 / 1.25 deg).
    """
    mu_num = mu_x if mu_x_bar is None else mu_x_bar
    s = abs(math.sin(mu_x))
    if s == 0 or theta_c == 0:
        return math.pi / 2
    return math.atan(factor * sigma_x * abs(math.cos(mu_num) - math.cos(mu_z))
                     / (sigma_z * abs(theta_c) * s))


def allowed_phase_error_formula(sigma_x: float, sigma_z: float, theta_c: float, mu_x: float,
                                mu_z: float, factor: float = 0.1,
                                mu_x_bar: float | None = None) -> str:
    """The formula of :func:`allowed_phase_error` with every input and the result, as
    text, so a reader can redo the number."""
    mu_num = mu_x if mu_x_bar is None else mu_x_bar
    bar = "_bar" if mu_x_bar is not None else ""
    eq = "zetaConstraintFromCrabLeakageBB" if mu_x_bar is not None else \
        "zetaConstraintFromCrabLeakage"
    dpsi = allowed_phase_error(sigma_x, sigma_z, theta_c, mu_x, mu_z, factor, mu_x_bar)
    return (
        f"|Delta Psi| <= atan(factor*sigma_x*|cos(mu_x{bar}) - cos(mu_z)|"
        f" / (sigma_z*theta_c*|sin(mu_x)|))  [{cite(eq)} with Psi_a = Psi_b = pi/2 - Delta Psi]\n"
        f"  factor = {factor:g}, sigma_x = {sigma_x:.6g} m, sigma_z = {sigma_z:.6g} m, "
        f"theta_c = {theta_c:.6g} rad,\n"
        + (f"  nu_x_bar = {tune_from_phase(mu_num):.6g} (Eq. (77) dynamicalTuneAndBeta), "
           if mu_x_bar is not None else "  ")
        + f"nu_x = {tune_from_phase(mu_x):.6g}, nu_z = {tune_from_phase(mu_z):.6g}\n"
        f"  = atan({factor:g}*{sigma_x:.6g}*{abs(math.cos(mu_num) - math.cos(mu_z)):.6g}"
        f" / ({sigma_z:.6g}*{abs(theta_c):.6g}*{abs(math.sin(mu_x)):.6g}))"
        f" = {dpsi:.6g} rad = {math.degrees(dpsi):.4g} deg"
    )


def allowed_dispersion_product(sigma_x: float, sigma_delta: float, theta_c: float,
                               mu_x: float, mu_z: float, factor: float = 0.1) -> float:
    """Largest ``|d d' + r56|`` [m] that meets both paper Eq. (56) constraintGivenByCrab and Eq.
    constraintGivenByMomentum, with ``k_eta = 2 theta_c (d d' + r56)`` (Eq. (47) ketaDef):

    ``|d d' + r56| <= min(crab bound, momentum bound) / theta_c``.
    """
    if theta_c == 0:
        return math.inf
    bound = min(crab_constraint_bound(sigma_x, sigma_delta, mu_x, mu_z, factor),
                momentum_constraint_bound(sigma_x, sigma_delta, factor))
    return bound / abs(theta_c)
