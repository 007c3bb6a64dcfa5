"""Speed of the weak-strong beam-beam element: madcrab vs xfields, same problem, same run.

The EIC case of Table EIC-CDR: 10 GeV electrons (matched Gaussian at the IP, crabbed),
the 275 GeV proton bunch in 11 equal-charge slices with the second-harmonic crab and
hourglass, half crossing angle 12.5 mrad. One "turn" is the 6-D linear one-turn map at
the IP (a 6x6 product, the same numpy code for both) plus one crossing:
madcrab's ``BeamBeam.track`` or xfields' ``BeamBeamBiGaussian3D.track`` (serial CPU
context; its kernel is compiled before timing). Reported: particle-turns per second
(best of ``--repeat``) and the ratio madcrab / xfields. One thread each (numpy's BLAS is
limited to one thread by the environment variables set below).

Usage: ``python benchmarks/weakstrong.py [--particles 10000 100000] [--turns 5]
[--repeat 3]``.
"""

from __future__ import annotations

import argparse
import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")
os.environ.setdefault("XSUITE_ALLOW_KERNEL_COMPILATION", "1")

import tempfile  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
CASE = ROOT / "lattices" / "eic_ws_cdr.toml"


def setup():
    from madcrab.beambeam.case import build, read_case

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return build(read_case(CASE), seed=1)


def time_madcrab(s, coords, turns):
    c = coords.copy()
    m = s.one_turn_map
    bb = s.beambeam
    t0 = time.perf_counter()
    for _ in range(turns):
        c[:] = m @ c
        bb.track(c, s.beam)
    return time.perf_counter() - t0


def xfields_element(s):
    import xfields as xf

    from madcrab.beam import EPSILON0, QELECT

    sb = s.beambeam.strong_beam
    sig = sb.sigma_matrix_ip()
    return xf.BeamBeamBiGaussian3D(
        phi=s.theta_c, alpha=0.0, other_beam_q0=sb.charge,
        slices_other_beam_num_particles=sb.slice_population,
        slices_other_beam_zeta_center=sb.slice_z,
        slices_other_beam_x_center=sb.slice_x_lab(s.theta_c),
        slices_other_beam_Sigma_11=sig["Sigma_11"], slices_other_beam_Sigma_12=0.0,
        slices_other_beam_Sigma_22=sig["Sigma_22"], slices_other_beam_Sigma_33=sig["Sigma_33"],
        slices_other_beam_Sigma_34=0.0, slices_other_beam_Sigma_44=sig["Sigma_44"],
        scale_strength=(QELECT / EPSILON0) / (1.60217662e-19 / 8.854187817620e-12))


def time_xfields(s, el, coords, turns):
    import xpart as xp

    from madcrab.beam import EMASS

    m = s.one_turn_map
    p = xp.Particles(mass0=EMASS * 1e9, q0=s.beam.charge, p0c=s.beam.p0c_ev,
                     x=coords[0], px=coords[1], y=coords[2], py=coords[3], zeta=coords[4],
                     delta=coords[5])
    t0 = time.perf_counter()
    for _ in range(turns):
        c = np.array([p.x, p.px, p.y, p.py, p.zeta, p.delta])
        c = m @ c
        p.x[:], p.px[:], p.y[:], p.py[:], p.zeta[:] = c[0], c[1], c[2], c[3], c[4]
        p.delta[:] = c[5]  # xpart keeps its energy variables consistent on assignment
        el.track(p)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--particles", type=int, nargs="+", default=[10_000, 100_000])
    ap.add_argument("--turns", type=int, default=5)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--no-xfields", action="store_true")
    args = ap.parse_args()
    from madcrab.beambeam import matched_gaussian

    s = setup()
    el = None
    if not args.no_xfields:
        import xobjects as xo
        xo.settings.allow_kernel_compilation = True
        here = os.getcwd()
        with tempfile.TemporaryDirectory() as tmp:
            os.chdir(tmp)  # xobjects compiles in the working directory
            try:
                el = xfields_element(s)
                t0 = time.perf_counter()
                time_xfields(s, el, matched_gaussian(s.w, s.emittances, 10, rng=0), 1)
                print(f"xfields kernel compilation: {time.perf_counter() - t0:.1f} s (not timed)")
            finally:
                os.chdir(here)
    print(f"{'particles':>10} {'madcrab [p-turn/s]':>20} {'xfields [p-turn/s]':>20} "
          f"{'ratio':>7}  (11 slices, one thread)")
    for n in args.particles:
        coords = matched_gaussian(s.w, s.emittances, n, rng=2)
        tm = min(time_madcrab(s, coords, args.turns) for _ in range(args.repeat))
        rm = n * args.turns / tm
        if el is not None:
            tx = min(time_xfields(s, el, coords, args.turns) for _ in range(args.repeat))
            rx = n * args.turns / tx
            print(f"{n:>10d} {rm:>20.4g} {rx:>20.4g} {rm / rx:>7.3f}")
        else:
            print(f"{n:>10d} {rm:>20.4g} {'-':>20} {'-':>7}")


if __name__ == "__main__":
    main()
