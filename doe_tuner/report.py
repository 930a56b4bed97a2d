"""Formatting of results into readable text tables and JSON-ready dictionaries.

The statistics modules return dataclasses and DataFrames; this layer only turns them into
strings or plain ``dict``/``list``/``float`` structures (NaN and infinities become
``None``, so ``json.dumps(..., allow_nan=False)`` works).
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Mapping

import numpy as np
import pandas as pd

__all__ = ["format_number", "format_table", "jsonable", "table_records"]


def format_number(v, digits: int = 6) -> str:
    """A value for a table: ``digits`` significant digits, scientific when tiny or huge,
    blank for None/NaN, ``∞``/``−∞``, ``yes``/``no`` for booleans."""
    if v is None:
        return ""
    if isinstance(v, bool | np.bool_):
        return "yes" if v else "no"
    if isinstance(v, int | np.integer):
        return str(int(v))
    if isinstance(v, float | np.floating):
        v = float(v)
        if math.isnan(v):
            return ""
        if math.isinf(v):
            return "∞" if v > 0 else "−∞"
        if v == 0:
            return "0"
        if abs(v) >= 1e5 or abs(v) < 1e-3:
            return f"{v:.{digits - 1}e}"
        return f"{v:.{digits}g}"
    return str(v)


def format_table(frame: pd.DataFrame, title: str | None = None) -> str:
    """Fixed-width text table, numbers to 6 significant digits, blanks for NaN."""
    cols = [str(frame.index.name or "")] + [str(c) for c in frame.columns]
    rows = [[str(i)] + [format_number(v) for v in r] for i, r in zip(frame.index, frame.to_numpy(),
                                                               strict=True)]
    widths = [max(len(c), *(len(r[j]) for r in rows)) if rows else len(c)
              for j, c in enumerate(cols)]
    lines = []
    if title:
        lines.append(title)
    lines.append("  ".join(c.ljust(w) if j == 0 else c.rjust(w)
                           for j, (c, w) in enumerate(zip(cols, widths, strict=True))))
    lines.append("  ".join("-" * w for w in widths))
    for r in rows:
        lines.append("  ".join(c.ljust(w) if j == 0 else c.rjust(w)
                               for j, (c, w) in enumerate(zip(r, widths, strict=True))))
    return "\n".join(lines)


def jsonable(obj, *, table=None, strict: bool = False):
    """Recursively convert to JSON-safe Python: numpy/pandas scalars and containers,
    tuples, paths and dataclasses; NaN and infinities become None, dict keys str.

    A DataFrame becomes ``table(frame)`` (default :func:`table_records`); any other type is
    returned as it is, or raises TypeError when ``strict``."""
    def convert(o):
        if o is None or isinstance(o, str):
            return o
        if isinstance(o, bool | np.bool_):
            return bool(o)
        if isinstance(o, int | np.integer):
            return int(o)
        if isinstance(o, float | np.floating):
            v = float(o)
            return v if math.isfinite(v) else None
        if isinstance(o, Mapping | pd.Series):
            return {str(k): convert(v) for k, v in o.items()}
        if isinstance(o, list | tuple):
            return [convert(v) for v in o]
        if isinstance(o, np.ndarray):
            return [convert(v) for v in o.tolist()]
        if isinstance(o, pd.DataFrame):
            return (table or table_records)(o)
        if isinstance(o, os.PathLike):
            return os.fspath(o)
        if dataclasses.is_dataclass(o) and not isinstance(o, type):
            return {f.name: convert(getattr(o, f.name)) for f in dataclasses.fields(o)}
        if strict:
            raise TypeError(f"cannot convert a {type(o).__name__} to JSON")
        return o

    return convert(obj)


def table_records(frame: pd.DataFrame) -> dict:
    """``{row label: {column: value}}`` with JSON-safe values."""
    return {str(i): {str(c): jsonable(v) for c, v in r.items()}
            for i, r in frame.to_dict(orient="index").items()}
