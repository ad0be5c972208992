"""JSON of ``POST /api/runs/{id}/tracks/compare``: a run's marker tracks against an uploaded reference (thesis §4.4.1).

The reference file's text arrives in the request body; it is written to a temporary file (its suffix kept, since
that decides how it is read: ``.tsv`` QTM 3D/6D export, ``.csv`` trace) for the duration of the call only and
removed afterwards — nothing is stored.  The comparison is :func:`tankside.sessions.wec.compare.compare_files`,
the same function as ``tankside wec compare``.  Bad input raises ``HTTPException(422)`` (413 for a file over
``MAX_REFERENCE_BYTES``) with a message naming the value, its unit and the limit.
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

import numpy as np
from fastapi import HTTPException
from pydantic import BaseModel, Field
from tankside.pipeline.errors import PipelineError
from tankside.pipeline.wec.rigid_body import ZEROS
from tankside.server.routes.track_analysis import check_quantity, decimation, json_list
from tankside.sessions.errors import SessionsError
from tankside.sessions.wec.compare import compare_files

MAX_REFERENCE_BYTES = 20 * 1024 * 1024


class CompareRequest(BaseModel):
    """The reference (``name`` with its suffix, ``content`` its text) and the options of ``wec compare``."""

    name: str = Field(min_length=1, max_length=255)
    content: str
    quantity: str = Field(default="distance", max_length=16)
    pair: list[int] = Field(default=[0, 1], min_length=2, max_length=2)
    column: str | None = Field(default=None, max_length=128)
    remove_offset: bool = False
    align_space: bool = False
    min_reference: float = 0.0
    lag_s: float | None = None
    zero: str = Field(default="first", max_length=8)
    max_points: int = Field(default=2000, ge=10, le=20000)


def _check(body: CompareRequest, n_markers: int) -> str:
    """The reference's suffix after 422/413 checks of the request against the tracks (n_markers markers)."""
    size = len(body.content.encode("utf-8"))
    if size > MAX_REFERENCE_BYTES:
        raise HTTPException(
            413,
            f"reference {body.name!r} is {size / 2**20:.1f} MiB; the limit is {MAX_REFERENCE_BYTES / 2**20:.0f} MiB",
        )
    suffix = Path(body.name).suffix.lower()
    if suffix not in (".tsv", ".csv"):
        raise HTTPException(
            422,
            f"reference {body.name!r}: suffix {suffix or '(none)'!r} unknown; give a QTM "
            "export (.tsv, 3D or 6D) or a trace (.csv: t_s + one value column)",
        )
    if not body.content.strip():
        raise HTTPException(422, f"reference {body.name!r} is empty (0 data rows)")
    check_quantity(body.quantity)
    if body.zero not in ZEROS:
        raise HTTPException(422, f"zero {body.zero!r} must be one of {', '.join(ZEROS)}")
    for k, m in enumerate(body.pair):
        if not 0 <= m < n_markers:
            raise HTTPException(
                422, f"pair[{k}] marker {m} must be in 0…{n_markers - 1} (the tracks hold {n_markers} markers)"
            )
    if body.quantity == "distance" and body.pair[0] == body.pair[1]:
        raise HTTPException(422, f"pair {body.pair[0]},{body.pair[1]}: a distance needs two different markers")
    if body.quantity in ("roll", "pitch", "yaw") and n_markers < 3:
        raise HTTPException(
            422, f"quantity {body.quantity} needs ≥ 3 markers (a rigid-body pose); the tracks hold {n_markers}"
        )
    if not np.isfinite(body.min_reference) or body.min_reference < 0:
        raise HTTPException(422, f"min_reference {body.min_reference} (mm or deg) must be finite and ≥ 0")
    if body.lag_s is not None and not np.isfinite(body.lag_s):
        raise HTTPException(422, f"lag_s {body.lag_s} s must be finite")
    return suffix


def compare_response(tracks_path: Path, n_markers: int, body: CompareRequest) -> dict[str, Any]:
    """Eq. 4.5–4.7 statistics, lag, offset, space fit, units and names, and the aligned series (decimated)."""
    suffix = _check(body, n_markers)
    pair = (body.pair[0], body.pair[1])
    with tempfile.TemporaryDirectory(prefix="tankside-compare-") as tmp:
        ref = Path(tmp) / f"reference{suffix}"
        ref.write_text(body.content, encoding="utf-8")
        try:
            res, s, q, extra = compare_files(
                tracks_path,
                ref,
                body.quantity,
                pair,
                column=body.column,
                lag_s=body.lag_s,
                min_reference=body.min_reference,
                remove_offset=body.remove_offset,
                align_space=body.align_space,
                zero=body.zero,
            )
        except (PipelineError, SessionsError, OSError, ValueError) as exc:
            raise HTTPException(422, f"reference {body.name!r}: {str(exc).replace(str(ref), body.name)}") from None
    k = decimation(len(res.t_s), body.max_points)
    return {
        "reference_file": body.name,
        "quantity": body.quantity,
        "pair": list(pair),
        "unit": s.unit,
        "measured_name": s.name,
        "reference_name": q.name,
        "remove_offset": body.remove_offset,
        "align_space": body.align_space,
        "zero": body.zero,
        "min_reference": body.min_reference,
        **res.as_dict(s.unit),
        "rmse": res.rmse,
        **extra,
        "step": k,
        "t_s": json_list(res.t_s, k, 5),
        "reference": json_list(res.reference, k, 5),
        "measured": json_list(res.measured, k, 5),
        "difference": json_list(res.measured - res.reference, k, 6),
    }
