"""``madcrab`` command line: one module per subcommand (``info``, ``twiss``, ...).

Each subcommand module defines ``HELP`` (one line), ``add_arguments(parser)`` and
``run(args) -> int`` (the exit status).
"""

from __future__ import annotations

import argparse
import importlib
import sys

from .._version import __version__

SUBCOMMANDS = ("info", "twiss", "dispersion", "check", "survey", "track", "weakstrong",
               "scan", "plot-scan")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="madcrab",
        description="MAD-X lattices, 6-D optics, crab dispersion and IR tolerance checks.")
    parser.add_argument("--version", action="version", version=f"madcrab {__version__}")
    parser.add_argument("--quiet", "-q", action="store_true",
                        help="no warnings and no progress indicator on stderr")
    sub = parser.add_subparsers(dest="command", required=True)
    for name in SUBCOMMANDS:
        try:
            module = importlib.import_module(f"madcrab.cli.{name.replace('-', '_')}")
        except ModuleNotFoundError as exc:
            if exc.name != f"madcrab.cli.{name.replace('-', '_')}":
                raise
            continue
        p = sub.add_parser(name, help=module.HELP, description=module.HELP)
        module.add_arguments(p)
        p.set_defaults(_run=module.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    from ..errors import MadcrabError
    from ._common import setup_output

    args = build_parser().parse_args(argv)
    setup_output(args.quiet)
    try:
        return int(args._run(args) or 0)
    except MadcrabError as exc:
        print(f"madcrab {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        return 0


if __name__ == "__main__":
    sys.exit(main())
