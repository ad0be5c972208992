"""Routes of the Record page: start/stop a recording on the station's rig, campaigns, reprocessing status.

A recording drives the station's own devices (:meth:`~tankside.server.rig_board.Board.run_devices`: the board's
wavemaker, so the emergency stop reaches it; the virtual flume's cameras on the simulated rig) and runs as the board's
job, so no wavemaker run or probe calibration starts beside it.  It moves the wavemaker and arms the
cameras, so it needs the control lease (:func:`require_control`) and an armed rig (409 while e-stopped);
creating campaigns needs a technician or admin; reading needs a signed-in user.  Included by
:mod:`tankside.server.routes.runs` (one registration line in the app covers both).
"""

from __future__ import annotations

import json
import logging
import math
import pathlib
import shutil
import threading
import time
from collections import deque
from typing import Any

import numpy as np
from fastapi import APIRouter, Depends, HTTPException, Path, Request
from pydantic import BaseModel, Field
from tankside.pipeline.errors import PipelineError
from tankside.server.archive_access import find_run, get_archive, reference_products
from tankside.server.db import Comment
from tankside.server.products_process import products_in_child
from tankside.server.rig_board import Board, get_board
from tankside.server.routes.control import require_control
from tankside.server.routes.wavemaker import consumed_by_recording
from tankside.server.security.auth import Principal, current_user, require_role
from tankside.server.security.paths import PathEscape, safe_join
from tankside.server.station import Station, get_station
from tankside.sessions.archive.index import Archive, run_record, run_subject
from tankside.sessions.errors import NotFoundError, SessionsError

log = logging.getLogger(__name__)

router = APIRouter()  # paths under /api: api_runs includes it under its prefix
staff = require_role("technician", "admin")
ID_MAX = 2**63 - 1  # a database id is a signed 64-bit integer: a larger one cannot exist (and overflows the query)


class RecordRequest(BaseModel):
    session: str = Field(min_length=1, max_length=128, pattern=r"^[^/]+$")
    # a PLAN.csv inside the data directory: relative to it, or absolute (as the Wavemaker page shows it)
    plan_path: str | None = Field(default=None, max_length=1024)
    duration_s: float | None = Field(default=None, gt=0, le=3600)  # required unless stop = reflection
    stop: str = Field(default="duration", pattern="^(duration|reflection)$")
    # stored on the session before a reflection stop is computed (as `tankside record --flume-length ...`)
    flume_length_mm: float | None = Field(default=None, gt=0, le=1e6)
    roi_x_mm: tuple[float, float] | None = None
    depth_mm: float | None = Field(default=None, gt=0, le=10_000)
    fps: float = Field(default=100.0, gt=0, le=1000)
    preroll_s: float = Field(default=0.5, ge=0, le=60)
    mode: str = Field(default="raw", pattern="^(raw|dots)$")
    run_id: int | None = Field(default=None, ge=1, le=ID_MAX)  # a planned campaign run
    body: str = Field(default="", pattern="^(|decay|regular)$")  # markers on a simulated float (sim_rig)
    # simulated cameras: cache still water and one wave period before the run, so rendering (≈6 ms of CPU a
    # pair at 320×240) takes nothing from the station while it records (as `tankside record --prerender`); the
    # default, so a run started from the Record page gets it (null: only above 640×480 px, as the CLI's default).
    # Fronts and ramps of a planned wave still render frame by frame.
    prerender: bool | None = True
    tags: list[str] = Field(default_factory=list, max_length=20)  # each 1–64 characters, no comma
    note: str = Field(default="", max_length=2000)  # kept as the run's first comment, by the operator
    reference_run_id: int | None = Field(default=None, ge=1, le=ID_MAX)  # the run this one's RAO is taken against


class NewCampaign(BaseModel):
    session: str = Field(min_length=1, max_length=128)
    name: str = Field(min_length=1, max_length=128)
    matrix: dict[str, Any]


# --- recording ---------------------------------------------------------------------------------------------
@router.get("/record")
def record_status(
    _: Principal = Depends(current_user), a: Archive = Depends(get_archive), st: Station = Depends(get_station)
) -> dict[str, Any]:
    rs = st.recording
    t = rs["thread"]
    run = run_record(*find_run(a, rs["run_id"])) if rs["run_id"] else None
    pending = [rid for rid, th in list(rs["finishing"].items()) if th.is_alive()]
    if t is not None and t.is_alive() and run is not None and run["state"] not in ("planned", "recording"):
        pending.append(rs["run_id"])  # over, its products still being made
    return {
        "running": bool(t and t.is_alive()),
        "run_id": rs["run_id"],
        "error": rs["error"],
        "run": run,
        "products_pending": sorted(pending),
    }


@router.post("/record", status_code=202)
def start_record(
    body: RecordRequest,
    request: Request,
    p: Principal = Depends(require_control),
    st: Station = Depends(get_station),
    a: Archive = Depends(get_archive),
    board: Board = Depends(get_board),
) -> dict[str, Any]:
    """Start a run on the station's rig; refuses (409) while one records, the board is busy or the rig is
    e-stopped, (422) what the disk cannot hold."""
    from tankside.sessions.recording.runner import SimRunRequest, record_run
    from tankside.sessions.recording.sequence import RecordSettings
    from tankside.sessions.recording.sim_rig import SimRigSpec

    rs = st.recording
    if rs["thread"] is not None and rs["thread"].is_alive():
        row = find_run(a, rs["run_id"])[0] if rs["run_id"] else None
        if row is None or row.state in ("planned", "recording"):
            raise HTTPException(409, f"run {rs['run_id']} is recording; stop it first")
        # its acquisition is over and its devices are free; its products are being made in a process of their
        # own (server/products_process.py), which goes on beside the new run
        rs["finishing"][rs["run_id"]] = rs["thread"]
    why = st.stopped()
    if why:
        raise HTTPException(409, f"{why}: nothing moves until the devices are re-armed")
    if board.busy:
        raise HTTPException(409, f"the rig controller is busy with a {board.job_kind}; wait or stop it")
    plan = plan_file(st.data_dir, body.plan_path) if body.plan_path else None
    if body.body and body.mode != "raw":
        raise HTTPException(422, f"a floating body ({body.body}) is recorded in raw mode, not {body.mode}")
    session_name = body.session
    if body.run_id is not None:  # a planned campaign item: record it in its own session
        planned = a.get_run(body.run_id)  # NotFoundError: 404 (server/error_handlers.py)
        if planned.state != "planned":
            raise HTTPException(409, f"run {body.run_id} is {planned.state}, not planned")
        session_name = next(n for r, n in a.runs() if r.id == body.run_id)
    tags = [t.strip() for t in body.tags]
    bad = next((t for t in tags if not 0 < len(t) <= 64 or "," in t), None)
    if bad is not None:
        raise HTTPException(422, f"tag {bad!r} must be 1 to 64 characters without a comma")
    if body.reference_run_id is not None:
        if body.run_id is not None:
            raise HTTPException(422, f"run {body.run_id} is a campaign run: its reference comes from the campaign")
        try:
            ref = a.get_run(body.reference_run_id)
        except SessionsError:
            raise HTTPException(404, f"reference run {body.reference_run_id} does not exist") from None
        if ref.state != "complete":
            raise HTTPException(
                409,
                f"reference run {body.reference_run_id} is {ref.state}, not complete: "
                "record the reference again or pick another",
            )
    genicam = any(c.driver == "aravis" for c in st.config.cameras)
    if genicam and body.body:
        raise HTTPException(
            422,
            f"a simulated floating body ({body.body}) needs the simulated cameras; this rig's "
            "cameras are GenICam cameras",
        )
    if genicam:  # the rig's cameras: their size and the rig file's grid
        cam0 = st.config.cameras[0]
        spec = SimRigSpec(
            width=cam0.width_px, height=cam0.height_px, rows=st.config.grid.rows, cols=st.config.grid.cols
        )
    else:  # the station's simulated cameras: the rig file's [sim]
        sim = st.config.sim
        spec = SimRigSpec(
            width=sim.width_px, height=sim.height_px, rows=sim.grid_rows, cols=sim.grid_cols, body=body.body
        )
    duration_s = _duration(body, a, plan, session_name)
    settings = RecordSettings(duration_s=duration_s, fps=body.fps, preroll_s=body.preroll_s, mode=body.mode)
    settings.check()  # a SessionsError answers 422 with its message (server/error_handlers.py)
    kept = settings.frames if body.mode == "raw" else -(-settings.frames // settings.decimate)
    need = kept * 2 * spec.width * spec.height / 1.5  # conservative ratio; the recorder re-checks with a measured one
    free = shutil.disk_usage(st.data_dir).free
    if need > free:
        raise HTTPException(422, f"raw recording needs about {need / 1e6:.0f} MB but only {free / 1e6:.0f} MB is free")
    cameras = None
    if genicam:  # the station's own cameras, lent by the Setup page's previews for the run
        from tankside.server.record_cameras import genicam_source
        from tankside.server.routes.cameras import get_live

        cameras = genicam_source(st.config, board, live=get_live(st))
    # BoardUnavailable (a DriverError): 503 (server/error_handlers.py)
    devices = board.run_devices(wavemaker=plan is not None, interlock=lambda: st.estop_reason, cameras=cameras)
    sess = a.get_or_create_session(session_name)
    run_id = body.run_id or a.add_run(sess.id, operator=p.name, mode=body.mode, tags=tags).id
    if body.run_id is not None and tags:
        a.update_run(run_id, tags=sorted({*(a.get_run(run_id).tags or []), *tags}))
    if body.reference_run_id is not None:
        a.update_run(run_id, reference_run_id=body.reference_run_id)
    if body.note.strip():
        with st.db.session() as db_session:
            db_session.add(Comment(user=p.name, subject=run_subject(run_id), text=body.note.strip()))

    def products(run_dir: pathlib.Path, recon: Any) -> dict[str, str]:
        """In a child process below the station's priority, not in its GIL; with the reference run's products
        (as they are when this run's are made) so its RAO map is drawn there too."""
        return products_in_child(run_dir, recon, reference_products(a, a.get_run(run_id)))

    devices.products = products
    req = SimRunRequest(
        session_name,
        plan,
        settings,
        spec,
        operator=p.name,
        wavemaker=plan is not None,
        stop=body.stop,
        prerender=body.prerender,
        tags=tags,
    )
    last = [0.0]
    live = LiveFigures(settings.fps)

    def progress(ev: dict[str, Any]) -> None:
        ev = {**ev, **live.take(ev)}
        st.publish(ev)
        st.publish(
            {
                "type": "run",
                "state": "recording",
                "run": run_id,
                "progress": min(1.0, ev["frames_recorded"] / max(ev["frames_planned"], 1)),
                "frames_recorded": ev["frames_recorded"],
                "frames_planned": ev["frames_planned"],
                "time_left_s": ev["time_left_s"],
            }
        )

    def surface(xyz: Any) -> None:
        live.surface(xyz)
        if st.view is not None and time.monotonic() - last[0] > 0.2:
            last[0] = time.monotonic()
            st.view.update_surface(xyz[..., 0], xyz[..., 1], xyz[..., 2])

    def recorder(r: Any) -> None:
        live.tap(r)
        rs["recorder"] = r

    finished: list[bool] = []

    def devices_done() -> None:
        """Once, when the run no longer needs the devices (before its products are made, so a new run may start
        meanwhile) or, if it never got that far, when it ends: previews back, wavemaker settled, pages told."""
        if finished:
            return
        finished.append(True)
        if previews is not None:
            previews.give_back()
        if devices.wavemaker is not None:
            devices.wavemaker.settle()
            consumed_by_recording(st, board)  # the Wavemaker page is told at once that its arming was used up

    told: list[Any] = []  # the end as last published

    def ended(row: Any) -> None:  # the end as the recorder counted it, told before its products are made
        told.append(row)
        st.publish(
            {
                "type": "run",
                "state": row.state,
                "run": run_id,
                "progress": row.frames_recorded / max(row.frames_planned, 1),  # an aborted run: how far it got
                "frames_recorded": row.frames_recorded,
                "frames_planned": row.frames_planned,
                "frames_dropped": row.frames_dropped,
                "reason": row.reason,
            }
        )
        if row.state != "complete" and st.hub is not None:
            st.hub.alarm("error", f"run {run_id} {row.state}: {row.reason}")

    def work() -> None:
        try:
            row = record_run(
                a,
                req,
                devices,
                run_id=run_id,
                on_progress=progress,
                on_surface=surface,
                on_recorder=recorder,
                on_ended=ended,
            )
            st.publish(
                {"type": "run.products", "run": run_id, "products": sorted(row.products or {}), "reason": row.reason}
            )
            # the products added to the reason (their own failure): told again as the run's end, unless a newer run
            # (recording beside these products) is the station's run now
            if told and told[-1].reason != row.reason and rs["run_id"] == run_id:
                ended(row)
        except Exception as exc:  # record_run has marked the run aborted with the reason
            if rs["run_id"] == run_id:
                rs["error"] = str(exc)
            st.publish({"type": "run", "state": "aborted", "run": run_id, "progress": None, "reason": str(exc)})
            if st.hub is not None:
                st.hub.alarm("error", f"run {run_id} refused: {exc}")
        finally:
            devices_done()
            rs["finishing"].pop(run_id, None)
            if st.hub is not None:
                st.hub.check_health()

    previews = _pause_previews(st) if not genicam else None  # given back once the devices are done (devices_done)
    release = devices.release

    def release_devices() -> None:
        release()
        devices_done()

    devices.release = release_devices
    rs.update(
        run_id=run_id, error="", recorder=None, thread=threading.Thread(target=work, name="recording", daemon=True)
    )
    if devices.wavemaker is not None:  # the board's job: no wavemaker run or calibration beside it
        try:
            board.start_job("recording", work)
        except HTTPException:
            if previews is not None:
                previews.give_back()
            raise
        rs["thread"] = board.job_thread
    else:
        rs["thread"].start()
    st.db.audit(p.name, "run.record", target=str(run_id), session=session_name, duration_s=duration_s, stop=body.stop)
    return {"run_id": run_id, "duration_s": duration_s, "stop": body.stop}


def _pause_previews(st: Station) -> Any:
    """The simulated rig's cameras record the run: the Setup page's previews (when any run) pause until the
    acquisition is over, as they do for GenICam cameras (one stream per camera), instead of rendering and analysing
    the flume beside the recording (measured in a page-driven soak: the previews' rendering, focus metric, peaking
    and JPEG/deflate were most of the station's CPU while it recorded).  Returns the paused previews or None."""
    previews = getattr(st, "_live_cameras", None)
    if previews is None:
        return None
    try:
        previews.lend()
    except Exception as exc:  # a preview that does not let go must not stop the run
        log.warning("previews did not pause for the recording: %s", exc)
        previews.give_back()
        return None
    return previews


def plan_file(data_dir: pathlib.Path, given: str) -> pathlib.Path:
    """The PLAN.csv a request names: a path relative to the data directory, or an absolute one inside it (the
    path the Wavemaker page shows for the plan it armed); 422 naming the data directory otherwise."""
    rel = given
    if given.startswith("/"):
        root = data_dir.resolve()
        try:
            rel = pathlib.Path(given).resolve().relative_to(root).as_posix()
        except (ValueError, OSError):
            raise HTTPException(
                422,
                f"plan {given!r} is outside the data directory {root}: give a path "
                f"inside it (absolute, or relative to it)",
            ) from None
    try:
        plan = safe_join(data_dir, rel)
    except PathEscape as exc:
        raise HTTPException(422, f"{exc} ({data_dir.resolve()})") from None
    if not plan.is_file():
        raise HTTPException(422, f"plan {given!r} not found in the data directory {data_dir.resolve()}")
    return plan


PLAN_FOLDERS = ("wavemaker/plans", "plans")  # where the Wavemaker page keeps plans, and the CLI's habit


def _plan_header(path: pathlib.Path) -> dict[str, Any]:
    """A PLAN.csv's ``# key: value`` header (values JSON-decoded where they are JSON), read up to the rows."""
    out: dict[str, Any] = {}
    with open(path) as fh:
        for line in fh:
            if not line.startswith("#"):
                break
            key, _, val = line[1:].strip().partition(":")
            try:
                out[key.strip()] = json.loads(val.strip())
            except ValueError:
                out[key.strip()] = val.strip()
    return out


@router.get("/record/plans")
def record_plans(
    _: Principal = Depends(current_user), st: Station = Depends(get_station), board: Board = Depends(get_board)
) -> dict[str, Any]:
    """The plans a recording can play, newest first (at most 50): the Wavemaker page's kept plans and
    ``plans/*.csv``; the one armed on the Wavemaker page is marked ``armed``."""
    wm = consumed_by_recording(st, board)  # a plan a recording has played since Arm is no longer armed
    armed = wm.get("plan_file") if wm.get("state") == "armed" else None
    found: list[tuple[float, pathlib.Path]] = []
    for folder in PLAN_FOLDERS:
        d = st.data_dir / folder
        if d.is_dir():
            found += [(f.stat().st_mtime, f) for f in d.glob("*.csv") if f.is_file()]
    out = []
    for mtime, f in sorted(found, reverse=True)[:50]:
        rel = f.relative_to(st.data_dir).as_posix()
        try:
            h = _plan_header(f)
        except (OSError, UnicodeDecodeError):
            continue
        dur = h.get("duration_us")
        out.append(
            {
                "path": rel,
                "abs_path": str(f.resolve()),
                "modified_unix": mtime,
                "armed": rel == armed,
                "waveform": h.get("waveform", ""),
                "parameters": h.get("parameters", {}),
                "duration_s": dur / 1e6 if isinstance(dur, (int, float)) else None,
                "total_steps": h.get("total_steps"),
            }
        )
    return {"plans": out, "armed": armed, "data_dir": str(st.data_dir.resolve())}


class LiveFigures:
    """What the Record page shows live beside the frame counters: time left, the probe samples taken since the
    last progress event and figures of the newest reconstructed surface (η min/max/RMS, mm)."""

    PROBE_POINTS = 200  # per event at most (decimated)

    def __init__(self, fps: float) -> None:
        self.fps = fps
        self._lock = threading.Lock()
        self._samples: deque[tuple[float, list[float]]] = deque(maxlen=20_000)
        self._names: list[str] = []
        self._surface: dict[str, Any] | None = None  # figures of the newest surface, drawn in take()
        self._surfaces = 0
        self._z: Any = None  # the newest surface (rows, cols, 3) mm not drawn yet

    def tap(self, recorder: Any) -> None:
        """Keep a copy of every probe sample the recorder takes (it still journals them itself)."""
        found = getattr(recorder, "probes", None)
        if found is None:
            return
        probes: Any = found
        self._names = list(probes.names)
        figures = self
        if callable(getattr(probes, "read", None)):  # a probe source (the board's stream): copy what it reads
            read = probes.read

            def tapped(timeout_s: float = 0.2) -> Any:
                recs = read(timeout_s)
                with figures._lock:
                    for r in recs:
                        if r.get("k") == "probe":
                            figures._names = list(r["names"])
                            figures._samples.extend((float(t), list(v)) for t, v in zip(r["t"], r["mm"], strict=True))
                return recs

            probes.read = tapped
            return

        class Tap:
            names = probes.names

            def sample(self, t: float) -> Any:
                v = probes.sample(t)
                with figures._lock:
                    figures._samples.append((float(t), [round(float(x), 4) for x in v]))
                return v

        recorder.probes = Tap()

    def surface(self, xyz: Any) -> None:
        """Keep the newest surface (every reconstructed frame, up to 125 a second); its figures are drawn in
        :meth:`take`, once a progress event (4 a second): drawn per frame they cost more CPU than the
        reconstruction at 2048×1536, 27 × 50 dots."""
        with self._lock:
            self._surfaces += 1
            self._z = xyz

    def _figures(self, xyz: Any, count: int) -> dict[str, Any] | None:
        z = np.asarray(xyz)[..., 2]
        ok = np.isfinite(z)
        if not ok.any():
            return None
        zs = z[ok]
        r, c = z.shape[0] // 2, z.shape[1] // 2
        centre = float(z[r, c]) if z.ndim == 2 and np.isfinite(z[r, c]) else None
        return {
            "eta_min_mm": round(float(zs.min()), 3),
            "eta_max_mm": round(float(zs.max()), 3),
            "eta_rms_mm": round(float(np.sqrt(np.mean(zs**2))), 3),
            "eta_centre_mm": None if centre is None else round(centre, 3),
            "measured_points": int(ok.sum()),
            "points": int(z.size),
            "surfaces": count,
            "eta_grid_mm": self.grid(z),
        }

    GRID_MAX = (30, 60)  # the live map's rows × cols at most (a 27 × 50 grid goes whole)

    @classmethod
    def grid(cls, z: Any) -> list[list[float | None]]:
        """η (rows, cols) mm for the Record page's live map: every k-th node so it fits :data:`GRID_MAX`, 0.01 mm,
        None where the node was not measured."""
        z = np.asarray(z, dtype=np.float64)
        if z.ndim != 2:
            return []
        sr, sc = (max(1, math.ceil(n / m)) for n, m in zip(z.shape, cls.GRID_MAX, strict=True))
        return [[round(float(v), 2) if np.isfinite(v) else None for v in row] for row in z[::sr, ::sc]]

    def take(self, ev: dict[str, Any]) -> dict[str, Any]:
        """Fields added to a ``record.progress`` event: ``time_left_s`` (frames still to record / fps),
        ``recording_s`` (frames planned / fps),
        ``probe_names``, ``probe_t_s`` and ``probe_mm`` (the samples since the last event), ``surface``."""
        with self._lock:
            samples = list(self._samples)
            self._samples.clear()
            z, count, self._z = self._z, self._surfaces, None
        if z is not None:  # a newer surface since the last event: its figures (else the last ones again)
            self._surface = self._figures(z, count) or self._surface
        surf = self._surface
        step = max(1, math.ceil(len(samples) / self.PROBE_POINTS))
        samples = samples[::step]
        left = max(0, int(ev.get("frames_planned", 0)) - int(ev.get("frames_recorded", 0))) / self.fps
        return {
            "time_left_s": round(left, 2),
            "recording_s": round(int(ev.get("frames_planned", 0)) / self.fps, 3),
            "probe_names": self._names,
            "probe_t_s": [t for t, _ in samples],
            "probe_mm": [v for _, v in samples],
            "surface": surf,
        }


def _duration(body: RecordRequest, a: Archive, plan: pathlib.Path | None, session: str) -> float:
    """The run's duration, s: as given, or the reflection-free time on the session's flume (the flume fields
    given with the request are checked and stored on the session first; nothing is stored when one is bad)."""
    if body.stop == "duration":
        if body.duration_s is None:
            raise HTTPException(422, "duration_s (s) is required unless stop is 'reflection'")
        return body.duration_s
    from tankside.pipeline.wavemaker.step_schedule import StepPlan
    from tankside.sessions.recording.reflection_stop import reflection_stop

    if body.roi_x_mm is not None and not 0 <= body.roi_x_mm[0] < body.roi_x_mm[1]:
        raise HTTPException(422, f"roi_x_mm {list(body.roi_x_mm)}: need 0 <= X0 < X1 mm")
    if plan is None:
        raise HTTPException(
            422,
            "stopping at the reflection-free time needs a wavemaker plan (plan_path): the "
            "motor start is when the wave front leaves the wavemaker",
        )
    try:
        header = StepPlan.read_csv(plan).header
    except (OSError, PipelineError) as exc:
        raise HTTPException(422, f"plan {body.plan_path}: {exc}") from None
    rig: dict[str, Any] = {}
    if body.flume_length_mm is not None:
        rig["flume_length_mm"] = body.flume_length_mm
    if body.roi_x_mm is not None:
        rig["roi_x_mm"] = list(body.roi_x_mm)
    fields: dict[str, Any] = {"rig_config": rig} if rig else {}
    if body.depth_mm is not None:
        fields["water_depth_mm"] = body.depth_mm
    try:
        sess = a.find_session(session)
        stored, depth = sess.rig_config or {}, sess.water_depth_mm
    except SessionsError:  # a new session: only what the request gives
        stored, depth = {}, None
    rs = reflection_stop({**stored, **rig}, body.depth_mm or depth, header, body.preroll_s)  # SessionsError: 422
    if fields:
        a.get_or_create_session(session)
        a.update_session(session, **fields)
    return round(rs.duration_s, 4)


@router.post("/record/stop")
def stop_record(p: Principal = Depends(require_control), st: Station = Depends(get_station)) -> dict[str, Any]:
    rs = st.recording
    if rs["recorder"] is None or rs["thread"] is None or not rs["thread"].is_alive():
        raise HTTPException(409, "no run is recording")
    rs["recorder"].request_stop(f"stopped by {p.name}")
    return {"run_id": rs["run_id"], "stopping": True}


# --- campaigns and reprocessing ------------------------------------------------------------------------------
@router.post("/campaigns", status_code=201)
def add_campaign(body: NewCampaign, _: Principal = Depends(staff), a: Archive = Depends(get_archive)) -> dict[str, Any]:
    from tankside.sessions.archive.campaign import Matrix, create_campaign, progress

    cid = create_campaign(a, body.session, body.name, Matrix.from_dict(body.matrix))  # SessionsError: 422
    return progress(a, cid)


class CampaignEdit(BaseModel):
    name: str = Field(min_length=1, max_length=128)


@router.patch("/campaigns/{campaign_id}")
def edit_campaign(
    body: CampaignEdit,
    campaign_id: int = Path(ge=1, le=ID_MAX),
    _: Principal = Depends(staff),
    a: Archive = Depends(get_archive),
) -> dict[str, Any]:
    """Rename a campaign (technicians and admins)."""
    from tankside.sessions.archive.campaign import progress, rename

    rename(a, campaign_id, body.name)  # NotFoundError: 404, another SessionsError: 422 (server/error_handlers.py)
    return progress(a, campaign_id)


@router.post("/campaigns/{campaign_id}/runs/{run_id}/redo", status_code=201)
def redo_campaign_run(
    campaign_id: int = Path(ge=1, le=ID_MAX),
    run_id: int = Path(ge=1, le=ID_MAX),
    _: Principal = Depends(staff),
    a: Archive = Depends(get_archive),
) -> dict[str, Any]:
    """Plan a campaign run again (an aborted reference included): the old run is kept; 409 while it is still
    planned or recording, 404 when the campaign has no such run."""
    from tankside.sessions.archive.campaign import progress, redo_item

    try:
        new_id = redo_item(a, campaign_id, run_id)
    except NotFoundError:
        raise  # 404 (server/error_handlers.py)
    except SessionsError as exc:  # a run still planned or recording
        raise HTTPException(409, str(exc)) from None
    return {**progress(a, campaign_id), "redo_run_id": new_id}


@router.get("/campaigns/{campaign_id}")
def get_campaign(
    campaign_id: int = Path(ge=1, le=ID_MAX), _: Principal = Depends(current_user), a: Archive = Depends(get_archive)
) -> dict[str, Any]:
    from tankside.sessions.archive.campaign import progress

    return progress(a, campaign_id)  # NotFoundError: 404 (server/error_handlers.py)


@router.get("/reprocess")
def reprocess_status(_: Principal = Depends(current_user), a: Archive = Depends(get_archive)) -> dict[str, Any]:
    import json

    from tankside.sessions.reconstruct.reprocess import STATUS_FILE

    p = a.data_dir / STATUS_FILE
    return json.loads(p.read_text()) if p.exists() else {"session": None, "done": 0, "total": 0}
