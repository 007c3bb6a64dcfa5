"""The paper's closed-form results for a local crab-crossing IR (paper Sec. III).

Small functions, one per formula, named after what it computes, for tests and for the
IR tolerance checks (:mod:`madcrab.ir.check`). All work in the 4-D phase space ``(x, px, z,
delta)`` of the paper; 2-vectors are ``(x, px)`` components. Units: lengths in m, angles
in rad, ``lambda`` (crab kick strength, paper Eq. (1) pxpz) in 1/m, ``r56`` in m, ``d`` in m,
``d'`` dimensionless, ``theta_c`` the HALF crossing angle.

Which results are exact and which are approximations:

* exact (for the paper's model maps R_b, R_a, C_b, C_a):
  :func:`dispersion_before_collision`, :func:`dispersion_after_collision`,
  :func:`crab_strength_needed`, :func:`one_turn_map_Rt1`, :func:`one_turn_map_Rt3`
  (the paper's product is exact for Eq. (65) kzetaDef with Eq. (63) CCstrength strengths);
* first order in the crab strength: :func:`dispersion_before_collision_first_order`,
  :func:`dispersion_after_collision_first_order`, :func:`k_eta`,
  :func:`one_turn_map_Rt2`;
* weak x-z coupling (``g ~ 1``), valid away from ``nu_x = nu_z``:
  :func:`zeta_co_x`, :func:`eta_co_x` and their per-source forms.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "crab_strength_needed",
    "dispersion_after_collision",
    "dispersion_after_collision_first_order",
    "dispersion_before_collision",
    "dispersion_before_collision_first_order",
    "eta_co_x",
    "eta_co_x_crab_leakage",
    "eta_co_x_momentum_leakage",
    "k_eta",
    "k_zeta",
    "one_turn_map_Rt1",
    "one_turn_map_Rt2",
    "one_turn_map_Rt3",
    "stability_criterion_crab_leakage",
    "stability_criterion_momentum_leakage",
    "zeta_co_x",
    "zeta_co_x_crab_leakage",
    "zeta_co_x_momentum_leakage",
]


def crab_strength_needed(theta_c: float, Lambda: float, psi: float = np.pi / 2) -> float:
    """Crab strength that closes the crab dispersion at the IP, paper Eq. (63) CCstrength:
    ``lambda = theta_c / (Lambda sin psi)`` [1/m].

    Parameters
    ----------
    theta_c : float
        Half crossing angle [rad].
    Lambda : float
        ``sqrt(beta_cc beta*)`` [m].
    psi : float
        Horizontal phase advance between the crab cavity and the IP [rad].
    """
    return theta_c / (Lambda * np.sin(psi))


def dispersion_before_collision(lambda_b: float, Lambda: float, d: float, dp: float,
                                r56: float) -> tuple[np.ndarray, np.ndarray]:
    """``(zeta_b, eta_b)`` at the IP before collision, exact: paper Eq.
    dispersionBeforeCollision.

    ``zeta_b = (-Lambda lambda_b / (1 + lambda_b d), 0)``,
    ``eta_b = (1 + lambda_b d) lambda_b d (Lambda d', -d/Lambda)
    + r56 (1 - lambda_b d) (Lambda lambda_b, 0)``.

    Parameters
    ----------
    lambda_b : float
        Strength of the crab cavity before the IP [1/m].
    Lambda : float
        ``sqrt(beta_cc beta*)`` [m] (phase pi/2 from CCB to IP).
    d, dp : float
        Momentum dispersion ``(d [m], d')`` at CCB with the crab cavities off.
    r56 : float
        ``r56`` from CCB to IP [m].

    Returns
    -------
    zeta_b, eta_b : arrays of 2, ``(x, px)`` components.
    """
    lb = lambda_b
    zeta = np.array([-Lambda * lb / (1.0 + lb * d), 0.0])
    eta = ((1.0 + lb * d) * lb * d * np.array([Lambda * dp, -d / Lambda])
           + r56 * (1.0 - lb * d) * np.array([Lambda * lb, 0.0]))
    return zeta, eta


def _lambda2(Lambda: float, beta: float | None, beta_star: float | None) -> float:
    """``beta beta*`` (= ``Lambda^2``), from the betas when given."""
    if beta is not None and beta_star is not None:
        return beta * beta_star
    return Lambda**2


def dispersion_before_collision_first_order(lambda_b: float, Lambda: float, d: float,
                                            dp: float, r56: float,
                                            beta: float | None = None,
                                            beta_star: float | None = None
                                            ) -> tuple[np.ndarray, np.ndarray]:
    """First order in ``lambda_b``: paper Eq. (40) dispersionBeforeCollision1stOrder.

    ``zeta_b = (-Lambda lambda_b, 0)``,
    ``eta_b = Lambda lambda_b (d d' + r56, -d^2 / (beta beta*))``.
    ``beta``, ``beta_star`` [m] default to ``beta beta* = Lambda^2``.
    The neglected terms are ``O(lambda_b^2 d)`` relative: ``|zeta - zeta_1st| <=
    Lambda lambda_b^2 |d| / (1 - lambda_b |d|)``.
    """
    bb = _lambda2(Lambda, beta, beta_star)
    zeta = np.array([-Lambda * lambda_b, 0.0])
    eta = Lambda * lambda_b * np.array([d * dp + r56, -d**2 / bb])
    return zeta, eta


def dispersion_after_collision(lambda_a: float, Lambda: float, d: float, dp: float,
                               r56: float) -> tuple[np.ndarray, np.ndarray]:
    """``(zeta_a, eta_a)`` at the IP projected back from CCA, exact: paper Eq.
    dispersionAfterCollision (momentum dispersion ``(d, -d')`` at CCA by symmetry).

    ``zeta_a = (Lambda lambda_a / (1 + lambda_a d), 0)``,
    ``eta_a = (1 + lambda_a d) lambda_a d (Lambda d', d/Lambda)
    + r56 (1 - lambda_a d) (Lambda lambda_a, 0)``.
    """
    la = lambda_a
    zeta = np.array([Lambda * la / (1.0 + la * d), 0.0])
    eta = ((1.0 + la * d) * la * d * np.array([Lambda * dp, d / Lambda])
           + r56 * (1.0 - la * d) * np.array([Lambda * la, 0.0]))
    return zeta, eta


def dispersion_after_collision_first_order(lambda_a: float, Lambda: float, d: float,
                                           dp: float, r56: float,
                                           beta: float | None = None,
                                           beta_star: float | None = None
                                           ) -> tuple[np.ndarray, np.ndarray]:
    """First order in ``lambda_a``: paper Eq. (44) dispersionAfterCollision1stOrder.

    ``zeta_a = (Lambda lambda_a, 0)``,
    ``eta_a = Lambda lambda_a (d d' + r56, d^2 / (beta beta*))``.
    """
    bb = _lambda2(Lambda, beta, beta_star)
    zeta = np.array([Lambda * lambda_a, 0.0])
    eta = Lambda * lambda_a * np.array([d * dp + r56, d**2 / bb])
    return zeta, eta


def k_eta(theta_c: float, d: float, dp: float, r56: float) -> float:
    """Residual momentum dispersion at the IP, ``k_eta = 2 theta_c (d d' + r56)`` [m]:
    paper Eq. (47) ketaDef (``eta_a + eta_b ~ (k_eta, 0)`` to first order)."""
    return 2.0 * theta_c * (d * dp + r56)


def k_zeta(theta_c: float, psi_a: float, psi_b: float, beta_star: float) -> float:
    """Crab-dispersion leakage, ``k_zeta = -theta_c (cot psi_a + cot psi_b) / beta*``
    [1/m]: paper Eq. (65) kzetaDef (``zeta_a + zeta_b = (0, k_zeta)`` with the strengths of
    Eq. (63) CCstrength). ``psi_b``: CCB to IP, ``psi_a``: IP to CCA [rad]."""
    return -theta_c * (1.0 / np.tan(psi_a) + 1.0 / np.tan(psi_b)) / beta_star


def _rotation(mu: float, beta: float) -> np.ndarray:
    return np.array([[np.cos(mu), beta * np.sin(mu)], [-np.sin(mu) / beta, np.cos(mu)]])


def one_turn_map_Rt1(mu_x: float, mu_z: float, beta_star: float, sigma_z: float,
                     sigma_delta: float) -> np.ndarray:
    """One-turn map at the IP with the crab cavities off, ``R_t1 = R_b R_r R_a``
    (4x4 in ``(x, px, z, delta)``; phases ``mu`` in rad, ``sigma_z`` in m)."""
    r = np.zeros((4, 4))
    r[:2, :2] = _rotation(mu_x, beta_star)
    r[2:, 2:] = _rotation(mu_z, sigma_z / sigma_delta)
    return r


def one_turn_map_Rt2(mu_x: float, mu_z: float, beta_star: float, sigma_z: float,
                     sigma_delta: float, k_eta: float) -> np.ndarray:
    """One-turn map at the IP with momentum-dispersion leakage, paper Eq. (48) Rt2 (first
    order in ``k_eta``): ``R_t1 [[1, 0, 0, k_eta], [0, 1, 0, 0], [0, k_eta, 1, 0],
    [0, 0, 0, 1]]`` (4x4 in ``(x, px, z, delta)``)."""
    kick = np.eye(4)
    kick[0, 3] = k_eta
    kick[2, 1] = k_eta
    return one_turn_map_Rt1(mu_x, mu_z, beta_star, sigma_z, sigma_delta) @ kick


def one_turn_map_Rt3(mu_x: float, mu_z: float, beta_star: float, sigma_z: float,
                     sigma_delta: float, k_zeta: float) -> np.ndarray:
    """One-turn map at the IP with crab-dispersion leakage, the unlabelled equation after
    paper Eq. (65) kzetaDef: ``R_t1 [[1, 0, 0, 0], [0, 1, k_zeta, 0], [0, 0, 1, 0],
    [k_zeta, 0, 0, 1]]`` (4x4 in ``(x, px, z, delta)``)."""
    kick = np.eye(4)
    kick[1, 2] = k_zeta
    kick[3, 0] = k_zeta
    return one_turn_map_Rt1(mu_x, mu_z, beta_star, sigma_z, sigma_delta) @ kick


def stability_criterion_momentum_leakage(mu_x: float, mu_z: float, k_eta: float,
                                         beta_star: float, sigma_z: float,
                                         sigma_delta: float) -> float:
    """Left side of paper Eq. (51) stabilityCriterion (stable when > 0):
    ``(cos mu_x - cos mu_z)^2 + k_eta^2 sin mu_x sin mu_z / (beta* sigma_z/sigma_delta)``.
    Its second term is positive for fractional tunes in (0, 0.5): it cannot fail there."""
    return ((np.cos(mu_x) - np.cos(mu_z)) ** 2
            + k_eta**2 * np.sin(mu_x) * np.sin(mu_z) / (beta_star * sigma_z / sigma_delta))


def stability_criterion_crab_leakage(mu_x: float, mu_z: float, k_zeta: float,
                                     beta_star: float, sigma_z: float,
                                     sigma_delta: float) -> float:
    """Left side of the stability criterion with crab leakage (after paper Eq. Rt3):
    ``(cos mu_x - cos mu_z)^2 + k_zeta^2 sin mu_x sin mu_z beta* sigma_z/sigma_delta``."""
    return ((np.cos(mu_x) - np.cos(mu_z)) ** 2
            + k_zeta**2 * np.sin(mu_x) * np.sin(mu_z) * beta_star * sigma_z / sigma_delta)


def _sgn(x: float) -> float:
    """The paper's sgn: -1 for x <= 0, +1 for x > 0."""
    return 1.0 if x > 0 else -1.0


def zeta_co_x_momentum_leakage(k_eta: float, mu_x: float, mu_z: float, sigma_z: float,
                               sigma_delta: float) -> float:
    """Closed-orbit crab dispersion at the IP from momentum leakage, weak coupling (paper
    equation after Eq. (51) stabilityCriterion):
    ``zeta_co,x = -k_eta sin mu_z / (2 |cos mu_x - cos mu_z| sigma_z/sigma_delta)``."""
    return -k_eta * np.sin(mu_z) / (2.0 * abs(np.cos(mu_x) - np.cos(mu_z))
                                    * sigma_z / sigma_delta)


def eta_co_x_momentum_leakage(k_eta: float, mu_x: float, mu_z: float) -> float:
    """Closed-orbit momentum dispersion at the IP from momentum leakage, weak coupling:
    ``eta_co,x = k_eta sgn(cos mu_x - cos mu_z) / 2`` [m]."""
    return 0.5 * k_eta * _sgn(np.cos(mu_x) - np.cos(mu_z))


def zeta_co_x_crab_leakage(k_zeta: float, mu_x: float, mu_z: float,
                           beta_star: float) -> float:
    """Closed-orbit crab dispersion at the IP from crab leakage, weak coupling: paper Eq.
    closedOrbitDispersionFromCrabLeakage,
    ``zeta_co,x = beta* k_zeta sin mu_x / (2 |cos mu_x - cos mu_z|)``."""
    return beta_star * k_zeta * np.sin(mu_x) / (2.0 * abs(np.cos(mu_x) - np.cos(mu_z)))


def eta_co_x_crab_leakage(k_zeta: float, mu_x: float, mu_z: float) -> float:
    """Closed-orbit momentum dispersion from crab leakage, weak coupling: paper Eq.
    closedOrbitDispersionFromCrabLeakage gives ``eta_co,x = 0`` (to first order)."""
    return 0.0


def zeta_co_x(mu_x: float, mu_z: float, *, k_eta: float = 0.0, k_zeta: float = 0.0,
              beta_star: float | None = None, sigma_z: float | None = None,
              sigma_delta: float | None = None) -> float:
    """Closed-orbit ``zeta_co,x`` at the IP in the weak-coupling approximation, the sum
    of the momentum-leakage form (needs ``sigma_z`` [m], ``sigma_delta``) and the
    crab-leakage form (Eq. (68) closedOrbitDispersionFromCrabLeakage, needs ``beta_star``
    [m]); both are first order in their ``k``, so they add."""
    out = 0.0
    if k_eta:
        if sigma_z is None or sigma_delta is None:
            raise ValueError("zeta_co_x with k_eta needs sigma_z and sigma_delta")
        out += zeta_co_x_momentum_leakage(k_eta, mu_x, mu_z, sigma_z, sigma_delta)
    if k_zeta:
        if beta_star is None:
            raise ValueError("zeta_co_x with k_zeta needs beta_star")
        out += zeta_co_x_crab_leakage(k_zeta, mu_x, mu_z, beta_star)
    return out


def eta_co_x(mu_x: float, mu_z: float, *, k_eta: float = 0.0, k_zeta: float = 0.0) -> float:
    """Closed-orbit ``eta_co,x`` at the IP in the weak-coupling approximation [m]:
    ``k_eta sgn(cos mu_x - cos mu_z) / 2`` (crab leakage adds nothing to first order)."""
    return eta_co_x_momentum_leakage(k_eta, mu_x, mu_z) + eta_co_x_crab_leakage(
        k_zeta, mu_x, mu_z)
