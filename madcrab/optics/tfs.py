"""TFS output of madcrab tables (MAD-X's table format), through ``tfs-pandas``.

Columns are written upper case as MAD-X writes them (``NAME KEYWORD S BETX ...``) and the
summary in ``DataFrame.attrs`` becomes the ``@`` header lines (``Q1 Q2 DQ1 DQ2 LENGTH
ALFA GAMMATR ...``), so a file is read back by ``tfs.read`` and by the tools of MAD-X
users (``tfs-pandas``, ``pymadng``, ``omc3``...).
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pandas as pd

from ..errors import MadcrabError

#: attrs written first, in MAD-X's header order (the others follow alphabetically)
_HEADER_ORDER = ("type", "sequence", "particle", "mass", "charge", "energy", "pc",
                 "gamma", "length", "alfa", "gammatr", "q1", "q2", "dq1", "dq2", "qs",
                 "deltap", "method")


def _header_value(value: object) -> object | None:
    """A scalar TFS header value (str, int or float), or None to skip it."""
    if isinstance(value, (bool, np.bool_)):
        return int(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value)
    if isinstance(value, str):
        return value
    return None


def tfs_headers(attrs: dict) -> dict[str, object]:
    """TFS headers (upper-case keys) from a table's ``attrs``; non-scalar entries are
    skipped, booleans written as 0/1, NaN kept (TFS reads it back)."""
    keys = [k for k in _HEADER_ORDER if k in attrs]
    keys += sorted(k for k in attrs if k not in _HEADER_ORDER)
    out: dict[str, object] = {}
    for k in keys:
        v = _header_value(attrs[k])
        if v is None:
            continue
        if k == "type" and isinstance(v, str):
            v = v.upper()
        out[k.upper()] = v
    return out


def write_tfs(table: pd.DataFrame, path: str | Path) -> Path:
    """Write a madcrab table (e.g. from :func:`madcrab.twiss`) as a TFS file.

    Parameters
    ----------
    table : pandas.DataFrame
        Columns are written upper case, ``attrs`` become headers.
    path : str or Path

    Returns
    -------
    Path
        The file written.

    Raises
    ------
    MadcrabError
        Not a DataFrame, duplicate column names after upper-casing, or an unwritable path.
    """
    import tfs

    if not isinstance(table, pd.DataFrame):
        raise MadcrabError(f"write_tfs needs a pandas DataFrame, got {type(table).__name__}")
    columns = [str(c).upper() for c in table.columns]
    if len(set(columns)) != len(columns):
        raise MadcrabError(f"write_tfs: duplicate column names after upper-casing: {columns}")
    df = table.copy()
    df.columns = columns
    df.attrs = {}
    for c in df.columns:
        if df[c].dtype == object or pd.api.types.is_string_dtype(df[c]):
            df[c] = df[c].astype(str).str.upper() if c in ("NAME", "KEYWORD") else \
                df[c].astype(str)
        elif pd.api.types.is_bool_dtype(df[c]):
            df[c] = df[c].astype(int)
    headers = tfs_headers(table.attrs)
    headers = {k: v for k, v in headers.items()
               if not (isinstance(v, float) and math.isinf(v))}
    path = Path(path)
    try:
        with warnings.catch_warnings():  # tfs-pandas' own deprecated call (pyproject.toml)
            warnings.filterwarnings("ignore", r"The convert_\w+ keyword in \w+\.convert_dtypes",
                                    DeprecationWarning)
            tfs.write(path, tfs.TfsDataFrame(df, headers=headers), save_index=False)
    except OSError as exc:
        raise MadcrabError(f"write_tfs: cannot write {path}: {exc}") from None
    return path


#: attrs of madcrab's tables that are booleans (TFS writes them as 0/1)
_BOOL_ATTRS = frozenset({"ring", "coupled"})
#: columns whose strings madcrab keeps lower case (MAD-X writes them upper case)
_LOWER_COLUMNS = ("name", "keyword", "parent")


def read_tfs(path: str | Path) -> pd.DataFrame:
    """Read a TFS file (MAD-X's or :func:`write_tfs`'s) as a madcrab table.

    The inverse of :func:`write_tfs`: column names lower case as :func:`madcrab.twiss`
    returns them, ``name keyword`` values lower case, the ``@`` headers in
    ``DataFrame.attrs`` under lower-case keys (``q1 q2 length ...``; ``type`` lower
    case, ``ring coupled`` back to booleans). A MAD-X TWISS file reads the same way, so
    its columns line up with madcrab's (``betx dx ...``; MAD-X's dispersion is per PT,
    as madcrab's ``dx``).

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    pandas.DataFrame
        A plain DataFrame (not a ``TfsDataFrame``), default integer index.

    Raises
    ------
    MadcrabError
        The file is missing or is not a TFS table (with tfs-pandas' reason).
    """
    import tfs

    path = Path(path)
    try:
        tdf = tfs.read(path)
    except FileNotFoundError:
        raise MadcrabError(f"read_tfs: no file {path}") from None
    except Exception as exc:  # noqa: BLE001 - tfs-pandas raises several types
        raise MadcrabError(f"read_tfs: {path} is not a readable TFS table: "
                           f"{type(exc).__name__}: {exc}") from None
    headers = dict(tdf.headers)
    df = pd.DataFrame(tdf).reset_index(drop=True)
    df.columns = [str(c).lower() for c in df.columns]
    for c in _LOWER_COLUMNS:
        if c in df.columns and (df[c].dtype == object or pd.api.types.is_string_dtype(df[c])):
            df[c] = df[c].astype(str).str.lower()
    attrs: dict[str, object] = {}
    for key, value in headers.items():
        k = str(key).lower()
        if k in _BOOL_ATTRS and isinstance(value, (int, float, np.integer, np.floating)):
            value = bool(value)
        elif k == "type" and isinstance(value, str):
            value = value.lower()
        attrs[k] = value
    df.attrs = attrs
    return df
