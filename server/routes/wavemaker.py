"""Wavemaker page API: limits, planning as the user types, custom CSV upload, arm / start / stop.

* ``GET  /api/wavemaker/rig``   – the rig's limits (any signed-in user);
* ``POST /api/wavemaker/plan``  – plan a :class:`~.wave_request.WaveRequest` and return the preview, or 422
  with ``{"message", "limit", "value", "limit_value", "unit", "t_s"}`` naming the first exceeded limit
  (any signed-in user; it changes nothing);
* ``POST /api/wavemaker/csv``   – upload a custom ``t_s,x_mm`` series (technician);
* ``POST /api/wavemaker/arm``   – plan again on the server, keep the accepted ``PLAN.csv`` under
  ``<data_dir>/wavemaker/plans/PLAN-<UTC time>.csv`` (path returned) and arm the board;
* ``POST /api/wavemaker/start`` – play the armed plan in the background; ``stop`` halts it now;
* ``GET  /api/wavemaker/state`` – the run state (also published as ``{"type": "wavemaker", ...}`` events).

An armed plan stays armed only while nothing else plays the board: once a recording (the Record page) has started
the wavemaker since Arm, the board was readied for the recording's plan, so the job says ``idle`` with the run that
played it (:func:`consumed_by_recording`; reading the state checks, so does Start).

Arm, start and stop need the control lease (:func:`require_control`).  A refused plan is never stored and
nothing reaches the board: the server plans from the fields itself, and the driver checks again.
"""

from __future__ import annotations

import datetime as dt
import threading
import time
from typing import Any

from fastapi import APIRouter, Depends, HTTPException, Request
from pydantic import BaseModel, Field
from tankside.drivers import protocol as p
from tankside.drivers.base import DeviceState
from tankside.drivers.errors import BoardFault, DeviceStopped, DriverError
from tankside.pipeline.errors import PipelineError, PlanLimitError, WaveformError
from tankside.pipeline.wavemaker.step_schedule import StepPlan
from tankside.server.rig_board import Board, config_rig, get_board, public_state, publish_job, start_homing
from tankside.server.routes import wave_preview
from tankside.server.routes.control import require_control, technician
from tankside.server.routes.wave_request import Refused, WaveRequest, limits, plan_request, store_csv, summary
from tankside.server.security.auth import Principal, client_of, current_user
from tankside.server.station import Station, get_station

router = APIRouter(prefix="/api/wavemaker")


def _state(board: Board) -> dict[str, Any]:
    return board.jobs.setdefault("wavemaker", {"state": "idle"})


def _publish(st: Station, board: Board, **changes: Any) -> dict[str, Any]:
    return publish_job(st, _state(board), "wavemaker", **changes)


def armed_plan(board: Board) -> tuple[str, StepPlan] | None:
    """The armed plan's path and schedule (the recorder may take it), or None."""
    s = _state(board)
    plan = s.get("_plan")
    return (str(s["plan_path"]), plan) if isinstance(plan, StepPlan) else None


def _public(s: dict[str, Any]) -> dict[str, Any]:
    return public_state(s)


_consumed_lock = threading.Lock()


def consumed_by_recording(st: Station, board: Board) -> dict[str, Any]:
    """The job state, no longer ``armed`` when the wavemaker has started a run since Arm that was not this page's
    Start (a recording on the Record page: it readies the board for its own plan, so the arming is used up; the
    device counts every run it starts, ``runs_started``). Then the plan is dropped and every page is told."""
    with _consumed_lock:
        s = _state(board)
        wm = board.wavemaker
        if s.get("state") != "armed" or wm is None or wm.runs_started <= int(s.get("_runs_at_arm", 0)):
            return s
        run = (st.hub.run if st.hub is not None else None) or {}
        by = f"the recording of run {run['run']}" if run.get("run") is not None else "a recording"
        s.pop("_plan", None)
        return _publish(
            st,
            board,
            state="idle",
            finished_at=time.time(),
            message=f"the armed plan was used up: {by} (Record page) played the board since Arm; arm again to run here",
        )


def _board_words(body: dict[str, Any], board: Board) -> dict[str, Any]:
    """Say so when the step-rate limit that refused a plan is the board's own ceiling, not the rig's."""
    ceiling = board.rig().max_step_rate_hz
    if body.get("limit") == "max_step_rate_hz" and ceiling < config_rig(board.config).max_step_rate_hz:
        return body | {"message": f"{body['message']} (this board steps at most {ceiling:g} Hz)", "board_limit": True}
    return body


@router.get("/rig")
def rig_limits(_: Principal = Depends(current_user), board: Board = Depends(get_board)) -> dict[str, Any]:
    return {"limits": limits(board.rig())}


@router.post("/plan")
def plan(
    req: WaveRequest,
    _: Principal = Depends(current_user),
    st: Station = Depends(get_station),
    board: Board = Depends(get_board),
) -> dict[str, Any]:
    rig = board.rig()
    try:
        planned = plan_request(req, rig, st.data_dir)
    except Refused as exc:
        raise HTTPException(422, _board_words(exc.body, board)) from None
    return {
        "summary": summary(planned, rig),
        "limits": limits(rig),
        "preview": wave_preview.preview(planned.traj, planned.ratio, rig, planned.plan),
    }


class CsvUpload(BaseModel):
    filename: str = Field(default="", max_length=200)
    text: str


@router.post("/csv")
def upload_csv(
    body: CsvUpload, _: Principal = Depends(technician), st: Station = Depends(get_station)
) -> dict[str, Any]:
    try:
        cid, traj = store_csv(st.data_dir, body.text)
    except WaveformError as exc:
        raise HTTPException(422, {"message": str(exc)}) from None
    return {"csv_id": cid, "duration_s": traj.duration_s, "filename": body.filename}


@router.get("/state")
def state(
    _: Principal = Depends(current_user), st: Station = Depends(get_station), board: Board = Depends(get_board)
) -> dict[str, Any]:
    return _public(consumed_by_recording(st, board)) | {"board": board.describe()}


def _not_stopped(st: Station) -> None:
    why = st.stopped()
    if why:
        raise HTTPException(409, f"{why}: re-arm the devices on the Setup page first")


@router.post("/arm")
def arm(
    req: WaveRequest,
    request: Request,
    who: Principal = Depends(require_control),
    st: Station = Depends(get_station),
    board: Board = Depends(get_board),
) -> dict[str, Any]:
    rig = board.rig()
    try:
        planned = plan_request(req, rig, st.data_dir)  # refused → 422; nothing stored, nothing sent
    except Refused as exc:
        raise HTTPException(422, _board_words(exc.body, board)) from None
    if board.busy:
        raise HTTPException(409, f"the rig controller is busy with a {board.job_kind}; wait or stop it")
    _not_stopped(st)
    wm, _rail = board.connect()
    try:
        wm.check(planned.plan)  # the board's own step-rate ceiling (read from it) may be below the rig's
        wm.prepare(planned.plan)  # segments made now: Start starts at once
    except PlanLimitError as exc:
        raise HTTPException(
            422,
            {
                "message": str(exc),
                "limit": exc.limit,
                "value": exc.value,
                "limit_value": exc.limit_value,
                "unit": exc.unit,
                "t_s": exc.t_s,
            },
        ) from None
    except DriverError as exc:
        raise HTTPException(409, f"board refused to arm: {exc}") from None
    try:
        wm.configure()
        wm.arm()
    except DriverError as exc:
        raise HTTPException(409, f"board refused to arm: {exc}") from None
    folder = st.data_dir / "wavemaker" / "plans"
    folder.mkdir(parents=True, exist_ok=True)
    stamp = dt.datetime.now(dt.UTC).strftime("%Y%m%dT%H%M%S_%fZ")
    path = folder / f"PLAN-{stamp}.csv"
    planned.plan.write_csv(path)
    rel = path.relative_to(st.data_dir).as_posix()
    st.db.audit(who.name, "wavemaker.arm", target=rel, client=client_of(request), request=req.model_dump())
    s = _publish(
        st,
        board,
        state="armed",
        plan_path=str(path),
        plan_file=rel,
        request=req.model_dump(),
        summary=summary(planned, rig),
        executed_steps=0,
        message="",
        _plan=planned.plan,
        _runs_at_arm=wm.runs_started,
        started_at=None,
        finished_at=None,
    )
    return _public(s)


def _run(st: Station, board: Board, plan: StepPlan, user_stop: threading.Event) -> None:
    wm = board.wavemaker
    assert wm is not None and board.link is not None
    link, done = board.link, threading.Event()

    def monitor() -> None:
        while not done.wait(0.25):
            try:
                sts = link.status()
            except DriverError:
                continue
            _publish(st, board, executed_steps=sts.executed_steps, position_steps=sts.position_steps)

    threading.Thread(target=monitor, daemon=True).start()
    try:
        rep = wm.run(plan)
        q = wm.last_stream.min_queue_s if wm.last_stream is not None else None
        _publish(
            st,
            board,
            state="done",
            executed_steps=rep.executed_steps,
            position_steps=rep.final_position_steps,
            finished_at=time.time(),
            message=f"finished: {rep.executed_steps}/{plan.total_steps} steps",
            min_queue_s=q,
        )
    except BoardFault as exc:
        if (
            user_stop.is_set()
            and exc.fault == p.Fault.ESTOP
            and wm.state == DeviceState.STOPPED
            and wm.health()["detail"] != "emergency stop"
        ):
            wm.rearm()  # the technician's own stop, not the emergency stop: ready for the next run
            _publish(st, board, state="stopped", finished_at=time.time(), message=f"stopped by the user: {exc}")
        else:
            _publish(st, board, state="stopped", finished_at=time.time(), message=str(exc))
    except DeviceStopped as exc:
        _publish(st, board, state="stopped", finished_at=time.time(), message=str(exc))
    except (DriverError, PipelineError) as exc:
        _publish(st, board, state="failed", finished_at=time.time(), message=str(exc))
    finally:
        done.set()
        wm.settle()
        s = _state(board)
        s.pop("_plan", None)  # a plan runs once; arm again for the next run
        st.publish({"type": "wavemaker", **_public(s)})
        if st.hub is not None:
            st.hub.check_health()


@router.post("/start")
def start(
    request: Request,
    who: Principal = Depends(require_control),
    st: Station = Depends(get_station),
    board: Board = Depends(get_board),
) -> dict[str, Any]:
    used = str(consumed_by_recording(st, board).get("message") or "")
    armed = armed_plan(board)
    if armed is None or _state(board).get("state") != "armed":
        why = f" ({used})" if used.startswith("the armed plan was used up") else ""
        raise HTTPException(409, f"no armed plan: arm a waveform first{why}")
    _not_stopped(st)
    user_stop = threading.Event()
    board.start_job("wavemaker run", lambda: _run(st, board, armed[1], user_stop))
    _state(board)["_user_stop"] = user_stop
    st.db.audit(who.name, "wavemaker.start", target=_state(board)["plan_file"], client=client_of(request))
    scale = board.link.info.time_scale if board.link is not None and board.link.info else 1.0
    return _public(
        _publish(st, board, state="running", started_at=time.time(), time_scale=scale, message=f"running {armed[0]}")
    )


@router.post("/home")
def home(
    request: Request,
    who: Principal = Depends(require_control),
    st: Station = Depends(get_station),
    board: Board = Depends(get_board),
) -> dict[str, Any]:
    """Home the plunger (after a fault, say); 409 while e-stopped or while the board is busy."""
    start_homing(st, board, lambda **changes: _publish(st, board, **changes), message="homing against the limit switch")
    st.db.audit(who.name, "wavemaker.home", client=client_of(request))
    return _public(_state(board))


@router.post("/stop")
def stop(
    request: Request,
    who: Principal = Depends(require_control),
    st: Station = Depends(get_station),
    board: Board = Depends(get_board),
) -> dict[str, Any]:
    """Halt the plunger now (the board's software stop; the next run re-arms it)."""
    s = _state(board)
    flag = s.get("_user_stop")
    if isinstance(flag, threading.Event):
        flag.set()
    if board.link is not None and board.link.info is not None:
        try:
            board.link.request(p.Cmd.ESTOP, timeout_s=1.0)
        except DriverError as exc:
            raise HTTPException(503, f"stop did not reach the board: {exc}") from None
    st.db.audit(who.name, "wavemaker.stop", client=client_of(request))
    if not board.wait(5.0):
        raise HTTPException(503, "the run did not end within 5 s of the stop; use the emergency stop")
    if s.get("state") == "armed":  # stopped before it started: the board is disarmed, the plan dropped
        s.pop("_plan", None)
        _publish(st, board, state="idle", message="disarmed")
    return _public(s)
