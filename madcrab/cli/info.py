"""``madcrab info FILE [FILE ...]``: what a MAD-X input defines and what it expands to."""

from __future__ import annotations

import argparse
import warnings
from collections import Counter

HELP = "Show the beam, sequences, length, element counts and warnings of MAD-X files."


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("files", nargs="+", metavar="FILE",
                        help="MAD-X files, read in order as if CALLed one after the other")
    parser.add_argument("--sequence", "-s", default=None,
                        help="sequence (or line) to expand; default: the USEd one")
    parser.add_argument("--strict", action="store_true",
                        help="turn every warning into an error")
    parser.add_argument("--cwd", default=None,
                        help="directory CALL resolves against (default: the first file's)")
    parser.add_argument("--cache", nargs="?", const=True, default=None, metavar="DIR",
                        help="keep parsed files in a cache keyed by their content (in DIR, "
                        "default $XDG_CACHE_HOME/madcrab or ~/.cache/madcrab; also "
                        "enabled by the environment variable MADCRAB_CACHE=DIR)")


def run(args: argparse.Namespace) -> int:
    from .. import load

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        lat = load(args.files, sequence=args.sequence, strict=args.strict, cwd=args.cwd,
                   cache=args.cache)
    b = lat.beam
    print(f"beam:      {b.particle}, energy {b.energy:.10g} GeV, pc {b.pc:.10g} GeV, "
          f"gamma {b.gamma:.10g}, mass {b.mass:.10g} GeV, charge {b.charge:g}")
    names = getattr(lat, "sequence_names", [])
    lines = getattr(lat, "line_names", [])
    print(f"sequences: {', '.join(names) if names else '(none)'}")
    if lines:
        print(f"lines:     {', '.join(lines)}")
    print(f"expanded:  {lat.name}")
    seq_len = getattr(lat, "sequence_length", lat.length)
    print(f"length:    {seq_len:.10g} m (sum of element lengths {lat.length:.10g} m)")
    counts = Counter(getattr(e, "madx_keyword", e.keyword) for e in lat.elements)
    print(f"elements:  {len(lat.elements)} (drifts and $start/$end markers included)")
    width = max((len(k) for k in counts), default=0)
    for kw, n in sorted(counts.items(), key=lambda kv: (-kv[1], kv[0])):
        print(f"  {kw:<{width}}  {n}")
    print(f"warnings:  {len(lat.warnings)}")
    for w in lat.warnings:
        print(f"  {w}")
    return 0
