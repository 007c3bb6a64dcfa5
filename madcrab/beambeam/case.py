"""Weak-strong cases as TOML files: read, build the elements, run, summarise.

A case file (see ``lattices/eic_ws_cdr.toml``) has the tables

- ``[lattice]``: ``file`` (a MAD-X file, relative to the case file), optional
  ``sequence``, ``ip`` (the element after which the beam-beam and radiation elements act,
  default ``"ip"``), and ``[lattice.vars]``: MAD-X variables set before the run;
- ``[weak]``: the tracked beam: ``population`` (particles per bunch), ``n_bunches``,
  ``emit_x``, ``emit_y`` [m], ``sigma_z`` [m], ``sigma_delta`` (equilibrium values: the
  initial matched beam and the radiation element's target);
- ``[strong]``: :class:`~madcrab.beambeam.StrongBeam` arguments (``population``,
  ``sigma_z``, ``beta_x``, ``beta_y``, ``emit_x``/``emit_y`` or ``sigma_x``/``sigma_y``,
  ``charge``, ``n_slices``, ``slicing``, ``crab``, ``crab_frequency_mhz``, ``hourglass``)
  and ``energy_gev`` (for the record);
- ``[crossing]``: ``theta_c``, the HALF crossing angle [rad], a number or the name of a
  lattice variable;
- ``[radiation]``: ``damping_turns = [tau_x, tau_y, tau_z]`` (amplitude damping times in
  turns), ``enabled``;
- ``[tracking]``: ``mode`` (``"element"``/``"segments"`` for madcrab's tracker,
  ``"linear"`` for the 6-D one-turn map at the IP), ``beambeam`` (on/off), ``threads``
  (of the compiled beam-beam kernel; default: numba's, the number of cores).

``--set NAME=VALUE`` overrides a lattice variable; ``--set table.key=VALUE`` a case entry.
"""

from __future__ import annotations

import copy
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import MadcrabError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

_STRONG_KEYS = {"population", "sigma_z", "beta_x", "beta_y", "emit_x", "emit_y", "sigma_x",
                "sigma_y", "charge", "n_slices", "slicing", "crab", "hourglass"}


def read_case(path: str | Path) -> dict:
    """Read a case file; ``case["_dir"]`` is its directory (for the lattice file)."""
    path = Path(path)
    try:
        with open(path, "rb") as f:
            case = tomllib.load(f)
    except FileNotFoundError:
        raise MadcrabError(f"case file {str(path)!r} not found") from None
    except tomllib.TOMLDecodeError as exc:
        raise MadcrabError(f"{path}: not valid TOML: {exc}") from None
    for table in ("lattice", "weak", "strong"):
        if table not in case:
            raise MadcrabError(f"{path}: missing table [{table}]")
    case["_dir"] = str(path.resolve().parent)
    case["_file"] = str(path)
    return case


def _parse_value(text: str):
    text = text.strip()
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def apply_settings(case: dict, settings: list[str] | None) -> dict:
    """Apply ``NAME=VALUE`` (lattice variable) and ``table.key=VALUE`` overrides."""
    case = copy.deepcopy(case)
    for item in settings or []:
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise MadcrabError(f"--set expects NAME=VALUE, got {item!r}")
        val = _parse_value(value)
        if "." in key:
            table, _, sub = key.partition(".")
            case.setdefault(table, {})[sub] = val
        else:
            if not isinstance(val, (int, float)):
                raise MadcrabError(f"--set {key}: lattice variables take numbers, got {value!r}")
            case["lattice"].setdefault("vars", {})[key] = float(val)
    return case


@dataclass
class WeakStrongSetup:
    """Everything a run needs, built from a case."""

    lattice: object
    beam: object
    one_turn_map: np.ndarray
    w: np.ndarray
    emittances: tuple[float, float, float]
    beambeam: object | None
    radiation: object | None
    ip: str
    theta_c: float
    mode: str


def build(case: dict, seed: int | None = None) -> WeakStrongSetup:
    """Load the lattice with the case's variables and build the elements."""
    from ..madx.interpreter import load
    from ..optics.maps import one_turn_map
    from .interaction import BeamBeam, revolution_frequency
    from .radiation import RadiationDamping, normal_mode_matrix
    from .strong_beam import StrongBeam

    lat_cfg = case["lattice"]
    if "file" not in lat_cfg:
        raise MadcrabError("[lattice] needs file = '...' (a MAD-X file)")
    lat_file = Path(case.get("_dir", ".")) / lat_cfg["file"]
    lattice = load(str(lat_file), sequence=lat_cfg.get("sequence"))
    for name, value in lat_cfg.get("vars", {}).items():
        lattice.vars[name] = float(value)
    ip = str(lat_cfg.get("ip", "ip")).lower()
    lattice.index(ip)  # raises with the name if absent
    beam = lattice.beam
    weak = case["weak"]
    for key in ("population", "emit_x", "emit_y", "sigma_z", "sigma_delta"):
        if key not in weak:
            raise MadcrabError(f"[weak] needs {key}")
    beam.npart = float(weak["population"])
    beam.kbunch = int(weak.get("n_bunches", 1))
    m = one_turn_map(lattice, at=ip)
    w = normal_mode_matrix(m)
    emittances = (float(weak["emit_x"]), float(weak["emit_y"]),
                  float(weak["sigma_z"]) * float(weak["sigma_delta"]))
    theta = case.get("crossing", {}).get("theta_c", "theta_c")
    if isinstance(theta, str):
        if theta not in lattice.vars:
            raise MadcrabError(f"[crossing] theta_c = {theta!r}: no such lattice variable")
        theta = float(lattice.vars[theta])
    tracking = case.get("tracking", {})
    mode = str(tracking.get("mode", "element"))
    bb = None
    if tracking.get("beambeam", True):
        s = case["strong"]
        unknown = set(s) - _STRONG_KEYS - {"crab_frequency_mhz", "energy_gev"}
        if unknown:
            raise MadcrabError(f"[strong]: unknown keys {sorted(unknown)}")
        kw = {k: v for k, v in s.items() if k in _STRONG_KEYS}
        if "crab_frequency_mhz" in s:
            kw["crab_frequency"] = float(s["crab_frequency_mhz"]) * 1e6
        strong = StrongBeam(**kw)
        bb = BeamBeam(strong, theta_c=float(theta),
                      revolution_frequency=revolution_frequency(lattice.length, beam),
                      threads=tracking.get("threads"))
    rad = None
    rcfg = case.get("radiation", {})
    if rcfg.get("enabled", True) and "damping_turns" in rcfg:
        rad = RadiationDamping(w, tuple(rcfg["damping_turns"]), emittances,
                               seed=None if seed is None else seed + 1)
    return WeakStrongSetup(lattice, beam, m, w, emittances, bb, rad, ip, float(theta), mode)


def summarize(monitor, case: dict, setup: WeakStrongSetup, particles: int, turns: int,
              seed: int | None) -> dict:
    """``sigma_x_eq``, ``sigma_y_eq`` [m], ``luminosity_eq`` [m^-2 s^-1]: averages over
    the last 1000 turns (the paper's), or the last half of a shorter run; plus inputs.

    With beam-beam the sizes are those in the head-on frame at the IP (``sigma_x_star``:
    the betatron size, without the crab tilt ``theta_c sigma_z`` of the lab frame);
    ``sigma_x_lab_eq`` is the lab-frame size at the IP."""
    n = len(monitor)
    last = monitor.iloc[-1000:] if n >= 2000 else monitor.iloc[n // 2:]
    sx = "sigma_x_star" if "sigma_x_star" in last else "sigma_x"
    sy = "sigma_y_star" if "sigma_y_star" in last else "sigma_y"
    out = {
        "sigma_x_eq": float(last[sx].mean()),
        "sigma_y_eq": float(last[sy].mean()),
        "sigma_x_lab_eq": float(last["sigma_x"].mean()),
        "sigma_z_eq": float(last["sigma_z"].mean()),
        "sigma_delta_eq": float(last["sigma_delta"].mean()),
        "averaged_turns": int(len(last)),
        "particles": int(particles), "turns": int(turns), "seed": seed,
        "theta_c": setup.theta_c, "mode": setup.mode,
        "case": {k: v for k, v in case.items() if not k.startswith("_")},
        "case_file": case.get("_file"),
    }
    if "luminosity" in last:
        out["luminosity_eq"] = float(last["luminosity"].mean())
    return out


def linear_track(setup: WeakStrongSetup, coords: np.ndarray, turns: int,
                 progress=None) -> list[dict]:
    """Tracking with the 6-D one-turn map at the IP (``mode = "linear"``), the
    beam-beam and radiation elements after it; one monitor row per turn with the
    columns of madcrab's tracker that the summary uses."""
    m = setup.one_turn_map
    rows = []
    hooks = [h for h in (setup.beambeam, setup.radiation) if h is not None]
    for t in range(1, turns + 1):
        coords[:] = m @ coords
        for h in hooks:
            h.track(coords, setup.beam, None)
        sig = coords.std(axis=1)
        row = {"turn": t, "n_alive": coords.shape[1]}
        row.update({f"sigma_{c}": float(v) for c, v in
                    zip(("x", "px", "y", "py", "z", "delta"), sig, strict=True)})
        for h in hooks:
            mv = getattr(h, "monitor_values", None)
            if mv is not None:
                row.update(mv())
        rows.append(row)
        if progress is not None:
            progress(t, coords.shape[1])
    return rows


def luminosity_head_on(setup: WeakStrongSetup) -> float:
    """Geometric head-on luminosity [m^-2 s^-1] of the case's bunches (betatron sizes
    ``sqrt(eps beta)`` at the IP, no crossing, no hourglass, no pinch), a reference for
    the summary."""
    from .interaction import revolution_frequency
    from .luminosity import head_on_luminosity

    if setup.beambeam is None:
        return math.nan
    sb = setup.beambeam.strong_beam
    # W[0, 0] = sqrt(beta11), W[2, 2] = sqrt(beta22) (normal_mode_matrix's phase choice)
    sx = math.sqrt(setup.emittances[0]) * abs(setup.w[0, 0])
    sy = math.sqrt(setup.emittances[1]) * abs(setup.w[2, 2])
    f = revolution_frequency(setup.lattice.length, setup.beam) * setup.beam.kbunch
    return head_on_luminosity(setup.beam.npart, sb.population, f, sx, sy, sb.sigma_x,
                              sb.sigma_y)


def run(case: dict, particles: int, turns: int, seed: int | None = None,
        out: str | Path | None = None, checkpoint_every: int | None = None,
        resume: bool = False, progress=None):
    """Run a case: matched electrons at the IP, ``turns`` turns with beam-beam and
    radiation; returns ``(monitor DataFrame, summary dict)``.

    ``mode = "linear"`` tracks with the 6-D one-turn map (no checkpoints; ``out`` gets
    ``monitor.parquet``); ``"element"``/``"segments"`` use :class:`madcrab.tracking.Tracker`
    (streaming to ``out/monitor.parquet``, checkpoints, resume)."""
    import pandas as pd

    from ..optics.maps import one_turn_map
    from .radiation import matched_gaussian, normal_mode_matrix

    if particles < 1 or turns < 1:
        raise MadcrabError(f"need particles >= 1 and turns >= 1, got {particles}, {turns}")
    setup = build(case, seed=seed)
    # the linear mode starts at the IP; madcrab's tracker starts each turn at the
    # lattice's first element, so its beam is matched there
    w0 = setup.w if setup.mode == "linear" else normal_mode_matrix(
        one_turn_map(setup.lattice))
    coords = matched_gaussian(w0, setup.emittances, particles, rng=seed)
    outdir = Path(out) if out is not None else None
    if outdir is not None:
        outdir.mkdir(parents=True, exist_ok=True)
    if setup.mode == "linear":
        if resume or checkpoint_every:
            raise MadcrabError("checkpoints and resume need a tracker mode "
                               "(mode 'element' or 'segments')")
        monitor = pd.DataFrame(linear_track(setup, coords, turns, progress))
        if outdir is not None:
            monitor.to_parquet(outdir / "monitor.parquet", index=False)
    else:
        try:
            from ..tracking import Particles, Tracker
        except ImportError:
            raise MadcrabError(f"tracking mode {setup.mode!r} needs madcrab.tracking, "
                               "which this installation lacks; use mode 'linear'") from None
        hooks = [h for h in (setup.beambeam, setup.radiation) if h is not None]
        tracker = Tracker(setup.lattice, mode=setup.mode, elements_at={setup.ip: hooks},
                          monitor_at=setup.ip, seed=seed)
        part = Particles.from_coords(setup.beam, coords)
        monitor = tracker.track(part, turns, out=outdir, checkpoint_every=checkpoint_every,
                                resume=resume, progress=progress)
    summary = summarize(monitor, case, setup, particles, turns, seed)
    summary["luminosity_head_on_geometric"] = luminosity_head_on(setup)
    return monitor, summary
