"""Tracking: every family's kernel is a symplectic map (numerical Jacobian) on and off
momentum and agrees with the element's linear map at small amplitude; the tracker's
plan equals element-by-element tracking; segments agree with the element tracker at
small amplitude; apertures; hooks; Parquet stream; resume bit for bit after a kill.

Oracles: the symplectic condition ``M^T J M = J`` (independent of the code), the
elements' linear maps (MAD-X-checked in ``test_element_maps_vs_madx.py``), and an
uninterrupted run for the resume test.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from madcrab import loads
from madcrab.beam import Beam
from madcrab.elements.base import element_class
from madcrab.symplectic import J6
from madcrab.tracking import Particles, Tracker
from madcrab.tracking.monitor import read_monitor

ROOT = Path(__file__).resolve().parents[1]
BEAM = Beam.from_madx({"particle": "electron", "energy": 10.0})
PROTON = Beam.from_madx({"particle": "proton", "energy": 5.0})

FAMILIES = [
    ("drift", dict(l=2.0)),
    ("quadrupole", dict(l=0.8, k1=0.3)),
    ("quadrupole", dict(l=0.8, k1=-0.5, tilt=0.2)),
    ("quadrupole", dict(l=0.5, k1=1e-4)),          # series branch
    ("sbend", dict(l=3.0, angle=0.05, k1=0.02, e1=0.01, e2=0.02)),
    ("rbend", dict(l=2.0, angle=0.03)),
    ("sextupole", dict(l=0.3, k2=12.0)),
    ("octupole", dict(l=0.3, k3=100.0)),
    ("multipole", dict(knl=[0.001, 0.02, 1.5, 10.0], ksl=[0.0, 0.01])),
    ("solenoid", dict(l=1.0, ks=0.2)),
    ("kicker", dict(l=0.5, hkick=1e-4, vkick=-2e-4)),
    ("crabcavity", dict(l=0.0, volt=5.0, freq=400.0, lag=0.0)),
    ("crabcavity", dict(l=1.0, volt=5.0, freq=400.0, lag=0.1, tilt=0.3)),
    ("rfcavity", dict(l=0.5, volt=20.0, freq=500.0, lag=0.4)),
    ("matrix", dict(rm11=1.0, rm12=2.0, rm21=0.0, rm22=1.0, rm33=1.0, rm44=1.0,
                    rm55=1.0, rm66=1.0, rm34=3.0)),
]


def _make(kind, params):
    return element_class(kind)(kind, **params)


#: kernels analytic in real coordinates (complex steps valid); the multipole families
#: use x + iy internally, so they get finite differences
COMPLEX_SAFE = {"drift", "quadrupole", "sbend", "rbend", "kicker", "crabcavity",
                "rfcavity", "matrix"}


def _jacobian(kernel, x0: np.ndarray, complex_step: bool = False, h: float = 1e-5
              ) -> np.ndarray:
    """Jacobian of ``kernel`` at ``x0``: by complex steps (exact to rounding), or central
    differences Richardson-extrapolated (error O(h^4); exact for the cubic kicks)."""
    if complex_step:
        c = np.tile(x0[:, None].astype(complex), (1, 6)) + 1e-30j * np.eye(6)
        kernel(c)
        return c.imag / 1e-30

    def jac(step):
        m = np.empty((6, 6))
        for j in range(6):
            c = np.tile(x0[:, None], (1, 2))
            c[j, 0] += step
            c[j, 1] -= step
            kernel(c)
            m[:, j] = (c[:, 0] - c[:, 1]) / (2 * step)
        return m
    return (4 * jac(h) - jac(2 * h)) / 3


@pytest.mark.parametrize("beam", [BEAM, PROTON], ids=["e10GeV", "p5GeV"])
@pytest.mark.parametrize("kind,params", FAMILIES, ids=[f"{k}{i}" for i, (k, _) in
                                                         enumerate(FAMILIES)])
@pytest.mark.parametrize("delta", [0.0, 3e-3])
def test_kernel_symplectic_and_linear(kind, params, delta, beam):
    """``M^T J M = J`` to 1e-10 for the Jacobian of every family's tracking kernel
    about an off-axis orbit, on and off momentum; at small amplitude on the reference
    (``x = 0`` at ``delta``) the Jacobian equals the element's linear map."""
    e = _make(kind, params)
    kernel = e.kernel(beam)
    x0 = np.array([1e-3, -2e-4, 5e-4, 1e-4, 3e-3, delta])
    m = _jacobian(kernel, x0, kind in COMPLEX_SAFE)
    scale = max(1.0, np.abs(m).max() ** 2)
    if kind != "matrix":
        assert np.abs(m.T @ J6 @ m - J6).max() < 1e-10 * scale
    if kind in ("sbend", "rbend") and delta:
        return   # off momentum the bend's linear map is MAD-X's TWISS model (madx_chromatic)
    ref = np.zeros(6)
    ref[5] = delta
    if kind in ("crabcavity", "rfcavity"):
        ref[5] = 0.0        # the cavity map is linearised about the reference
    # madx_chromatic=False: the Jacobian of what is tracked (MATRIX off momentum: its R on
    # the canonical momenta, as MAD-X's tracking; TWISS takes the probe's)
    lin = e.linear_map(beam, orbit=ref, madx_chromatic=False)
    m0 = _jacobian(kernel, ref, kind in COMPLEX_SAFE)
    assert np.abs(m0 - lin).max() < 1e-8 * max(1.0, np.abs(lin).max())


RING = """
beam, particle = electron, energy = 10;
kqf = 0.25; kqd = -0.25; ks = 2.0; vcc = 2.0; vrf = 10.0;
qf: quadrupole, l = 0.5, k1 := kqf;
qd: quadrupole, l = 0.5, k1 := kqd;
sf: sextupole, l = 0.2, k2 := ks;
b: sbend, l = 2.0, angle = 0.1;
cc: crabcavity, freq = 400, volt := vcc;
rf: rfcavity, freq = 500, volt := vrf, lag = 0.5, l = 0.4;
ip: marker;
ring: sequence, l = 40, refer = entry;
ip, at = 0;
qf, at = 2; sf, at = 3; b, at = 4; qd, at = 10; b, at = 12;
cc, at = 16;
qf, at = 20; sf, at = 21; b, at = 22; qd, at = 28; b, at = 30;
rf, at = 34; cc, at = 37;
endsequence;
"""


@pytest.fixture(scope="module")
def ring():
    return loads(RING).lattice if hasattr(loads(RING), "lattice") else loads(RING)


def _gauss(beam, n, seed=1, scale=1.0):
    rng = np.random.default_rng(seed)
    s = np.array([1e-4, 1e-5, 1e-4, 1e-5, 1e-2, 5e-4])[:, None] * scale
    return Particles.from_coords(beam, rng.normal(size=(6, n)) * s)


def test_plan_equals_element_by_element(ring):
    """The plan (kernels evaluated once, drifts merged) gives the same coordinates as
    calling every element's kernel in order (to rounding)."""
    p = _gauss(ring.beam, 50)
    ref = p.coords.copy()
    Tracker(ring, monitor_at=None).track(p, 2, monitor=False)
    for _ in range(2):
        for e in ring.elements:
            e.kernel(ring.beam)(ref)
    assert np.abs(p.coords - ref).max() < 1e-12 * np.abs(ref).max()


def test_segments_match_element_tracking_small_amplitude(ring):
    """At small amplitude (linear regime) the segment model follows the element
    tracker: the difference scales with the amplitude squared."""
    errs = []
    for scale in (1e-2, 1e-3):
        p = _gauss(ring.beam, 20, scale=scale)
        q = p.copy()
        Tracker(ring).track(p, 3, monitor=False)
        Tracker(ring, mode="segments").track(q, 3, monitor=False)
        errs.append(np.abs(p.coords - q.coords).max() / np.abs(p.coords).max())
    assert errs[1] < 0.2 * errs[0]
    assert errs[1] < 1e-3


def test_segments_pick_up_vars(ring):
    """A new tracker sees ``lattice.vars`` changes (the maps are built by the plan)."""
    def mats():
        return np.array([s.kernel.matrix for s in Tracker(ring, mode="segments").steps
                         if hasattr(s.kernel, "matrix")])
    m1 = mats()
    ring.vars["kqf"] = 0.26
    try:
        m2 = mats()
    finally:
        ring.vars["kqf"] = 0.25
    assert np.abs(m1 - m2).max() > 1e-4


def test_aperture_marks_lost_and_no_nan(ring):
    """Particles beyond 1 m (or non-finite) are marked lost with their turn and element;
    the others go on, finite."""
    p = _gauss(ring.beam, 10)
    p.px[3] = 0.2          # leaves the 1 m aperture within a few metres
    p.x[7] = 1e200         # overflows at the first quadrupole
    df = Tracker(ring).track(p, 3)
    assert not p.alive[3] and not p.alive[7]
    assert p.alive.sum() == 8
    assert p.lost_turn[3] == 1 and p.lost_element[3] >= 0
    assert np.isfinite(p.coords[:, p.alive]).all()
    assert df["n_alive"].iloc[-1] == 8    # the monitor (IP) sits at the start of the turn
    assert np.isfinite(df.drop(columns="turn").to_numpy()).all()


class _Counter:
    """An ``elements_at`` hook: counts calls, shifts px a little, reports a value."""

    def __init__(self):
        self.calls = 0
        self.rng = np.random.default_rng(5)

    def track(self, coords, beam, alive=None):
        self.calls += 1
        coords[1] += 1e-9 * self.rng.normal(size=coords.shape[1])

    def monitor_values(self):
        return {"calls": self.calls}


class _Kick(_Counter):
    """A hook whose state is only its random generator (saved in checkpoints)."""

    def track(self, coords, beam, alive=None):
        k = 1e-9 * self.rng.normal(size=coords.shape[1])
        self.last = float(k[0])
        coords[1] += k

    def monitor_values(self):
        return {"kick0": self.last}


@pytest.mark.parametrize("mode", ["element", "segments"])
def test_elements_at_hooks(ring, mode):
    h = _Counter()
    df = Tracker(ring, mode=mode, elements_at={"ip": [h]}).track(_gauss(ring.beam, 5), 4)
    assert h.calls == 4
    assert list(df["calls"]) == [1, 2, 3, 4]


def test_monitor_columns_and_parquet(ring, tmp_path):
    p = _gauss(ring.beam, 200)
    df = Tracker(ring, monitor_at="end").track(p, 5, out=tmp_path, chunk=2)
    for c in ("turn", "n_alive", "mean_x", "sigma_x", "sigma_px", "sigma_y", "sigma_py",
              "sigma_z", "sigma_delta", "xz", "xdelta", "emit_x", "emit_y", "emit_z"):
        assert c in df.columns
    assert list(df["turn"]) == [1, 2, 3, 4, 5]
    assert len(list((tmp_path / "monitor.parquet").glob("part-*.parquet"))) == 3
    back = read_monitor(tmp_path / "monitor.parquet")
    assert back.equals(df)
    # the last row against numpy on the particles themselves (monitor at the turn's end)
    assert df["sigma_x"].iloc[-1] == pytest.approx(p.x.std(), rel=1e-12)
    assert df["xdelta"].iloc[-1] == pytest.approx(np.cov(p.x, p.delta, bias=True)[0, 1],
                                                  rel=1e-10)


RESUME_SCRIPT = """
import sys, time, numpy as np
from madcrab import loads
from madcrab.tracking import Particles, Tracker
sys.path.insert(0, {tests!r})
from test_tracking import RING, _Kick
lat = loads(RING)
p = Particles.from_coords(lat.beam, np.random.default_rng(2).normal(size=(6, 300))
                          * np.array([1e-4, 1e-5, 1e-4, 1e-5, 1e-2, 5e-4])[:, None])
slow = sys.argv[2] == "slow"
def progress(turn, alive):
    if slow:
        time.sleep(0.05)
Tracker(lat, elements_at={{"ip": [_Kick()]}}).track(
    p, 60, out=sys.argv[1], checkpoint_every=10, resume=True, progress=progress)
"""


@pytest.mark.slow   # two processes, one killed (8 s)
def test_resume_after_kill_is_bit_identical(tmp_path):
    """A run killed by its PID after a checkpoint and resumed gives monitors identical
    bit for bit to an uninterrupted run (hook RNG state included)."""
    script = tmp_path / "run.py"
    script.write_text(RESUME_SCRIPT.format(tests=str(ROOT / "tests")))
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    full = tmp_path / "full"
    subprocess.run([sys.executable, str(script), str(full), "fast"], check=True, env=env,
                   timeout=300)
    part = tmp_path / "part"
    proc = subprocess.Popen([sys.executable, str(script), str(part), "slow"], env=env)
    ck = part / "checkpoint.npz"
    t0 = time.time()
    while time.time() - t0 < 200:
        if ck.exists():
            with np.load(ck) as d:
                if int(d["turn"]) >= 20:
                    break
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    with np.load(ck) as d:
        assert 20 <= int(d["turn"]) < 60
    subprocess.run([sys.executable, str(script), str(part), "fast"], check=True, env=env,
                   timeout=300)
    a = read_monitor(full / "monitor.parquet")
    b = read_monitor(part / "monitor.parquet")
    assert len(a) == 60
    assert a.equals(b)


def test_matched_beam_is_matched():
    """A beam from matched_beam has the BEAM emittances as eigen-emittances and its
    second moments are unchanged by one turn of the segment model (linear: the moments
    are invariant when matched), at the start of eic_like_ring (crab cavities on)."""
    from madcrab import load
    from madcrab.tracking import matched_beam
    lat = load(ROOT / "lattices" / "eic_like_ring.seq")
    p = matched_beam(lat, 40000, seed=4)
    df = Tracker(lat, mode="segments", monitor_at="end").track(p.copy(), 1)
    from madcrab.tracking.monitor import beam_moments
    m0 = beam_moments(p.coords)
    for k, ref in ((1, lat.beam.ex), (2, lat.beam.ey), (3, lat.beam.sigt * lat.beam.sige)):
        assert m0[f"emit_{k}"] == pytest.approx(ref, rel=0.03)   # statistical, 1/sqrt(n)
    for c in ("sigma_x", "sigma_px", "sigma_z", "sigma_delta", "emit_x"):
        assert df[c].iloc[0] == pytest.approx(m0[c], rel=1e-2)


MEMORY_SCRIPT = """
import resource, sys, numpy as np
from madcrab import load
from madcrab.tracking import Particles, Tracker
lat = load({lattice!r})
mode, turns = sys.argv[1], int(sys.argv[2])
c = np.random.default_rng(1).normal(size=(6, 10000)) * np.array(
    [1e-4, 1e-5, 1e-5, 1e-6, 1e-2, 5e-4])[:, None]
p = Particles.from_coords(lat.beam, c)
tr = Tracker(lat, mode=mode)
peak = []
def progress(turn, alive):
    peak.append(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)
tr.track(p, turns, progress=progress)
print(peak[(3 if mode == "element" else 50) - 1], peak[-1])
"""


@pytest.mark.slow
@pytest.mark.parametrize("mode,turns", [("segments", 300), ("element", 30)])
def test_memory_bounded(tmp_path, mode, turns):
    """10^4 particles: the process's peak memory (ru_maxrss, kB) grows by less than
    50 MB after the first turns (turn 50 to 300 in segments mode; turn 3 to 30 in
    element mode)."""
    script = tmp_path / "mem.py"
    script.write_text(MEMORY_SCRIPT.format(lattice=str(ROOT / "lattices" /
                                                       "eic_like_ring.seq")))
    out = subprocess.run([sys.executable, str(script), mode, str(turns)], check=True,
                         capture_output=True, text=True, timeout=600,
                         env={**os.environ, "PYTHONPATH": str(ROOT)})
    early, late = (int(v) for v in out.stdout.split()[-2:])
    assert late - early < 50_000
