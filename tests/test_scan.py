"""Scans (``madcrab.scan``) on a Dask ``LocalCluster`` and in one process.

Oracles: ``check_ir`` called directly on a lattice with the same variables set (an
independent path through load, ``lattice.vars`` and the check); a serial run of the same
scan for the cluster runs, with and without a worker killed by its PID in the middle.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import madcrab
from madcrab.errors import MadcrabError
from madcrab.scan import ResultStore, grid_points, point_id, scan

LATTICES = Path(__file__).parent.parent / "lattices"
PHASE = LATTICES / "crab_ir_phase.seq"
GRID = {"dpsi_b": [0.0, 0.002, 0.004, 0.008], "dpsi_a": [0.0, -0.002, 0.003, 0.006]}
PARAMS = {"theta_c": 0.0125}
VOLATILE = ["wall_time", "worker"]


def _stable(frame: pd.DataFrame) -> pd.DataFrame:
    return frame.drop(columns=VOLATILE).reset_index(drop=True)


def test_grid_is_the_cartesian_product_in_order():
    pts = grid_points({"a": [1, 2], "b": [10, 20, 30]})
    assert [(p["a"], p["b"]) for p in pts] == [(1, 10), (1, 20), (1, 30), (2, 10),
                                               (2, 20), (2, 30)]
    assert grid_points([{"a": 1}, {"a": 5}]) == [{"a": 1}, {"a": 5}]
    ids = {point_id("base", "check", p) for p in pts}
    assert len(ids) == 6
    assert point_id("base", "check", pts[0]) != point_id("other", "check", pts[0])
    with pytest.raises(MadcrabError, match="no values"):
        grid_points({"a": []})
    with pytest.raises(MadcrabError, match="finite"):
        grid_points({"a": [float("nan")]})


def test_serial_check_scan_equals_check_ir_on_the_same_lattice(tmp_path):
    frame = scan(PHASE, GRID, run="check", client="serial", out=tmp_path, params=PARAMS)
    assert len(frame) == 16 and (frame["status"] == "ok").all()
    assert list(frame["index"]) == list(range(16))
    base = madcrab.load(PHASE)
    for _, row in frame.iloc[[0, 5, 15]].iterrows():
        base.vars["dpsi_b"] = row["dpsi_b"]
        base.vars["dpsi_a"] = row["dpsi_a"]
        report = madcrab.check_ir(base, **PARAMS)
        assert bool(row["passed"]) == report.passed
        for c in report.to_dict()["criteria"]:
            cols = [k for k in frame.columns if k.endswith("__verdict")]
            assert str(c["verdict"]) in set(row[cols])
        assert row["n_failed"] == sum(c.verdict == "FAIL" for c in report.criteria)
    # the phase error changes the verdict somewhere in the grid: the scan is not blind
    assert frame["passed"].nunique() == 2


def test_a_failing_point_is_recorded_and_the_scan_goes_on(tmp_path):
    # madcrab.scan is the package and, called, the scan function (the public API name)
    frame = madcrab.scan(PHASE, [{"dpsi_b": 0.0}, {"no_such_variable": 1.0},
                                 {"dpsi_b": 0.001}],
                         client="serial", out=tmp_path, params=PARAMS)
    assert list(frame["status"]) == ["ok", "error", "ok"]
    assert "no_such_variable" in frame.loc[1, "error"]
    assert "MadcrabError" in frame.loc[1, "error"]


def test_unknown_run_and_bad_base_fail_before_any_work(tmp_path):
    with pytest.raises(MadcrabError, match="unknown scan run"):
        scan(PHASE, GRID, run="nonsense", client="serial", out=tmp_path)
    with pytest.raises(MadcrabError, match="cannot read"):
        scan(tmp_path / "missing.seq", GRID, client="serial", out=tmp_path)


def _worker_pids(client) -> list[int]:
    return sorted(client.run(os.getpid).values())


@pytest.fixture(scope="module")
def serial_frame(tmp_path_factory):
    out = tmp_path_factory.mktemp("serial")
    return scan(PHASE, GRID, client="serial", out=out, params=PARAMS)


@pytest.fixture(scope="module")
def client():
    distributed = pytest.importorskip("dask.distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as c:
        yield c


@pytest.mark.slow
def test_local_cluster_runs_every_point_once_as_a_serial_run(tmp_path, serial_frame,
                                                             client):
    frame = scan(PHASE, GRID, client=client, out=tmp_path, params=PARAMS)
    pids = _worker_pids(client)
    assert len(frame) == 16 and frame["point"].is_unique
    assert len(list((tmp_path / "points").glob("*.parquet"))) == 16
    pd.testing.assert_frame_equal(_stable(frame), _stable(serial_frame))
    used = {int(w.rsplit(":", 1)[1]) for w in frame["worker"]}
    assert used <= set(pids)


@pytest.mark.slow
def test_killing_a_worker_mid_scan_still_gives_every_point_once(tmp_path, serial_frame,
                                                                client):
    grid = {**GRID, "factor": [0.1, 0.2]}  # 32 points: long enough to kill mid-way
    victim = _worker_pids(client)[0]
    result: dict = {}
    runner = threading.Thread(target=lambda: result.update(frame=scan(
        PHASE, grid, client=client, out=tmp_path, params=PARAMS)))
    runner.start()
    points = tmp_path / "points"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and len(list(points.glob("*.parquet"))) < 2:
        time.sleep(0.005)
    n_before = len(list(points.glob("*.parquet")))
    os.kill(victim, signal.SIGKILL)
    runner.join(timeout=300)
    assert not runner.is_alive()
    pids_after = _worker_pids(client)
    frame = result["frame"]
    assert n_before < 32, "the scan ended before the worker was killed"
    assert victim not in pids_after
    assert len(frame) == 32 and frame["point"].is_unique
    assert (frame["status"] == "ok").all()
    assert len(list((tmp_path / "points").glob("*.parquet"))) == 32
    serial = _stable(serial_frame)
    mine = _stable(frame[frame["factor"] == 0.1].drop(columns="factor"))
    cols = [c for c in serial.columns if c not in ("point", "index")]
    pd.testing.assert_frame_equal(mine[cols].reset_index(drop=True), serial[cols])


@pytest.mark.slow
def test_rerun_after_an_interrupted_scan_computes_only_the_missing_points(tmp_path):
    scan_file = tmp_path / "scan.toml"
    values = ", ".join(repr(float(v)) for v in np.linspace(0.0, 0.01, 24))
    scan_file.write_text(
        f'run = "check"\nfiles = ["{PHASE.as_posix()}"]\n'
        f'out = "{(tmp_path / "res").as_posix()}"\n'
        f"[params]\ntheta_c = 0.0125\n[grid]\ndpsi_b = [{values}]\n")
    proc = subprocess.Popen([sys.executable, "-m", "madcrab", "scan", str(scan_file),
                             "--scheduler", "serial"], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE)
    points = tmp_path / "res" / "points"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None and (
            not points.is_dir() or len(list(points.glob("*.parquet"))) < 3):
        time.sleep(0.005)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    done_before = ResultStore(tmp_path / "res").done()
    assert 3 <= len(done_before) < 24, "the scan was not interrupted mid-way"
    assert not list(points.glob("*.tmp")), "a half-written point was left behind"
    from madcrab.scan import run_scan_file

    frame = run_scan_file(scan_file, client="serial")
    assert frame.attrs["computed"] == 24 - len(done_before)
    assert len(frame) == 24 and frame["point"].is_unique
    again = run_scan_file(scan_file, client="serial")
    assert again.attrs["computed"] == 0
    pd.testing.assert_frame_equal(_stable(again), _stable(frame))
    fresh = scan(PHASE, {"dpsi_b": list(np.linspace(0.0, 0.01, 24))}, client="serial",
                 out=tmp_path / "fresh", params=PARAMS)
    pd.testing.assert_frame_equal(_stable(frame).drop(columns="point"),
                                  _stable(fresh).drop(columns="point"))


def test_weakstrong_points_equal_direct_runs_with_the_same_seed(tmp_path):
    """A weakstrong point is the case run with the point's variables and seed (direct
    call of madcrab.beambeam.case.run as the oracle)."""
    from madcrab.beambeam.case import read_case
    from madcrab.beambeam.case import run as run_case

    case = LATTICES / "eic_ws_cdr.toml"
    points = [{"case": str(case), "nu_x": 0.08}, {"case": str(case), "nu_x": 0.075}]
    frame = scan(LATTICES / "crab_ir_ideal.seq", points, run="weakstrong",
                 client="serial", out=tmp_path, params={"particles": 64, "turns": 6})
    assert (frame["status"] == "ok").all(), frame["error"].tolist()
    assert frame["seed"].nunique() == 2
    for _, row in frame.iterrows():
        c = read_case(case)
        c["lattice"].setdefault("vars", {})["nu_x"] = row["nu_x"]
        _, summary = run_case(c, particles=64, turns=6, seed=int(row["seed"]))
        assert row["sigma_x_eq"] == summary["sigma_x_eq"]
        assert row["luminosity_eq"] == summary["luminosity_eq"]
    assert frame.loc[0, "sigma_x_eq"] != frame.loc[1, "sigma_x_eq"]
