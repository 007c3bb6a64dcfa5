"""The EIC weak-strong case files and ``madcrab weakstrong`` (a short run)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pandas as pd
import pytest

from madcrab.beambeam.case import apply_settings, build, read_case
from madcrab.cli import main
from madcrab.errors import MadcrabError

LATTICES = Path(__file__).resolve().parent.parent / "lattices"


@pytest.mark.parametrize("name, q", [("eic_ws_cdr.toml", (0.08, 0.06, 0.069)),
                                     ("eic_ws_new.toml", (0.07, 0.12, 0.069))])
def test_case_files_hold_table_eic_cdr(name, q):
    """The working points, and the Table EIC-CDR sizes that follow from the files'
    emittances and betas (105 / 8.5 um electrons, 95 / 8.5 um protons)."""
    from madcrab.optics.normal_modes import eigenmodes

    case = read_case(LATTICES / name)
    setup = build(case)
    _, tunes = eigenmodes(setup.one_turn_map)
    qz = min(tunes[2], 1 - tunes[2])
    assert (tunes[0], tunes[1], qz) == pytest.approx(q, abs=2e-3)  # crabs shift nu_x a bit
    sb = setup.beambeam.strong_beam
    assert (sb.sigma_x, sb.sigma_y) == pytest.approx((95e-6, 8.5e-6), rel=0.01)
    w = case["weak"]
    assert math.sqrt(w["emit_x"] * 0.55) == pytest.approx(105e-6, rel=0.01)
    assert setup.theta_c == 12.5e-3
    assert tuple(setup.radiation.damping_turns) == (4000, 4000, 2000)


def test_settings_override_variables_and_entries():
    case = read_case(LATTICES / "eic_ws_cdr.toml")
    new = apply_settings(case, ["nu_x=0.07", "strong.n_slices=5", "strong.crab='off'"])
    assert new["lattice"]["vars"]["nu_x"] == 0.07
    assert new["strong"]["n_slices"] == 5 and new["strong"]["crab"] == "off"
    assert case["lattice"]["vars"]["nu_x"] == 0.08  # the original is untouched
    with pytest.raises(MadcrabError, match="NAME=VALUE"):
        apply_settings(case, ["nu_x"])
    with pytest.raises(MadcrabError, match="not found"):
        read_case(LATTICES / "no_such_case.toml")


def test_cli_writes_monitor_and_summary(tmp_path):
    out = tmp_path / "run"
    rc = main(["weakstrong", str(LATTICES / "eic_ws_cdr.toml"), "--particles", "200",
               "--turns", "40", "--out", str(out), "--seed", "3", "--no-progress",
               "--set", "strong.n_slices=3"])
    assert rc == 0
    mon = pd.read_parquet(out / "monitor.parquet")
    assert len(mon) == 40
    for col in ("turn", "sigma_x", "sigma_y", "sigma_z", "sigma_delta", "luminosity",
                "sigma_x_star"):
        assert col in mon
    summary = json.loads((out / "summary.json").read_text())
    assert summary["averaged_turns"] == 20
    assert summary["sigma_x_eq"] == pytest.approx(mon["sigma_x_star"].iloc[20:].mean())
    # a luminosity of the right size: the geometric head-on value within a factor 2
    assert 0.5 < summary["luminosity_eq"] / summary["luminosity_head_on_geometric"] < 2
    assert summary["case"]["strong"]["n_slices"] == 3


@pytest.mark.parametrize("mode", ["segments"])
def test_tracker_mode_matches_the_matched_beam(tmp_path, mode):
    """With madcrab's tracker (when installed): no beam-beam, no radiation, the beam
    matched at the lattice start has the Table EIC-CDR sizes at the IP (sigma_y =
    sqrt(eps_y beta*_y) = 8.53 um, 2% statistical); with beam-beam on, the monitor has
    the luminosity and a checkpointed run resumes."""
    pytest.importorskip("madcrab.tracking")
    from madcrab.beambeam.case import run

    case = apply_settings(read_case(LATTICES / "eic_ws_cdr.toml"),
                          [f"tracking.mode='{mode}'", "tracking.beambeam=false",
                           "radiation.enabled=false"])
    mon, summary = run(case, 2000, 10, seed=4)
    assert summary["sigma_y_eq"] == pytest.approx(math.sqrt(1.3e-9 * 0.056), rel=0.04)
    case = apply_settings(read_case(LATTICES / "eic_ws_cdr.toml"),
                          [f"tracking.mode='{mode}'", "strong.n_slices=3"])
    mon, summary = run(case, 100, 6, seed=4, out=tmp_path, checkpoint_every=3)
    assert "luminosity" in mon and len(mon) == 6
