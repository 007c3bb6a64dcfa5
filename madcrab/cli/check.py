"""``madcrab check``: tolerance checks of a local crab-crossing IR (paper Secs. III-IV).

The files given are read as one input, CALLed in order (a sequence and a knobs file, as
``madcrab.load([...])``); ``--each`` checks each file as its own lattice instead, each
result headed by its file name. Exit status: 0 when every criterion passes, 1 when any
fails, 2 for bad input or an unstable ring (the CLI entry point maps madcrab errors to 2).
"""

from __future__ import annotations

import argparse
import json

from ..errors import MadcrabError
from ..ir.check import check_ir
from ..madx.interpreter import load

HELP = "check a local crab-crossing IR against the paper's and the exact tolerance criteria"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("files", nargs="+", metavar="FILE",
                        help="MAD-X file(s), read as one input in order (as if CALLed one "
                        "after the other); with --each, each file is a lattice of its own")
    parser.add_argument("--each", action="store_true",
                        help="check each FILE on its own (results headed by the file name)")
    parser.add_argument("--sequence", metavar="S", help="sequence to use (default: the only "
                        "or the one the BEAM/USE names)")
    parser.add_argument("--set", action="append", default=[], metavar="VAR=VALUE",
                        help="set a MAD-X variable before the check (a number, or an expression "
                        "set as VAR := VALUE); repeatable")
    parser.add_argument("--strict", action="store_true",
                        help="turn every MAD-X input warning into an error")
    parser.add_argument("--ip", metavar="NAME", help="IP element (default: the MARKER named "
                        "ip*, or the only BEAMBEAM element)")
    parser.add_argument("--crab-before", nargs="+", metavar="NAME",
                        help="crab cavities before the IP (default: every crabbing "
                        "CRABCAVITY between the IP and the neighbouring IP or the ring's end)")
    parser.add_argument("--crab-after", nargs="+", metavar="NAME",
                        help="crab cavities after the IP (default: as --crab-before)")
    parser.add_argument("--theta-c", type=float, metavar="RAD",
                        help="design HALF crossing angle [rad] (default: inferred from the "
                        "crab strengths)")
    parser.add_argument("--sigma-x", type=float, metavar="M",
                        help="horizontal size at the IP [m] (default sqrt(ex beta*))")
    parser.add_argument("--sigma-z", type=float, metavar="M",
                        help="bunch length [m] (default BEAM sigt)")
    parser.add_argument("--sigma-delta", type=float, metavar="X",
                        help="momentum spread (default BEAM sige / beta0^2)")
    parser.add_argument("--xi-x", type=float, metavar="X",
                        help="horizontal beam-beam parameter: switches on the dynamical tune "
                        "and beta (Eq. (77) dynamicalTuneAndBeta)")
    parser.add_argument("--xi-y", type=float, metavar="X", help="vertical beam-beam parameter")
    parser.add_argument("--factor", type=float, default=0.1,
                        help="safety factor of the beam-size constraints (default 0.1, the "
                        "paper's 1/10)")
    parser.add_argument("--orbit", choices=("closed", "design"), default="closed",
                        help="linearise about the closed orbit (default) or the design orbit")
    parser.add_argument("--verbose", "-v", action="store_true",
                        help="print every quantity after the verdict table")
    parser.add_argument("--json", metavar="OUT",
                        help="write the whole report as JSON (a list when several lattices)")


def _assignments(items: list[str]) -> list[tuple[str, float | str]]:
    """``VAR=VALUE`` pairs: a number, or else a MAD-X expression (set as ``VAR := VALUE``)."""
    out: list[tuple[str, float | str]] = []
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or not name.strip() or not value.strip():
            raise MadcrabError(f"--set expects VAR=VALUE, got {item!r}")
        try:
            out.append((name.strip().lower(), float(value)))
        except ValueError:
            out.append((name.strip().lower(), value.strip()))
    return out


def run(args: argparse.Namespace) -> int:
    assignments = _assignments(args.set)
    inputs = [[f] for f in args.files] if args.each else [list(args.files)]
    reports = []
    for paths in inputs:
        lattice = load(paths, sequence=args.sequence, strict=args.strict)
        for name, value in assignments:
            if name not in lattice.vars:
                raise MadcrabError(f"--set {name}: no such variable in {', '.join(paths)}")
            lattice.vars[name] = value
        report = check_ir(lattice, ip=args.ip, crab_before=args.crab_before,
                          crab_after=args.crab_after, theta_c=args.theta_c,
                          sigma_x=args.sigma_x, sigma_z=args.sigma_z,
                          sigma_delta=args.sigma_delta, xi_x=args.xi_x, xi_y=args.xi_y,
                          factor=args.factor, orbit=args.orbit)
        if len(inputs) > 1:
            print(f"== {paths[0]}")
        print(report.text(verbose=args.verbose))
        reports.append((" + ".join(paths), report))
    if args.json:
        data = [dict(file=p, **r.to_dict()) for p, r in reports]
        with open(args.json, "w") as f:
            json.dump(data[0] if len(data) == 1 else data, f, indent=2, allow_nan=False)
            f.write("\n")
    return 0 if all(r.passed for _, r in reports) else 1
