"""Runs with sticker markers for the motion-capture tests.

:func:`prepared_marker_run` writes a raw-mode run into an archive the way the recorder lays it out
(``run.json``, ``calibration.json``, ``raw.zarr``, ``journal.jsonl``) from virtual-flume renders of four
markers on a float in free pitch decay (:meth:`FlumeRenderer.render_points`), without the wavemaker or the
recording threads; :func:`recorded_body_run` records one through the simulated rig (``SimRigSpec(body=…)``).
"""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
from tankside.pipeline.calibration.formats import write_json
from tankside.pipeline.flume.render import FlumeRenderer, Optics
from tankside.pipeline.flume.scene import CameraSpec, FlumeScene
from tankside.pipeline.wec.rigid_body import rotation_from_angles
from tankside.sessions.archive.index import Archive, utcnow
from tankside.sessions.archive.journal import Journal, atomic_write_json
from tankside.sessions.archive.rawstore import RawLayout, RawWriter
from tankside.sessions.recording.sequence import RecordSettings

DECK = np.array([[-45.0, -30.0, 18.0], [50.0, -25.0, 22.0], [40.0, 35.0, 15.0], [-35.0, 30.0, 25.0]])
HINGE = np.array([0.0, 0.0, 50.0])


def decay_pitch_rad(t: np.ndarray, zeta: float, fn: float, pitch0_deg: float = 8.0, release_s: float = 0.2) -> Any:
    """Free decay of a damped oscillator released from rest at ``release_s`` (held before)."""
    tau = np.maximum(np.asarray(t, dtype=np.float64) - release_s, 0.0)
    wn = 2 * np.pi * fn
    wd = wn * np.sqrt(1 - zeta**2)
    return (
        np.deg2rad(pitch0_deg)
        * np.exp(-zeta * wn * tau)
        * (np.cos(wd * tau) + zeta / np.sqrt(1 - zeta**2) * np.sin(wd * tau))
    )


def renderer() -> FlumeRenderer:
    """The default simulated rig's geometry (320×240 px, ≈ 2 m) with sticker-marker spots."""
    f = 5500.0 * 320 / 1024
    cams = [CameraSpec(position_mm=(-150.0, y, 1950.0), focal_px=f, image_size=(320, 240)) for y in (-400.0, 400.0)]
    return FlumeRenderer(scene=FlumeScene(cameras=cams), optics=Optics(spot_mm=2.5, blur_px=0.8), seed=3)


def prepared_marker_run(
    archive: Archive,
    session: str = "body",
    seconds: float = 4.0,
    fps: float = 25.0,
    zeta: float = 0.06,
    fn: float = 1.2,
    markers: np.ndarray = DECK,
    mode: str = "raw",
) -> tuple[int, dict[str, Any]]:
    """A complete run of markers on a float in free decay; returns (run id, true body parameters).
    ``mode="dots"`` keeps raw frames every 10 frames only, as a dots-mode recording does."""
    r = renderer()
    settings = RecordSettings(duration_s=seconds, fps=fps, preroll_s=0.0, mode=mode)
    n = settings.frames
    sess = archive.get_or_create_session(session)
    run = archive.add_run(sess.id, mode=mode, fps=fps, duration_s=seconds, frames_planned=n)
    d = archive.run_dir(run)
    d.mkdir(parents=True)
    t = np.arange(n) / fps
    theta = decay_pitch_rad(t, zeta, fn)
    first = r.render_points((markers @ rotation_from_angles(0, float(theta[0]), 0).T + HINGE)[None]).images
    store = RawWriter(
        d / "raw.zarr",
        RawLayout(2, first[0].shape[0], first[0].shape[1], "uint8", n, 1 if mode == "raw" else settings.decimate),
    )
    write_json(r.rig, d / "calibration.json")
    body = {"motion": "decay", "damping_ratio": zeta, "natural_hz": fn, "pitch0_deg": 8.0}
    atomic_write_json(d / "run.json", {"settings": asdict(settings), "rig": {"body": body}})
    j = Journal(d / "journal.jsonl")
    for i in range(n):
        pts = markers @ rotation_from_angles(0, float(theta[i]), 0).T + HINGE
        store.write_frame(i, r.render_points(pts[None]).images)
        j.write("frame", id=i, t=i / fps)
    j.close()
    archive.update_run(
        run.id,
        state="complete",
        started=utcnow(),
        ended=utcnow(),
        frames_recorded=n,
        products={"raw": "raw.zarr", "journal": "journal.jsonl", "calibration": "calibration.json"},
    )
    return run.id, body


def run_dir(archive: Archive, run_id: int) -> Path:
    return archive.run_dir(archive.get_run(run_id))


def recorded_body_run(
    archive: Archive,
    body: str = "decay",
    seconds: float = 6.0,
    fps: float = 25.0,
    preroll_s: float = 0.5,
    session: str = "float",
) -> int:
    """Record a run of the simulated float (``SimRigSpec(body=…)``) through the real recorder; returns its id.
    The recording runs in real time (``seconds`` of wall clock); run.json's ``rig.body`` holds the truth."""
    from tankside.sessions.recording.runner import SimRunRequest, record_run
    from tankside.sessions.recording.sim_rig import SimRigSpec

    settings = RecordSettings(duration_s=seconds, fps=fps, preroll_s=preroll_s, mode="raw")
    row = record_run(archive, SimRunRequest(session, None, settings, SimRigSpec(body=body), wavemaker=False))
    assert row.state == "complete", row.reason
    return int(row.id)


def wait_tracked(client: Any, run_id: int, timeout: float = 60.0) -> dict[str, Any]:
    """Poll ``/api/runs/{id}/tracks/status`` until the tracking job is no longer running; its last status."""
    import time

    end = time.monotonic() + timeout
    while time.monotonic() < end:
        st = client.get(f"/api/runs/{run_id}/tracks/status").json()
        if st["state"] != "running":
            return dict(st)
        time.sleep(0.05)
    raise AssertionError(f"tracking of run {run_id} did not finish in {timeout} s")


def station_app(data: Path) -> Any:
    """A station app on ``data`` with one user per role (password ``station_helpers.PASSWORD``)."""
    from station_helpers import PASSWORD, ROLES, make_config
    from tankside.server.app import create_app
    from tankside.server.security.accounts import add_user

    app = create_app(make_config(data))
    for role in ROLES:
        add_user(app.state.station.db, role, role, PASSWORD)
    return app


def track_through_api(tech: Any, run_id: int, markers: int = 4) -> dict[str, Any]:
    """Start tracking ``run_id`` as the signed-in technician ``tech`` and wait for it; asserts it finished."""
    r = tech.post(f"/api/runs/{run_id}/tracks", json={"markers": markers})
    assert r.status_code == 202, r.text
    st = wait_tracked(tech, run_id)
    assert st["state"] == "done", st
    return st
