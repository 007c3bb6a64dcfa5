"""Plots: the familiar beta functions and dispersion along ``s`` under the element layout.

Uses matplotlib's object API only (no global ``pyplot`` state besides creating the
figure), with the ``Agg`` backend when no display is needed.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from .errors import MadcrabError

#: element family -> (colour, height of its box in the layout strip)
LAYOUT_STYLE = {
    "sbend": ("tab:blue", 0.5), "rbend": ("tab:blue", 0.5),
    "quadrupole": ("tab:red", 0.9), "sextupole": ("tab:green", 0.6),
    "octupole": ("tab:purple", 0.5), "multipole": ("tab:olive", 0.4),
    "rfcavity": ("tab:orange", 0.7), "crabcavity": ("tab:brown", 0.7),
    "solenoid": ("tab:cyan", 0.6), "matrix": ("tab:gray", 0.5),
}
_FAMILY = {"hkicker": None, "vkicker": None, "kicker": None, "tkicker": None}


def _layout_rows(table: pd.DataFrame, lattice=None) -> list[tuple[float, float, str, float]]:
    """``(s_entry, length, family, sign)`` of the elements worth drawing."""
    rows = []
    elements = lattice.elements if lattice is not None else None
    base = [getattr(e, "keyword", "") for e in elements] if elements is not None else None
    for i, (kw, s, length) in enumerate(zip(table["keyword"], table["s"], table["l"], strict=True)):
        fam = str(base[i] if base is not None else kw).lower()
        if fam not in LAYOUT_STYLE:
            continue
        sign = 1.0
        if fam == "quadrupole" and elements is not None:
            k1 = float(getattr(elements[i], "k1", 0.0) or 0.0)
            sign = -1.0 if k1 < 0 else 1.0
        elif fam == "multipole" and elements is not None:
            knl = getattr(elements[i], "knl", None) or [0.0]
            if len(knl) > 1 and float(knl[1]) < 0:
                sign = -1.0
        rows.append((float(s) - float(length), float(length), fam, sign))
    return rows


def plot_twiss(table: pd.DataFrame, lattice=None, path: str | Path | None = None,
               title: str | None = None, dispersion: bool = True):
    """Beta functions (and horizontal dispersion) along ``s`` with the layout above.

    Parameters
    ----------
    table : pandas.DataFrame
        From :func:`madcrab.twiss` (``s betx bety dx``, or ``beta11 beta22`` for 6-D).
    lattice : Lattice, optional
        Gives the quadrupole polarity (boxes up for ``k1 > 0``, down for ``k1 < 0``).
    path : str or Path, optional
        Save the figure there (PNG, PDF, SVG ... by extension).
    title : str, optional
    dispersion : bool
        Draw ``dx`` on a second axis.

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib
    if path is not None:
        matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure
    from matplotlib.patches import Rectangle

    if "betx" in table:
        bx, by, lx, ly = "betx", "bety", r"$\beta_x$", r"$\beta_y$"
    elif "beta11" in table:
        bx, by, lx, ly = "beta11", "beta22", r"$\beta_{11}$", r"$\beta_{22}$"
    else:
        raise MadcrabError("plot_twiss needs a twiss table (betx/bety or beta11/beta22)")
    fig = Figure(figsize=(10, 5.5), constrained_layout=True)
    gs = fig.add_gridspec(2, 1, height_ratios=(1, 5))
    ax_lay = fig.add_subplot(gs[0])
    ax = fig.add_subplot(gs[1], sharex=ax_lay)
    s = table["s"].to_numpy()

    ax_lay.axhline(0.0, color="k", lw=0.6)
    for s0, length, fam, sign in _layout_rows(table, lattice):
        colour, height = LAYOUT_STYLE[fam]
        width = max(length, 1e-3 * (s[-1] - s[0] if len(s) > 1 else 1.0))
        if fam == "quadrupole" or (fam == "multipole" and sign != 1.0):
            y0, h = (0.0, height) if sign > 0 else (-height, height)
        else:
            y0, h = -height / 2, height
        ax_lay.add_patch(Rectangle((s0, y0), width, h, color=colour, lw=0))
    ax_lay.set_ylim(-1.05, 1.05)
    ax_lay.set_yticks([])
    ax_lay.tick_params(labelbottom=False)
    for side in ("top", "right", "left"):
        ax_lay.spines[side].set_visible(False)
    handles = [Rectangle((0, 0), 1, 1, color=c) for c, _ in
               (LAYOUT_STYLE[k] for k in ("sbend", "quadrupole", "sextupole", "rfcavity"))]
    ax_lay.legend(handles, ["bend", "quad (up: focusing)", "sextupole", "RF"], ncol=4,
                  fontsize=7, loc="upper right", frameon=False,
                  bbox_to_anchor=(1.0, 1.45))

    ax.plot(s, table[bx], color="tab:blue", lw=1.2, label=lx)
    ax.plot(s, table[by], color="tab:red", lw=1.2, label=ly)
    ax.set_xlabel("s [m]")
    ax.set_ylabel(r"$\beta$ [m]")
    ax.set_xlim(s[0] - (table["l"].iloc[0] if len(s) else 0), s[-1])
    lines = ax.get_lines()
    if dispersion and "dx" in table:
        ax2 = ax.twinx()
        ax2.plot(s, table["dx"], color="tab:green", lw=1.0, ls="--", label=r"$D_x$")
        ax2.set_ylabel(r"$D_x$ [m] (MAD-X: per $p_t$)")
        lines = lines + ax2.get_lines()
    ax.legend(lines, [ln.get_label() for ln in lines], loc="upper left", fontsize=8)
    attrs = table.attrs
    if title is None:
        title = str(attrs.get("sequence", "") or "")
        if "q1" in attrs:
            title += f"   Q1 = {attrs['q1']:.4f}, Q2 = {attrs['q2']:.4f}"
        if np.isfinite(attrs.get("dq1", np.nan)):
            title += f", Q1' = {attrs['dq1']:.2f}, Q2' = {attrs['dq2']:.2f}"
    fig.suptitle(title.strip(), fontsize=10)
    if path is not None:
        fig.savefig(path, dpi=130)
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
        fig.savefig(path, dpi=130)
    return fig
