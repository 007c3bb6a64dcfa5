"""Crab dispersion ``zeta`` and momentum dispersion ``eta`` in 6-D (paper Sec. II).

Definitions (paper Eq. definitionOfCrabDispersion). With the symplectic decoupling matrix
``M(zeta, eta) = M_zeta M_eta`` (Eq. M-zeta-eta), ``(x, px, y, py, z, delta) = M (xbar,
..., zbar, deltabar)`` decouples the transverse and the longitudinal planes, and

* ``zeta = dX/dzbar``  (crab dispersion, dimensionless: m/m and rad/m),
* ``eta  = dX/ddeltabar`` (momentum dispersion, m and rad),

with ``X = (x, px, y, py)``. The last two columns of ``M`` span the longitudinal
eigen-plane; ``zeta`` is its slice at ``deltabar = 0`` and ``eta`` is derived from the
slice ``k`` at ``z = 0`` by ``eta = k / (1 - (J zeta) . k)``.

Relation to other codes (see docs/physics.md): Xsuite's 6-D twiss ``dx_zeta`` equals ``zeta``
and its ``dx`` (``dpx``, ...) equals ``k``; PTC's ``disp1..4`` equal ``k`` as well. MAD-X's
4-D TWISS ``dx`` is a derivative with respect to ``PT`` and means little with crab
cavities on.

Propagation uses the paper's closed forms for dispersing sections (Eq.
propagationAlongSection) and cavity-like elements (Eq. propagationAlongCavity) where an
element map has that form, and the general invariant-subspace rule otherwise. The
closed-orbit form comes from the longitudinal eigen-mode of the one-turn map (any 6-D
map, coupled or not) or, in the 4-D ``(x, px, z, delta)`` case, from Edwards-Teng
(Sagan & Rubin, PRSTAB 2, 074001, 1999; paper Eqs. R44Diagonalized to
closedOrbitDispersion, with Sagan & Rubin's sign of ``W``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import MadcrabError, UnstableLatticeError
from ..symplectic import J4, adjugate2, symplectic_inverse
from .maps import cumulative_maps
from .normal_modes import eigenmodes

__all__ = [
    "ClosedOrbitDispersion",
    "closed_orbit_dispersion",
    "crab_dispersion_matrix",
    "decoupled_map",
    "decoupling_matrix",
    "edwards_teng_closed_orbit_dispersion",
    "eigen_closed_orbit_dispersion",
    "is_cavity_like",
    "is_dispersing_section",
    "longitudinal_block",
    "momentum_dispersion_matrix",
    "propagate_dispersion",
    "propagate_dispersion_along",
    "propagate_through_cavity",
    "propagate_through_dispersing_section",
]

#: Columns of :func:`madcrab.optics.lattice_dispersion.dispersion` after ``name keyword s``.
DISPERSION_COLUMNS = ("zeta_x", "zeta_px", "zeta_y", "zeta_py",
                      "eta_x", "eta_px", "eta_y", "eta_py",
                      "r55_bar", "r56_bar", "r65_bar", "r66_bar")


# --------------------------------------------------------------------------- helpers
def _vec4(v: object, what: str) -> np.ndarray:
    a = np.asarray(v if v is not None else np.zeros(4), dtype=float)
    if a.shape[-1:] == (2,):
        # (x, px) only: the 4-D (x, px, z, delta) case of the paper.
        a = np.concatenate([a, np.zeros(a.shape[:-1] + (2,))], axis=-1)
    if a.shape[-1:] != (4,):
        raise MadcrabError(f"{what} must have 4 components (x, px, y, py) or 2 (x, px), "
                           f"got shape {a.shape}")
    return a


def _jdot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``(J a) . b`` over the last axis (4-vectors); ``J`` is Eq. J4."""
    return np.einsum("...i,...i->...", a @ J4.T, b)


def _map6(r: object, what: str = "map") -> np.ndarray:
    a = np.asarray(r, dtype=float)
    if a.shape[-2:] != (6, 6):
        raise MadcrabError(f"{what} must be 6x6 (or a stack of 6x6), got shape {a.shape}")
    return a


# --------------------------------------------------------------------------- matrices
def momentum_dispersion_matrix(eta: object) -> np.ndarray:
    """``M_eta`` of paper Eq. M-eta (6x6, symplectic).

    Parameters
    ----------
    eta : array of 4 (or 2)
        Momentum dispersion ``(eta_x [m], eta_px, eta_y [m], eta_py)``.
    """
    eta = _vec4(eta, "eta")
    m = np.zeros(eta.shape[:-1] + (6, 6))
    m[..., range(6), range(6)] = 1.0
    m[..., :4, 5] = eta
    m[..., 4, :4] = -(eta @ J4.T)
    return m


def crab_dispersion_matrix(zeta: object) -> np.ndarray:
    """``M_zeta`` of paper Eq. M-zeta (6x6, symplectic).

    Parameters
    ----------
    zeta : array of 4 (or 2)
        Crab dispersion ``(zeta_x, zeta_px [1/m], zeta_y, zeta_py [1/m])``.
    """
    zeta = _vec4(zeta, "zeta")
    m = np.zeros(zeta.shape[:-1] + (6, 6))
    m[..., range(6), range(6)] = 1.0
    m[..., :4, 4] = zeta
    m[..., 5, :4] = zeta @ J4.T
    return m


def decoupling_matrix(zeta: object, eta: object) -> np.ndarray:
    """``M(zeta, eta) = M_zeta M_eta``, paper Eq. M-zeta-eta (6x6, symplectic).

    ``(x, px, y, py, z, delta)^T = M (xbar, ..., zbar, deltabar)^T`` (Eq.
    transformation); its columns 5 and 6 are ``(zeta, 1, 0)`` and
    ``(eta, 0, 1 + (J zeta) . eta)``.
    """
    return crab_dispersion_matrix(zeta) @ momentum_dispersion_matrix(eta)


def decoupled_map(r: object, zeta1: object, eta1: object, zeta2: object,
                  eta2: object) -> np.ndarray:
    """The map in decoupled coordinates, ``Rbar = M2^-1 R M1`` (paper Eq. Rbar).

    Block diagonal (Eq. r1-4c5-6) when ``(zeta2, eta2)`` is the propagation of
    ``(zeta1, eta1)`` through ``R``. Works on stacks of maps.
    """
    r = _map6(r)
    m1 = decoupling_matrix(zeta1, eta1)
    m2 = decoupling_matrix(zeta2, eta2)
    return symplectic_inverse(m2) @ r @ m1


# --------------------------------------------------------------------------- general rule
def _dispersion_from_basis(basis: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(zeta, eta, Q)`` from a 6x2 basis ``[P; Q]`` of the longitudinal plane.

    ``K = P Q^-1``; ``zeta = K[:, 0]``, ``k = K[:, 1]``, ``eta = k / (1 - (J zeta) . k)``.
    """
    p = basis[..., :4, :]
    q = basis[..., 4:, :]
    det = q[..., 0, 0] * q[..., 1, 1] - q[..., 0, 1] * q[..., 1, 0]
    if np.any(np.abs(det) < 1e-300) or not np.all(np.isfinite(det)):
        raise MadcrabError("the longitudinal plane has no (z, delta) projection here "
                           "(singular Q): crab and momentum dispersion are undefined")
    qinv = np.stack([np.stack([q[..., 1, 1], -q[..., 0, 1]], -1),
                     np.stack([-q[..., 1, 0], q[..., 0, 0]], -1)], -2) / det[..., None, None]
    k = p @ qinv
    zeta = k[..., :, 0]
    kk = k[..., :, 1]
    eta = kk / (1.0 - _jdot(zeta, kk))[..., None]
    return zeta, eta, q


def longitudinal_block(q: np.ndarray, zeta2: np.ndarray, eta2: np.ndarray) -> np.ndarray:
    """``[[r55_bar, r56_bar], [r65_bar, r66_bar]]`` of ``Rbar`` (paper Eq. Rbar) from the
    ``(z, delta)`` rows ``Q`` of ``R M1[:, 4:6]``: ``R M1[:, 4:6] = M2[:, 4:6] Rbar_zz``,
    and ``M2``'s ``(z, delta)`` rows are ``diag(1, 1 + (J zeta2) . eta2)``."""
    scale = 1.0 + _jdot(zeta2, eta2)
    out = np.array(q, dtype=float, copy=True)
    out[..., 1, :] /= scale[..., None]
    return out


def propagate_dispersion(r: object, zeta1: object, eta1: object,
                         return_block: bool = False):
    """Propagate ``(zeta, eta)`` through a linear map by the invariant-subspace rule.

    The columns of ``R M1[:, 4:6]`` span the longitudinal plane after ``R``; written as
    ``[P; Q]``, ``K = P Q^-1``, ``zeta2 = K[:, 0]``, ``eta2 = k / (1 - (J zeta2) . k)`` with
    ``k = K[:, 1]`` (docs/physics.md). Exact for any 6x6 map, coupled or not; it solves
    Eqs. Rbar and r1-4c5-6 of the paper.

    Parameters
    ----------
    r : (..., 6, 6) array
        Map(s) in ``(x, px, y, py, z, delta)``.
    zeta1, eta1 : (..., 4) arrays
        Crab [1, 1/m] and momentum [m, 1] dispersion at the entrance.
    return_block : bool
        Also return the longitudinal block ``Rbar_zz`` (..., 2, 2).

    Returns
    -------
    zeta2, eta2 : (..., 4) arrays  (and ``Rbar_zz`` when asked)
    """
    r = _map6(r)
    m1 = decoupling_matrix(zeta1, eta1)
    zeta2, eta2, q = _dispersion_from_basis(r @ m1[..., :, 4:6])
    if return_block:
        return zeta2, eta2, longitudinal_block(q, zeta2, eta2)
    return zeta2, eta2


#: elements per block of :func:`propagate_dispersion_along`
BLOCK = 64


# --------------------------------------------------------------------------- closed forms
def is_dispersing_section(r: object, tol: float = 1e-14) -> np.ndarray:
    """True where a map has the form of paper Eq. RwithoutCavities (no cavity):
    ``r_i5 = 0`` (i = 1..4), ``r55 = 1``, row 6 = ``(0, 0, 0, 0, 0, 1)``. ``tol`` is
    absolute, relative to ``max(1, |R|)``."""
    r = _map6(r)
    scale = np.maximum(1.0, np.abs(r).max(axis=(-1, -2)))
    dev = np.maximum.reduce([
        np.abs(r[..., :4, 4]).max(axis=-1),
        np.abs(r[..., 4, 4] - 1.0),
        np.abs(r[..., 5, :5]).max(axis=-1),
        np.abs(r[..., 5, 5] - 1.0),
    ])
    return dev <= tol * scale


def is_cavity_like(r: object, tol: float = 1e-14) -> np.ndarray:
    """True where a map has the form of paper Eq. Rcavities: ``r_i6 = 0`` (i = 1..4),
    row 5 = ``(0, 0, 0, 0, 1, 0)``, ``r66 = 1``."""
    r = _map6(r)
    scale = np.maximum(1.0, np.abs(r).max(axis=(-1, -2)))
    dev = np.maximum.reduce([
        np.abs(r[..., :4, 5]).max(axis=-1),
        np.abs(r[..., 4, :4]).max(axis=-1),
        np.abs(r[..., 4, 4] - 1.0),
        np.abs(r[..., 4, 5]),
        np.abs(r[..., 5, 5] - 1.0),
    ])
    return dev <= tol * scale


def propagate_through_dispersing_section(r: object, zeta1: object, eta1: object,
                                         return_block: bool = False):
    """Paper Eq. propagationAlongSection, for a map of the form Eq. RwithoutCavities.

    With ``R_d`` the 4x4 block, ``D = R[:4, 5]``, ``B^T = R[4, :4]``, ``r56``:
    ``r55_bar = 1 + B.zeta1``, ``zeta2 = R_d zeta1 / r55_bar``,
    ``r56_bar = B.eta1 + r56 (1 + (J zeta1).eta1)``,
    ``eta2 = r55_bar (R_d eta1 + D (1 + (J zeta1).eta1)) - r56_bar R_d zeta1``;
    ``r65_bar = 0``, ``r66_bar = 1/r55_bar`` (Eq. RbarWithoutCavitiesSymplecticCondition).
    The map's form is not checked here (see :func:`is_dispersing_section`).
    """
    r = _map6(r)
    zeta1 = _vec4(zeta1, "zeta1")
    eta1 = _vec4(eta1, "eta1")
    rd = r[..., :4, :4]
    d = r[..., :4, 5]
    b = r[..., 4, :4]
    r56 = r[..., 4, 5]
    one_b = 1.0 + _jdot(zeta1, eta1)
    r55b = 1.0 + np.einsum("...i,...i->...", b, zeta1)
    rz = np.einsum("...ij,...j->...i", rd, zeta1)
    zeta2 = rz / r55b[..., None]
    r56b = np.einsum("...i,...i->...", b, eta1) + r56 * one_b
    eta2 = (r55b[..., None] * (np.einsum("...ij,...j->...i", rd, eta1)
                               + d * one_b[..., None]) - r56b[..., None] * rz)
    if not return_block:
        return zeta2, eta2
    block = np.zeros(np.shape(r55b) + (2, 2))
    block[..., 0, 0] = r55b
    block[..., 0, 1] = r56b
    block[..., 1, 1] = 1.0 / r55b
    return zeta2, eta2, block


def propagate_through_cavity(r: object, zeta1: object, eta1: object,
                             return_block: bool = False):
    """Paper Eq. propagationAlongCavity, for a map of the form Eq. Rcavities.

    With ``R_c`` the 4x4 block, ``C = R[:4, 4]``, ``A^T = R[5, :4]``, ``r65``:
    ``eta2 = R_c eta1``,
    ``zeta2 = R_c zeta1 + C - (r65 + A.zeta1) eta2 / (1 + (J zeta1).eta1 + A.eta1)``;
    ``r55_bar = r66_bar = 1``, ``r56_bar = 0`` (Eq. RbarCavities) and
    ``r65_bar = (r65 + A.zeta1) / (1 + (J zeta1).eta1 + A.eta1)``.
    """
    r = _map6(r)
    zeta1 = _vec4(zeta1, "zeta1")
    eta1 = _vec4(eta1, "eta1")
    rc = r[..., :4, :4]
    c = r[..., :4, 4]
    a = r[..., 5, :4]
    r65 = r[..., 5, 4]
    eta2 = np.einsum("...ij,...j->...i", rc, eta1)
    num = r65 + np.einsum("...i,...i->...", a, zeta1)
    den = 1.0 + _jdot(zeta1, eta1) + np.einsum("...i,...i->...", a, eta1)
    zeta2 = np.einsum("...ij,...j->...i", rc, zeta1) + c - (num / den)[..., None] * eta2
    if not return_block:
        return zeta2, eta2
    block = np.zeros(np.shape(num) + (2, 2))
    block[..., 0, 0] = 1.0
    block[..., 1, 1] = 1.0
    block[..., 1, 0] = num / den
    return zeta2, eta2, block


def propagate_dispersion_along(maps: object, zeta0: object, eta0: object,
                               closed_forms: bool = True, tol: float = 1e-14):
    """Propagate ``(zeta, eta)`` element by element through a stack of maps.

    Each element uses Eq. propagationAlongSection or Eq. propagationAlongCavity when its
    map has that form (to ``tol``), and the general invariant-subspace rule
    (:func:`propagate_dispersion`) otherwise, or always with ``closed_forms=False``.

    The rules run on many elements at once: in blocks of :data:`BLOCK` elements, the
    entrance values of every element of a block come from the invariant-subspace rule
    on the products of the maps from the block's entrance (the plane after them is the
    one the element-by-element rules carry), then each element's rule gives its exit
    values and its ``Rbar`` block; the last exit starts the next block.

    Parameters
    ----------
    maps : (n, 6, 6) array
        Element maps in order.
    zeta0, eta0 : arrays of 4
        Values at the entrance of the first map.

    Returns
    -------
    zeta, eta : (n, 4) arrays at each element's exit
    block : (n, 2, 2) array, the longitudinal block of each element's ``Rbar``
    kind : (n,) array of str, ``"section"``, ``"cavity"`` or ``"general"``
    """
    maps = _map6(maps)
    if maps.ndim != 3:
        raise MadcrabError(f"maps must be a stack (n, 6, 6), got shape {maps.shape}")
    n = maps.shape[0]
    zeta = np.empty((n, 4))
    eta = np.empty((n, 4))
    block = np.empty((n, 2, 2))
    kind = np.full(n, "general", dtype=object)
    if closed_forms:
        sec = is_dispersing_section(maps, tol)
        cav = is_cavity_like(maps, tol) & ~sec
        kind[sec] = "section"
        kind[cav] = "cavity"
    z = _vec4(zeta0, "zeta0").copy()
    e = _vec4(eta0, "eta0").copy()
    rule = {"section": propagate_through_dispersing_section,
            "cavity": propagate_through_cavity, "general": propagate_dispersion}
    for a in range(0, n, BLOCK):
        b = min(a + BLOCK, n)
        part = maps[a:b]
        # the entrance of every element of the block from the maps' products
        plane = cumulative_maps(part[:-1]) @ decoupling_matrix(z, e)[:, 4:6]
        zp, ep, _ = _dispersion_from_basis(plane)
        z_in = np.concatenate([z[None], zp])
        k_in = np.concatenate([e[None], ep])
        for name, f in rule.items():
            sel = np.flatnonzero(kind[a:b] == name)
            if len(sel):
                zeta[a + sel], eta[a + sel], block[a + sel] = f(
                    part[sel], z_in[sel], k_in[sel], return_block=True)
        z, e = zeta[b - 1].copy(), eta[b - 1].copy()
    return zeta, eta, block, kind


# --------------------------------------------------------------------------- eigen-modes
def _longitudinal_mode(one_turn: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The longitudinal eigenvector and the tunes of the x, y, z modes, from madcrab's
    one eigen-mode solver :func:`madcrab.optics.normal_modes.eigenmodes` (its error names
    the unstable planes)."""
    vectors, tunes = eigenmodes(one_turn)
    return vectors[:, 2], tunes


# --------------------------------------------------------------------------- closed orbit
@dataclass
class ClosedOrbitDispersion:
    """Closed-orbit crab dispersion and momentum dispersion at the map's point.

    Attributes
    ----------
    zeta, eta : arrays of 4
        ``(x, px, y, py)`` components; ``zeta`` dimensionless [m/m, 1/m], ``eta`` [m, 1].
    method : str
        ``"eigen"`` or ``"edwards-teng"``.
    tunes : array of 3
        Fractional tunes of the x, y, z modes.
    g : float or None
        Edwards-Teng ``g`` (Eq. gWRelation), ``None`` for the eigen method.
    W : (2, 2) array or None
        Edwards-Teng ``W`` (Sagan & Rubin sign), ``None`` for the eigen method.
    rbar_zz : (2, 2) array
        Longitudinal block of ``M^-1 R M``: the decoupled longitudinal one-turn map.
    """

    zeta: np.ndarray
    eta: np.ndarray
    method: str
    tunes: np.ndarray
    g: float | None = None
    W: np.ndarray | None = None
    rbar_zz: np.ndarray | None = None


def _fixed_point_residual(r: np.ndarray, p: np.ndarray) -> np.ndarray:
    """``propagate(R, zeta, eta) - (zeta, eta)`` for a stack of 8-vectors ``p``."""
    z2, e2 = propagate_dispersion(r, p[..., :4], p[..., 4:])
    return np.concatenate([z2, e2], axis=-1) - p


def _polish_fixed_point(r: np.ndarray, zeta: np.ndarray, eta: np.ndarray,
                        iterations: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """Newton steps on Eq. closedOrbitCondition, ``(zeta, eta) = propagate(R, zeta, eta)``.

    Near ``nu_x = nu_z`` the eigenvectors are ill-conditioned (the closed orbit's
    sensitivity grows like ``1/|nu_x - nu_z|``); a few Newton steps with a central
    difference Jacobian bring the fixed-point residual to round-off. A step is kept only
    when it lowers the residual.
    """
    p = np.concatenate([zeta, eta])
    f = _fixed_point_residual(r, p)
    norm = np.abs(f).max()
    for _ in range(iterations):
        if norm == 0.0:
            break
        h = 1e-7 * max(1.0, float(np.abs(p).max()))
        steps = np.eye(8) * h
        jac = (_fixed_point_residual(r, p + steps) - _fixed_point_residual(r, p - steps)).T
        jac /= 2 * h
        try:
            dp = np.linalg.solve(jac, -f)
        except np.linalg.LinAlgError:
            break
        q = p + dp
        fq = _fixed_point_residual(r, q)
        nq = np.abs(fq).max()
        if not np.isfinite(nq) or nq >= norm:
            break
        p, f, norm = q, fq, nq
    return p[:4], p[4:]


def eigen_closed_orbit_dispersion(one_turn: object) -> ClosedOrbitDispersion:
    """Closed-orbit ``zeta``, ``eta`` from the invariant subspace of the longitudinal
    eigen-mode (docs/physics.md "The closed-orbit form"): full 6-D, with x-y coupling.

    The real and imaginary parts of the longitudinal eigenvector form the basis
    ``[P; Q]``; ``K = P Q^-1``, ``zeta = K[:, 0]``, ``eta = k / (1 - (J zeta) . k)``,
    ``k = K[:, 1]``. This is the fixed point of Eq. closedOrbitCondition.
    """
    r = _map6(one_turn, "one-turn map")
    v, tunes = _longitudinal_mode(r)
    basis = np.stack([v.real, v.imag], axis=-1)
    zeta, eta, _ = _dispersion_from_basis(basis)
    zeta, eta = _polish_fixed_point(r, zeta, eta)
    rbar = decoupled_map(r, zeta, eta, zeta, eta)
    return ClosedOrbitDispersion(zeta=zeta, eta=eta, method="eigen", tunes=tunes,
                                 rbar_zz=rbar[4:6, 4:6])


def edwards_teng_closed_orbit_dispersion(one_turn: object,
                                         coupling_tol: float = 1e-12) -> ClosedOrbitDispersion:
    """Closed-orbit ``zeta``, ``eta`` by Edwards-Teng in ``(x, px, z, delta)``.

    Sagan & Rubin: ``R = V U V^-1`` (paper Eq. R44Diagonalized), ``V = [[g, W], [-W^+,
    g]]`` (Eq. R44GeneralDiagonalizedUV), ``H = m + n^+`` with ``m = R_xz``, ``n = R_zx``,
    ``Delta = (tr R_xx - tr R_zz)/2`` (= ``cos mu_x - cos mu_z`` uncoupled),
    ``g^2 = 1/2 + 1/2 sqrt(Delta^2 / (Delta^2 + det H))``,
    ``W = -sgn(Delta) H / (2 g sqrt(Delta^2 + det H))`` (Sagan & Rubin's sign; the paper
    drops the ``-sgn``, which is right only for ``cos mu_x < cos mu_z``: docs/physics.md), and
    ``[zeta, eta] = W diag(1/g, g)`` (Eq. closedOrbitDispersion).

    Raises
    ------
    MadcrabError
        When the vertical plane is coupled to ``(x, px, z, delta)`` (beyond
        ``coupling_tol``, relative): use ``method="eigen"``.
    UnstableLatticeError
        When ``Delta^2 + det H <= 0`` (paper Eq. stabilityCriterion) or a decoupled mode
        has ``|cos mu| >= 1``.
    """
    r = _map6(one_turn, "one-turn map")
    ix = [0, 1, 4, 5]
    iy = [2, 3]
    scale = max(1.0, float(np.abs(r).max()))
    cpl = max(np.abs(r[np.ix_(ix, iy)]).max(), np.abs(r[np.ix_(iy, ix)]).max())
    if cpl > coupling_tol * scale:
        raise MadcrabError(
            f"Edwards-Teng works in 4-D (x, px, z, delta): the vertical plane is coupled "
            f"(max |R_y,xz| = {cpl:.3g}); use method='eigen'")
    r4 = r[np.ix_(ix, ix)]
    mxx, m, n, mzz = r4[:2, :2], r4[:2, 2:], r4[2:, :2], r4[2:, 2:]
    h = m + adjugate2(n)
    delta = 0.5 * (np.trace(mxx) - np.trace(mzz))
    det_h = float(np.linalg.det(h))
    disc = delta**2 + det_h
    if disc <= 0.0:
        raise UnstableLatticeError(
            f"x-z coupled motion unstable: (cos mu_x - cos mu_z)^2 + det H = {disc:.6g} <= 0 "
            f"(cos mu_x - cos mu_z = {delta:.6g}, det H = {det_h:.6g}; paper Eq. "
            "stabilityCriterion)", plane="x-z", value=disc)
    if h.any():
        g = float(np.sqrt(0.5 + 0.5 * np.sqrt(delta**2 / disc)))
        sgn = 1.0 if delta > 0 else -1.0
        w = -sgn * h / (2.0 * g * np.sqrt(disc))
    else:
        g, w = 1.0, np.zeros((2, 2))
    v = np.block([[g * np.eye(2), w], [-adjugate2(w), g * np.eye(2)]])
    u = np.linalg.solve(v, r4 @ v)
    for name, blk in (("horizontal (x)", u[:2, :2]), ("longitudinal (z)", u[2:, 2:])):
        half_trace = 0.5 * np.trace(blk)
        if abs(half_trace) >= 1.0:
            raise UnstableLatticeError(
                f"the one-turn map has no stable {name} mode: cos mu = {half_trace:.10g} "
                "(Edwards-Teng decoupled block)", plane=name.split()[0], value=half_trace)
    zx = w @ np.diag([1.0 / g, g])
    zeta = np.array([zx[0, 0], zx[1, 0], 0.0, 0.0])
    eta = np.array([zx[0, 1], zx[1, 1], 0.0, 0.0])
    # Tunes of the decoupled blocks (sign of the (1,2) element picks the branch).
    tunes = []
    for blk in (u[:2, :2], r[2:4, 2:4], u[2:, 2:]):
        mu = np.arccos(np.clip(0.5 * np.trace(blk), -1.0, 1.0))
        if blk[0, 1] < 0:
            mu = 2 * np.pi - mu
        tunes.append(mu / (2 * np.pi))
    rbar = decoupled_map(r, zeta, eta, zeta, eta)
    return ClosedOrbitDispersion(zeta=zeta, eta=eta, method="edwards-teng",
                                 tunes=np.array(tunes), g=g, W=w, rbar_zz=rbar[4:6, 4:6])


def closed_orbit_dispersion(one_turn_map: object,
                            method: str = "eigen") -> ClosedOrbitDispersion:
    """Closed-orbit (periodic) ``zeta`` and ``eta`` at the point of a one-turn map.

    Parameters
    ----------
    one_turn_map : (6, 6) array
        In ``(x, px, y, py, z, delta)``.
    method : {"eigen", "edwards-teng"}
        ``"eigen"``: the longitudinal eigen-mode's invariant subspace (any 6-D map);
        ``"edwards-teng"``: Sagan & Rubin in 4-D ``(x, px, z, delta)`` (paper Eqs.
        R44Diagonalized to closedOrbitDispersion); returns ``g`` and ``W`` too.
    """
    if method == "eigen":
        return eigen_closed_orbit_dispersion(one_turn_map)
    if method in ("edwards-teng", "edwards_teng", "et"):
        return edwards_teng_closed_orbit_dispersion(one_turn_map)
    raise MadcrabError(f"unknown method {method!r}: use 'eigen' or 'edwards-teng'")
