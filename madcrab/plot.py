"""Plots: optics along ``s`` under the element layout, crab and momentum dispersion with
one zoom panel per crab-crossing IR, and the machine footprint of a SURVEY.

One home for madcrab's figures. Uses matplotlib's object API only (``Figure`` objects, no
global ``pyplot`` state), so it works without a display; :func:`save` writes PNG, PDF or
SVG by the file suffix. IPs are the markers whose names start with ``ip``; crab cavities
the CRABCAVITY elements.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from .errors import MadcrabError

#: element family -> (colour, height of its box in the layout strip, legend label)
LAYOUT_STYLE = {
    "sbend": ("tab:blue", 0.5, "bend"), "rbend": ("tab:blue", 0.5, "bend"),
    "quadrupole": ("tab:red", 0.9, "quad (up: focusing)"),
    "sextupole": ("tab:green", 0.6, "sextupole"), "octupole": ("tab:purple", 0.5, "octupole"),
    "multipole": ("tab:olive", 0.4, "multipole"), "rfcavity": ("tab:orange", 0.7, "RF"),
    "crabcavity": ("tab:brown", 0.7, "crab cavity"), "solenoid": ("tab:cyan", 0.6, "solenoid"),
    "matrix": ("tab:gray", 0.5, "matrix"),
}
SUFFIXES = (".png", ".pdf", ".svg")
IP_PATTERN = r"^ip"


# --------------------------------------------------------------------------- helpers
def save(fig, path: str | Path, dpi: int = 130) -> Path:
    """Write ``fig`` as PNG, PDF or SVG (by the suffix of ``path``)."""
    path = Path(path)
    if path.suffix.lower() not in SUFFIXES:
        raise MadcrabError(f"plot file {path}: suffix must be one of {', '.join(SUFFIXES)}")
    fig.savefig(path, dpi=dpi)
    return path


def parse_range(text: str | None, table: pd.DataFrame) -> tuple[float, float] | None:
    """``"S1:S2"`` (metres) or ``"ELEM1/ELEM2"`` (from the entrance of ELEM1 to the exit
    of ELEM2, first occurrences) -> ``(s1, s2)``; None for the whole lattice."""
    if not text:
        return None
    if ":" in text and "/" not in text:
        a, _, b = text.partition(":")
        try:
            lo, hi = float(a), float(b)
        except ValueError:
            raise MadcrabError(f"--range {text!r}: expected S1:S2 in metres or "
                               "ELEM1/ELEM2") from None
    elif "/" in text:
        a, _, b = text.partition("/")
        names = table["name"].str.lower()
        out = []
        for n, exit_ in ((a.strip().lower(), False), (b.strip().lower(), True)):
            hit = np.flatnonzero(names.to_numpy() == n)
            if not len(hit):
                raise MadcrabError(f"--range: no element {n!r} in the table")
            row = table.iloc[hit[0]]
            out.append(float(row["s"]) if exit_ else float(row["s"]) - float(row["l"]))
        lo, hi = out
    else:
        raise MadcrabError(f"--range {text!r}: expected S1:S2 in metres or ELEM1/ELEM2")
    if not hi > lo:
        raise MadcrabError(f"--range {text!r}: empty range ({lo} m to {hi} m)")
    return lo, hi


def _with_lengths(table: pd.DataFrame) -> pd.DataFrame:
    """The table with an ``l`` column (from the ``s`` steps when it has none)."""
    if "l" in table:
        return table
    s = table["s"].to_numpy(dtype=float)
    return table.assign(l=np.diff(np.r_[0.0, s]))


def _markers(table: pd.DataFrame) -> tuple[pd.DataFrame, pd.DataFrame]:
    table = _with_lengths(table)
    kw = table["keyword"].astype(str).str.lower()
    names = table["name"].astype(str).str.lower()
    ips = table[names.str.match(IP_PATTERN) & (table["l"] == 0)]
    return ips, table[kw == "crabcavity"]


def _mark(ax, ips, crabs, labels: bool = False) -> None:
    """IPs (dotted black) and crab cavities (dashed brown), labels rotated so that
    neighbours do not overlap."""
    for i, (_, r) in enumerate(ips.iterrows()):
        ax.axvline(r.s, color="k", ls=":", lw=1.0, label="IP" if i == 0 else None)
        if labels:
            ax.annotate(r["name"], (r.s, 1.0), xycoords=("data", "axes fraction"),
                        fontsize=7, ha="center", va="bottom", rotation=90)
    for i, (_, r) in enumerate(crabs.iterrows()):
        s_mid = r.s - 0.5 * r.l
        ax.axvline(s_mid, color="tab:brown", ls="--", lw=0.9,
                   label="crab cavity" if i == 0 else None)
        if labels:
            ax.annotate(r["name"], (s_mid, 1.0), xycoords=("data", "axes fraction"),
                        fontsize=6, ha="center", va="bottom", rotation=90,
                        color="tab:brown")


def _layout(ax, table: pd.DataFrame, lattice=None) -> None:
    """Element boxes; a legend entry only for the families present."""
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import Rectangle

    elements = lattice.elements if lattice is not None else None
    boxes, colours = [], []
    s = table["s"].to_numpy()
    span = (s[-1] - s[0]) if len(s) > 1 else 1.0
    present: dict[str, str] = {}
    for i, (kw, se, length) in enumerate(zip(table["keyword"], table["s"], table["l"],
                                             strict=True)):
        fam = str(elements[i].keyword if elements is not None else kw).lower()
        if fam not in LAYOUT_STYLE:
            continue
        colour, height, label = LAYOUT_STYLE[fam]
        sign = 1.0
        if fam == "quadrupole" and elements is not None:
            sign = -1.0 if float(getattr(elements[i], "k1", 0.0) or 0.0) < 0 else 1.0
        width = max(float(length), 1e-3 * span)
        s0 = float(se) - float(length)
        if fam == "quadrupole":
            y0, h = (0.0, height) if sign > 0 else (-height, height)
        else:
            y0, h = -height / 2, height
        boxes.append(Rectangle((s0, y0), width, h))
        colours.append(colour)
        present[label] = colour
    if boxes:
        ax.add_collection(PatchCollection(boxes, facecolors=colours, edgecolors="none"))
    ax.axhline(0.0, color="k", lw=0.6)
    ax.set_ylim(-1.05, 1.05)
    ax.set_yticks([])
    ax.tick_params(labelbottom=False)
    for side in ("top", "right", "left"):
        ax.spines[side].set_visible(False)
    if present:
        handles = [Rectangle((0, 0), 1, 1, color=c) for c in present.values()]
        ax.legend(handles, list(present), ncol=min(len(present), 6), fontsize=7,
                  loc="lower right", frameon=False, bbox_to_anchor=(1.0, 1.0))


def _include_zero(ax) -> None:
    lo, hi = ax.get_ylim()
    ax.set_ylim(min(lo, 0.0), max(hi, 0.0))


def sampled_optics(table: pd.DataFrame, lattice, step: float | None = None,
                   s_range: tuple[float, float] | None = None) -> pd.DataFrame:
    """The twiss table with points inside the thick elements added
    (:func:`madcrab.optics.twiss.optics_inside`, at most 8 per element), in ``s``
    order; ``step`` [m] defaults to 1/1500 of the length (or of ``s_range``)."""
    from .optics.twiss import optics_inside

    if step is None:
        span = (s_range[1] - s_range[0]) if s_range else float(table["s"].iloc[-1])
        step = max(span / 1500.0, 1e-4)
    inside = optics_inside(table, lattice, step=step, s_range=s_range)
    both = pd.concat([table.assign(_order=np.arange(len(table)) + 0.99999),
                      inside.assign(_order=inside["index"] + inside["fraction"] * 0.999)],
                     ignore_index=True)
    return both.sort_values("_order", kind="stable").drop(columns="_order")


# --------------------------------------------------------------------------- figures
def plot_twiss(table: pd.DataFrame, lattice=None, path: str | Path | None = None,
               title: str | None = None, dispersion: bool = True,
               s_range: tuple[float, float] | None = None, samples: bool = True):
    """Beta functions (and horizontal dispersion) along ``s`` with the layout above.

    Parameters
    ----------
    table : pandas.DataFrame
        From :func:`madcrab.twiss` (``s betx bety dx``, or ``beta11 beta22`` for 6-D).
    lattice : Lattice, optional
        Quadrupole polarity in the layout, and (4-D) the optics sampled inside thick
        elements (:func:`sampled_optics`) so that beta is smooth through quadrupoles.
    path : str or Path, optional
        Save the figure there (PNG, PDF, SVG by the suffix).
    title : str, optional
    dispersion : bool
        Draw ``dx`` [m] on a second axis (which includes 0).
    s_range : (float, float), optional
        Only this range of ``s`` [m] (:func:`parse_range`).
    samples : bool
        Sample inside thick elements (needs ``lattice``, 4-D table).

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.figure import Figure

    if "betx" in table:
        bx, by, lx, ly = "betx", "bety", r"$\beta_x$", r"$\beta_y$"
    elif "beta11" in table:
        bx, by, lx, ly = "beta11", "beta22", r"$\beta_{11}$", r"$\beta_{22}$"
    else:
        raise MadcrabError("plot_twiss needs a twiss table (betx/bety or beta11/beta22)")
    curve = (sampled_optics(table, lattice, s_range=s_range) if samples and lattice is not None
             and bx == "betx" else table)
    fig = Figure(figsize=(10, 5.5), constrained_layout=True)
    gs = fig.add_gridspec(2, 1, height_ratios=(1, 5))
    ax_lay = fig.add_subplot(gs[0])
    ax = fig.add_subplot(gs[1], sharex=ax_lay)
    _layout(ax_lay, table, lattice)
    s = curve["s"].to_numpy()
    ax.plot(s, curve[bx], color="tab:blue", lw=1.2, label=lx)
    ax.plot(s, curve[by], color="tab:red", lw=1.2, label=ly)
    ax.set_xlabel("s [m]")
    ax.set_ylabel(r"$\beta$ [m]")
    ips, crabs = _markers(table)
    _mark(ax, ips, crabs)
    lines = [ln for ln in ax.get_lines() if not ln.get_label().startswith("_")]
    if dispersion and "dx" in curve:
        ax2 = ax.twinx()
        ax2.plot(s, curve["dx"], color="tab:green", lw=1.0, ls="--", label=r"$D_x$")
        ax2.set_ylabel(r"$D_x$ [m] (MAD-X: per $p_t$)")
        _include_zero(ax2)
        lines = lines + ax2.get_lines()
    ax.legend(lines, [ln.get_label() for ln in lines], loc="upper left", fontsize=8)
    lo, hi = s_range or (float(table["s"].iloc[0] - table["l"].iloc[0]),
                         float(table["s"].iloc[-1]))
    ax.set_xlim(lo, hi)
    if s_range is not None:
        sel = (s >= lo) & (s <= hi)
        if sel.any():
            top = max(curve[bx].to_numpy()[sel].max(), curve[by].to_numpy()[sel].max())
            ax.set_ylim(0.0, 1.05 * top)
    attrs = table.attrs
    if title is None:
        title = str(attrs.get("sequence", "") or "")
        if "q1" in attrs:
            title += f"   Q1 = {attrs['q1']:.4f}, Q2 = {attrs['q2']:.4f}"
        if np.isfinite(attrs.get("dq1", np.nan)):
            title += f", Q1' = {attrs['dq1']:.2f}, Q2' = {attrs['dq2']:.2f}"
    fig.suptitle(title.strip(), fontsize=10)
    if path is not None:
        save(fig, path)
    return fig


def _curve(table: pd.DataFrame, column: str) -> tuple[np.ndarray, np.ndarray]:
    """``s`` and values with a break across thick MATRIX elements (their interior is
    unknown: no straight line through an arc matrix)."""
    s = table["s"].to_numpy(dtype=float)
    v = table[column].to_numpy(dtype=float)
    length = table["l"].to_numpy(dtype=float)
    xs, ys = [], []
    for si, vi, li, kw in zip(s, v, length, table["keyword"].astype(str).str.lower(),
                              strict=True):
        if kw == "matrix" and li > 0:
            xs += [si - li, np.nan]
            ys += [np.nan, np.nan]
        xs.append(si)
        ys.append(vi)
    return np.asarray(xs), np.asarray(ys)


def ir_windows(table: pd.DataFrame, pad: float = 0.15) -> list[tuple[str, float, float]]:
    """One ``(ip name, s1, s2)`` window per IR that has crab cavities: the crab cavities
    grouped by their nearest IP, padded by ``pad`` of the window (at least 2 m)."""
    ips, crabs = _markers(table)
    if not len(crabs):
        return []
    groups: dict[str, list[float]] = {}
    ip_s = ips["s"].to_numpy() if len(ips) else np.array([])
    for _, r in crabs.iterrows():
        sc = float(r.s) - 0.5 * float(r.l)
        if len(ip_s):
            k = int(np.argmin(np.abs(ip_s - sc)))
            key = str(ips["name"].iloc[k])
            groups.setdefault(key, [float(ip_s[k])]).append(sc)
        else:
            groups.setdefault("crab cavities", []).append(sc)
    out = []
    for key, pts in groups.items():
        lo, hi = min(pts), max(pts)
        p = max(pad * (hi - lo), 2.0)
        out.append((key, lo - p, hi + p))
    return sorted(out, key=lambda w: w[1])


def plot_dispersion(table: pd.DataFrame, path: str | Path | None = None, title: str = "",
                    s_range: tuple[float, float] | None = None,
                    theta_c: float | None = None):
    """Crab dispersion ``zeta_x`` and momentum dispersion ``eta_x`` along ``s``.

    Left: the whole lattice (or ``s_range``); right: one zoom panel per IR with crab
    cavities (:func:`ir_windows`), names rotated so that they do not overlap. IPs and crab
    cavities marked. With ``theta_c`` (the HALF crossing angle [rad]) the head-on target
    ``zeta_x = -theta_c`` (paper Eq. headOnCollisionCondition) is drawn at each IP.

    Parameters
    ----------
    table : pandas.DataFrame
        From :func:`madcrab.dispersion` (``s zeta_x eta_x``).
    path : str or Path, optional
        PNG, PDF or SVG by the suffix.
    title : str
    s_range : (float, float), optional
    theta_c : float, optional
        Half crossing angle [rad].

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.figure import Figure

    for c in ("s", "zeta_x", "eta_x"):
        if c not in table:
            raise MadcrabError(f"plot_dispersion needs a dispersion table (no column {c!r})")
    table = _with_lengths(table)
    ips, crabs = _markers(table)
    windows = ir_windows(table)
    ncol = 1 + len(windows)
    fig = Figure(figsize=(8 + 3.2 * len(windows), 5.8), constrained_layout=True)
    gs = fig.add_gridspec(2, ncol, width_ratios=[2.5] + [1] * len(windows))
    rows = (("zeta_x", "tab:blue", r"$\zeta_x = \partial x/\partial z$ [rad]"),
            ("eta_x", "tab:red", r"$\eta_x = \partial x/\partial\delta$ [m]"))
    for col in range(ncol):
        top = None
        for row, (column, colour, label) in enumerate(rows):
            ax = fig.add_subplot(gs[row, col], sharex=top)
            top = top or ax
            xs, ys = _curve(table, column)
            ax.plot(xs, ys, color=colour, lw=1.2)
            ax.axhline(0.0, color="0.7", lw=0.6)
            _mark(ax, ips, crabs, labels=(row == 0 and col > 0))
            if column == "zeta_x" and theta_c is not None:
                for i, (_, r) in enumerate(ips.iterrows()):
                    ax.plot([r.s], [-theta_c], marker="_", ms=18, mew=2, color="k",
                            label=r"$-\theta_c$" if i == 0 else None)
                ax.axhline(-theta_c, color="k", lw=0.5, ls="-.")
            if col == 0:
                ax.set_ylabel(label)
                if s_range is not None:
                    ax.set_xlim(*s_range)
            else:
                name, lo, hi = windows[col - 1]
                ax.set_xlim(lo, hi)
                sel = (xs >= lo) & (xs <= hi) & np.isfinite(ys)
                if sel.any():
                    vlo, vhi = ys[sel].min(), ys[sel].max()
                    if column == "zeta_x" and theta_c is not None:
                        vlo, vhi = min(vlo, -theta_c), max(vhi, -theta_c)
                    span = max(vhi - vlo, 1e-12)
                    ax.set_ylim(vlo - 0.1 * span, vhi + 0.1 * span)
                if row == 0:
                    ax.set_title(f"IR of {name}", fontsize=9, pad=40)
            _include_zero(ax)
            if row == 1:
                ax.set_xlabel("s [m]")
            else:
                ax.tick_params(labelbottom=False)
        if col == 0 and (len(ips) or len(crabs) or theta_c is not None):
            top.legend(loc="best", fontsize=8)
    attrs = table.attrs
    info = f"mode {attrs.get('mode')}, method {attrs.get('method')}"
    if "q1" in attrs and "qs" in attrs:
        info += f", Q1 {attrs['q1']:.4f}, Q2 {attrs['q2']:.4f}, Qs {attrs['qs']:.4f}"
    fig.suptitle((title + "\n" if title else "") + info, fontsize=9)
    if path is not None:
        save(fig, path)
    return fig


def plot_survey(table: pd.DataFrame, path: str | Path | None = None, title: str = ""):
    """The machine footprint ``x`` against ``z`` of a :func:`madcrab.survey` table, IPs
    and crab cavities marked (and named)."""
    from matplotlib.figure import Figure

    for c in ("x", "z", "name", "keyword"):
        if c not in table:
            raise MadcrabError(f"plot_survey needs a survey table (no column {c!r})")
    fig = Figure(figsize=(7, 7), constrained_layout=True)
    ax = fig.add_subplot()
    ax.plot(table["z"], table["x"], color="tab:blue", lw=1.0, label="reference orbit")
    ips, crabs = _markers(table)
    if len(ips):
        ax.plot(ips["z"], ips["x"], "ko", ms=5, label="IP")
        for _, r in ips.iterrows():
            ax.annotate(r["name"], (r.z, r.x), fontsize=8, xytext=(4, 4),
                        textcoords="offset points")
    if len(crabs):
        ax.plot(crabs["z"], crabs["x"], "v", color="tab:brown", ms=6, label="crab cavity")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("z [m]")
    ax.set_ylabel("x [m]")
    ax.legend(loc="best", fontsize=8)
    ax.set_title(title or str(table.attrs.get("sequence", "")), fontsize=10)
    if path is not None:
        save(fig, path)
    return fig


#: scan outputs drawn against the scanned variable, with their axis labels
_SCAN_SIZES = (("sigma_x_eq", r"$\sigma_x$ [$\mu$m]", 1e6), ("sigma_y_eq",
               r"$\sigma_y$ [$\mu$m]", 1e6), ("luminosity_eq", r"$L$ [cm$^{-2}$s$^{-1}$]", 1e-4))
_SCAN_META = {"point", "index", "status", "error", "seed", "wall_time", "worker"}


def _scan_inputs(frame: pd.DataFrame) -> list[str]:
    """The scanned inputs: columns that vary and are neither metadata nor outputs."""
    out = []
    for c in frame.columns:
        if c in _SCAN_META or c.endswith(("__value", "__limit", "__margin", "__verdict")):
            continue
        if c in {"passed", "n_failed", "alive"} or c.endswith("_eq"):
            continue
        if frame[c].nunique(dropna=True) > 1:
            out.append(c)
    return out


def plot_scan(frame: pd.DataFrame, x: str | None = None, path: str | Path | None = None):
    """Paper-style figures of a scan (:func:`madcrab.scan.scan`'s table).

    - weak-strong / tracking scans: equilibrium ``sigma_x``, ``sigma_y`` (and luminosity)
      against ``x``, one curve per value of a second scanned input (e.g. the working
      point's case file);
    - ``check`` scans over one input: each criterion's margin (limit - value, in the
      criterion's unit, > 0 passes) against ``x``; over two inputs: a map of the number
      of failed criteria.

    Parameters
    ----------
    frame : DataFrame
        The scan's rows (points with ``status != "ok"`` are left out).
    x : str, optional
        The input on the x axis (default the first scanned one).
    path : str or Path, optional
        Where to save (format from the suffix: .png, .pdf, .svg).
    """
    from matplotlib.figure import Figure

    ok = frame[frame["status"] == "ok"] if "status" in frame else frame
    if ok.empty:
        raise MadcrabError("the scan has no finished point to plot")
    inputs = _scan_inputs(ok)
    if x is None:
        if not inputs:
            raise MadcrabError("the scan varies no input: nothing to plot against")
        x = inputs[0]
    if x not in ok:
        raise MadcrabError(f"no column {x!r} in the scan; scanned inputs: {inputs}")
    others = [c for c in inputs if c != x]
    sizes = [s for s in _SCAN_SIZES if s[0] in ok]
    margins = [c for c in ok.columns if c.endswith("__margin") and ok[c].notna().any()]
    if sizes:
        fig = Figure(figsize=(6.5, 3.2 * len(sizes)), constrained_layout=True)
        axes = fig.subplots(len(sizes), 1, sharex=True, squeeze=False)[:, 0]
        groups = ok.groupby(others[0]) if others else [(None, ok)]
        for ax, (col, label, scale) in zip(axes, sizes, strict=True):
            for key, g in groups:
                g = g.sort_values(x)
                name = None if key is None else f"{others[0]} = {Path(str(key)).stem}"
                ax.plot(g[x], g[col] * scale, "o-", ms=3, label=name)
            ax.set_ylabel(label)
            if others:
                ax.legend(fontsize=8)
        axes[-1].set_xlabel(x)
    elif len(inputs) >= 2 and x in inputs and "n_failed" in ok:
        y = others[0]
        table = ok.pivot_table(index=y, columns=x, values="n_failed", aggfunc="max")
        fig = Figure(figsize=(6.5, 5), constrained_layout=True)
        ax = fig.subplots()
        xs, ys = table.columns.to_numpy(float), table.index.to_numpy(float)
        mesh = ax.pcolormesh(xs, ys, table.to_numpy(float), shading="nearest",
                             cmap="RdYlGn_r", vmin=0)
        fig.colorbar(mesh, ax=ax, label="failed criteria")
        ax.set_xlabel(x)
        ax.set_ylabel(y)
        ax.set_title("check verdict (0 = PASS)")
    elif margins:
        fig = Figure(figsize=(7, 4.5), constrained_layout=True)
        ax = fig.subplots()
        g = ok.sort_values(x)
        for c in margins:
            limit = g[c.replace("__margin", "__limit")].abs().replace(0, np.nan)
            ax.plot(g[x], g[c] / limit, "o-", ms=3, label=c[: -len("__margin")])
        ax.axhline(0.0, color="k", lw=0.8)
        ax.set_xlabel(x)
        ax.set_ylabel("margin / |limit|  (> 0 passes)")
        ax.legend(fontsize=7)
    else:
        raise MadcrabError("the scan has neither sizes nor check margins to plot")
    if path is not None:
        save(fig, path)
    return fig
