"""6-D normal modes of a one-turn map: eigenvectors, tunes and normal-mode optics.

Conventions (coordinates ``(x, px, y, py, z, delta)``):

- An eigenvector ``v`` of the one-turn map ``M`` (``M v = exp(i mu) v``) is *normalised*
  when ``v^H J v = i``, i.e. ``sum_j Im(conj(v_2j) v_2j+1) = 1/2``; of each complex
  conjugate pair exactly one member can be so normalised, and its eigenvalue gives the
  tune ``mu / 2 pi`` (in ``[0, 1)``).
- Modes are assigned to planes ``x, y, z`` by the share of the symplectic norm each
  plane carries, ``|Im(conj(v_2j) v_2j+1)|`` (``docs/physics.md``: the largest *component* can
  sit in the wrong plane with crab cavities at small ``Qs``).
- The phase of mode ``k`` is chosen so that its component in its own plane's position
  coordinate (``x``, ``y`` or ``z``) is real and positive at the map's location.

With this normalisation the uncoupled horizontal mode is
``v = (sqrt(beta), (i - alpha) / sqrt(beta)) / sqrt(2)``, so a mode's beta and alpha in
plane ``j`` are ``2 |v_2j|^2`` and ``-2 Re(conj(v_2j) v_2j+1)`` (Wolski's ``beta_jk``; the
``beta11 beta22 beta33`` of MAD-X's PTC_TWISS, here in madcrab's ``(z, delta)`` for the
third plane: ``beta33`` is in m, ``= beta0^2`` times PTC's value in ``(t, pt)``).
"""

from __future__ import annotations

import itertools

import numpy as np

from ..errors import MadcrabError, UnstableLatticeError
from ..symplectic import J6

PLANES = ("x", "y", "z")


def symplectic_norms(v: np.ndarray) -> np.ndarray:
    """Per-plane symplectic norm ``Im(conj(v_2j) v_2j+1)`` of eigenvector(s).

    Parameters
    ----------
    v : array (6,) or (6, m), complex

    Returns
    -------
    array (3,) or (3, m)
    """
    v = np.asarray(v)
    return np.imag(np.conj(v[0::2]) * v[1::2])


#: Allowed ``| |lambda| - 1 |`` and smallest ``|Im(lambda)|`` of a stable mode
#: (finite-difference maps from other codes are symplectic to ~1e-9 only).
STABLE_TOL = 1e-8

_PLANE_NAMES = {"x": "horizontal", "y": "vertical", "z": "longitudinal"}


def mode_cos_mu(eigenvalue: complex) -> complex:
    """``cos mu = (lambda + 1/lambda) / 2`` of the symplectic pair ``lambda, 1/lambda``:
    half the trace of the mode's 2x2 block (MAD-X's ``cos mu``) when the plane is
    uncoupled; real unless the pair is part of a complex quartet."""
    lam = complex(eigenvalue)
    return 0.5 * (lam + 1.0 / lam)


def _unstable_error(lam: np.ndarray, vecs: np.ndarray, bad: np.ndarray
                    ) -> UnstableLatticeError:
    """The error for the eigenvalues ``lam[bad]``: each is named after the plane that
    carries most of the symplectic product ``a^T J b`` with its partner ``b`` (the
    eigenvector of ``1/lambda``), per plane ``a_2j b_2j+1 - a_2j+1 b_2j``: the share a
    stable mode's norm has (``a = conj(b)``), independent of the beta functions. Each
    comes with its ``cos mu`` (:func:`mode_cos_mu`)."""
    idx = np.flatnonzero(bad)
    plane_of = []
    for i in idx:
        others = idx[idx != i]
        j = others[int(np.argmin(np.abs(lam[others] - 1.0 / lam[i])))] if len(others) else i
        a, b = vecs[:, i], vecs[:, j]
        plane_of.append(PLANES[int(np.argmax(np.abs(a[0::2] * b[1::2] - a[1::2] * b[0::2])))])
    planes = tuple(p for p in PLANES if p in plane_of)
    cos_mu: dict[str, complex | float] = {}
    for p in planes:
        c = mode_cos_mu(lam[idx[plane_of.index(p)]])
        cos_mu[p] = c.real if abs(c.imag) <= 1e-12 * max(1.0, abs(c)) else c
    what = " and ".join(f"{_PLANE_NAMES[p]} ({p})" for p in planes)
    cos_txt = ", ".join(f"cos mu_{p} = {c:.10g}" for p, c in cos_mu.items())
    vals = ", ".join(f"{x:.10g}" for x in lam[bad])
    mods = ", ".join(f"{abs(x):.10g}" for x in lam[bad])
    err = UnstableLatticeError(
        f"the one-turn map is unstable: no stable {what} mode: {cos_txt} "
        f"(eigenvalues {vals}, "
        f"|lambda| = {mods}; a stable mode has |lambda| = 1 and Im(lambda) != 0, i.e. "
        "|cos mu| < 1; a ring without RF has lambda = 1 in z)",
        plane=planes[0], value=lam[bad], planes=planes)
    err.cos_mu = cos_mu
    return err


def eigenmodes(one_turn_map: np.ndarray, tol: float = STABLE_TOL
               ) -> tuple[np.ndarray, np.ndarray]:
    """The three normalised eigen-modes of a 6x6 one-turn map, ordered ``x, y, z``.

    madcrab's one eigen-mode solver: the Twiss (``method="6d"``, ``qs``), the closed-orbit
    crab dispersion and the IR check all use it, so an unstable ring is diagnosed the
    same way everywhere.

    Parameters
    ----------
    one_turn_map : array (6, 6)
        In ``(x, px, y, py, z, delta)``.
    tol : float
        A mode is stable when ``| |lambda| - 1 | <= tol`` and ``|Im(lambda)| >= tol``
        (a real eigenvalue is an integer or half-integer tune, or no RF: ``lambda = 1``).

    Returns
    -------
    modes : array (6, 3), complex
        Column ``k`` is the eigenvector of the mode assigned to plane ``k`` (x, y, z),
        normalised to ``v^H J v = i`` (``sum_j Im(conj(v_2j) v_2j+1) = 1/2``), with the
        phase that makes ``v[2k]`` real and positive.
    tunes : array (3,)
        ``arg(lambda_k) / 2 pi`` in ``[0, 1)``: ``M v_k = exp(2 pi i tune_k) v_k``.

    Raises
    ------
    MadcrabError
        Non-finite entries in the map.
    UnstableLatticeError
        A mode off the unit circle or with a real eigenvalue: the message names every
        unstable plane with its ``cos mu`` and eigenvalues; ``planes`` (tuple of
        ``"x" "y" "z"``), ``cos_mu`` (dict plane -> ``cos mu``), ``plane`` (the first),
        ``value`` (the unstable eigenvalues). Also raised when the modes cannot be
        assigned to distinct planes.
    """
    m = np.asarray(one_turn_map, dtype=float)
    if m.shape != (6, 6):
        raise MadcrabError(f"one-turn map must be 6x6, got shape {m.shape}")
    if not np.all(np.isfinite(m)):
        raise MadcrabError("the one-turn map has non-finite entries")
    w, vecs = np.linalg.eig(m)
    bad = (np.abs(np.abs(w) - 1.0) > tol) | (np.abs(w.imag) < tol)
    if np.any(bad):
        raise _unstable_error(w, vecs, bad)
    # symplectic norm of each eigenvector: v^H J v = i s
    s = np.real(np.einsum("ij,ik,kj->j", np.conj(vecs), J6, vecs) / 1j)
    keep = np.flatnonzero(s > 0)
    if len(keep) != 3:
        raise UnstableLatticeError(
            f"cannot pair the eigen-modes of the one-turn map (eigenvalues {w}; "
            f"{len(keep)} of them have a positive symplectic norm, a stable map has 3)",
            plane="6d", value=w)
    v = vecs[:, keep] / np.sqrt(s[keep])
    lam = w[keep]
    share = np.abs(symplectic_norms(v))          # (plane, mode)
    best = max(itertools.permutations(range(3)),
               key=lambda p: sum(share[j, p[j]] for j in range(3)))
    v = v[:, list(best)]
    lam = lam[list(best)]
    for k in range(3):
        ph = np.angle(v[2 * k, k])
        v[:, k] *= np.exp(-1j * ph)
    tunes = np.mod(np.angle(lam) / (2 * np.pi), 1.0)
    return v, tunes


def synchrotron_tune(tune_z: float) -> float:
    """``Qs`` reported as the distance of the longitudinal tune from an integer (the
    sense of rotation in ``(z, delta)`` depends on the sign of the slip factor)."""
    t = float(np.mod(tune_z, 1.0))
    return min(t, 1.0 - t)


def normal_mode_optics(cumulative: np.ndarray, modes: np.ndarray) -> dict[str, np.ndarray]:
    """Normal-mode optics along the lattice from the modes at the start.

    Parameters
    ----------
    cumulative : array (n, 6, 6)
        Maps from the start to the exit of each element.
    modes : array (6, 3)
        From :func:`eigenmodes` at the start.

    Returns
    -------
    dict of arrays (n,)
        ``beta11 beta22 beta33 alfa11 alfa22 alfa33 mu1 mu2 mu3`` (``mu`` in units of
        2 pi, 0 at the start, unwrapped element by element), and the cross-plane
        ``beta12 beta21 beta13 beta31 beta23 beta32``.
    """
    v = cumulative @ modes                     # (n, 6, 3)
    out: dict[str, np.ndarray] = {}
    for k in range(3):
        for j in range(3):
            out[f"beta{j + 1}{k + 1}"] = 2.0 * np.abs(v[:, 2 * j, k]) ** 2
        out[f"alfa{k + 1}{k + 1}"] = -2.0 * np.real(np.conj(v[:, 2 * k, k])
                                                    * v[:, 2 * k + 1, k])
        phase = np.angle(np.concatenate([[modes[2 * k, k]], v[:, 2 * k, k]]))
        out[f"mu{k + 1}"] = np.unwrap(phase)[1:] / (2 * np.pi)
    return out
