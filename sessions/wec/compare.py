"""One stereo trace against a reference system's (Qualisys), from files: the logic of ``tankside wec compare`` and of
``POST /api/runs/{id}/tracks/compare`` (thesis §4.4.1, eq. 4.5–4.7).

The measured trace S comes from TRACKS.nc (``quantity`` of marker ``pair[0]``, the distance of ``pair``, or a
rigid-body angle), the reference Q from a QTM TSV (3D or 6D) or a CSV (``t_s`` + one value column).  With
``align_space`` the QTM markers are first mapped into the stereo frame (x/y/z only, see
:mod:`tankside.sessions.wec.align`).  Then :func:`tankside.pipeline.wec.motion_compare.compare_traces` finds the lag
(unless given: over the whole overlap of the two clocks, with how sure it is) and the statistics on the measured
samples.  Angles are unwrapped first (a yaw through ±180° is one motion).  A QTM 6D reference whose angle columns
follow another Euler definition is read in the Qualisys standard from its Rot[] (``extra["reference_notes"]``
says so), the convention of the stereo rigid body's angles, so both sides mean the same roll, pitch and yaw.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from tankside.pipeline.wec.motion_compare import Comparison, compare_traces
from tankside.sessions.errors import ProductError
from tankside.sessions.wec.align import align_positions
from tankside.sessions.wec.traces import Trace, load_trace


def compare_files(
    tracks: str | Path,
    reference: str | Path,
    quantity: str = "distance",
    pair: tuple[int, int] = (0, 1),
    column: str | None = None,
    lag_s: float | None = None,
    min_reference: float = 0.0,
    remove_offset: bool = False,
    align_space: bool = False,
    zero: str = "first",
) -> tuple[Comparison, Trace, Trace, dict[str, Any]]:
    """(comparison, measured trace S, reference trace Q, extra) where extra holds the space fit when aligned:
    ``space_rms_mm``, ``rotation`` (3×3, measured ≈ R · reference + t), ``translation_mm`` (3,); and
    ``reference_notes`` when reading the reference needed a decision (e.g. angles recomputed from Rot[]).
    ``column``: a CSV reference's value column, or a QTM 6D reference's body (default: the first).

    ``zero``: the stereo body's angle zero (first | last | mean fully measured pose), for roll/pitch/yaw.
    Raises :class:`~tankside.pipeline.errors.PipelineError` or :class:`~tankside.sessions.errors.SessionsError`
    (their messages name the value, unit and limit); OSError for files that cannot be read.
    """
    extra: dict[str, Any] = {}
    lag = lag_s
    if align_space:
        al = align_positions(tracks, reference, quantity, pair[0], lag)
        s, q, lag = al.measured, al.reference, al.lag_s
        extra = {"space_rms_mm": al.rms_mm, "rotation": al.R.tolist(), "translation_mm": al.t_mm.tolist()}
    else:
        s = load_trace(tracks, quantity, markers=pair, zero=zero)
        q = load_trace(reference, quantity, column=column, markers=pair)
    if q.unit != s.unit:
        raise ProductError(f"reference {q.name} is in {q.unit}, measured {s.name} in {s.unit}")
    period = {"deg": 360.0, "rad": 2 * np.pi}.get(s.unit)  # angles: unwrapped before the lag and statistics
    res = compare_traces(
        q.t_s,
        q.values,
        s.t_s,
        s.values,
        lag_s=lag,
        min_reference=min_reference,
        remove_offset=remove_offset,
        period=period,
    )
    if q.notes:
        extra["reference_notes"] = list(q.notes)
    return res, s, q, extra
