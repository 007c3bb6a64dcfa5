"""Render every madcrab figure for a talk, from the repository's example lattices.

    python examples/plots_talk.py [OUTDIR]

Writes (PNG; change the suffix for PDF or SVG):
- ``beta_fodo.png``: beta functions and dispersion of ``lattices/fodo_ring.seq``,
  sampled inside the thick elements, element layout above;
- ``beta_eic_ir.png``: the same for the IR of ``lattices/eic_like_ring.seq``
  (``--range`` style window), IP and crab cavities marked;
- ``zeta_eic.png``: crab dispersion zeta_x and momentum dispersion eta_x, one zoom panel
  per IR, the head-on target ``zeta_x = -theta_c`` (theta_c = 12.5 mrad, half angle);
- ``survey_eic.png``: the footprint of the EIC-like ring.
"""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

import madcrab
from madcrab.plot import parse_range, plot_dispersion, plot_survey, plot_twiss

HERE = Path(__file__).resolve().parent.parent / "lattices"


def main(outdir: str = ".") -> None:
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    warnings.simplefilter("ignore", madcrab.MadcrabWarning)
    fodo = madcrab.load(HERE / "fodo_ring.seq")
    plot_twiss(madcrab.twiss(fodo), fodo, path=out / "beta_fodo.png")
    eic = madcrab.load(HERE / "eic_like_ring.seq")
    tw = madcrab.twiss(eic, chrom=False)
    s_end = float(tw.s.iloc[-1])
    plot_twiss(tw, eic, path=out / "beta_eic_ir.png",
               s_range=parse_range(f"{s_end - 260}:{s_end}", tw))
    plot_dispersion(madcrab.dispersion(eic), path=out / "zeta_eic.png", theta_c=0.0125,
                    title="eic_like_ring.seq")
    plot_survey(madcrab.survey(eic), path=out / "survey_eic.png")
    for name in ("beta_fodo", "beta_eic_ir", "zeta_eic", "survey_eic"):
        print(out / f"{name}.png")


if __name__ == "__main__":
    main(*sys.argv[1:])
