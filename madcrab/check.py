"""Tolerance checks of a local crab-crossing IR: :func:`check_ir` -> :class:`IRReport`.

Every number of the report is computed from the lattice (its element maps), not typed
in: the optics at the IP and at the crab cavities, the momentum dispersion at the crab
cavities with the crab cavities off, the ``r56`` of the two IR halves, the crab strengths,
the crab dispersion at the IP, the leakage of the crab bump (``k_eta``, ``k_zeta``) and
the closed-orbit crab and momentum dispersion. The paper's criteria
(:mod:`madcrab.criteria`) are then evaluated on those numbers.

Conventions (paper Sec. applications without beam-beam): "b" is before the IP (CCB -> IP),
"a" after it (IP -> CCA). ``theta_c`` is the HALF crossing angle [rad]. Crab cavities are
taken as thin: the optics at CCB is taken at its entrance, at CCA at its exit (for a
thick cavity this is an approximation of its centre).

Frames. The paper's one-turn maps ``R_t2``, ``R_t3`` are taken at the IP with the crab
kicks folded into it: ``R_t = R_b M_CCB R_b^-1`` where ``M_CCB`` is the one-turn map
(crab cavities on) just upstream of CCB and ``R_b`` the map CCB -> IP with the crab
cavities off. Its closed-orbit ``zeta``, ``eta`` (the report's ``zeta_co_x``,
``eta_co_x``) are the leakage outside the crab bump, seen with the IP optics; the crab
dispersion at the IP itself (``zeta_ip``) is the closed-orbit value of the real one-turn
map at the IP, which should be ``(-theta_c, 0, 0, 0)`` (Eq. headOnCollisionCondition).
"""

from __future__ import annotations

import copy
import json
import math
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np

from . import criteria as cr
from .errors import MadcrabError, MadxNameError, UnstableLatticeError
from .lattice import Lattice

__all__ = ["IRCheckError", "IRReport", "Quantity", "check_ir"]

#: keyword of the elements treated as crab cavities
CRAB_KEYWORD = "crabcavity"


class IRCheckError(MadcrabError):
    """The lattice is not a local crab-crossing IR madcrab can check: no IP, more than
    one candidate IP, no crab cavity on one side, crab cavities off. The message says
    what was looked for and what to pass instead."""


@dataclass
class Quantity:
    """One reported number (or vector, or name) with its unit and the paper equation (or
    method) it comes from."""

    value: object
    unit: str = ""
    equation: str = ""
    note: str = ""

    def __post_init__(self):
        self.value = _plain(self.value)

    def to_dict(self) -> dict:
        out = {"value": _plain(self.value), "unit": self.unit, "equation": self.equation}
        if self.note:
            out["note"] = self.note
        return out


def _plain(v: object) -> object:
    """JSON-friendly copy: numpy scalars and arrays to floats and lists."""
    if isinstance(v, np.ndarray):
        return [_plain(x) for x in v.tolist()]
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    if isinstance(v, dict):
        return {k: _plain(x) for k, x in v.items()}
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return str(v)
    return v


class IRReport:
    """The result of :func:`check_ir`.

    Every reported quantity is an attribute of the same name as its JSON key, a
    :class:`Quantity` (``value``, ``unit``, ``equation``): e.g. ``report.k_eta.value``.
    ``criteria`` is a list of :class:`madcrab.criteria.Criterion`; ``passed`` is True
    when none of them FAILs (``N/A`` criteria, which cannot fail, do not count).
    ``notes`` says what was inferred or assumed.
    """

    def __init__(self, lattice_name: str, quantities: dict[str, Quantity],
                 criteria: list[cr.Criterion], notes: list[str], phase_formula: str):
        self.lattice = lattice_name
        self.quantities = dict(quantities)
        self.criteria = list(criteria)
        self.notes = list(notes)
        #: the formula and every input of the allowed phase error, as text
        self.allowed_delta_psi_formula = phase_formula

    def __getattr__(self, name: str) -> Quantity:
        q = self.__dict__.get("quantities", {})
        if name in q:
            return q[name]
        raise AttributeError(f"IRReport has no quantity {name!r}")

    def __dir__(self):
        return sorted(set(super().__dir__()) | set(self.quantities))

    @property
    def passed(self) -> bool:
        """True when no criterion FAILs."""
        return all(c.passed for c in self.criteria)

    def criterion(self, name: str) -> cr.Criterion:
        """The criterion whose name or equation label contains ``name``."""
        for c in self.criteria:
            if name == c.name or name in c.name or name in c.equation:
                return c
        raise KeyError(f"no criterion {name!r}: {[c.name for c in self.criteria]}")

    def to_dict(self) -> dict:
        out = {"lattice": self.lattice, "passed": self.passed}
        out.update({k: q.to_dict() for k, q in self.quantities.items()})
        out["criteria"] = [_plain(c.to_dict()) for c in self.criteria]
        out["allowed_delta_psi_formula"] = self.allowed_delta_psi_formula
        out["notes"] = list(self.notes)
        return out

    def to_json(self, path: str | None = None, indent: int = 2) -> str:
        """The whole report as JSON (written to ``path`` too when given)."""
        text = json.dumps(self.to_dict(), indent=indent, allow_nan=False)
        if path is not None:
            with open(path, "w") as f:
                f.write(text + "\n")
        return text

    def __str__(self) -> str:
        lines = [f"madcrab check: {self.lattice}"]
        lines.append(f"{'quantity':<22} {'value':>34} {'unit':<6} equation")
        for k, q in self.quantities.items():
            lines.append(f"{k:<22} {_fmt(q.value):>34} {q.unit:<6} {q.equation}")
        lines.append("")
        lines.append(f"{'criterion':<46} {'value':>11} {'limit':>11} {'margin':>11} "
                     f"{'value/limit':>11} {'verdict':<7} equation   (margin = limit - value)")
        for c in self.criteria:
            ratio = "" if c.ratio is None else f"{c.ratio:.4g}"
            lines.append(f"{c.name:<46} {_fmt(c.value):>11} {_fmt(c.limit):>11} "
                         f"{_fmt(c.margin):>11} {ratio:>11} {c.verdict:<7} {c.equation}")
            if c.verdict == cr.NOT_APPLICABLE or c.note:
                lines.append(f"    ({c.note})")
        lines.append("")
        lines.append("allowed phase error:")
        lines.extend("  " + s for s in self.allowed_delta_psi_formula.splitlines())
        if self.notes:
            lines.append("")
            lines.append("notes:")
            lines.extend(f"  - {n}" for n in self.notes)
        lines.append("")
        lines.append("RESULT: " + ("PASS" if self.passed else "FAIL") + " ("
                     + ", ".join(f"{v} {sum(c.verdict == v for c in self.criteria)}"
                                 for v in (cr.PASS, cr.FAIL, cr.NOT_APPLICABLE)) + ")")
        return "\n".join(lines)

    def __repr__(self) -> str:
        return f"<IRReport {self.lattice!r}: {'PASS' if self.passed else 'FAIL'}>"


def _fmt(v: object) -> str:
    if isinstance(v, str):
        return v
    if isinstance(v, (list, tuple, np.ndarray)):
        return "[" + ", ".join(f"{float(x):.4g}" for x in v) + "]"
    if isinstance(v, bool) or v is None:
        return str(v)
    try:
        return f"{float(v):.6g}"
    except (TypeError, ValueError):
        return str(v)


# ---------------------------------------------------------------------- layout
def find_ip(lattice: Lattice, ip: str | None = None) -> int:
    """Index of the IP element.

    Default: the MARKER whose name starts with ``ip``, or else the only BEAMBEAM element
    (a marker and a BEAMBEAM element at the same ``s`` count as one IP).

    Raises
    ------
    MadxNameError
        ``ip`` given but not in the lattice.
    IRCheckError
        No candidate, or two or more (listed).
    """
    elements = lattice.elements
    if ip is not None:
        try:
            return lattice.index(ip)
        except KeyError:
            raise MadxNameError(f"IP element {ip!r} not found in sequence "
                                f"{lattice.name!r}") from None
    s = lattice.s
    markers = [i for i, e in enumerate(elements)
               if e.keyword == "marker" and e.name.lower().startswith("ip")]
    beambeam = [i for i, e in enumerate(elements) if e.keyword == "beambeam"]
    cands = list(markers)
    for i in beambeam:
        if not any(abs(s[i] - s[j]) < 1e-9 for j in markers):
            cands.append(i)
    if not cands:
        raise IRCheckError(
            f"no IP found in sequence {lattice.name!r}: looked for a MARKER named ip* or a "
            f"BEAMBEAM element; name the IP with ip=... (madcrab check --ip NAME)")
    if len(cands) > 1:
        listed = ", ".join(f"{elements[i].name} ({elements[i].keyword}, s = {s[i]:.6g} m)"
                           for i in cands)
        raise IRCheckError(f"{len(cands)} candidate IPs in sequence {lattice.name!r}: {listed};"
                           f" choose one with ip=... (madcrab check --ip NAME)")
    return cands[0]


def find_crab_cavities(lattice: Lattice, i_ip: int, crab_before: str | None = None,
                       crab_after: str | None = None) -> tuple[int, int]:
    """Indices of CCB and CCA: the nearest CRABCAVITY upstream and downstream of the IP
    (cyclically, the lattice being a ring), unless named."""
    elements = lattice.elements
    n = len(elements)

    def by_name(name: str, side: str) -> int:
        try:
            i = lattice.index(name)
        except KeyError:
            raise MadxNameError(f"crab cavity {name!r} ({side} the IP) not found in "
                                f"sequence {lattice.name!r}") from None
        if elements[i].keyword != CRAB_KEYWORD:
            raise IRCheckError(f"{name!r} is a {elements[i].keyword.upper()}, not a "
                               f"CRABCAVITY")
        return i

    def nearest(step: int, side: str) -> int:
        for k in range(1, n):
            i = (i_ip + step * k) % n
            if elements[i].keyword == CRAB_KEYWORD:
                return i
        raise IRCheckError(f"no CRABCAVITY {side} the IP {elements[i_ip].name!r} in sequence "
                           f"{lattice.name!r}; a local crab-crossing IR needs one on each side"
                           f" (name them with crab_before=..., crab_after=...)")

    i_b = by_name(crab_before, "before") if crab_before else nearest(-1, "before")
    i_a = by_name(crab_after, "after") if crab_after else nearest(+1, "after")
    if i_b == i_a:
        raise IRCheckError(f"only one CRABCAVITY ({elements[i_b].name!r}) found around the IP "
                           f"{elements[i_ip].name!r}: a local scheme needs one before and one "
                           f"after it (crab_before=..., crab_after=...)")
    return i_b, i_a


# ---------------------------------------------------------------------- maps
def _element_maps(lattice: Lattice) -> np.ndarray:
    from .optics.maps import transfer_maps
    return np.asarray(transfer_maps(lattice), dtype=float)


def _crab_off(element):
    """A copy of a crab cavity with zero voltage (the lattice is not touched)."""
    off = copy.copy(element)
    off.volt = 0.0
    if hasattr(off, "_mcache"):
        off._mcache = None
    return off


def crab_off_maps(lattice: Lattice, maps_on: np.ndarray) -> np.ndarray:
    """Element maps with every crab cavity switched off (VOLT = 0 on copies)."""
    out = maps_on.copy()
    for i, e in enumerate(lattice.elements):
        if e.keyword == CRAB_KEYWORD:
            out[i] = _crab_off(e).linear_map(lattice.beam)
    return out


def _section(maps: np.ndarray, p: int, q: int) -> np.ndarray:
    """Map from point ``p`` to point ``q`` going forward around the ring; point ``k`` is
    the entrance of element ``k`` (exit of element ``k - 1``)."""
    from .optics.maps import map_product
    n = len(maps)
    p, q = p % n, q % n
    idx = np.r_[p:q] if q >= p else np.r_[p:n, 0:q]
    return np.eye(6) if len(idx) == 0 else map_product(maps[idx])


def _one_turn(maps: np.ndarray, p: int) -> np.ndarray:
    from .optics.maps import map_product
    n = len(maps)
    p %= n
    return map_product(maps[np.r_[p:n, 0:p]])


def _closed(one_turn: np.ndarray, what: str):
    from .optics.dispersion import closed_orbit_dispersion
    try:
        return closed_orbit_dispersion(one_turn)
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
    from .optics.dispersion import decoupled_map
    return decoupled_map(r, co1.zeta, co1.eta, co2.zeta, co2.eta)


# ---------------------------------------------------------------------- stages
# check_ir runs these in order; each adds what it computes to one namespace ``v`` (the
# names are those of the report).
def _crab_strengths(v: SimpleNamespace, maps_on: np.ndarray, maps_off: np.ndarray) -> None:
    """``lambda_b``, ``lambda_a`` [1/m] from the crab cavities' maps: the linear kick
    ``Delta px = -lambda z`` (Eq. pxpz linearised; ``lambda cos phi_c`` of the full kick)."""
    v.lambda_b = -float(maps_on[v.i_b][1, 4] - maps_off[v.i_b][1, 4])
    v.lambda_a = -float(maps_on[v.i_a][1, 4] - maps_off[v.i_a][1, 4])
    off = [e.name for e, lam in ((v.ccb, v.lambda_b), (v.cca, v.lambda_a)) if lam == 0.0]
    if off:
        raise IRCheckError(
            f"crab cavit{'ies' if len(off) > 1 else 'y'} {', '.join(off)} "
            f"{'are' if len(off) > 1 else 'is'} off (no linear horizontal kick: VOLT = 0, a "
            f"LAG at the zero crossing of the cosine, or a TILT that crabs vertically; madcrab "
            f"checks horizontal crabbing): set VOLT/LAG so that they crab the beam, or name "
            f"the right ones with crab_before=/crab_after= (--crab-before/--crab-after)")


def _bare_optics(v: SimpleNamespace, maps_off: np.ndarray) -> None:
    """The paper's R_t1, R_b, R_a (crab cavities off): tunes, betas, phases, ``(d, d')``
    at the crab cavities, ``r56`` of both IR halves."""
    co_ip = _closed(_one_turn(maps_off, v.p_ip), "ring with the crab cavities off, at the IP")
    co_b = _closed(_one_turn(maps_off, v.p_b), "ring with the crab cavities off, at CCB")
    co_a = _closed(_one_turn(maps_off, v.p_a), "ring with the crab cavities off, at CCA")
    v.nu_x, v.nu_y, v.nu_z = (float(t) for t in co_ip.tunes)
    v.mu_x, v.mu_y, v.mu_z = (2 * math.pi * t for t in (v.nu_x, v.nu_y, v.nu_z))
    rbar_ip = _decoupled(_one_turn(maps_off, v.p_ip), co_ip, co_ip)
    v.beta_star, v.alfa_star = _twiss_2x2(rbar_ip[0:2, 0:2], v.mu_x)
    xy = max(np.abs(rbar_ip[0:2, 2:4]).max(), np.abs(rbar_ip[2:4, 0:2]).max())
    if xy > 1e-9 * max(1.0, np.abs(rbar_ip).max()):
        v.notes.append(f"the one-turn map couples x and y (max |R_xy| = {xy:.3g}): the "
                       f"horizontal optics is taken from its x block, as the paper's 4-D model")
    v.beta_star_y, _ = _twiss_2x2(rbar_ip[2:4, 2:4], v.mu_y)
    v.beta_z, _ = _twiss_2x2(rbar_ip[4:6, 4:6], v.mu_z)
    rbar_b = _decoupled(_one_turn(maps_off, v.p_b), co_b, co_b)
    v.beta_ccb, alfa_ccb = _twiss_2x2(rbar_b[0:2, 0:2], v.mu_x)
    v.beta_cca, _ = _twiss_2x2(_decoupled(_one_turn(maps_off, v.p_a), co_a, co_a)[0:2, 0:2],
                               v.mu_x)
    v.b_off = _section(maps_off, v.p_b, v.p_ip)
    v.a_off = _section(maps_off, v.p_ip, v.p_a)
    v.psi_b = _phase_advance(_decoupled(v.b_off, co_b, co_ip)[0:2, 0:2], v.beta_ccb, alfa_ccb)
    v.psi_a = _phase_advance(_decoupled(v.a_off, co_ip, co_a)[0:2, 0:2], v.beta_star,
                             v.alfa_star)
    for name, b in (("beta*", v.beta_star), ("beta at CCB", v.beta_ccb),
                    ("beta at CCA", v.beta_cca), ("longitudinal beta", v.beta_z)):
        if not (math.isfinite(b) and b > 0):
            raise UnstableLatticeError(
                f"ring with the crab cavities off: {name} = {b:.6g} m from the one-turn map "
                f"(tunes nu_x = {v.nu_x:.6g}, nu_y = {v.nu_y:.6g}, nu_z = {v.nu_z:.6g}): the "
                f"modes cannot be separated, probably degenerate tunes (nu_x = nu_z or "
                f"1 - nu_z); move the working point", plane="x-z", value=b)
    v.Lambda_b = math.sqrt(v.beta_ccb * v.beta_star)
    v.Lambda_a = math.sqrt(v.beta_cca * v.beta_star)
    v.d_ccb, v.dp_ccb = (float(x) for x in co_b.eta[:2])
    v.d_cca, v.dp_cca = (float(x) for x in co_a.eta[:2])
    v.eta_x_star_off = float(co_ip.eta[0])
    v.r56_b, v.r56_a = float(v.b_off[4, 5]), float(v.a_off[4, 5])


def _crossing_angle(v: SimpleNamespace, theta_c: float | None) -> None:
    """``theta_c`` given, or inferred as ``lambda Lambda sin Psi`` (Eq. CCstrength),
    the mean of the two sides."""
    v.theta_c_b = v.lambda_b * v.Lambda_b * math.sin(v.psi_b)
    v.theta_c_a = v.lambda_a * v.Lambda_a * math.sin(v.psi_a)
    v.inferred = theta_c is None
    if v.inferred:
        theta_c = 0.5 * (v.theta_c_b + v.theta_c_a)
        v.notes.append(f"theta_c not given: inferred from the crab strengths, lambda Lambda "
                       f"sin(Psi) per side (Eq. CCstrength): {v.theta_c_b:.6g} rad (CCB), "
                       f"{v.theta_c_a:.6g} rad (CCA), mean {theta_c:.6g} rad; the closure "
                       f"check can then only compare the two sides")
    v.theta_c = float(theta_c)
    v.theta = abs(v.theta_c)


def _crab_bump(v: SimpleNamespace, maps_on: np.ndarray) -> None:
    """``zeta_b, eta_b`` (CCB's bump at the IP), ``zeta_a, eta_a`` (CCA's, projected back),
    their sum (the leakage) and ``k_eta``, ``k_zeta``: the paper's
    ``(R_a^-1 C_a R_a)(R_b C_b R_b^-1)`` built from the lattice's maps with crabs on/off."""
    from .optics.dispersion import propagate_dispersion
    from .symplectic import symplectic_inverse
    b_on = _section(maps_on, v.p_b, v.p_ip)
    a_on = _section(maps_on, v.p_ip, v.p_a)
    zero = np.zeros(4)
    v.fold_b = b_on @ symplectic_inverse(v.b_off)  # R_b C_b R_b^-1
    fold_a = symplectic_inverse(v.a_off) @ a_on   # R_a^-1 C_a R_a
    v.zeta_b, v.eta_b = propagate_dispersion(v.fold_b, zero, zero)
    v.zeta_a, v.eta_a = propagate_dispersion(fold_a, zero, zero)
    v.leakage_zeta, v.leakage_eta = propagate_dispersion(fold_a @ v.fold_b, zero, zero)
    v.k_eta = float(v.leakage_eta[0])
    v.k_zeta = float(v.leakage_zeta[1])


def _stability_lhs(v: SimpleNamespace) -> None:
    """Left sides of Eq. stabilityCriterion and its crab-leakage form, with the lattice's
    longitudinal beta for ``sigma_z / sigma_delta``."""
    from .optics import crab_formulas as cf
    v.lhs_m = cf.stability_criterion_momentum_leakage(v.mu_x, v.mu_z, v.k_eta, v.beta_star,
                                                      v.beta_z, 1.0)
    v.lhs_c = cf.stability_criterion_crab_leakage(v.mu_x, v.mu_z, v.k_zeta, v.beta_star,
                                                  v.beta_z, 1.0)


def _closed_orbit_on(v: SimpleNamespace, maps_on: np.ndarray) -> None:
    """Crab cavities on: the closed-orbit zeta, eta at the IP, in the paper's R_t frame
    (exact), and the largest |zeta_x| outside the bump."""
    from .optics.dispersion import propagate_dispersion_along
    from .symplectic import symplectic_inverse
    try:
        co_ip = _closed(_one_turn(maps_on, v.p_ip), "ring with the crab cavities on, at the IP")
    except UnstableLatticeError as exc:
        raise UnstableLatticeError(
            f"{exc}. With the crab cavities off the ring is stable (nu_x = {v.nu_x:.6g}, nu_z ="
            f" {v.nu_z:.6g}); the leakage of the crab bump, k_eta = {v.k_eta:.6g} m, k_zeta = "
            f"{v.k_zeta:.6g} 1/m, couples x and z: paper Eq. stabilityCriterion gives "
            f"{v.lhs_m:.6g} (momentum leakage) and {v.lhs_c:.6g} (crab leakage), unstable when"
            f" < 0; move nu_x away from nu_z (or 1 - nu_z) or reduce the leakage",
            plane=exc.plane, value=exc.value) from exc
    v.zeta_ip, v.eta_ip = co_ip.zeta, co_ip.eta
    # the paper's R_t2 / R_t3: the one-turn map outside the bump, seen at the IP
    r_t = v.b_off @ _one_turn(maps_on, v.p_b) @ symplectic_inverse(v.b_off)
    co_t = _closed(r_t, "ring with the crab cavities on (outside the crab bump)")
    v.zeta_co_x, v.eta_co_x = float(co_t.zeta[0]), float(co_t.eta[0])
    # along the ring outside the bump, CCA exit -> CCB entrance
    n = len(maps_on)
    co_out = _closed(_one_turn(maps_on, v.p_a), "ring with the crab cavities on, at CCA")
    pa = v.p_a % n
    outside = np.r_[pa:n, 0:v.p_b] if v.p_b <= pa else np.r_[pa:v.p_b]
    v.zeta_x_outside_max = abs(float(co_out.zeta[0]))
    if len(outside):
        z_along, _, _, _ = propagate_dispersion_along(maps_on[outside], co_out.zeta, co_out.eta)
        v.zeta_x_outside_max = max(v.zeta_x_outside_max, float(np.max(np.abs(z_along[:, 0]))))


def _beam_sizes(v: SimpleNamespace, beam, sigma_x: float | None, sigma_z: float | None,
                sigma_delta: float | None) -> None:
    """Beam sizes at the IP: given, or from the BEAM command."""
    if sigma_z is None:
        sigma_z = float(beam.sigt)
        v.notes.append(f"sigma_z = sigt = {sigma_z:.6g} m from the BEAM command")
        if sigma_z == 1.0:
            v.notes.append("BEAM sigt = 1 m is MAD-X's default: give sigt or sigma_z")
    if sigma_delta is None:
        sigma_delta = float(beam.sige) / beam.beta ** 2
        v.notes.append(f"sigma_delta = sige / beta0^2 = {sigma_delta:.6g} from the BEAM "
                       f"command")
    if sigma_x is None:
        # the crab-off momentum dispersion at the IP adds in quadrature (zero by design)
        sigma_x = math.sqrt(beam.ex * v.beta_star + (v.eta_x_star_off * sigma_delta) ** 2)
        v.notes.append(f"sigma_x = sqrt(ex beta* + (eta_x* sigma_delta)^2) from the BEAM "
                       f"command: ex = {beam.ex:.6g} m, eta_x* = {v.eta_x_star_off:.3g} m "
                       f"(crab cavities off)")
        if beam.ex == 1.0:
            v.notes.append("BEAM ex = 1 m is MAD-X's default: give the emittance or sigma_x")
    v.sigma_x, v.sigma_z, v.sigma_delta = float(sigma_x), float(sigma_z), float(sigma_delta)


def _beam_beam(v: SimpleNamespace, xi_x: float | None, xi_y: float | None) -> None:
    """Dynamical tune and beta* (Eq. dynamicalTuneAndBeta) when ``xi_x`` is given."""
    v.xi_x, v.xi_y = xi_x, xi_y
    v.mu_x_bar = v.beta_star_bar = v.nu_y_bar = None
    if xi_x:
        v.mu_x_bar, v.beta_star_bar = cr.dynamical_tune_and_beta(
            v.mu_x, v.beta_star, xi_x, v.Lambda_b, v.theta, v.dp_ccb)
    if xi_y:
        # vertical: the same thin lens without crossing (no paper equation: a_y = 0)
        mu_y_bar, _ = cr.dynamical_tune_and_beta(v.mu_y, v.beta_star_y, xi_y)
        v.nu_y_bar = cr.tune_from_phase(mu_y_bar)


def _criteria(v: SimpleNamespace, factor: float) -> list[cr.Criterion]:
    """The paper's criteria on the lattice's numbers."""
    crit = [
        cr.stability_criterion(
            "stability, momentum leakage", v.lhs_m, v.mu_x, v.mu_z, "Eq. stabilityCriterion",
            dict(k_eta=v.k_eta, nu_x=v.nu_x, nu_z=v.nu_z, beta_star=v.beta_star,
                 beta_z=v.beta_z)),
        cr.stability_criterion(
            "stability, crab leakage", v.lhs_c, v.mu_x, v.mu_z,
            "Eq. stabilityCriterion (crab-leakage form)",
            dict(k_zeta=v.k_zeta, nu_x=v.nu_x, nu_z=v.nu_z, beta_star=v.beta_star,
                 beta_z=v.beta_z)),
        cr.constraint_given_by_crab(v.k_eta, v.sigma_x, v.sigma_delta, v.mu_x, v.mu_z, factor),
        cr.constraint_given_by_momentum(v.k_eta, v.sigma_x, v.sigma_delta, factor),
        # with beam-beam the paper replaces the bare phase by the dynamical one (Eq.
        # zetaConstraintFromCrabLeakageBB); run without xi_x for the bare-lattice form
        cr.zeta_constraint_from_crab_leakage(v.k_zeta, v.sigma_x, v.sigma_z, v.beta_star,
                                             v.mu_x, v.mu_z, factor, v.mu_x_bar),
    ]
    if v.mu_x_bar is not None:
        v.notes.append("xi_x given: the crab-leakage constraint is the beam-beam form (Eq. "
                       "zetaConstraintFromCrabLeakageBB, dynamical phase); Eq. "
                       "constraintGivenByCrab has no beam-beam form in the paper and is kept "
                       "with the bare tunes (the paper, Sec. weak-strong A, argues the "
                       "dynamical tune makes that closed orbit negligible)")
    crit.append(_closure_criterion(v, factor))
    if math.sin(v.mu_z) < 0:
        v.notes.append(f"nu_z = {v.nu_z:.6g} > 0.5 in the paper's parametrisation (R56 of the "
                       f"one-turn map < 0: the longitudinal motion turns the other way, as "
                       f"above transition with z > 0 ahead): the paper's model has sin mu_z > "
                       f"0; here nu_x near 1 - nu_z = {1 - v.nu_z:.6g} is a sum resonance and "
                       f"the stability criteria are real tests")
    if math.cos(v.mu_x) > math.cos(v.mu_z):
        v.notes.append("cos mu_x > cos mu_z: the paper's weak-coupling zeta_co,x and eta_co,x "
                       "(zeta_co_x_weak, eta_co_x_weak, its signs) have the wrong sign on this "
                       "side of the resonance (its W lacks Sagan & Rubin's -sgn(cos mu_x - cos "
                       "mu_z), docs/physics.md); their magnitudes, and so the criteria, hold; the "
                       "exact zeta_co_x, eta_co_x have the right sign")
    if not cr.stability_can_fail(v.mu_x, v.mu_z):
        v.notes.append("the paper's stability criteria cannot fail for fractional tunes both "
                       "in (0, 0.5) (their second term is >= 0): reported N/A; the exact "
                       "one-turn map was found stable (eigenvalues on the unit circle)")
    return crit


def _closure_criterion(v: SimpleNamespace, factor: float) -> cr.Criterion:
    """Closure of the design bump: the crab dispersion each side puts at the IP (paper
    zeta_b, zeta_a, Eqs. dispersionBeforeCollision / AfterCollision) against -theta_c and
    +theta_c, Eq. headOnCollisionCondition; the closed-orbit leakage has its own criteria.
    Limit ``factor sigma_x / sigma_z`` (a tilt error times sigma_z within factor sigma_x)."""
    bound = factor * v.sigma_x / v.sigma_z
    zb_x, za_x = float(v.zeta_b[0]), float(v.zeta_a[0])
    if zb_x * za_x > 0:
        v.notes.append("zeta_b,x and zeta_a,x have the same sign: the two crab cavities do "
                       "not close the bump (one of them has the wrong sign of VOLT or LAG)")
    if v.inferred:
        return cr.upper_bound(
            "closure |zeta_b,x + zeta_a,x|", abs(zb_x + za_x), bound,
            "Eq. headOnCollisionCondition (two sides)", "1",
            note="theta_c inferred: only the two sides can be compared; limit "
                 "factor*sigma_x/sigma_z",
            inputs=dict(zeta_b_x=zb_x, zeta_a_x=za_x, factor=factor))
    if zb_x * v.theta_c > 0:
        v.notes.append("zeta_b,x has the sign of theta_c (the head-on condition is zeta* = "
                       "-theta_c): the crab cavities tilt the other way than theta_c's sign "
                       "says; magnitudes compared")
    return cr.upper_bound(
        "closure |zeta_b,x|, |zeta_a,x| vs theta_c",
        max(abs(abs(zb_x) - v.theta), abs(abs(za_x) - v.theta)), bound,
        "Eq. headOnCollisionCondition", "1",
        note="crab tilt at the IP from each side against theta_c; limit "
             "factor*sigma_x/sigma_z (tilt error times sigma_z within factor*sigma_x)",
        inputs=dict(zeta_b_x=zb_x, zeta_a_x=za_x, theta_c=v.theta_c, factor=factor))


def _quantities(v: SimpleNamespace, beam, factor: float) -> dict[str, Quantity]:
    """The report's quantities, named as its attributes and JSON keys."""
    from .optics import crab_formulas as cf
    q: dict[str, Quantity] = {}

    def put(name: str, unit: str, equation: str, value: object = None, note: str = ""):
        q[name] = Quantity(getattr(v, name) if value is None else value, unit, equation, note)

    put("ip", "", "IP", v.ipe.name)
    put("crab_before", "", "CCB", v.ccb.name)
    put("crab_after", "", "CCA", v.cca.name)
    put("theta_c", "rad", "inferred, Eq. CCstrength" if v.inferred else "given (half angle)")
    for name in ("beta_ccb", "beta_cca", "beta_star"):
        put(name, "m", "twiss, crab cavities off")
    put("alfa_star", "1", "twiss, crab cavities off")
    put("Lambda_b", "m", "Lambda = sqrt(beta beta*)")
    put("Lambda_a", "m", "Lambda = sqrt(beta beta*)")
    put("psi_b", "rad", "phase CCB -> IP")
    put("psi_a", "rad", "phase IP -> CCA")
    put("d_ccb", "m", "eta_x at CCB, crab cavities off")
    put("dp_ccb", "1", "eta_px at CCB, crab cavities off")
    put("d_cca", "m", "eta_x at CCA, crab cavities off")
    put("dp_cca", "1", "eta_px at CCA, crab cavities off")
    put("r56_b", "m", "R56 CCB -> IP (paper R_b)")
    put("r56_a", "m", "R56 IP -> CCA (paper R_a)")
    put("lambda_b", "1/m", "lattice, Eq. pxpz (linear)")
    put("lambda_a", "1/m", "lattice, Eq. pxpz (linear)")
    for key, e in (("b", v.ccb), ("a", v.cca)):
        ks = getattr(e, "kick_strength", None)
        if callable(ks):
            _, k_c, phi_c = ks(beam)
            put(f"k_c_{key}", "1/m", "k_c = 2 pi FREQ / (beta0 c), Eq. pxpz", k_c)
            put(f"phi_c_{key}", "rad", "phi_c = -2 pi LAG, Eq. pxpz (linear lambda = "
                "lambda_c cos phi_c)", phi_c)
    put("lambda_b_needed", "1/m", "Eq. CCstrength",
        cf.crab_strength_needed(v.theta_c, v.Lambda_b, v.psi_b))
    put("lambda_a_needed", "1/m", "Eq. CCstrength",
        cf.crab_strength_needed(v.theta_c, v.Lambda_a, v.psi_a))
    put("theta_c_b", "rad", "lambda_b Lambda_b sin psi_b (Eq. CCstrength)")
    put("theta_c_a", "rad", "lambda_a Lambda_a sin psi_a (Eq. CCstrength)")
    zu, eu = "1, 1/m, 1, 1/m", "m, 1, m, 1"
    put("zeta_ip", zu, "closed orbit at the IP (bump + leakage) vs (-theta_c, 0, 0, 0), "
        "Eq. headOnCollisionCondition")
    put("eta_ip", eu, "closed orbit at the IP (bump + leakage) vs 0, "
        "Eq. headOnCollisionCondition")
    put("zeta_b", zu, "crab dispersion at the IP from CCB, Eq. dispersionBeforeCollision")
    put("eta_b", eu, "momentum dispersion at the IP from CCB, Eq. dispersionBeforeCollision")
    put("zeta_a", zu, "crab dispersion at the IP from CCA, Eq. dispersionAfterCollision")
    put("eta_a", eu, "momentum dispersion at the IP from CCA, Eq. dispersionAfterCollision")
    put("leakage_zeta", zu, "zeta_a + zeta_b: bump with crabs on / off, at the IP")
    put("leakage_eta", eu, "eta_a + eta_b: bump with crabs on / off, at the IP")
    put("zeta_x_outside_max", "1", "max |zeta_x| closed orbit outside the crab bump")
    put("k_eta", "m", "Eq. ketaDef (leakage eta_x, from the lattice)")
    # per side (Eqs. dispersionBefore/AfterCollision1stOrder): theta_c (d d' + r56) before,
    # theta_c (r56 - d d') after with CCA's own (d, d'); symmetric IR: Eq. ketaDef
    put("k_eta_first_order", "m", "Eq. ketaDef: 2 theta_c (d d' + r56), lattice d, d', r56 "
        "(mean of the two sides)",
        0.5 * (cf.k_eta(v.theta, v.d_ccb, v.dp_ccb, v.r56_b)
               + cf.k_eta(v.theta, v.d_cca, -v.dp_cca, v.r56_a)))
    put("k_zeta", "1/m", "Eq. kzetaDef (leakage zeta_px, from the lattice)")
    put("k_zeta_first_order", "1/m", "Eq. kzetaDef: -theta_c (cot psi_a + cot psi_b) / beta*",
        cf.k_zeta(v.theta, v.psi_a, v.psi_b, v.beta_star))
    put("nu_x", "1", "eigen-tune, crab cavities off (mu_x of R_t1)")
    put("nu_y", "1", "eigen-tune, crab cavities off")
    put("nu_z", "1", "eigen-tune, crab cavities off (mu_z of R_t1)")
    put("beta_z", "m", "longitudinal beta (sigma_z/sigma_delta of R_t1)")
    put("zeta_co_x", "1", "exact, one-turn map R_t (eigen-mode)")
    put("eta_co_x", "m", "exact, one-turn map R_t (eigen-mode)")
    # weak coupling (paper), the lattice's longitudinal beta for sigma_z / sigma_delta
    put("zeta_co_x_weak", "1", "weak coupling, Eqs. after stabilityCriterion and "
        "closedOrbitDispersionFromCrabLeakage",
        cf.zeta_co_x(v.mu_x, v.mu_z, k_eta=v.k_eta, k_zeta=v.k_zeta, beta_star=v.beta_star,
                     sigma_z=v.beta_z, sigma_delta=1.0))
    put("eta_co_x_weak", "m", "weak coupling, Eq. after stabilityCriterion",
        cf.eta_co_x(v.mu_x, v.mu_z, k_eta=v.k_eta, k_zeta=v.k_zeta))
    put("sigma_x", "m", "horizontal size at the IP")
    put("sigma_z", "m", "bunch length")
    put("sigma_delta", "1", "momentum spread")
    put("factor", "1", "safety factor of the beam-size constraints", factor)
    if v.xi_x:
        put("xi_x", "1", "beam-beam parameter")
        put("nu_x_bar", "1", "Eq. dynamicalTuneAndBeta", cr.tune_from_phase(v.mu_x_bar))
        put("beta_star_bar", "m", "Eq. dynamicalTuneAndBeta (frame of R_t1 R_bb: crab kicks "
            "folded into the IP)")
    if v.xi_y:
        put("xi_y", "1", "beam-beam parameter")
        put("nu_y_bar", "1", "thin beam-beam lens (Eq. linearBB in y)")
    bb = "BB" if v.mu_x_bar is not None else ""
    put("allowed_delta_psi", "rad", f"Eq. zetaConstraintFromCrabLeakage{bb} with Psi_a = "
        f"Psi_b = pi/2 - Delta Psi", note=f"{math.degrees(v.allowed_delta_psi):.4g} deg")
    put("allowed_dd_r56", "m", "Eqs. constraintGivenByCrab, constraintGivenByMomentum with "
        "Eq. ketaDef")
    return q


# ---------------------------------------------------------------------- the check
def check_ir(lattice: Lattice, ip: str | None = None, crab_before: str | None = None,
             crab_after: str | None = None, *, theta_c: float | None = None,
             sigma_x: float | None = None, sigma_z: float | None = None,
             sigma_delta: float | None = None, xi_x: float | None = None,
             xi_y: float | None = None, factor: float = 0.1) -> IRReport:
    """Check a local crab-crossing IR against the paper's criteria.

    Parameters
    ----------
    lattice : madcrab.Lattice
        A ring (the one-turn map must be stable, crab cavities on and off).
    ip : str, optional
        IP element name; default the MARKER named ``ip*`` or the only BEAMBEAM element.
    crab_before, crab_after : str, optional
        CCB and CCA; default the nearest CRABCAVITY upstream and downstream of the IP.
    theta_c : float, optional
        Design HALF crossing angle [rad]. Without it, it is inferred from the crab
        strengths (``theta_c = lambda Lambda sin Psi`` per side, Eq. CCstrength; the
        mean of the two sides) and the closure check compares the two sides only.
    sigma_x, sigma_z, sigma_delta : float, optional
        Horizontal size at the IP [m], bunch length [m], momentum spread; default from the
        BEAM command: ``sqrt(ex beta*)``, ``sigt``, ``sige / beta0^2``.
    xi_x, xi_y : float, optional
        Beam-beam parameters: switch on the dynamical tune and beta (Eq.
        dynamicalTuneAndBeta) and the beam-beam form of the crab-leakage constraint (Eq.
        zetaConstraintFromCrabLeakageBB).
    factor : float
        Safety factor of the beam-size constraints ``value <= factor * bound`` (the paper
        uses 1/10).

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
    v = SimpleNamespace(notes=[])
    v.i_ip = find_ip(lattice, ip)
    v.i_b, v.i_a = find_crab_cavities(lattice, v.i_ip, crab_before, crab_after)
    v.ccb, v.cca, v.ipe = (lattice.elements[i] for i in (v.i_b, v.i_a, v.i_ip))
    v.p_ip, v.p_b, v.p_a = v.i_ip + 1, v.i_b, v.i_a + 1  # IP exit, CCB entrance, CCA exit

    maps_on = _element_maps(lattice)
    maps_off = crab_off_maps(lattice, maps_on)
    _crab_strengths(v, maps_on, maps_off)
    _bare_optics(v, maps_off)
    _crossing_angle(v, theta_c)
    _crab_bump(v, maps_on)
    _stability_lhs(v)
    _closed_orbit_on(v, maps_on)
    _beam_sizes(v, lattice.beam, sigma_x, sigma_z, sigma_delta)
    _beam_beam(v, xi_x, xi_y)
    crit = _criteria(v, factor)
    v.allowed_delta_psi = cr.allowed_phase_error(v.sigma_x, v.sigma_z, v.theta, v.mu_x,
                                                 v.mu_z, factor, v.mu_x_bar)
    phase_formula = cr.allowed_phase_error_formula(v.sigma_x, v.sigma_z, v.theta, v.mu_x,
                                                   v.mu_z, factor, v.mu_x_bar)
    v.allowed_dd_r56 = cr.allowed_dispersion_product(v.sigma_x, v.sigma_delta, v.theta,
                                                     v.mu_x, v.mu_z, factor)
    return IRReport(lattice.name or "<lattice>", _quantities(v, lattice.beam, factor), crit,
                    v.notes, phase_formula)
