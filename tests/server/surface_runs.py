"""A complete run whose surface.nc holds a known wave (no cameras, no reconstruction: seconds, not minutes).

``wave_surface_run(archive)`` adds a run row (state complete, 20 fps) and writes its ``surface.nc`` with
:class:`~tankside.sessions.products.surface_nc.SurfaceWriter`: η = ``amp_mm`` · sin(2π (x / L − f t)) on a regular
grid (x along the flume, a wave travelling towards +x), with one node missing in every frame.
"""

from __future__ import annotations

import datetime as dt

import numpy as np
from tankside.sessions.archive import run_files as rf
from tankside.sessions.archive.index import Archive, RunRow
from tankside.sessions.products.surface_nc import SurfaceWriter

X0_MM, X1_MM, Y0_MM, Y1_MM = -150.0, 150.0, -80.0, 80.0
MISSING = (2, 3)  # (row, col) never measured


def wave_eta(x: np.ndarray, t: float, amp_mm: float, freq_hz: float, wavelength_mm: float) -> np.ndarray:
    return amp_mm * np.sin(2 * np.pi * (x / wavelength_mm - freq_hz * t))


def wave_surface_run(
    archive: Archive,
    session: str = "playback",
    frames: int = 40,
    fps: float = 20.0,
    rows: int = 9,
    cols: int = 21,
    amp_mm: float = 1.0,
    freq_hz: float = 1.0,
    wavelength_mm: float = 300.0,
) -> RunRow:
    s = archive.get_or_create_session(session)
    now = dt.datetime.now(dt.UTC).replace(tzinfo=None)
    run = archive.add_run(
        s.id,
        state="complete",
        fps=fps,
        duration_s=frames / fps,
        frames_planned=frames,
        frames_recorded=frames,
        waveform="regular",
        started=now,
        ended=now,
        operator="technician",
    )
    d = archive.run_dir(run)
    d.mkdir(parents=True, exist_ok=True)
    x, y = np.meshgrid(np.linspace(X0_MM, X1_MM, cols), np.linspace(Y0_MM, Y1_MM, rows))
    w = SurfaceWriter(d / rf.SURFACE, rows, cols, fps, {"source": "tests/server/surface_runs.py"})
    for i in range(frames):
        z = wave_eta(x, i / fps, amp_mm, freq_hz, wavelength_mm)
        xyz = np.stack([x, y, z], axis=-1)
        xyz[MISSING] = np.nan
        w.append(xyz, np.zeros((rows, cols)), np.array([rows * cols, rows * cols]), rows * cols - 1, 0)
    w.close()
    return archive.update_run(run.id, products={"surface": rf.SURFACE})
