"""Helpers shared by the subcommands."""

from __future__ import annotations

import pandas as pd


def print_table(table: pd.DataFrame, columns: list[str], max_rows: int | None = None) -> None:
    """Print ``columns`` of ``table`` in full (6 significant digits), at most ``max_rows``."""
    shown = table[columns]
    if max_rows is not None:
        shown = shown.head(max_rows)
    with pd.option_context("display.max_rows", None, "display.max_columns", None,
                           "display.width", 200, "display.float_format", "{:.6g}".format):
        print(shown.to_string(index=False))
