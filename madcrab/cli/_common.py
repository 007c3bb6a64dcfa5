"""Helpers shared by the subcommands: table printing, warnings as one clean line,
``--quiet``, a progress indicator on stderr."""

from __future__ import annotations

import sys
import threading
import time
import warnings
from contextlib import contextmanager

import pandas as pd


def print_table(table: pd.DataFrame, columns: list[str], max_rows: int | None = None) -> None:
    """Print ``columns`` of ``table`` in full (6 significant digits), at most ``max_rows``."""
    shown = table[columns]
    if max_rows is not None:
        shown = shown.head(max_rows)
    with pd.option_context("display.max_rows", None, "display.max_columns", None,
                           "display.width", 200, "display.float_format", "{:.6g}".format):
        print(shown.to_string(index=False))


#: set by :func:`setup_output` from ``--quiet``
QUIET = False


def _one_line(message, category, filename, lineno, file=None, line=None) -> None:
    """``warnings.showwarning`` for the command line: ``madcrab: warning: ...`` on one
    line, without the internal file path and source line Python prints."""
    if QUIET:
        return
    text = " ".join(str(message).split())
    print(f"madcrab: {category.__name__}: {text}", file=file or sys.stderr)


def setup_output(quiet: bool = False) -> None:
    """Warnings as one clean line each (none with ``quiet``); progress only without it."""
    global QUIET
    QUIET = bool(quiet)
    warnings.showwarning = _one_line


@contextmanager
def progress(what: str, after: float = 2.0):
    """Print ``what ...`` and the elapsed time on stderr when the work inside takes
    longer than ``after`` seconds and stderr is an interactive terminal (not ``--quiet``).
    """
    if QUIET or not sys.stderr.isatty():
        yield
        return
    done = threading.Event()
    start = time.monotonic()

    def tick() -> None:
        if done.wait(after):
            return
        while not done.wait(0.5):
            sys.stderr.write(f"\r{what} ... {time.monotonic() - start:.0f} s")
            sys.stderr.flush()

    t = threading.Thread(target=tick, daemon=True)
    t.start()
    try:
        yield
    finally:
        done.set()
        t.join()
        if time.monotonic() - start > after:
            sys.stderr.write(f"\r{what} ... done in {time.monotonic() - start:.1f} s\n")
