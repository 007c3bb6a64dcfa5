"""Lumped radiation damping and quantum excitation, and matched Gaussian beams.

One element per turn (J. Qiang et al., PRSTAB 5 (2002) 104402; paper Sec. weak-strong):
in the normal-mode coordinates ``a = W^-1 X`` of the one-turn map at the element's
location each pair ``(a_2k, a_2k+1)`` is multiplied by ``lambda_k = exp(-1 / tau_k)``
(``tau_k`` the AMPLITUDE damping time in turns; Table EIC-CDR's 4000 / 4000 / 2000 are
read as such) and receives Gaussian noise of variance ``eps_k (1 - lambda_k^2)``. A beam
of mode emittance ``e`` then goes to ``lambda^2 e + (1 - lambda^2) eps_k`` per turn: it
converges to ``eps_k`` (from above or below) and never below it.

``W`` is the real symplectic matrix whose column pairs are ``sqrt(2) (Re v_k, Im v_k)`` of
the normalised eigenvectors ``v_k`` of :func:`madcrab.optics.normal_modes.eigenmodes`, so
that ``<a_2k^2> = <a_2k+1^2> = eps_k`` for a matched beam (uncoupled: the Courant-Snyder
``a = (x / sqrt(beta), (alpha x + beta px) / sqrt(beta))``). With crab cavities the modes at
the IP are x-z coupled (crab dispersion) and the damping acts on the right combination.
"""

from __future__ import annotations

import math

import numpy as np

from ..beam import Beam
from ..errors import MadcrabError
from ..optics.normal_modes import eigenmodes


def normal_mode_matrix(one_turn_map: np.ndarray) -> np.ndarray:
    """``W`` (6x6, real, symplectic) with ``X = W a`` and ``a`` the normal-mode coordinates
    (each pair rotating by its tune); see the module docstring."""
    v, _ = eigenmodes(np.asarray(one_turn_map, dtype=float))
    w = np.empty((6, 6))
    for k in range(3):
        w[:, 2 * k] = math.sqrt(2.0) * v[:, k].real
        w[:, 2 * k + 1] = math.sqrt(2.0) * v[:, k].imag
    return w


def uncoupled_normal_mode_matrix(beta_x: float, beta_y: float, beta_z: float,
                                 alpha_x: float = 0.0, alpha_y: float = 0.0,
                                 alpha_z: float = 0.0) -> np.ndarray:
    """``W`` for uncoupled planes from Courant-Snyder parameters (``beta_z = sigma_z /
    sigma_delta`` [m] for an upright bunch)."""
    w = np.zeros((6, 6))
    for k, (b, a) in enumerate(((beta_x, alpha_x), (beta_y, alpha_y), (beta_z, alpha_z))):
        if not b > 0:
            raise MadcrabError(f"beta of plane {'xyz'[k]} must be > 0, got {b!r} m")
        w[2 * k, 2 * k] = math.sqrt(b)
        w[2 * k + 1, 2 * k] = -a / math.sqrt(b)
        w[2 * k + 1, 2 * k + 1] = 1.0 / math.sqrt(b)
    return w


def matched_gaussian(w: np.ndarray, emittances: tuple[float, float, float], n: int,
                     rng: np.random.Generator | int | None = None) -> np.ndarray:
    """``n`` particles (6, n) of a Gaussian beam matched to ``W`` with mode emittances
    ``(eps_x, eps_y, eps_z)`` [m] (``eps_z = sigma_z sigma_delta`` for an upright bunch).

    All six normal-mode coordinates are ordinary Gaussians of variance ``eps_k``
    (paper Eq. gaussianDistribution without its missing factor 2 in the ``p_x`` term)."""
    rng = np.random.default_rng(rng)
    eps = np.repeat(np.asarray(emittances, dtype=float), 2)
    if eps.shape != (6,) or np.any(eps < 0):
        raise MadcrabError(f"need three emittances >= 0, got {emittances!r}")
    a = rng.standard_normal((6, n)) * np.sqrt(eps)[:, None]
    return np.asarray(w, dtype=float) @ a


class RadiationDamping:
    """Lumped radiation damping and quantum excitation (a tracker plug-in element).

    Parameters
    ----------
    w : array (6, 6)
        Normal-mode matrix at the element's location (:func:`normal_mode_matrix` of the
        one-turn map there, or :func:`uncoupled_normal_mode_matrix`).
    damping_turns : (tau_x, tau_y, tau_z)
        Amplitude damping times [turns]; ``inf`` switches a plane off.
    emittances : (eps_x, eps_y, eps_z)
        Equilibrium mode emittances [m] (``eps_z = sigma_z sigma_delta`` upright).
    quantum_excitation : bool
        Add the noise (default); without it the beam damps towards zero.
    seed : int, optional
        Seed of the element's own random generator.
    closed_orbit : array (6,), optional
        Damping acts on deviations from this orbit.
    """

    def __init__(self, w: np.ndarray, damping_turns: tuple[float, float, float],
                 emittances: tuple[float, float, float], quantum_excitation: bool = True,
                 seed: int | None = None, closed_orbit: np.ndarray | None = None):
        self.w = np.asarray(w, dtype=float)
        if self.w.shape != (6, 6):
            raise MadcrabError(f"RadiationDamping: W must be 6x6, got {self.w.shape}")
        self.w_inv = np.linalg.inv(self.w)
        tau = np.asarray(damping_turns, dtype=float)
        eps = np.asarray(emittances, dtype=float)
        if tau.shape != (3,) or np.any(~(tau > 0)):
            raise MadcrabError(f"RadiationDamping: need three damping times > 0 [turns], "
                               f"got {damping_turns!r}")
        if eps.shape != (3,) or np.any(~(eps >= 0)):
            raise MadcrabError(f"RadiationDamping: need three emittances >= 0 [m], "
                               f"got {emittances!r}")
        self.damping_turns = tau
        self.emittances = eps
        lam = np.exp(-1.0 / tau)
        self._lam = np.repeat(lam, 2)[:, None]
        noise = np.sqrt(eps * (1.0 - lam**2)) if quantum_excitation else np.zeros(3)
        self._noise = np.repeat(noise, 2)[:, None]
        self.quantum_excitation = bool(quantum_excitation)
        self.rng = np.random.default_rng(seed)
        self.closed_orbit = (np.zeros(6) if closed_orbit is None
                             else np.asarray(closed_orbit, dtype=float).reshape(6))

    @classmethod
    def from_one_turn_map(cls, one_turn_map: np.ndarray,
                          damping_turns: tuple[float, float, float], emit_x: float,
                          emit_y: float, sigma_z: float, sigma_delta: float,
                          **kwargs) -> RadiationDamping:
        """The element at the location of ``one_turn_map`` with equilibrium emittances
        ``emit_x``, ``emit_y`` [m] and ``eps_z = sigma_z * sigma_delta``."""
        return cls(normal_mode_matrix(one_turn_map), damping_turns,
                   (emit_x, emit_y, sigma_z * sigma_delta), **kwargs)

    def mode_emittances(self, coords: np.ndarray) -> np.ndarray:
        """RMS mode emittances ``(<a_2k^2> + <a_2k+1^2>) / 2`` of a beam (6, n) [m]."""
        a = self.w_inv @ (coords - self.closed_orbit[:, None])
        m2 = np.mean(a * a, axis=1)
        return 0.5 * (m2[0::2] + m2[1::2])

    def track(self, coords: np.ndarray, beam: Beam | None = None,
              alive: np.ndarray | None = None) -> None:
        """One turn's damping and excitation, in place on the alive particles."""
        if alive is None:
            part = coords
        else:
            idx = np.flatnonzero(alive)
            part = coords[:, idx]
        co = self.closed_orbit[:, None]
        a = self.w_inv @ (part - co)
        a *= self._lam
        if self.quantum_excitation:
            a += self._noise * self.rng.standard_normal(a.shape)
        new = self.w @ a + co
        if alive is None:
            coords[:] = new
        else:
            coords[:, idx] = new
