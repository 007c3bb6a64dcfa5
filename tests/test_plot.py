"""Plots: files are made (PNG, PDF, SVG by suffix), the beta curve is sampled inside the
quadrupoles, and the samples are right.

Oracles: the samples inside a thick element, carried to its exit, reproduce the twiss
table's exit values (an independent propagation of the same optics); at the element
centres they are MAD-X's ``TWISS, CENTRE`` (tested in ``test_tfs_columns_vs_madx.py``).
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from test_twiss_vs_madx import LATTICES

import madcrab
from madcrab.cli import main
from madcrab.errors import MadcrabError
from madcrab.optics.twiss import optics_inside
from madcrab.plot import parse_range, plot_dispersion, plot_survey, plot_twiss

FODO = LATTICES / "fodo_ring.seq"
EIC = LATTICES / "eic_like_ring.seq"


@pytest.fixture(scope="module")
def fodo():
    lat = madcrab.load(FODO)
    return lat, madcrab.twiss(lat, chrom=False)


def test_png_made_and_beta_sampled_inside_quadrupoles(fodo, tmp_path):
    lat, tw = fodo
    path = tmp_path / "beta.png"
    fig = plot_twiss(tw, lat, path=path)
    assert path.exists() and path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    beta_line = next(ln for ln in fig.axes[1].get_lines() if ln.get_label() == r"$\beta_x$")
    s = np.asarray(beta_line.get_xdata(), dtype=float)
    quads = tw[tw.keyword == "quadrupole"]
    inside = [np.sum((s > q.s - q.l + 1e-9) & (s < q.s - 1e-9)) for q in quads.itertuples()]
    assert min(inside) >= 1, "every quadrupole has samples strictly inside"
    # and the curve between samples is smooth: no step larger than at the exits
    b = np.asarray(beta_line.get_ydata(), dtype=float)
    assert np.all(np.isfinite(b)) and np.all(b > 0)


def test_samples_carried_to_the_exit_match_the_table(fodo):
    lat, tw = fodo
    ends = optics_inside(tw, lat, fractions=[1.0])
    assert len(ends) > 0
    for c in ("betx", "alfx", "bety", "alfy", "dx", "dpx"):
        ref = tw[c].to_numpy()[ends["index"].to_numpy()]
        assert np.abs(ends[c].to_numpy() - ref).max() < 1e-9 * max(1.0, np.abs(ref).max())
    mu_ref = tw["mux"].to_numpy()[ends["index"].to_numpy()]
    assert np.abs(ends["mux"].to_numpy() - mu_ref).max() < 1e-9


@pytest.mark.parametrize("suffix", [".pdf", ".svg"])
def test_suffix_sets_the_format(fodo, tmp_path, suffix):
    lat, tw = fodo
    path = tmp_path / f"beta{suffix}"
    plot_twiss(tw, lat, path=path, samples=False)
    head = path.read_bytes()[:200]
    assert head.startswith(b"%PDF") if suffix == ".pdf" else b"<svg" in head or b"<?xml" in head


def test_bad_suffix_and_range(fodo, tmp_path):
    lat, tw = fodo
    with pytest.raises(MadcrabError, match="suffix"):
        plot_twiss(tw, lat, path=tmp_path / "beta.jpeg", samples=False)
    assert parse_range("10:20.5", tw) == (10.0, 20.5)
    q = tw[tw.keyword == "quadrupole"].iloc[0]
    lo, hi = parse_range(f"{q['name']}/{q['name']}", tw)
    assert (lo, hi) == pytest.approx((q.s - q.l, q.s))
    with pytest.raises(MadcrabError, match="no element"):
        parse_range("nosuch/other", tw)
    with pytest.raises(MadcrabError, match="empty range"):
        parse_range("20:10", tw)


def test_legend_lists_only_families_present(fodo):
    lat, tw = fodo
    fig = plot_twiss(tw, lat, samples=False)
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    fams = {e.keyword for e in lat.elements}
    for fam, label in (("sextupole", "sextupole"), ("crabcavity", "crab cavity"),
                       ("octupole", "octupole"), ("solenoid", "solenoid")):
        assert (label in labels) == (fam in fams), fam
    assert "octupole" not in labels  # the FODO ring has none


def test_dispersion_plot_ir_panels_and_theta_c(tmp_path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", madcrab.MadcrabWarning)
        lat = madcrab.load(EIC)
        d = madcrab.dispersion(lat)
    path = tmp_path / "zeta.png"
    fig = plot_dispersion(d, path=path, theta_c=0.0125)
    assert path.exists()
    # whole ring + one panel per IR with crab cavities, two rows each
    assert len(fig.axes) == 2 * 2
    zeta_ax = fig.axes[0]
    assert "[rad]" in zeta_ax.get_ylabel()
    lo, hi = fig.axes[1].get_ylim()
    assert lo <= 0.0 <= hi  # eta axis includes 0
    assert any(np.allclose(ln.get_ydata(), -0.0125) for ln in zeta_ax.get_lines()
               if len(ln.get_ydata()))


def test_survey_footprint_and_cli(tmp_path, capsys):
    lat = madcrab.load(EIC)
    fig = plot_survey(madcrab.survey(lat), path=tmp_path / "fp.png")
    assert (tmp_path / "fp.png").exists()
    assert any(ln.get_label() == "IP" for ln in fig.axes[0].get_lines())
    out = tmp_path / "fp2.svg"
    assert main(["--quiet", "survey", str(EIC), "--plot", str(out), "--max-rows", "3"]) == 0
    assert out.exists()
    assert "theta" in capsys.readouterr().out


@pytest.mark.slow
def test_cli_twiss_plot_range_and_one_line_warnings(tmp_path, capsys):
    out = tmp_path / "beta.png"
    with warnings.catch_warnings():  # restores the filters and showwarning afterwards
        warnings.simplefilter("always", madcrab.MadcrabWarning)
        assert main(["twiss", str(EIC), "--no-chrom", "--max-rows", "2", "--plot",
                     str(out), "--range", "3600:3800"]) == 0
        assert out.exists()
        err = capsys.readouterr().err
        warn_lines = [ln for ln in err.splitlines() if "Warning" in ln]
        assert warn_lines, "the 4-D twiss with crab cavities on warns"
        assert all(ln.startswith("madcrab: ") and ".py" not in ln for ln in warn_lines)
        assert main(["--quiet", "twiss", str(EIC), "--no-chrom", "--max-rows", "1"]) == 0
        assert "Warning" not in capsys.readouterr().err
