"""One motion trace (time, value, unit) out of the files the WEC commands accept.

* ``TRACE.csv``: ``t_s`` and value columns whose names end in their unit (``_deg``, ``_rad``, ``_mm``,
  ``_m``); ``column`` picks one when there are several;
* ``TRACKS.nc`` (``tankside wec track``): ``quantity`` ``distance`` (markers a, b: the PTO piston),
  ``x``/``y``/``z`` of one marker (mm), or ``roll``/``pitch``/``yaw`` of the rigid body of all markers
  (deg); default pitch with ≥ 3 markers, distance with 2, z with 1; ``zero`` picks the pose whose angles
  are 0: the ``first`` or ``last`` fully measured frame, or the ``mean`` pose (see
  :func:`tankside.pipeline.wec.rigid_body.rigid_body_poses`);
* QTM TSV: 6D → ``roll``/``pitch``/``yaw`` (deg, default pitch) or ``x``/``y``/``z`` of body 0 (``column``
  names another body of ``BODY_NAMES``); unsolved frames are NaN;
  3D → ``distance`` of the first two markers (default) or ``x``/``y``/``z`` of one marker.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from tankside.pipeline.types import Array
from tankside.pipeline.wec.markers import MarkerTracks, marker_distance
from tankside.pipeline.wec.rigid_body import rigid_body_poses
from tankside.sessions.errors import ProductError
from tankside.sessions.wec.qtm import read_qtm_tsv, read_trace_csv
from tankside.sessions.wec.tracks_nc import read_tracks

UNITS = ("deg", "rad", "mm", "m")
_ANGLES = ("roll", "pitch", "yaw")
QUANTITIES = ("distance", "x", "y", "z", *_ANGLES)  # what a stereo trace can be of (TRACKS.nc)


@dataclass
class Trace:
    """t_s (T,) s, values (T,) in ``unit`` (one of UNITS), ``name`` for messages and reports."""

    t_s: Array
    values: Array
    unit: str
    name: str
    notes: list[str] = field(default_factory=list)  # what the reader had to decide (e.g. angles from Rot[])


def unit_of(column: str) -> str:
    """Unit suffix of a CSV column name (``pitch_deg`` → ``deg``)."""
    for u in ("deg", "rad", "mm", "m"):
        if column.endswith("_" + u):
            return u
    raise ProductError(f"column {column!r} does not name its unit; end it in one of _deg, _rad, _mm, _m")


def from_tracks(
    tr: MarkerTracks, quantity: str | None, markers: tuple[int, int] = (0, 1), zero: str = "first"
) -> Trace:
    n = tr.xyz.shape[1]
    q = quantity or ("pitch" if n >= 3 else "distance" if n == 2 else "z")
    if q == "distance":
        return Trace(tr.t_s, marker_distance(tr, *markers), "mm", f"distance M{markers[0]}-M{markers[1]}")
    if q in "xyz" and len(q) == 1:
        k = markers[0]
        if not 0 <= k < n:
            raise ProductError(f"marker {k} out of range (tracks hold {n})")
        return Trace(tr.t_s, tr.xyz[:, k, "xyz".index(q)], "mm", f"{q} of {tr.names[k]}")
    if q in _ANGLES:
        poses = rigid_body_poses(tr.xyz, zero=zero)
        return Trace(
            tr.t_s,
            np.degrees(poses.angles[:, _ANGLES.index(q)]),
            "deg",
            f"rigid-body {q}" + ("" if zero == "first" else f" (zero: {zero} pose)"),
        )
    raise ProductError(f"quantity {q!r} unknown; use distance, x, y, z, roll, pitch or yaw")


def load_trace(
    path: str | Path,
    quantity: str | None = None,
    column: str | None = None,
    markers: tuple[int, int] = (0, 1),
    zero: str = "first",
) -> Trace:
    """Read one trace from a CSV, TRACKS.nc or QTM TSV file (see the module notes)."""
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix == ".csv":
        t, cols = read_trace_csv(p)
        if column is None:
            if len(cols) != 1:
                raise ProductError(f"{p}: holds columns {sorted(cols)}; pick one with --column")
            column = next(iter(cols))
        if column not in cols:
            raise ProductError(f"{p}: no column {column!r} (has {sorted(cols)})")
        return Trace(t, cols[column], unit_of(column), column)
    if suffix == ".nc":
        return from_tracks(read_tracks(p), quantity, markers, zero)
    if suffix == ".tsv":
        d = read_qtm_tsv(p)
        if d.kind == "6D":
            q = quantity or "pitch"
            if column is not None and column not in d.names:
                raise ProductError(f"{p}: no body {column!r} (BODY_NAMES lists {', '.join(d.names)})")
            b = 0 if column is None else d.names.index(column)
            notes = [n for n in d.notes if n.startswith(f"body {d.names[b]!r}")]
            if q in _ANGLES:
                assert d.angles is not None
                return Trace(d.t_s, np.degrees(d.angles[:, b, _ANGLES.index(q)]), "deg", f"{d.names[b]} {q}", notes)
            if q in ("x", "y", "z"):
                return Trace(d.t_s, d.xyz[:, b, "xyz".index(q)], "mm", f"{d.names[b]} {q}", notes)
            raise ProductError(f"quantity {q!r} not in a 6D export; use roll, pitch, yaw, x, y or z")
        q = quantity or "distance"
        if q == "distance":
            if len(d.names) < 2:
                raise ProductError(f"{p}: distance needs two markers, file has {d.names}")
            a, b = markers
            dist = np.linalg.norm(d.xyz[:, a] - d.xyz[:, b], axis=1)
            return Trace(d.t_s, dist, "mm", f"distance {d.names[a]}-{d.names[b]}")
        if q in ("x", "y", "z"):
            return Trace(d.t_s, d.xyz[:, markers[0], "xyz".index(q)], "mm", f"{d.names[markers[0]]} {q}")
        raise ProductError(f"quantity {q!r} not in a 3D export; use distance, x, y or z")
    raise ProductError(f"{p}: unknown trace type {suffix!r}; give .csv, .nc (TRACKS) or .tsv (QTM)")
