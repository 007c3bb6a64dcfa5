"""Second-order (TRANSPORT ``T``) terms of MAD-X's bends, used for the feed-down of a
non-zero transverse orbit into the linear map, exactly as MAD-X's TWISS does it
(``RE + 2 TE . orbit``, tmtrak): ports of tmsect's and tmfrng's second-order terms,
vectorised over elements. Arrays are in MAD-X's ``(x, px, y, py, t, pt)``.
"""

from __future__ import annotations

import numpy as np

from ._core import focus_functions


def _symm(te: np.ndarray) -> np.ndarray:
    """MAD-X's tmsymm: ``t[i, j, k] = t[i, k, j]`` for ``j > k``."""
    iu = np.triu_indices(6, 1)
    te[:, :, iu[1], iu[0]] = te[:, :, iu[0], iu[1]]
    return te


def _gh(k, el):
    """tmsect's ``gx``, ``hx`` (integrals of the dispersion functions)."""
    u = k * el * el
    small = np.abs(u) < 1e-2
    c, s, _, _ = focus_functions(k, el)
    with np.errstate(all="ignore"):
        g_b = (3 * el - s * (4 - c)) / (2 * k * k)
        h_b = (15 * el - s * (22 - 9 * c + 2 * c * c)) / (6 * k**3)
    g_s = (1 / 20 - u * (5 / 840 - u * 21 / 60480)) * el**5
    h_s = (1 / 56 - u * (14 / 4032 - u * 147 / 443520)) * el**7
    return np.where(small, g_s, g_b), np.where(small, h_s, h_b)


def sector_te(el, h, sk1, sk2, beta: float, gamma: float, return_coeffs: bool = False):
    """tmsect's second-order terms ``(n, 6, 6, 6)`` (MAD-X coordinates); with
    ``return_coeffs`` its ``t116 ... t446`` coefficients instead."""
    n = np.size(el)
    el, h, sk1, sk2 = (np.broadcast_to(np.asarray(v, dtype=float), (n,)) for v in
                       (el, h, sk1, sk2))
    bi = 1.0 / beta
    bi2 = bi * bi
    bi2gi2 = 1.0 / (beta * gamma) ** 2
    xksq = h * h + sk1
    cx, sx, dx, fx = focus_functions(xksq, el)
    gx, hx = _gh(xksq, el)
    yksq = -sk1
    cy, sy, _, _ = focus_functions(yksq, el)
    xs6 = (sk2 + 2 * h * sk1) / 6
    ys2 = (sk2 + h * sk1) / 2
    h2 = h / 2
    t116 = xs6 * (3 * sx * fx - dx**2) - h * sx**2
    t126 = xs6 * (sx * dx**2 - 2 * cx * gx) - h * sx * dx
    t166 = xs6 * (dx**3 - 2 * sx * gx) - h2 * dx**2
    t216 = xs6 * (3 * cx * fx + sx * dx)
    t226 = xs6 * (3 * sx * fx + dx**2)
    t266 = xs6 * (sx * dx**2 - 2 * cx * gx)
    t516 = h * xs6 * (3 * dx * fx - 4 * gx) + (sk1 / 2) * (fx + sx * dx)
    t526 = h * xs6 * (dx**3 - 2 * sx * gx) + (sk1 / 2) * dx**2
    t566 = h * xs6 * (3 * hx - 2 * dx * gx) + (sk1 / 2) * gx - fx
    t1 = (sk1 / 2) * (dx**2 - sx * fx) - dx
    t2 = (sk1 / 2) * (el * dx - fx)
    t5 = fx - sk1 * (gx - fx * dx / 2)
    te = np.zeros((n, 6, 6, 6))
    coeffs = {"t116": t116, "t126": t126, "t216": t216, "t226": t226, "t166": t166,
              "t266": t266, "t516": t516, "t526": t526, "t566": t566, "t1": t1, "t2": t2,
              "t5": t5, "sx": sx, "dx": dx, "fx": fx}

    def s(i, j, k, v):
        te[:, i - 1, j - 1, k - 1] = v
    s(1, 1, 1, -xs6 * (sx**2 + dx) - h2 * xksq * sx**2)
    s(1, 1, 2, (-xs6 * dx + h2 * cx) * sx)
    s(1, 2, 2, (-xs6 * dx + h2 * cx) * dx)
    s(1, 1, 6, (-h2 * t116 + (sk1 / 4) * el * sx) * bi)
    s(1, 2, 6, (-h2 * t126 + (sk1 / 4) * (el * dx - fx) - sx / 2) * bi)
    s(1, 6, 6, (-h**2 * t166 + h * t1) * bi2 - h2 * dx * bi2gi2)
    s(2, 1, 1, -xs6 * (1 + 2 * cx) * sx)
    s(2, 1, 2, -xs6 * (1 + 2 * cx) * dx)
    s(2, 2, 2, -(2 * xs6 * dx + h2) * sx)
    s(2, 1, 6, (-h2 * t216 - (sk1 / 4) * (sx - el * cx)) * bi)
    s(2, 2, 6, (-h2 * t226 + (sk1 / 4) * el * sx) * bi)
    s(2, 6, 6, (-h**2 * t266 + h * t2) * bi2 - h2 * sx * bi2gi2)
    s(5, 1, 1, (h2 * xs6 * (sx * dx + 3 * fx) - (sk1 / 4) * (el - cx * sx)) * bi)
    s(5, 1, 2, (h2 * xs6 * dx**2 + (sk1 / 4) * sx**2) * bi)
    s(5, 2, 2, (h * xs6 * gx - sk1 * (fx - sx * dx) / 4 - sx / 2) * bi)
    s(5, 1, 6, h2 * ((t516 - sk1 * (el * dx - fx) / 2) * bi2 + sx * bi2gi2))
    s(5, 2, 6, h2 * ((t526 - sk1 * (dx**2 - sx * fx) / 2) * bi2 + dx * bi2gi2))
    s(5, 6, 6, (h**2 * (t566 + t5) * bi2 + 1.5 * (h**2 * fx - el) * bi2gi2) * bi)
    # mixed terms
    y2ksq = 4 * yksq
    cyy, syy, dyy, fyy = focus_functions(y2ksq, el)
    y2klsq = y2ksq * el**2
    xklsq = xksq * el**2
    with np.errstate(all="ignore"):
        y1 = xklsq + y2klsq
        y2 = xklsq**2 + xklsq * y2klsq + y2klsq**2
        zc_s = (1 - (y1 - y2 / 30) / 12) * el**2 / 2
        zs_s = (1 - (y1 - y2 / 42) / 20) * el**3 / 6
        zd_s = (1 - (y1 - y2 / 56) / 30) * el**4 / 24
        zf_s = (1 - (y1 - y2 / 72) / 42) * el**5 / 120
        dd = xksq - y2ksq
        zc_a, zs_a = (cyy - cx) / dd, (syy - sx) / dd
        zd_a, zf_a = (dyy - dx) / dd, (fyy - fx) / dd
        xk, yk = np.sqrt(np.abs(xksq)), np.sqrt(np.abs(yksq))
        cp, sp, dp_, fp = focus_functions((xk / 2 + yk) ** 2, el)
        cm, sm, dm, fm = focus_functions((xk / 2 - yk) ** 2, el)
        zc_b = sp * sm / 2
        zs_b = (sp * cm - cp * sm) / (4 * xk * yk)
        zd_b = np.where(xksq > y2ksq, (dyy - zc_b) / xksq, (dx - zc_b) / y2ksq)
        zf_b = np.where(xksq > y2ksq, (fyy - zs_b) / xksq, (fx - zs_b) / y2ksq)
    small = np.maximum(np.abs(y2klsq), np.abs(xklsq)) <= 1e-2
    branch_a = (xksq <= 0) | (yksq <= 0)
    zc = np.where(small, zc_s, np.where(branch_a, zc_a, zc_b))
    zs = np.where(small, zs_s, np.where(branch_a, zs_a, zs_b))
    zd = np.where(small, zd_s, np.where(branch_a, zd_a, zd_b))
    zf = np.where(small, zf_s, np.where(branch_a, zf_a, zf_b))
    t336 = sk2 * (cy * zd - 2 * sk1 * sy * zf) + h * sk1 * fx * sy
    t346 = sk2 * (sy * zd - 2 * cy * zf) + h * fx * cy
    t436 = 2 * ys2 * fx * cy - sk2 * sk1 * (sy * zd - 2 * cy * zf)
    t446 = 2 * ys2 * fx * sy - sk2 * (cy * zd - 2 * sk1 * sy * zf)
    s(1, 3, 3, sk2 * sk1 * zd + ys2 * dx)
    s(1, 3, 4, sk2 * zs / 2)
    s(1, 4, 4, sk2 * zd - h2 * dx)
    s(2, 3, 3, sk2 * sk1 * zs + ys2 * sx)
    s(2, 3, 4, sk2 * zc / 2)
    s(2, 4, 4, sk2 * zs - h2 * sx)
    s(3, 1, 3, sk2 * (cy * zc / 2 - sk1 * sy * zs) + h2 * sk1 * sx * sy)
    s(3, 1, 4, sk2 * (sy * zc / 2 - cy * zs) + h2 * sx * cy)
    s(3, 2, 3, sk2 * (cy * zs / 2 - sk1 * sy * zd) + h2 * sk1 * dx * sy)
    s(3, 2, 4, sk2 * (sy * zs / 2 - cy * zd) + h2 * dx * cy)
    s(3, 3, 6, (h2 * t336 - sk1 * el * sy / 4) * bi)
    s(3, 4, 6, (h2 * t346 - (sy + el * cy) / 4) * bi)
    s(4, 1, 3, sk2 * sk1 * (cy * zs - sy * zc / 2) + ys2 * sx * cy)
    s(4, 1, 4, sk2 * (sk1 * sy * zs - cy * zc / 2) + ys2 * sx * sy)
    s(4, 2, 3, sk2 * sk1 * (cy * zd - sy * zs / 2) + ys2 * dx * cy)
    s(4, 2, 4, sk2 * (sk1 * sy * zd - cy * zs / 2) + ys2 * dx * sy)
    s(4, 3, 6, (h2 * t436 + sk1 * (sy - el * cy) / 4) * bi)
    s(4, 4, 6, (h2 * t446 - sk1 * el * sy / 4) * bi)
    s(5, 3, 3, (-h * sk2 * sk1 * zf - h * ys2 * fx + sk1 * (el - cy * sy) / 4) * bi)
    s(5, 3, 4, (-h * sk2 * zd / 2 - sk1 * sy**2 / 4) * bi)
    s(5, 4, 4, (-h * sk2 * zf + h * h2 * fx - (el + sy * cy) / 4) * bi)
    coeffs.update({"t336": t336, "t346": t346, "t436": t436, "t446": t446})
    if return_coeffs:
        return coeffs
    return _symm(te)


def madx_offmomentum_transverse(el, h, k0, k1, k2, delta) -> np.ndarray:
    """Transverse 4x4 of MAD-X's off-momentum sector-bend body (TWISS, ``deltap``):
    tmsect with ``k1/(1+delta)`` and the first-order "effect of dipole error"
    ``dh = (k0 - h - h delta)/(1+delta)``, in MAD-X's ``x' = px/(1+delta)``."""
    p = 1.0 + np.asarray(delta, dtype=float)
    sk1, sk2 = k1 / p, k2 / p
    dh = (k0 - h - h * (p - 1.0)) / p
    xksq = h * h + sk1
    cx, sx, _, _ = focus_functions(xksq, el)
    cy, sy, _, _ = focus_functions(-sk1, el)
    t = sector_te(el, h, sk1, sk2, 1.0, 1.0, return_coeffs=True)
    n = np.size(el)
    r = np.zeros((n, 4, 4))
    r[:, 0, 0] = cx + dh * t["t116"]
    r[:, 0, 1] = sx + dh * t["t126"]
    r[:, 1, 0] = -xksq * sx + dh * (t["t216"] - h * sx)
    r[:, 1, 1] = cx + dh * t["t226"]
    r[:, 2, 2] = cy - dh * t["t336"]
    r[:, 2, 3] = sy - dh * t["t346"]
    r[:, 3, 2] = sk1 * sy - dh * t["t436"]
    r[:, 3, 3] = cy - dh * t["t446"]
    return r


def madx_body_kick(el, h, k0, k1, k2, delta) -> np.ndarray:
    """The transverse zero-order orbit ``(n, 4)`` of MAD-X's sector-bend body at
    ``deltap = delta`` (tmsect's ``ek``: ``-dh D - dh^2 t166``, ``-dh S - dh^2 t266``,
    ``dh = (k0 - h - h delta) / (1 + delta)``), in its ``x' = px/(1+delta)``: what
    tmcat1 feeds into the exit fringe's second-order terms."""
    p = 1.0 + np.asarray(delta, dtype=float)
    dh = (k0 - h - h * (p - 1.0)) / p
    t = sector_te(el, h, k1 / p, k2 / p, 1.0, 1.0, return_coeffs=True)
    ea = np.zeros((np.size(el), 4))
    ea[:, 0] = -dh * t["dx"] - dh**2 * t["t166"]
    ea[:, 1] = -dh * t["sx"] - dh**2 * t["t266"]
    return ea


def madx_offmomentum_body(el, h, k0, k1, k2, delta, beta, gamma) -> np.ndarray:
    """MAD-X's whole first-order map ``(n, 6, 6)`` of the off-momentum sector-bend body
    (tmsect at ``deltap = delta``, MAD-X's coordinates of its probe: ``x' =
    px/(1+delta)``, ``(t, pt)`` with the probe's ``beta``, ``gamma``): the transverse
    4x4 of :func:`madx_offmomentum_transverse`, ``RE(1:2, 6) = (h D + dh (2 h t166 -
    t1), h S + dh (2 h t266 - t2)) / beta``, ``RE(5, 1:2) = -(h S + dh t516, h D + dh
    (t526 - D)) / beta`` and ``RE(5,6) = l / (beta gamma)^2 - h^2 F / beta^2 - dh h ((2
    t566 + t5) / beta^2 + F / (beta gamma)^2)``, with the first-order "effect of dipole
    error" ``dh = (k0 - h - h delta) / (1 + delta)`` (MAD-X composes its second-order
    terms with this map, tmcat1)."""
    p = 1.0 + np.asarray(delta, dtype=float)
    dh = (k0 - h - h * (p - 1.0)) / p
    t = sector_te(el, h, k1 / p, k2 / p, 1.0, 1.0, return_coeffs=True)
    bi = 1.0 / np.asarray(beta, dtype=float)
    bi2gi2 = 1.0 / (np.asarray(beta, dtype=float) * gamma) ** 2
    n = np.size(el)
    r = np.zeros((n, 6, 6))
    r[:, :4, :4] = madx_offmomentum_transverse(el, h, k0, k1, k2, delta)
    r[:, 4, 4] = r[:, 5, 5] = 1.0
    r[:, 0, 5] = (h * t["dx"] + dh * (2.0 * h * t["t166"] - t["t1"])) * bi
    r[:, 1, 5] = (h * t["sx"] + dh * (2.0 * h * t["t266"] - t["t2"])) * bi
    r[:, 4, 0] = -(h * t["sx"] + dh * t["t516"]) * bi
    r[:, 4, 1] = -(h * t["dx"] + dh * (t["t526"] - t["dx"])) * bi
    r[:, 4, 5] = (el * bi2gi2 - h * h * t["fx"] * bi * bi
                  - dh * h * ((2.0 * t["t566"] + t["t5"]) * bi * bi + t["fx"] * bi2gi2))
    return r


def fringe_te(h, sk1, edge, he, sig: float) -> np.ndarray:
    """tmfrng's second-order terms ``(n, 6, 6, 6)`` (``sig`` +1 entrance, -1 exit)."""
    n = np.size(h)
    h, sk1, edge, he = (np.broadcast_to(np.asarray(v, dtype=float), (n,)) for v in
                        (h, sk1, edge, he))
    tn = np.tan(edge)
    sc = 1.0 / np.cos(edge)
    hh = sig * h / 2
    te = np.zeros((n, 6, 6, 6))
    t111 = -hh * tn**2
    t133 = hh * sc**2
    t211 = (h / 2) * he * sc**3 + sk1 * tn
    t233 = hh * h * tn**3 - t211
    t413 = -t211
    if sig > 0:
        t233 = t233 + (h * sc) ** 2 * tn / 2
    else:
        t211 = t211 - (h * tn) ** 2 * tn / 2
        t413 = t413 + (h * sc) ** 2 * tn / 2
    te[:, 0, 0, 0] = t111
    te[:, 0, 2, 2] = t133
    te[:, 1, 0, 0] = t211
    te[:, 1, 0, 1] = -t111
    te[:, 1, 2, 2] = t233
    te[:, 1, 2, 3] = t111
    te[:, 2, 0, 2] = -t111
    te[:, 3, 0, 2] = t413
    te[:, 3, 0, 3] = t111
    te[:, 3, 1, 2] = -t133
    return _symm(te)


def _left(r, te):
    """``R[i,a] T[a,j,k]`` for batches ``(n, 6, 6)``, ``(n, 6, 6, 6)`` (one matmul)."""
    n = te.shape[0]
    return (r @ te.reshape(n, 6, 36)).reshape(n, 6, 6, 6)


def _right(te, r):
    """``T[i,b,c] R[b,j] R[c,k]`` (two batched matmuls; plain einsum over the four
    indices was 80% of a LHC twiss)."""
    u = te @ r[:, None]                              # T[i,b,c] R[c,k]
    return np.swapaxes(r, -1, -2)[:, None] @ u       # R[b,j] U[i,b,k]


def compose2(ra, ta, rb, tb):
    """Second-order concatenation (b after a, no zero-order terms; MAD-X's tmcat):
    ``T = Rb Ta + Tb(Ra, Ra)``; returns ``(Rb Ra, T)``."""
    return rb @ ra, _left(rb, ta) + _right(tb, ra)


def rotate_te(te, rin, rout):
    """``T'[i,j,k] = Rout[i,a] T[a,b,c] Rin[b,j] Rin[c,k]``."""
    return _left(rout, _right(te, rin))
