"""``madcrab check``: tolerance checks of a local crab-crossing IR (paper Secs. III-IV).

Exit status: 0 when every criterion passes, 1 when any fails, 2 for bad input or an
unstable ring (the CLI entry point maps madcrab errors to 2).
"""

from __future__ import annotations

import argparse
import json

HELP = "check a local crab-crossing IR against the paper's tolerance criteria"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("files", nargs="+", metavar="FILE",
                        help="MAD-X file(s); each is checked on its own")
    parser.add_argument("--sequence", metavar="S", help="sequence to use (default: the only "
                        "or the one the BEAM/USE names)")
    parser.add_argument("--ip", metavar="NAME", help="IP element (default: the MARKER named "
                        "ip*, or the only BEAMBEAM element)")
    parser.add_argument("--crab-before", metavar="NAME",
                        help="crab cavity before the IP (default: nearest CRABCAVITY upstream)")
    parser.add_argument("--crab-after", metavar="NAME",
                        help="crab cavity after the IP (default: nearest CRABCAVITY downstream)")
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
                        "and beta (Eq. dynamicalTuneAndBeta)")
    parser.add_argument("--xi-y", type=float, metavar="X", help="vertical beam-beam parameter")
    parser.add_argument("--factor", type=float, default=0.1,
                        help="safety factor of the beam-size constraints (default 0.1, the "
                        "paper's 1/10)")
    parser.add_argument("--json", metavar="OUT",
                        help="write the whole report as JSON (a list when several files)")


def run(args: argparse.Namespace) -> int:
    from .. import load
    from ..ir.check import check_ir

    # either crab cavity may be named alone: the other is then the nearest on its side
    reports = []
    for path in args.files:
        lattice = load(path, sequence=args.sequence)
        report = check_ir(lattice, ip=args.ip, crab_before=args.crab_before,
                          crab_after=args.crab_after, theta_c=args.theta_c,
                          sigma_x=args.sigma_x, sigma_z=args.sigma_z,
                          sigma_delta=args.sigma_delta, xi_x=args.xi_x, xi_y=args.xi_y,
                          factor=args.factor)
        if len(args.files) > 1:
            print(f"== {path}")
        print(report)
        reports.append((path, report))
    if args.json:
        data = [dict(file=p, **r.to_dict()) for p, r in reports]
        with open(args.json, "w") as f:
            json.dump(data[0] if len(data) == 1 else data, f, indent=2, allow_nan=False)
            f.write("\n")
    return 0 if all(r.passed for _, r in reports) else 1
