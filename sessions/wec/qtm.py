"""Qualisys Track Manager (QTM) TSV exports: 3D marker files and 6DOF body files (``*_6D.tsv``), every layout.

Layout, as documented for QTM's "Motion data (.tsv)" export and seen in exports from QTM 2.x (2010) to 2026:

* an optional header, one ``KEYWORD<TAB>value...`` per line: ``FILE_VERSION`` (from 2.0.0), ``NO_OF_FRAMES``,
  ``NO_OF_CAMERAS``, ``NO_OF_MARKERS`` (3D) or ``NO_OF_BODIES`` (6D), ``FREQUENCY`` (Hz, or ``EXT``),
  ``NO_OF_ANALOG``, ``ANALOG_FREQUENCY``, ``DESCRIPTION``, ``TIME_STAMP``, ``DATA_INCLUDED`` (3D or 6D),
  ``EVENT`` lines, ``MARKER_NAMES`` (+ ``TRAJECTORY_TYPES``) or ``BODY_NAMES``;
* an optional column-name row (``Frame  Time  NAME X  NAME Y  NAME Z ...``; 6D: ``Frame  Time  BODY X  Y  Z
  Roll  Pitch  Yaw  Residual  Rot[0] .. Rot[8]`` per body, the angle names those of the project's Euler
  definition, e.g. an older ``Yaw  Pitch  Roll``);
* one row per frame, tab separated: [frame, time,] then per marker X, Y, Z (mm), or per body X, Y, Z (mm),
  three Euler angles (degrees), Residual (mm), Rot[0]..Rot[8] (the rotation matrix, column by column); older
  6D exports put an empty column between bodies, and Frame/Time are optional in every layout.

With a column-name row every column is identified by its name (and checked against ``BODY_NAMES`` /
``MARKER_NAMES``); without one the layout is inferred from the width and checked on the data (separator
columns must be empty, a frame column must count up by one, a time column must increase), and a width that
fits more than one layout is refused rather than guessed.

Missing data: empty cells, ``null`` and ``NaN``; a 3D marker exported as exactly 0, 0, 0; a 6D body QTM could
not solve (Residual −1, or position and rotation all 0).  Those samples are NaN and ``missing`` is True;
nothing is filled.  Angles: ``angles`` are always roll, pitch, yaw in the Qualisys standard
R = Rx(roll)·Ry(pitch)·Rz(yaw) (as :mod:`tankside.pipeline.wec.rigid_body`); where the file's angle columns follow
another Euler definition (other names or order, or values that disagree with Rot[]), they are recomputed
from Rot[] and ``notes`` says so, with the largest difference.  Without frame/time columns the time is
(frame − 1) / FREQUENCY.  QTM's world frame is the lab's (its own L-frame); align it with
:func:`tankside.pipeline.wec.motion_compare.align_space` before comparing positions.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from tankside.pipeline.types import Array
from tankside.pipeline.wec.rigid_body import angles_from_rotation
from tankside.sessions.errors import ProductError

_KEYWORD = re.compile(r"^[A-Z][A-Z0-9_]*$")
_ROT = [f"rot[{k}]" for k in range(9)]
_STANDARD_ANGLES = ["roll", "pitch", "yaw"]
_TIMECODE = ("smpte", "timecode", "irig", "camera time")
_ANGLE_TOL_DEG = 0.05  # file angles vs Rot[]: above this they follow another Euler definition


@dataclass
class QtmData:
    """One QTM export.  kind "3D" or "6D"; t_s (T,) s; frame (T,) QTM frame numbers; names (N,);
    xyz (T, N, 3) mm (marker or body-origin positions); missing (T, N) True where QTM had no solution (the
    sample is NaN); for 6D also rotation (T, N, 3, 3), angles (T, N, 3) rad (roll, pitch, yaw, Qualisys
    standard), residual_mm (T, N), file_angles (T, N, 3) rad as the columns ``angle_names`` give them.
    ``layout`` describes what was found (frame/time columns, separators, column names); ``notes`` what a
    reader should know (angles recomputed, …)."""

    kind: str
    frequency_hz: float | None
    t_s: Array
    frame: NDArray[np.int64]
    names: list[str]
    xyz: Array
    header: dict[str, list[str]] = field(default_factory=dict)
    trajectory_types: list[str] = field(default_factory=list)
    events: list[tuple[str, int, float]] = field(default_factory=list)
    rotation: Array | None = None
    angles: Array | None = None
    residual_mm: Array | None = None
    missing: NDArray[np.bool_] = field(default_factory=lambda: np.zeros((0, 0), dtype=bool))
    file_angles: Array | None = None
    angle_names: list[str] = field(default_factory=list)
    layout: dict[str, object] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)

    def summary(self) -> dict[str, object]:
        """What ``tankside wec import --json`` prints: kind, rate, frames, t0, bodies/markers and their gaps."""
        items = [{"name": n, "missing_frames": int(self.missing[:, k].sum())} for k, n in enumerate(self.names)]
        return {
            "kind": self.kind.lower(),
            "rate_hz": self.frequency_hz,
            "frames": int(self.t_s.size),
            "t0_s": float(self.t_s[0]),
            "t1_s": float(self.t_s[-1]),
            "bodies": items if self.kind == "6D" else [],
            "markers": items if self.kind == "3D" else [],
            "angle_names": self.angle_names,
            "layout": self.layout,
            "notes": self.notes,
        }


def _num(cell: str) -> float:
    c = cell.strip()
    if c == "" or c.lower() in ("null", "nan", "-"):
        return float("nan")
    return float(c)


def _is_number(cell: str) -> bool:
    try:
        _num(cell)
    except ValueError:
        return False
    return True


@dataclass
class _Column:
    role: str  # frame | time | skip | sep | value
    item: int = -1  # marker/body index
    field: int = -1  # 0..2 xyz, 3..5 file angles, 6 residual, 7..15 Rot[0..8]


def _items(kind: str, n: int) -> str:
    return f"{n} {('body' if n == 1 else 'bodies') if kind == '6D' else ('marker' if n == 1 else 'markers')}"


def _fail(p: Path, line: int | None, msg: str, column: int | None = None) -> ProductError:
    where = f", line {line}" if line is not None else ""
    where += f", column {column}" if column is not None else ""
    return ProductError(f"{p}{where}: {msg}")


def _read_header(
    p: Path, lines: list[str]
) -> tuple[dict[str, list[str]], dict[str, int], list[tuple[str, int, float]], int]:
    header: dict[str, list[str]] = {}
    where: dict[str, int] = {}
    events: list[tuple[str, int, float]] = []
    i = 0
    while i < len(lines):
        cells = lines[i].split("\t")
        key = cells[0].strip()
        if not _KEYWORD.match(key):
            break
        vals = [c.strip() for c in cells[1:] if c.strip() != ""]
        if key == "EVENT":
            try:
                events.append((vals[0], int(vals[1]), float(vals[2])))
            except (IndexError, ValueError):
                raise _fail(p, i + 1, f"EVENT needs a name, a frame number and a time (s), got {vals}") from None
        else:
            header[key] = vals
            where[key] = i + 1
        i += 1
    return header, where, events, i


def _count(p: Path, header: dict[str, list[str]], where: dict[str, int], key: str) -> int | None:
    if key not in header:
        return None
    try:
        return int(header[key][0])
    except (IndexError, ValueError):
        raise _fail(p, where[key], f"{key} {header[key]} is not a whole number") from None


def _name_layout(
    p: Path, line: int, cells: list[str], kind: str, names: list[str], n_angles: list[list[str]], has_rot: list[bool]
) -> list[_Column]:
    """Columns from the column-name row (``n_angles``/``has_rot`` filled per body)."""
    cols: list[_Column] = []
    item = -1
    expect: list[str] = []  # remaining field names of the current block
    fld = 0
    lowered = [c.strip() for c in cells]
    j = 0
    while j < len(lowered):
        c = lowered[j]
        lc = c.lower()
        if expect:
            want = expect[0]
            prefix = names[item].lower() + " "
            bare = lc[len(prefix) :] if lc.startswith(prefix) else lc
            if want == "angle":
                if bare in ("", "residual") or bare.startswith("rot["):
                    raise _fail(
                        p,
                        line,
                        f"body {names[item]!r} has {len(n_angles[item])} angle column(s) before "
                        f"{c or '(empty)'!r}; a 6D block holds X Y Z, three angles, Residual, Rot[0..8]",
                        column=j + 1,
                    )
                n_angles[item].append(c[len(prefix) :] if lc.startswith(prefix) else c)
            elif want == "rot[0]" and bare != "rot[0]" and kind == "6D":
                has_rot[item] = False  # a block without the matrix: X Y Z, three angles, Residual
                expect = []
                continue
            elif bare != want:
                label = want.upper() if len(want) == 1 else want.capitalize()
                raise _fail(
                    p, line, f"column name {c or '(empty)'!r} where {names[item]!r} {label} was expected", column=j + 1
                )
            cols.append(_Column("value", item, fld))
            fld += 1
            expect.pop(0)
            j += 1
            continue
        if lc == "frame":
            cols.append(_Column("frame"))
        elif lc == "time":
            cols.append(_Column("time"))
        elif lc in _TIMECODE:
            cols.append(_Column("skip"))
        elif lc == "":
            cols.append(_Column("sep"))
        elif lc == "x" or lc.endswith(" x"):
            item += 1
            if item >= len(names):
                raise _fail(
                    p,
                    line,
                    f"column {c!r} starts item {item + 1}, but the header names {len(names)} ({', '.join(names)})",
                    column=j + 1,
                )
            given = c[:-1].strip()
            if given and given.lower() != names[item].lower():
                key = "BODY_NAMES" if kind == "6D" else "MARKER_NAMES"
                raise _fail(
                    p,
                    line,
                    f"column {c!r} names {given!r} where {key} lists {names[item]!r} (item {item + 1})",
                    column=j + 1,
                )
            cols.append(_Column("value", item, 0))
            fld = 1
            expect = ["y", "z"] + (["angle"] * 3 + ["residual"] + _ROT if kind == "6D" else [])
        else:
            raise _fail(
                p,
                line,
                f"column name {c!r} not understood (a {kind} export has Frame, Time and "
                + ("per body X Y Z, three angles, Residual, Rot[0..8])" if kind == "6D" else "X Y Z per marker)"),
                column=j + 1,
            )
        j += 1
    if expect and not (kind == "6D" and expect[0] == "rot[0]"):
        raise _fail(p, line, f"the column-name row ends inside {names[item]!r}: {', '.join(expect)} missing")
    if expect:
        has_rot[item] = False
    found = item + 1
    if found != len(names):
        raise _fail(
            p, line, f"the column-name row holds {found} item(s), the header names {len(names)} ({', '.join(names)})"
        )
    return cols


def _inferred_layouts(n: int, per: int, width: int) -> list[tuple[int, int]]:
    """(frame/time columns, separator columns) pairs that give rows of ``width`` cells (separators: 6D only)."""
    out = []
    for ft in (2, 0):
        for sep in sorted({0, max(n - 1, 0)}) if per == 16 else [0]:
            if ft + n * per + sep == width:
                out.append((ft, sep))
    return out


def _columns_for(n: int, per: int, ft: int, sep: int) -> list[_Column]:
    cols = [_Column("frame"), _Column("time")] if ft else []
    for k in range(n):
        if k and sep:
            cols.append(_Column("sep"))
        cols += [_Column("value", k, f) for f in range(per)]
    return cols


def _check_inferred(rows: list[list[str]], cols: list[_Column], freq: float | None) -> str | None:
    """Why the data does not fit this layout (None: it fits)."""
    for jc, c in enumerate(cols):
        if c.role == "sep":
            bad = next((i for i, r in enumerate(rows) if r[jc].strip() != ""), None)
            if bad is not None:
                return f"separator column {jc + 1} holds {rows[bad][jc]!r} in data row {bad + 1}"
    if cols and cols[0].role == "frame":
        try:
            fr = np.array([float(r[0]) for r in rows])
            tt = np.array([float(r[1]) for r in rows])
        except ValueError:
            return "column 1 or 2 is empty or not a number, so they are not Frame and Time"
        if np.any(fr != np.round(fr)) or np.any(np.diff(fr) != 1):
            return "column 1 does not count frames up by one"
        if np.any(np.diff(tt) <= 0):
            return "column 2 does not increase, so it is not Time"
        if freq and len(tt) > 1 and abs(float(np.median(np.diff(tt))) * freq - 1) > 0.01:
            return f"column 2 steps by {np.median(np.diff(tt)):.6g} s, not 1/FREQUENCY = {1 / freq:.6g} s"
    return None


def _rotation_from_angles_v(a: Array) -> Array:
    """R = Rx·Ry·Rz for angles (..., 3) rad → (..., 3, 3)."""
    cr, sr = np.cos(a[..., 0]), np.sin(a[..., 0])
    cp, sp = np.cos(a[..., 1]), np.sin(a[..., 1])
    cy, sy = np.cos(a[..., 2]), np.sin(a[..., 2])
    R = np.empty((*a.shape[:-1], 3, 3))
    R[..., 0, 0], R[..., 0, 1], R[..., 0, 2] = cp * cy, -cp * sy, sp
    R[..., 1, 0] = cr * sy + sr * sp * cy
    R[..., 1, 1] = cr * cy - sr * sp * sy
    R[..., 1, 2] = -sr * cp
    R[..., 2, 0] = sr * sy - cr * sp * cy
    R[..., 2, 1] = sr * cy + cr * sp * sy
    R[..., 2, 2] = cr * cp
    return R


def _rotation_gap_deg(A: Array, B: Array) -> float:
    """Largest angle (deg) between rotations A and B (..., 3, 3) over the finite ones."""
    d = np.sqrt(np.sum((A - B) ** 2, axis=(-2, -1)))  # ‖A − B‖_F = 2√2 sin(θ/2), well conditioned near 0
    ok = np.isfinite(d)
    if not ok.any():
        return 0.0
    return float(np.degrees(2 * np.arcsin(np.clip(d[ok] / (2 * np.sqrt(2)), 0.0, 1.0))).max())


def read_qtm_tsv(path: str | Path) -> QtmData:
    """Read a QTM 3D or 6DOF TSV export of any layout (see the module notes); refuse what does not fit."""
    p = Path(path)
    try:
        lines = p.read_text(encoding="utf-8-sig", errors="strict").splitlines()
    except UnicodeDecodeError:
        try:
            lines = p.read_text(encoding="cp1252").splitlines()  # QTM 2.x on Windows wrote ANSI names
        except (OSError, UnicodeDecodeError) as exc:
            raise ProductError(f"{p}: cannot read as a text TSV file ({exc})") from exc
    except OSError as exc:
        raise ProductError(f"{p}: cannot read as a text TSV file ({exc})") from exc
    lines = [ln.rstrip("\r\n") for ln in lines]
    header, where, events, i = _read_header(p, lines)
    inc = (header.get("DATA_INCLUDED") or [""])[0].upper()
    if inc == "":
        inc = "6D" if ("BODY_NAMES" in header or "NO_OF_BODIES" in header) else "3D"
    kind = {"3D": "3D", "6D": "6D", "6DOF": "6D"}.get(inc)
    if kind is None:
        raise _fail(
            p, where.get("DATA_INCLUDED"), f"DATA_INCLUDED {inc!r} not supported (3D marker or 6D body exports only)"
        )
    key = "BODY_NAMES" if kind == "6D" else "MARKER_NAMES"
    names = header.get(key, [])
    if not names:
        raise _fail(p, None, f"header has no {key} line (export with 'Include TSV header' checked)")
    declared = _count(p, header, where, "NO_OF_BODIES" if kind == "6D" else "NO_OF_MARKERS")
    if declared is not None and declared != len(names):
        k2 = "NO_OF_BODIES" if kind == "6D" else "NO_OF_MARKERS"
        raise _fail(
            p, where[k2], f"{k2} is {declared} but {key} (line {where[key]}) lists {len(names)}: {', '.join(names)}"
        )
    freq_cell = (header.get("FREQUENCY") or [""])[0]
    try:
        freq: float | None = float(freq_cell) if freq_cell and freq_cell.upper() != "EXT" else None
    except ValueError:
        raise _fail(p, where.get("FREQUENCY"), f"FREQUENCY {freq_cell!r} is neither a number (Hz) nor EXT") from None
    if freq is not None and not freq > 0:
        raise _fail(p, where.get("FREQUENCY"), f"FREQUENCY {freq:g} Hz must be > 0 Hz")
    n = len(names)
    per = 16 if kind == "6D" else 3
    angle_names: list[list[str]] = [[] for _ in range(n)]
    has_rot = [kind == "6D"] * n
    # the column-name row: the first line after the header with a cell that is not a number
    name_row = None
    while i < len(lines) and not lines[i].strip():
        i += 1
    if i < len(lines) and not all(_is_number(c) for c in lines[i].split("\t")):
        name_row = i
        cols = _name_layout(p, i + 1, lines[i].split("\t"), kind, names, angle_names, has_rot)
        i += 1
    data = [(j + 1, lines[j].split("\t")) for j in range(i, len(lines)) if lines[j].strip()]
    if not data:
        raise _fail(p, None, "no data rows")
    widths = {len(c) for _, c in data}
    if name_row is not None:
        w = len(cols)
        while cols and cols[-1].role == "sep":  # a trailing tab on the name row
            cols.pop()
        w = len(cols)
        rows = []
        for ln, cells in data:
            if len(cells) > w and any(c.strip() for c in cells[w:]):
                raise _fail(p, ln, f"{len(cells)} cells but the column-name row (line {name_row + 1}) names {w}")
            rows.append(cells[:w] + [""] * (w - len(cells)))
        layout: dict[str, object] = {"column_names": True}
    else:
        if len(widths) != 1:
            w0 = len(data[0][1])
            bad = next(ln for ln, c in data if len(c) != w0)
            raise _fail(
                p,
                bad,
                f"{len(next(c for ln2, c in data if ln2 == bad))} cells; the first data row "
                f"(line {data[0][0]}) has {w0}: rows must have one width",
            )
        width = widths.pop()
        rows = [c for _, c in data]
        while width > 1 and all(r[width - 1].strip() == "" for r in rows):
            width -= 1  # trailing tabs (QTM ends every row with one)
        rows = [r[:width] for r in rows]
        cands = _inferred_layouts(n, per, width)
        if not cands:
            raise _fail(
                p,
                data[0][0],
                f"rows have {width} columns; {_items(kind, n)}: {n * per} (+2 for frame "
                "and time" + (", + an empty column between bodies)" if kind == "6D" else ")"),
            )
        fits: list[tuple[int, int, list[_Column]]] = []
        why: list[str] = []
        for ft, sep in cands:
            cc = _columns_for(n, per, ft, sep)
            reason = _check_inferred(rows, cc, freq)
            if reason is None:
                fits.append((ft, sep, cc))
            else:
                why.append(f"{'Frame/Time + ' if ft else ''}{sep} separator(s): {reason}")
        if not fits:
            raise _fail(p, data[0][0], f"{width} columns fit no layout for {_items(kind, n)}: " + "; ".join(why))
        if len(fits) > 1:
            desc = ", ".join(f"{'Frame/Time + ' if ft else ''}{sep} separator(s)" for ft, sep, _ in fits)
            raise _fail(
                p, data[0][0], f"{width} columns fit more than one layout ({desc}); export with the column-name row"
            )
        ft, sep, cols = fits[0]
        layout = {"column_names": False}
    # values
    T = len(rows)
    vals = np.full((T, n, per), np.nan)
    frame = np.arange(1, T + 1, dtype=np.int64)
    t = np.full(T, np.nan)
    have_frame = have_time = False
    for jc, c in enumerate(cols):
        if c.role in ("skip", "sep"):
            if c.role == "sep":
                full = next((r for r in range(T) if rows[r][jc].strip()), None)
                if full is not None:
                    raise _fail(p, data[full][0], f"separator column holds {rows[full][jc]!r}", column=jc + 1)
            continue
        try:
            col = np.array([_num(rows[r][jc]) for r in range(T)])
        except ValueError:
            bad = next(r for r in range(T) if not _is_number(rows[r][jc]))
            raise _fail(p, data[bad][0], f"{rows[bad][jc]!r} is not a number", column=jc + 1) from None
        if c.role == "frame":
            if not np.all(np.isfinite(col)) or np.any(col != np.round(col)):
                bad = int(np.argmax(~np.isfinite(col) | (col != np.round(col))))
                raise _fail(p, data[bad][0], f"frame {rows[bad][jc]!r} is not a whole number", column=jc + 1)
            frame, have_frame = col.astype(np.int64), True
        elif c.role == "time":
            t, have_time = col, True
        else:
            vals[:, c.item, c.field] = col
    if have_time:
        empty = np.flatnonzero(~np.isfinite(t))
        if empty.size:
            raise _fail(p, data[int(empty[0])][0], "time cell is empty")
        step = np.diff(t)
        if np.any(step <= 0):
            k = int(np.argmax(step <= 0))
            raise _fail(
                p, data[k + 1][0], f"time {t[k + 1]:.6g} s does not increase from {t[k]:.6g} s (line {data[k][0]})"
            )
    elif freq is None:
        raise _fail(p, None, f"rows carry no time column and FREQUENCY is {freq_cell or 'missing'}")
    else:
        t = (frame - 1) / freq
    declared_frames = _count(p, header, where, "NO_OF_FRAMES")
    if declared_frames is not None and declared_frames != T:
        raise _fail(
            p, where["NO_OF_FRAMES"], f"{T} data rows but NO_OF_FRAMES says {declared_frames} (truncated export?)"
        )
    layout.update(
        {
            "frame_column": have_frame,
            "time_column": have_time,
            "separator_columns": sum(c.role == "sep" for c in cols),
            "file_version": (header.get("FILE_VERSION") or ["before 2.0.0"])[0],
        }
    )
    out = QtmData(
        kind=kind,
        frequency_hz=freq,
        t_s=np.asarray(t, dtype=np.float64),
        frame=frame,
        names=names,
        xyz=np.zeros((T, n, 3)),
        header=header,
        trajectory_types=header.get("TRAJECTORY_TYPES", []),
        events=events,
        layout=layout,
    )
    if kind == "3D":
        xyz = vals.copy()
        miss = np.all(xyz == 0.0, axis=2) | ~np.isfinite(xyz).all(axis=2)
        xyz[miss] = np.nan
        out.xyz, out.missing = xyz, miss
        return out
    _fill_6d(p, out, vals, angle_names, has_rot, name_row is not None)
    return out


def _fill_6d(
    p: Path, out: QtmData, vals: Array, angle_names: list[list[str]], has_rot: list[bool], named: bool
) -> None:
    T, n, _ = vals.shape
    pos, ang_file, res = vals[:, :, 0:3].copy(), np.deg2rad(vals[:, :, 3:6]), vals[:, :, 6].copy()
    rot = vals[:, :, 7:16].reshape(T, n, 3, 3).transpose(0, 1, 3, 2).copy()  # column by column
    zero = np.all(pos == 0, axis=2) & (np.all(rot.reshape(T, n, 9) == 0, axis=2) | ~np.array(has_rot)[None, :])
    miss = (res == -1) | zero | ~np.isfinite(pos).all(axis=2) | ~np.isfinite(ang_file).all(axis=2)
    for k in range(n):
        if has_rot[k]:
            miss[:, k] |= ~np.isfinite(rot[:, k].reshape(T, 9)).all(axis=1)
    pos[miss], ang_file[miss], res[miss], rot[miss] = np.nan, np.nan, np.nan, np.nan
    names_std = [[a.strip().lower() for a in nm] for nm in angle_names] if named else [list(_STANDARD_ANGLES)] * n
    angles = np.full((T, n, 3), np.nan)
    notes: list[str] = []
    for k in range(n):
        label = ", ".join(a.strip() for a in angle_names[k]) if named else "Roll, Pitch, Yaw (no column names)"
        if has_rot[k]:
            from_rot = angles_from_rotation(rot[:, k])
            gap = _rotation_gap_deg(_rotation_from_angles_v(ang_file[:, k]), rot[:, k])
            if names_std[k] == _STANDARD_ANGLES and gap <= _ANGLE_TOL_DEG:
                angles[:, k] = ang_file[:, k]
            else:
                angles[:, k] = from_rot
                why = (
                    "named in another order or otherwise"
                    if names_std[k] != _STANDARD_ANGLES
                    else "named Roll, Pitch, Yaw but not in the Qualisys standard Rx·Ry·Rz order"
                )
                notes.append(
                    f"body {out.names[k]!r}: angle columns {label} are {why} (another Euler definition, "
                    f"up to {gap:.3g}° from Rot[]); roll/pitch/yaw recomputed from Rot[0..8] with "
                    "R = Rx(roll)·Ry(pitch)·Rz(yaw)"
                )
        else:
            if sorted(names_std[k]) != sorted(_STANDARD_ANGLES):
                raise ProductError(
                    f"{p}: body {out.names[k]!r} has angle columns {label} and no Rot[] columns: "
                    "cannot tell roll, pitch and yaw (export the rotation matrix too)"
                )
            order = [names_std[k].index(a) for a in _STANDARD_ANGLES]
            angles[:, k] = ang_file[:, k][:, order]
            rot[:, k] = _rotation_from_angles_v(angles[:, k])
            if names_std[k] != _STANDARD_ANGLES:
                notes.append(
                    f"body {out.names[k]!r}: angle columns {label} taken by name; without Rot[] their "
                    "Euler order cannot be checked"
                )
    out.xyz, out.angles, out.file_angles, out.residual_mm = pos, angles, ang_file, res
    out.rotation, out.missing = rot, miss
    out.angle_names = [a.strip() for a in angle_names[0]] if named else ["Roll", "Pitch", "Yaw"]
    out.layout["rotation_matrix"] = bool(all(has_rot))
    out.notes = notes


def read_trace_csv(path: str | Path) -> tuple[Array, dict[str, Array]]:
    """A plain CSV trace: header row with ``t_s`` and value columns (units in their names, e.g.
    ``pitch_deg``, ``piston_mm``).  Returns t (T,) s and {column: values (T,)}; empty cells are NaN."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8-sig").splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise ProductError(f"{p}: cannot read as a text CSV file ({exc})") from exc
    rows = [ln for ln in text if ln.strip() and not ln.lstrip().startswith("#")]
    if len(rows) < 2:
        raise ProductError(f"{p}: needs a header row and data rows")
    head = [h.strip() for h in rows[0].split(",")]
    if "t_s" not in head or len(head) < 2:
        raise ProductError(f"{p}: header {head} needs a 't_s' column and at least one value column")
    try:
        data = np.array([[_num(c) for c in r.split(",")] for r in rows[1:]], dtype=np.float64)
    except ValueError as exc:
        raise ProductError(f"{p}: not a number ({exc}); rows must hold {len(head)} numbers") from exc
    if data.ndim != 2 or data.shape[1] != len(head):
        raise ProductError(f"{p}: every row must hold {len(head)} values (as the header)")
    cols = {h: data[:, k] for k, h in enumerate(head)}
    return cols.pop("t_s"), cols
