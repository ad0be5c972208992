"""A plain elevation time series from a CSV file (a wave probe, a buoy, a validation record): ``t_s`` and one
value column whose name ends in its unit, ``_mm`` or ``_m`` (``eta_m``, ``probe1_mm``); lines starting with
``#`` are comments.  Read for ``tankside spectrum TRACE.csv``: every problem names the line and column."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from tankside.pipeline.types import Array
from tankside.sessions.errors import ProductError

_SCALE = {"mm": 1.0, "m": 1000.0}


def read_series_csv(path: str | Path, column: str | None = None) -> tuple[Array, Array, str]:
    """(t (T,) s, elevation (T,) mm, column name) of a plain time-series CSV."""
    p = Path(path)
    try:
        lines = p.read_text(encoding="utf-8-sig").splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise ProductError(f"{p}: cannot read as a text CSV file ({exc})") from exc
    rows = [(n, ln) for n, ln in enumerate(lines, 1) if ln.strip() and not ln.lstrip().startswith("#")]
    if len(rows) < 2:
        raise ProductError(f"{p}: needs a header row (t_s and a value column) and data rows")
    hline, htext = rows[0]
    head = [h.strip() for h in htext.split(",")]
    if "t_s" not in head:
        raise ProductError(f"{p}, line {hline}: header {head} has no 't_s' column (time in seconds)")
    values = [h for h in head if h != "t_s"]
    if column is None:
        if len(values) != 1:
            raise ProductError(f"{p}, line {hline}: columns {values}: pick one with --column")
        column = values[0]
    if column not in values:
        raise ProductError(f"{p}, line {hline}: no column {column!r} (has {values})")
    unit = column.rsplit("_", 1)[-1] if "_" in column else ""
    if unit not in _SCALE:
        raise ProductError(
            f"{p}, line {hline}: column {column!r} does not end in its unit: name it …_mm or …_m (elevation)"
        )
    jt, jv = head.index("t_s"), head.index(column)
    t = np.empty(len(rows) - 1)
    v = np.empty(len(rows) - 1)
    for k, (n, ln) in enumerate(rows[1:]):
        cells = ln.split(",")
        if len(cells) != len(head):
            raise ProductError(f"{p}, line {n}: {len(cells)} cells, the header has {len(head)}")
        for j, dst in ((jt, t), (jv, v)):
            c = cells[j].strip()
            try:
                dst[k] = float(c)
            except ValueError:
                raise ProductError(f"{p}, line {n}, column {j + 1} ({head[j]}): {c!r} is not a number") from None
            if not np.isfinite(dst[k]):
                raise ProductError(
                    f"{p}, line {n}, column {j + 1} ({head[j]}): {c!r}: a spectrum needs a gap-free record"
                )
    dt = np.diff(t)
    if np.any(dt <= 0):
        k = int(np.argmax(dt <= 0))
        raise ProductError(f"{p}, line {rows[k + 2][0]}: t_s {t[k + 1]:g} s does not increase from {t[k]:g} s")
    step = float(np.median(dt))
    off = np.abs(dt / step - 1)
    if np.any(off > 0.01):
        k = int(np.argmax(off))
        raise ProductError(
            f"{p}, line {rows[k + 2][0]}: t_s steps by {dt[k]:.6g} s, the median step is {step:.6g} s "
            "(limit ±1 %): the series is not uniformly sampled; resample it first"
        )
    return t, v * _SCALE[unit], column
