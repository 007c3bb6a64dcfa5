"""Tracking steps: the maps the element kernels are made of, written once for two engines.

Every step is a pure function ``step(x, px, y, py, z, delta, p) -> (x, px, y, py, z,
delta)`` of the six coordinates and a parameter vector ``p`` (float64, evaluated once
when the kernel is built). Only arithmetic and ``np.sqrt / np.sin / np.cos / np.cosh /
np.sinh`` are used, with branches on parameters only, so the same code runs

- on whole arrays (NumPy, complex arrays for complex-step Jacobians, CuPy): an element's
  :meth:`~madcrab.elements.base.Element.kernel` is an :func:`ops_kernel`, and
- on one particle at a time, compiled by numba: :mod:`madcrab.tracking._jit` runs a whole
  sequence of elements per particle with the six coordinates in registers.

An element's kernel is a list of ``(code, p)`` operations (:attr:`OpsKernel.ops`); the
tracker concatenates the operations of consecutive elements into one program.
"""

from __future__ import annotations

import math

import numpy as np

#: operation codes (indices into :data:`STEPS`)
DRIFT, BODY, ROTATE, EDGE, MKICK, MULTIPOLE, RFKICK, CRABKICK, MATRIX, KICK = range(10)
#: MAD-X TWISS's orbit map of a thick sextupole (closed-orbit searches only, not tracking)
SXORBIT = 10
#: MAD-X's electrostatic separator (tmsep) at the particle's own momentum
SEPARATOR = 11


def focus_series(u, length):
    """Series of the focusing functions ``C, S, D, F`` in ``u = k l^2`` (to ``u^5``;
    :func:`madcrab.elements._core.focus_functions` for ``|u| < 1e-2``). Horner's rule
    with the reciprocals of the coefficients (multiplications, no division)."""
    c = 1 - u * (1 / 2) * (1 - u * (1 / 12) * (1 - u * (1 / 30) * (
        1 - u * (1 / 56) * (1 - u * (1 / 90)))))
    s = length * (1 - u * (1 / 6) * (1 - u * (1 / 20) * (1 - u * (1 / 42) * (
        1 - u * (1 / 72) * (1 - u * (1 / 110))))))
    d = length * length * (1 / 2) * (1 - u * (1 / 12) * (1 - u * (1 / 30) * (
        1 - u * (1 / 56) * (1 - u * (1 / 90)))))
    f = length * length * length * (1 / 6) * (1 - u * (1 / 20) * (1 - u * (1 / 42) * (
        1 - u * (1 / 72) * (1 - u * (1 / 110)))))
    return c, s, d, f


def plane_functions(kn, mode, sq0, length, rpp):
    """Focusing functions of one plane of a body, ``u'' = -(kn / P) u`` at ``rpp = 1/P``:
    ``(k, C, S, D, F, IS2)`` with ``IS2 = int_0^l S^2 ds``. ``mode`` (chosen once from
    ``kn``, see :func:`body_parameters`): 0 the series (``|k l^2| < 1e-2``),
    1 trigonometric (``kn > 0``), 2 hyperbolic; ``sq0 = sqrt(|kn|)``."""
    k = kn * rpp
    if mode == 0.0:
        u = k * (length * length)
        c, s, d, f = focus_series(u, length)
        is2 = 2.0 * focus_series(4.0 * u, length)[3]
        return k, c, s, d, f, is2
    sq = sq0 * np.sqrt(rpp)
    a = sq * length
    if mode == 1.0:
        c = np.cos(a)
        s = np.sin(a) / sq
    else:   # cosh, sinh from one expm1 (no cancellation at small a)
        em1 = np.expm1(a)
        r = em1 / (em1 + 1.0)
        c = 1.0 + 0.5 * em1 * r
        s = 0.5 * (em1 + r) / sq
    ik = 1.0 / k
    d = (1.0 - c) * ik
    f = (length - s) * ik
    is2 = 0.5 * (length - s * c) * ik
    return k, c, s, d, f, is2


def path_slip(d, rpp, br, beta0, a):
    """``1 - beta0/beta`` of a particle at ``delta = d`` (``rpp = 1/(1 + d)``, ``br =
    beta0/beta``, ``a = 1/(beta0 gamma0)^2``), written without the cancellation of
    ``1 - br``: ``(1 - br^2)/(1 + br) = beta0^2 a d rpp (1 + rpp)/(1 + br)``. It is
    exactly 0 on momentum, as the path-length slip of MAD-X's maps (tmdrf: ``t``
    does not move at ``pt = 0``); ``1 - br`` gave ``l`` times a rounding error (a 175
    GeV line: ``t`` 2.5e-15 m after 11 m, which cavities at their zero crossing turned
    into a ``pt`` 6000 times MAD-X's)."""
    return beta0 * beta0 * a * d * rpp * (1.0 + rpp) / (1.0 + br)


def drift_step(x, px, y, py, z, d, p):
    """Expanded drift, solved exactly: ``p = (l, beta0, 1/(beta0 gamma0)^2)``;
    ``x += l px/P``, ``z += l (1 - beta0/beta) - l (x'^2 + y'^2)/2``,
    ``beta0/beta = beta0 sqrt(1 + 1/(beta0 gamma0 P)^2)``."""
    length = p[0]
    rpp = 1.0 / (1.0 + d)
    xp = px * rpp
    yp = py * rpp
    br = p[1] * np.sqrt(1.0 + p[2] * rpp * rpp)
    return (x + length * xp, px, y + length * yp, py,
            z + length * (path_slip(d, rpp, br, p[1], p[2]) - (xp * xp + yp * yp) * 0.5), d)


def body_step(x, px, y, py, z, d, p):
    """Sector body of the expanded Hamiltonian, linear in ``x, y`` and exact in
    ``delta`` (:func:`madcrab.elements._core.thick_linear_transfer` is the model):
    ``p = (l, h, k0, k1, beta0, 1/(beta0 gamma0)^2, kx, mode_x, sqrt|kx|, ky, mode_y,
    sqrt|ky|, dipole)`` with ``kx = h k0 + k1``, ``ky = -k1``: each plane's
    :func:`plane_functions` at the particle's ``delta``, then :func:`body_transfer`."""
    rpp = 1.0 / (1.0 + d)
    return body_transfer(x, px, y, py, z, d, p,
                         plane_functions(p[6], p[7], p[8], p[0], rpp),
                         plane_functions(p[9], p[10], p[11], p[0], rpp))


def body_transfer(x, px, y, py, z, d, p, fpx, fpy):
    """The body of :func:`body_step` given the planes' :func:`plane_functions`
    ``fpx``, ``fpy`` at the particle's ``delta`` (a compiled program computes them
    once per particle for every body of the same strength and length, until a kick
    changes ``delta``)."""
    length, h, k0 = p[0], p[1], p[2]
    pp = 1.0 + d
    rpp = 1.0 / pp
    kx, cx, sx, dx, fx, isx = fpx
    ky, cy, sy, isy = fpy[0], fpy[1], fpy[2], fpy[5]
    xp0 = px * rpp
    yp0 = py * rpp
    x1 = cx * x + sx * xp0
    xp1 = cx * xp0 - kx * sx * x
    y1 = cy * y + sy * yp0
    yp1 = cy * yp0 - ky * sy * y
    bx = -kx * x
    by = -ky * y
    int_x = 0.0
    if p[12] != 0.0:
        b = h - k0 * rpp
        x1 = x1 + b * dx
        xp1 = xp1 + b * sx
        int_x = sx * x + dx * xp0 + b * fx
        bx = bx + b
    int_p2 = (xp0 * xp0 * (length - kx * isx) + xp0 * bx * sx * sx + bx * bx * isx
              + yp0 * yp0 * (length - ky * isy) + yp0 * by * sy * sy + by * by * isy)
    br = p[4] * np.sqrt(1.0 + p[5] * rpp * rpp)
    dz = length * path_slip(d, rpp, br, p[4], p[5]) - 0.5 * int_p2
    if p[12] != 0.0:
        dz = dz - h * int_x
    return x1, xp1 * pp, y1, yp1 * pp, z + dz, d


def rotate_step(x, px, y, py, z, d, p):
    """Rotation of the transverse frame, ``p = (cos a, sin a)``: ``x' = x cos + y sin``,
    ``y' = -x sin + y cos`` (MAD-X's SROTATION; a tilted element is
    ``R(-tilt) M R(tilt)``)."""
    c, s = p[0], p[1]
    return c * x + s * y, c * px + s * py, -s * x + c * y, -s * px + c * py, z, d


def edge_step(x, px, y, py, z, d, p):
    """Thin linear dipole edge, ``p = (h tan e, h tan psi)``: ``px += h tan(e) x``,
    ``py -= h tan(psi) y``."""
    return x, px + p[0] * x, y, py - p[1] * y, z, d


def mkick_step(x, px, y, py, z, d, p):
    """Thin kick of one multipole order ``n = p[0]``, complex integrated strength
    ``p[1] + i p[2]`` (including ``1/n!``): ``Delta px - i Delta py = -kl (x + iy)^n``."""
    n = int(p[0])
    if n == 2:   # (x + iy)^2, no loop
        wr = x * x - y * y
        wi = 2.0 * x * y
    else:
        wr = x
        wi = y
        for _ in range(n - 1):
            wr, wi = wr * x - wi * y, wr * y + wi * x
    re, im = p[1], p[2]
    return x, px - (re * wr - im * wi), y, py + (re * wi + im * wr), z, d


def multipole_step(x, px, y, py, z, d, p):
    """Thin MULTIPOLE (:class:`madcrab.elements.magnets.Multipole`):
    ``p = (nmax, b0, a0, b0^2/lrad, a0^2/lrad, Re c1, Im c1, ..., Re c_{nmax-1}, ...)``;
    ``Delta px - i Delta py = -sum_{k>=1} c_k w^k / k!`` (Horner's rule in
    ``w = x + iy``), plus the dipole terms ``b0 delta``, ``-b0 x`` in ``z`` and the weak
    focusing ``b0^2/lrad``."""
    nmax = int(p[0])
    b0, a0 = p[1], p[2]
    if nmax > 1:
        if nmax == 2:   # f = c1 w
            fr = p[5] * x - p[6] * y
            fi = p[5] * y + p[6] * x
        else:
            fr = p[5 + 2 * (nmax - 2)]
            fi = p[6 + 2 * (nmax - 2)]
            for k in range(nmax - 2, 0, -1):
                tr = (fr * x - fi * y) / (k + 1)
                ti = (fr * y + fi * x) / (k + 1)
                fr = tr + p[5 + 2 * (k - 1)]
                fi = ti + p[6 + 2 * (k - 1)]
            fr, fi = fr * x - fi * y, fr * y + fi * x
        px = px - fr
        py = py + fi
    if b0 != 0.0:
        px = px + (b0 * d - p[3] * x)
        z = z - b0 * x
    if a0 != 0.0:
        py = py + (-a0 * d - p[4] * y)
        z = z + a0 * y
    return x, px, y, py, z, d


def rfkick_step(x, px, y, py, z, d, p):
    """RF cavity energy kick, ``p = (a, phase, k)``: ``delta += a sin(phase - k z)``."""
    return x, px, y, py, z, d + p[0] * np.sin(p[1] - p[2] * z)


def crabkick_step(x, px, y, py, z, d, p):
    """Crab kick of paper Eq. pxpz, ``p = (lambda, k_c, phi_c, V/(p0 c), linear, cos phi_c,
    sin phi_c)``: ``Delta px = -(V/p0c) sin(k_c z + phi_c)``, ``Delta delta = -lambda
    cos(k_c z + phi_c) x``; ``linear != 0``: linearised about ``z = x = 0``."""
    lam, k, a = p[0], p[1], p[3]
    if p[4] != 0.0:
        return x, px - a * (p[6] + p[5] * k * z), y, py, z, d - lam * p[5] * x
    ph = k * z + p[2]
    return x, px - a * np.sin(ph), y, py, z, d - lam * np.cos(ph) * x


def matrix_step(x, px, y, py, z, d, p):
    """Linear map, ``p`` the 36 entries of a 6x6 matrix (row major); an affine one when
    ``p`` goes on with 6 offsets (a misaligned element's frame changes; a program's
    zero padding of the shorter rows adds nothing)."""
    v = (x, px, y, py, z, d)
    o0 = p[0] * v[0] + p[1] * v[1] + p[2] * v[2] + p[3] * v[3] + p[4] * v[4] + p[5] * v[5]
    o1 = p[6] * v[0] + p[7] * v[1] + p[8] * v[2] + p[9] * v[3] + p[10] * v[4] + p[11] * v[5]
    o2 = (p[12] * v[0] + p[13] * v[1] + p[14] * v[2] + p[15] * v[3] + p[16] * v[4]
          + p[17] * v[5])
    o3 = (p[18] * v[0] + p[19] * v[1] + p[20] * v[2] + p[21] * v[3] + p[22] * v[4]
          + p[23] * v[5])
    o4 = (p[24] * v[0] + p[25] * v[1] + p[26] * v[2] + p[27] * v[3] + p[28] * v[4]
          + p[29] * v[5])
    o5 = (p[30] * v[0] + p[31] * v[1] + p[32] * v[2] + p[33] * v[3] + p[34] * v[4]
          + p[35] * v[5])
    if p.shape[0] >= 42:
        return o0 + p[36], o1 + p[37], o2 + p[38], o3 + p[39], o4 + p[40], o5 + p[41]
    return o0, o1, o2, o3, o4, o5


def to_probe(x, px, y, py, z, d, beta0, probe):
    """madcrab's coordinates in MAD-X's ``(x, px, y, py, t, pt)`` of the probe particle
    at ``delta = probe`` (MAD-X's TWISS at ``deltap``), to first order: ``(x, px / P, y,
    py / P, z / beta0, beta0 (delta - probe) / P)``, ``P = 1 + probe``. At ``probe = 0``
    the canonical ones (:func:`~madcrab.elements._core.madx_scales`); at the orbit's own
    ``delta`` (a 4-D orbit at fixed momentum) ``pt = 0``."""
    q = 1.0 + probe
    return x, px / q, y, py / q, z / beta0, beta0 * (d - probe) / q


def from_probe(x, px, y, py, t, pt, beta0, probe):
    """The inverse of :func:`to_probe`: ``(x, P px, y, P py, beta0 t, probe + P pt /
    beta0)``."""
    q = 1.0 + probe
    return x, px * q, y, py * q, t * beta0, probe + q * pt / beta0


def madx_affine_step(x, px, y, py, z, d, p, probe):
    """MAD-X's affine map ``X -> k + R X`` applied in MAD-X's coordinates of the probe
    at ``delta = probe`` (:func:`to_probe`, :func:`from_probe`): ``p`` the 36 entries of
    ``R`` (row major), the 6 of ``k`` and ``beta0`` (43 values). The orbit of MAD-X's
    TWISS through its affine maps (a misaligned element's frame changes ``tmali1``,
    ``tmali2``; MATRIX; XROTATION ...) at the orbit's ``delta`` (4-D, ``probe = d``);
    ``probe = 0``: on the canonical momenta (tracking, a 6-D orbit)."""
    b = p[42]
    t = to_probe(x, px, y, py, z, d, b, probe)
    o = matrix_step(t[0], t[1], t[2], t[3], t[4], t[5], p)
    return from_probe(o[0], o[1], o[2], o[3], o[4], o[5], b, probe)


def kick_step(x, px, y, py, z, d, p):
    """Orbit-corrector kick, ``p = (Delta px, Delta py)``."""
    return x, px + p[0], y, py + p[1], z, d


def sextupole_orbit_step(x, px, y, py, z, d, p):
    """MAD-X TWISS's orbit through a thick sextupole (``sxbody``, then ``tmtrak``,
    twiss.f90): the expanded drift (``p[0:3]`` as :func:`drift_step`) plus the body's
    second-order terms contracted with the entrance orbit, ``z -> R z + T z z``. In
    ``w = x + iy``, ``q = px + i py`` and ``s1..s4 = (k2 l / 2) (1, l'/2, l'^2/6,
    l'^3/24)`` with ``l' = l / (1 + delta)`` and the complex integrated strength
    ``k2 l`` (``p[3] + i p[4]``, the tilted and skew strength included):
    ``(x - iy) += -((s2 w + s3 q) w + (s3 w + 2 s4 q) q)``,
    ``(px - i py) += -((s1 w + s2 q) w + (s2 w + 2 s3 q) q)``, all at the entrance."""
    el = p[0] / (1.0 + d)
    s1r, s1i = p[3] / 2, p[4] / 2
    s2r, s2i = s1r * el / 2, s1i * el / 2
    s3r, s3i = s2r * el / 3, s2i * el / 3
    s4r, s4i = s3r * el / 4, s3i * el / 4
    # a = s2 w + s3 q, b = s3 w + 2 s4 q, c = s1 w + s2 q, e = s2 w + 2 s3 q
    ar = s2r * x - s2i * y + s3r * px - s3i * py
    ai = s2r * y + s2i * x + s3r * py + s3i * px
    br = s3r * x - s3i * y + 2.0 * (s4r * px - s4i * py)
    bi = s3r * y + s3i * x + 2.0 * (s4r * py + s4i * px)
    cr = s1r * x - s1i * y + s2r * px - s2i * py
    ci = s1r * y + s1i * x + s2r * py + s2i * px
    er = s2r * x - s2i * y + 2.0 * (s3r * px - s3i * py)
    ei = s2r * y + s2i * x + 2.0 * (s3r * py + s3i * px)
    # dq = -(a w + b q), dp = -(c w + e q)
    dqr = -((ar * x - ai * y) + (br * px - bi * py))
    dqi = -((ar * y + ai * x) + (br * py + bi * px))
    dpr = -((cr * x - ci * y) + (er * px - ei * py))
    dpi = -((cr * y + ci * x) + (er * py + ei * px))
    x1, px1, y1, py1, z1, d1 = drift_step(x, px, y, py, z, d, p)
    return x1 + dqr, px1 + dpr, y1 - dqi, py1 - dpi, z1, d1


def separator_functions(k, length, closed):
    """``C = cosh(k l)``, ``S = sinh(k l)/k`` and ``D = (C - 1)/k^2`` of MAD-X's
    electrostatic separator (tmsep) of strength ``k = E q / (p c)`` [1/m] and length
    ``l``: the closed forms where ``closed`` (a flag, chosen once per element from its
    strength on momentum: ``|k0 l| > 0.05``), else their series. Below ``|k l| ~ 0.05``
    ``(C - 1)/k^2`` loses digits (MAD-X switches at 1e-4, where it has lost ~8); where
    the two meet they agree to ~1e-13."""
    kl = k * length
    if closed > 0.5:
        c = np.cosh(kl)
        return c, np.sinh(kl) / k, (c - 1.0) / (k * k)
    u = kl * kl
    return (1.0 + u / 2 * (1 + u / 12 * (1 + u / 30 * (1 + u / 56))),
            length * (1.0 + u / 6 * (1 + u / 20 * (1 + u / 42 * (1 + u / 72)))),
            length * length / 2 * (1.0 + u / 12 * (1 + u / 30 * (1 + u / 56 * (1 + u / 90)))))


def separator_step(x, px, y, py, z, d, p):
    """MAD-X's ELSEPARATOR (``tmsep``) in the frame of its field (vertical; a tilted
    one between :data:`ROTATE` operations) at the particle's own ``delta``: ``p = (l,
    k0, beta0, 1/(beta0 gamma0)^2, r56, closed)`` with ``k0 = E q / (p0 c)`` [1/m],
    ``r56`` the field's own ``z``-``delta`` term at ``delta = 0`` [m] and ``closed`` the
    branch of :func:`separator_functions`.

    With ``k = k0/P``, ``kl = k l``, ``C, S, D`` of :func:`separator_functions` and the
    particle's ``beta``: ``x += l x'``, ``y -> D k/beta + (C - kl k S/beta^2) y + S y'``,
    ``y' -> S k/beta + (k S - kl C/beta^2) k y + C y'`` (in ``y' = py/P``), ``z +=
    -beta0 ((k S - kl C/beta^2) y + D k y') + l (1 - beta0/beta) + r56 delta``: the
    affine map of tmsep at that ``delta`` about the off-momentum orbit, whose exit is a
    drift's path-length slip plus the field's term to first order."""
    el = p[0]
    pp = 1.0 + d
    rpp = 1.0 / pp
    br = p[2] * np.sqrt(1.0 + p[3] * rpp * rpp)     # beta0 / beta
    ib = br / p[2]                                  # 1 / beta
    k = p[1] * rpp
    kl = k * el
    c, sy, dy = separator_functions(k, el, p[5])
    sh = sy * k
    g = sh - kl * c * ib * ib
    yp = py * rpp
    return (x + el * px * rpp, px,
            dy * k * ib + (c - kl * sh * ib * ib) * y + sy * yp,
            (sy * k * ib + g * k * y + c * yp) * pp,
            z - p[2] * (g * y + dy * k * yp) + el * path_slip(d, rpp, br, p[2], p[3])
            + p[4] * d, d)


#: operations that change ``delta`` (after them a program recomputes what depends on it)
CHANGES_DELTA = frozenset({RFKICK, CRABKICK, MATRIX})
#: the step of each operation code
STEPS = (drift_step, body_step, rotate_step, edge_step, mkick_step, multipole_step,
         rfkick_step, crabkick_step, matrix_step, kick_step, sextupole_orbit_step,
         separator_step)
#: helpers the steps and the orbit engine call (compiled first by
#: :mod:`madcrab.tracking._jit`)
HELPERS = (path_slip, focus_series, plane_functions, body_transfer, separator_functions,
           to_probe, from_probe, madx_affine_step)


class OpsKernel:
    """A kernel ``coords (6, n) -> None`` (in place) made of operations ``(code, p)``:
    the steps of :data:`STEPS` applied in order on the coordinate arrays. ``ops`` is
    what a tracker compiles (:mod:`madcrab.tracking._jit`)."""

    def __init__(self, ops):
        self.ops = [(int(c), np.asarray(p, dtype=np.float64)) for c, p in ops]

    def __call__(self, coords) -> None:
        rows = tuple(coords[i] for i in range(6))
        for code, p in self.ops:
            out = STEPS[code](*rows, p)
            for i in range(6):
                if out[i] is not rows[i]:
                    coords[i] = out[i]

    def __add__(self, other: OpsKernel) -> OpsKernel:
        return OpsKernel(self.ops + other.ops)

    def __repr__(self) -> str:
        return f"OpsKernel({[STEPS[c].__name__ for c, _ in self.ops]})"


def ops_kernel(*ops) -> OpsKernel:
    """An :class:`OpsKernel` of the operations ``(code, p)``, in order."""
    return OpsKernel(ops)


def body_parameters(length: float, h: float, k0: float, k1: float, beam) -> list[float]:
    """The parameter vector of :func:`body_step`: each plane's branch (series for
    ``|kn l^2| < 5e-3``, i.e. ``|k l^2| < 1e-2`` for ``|delta| < 0.5``; trigonometric;
    hyperbolic) is chosen once from its strength ``kn``."""
    p = [length, h, k0, k1, beam.beta, 1.0 / (beam.beta * beam.gamma) ** 2]
    for kn in (h * k0 + k1, -k1):
        if abs(kn) * length * length < 5e-3:
            mode = 0.0
        else:
            mode = 1.0 if kn > 0 else 2.0
        p += [kn, mode, float(np.sqrt(abs(kn)))]
    p.append(1.0 if (h != 0.0 or k0 != 0.0) else 0.0)
    return p


def rotation_op(angle: float):
    """The :data:`ROTATE` operation of a frame rotation by ``angle`` [rad]."""
    return (ROTATE, (math.cos(angle), math.sin(angle)))
