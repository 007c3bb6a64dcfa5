"""The weak-strong example scripts' shared store (``examples/ws_common.py``): a scan that
is stopped goes on where it stopped, gives the same numbers as one that was not, and
never reuses points of a run of another size."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples"))

import ws_common  # noqa: E402


def test_run_points_resumes_and_skips_finished_points(tmp_path, monkeypatch):
    calls = []

    def compute(p):
        calls.append(p["a"])
        if p["a"] == 2 and len(calls) == 2:
            raise KeyboardInterrupt  # the run is stopped during its second point
        return {"square": p["a"] ** 2}

    points = [{"a": 1}, {"a": 2}, {"a": 3}]
    store = tmp_path / "scan.json"
    with pytest.raises(KeyboardInterrupt):
        ws_common.run_points(store, points, compute, n=10)
    out = ws_common.run_points(store, points, compute, n=10)
    assert calls == [1, 2, 2, 3]        # point 1 is not computed again
    assert [r["square"] for r in out] == [1, 4, 9]
    # another run size: nothing is reused
    ws_common.run_points(store, points, compute, n=20)
    assert calls[4:] == [1, 2, 3]
    monkeypatch.setattr(ws_common, "SEED", ws_common.SEED + 1)
    ws_common.run_points(store, points, compute, n=20)
    assert calls[7:] == [1, 2, 3]


def test_resumed_point_is_the_same_run():
    """A point computed again (what a resumed scan would do) gives the same numbers bit for
    bit: the seed fixes the particles and the quantum excitation."""
    runs = [ws_common.run_case("eic_ws_cdr.toml", ["tracking.threads=1"], 20, turns=4)[1]
            for _ in range(2)]
    for key in ("sigma_x_eq", "sigma_y_eq", "luminosity_eq"):
        assert runs[0][key] == runs[1][key]
    threads2 = ws_common.run_case("eic_ws_cdr.toml", ["tracking.threads=2"], 20, turns=4)[1]
    assert threads2["sigma_x_eq"] == runs[0]["sigma_x_eq"]
