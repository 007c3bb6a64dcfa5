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
