"""JSON of the motion-capture routes (:mod:`.tracks`): trajectories, free decay and power from a run's tracks.

Bad parameters raise ``HTTPException(422)`` with a message naming the value, its unit and the limit.  Arrays are
decimated to at most ``max_points`` samples (every k-th); NaN (not measured) becomes null.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from fastapi import HTTPException
from tankside.pipeline.errors import PipelineError
from tankside.pipeline.wec.markers import MarkerTracks, marker_distance
from tankside.pipeline.wec.rigid_body import rigid_body_poses
from tankside.server.values import parse_window
from tankside.sessions.wec.traces import QUANTITIES, Trace, from_tracks


def decimation(n: int, max_points: int) -> int:
    """The step k that keeps every k-th of ``n`` samples, at most ``max_points`` of them."""
    return max(1, -(-n // max_points))


def json_list(v: Any, step: int = 1, digits: int = 5) -> list[float | None]:
    """Every ``step``-th value rounded to ``digits``; NaN (not measured) → None."""
    arr = np.asarray(v, dtype=np.float64)[::step]
    return [None if not np.isfinite(x) else round(float(x), digits) for x in arr]


def check_quantity(quantity: str) -> None:
    """422 unless ``quantity`` is one a stereo trace can be of."""
    if quantity not in QUANTITIES:
        raise HTTPException(422, f"quantity {quantity!r} must be one of {', '.join(QUANTITIES)}")


def tracks_response(tr: MarkerTracks, max_points: int) -> dict[str, Any]:
    T, N = tr.xyz.shape[:2]
    k = decimation(T, max_points)
    measured = tr.measured
    markers = []
    for m in range(N):
        res = tr.residual_px[:, m]
        markers.append(
            {
                "name": tr.names[m],
                "x": json_list(tr.xyz[:, m, 0], k, 4),
                "y": json_list(tr.xyz[:, m, 1], k, 4),
                "z": json_list(tr.xyz[:, m, 2], k, 4),
                "measured_percent": round(100 * float(measured[:, m].mean()), 2),
                "median_residual_px": float(np.nanmedian(res)) if np.isfinite(res).any() else None,
            }
        )
    out: dict[str, Any] = {
        "t_s": json_list(tr.t_s, k, 5),
        "frames": T,
        "step": k,
        "names": tr.names,
        "markers": markers,
        "measured_percent": round(100 * float(measured.mean()), 2) if measured.size else 0.0,
        "median_residual_px": float(np.nanmedian(tr.residual_px)) if np.isfinite(tr.residual_px).any() else None,
        "angles_deg": None,
        "distance_mm": None,
    }
    if N >= 3:
        try:
            poses = rigid_body_poses(tr.xyz)
        except PipelineError:
            poses = None
        if poses is not None:
            ang = np.degrees(poses.angles)
            out["angles_deg"] = {name: json_list(ang[:, i], k, 4) for i, name in enumerate(("roll", "pitch", "yaw"))}
    if N == 2:
        out["distance_mm"] = json_list(marker_distance(tr, 0, 1), k, 4)
    return out


def _trace(tr: MarkerTracks, quantity: str, marker: int) -> Trace:
    check_quantity(quantity)
    n = tr.xyz.shape[1]
    if quantity in ("pitch", "roll", "yaw") and n < 3:
        raise HTTPException(422, f"quantity {quantity} needs ≥ 3 markers (a rigid-body pose); the tracks hold {n}")
    if quantity == "distance" and n < 2:
        raise HTTPException(422, f"quantity distance needs 2 markers; the tracks hold {n}")
    if marker >= n:
        raise HTTPException(422, f"marker {marker} must be below {n} (the tracks hold {n} markers)")
    return from_tracks(tr, quantity, (marker, (marker + 1) % n) if quantity == "distance" else (marker, 0))


def _finite(name: str, value: float | None, unit: str) -> None:
    if value is not None and not np.isfinite(value):
        raise HTTPException(422, f"{name} {value} {unit} must be finite")


def decay_response(
    tr: MarkerTracks,
    quantity: str,
    marker: int,
    inertia: float | None,
    stiffness: float | None,
    start: float | None,
    prominence: float | None,
    max_points: int,
) -> dict[str, Any]:
    from tankside.pipeline.wec.analysis import free_decay

    _finite("inertia", inertia, "kg·m²")
    _finite("stiffness", stiffness, "N·m/rad")
    _finite("start", start, "s")
    trace = _trace(tr, quantity, marker)
    try:
        res = free_decay(
            trace.t_s, trace.values, min_prominence=prominence, start_s=start, inertia=inertia, stiffness=stiffness
        )
    except PipelineError as exc:
        raise HTTPException(422, f"{trace.name}: {exc}") from None
    k = decimation(len(trace.t_s), max_points)
    return {
        "quantity": quantity,
        "name": trace.name,
        "unit": trace.unit,
        **res.as_dict(),
        "t_s": json_list(trace.t_s, k),
        "values": json_list(trace.values, k),
    }


def _window(text: str | None) -> tuple[float, float] | None:
    try:
        return parse_window(text)
    except ValueError as exc:
        raise HTTPException(422, str(exc)) from None


def power_response(
    tr: MarkerTracks,
    quantity: str,
    marker: int,
    damping: float,
    stiffness: float,
    scale: float,
    window: str | None,
    max_points: int,
) -> dict[str, Any]:
    from tankside.sessions.wec.power import power_summary

    win = _window(window)
    trace = _trace(tr, quantity, marker)
    d, t, p = power_summary(trace, damping, stiffness, scale, win)  # a SessionsError answers 422 (error_handlers)
    k = decimation(len(t), max_points)
    return {"quantity": quantity, "name": trace.name, "t_s": json_list(t, k), "power_w": json_list(p, k, 7), **d}


def rao_response(
    run_dir: Any,
    quantity: str,
    probe: str | None,
    window: str | None,
    freq_hz: float | None,
    scale: float,
    zero: str,
    max_points: int,
) -> dict[str, Any]:
    """Regular-wave response of the run (eq. 4.10): :func:`tankside.sessions.wec.rao.rao_row` of its tracks and
    front probe, plus both traces (motion in its unit, probe η mm) decimated for plotting."""
    from tankside.sessions.wec.rao import rao_row, run_test

    check_quantity(quantity)
    if freq_hz is not None and not (np.isfinite(freq_hz) and freq_hz > 0):
        raise HTTPException(422, f"frequency {freq_hz} Hz must be finite and > 0 Hz")
    win = _window(window)
    test = run_test(run_dir, quantity, probe, name="this run", zero=zero)  # errors answer 422 (error_handlers)
    if freq_hz is not None:
        test.freq_hz, test.freq_from = float(freq_hz), "given"
    row = rao_row(test, win, scale)
    km, kp = decimation(len(test.motion.t_s), max_points), decimation(len(test.probe.t_s), max_points)
    return {
        **row,
        "window_s": list(win) if win else None,
        "motion": {
            "name": test.motion.name,
            "unit": test.motion.unit,
            "t_s": json_list(test.motion.t_s, km),
            "values": json_list(test.motion.values, km),
        },
        "probe": {
            "name": test.probe.name,
            "t_s": json_list(test.probe.t_s, kp),
            "eta_mm": json_list(test.probe.values, kp),
        },
    }
