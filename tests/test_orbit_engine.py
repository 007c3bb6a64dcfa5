"""The compiled closed-orbit engine (:class:`madcrab.tracking.orbit.OrbitPlan`, numba)
against the elements' own ``orbit_step`` called one by one (``engine="numpy"``).

The oracle is the NumPy path, which the MAD-X TWISS tests check (the thick sextupole's
second-order orbit map, the bends' second-order terms, RF in 6-D and at fixed
momentum); this test shows that running each element's
:meth:`~madcrab.elements.base.Element.orbit_ops` compiled changes nothing: on a ring
with every family (solenoid and MATRIX have no operations: they are called in between),
over generated start orbits (below and above the 1e-7 threshold of the bends'
second-order terms), in 6-D and at fixed momentum, and in the whole ``twiss``. The big
corpus rings of the Twiss-against-MAD-X tests (slow) take the compiled engine too.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import madcrab
from madcrab import loads
from madcrab.errors import MadcrabError
from madcrab.tracking import _jit, orbit
from madcrab.tracking.orbit import orbit_plan, track_orbit

# slow: the first use of the orbit engine in a fresh installation compiles it (15-20 s)
pytestmark = [pytest.mark.skipif(not _jit.AVAILABLE, reason="numba is not installed"),
              pytest.mark.slow]

# the tracking engine's ring of every family (solenoid and MATRIX cut the compiled runs),
# with a thick sextupole and an octupole that kick, and a skew tilted sextupole
RING = """
beam, particle = electron, energy = 10;
qf: quadrupole, l = 0.5, k1 = 0.25;
qd: quadrupole, l = 0.5, k1 = -0.25;
qt: quadrupole, l = 0.3, k1 = 0.4, tilt = 0.1;
sf: sextupole, l = 0.2, k2 = 8.0;
sk: sextupole, l = 0.3, k2 = 2.0, k2s = 0.5, tilt = 0.1;
oc: octupole, l = 0.2, k3 = 50.0;
mp: multipole, knl = {0.0, 0.01, 0.5, 3.0}, ksl = {0.0, 0.002};
b: sbend, l = 2.0, angle = 0.1, e1 = 0.02, e2 = 0.03, k1 = 0.01, hgap = 0.02, fint = 0.5;
bt: sbend, l = 1.0, angle = 0.02, tilt = 0.05, k2 = 0.3;
rb: rbend, l = 1.0, angle = 0.03;
bk: sbend, l = 1.0, angle = 0.02, ktap = 0.003, e1 = 0.01;
bz: rbend, l = 1.0, angle = 0.02, k0 = 0.021, tilt = 0.02;
hk: hkicker, l = 0.2, kick = 1e-4;
vk: vkicker, kick = -2e-4;
sol: solenoid, l = 0.5, ks = 0.05;
mx: matrix, rm11 = 1, rm22 = 1, rm33 = 1, rm44 = 1, rm55 = 1, rm66 = 1, rm12 = 0.1;
cc: crabcavity, freq = 400, volt = 2.0, tilt = 0.02;
rf: rfcavity, freq = 500, volt = 10.0, lag = 0.45, l = 0.4;
ip: marker;
ring: sequence, l = 50, refer = entry;
ip, at = 0;
qf, at = 2; sf, at = 3; b, at = 4; qd, at = 10; b, at = 12; qt, at = 15;
cc, at = 16; oc, at = 17; mp, at = 18;
qf, at = 20; sk, at = 21; b, at = 22; qd, at = 28; b, at = 30; hk, at = 33;
rf, at = 34; qf, at = 35; qd, at = 36; vk, at = 37; bt, at = 38; rb, at = 40;
sol, at = 42; mx, at = 43; qf, at = 44; bk, at = 45; cc, at = 47; bz, at = 48;
endsequence;
"""

# a stable ring of the same families (the one above is for tracking, not periodic
# optics) with a 1-2 cm orbit from the kicker
TWISS_RING = """
beam, particle = electron, energy = 10;
qf: quadrupole, l = 0.5, k1 = 0.2;
qd: quadrupole, l = 0.5, k1 = -0.2;
qt: quadrupole, l = 0.3, k1 = 0.01, tilt = 0.1;
sx: sextupole, l = 0.3, k2 = 2.0, k2s = 0.5, tilt = 0.1;
oc: octupole, l = 0.2, k3 = 50.0;
mp: multipole, knl = {0.0, 0.001, 0.5, 3.0}, ksl = {0.0, 0.0002};
b: sbend, l = 1.0, angle = 0.02, e1 = 0.01, e2 = 0.005, k1 = 0.001, k2 = 0.1, hgap = 0.02,
   fint = 0.5;
rb: rbend, l = 1.0, angle = 0.01, tilt = 0.05;
bk: sbend, l = 1.0, angle = 0.01, ktap = 0.002;
kk: kicker, hkick = 8e-4, vkick = 8e-4;
sol: solenoid, l = 0.5, ks = 0.01;
mx: matrix, rm11 = 1, rm22 = 1, rm33 = 1, rm44 = 1, rm55 = 1, rm66 = 1, rm12 = 0.1,
    rm34 = 0.1;
rf: rfcavity, freq = 500, volt = 10.0, lag = 0.45, l = 0.4;
ring: sequence, l = 40, refer = entry;
qf, at = 0; b, at = 2; sx, at = 6; oc, at = 7; mp, at = 8; qd, at = 10; qt, at = 12;
rb, at = 14; sol, at = 16; qf, at = 20; kk, at = 23; mx, at = 25; rf, at = 27;
qd, at = 30; b, at = 33; bk, at = 36;
endsequence;
"""


@pytest.fixture(scope="module")
def ring():
    return loads(RING)


def test_plan_calls_the_families_without_operations(ring):
    """Only the families without operations are called on momentum: bends with a field
    error (KTAP, K0) too are compiled, their MAD-X orbit map taken from a table."""
    plan = orbit_plan(ring, "numba")
    called = {ring.elements[i].keyword for kind, i in plan.parts[True] if kind == "call"}
    assert called == {"solenoid", "matrix"}
    # off momentum the bends' TWISS orbit (tmbend at deltap) is their own orbit_step
    off = {ring.elements[i].keyword for kind, i in plan.parts[False] if kind == "call"}
    assert off == {"solenoid", "matrix", "sbend", "rbend"}
    assert (plan.te_of >= 0).sum() == sum(e.keyword in ("sbend", "rbend") for e in ring)
    assert orbit_plan(ring, "numpy") is None
    with pytest.raises(MadcrabError, match="engine"):
        orbit_plan(ring, "fortran")


@settings(max_examples=40, deadline=None)
@given(scale=st.sampled_from([1e-9, 1e-5, 3e-3]), fixed=st.booleans(),
       seed=st.integers(0, 2**32 - 1))
def test_compiled_orbit_equals_orbit_steps(ring, scale, fixed, seed):
    """Entrance orbits at every element: compiled = NumPy to 1e-13 of each
    coordinate's scale (three particles, momenta up to 1e-3)."""
    rng = np.random.default_rng(seed)
    start = rng.normal(size=(6, 3)) * np.array([1, 0.1, 1, 0.1, 10, 0.3])[:, None] * scale
    a = track_orbit(ring, start, fixed_momentum=fixed, engine="numba")
    b = track_orbit(ring, start, fixed_momentum=fixed, engine="numpy")
    assert a.shape == b.shape == (len(ring) + 1, 6, 3)
    tol = 1e-13 * np.abs(b).max(axis=(0, 2))[None, :, None] + 1e-300
    assert (np.abs(a - b) <= tol).all(), np.abs(a - b).max(axis=(0, 2))
    if fixed:
        assert (a[:, 4:6] == start[None, 4:6]).all()


def test_plan_follows_parameter_changes(ring):
    """A changed strength (or a rebuilt plan for the same elements) is seen."""
    lat = loads(RING)
    start = np.array([1e-3, 0.0, -1e-3, 0.0, 0.0, 0.0])
    before = track_orbit(lat, start, engine="numba")
    assert orbit_plan(lat, "numba") is orbit_plan(lat, "numba")  # kept
    lat["hk"].kick = 3e-4
    after = track_orbit(lat, start, engine="numba")
    assert np.abs(after - before).max() > 1e-5
    assert np.allclose(after, track_orbit(lat, start, engine="numpy"), rtol=0, atol=1e-15)


@settings(max_examples=20, deadline=None)
@given(scale=st.sampled_from([1e-9, 1e-5, 3e-3]), fixed=st.booleans(),
       seed=st.integers(0, 2**32 - 1))
def test_native_entry_point_is_numbas_engine(ring, scale, fixed, seed):
    """The orbit engine's machine code loaded by llvmlite (:func:`_jit.run_orbit`) and
    :func:`_jit._run_orbit` called through numba's dispatcher give the same orbits bit
    for bit, on every compiled run of the ring (three particles, momenta up to 1e-3)."""
    plan = orbit_plan(ring, "numba")
    _jit._ensure_compiled("orbit")
    rng = np.random.default_rng(seed)
    start = rng.normal(size=(6, 3)) * np.array([1, 0.1, 1, 0.1, 10, 0.3])[:, None] * scale
    for kind, item in plan.programs(fixed, True):
        if kind != "ops":
            continue
        got = []
        for run in ("native", "numba"):
            coords = start.copy()
            out = np.zeros((len(ring) + 1, 6, 3))
            args = (plan.te_of, plan.te, *plan._no_affine, fixed, coords[4:6].copy(), out)
            if run == "native":
                _jit.run_orbit(coords, item, *args)
            else:
                _jit._run_orbit(coords, item.codes, item.params, item.check, item.slots,
                                item.ref_ptr, item.ref_slots, *args,
                                np.empty((max(len(item.slots), 1), 6)))
            got.append((coords, out))
        assert np.array_equal(got[0][0], got[1][0])
        assert np.array_equal(got[0][1], got[1][1])
        assert np.abs(got[0][1]).max() > 0


def test_native_entry_point_loads_without_numba(ring, tmp_path):
    """Once its machine code is kept, a fresh process takes the orbit engine without
    importing numba, and its orbit is this process's bit for bit."""
    import json
    import subprocess
    import sys
    from pathlib import Path

    start = [1e-3, 1e-5, -1e-3, 0.0, 0.0, 2e-4]
    here = track_orbit(ring, np.array(start), engine="numba")
    assert _jit._native_path().exists()
    code = (
        "import json, sys\nimport numpy as np\nfrom madcrab import loads\n"
        "from madcrab.tracking.orbit import track_orbit\n"
        f"ring = loads({RING!r})\n"
        f"out = track_orbit(ring, np.array({start!r}), engine='numba')\n"
        "print(json.dumps({'numba': 'numba' in sys.modules,\n"
        "                  'llvmlite': 'llvmlite' in sys.modules, 'orbit': out.tolist()}))\n")
    root = Path(madcrab.__file__).resolve().parent.parent
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=300, cwd=tmp_path,
                         env={**__import__("os").environ, "PYTHONPATH": str(root)})
    assert res.returncode == 0, res.stderr
    got = json.loads(res.stdout.strip().splitlines()[-1])
    assert got["numba"] is False
    # with the shared library (a C compiler here) llvmlite is not loaded either
    shared = _jit._shared_path()
    assert got["llvmlite"] is not (shared is not None and shared.exists())
    assert np.array_equal(np.array(got["orbit"]), here)


def _engine_orbits(address, ring, start):
    """The orbit engine at ``address`` run on every compiled run of ``ring`` at fixed
    momentum and in 6-D: the exit coordinates and the orbits."""
    import ctypes

    types = [ctypes.c_int64 if c == "i" else ctypes.c_void_p for c in _jit.ORBIT_ARGTYPES]
    engine = ctypes.CFUNCTYPE(None, *types)(address)
    plan = orbit_plan(ring, "numba")
    got = []
    for fixed in (True, False):
        for kind, item in plan.programs(fixed, True):
            if kind != "ops":
                continue
            coords = start.copy()
            out = np.zeros((len(ring) + 1, 6, start.shape[1]))
            saved = _jit._orbit_native
            _jit._orbit_native = engine
            try:
                _jit.run_orbit(coords, item, plan.te_of, plan.te, *plan._no_affine, fixed,
                               coords[4:6].copy(), out)
            finally:
                _jit._orbit_native = saved
            got += [coords, out]
    return got


def test_shared_library_is_the_kept_objects_engine(ring):
    """The shared library linked by the C compiler (position-independent code emitted
    from numba's module) and the object file loaded by llvmlite (numba's own machine
    code) give the same orbits bit for bit."""
    from madcrab._jit_cache import load_native, load_shared

    _jit.orbit_engine()
    shared = _jit._shared_path()
    if shared is None or not shared.exists():
        pytest.skip("no C compiler or no /proc/cpuinfo: the object file is the engine")
    rng = np.random.default_rng(7)
    start = rng.normal(size=(6, 4)) * np.array([1e-3, 1e-4, 1e-3, 1e-4, 1e-2, 3e-4])[:, None]
    a = _engine_orbits(load_shared(shared), ring, start)
    b = _engine_orbits(load_native(_jit._native_path()), ring, start)
    assert len(a) == len(b) > 0
    for x, y in zip(a, b, strict=True):
        assert np.array_equal(x, y)
    assert np.abs(a[1]).max() > 0


def test_shared_library_link_and_load_refusals(tmp_path, monkeypatch):
    """No compiler, a compiler that fails, a symbol that is not a name, no object: no
    library is written (False); a missing or foreign file does not load (None); the
    processor's key follows its instruction sets and is None without /proc/cpuinfo."""
    from madcrab._jit_cache import host_key, link_shared, load_shared

    obj = _jit._native_path()
    _jit.orbit_engine()
    data = obj.read_bytes().partition(b"\n")[2]
    target = tmp_path / "engine.so"
    monkeypatch.setenv("CC", "false")
    assert link_shared(target, "cfunc.entry", data) is False
    monkeypatch.setenv("CC", str(tmp_path / "no-such-compiler"))
    assert link_shared(target, "cfunc.entry", data) is False
    monkeypatch.delenv("CC")
    assert link_shared(target, 'x"); system("', data) is False
    assert link_shared(target, "cfunc.entry", None) is False
    assert not target.exists() and not list(tmp_path.glob("*.tmp"))
    assert load_shared(tmp_path / "missing.so") is None
    (tmp_path / "bad.so").write_bytes(b"not a library")
    assert load_shared(tmp_path / "bad.so") is None
    cpu = "processor\t: 0\nvendor_id\t: X\nmodel name\t: Y\ncpu MHz\t: 1000\nflags\t: a b\n"
    for name, text in (("a", cpu), ("b", cpu.replace("1000", "2000")),
                       ("c", cpu.replace("a b", "a b avx512f"))):
        (tmp_path / name).write_text(text + "\nprocessor\t: 1\nflags\t: other\n")
    keys = [host_key([], tmp_path / name) for name in "abc"]
    assert keys[0] == keys[1] != keys[2]   # the clock does not count, the flags do
    assert host_key([], tmp_path / "none") is None


def test_kept_machine_code_of_other_processors_stays_beside_this_ones():
    """One installation shared by the nodes of a cluster whose processors differ: each
    keeps its own object file (named by its native key) in the folder of the engine's
    sources, and none removes the others'. A folder of earlier sources is removed."""
    _jit.orbit_engine()
    mine = _jit._native_path()
    assert mine.exists() and mine.name.startswith("orbit-") and mine.suffix == ".o"
    other = mine.with_name("orbit-0123456789abcdef.o")   # another node's processor
    stale = mine.parent.with_name("native-0000000000000000")   # earlier sources
    other.write_bytes(b"symbol\nobject")
    stale.mkdir(exist_ok=True)
    try:
        again = _jit._native_path()
        assert again == mine and mine.exists()
        assert other.exists()
        assert not stale.exists()
    finally:
        other.unlink(missing_ok=True)


def test_native_loader_refuses_what_it_cannot_link(tmp_path):
    """No file, a file that is not an ELF object: None (the caller compiles). The kept
    object's undefined symbols are the process's (libm, Python's C API) or numba's
    runtime ones, which only its exception and deallocation paths name."""
    from madcrab._jit_cache import _undefined_symbols, load_native

    assert load_native(tmp_path / "missing.o") is None
    bad = tmp_path / "bad.o"
    bad.write_bytes(b"symbol\nnot an object file")
    assert load_native(bad) is None
    _jit.orbit_engine()
    obj = _jit._native_path().read_bytes().partition(b"\n")[2]
    names = _undefined_symbols(obj)
    assert names and any(n.startswith("Py") for n in names)
    import llvmlite.binding as llvm
    assert all(llvm.address_of_symbol(n) or n.startswith(("numba_", "NRT_"))
               for n in names)


@pytest.mark.parametrize("method", ["4d", "6d"])
def test_twiss_with_compiled_orbit_equals_numpy(method, monkeypatch):
    """The whole twiss (closed orbits, chromaticity, 6-D optics) with the compiled
    orbit engine and with the NumPy one."""
    import warnings

    ring = loads(TWISS_RING)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        monkeypatch.setattr(orbit, "COMPILED_MIN_ELEMENTS", 10**9)
        a = madcrab.twiss(ring, method=method)
        monkeypatch.setattr(orbit, "COMPILED_MIN_ELEMENTS", 0)
        b = madcrab.twiss(ring, method=method)
    num = [c for c in a.columns if a[c].dtype.kind == "f"]
    assert len(num) > 10
    for c in num:
        x, y = a[c].to_numpy(), b[c].to_numpy()
        assert np.allclose(x, y, rtol=1e-10, atol=1e-12 * max(1.0, np.abs(x).max())), c
    for k in ("q1", "q2", "dq1", "dq2", "qs"):
        if k in a.attrs:
            assert a.attrs[k] == pytest.approx(b.attrs[k], rel=1e-9, abs=1e-12), k


def test_parameter_memo_lives_for_one_computation():
    """Within ``fixed_parameters`` the maps about two orbits are those computed without
    it (bit for bit); a strength changed between two twiss calls is seen by the second
    (the memo does not outlive the call), as by a lattice loaded with it."""
    import warnings

    from madcrab.elements._core import fixed_parameters
    from madcrab.optics.maps import element_maps

    lat = loads(TWISS_RING)
    rng = np.random.default_rng(1)
    orbits = [rng.normal(size=(len(lat), 6)) * 1e-3 for _ in range(2)]
    plain = [element_maps(lat, orbits=o) for o in orbits]
    with fixed_parameters():
        memo = [element_maps(lat, orbits=o) for o in orbits]
    for a, b in zip(plain, memo, strict=True):
        assert np.array_equal(a, b)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        before = madcrab.twiss(lat)
        for e in lat.elements:
            if e.name in ("qf", "b", "mp"):
                if e.name == "qf":
                    e.k1 = 0.21
                elif e.name == "b":
                    e.k1 = 0.003
                else:
                    e.knl = [0.0, 0.002, 0.5, 3.0]
        after = madcrab.twiss(lat)
        fresh = madcrab.twiss(loads(TWISS_RING.replace("k1 = 0.2;", "k1 = 0.21;")
                                    .replace("k1 = 0.001", "k1 = 0.003")
                                    .replace("knl = {0.0, 0.001", "knl = {0.0, 0.002")))
    assert abs(after.attrs["q1"] - before.attrs["q1"]) > 1e-3
    for k in ("q1", "q2", "dq1", "dq2"):
        assert after.attrs[k] == pytest.approx(fresh.attrs[k], rel=1e-12), k
    assert np.allclose(after["betx"], fresh["betx"], rtol=1e-12)


def test_native_runtime_stub_says_why_it_stops(tmp_path):
    """What stands in for numba's runtime in the kept machine code (reached only if the
    engine raised or freed numba memory, which it does not) writes what happened and
    aborts: run alone in a fresh process, it must say so on stderr and end by SIGABRT."""
    import signal
    import subprocess
    import sys
    from pathlib import Path

    _jit.orbit_engine()   # the machine code is kept
    loaders = {"object": (
        "from madcrab._jit_cache import _ENGINE, load_native\n"
        "assert load_native(_jit._native_path())\n"
        "stub = _ENGINE[0].get_function_address('madcrab_native_unreachable')\n")}
    shared = _jit._shared_path()
    if shared is not None and shared.exists():   # the C compiler's library, and its stubs
        loaders["shared library"] = (
            "lib = ctypes.CDLL(str(_jit._shared_path()))\n"
            "stub = ctypes.cast(lib.NRT_Free, ctypes.c_void_p).value\n")
    root = Path(madcrab.__file__).resolve().parent.parent
    for which, load in loaders.items():
        code = ("import ctypes\nfrom madcrab.tracking import _jit\n" + load
                + "assert stub\nctypes.CFUNCTYPE(None)(stub)()\nprint('not reached')\n")
        res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                             timeout=300, cwd=tmp_path,
                             env={**__import__("os").environ, "PYTHONPATH": str(root)})
        assert res.returncode == -signal.SIGABRT, (which, res.returncode, res.stderr)
        assert "called numba's runtime" in res.stderr, which
        assert "not reached" not in res.stdout, which


@settings(max_examples=60, deadline=None)
@given(rows=st.lists(st.tuples(*[st.sampled_from([0.0, -0.0, 1.5, -2.0, 1e-300,
                                                    float("nan"), float("inf")])] * 4),
                     max_size=40))
def test_body_slots_are_numbered_as_a_dict_of_tuples_numbers_them(rows):
    """The plane-function slots of a program's bodies: each (strength, length) key's
    number in order of first appearance, keys equal as floats (``-0.0 == 0.0``, a NaN
    equal to no other key), as numbering them in a dict of tuples does (the rule the
    vectorised :func:`_jit._first_use_numbers` must keep)."""
    from madcrab.tracking._jit import _first_use_numbers

    keys = np.array(rows, dtype=float).reshape(-1, 4)
    numbers: dict = {}   # (tolist makes a float object per entry: no NaN is another)
    expected = [numbers.setdefault(tuple(r), len(numbers)) for r in keys.tolist()]
    firsts = [expected.index(k) for k in range(len(numbers))]
    got, first = _first_use_numbers(keys)
    assert got.tolist() == expected
    assert first.tolist() == firsts
