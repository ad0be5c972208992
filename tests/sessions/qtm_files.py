"""QTM TSV files written the way QTM writes them, one writer per documented layout (tests only).

* 3D, QTM 2.x (2010): keyword header without FILE_VERSION or TRAJECTORY_TYPES, no column-name row, optional
  Frame/Time columns, a missing marker as 0 0 0;
* 3D, current (FILE_VERSION 2.0.0): + TRAJECTORY_TYPES and the column-name row ``Frame Time M X M Y M Z``;
* 6D, current (QTM 2019–2026): ``NO_OF_BODIES``, ``BODY_NAMES``, column-name row ``Frame Time B X Y Z Roll Pitch
  Yaw Residual Rot[0]..Rot[8]`` per body;
* 6D, older: several bodies, an empty column between bodies, no Frame/Time columns, with or without the
  column-name row; the Euler angles of a custom definition (``Yaw Pitch Roll``: R = Rz·Ry·Rx);
* frames QTM could not solve: position, angles and Rot[] all 0 with Residual −1.
Values are written with 5 decimals, as QTM does.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from tankside.pipeline.wec.rigid_body import angles_from_rotation, rotation_from_angles


def _header(kind: str, n_frames: int, names: list[str], freq: float, version: str) -> list[str]:
    head = [] if version == "2010" else ["FILE_VERSION\t2.0.0"]
    head += [f"NO_OF_FRAMES\t{n_frames}", "NO_OF_CAMERAS\t8"]
    head.append(f"NO_OF_MARKERS\t{len(names)}" if kind == "3D" else f"NO_OF_BODIES\t{len(names)}")
    head += [
        f"FREQUENCY\t{freq:g}",
        "NO_OF_ANALOG\t0",
        "ANALOG_FREQUENCY\t0",
        "DESCRIPTION\t--",
        "TIME_STAMP\t2010-11-03, 14:21:07\t95211.20311477",
        f"DATA_INCLUDED\t{kind}",
    ]
    if kind == "3D":
        head.append("MARKER_NAMES\t" + "\t".join(names))
        if version != "2010":
            head.append("TRAJECTORY_TYPES\t" + "\t".join(["Measured"] * len(names)))
    else:
        head.append("BODY_NAMES\t" + "\t".join(names))
    return head


def qtm_3d(
    path: Path,
    t: np.ndarray,
    xyz: np.ndarray,
    names: list[str],
    *,
    version: str = "current",
    freq: float = 100.0,
    frame_time: bool = True,
    column_names: bool | None = None,
    column_labels: list[str] | None = None,
) -> Path:
    """xyz (T, N, 3) mm, NaN = missing (written as 0 0 0).  ``column_labels`` overrides the names in the
    column-name row (to write a file whose row disagrees with MARKER_NAMES)."""
    head = _header("3D", len(t), names, freq, version)
    if column_names if column_names is not None else version != "2010":
        labels = column_labels or names
        head.append("\t".join((["Frame", "Time"] if frame_time else []) + [f"{m} {a}" for m in labels for a in "XYZ"]))
    rows = []
    for i, ti in enumerate(t):
        cells = [f"{v:.5f}" for v in np.where(np.isnan(xyz[i]), 0.0, xyz[i]).ravel()]
        rows.append("\t".join(([str(i + 1), f"{ti:.5f}"] if frame_time else []) + cells) + "\t")
    path.write_text("\n".join(head + rows) + "\n")
    return path


def zyx_angles(R: np.ndarray) -> np.ndarray:
    """(…, 3) yaw, pitch, roll (rad) with R = Rz(yaw)·Ry(pitch)·Rx(roll) (a custom QTM Euler definition)."""
    yaw = np.arctan2(R[..., 1, 0], R[..., 0, 0])
    pitch = -np.arcsin(np.clip(R[..., 2, 0], -1, 1))
    roll = np.arctan2(R[..., 2, 1], R[..., 2, 2])
    return np.stack([yaw, pitch, roll], axis=-1)


def qtm_6d(
    path: Path,
    t: np.ndarray,
    bodies: list[tuple[str, np.ndarray, np.ndarray]],
    *,
    freq: float = 100.0,
    frame_time: bool = True,
    column_names: bool = True,
    separators: bool = False,
    euler: str = "Roll Pitch Yaw",
    unsolved: dict[int, list[int]] | None = None,
    version: str = "current",
) -> Path:
    """bodies: (name, position (T, 3) mm, rotation (T, 3, 3)).  ``euler`` "Roll Pitch Yaw" (Qualisys standard,
    R = Rx·Ry·Rz) or "Yaw Pitch Roll" (R = Rz·Ry·Rx, as an older custom definition).  ``unsolved``: body index
    → frames (0-based) QTM could not solve (all 0, Residual −1)."""
    names = [b[0] for b in bodies]
    head = _header("6D", len(t), names, freq, version)
    angle_cols = euler.split()
    if column_names:
        cells = ["Frame", "Time"] if frame_time else []
        for k, name in enumerate(names):
            if k and separators:
                cells.append("")
            cells += [f"{name} X", "Y", "Z", *angle_cols, "Residual", *[f"Rot[{j}]" for j in range(9)]]
        head.append("\t".join(cells))
    rows = []
    for i, ti in enumerate(t):
        cells = [str(i + 1), f"{ti:.5f}"] if frame_time else []
        for k, (_, pos, R) in enumerate(bodies):
            if k and separators:
                cells.append("")
            if unsolved and i in unsolved.get(k, []):
                cells += ["0.00000"] * 6 + ["-1.00000"] + ["0.00000"] * 9
                continue
            ang = np.degrees(angles_from_rotation(R[i]) if euler == "Roll Pitch Yaw" else zyx_angles(R[i]))
            vals = [*pos[i], *ang, 0.61234, *R[i].T.ravel()]  # Rot[] column by column
            cells += [f"{v:.5f}" for v in vals]
        rows.append("\t".join(cells) + "\t")
    path.write_text("\n".join(head + rows) + "\n")
    return path


def body_motion(
    t: np.ndarray, seed: int = 0, yaw0_deg: float = 20.0, yaw_amp_deg: float = 15.0, pitch_amp_deg: float = 8.0
) -> tuple[np.ndarray, np.ndarray]:
    """A floating body: position (T, 3) mm and rotation (T, 3, 3) from roll/pitch/yaw (Qualisys standard)."""
    rng = np.random.default_rng(seed)
    ph = rng.uniform(0, 2 * np.pi, 3)
    rpy = np.stack(
        [
            3.0 * np.sin(2 * np.pi * 0.5 * t + ph[0]),
            pitch_amp_deg * np.sin(2 * np.pi * 0.7 * t + ph[1]),
            yaw0_deg + yaw_amp_deg * np.sin(2 * np.pi * 0.2 * t + ph[2]),
        ],
        1,
    )
    pos = np.stack([-195 + 20 * np.sin(2 * np.pi * 0.3 * t), 2 + 5 * np.cos(2 * np.pi * 0.3 * t), 1 + 0 * t], 1)
    R = np.stack([rotation_from_angles(*np.deg2rad(a)) for a in rpy])
    return pos, R


def write_qtm_3d(
    path: Path,
    t: np.ndarray,
    xyz: np.ndarray,
    names: list[str],
    freq: float = 100.0,
    with_columns: bool = True,
    frames: int | None = None,
) -> Path:
    """A QTM 3D export: keyword header, column-name row, frame/time and X Y Z per marker; missing = 0."""
    head = [
        "FILE_VERSION\t2.0.0",
        f"NO_OF_FRAMES\t{len(t) if frames is None else frames}",
        "NO_OF_CAMERAS\t7",
        f"NO_OF_MARKERS\t{len(names)}",
        f"FREQUENCY\t{freq:g}",
        "NO_OF_ANALOG\t0",
        "ANALOG_FREQUENCY\t0",
        "DESCRIPTION\t--",
        "TIME_STAMP\t2024-04-15, 10:39:38.777\t406646.66137317",
        "DATA_INCLUDED\t3D",
        "EVENT\tstart\t3\t0.02000",
        "MARKER_NAMES\t" + "\t".join(names),
        "TRAJECTORY_TYPES\t" + "\t".join(["Measured"] * len(names)),
    ]
    if with_columns:
        head.append("Frame\tTime\t" + "\t".join(f"{n} {a}" for n in names for a in "XYZ"))
    rows = []
    for i, ti in enumerate(t):
        vals = np.where(np.isnan(xyz[i]), 0.0, xyz[i]).ravel()
        cells = [f"{v:.3f}" for v in vals]
        rows.append("\t".join(([str(i + 1), f"{ti:.5f}"] if with_columns else []) + cells) + "\t")
    path.write_text("\n".join(head + rows) + "\n")
    return path


def write_qtm_6d(path: Path, t: np.ndarray, pos: np.ndarray, rpy_deg: np.ndarray, name: str = "FENDER") -> Path:
    """A QTM 6DOF export (``_6D.tsv``): X Y Z Roll Pitch Yaw Residual Rot[0..8] (column by column)."""
    head = [
        f"NO_OF_FRAMES\t{len(t)}",
        "NO_OF_CAMERAS\t4",
        "NO_OF_BODIES\t1",
        "FREQUENCY\t100",
        "NO_OF_ANALOG\t0",
        "ANALOG_FREQUENCY\t0",
        "DESCRIPTION\t--",
        "TIME_STAMP\t2020-01-22, 17:47:17\t22107.99179716",
        "DATA_INCLUDED\t6D",
        f"BODY_NAMES\t{name}",
        "Frame\tTime\t" + f"{name} X\tY\tZ\tRoll\tPitch\tYaw\tResidual\t" + "\t".join(f"Rot[{k}]" for k in range(9)),
    ]
    rows = []
    for i, ti in enumerate(t):
        R = rotation_from_angles(*np.deg2rad(rpy_deg[i]))
        cells = [*pos[i], *rpy_deg[i], 0.8, *R.T.ravel()]
        rows.append("\t".join([str(i + 1), f"{ti:.5f}"] + [f"{v:.6f}" for v in cells]) + "\t")
    path.write_text("\n".join(head + rows) + "\n")
    return path
