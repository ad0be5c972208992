"""Probes page API: the auto-calibration wizard and each probe's calibration history.

* ``POST /api/probes/calibrate`` – start the 13 up / 26 down / 13 up routine for a probe (control lease);
* ``GET  /api/probes/calibration`` – the wizard's state: ``points`` so far (index, rail position mm, mean
  reading, pass), then ``fit`` (gain per mm, offset, R², residuals mm, hysteresis mm); the same object is
  published as ``{"type": "probe_cal", ...}`` on every point and state change;
* ``POST /api/probes/calibration/accept`` – store the fit as the probe's current calibration (history kept,
  the CLI's storage ``<data_dir>/probes/<probe>.json``); ``redo`` discards it and runs again; ``stop`` halts;
* ``GET  /api/probes`` and ``GET /api/probes/{probe}/history`` – every probe's current calibration / history.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Any

from fastapi import APIRouter, Depends, HTTPException, Request
from pydantic import BaseModel, ConfigDict, Field
from tankside.drivers import protocol as p
from tankside.drivers.errors import BoardFault, DeviceStopped, DriverError
from tankside.drivers.probe import CalibrationSettings, CalPoint, ProbeCalibrator
from tankside.pipeline.errors import PipelineError
from tankside.pipeline.probes import calibration as pc
from tankside.server.rig_board import Board, get_board, public_state, publish_job, start_homing
from tankside.server.routes.control import require_control
from tankside.server.security.auth import Principal, client_of, current_user
from tankside.server.station import Station, get_station

router = APIRouter(prefix="/api/probes")
PROBE_NAME = r"^[A-Za-z0-9_-]{1,64}$"


class CalibrateRequest(BaseModel):
    """The routine's settings (thesis defaults); units in the names."""

    model_config = ConfigDict(extra="forbid")

    probe: str = Field(pattern=PROBE_NAME)
    step_mm: float = Field(default=4.0, gt=0, le=20)
    n_up: int = Field(default=13, ge=1, le=100)
    n_down: int = Field(default=26, ge=1, le=200)
    n_up2: int = Field(default=13, ge=0, le=100)
    move_s: float = Field(default=2.0, gt=0, le=60)
    dwell_s: float = Field(default=4.0, gt=0, le=120)
    sample_hz: int = Field(default=50, ge=1, le=1000)
    settle: float = Field(default=0.25, ge=0, lt=1)

    def settings(self) -> CalibrationSettings:
        return CalibrationSettings(
            self.step_mm, self.n_up, self.n_down, self.n_up2, self.move_s, self.dwell_s, self.sample_hz
        )


def _state(board: Board) -> dict[str, Any]:
    return board.jobs.setdefault("probes", {"state": "idle", "points": []})


def _public(s: dict[str, Any]) -> dict[str, Any]:
    return public_state(s)


def _publish(st: Station, board: Board, **changes: Any) -> dict[str, Any]:
    return publish_job(st, _state(board), "probe_cal", **changes)


def _calibrate(st: Station, board: Board, req: CalibrateRequest) -> None:
    _wm, rail = board.connect()
    assert board.link is not None
    settings, passes = req.settings(), req.settings().passes()
    s = _state(board)

    def on_point(pt: CalPoint) -> None:
        reading = float(pc.point_means([pt.samples], req.settle)[0])
        s["points"].append(
            {
                "index": pt.index,
                "position_mm": pt.position_mm,
                "reading": reading,
                "pass": passes[pt.index] if pt.index < len(passes) else "?",
                "samples": int(pt.samples.size),
            }
        )
        _publish(st, board)

    rail.set_busy(f"calibrating probe {req.probe}")
    try:
        points = ProbeCalibrator(board.link, settings).run(on_point=on_point)
        cal = pc.fit_points(req.probe, points, settings, req.settle, board.link.info.port if board.link.info else "")
        _publish(
            st,
            board,
            state="fitted",
            fit=_fit_json(cal),
            _cal=cal,
            finished_at=time.time(),
            message=f"{len(points)} points fitted: accept or redo",
        )
    except (BoardFault, DeviceStopped) as exc:
        _publish(st, board, state="stopped", finished_at=time.time(), message=str(exc))
    except (DriverError, PipelineError) as exc:
        _publish(st, board, state="failed", finished_at=time.time(), message=str(exc))
    finally:
        rail.set_idle()
        if st.hub is not None:
            st.hub.check_health()


def _fit_json(cal: pc.ProbeCalibration) -> dict[str, Any]:
    d = cal.to_dict()
    d.pop("meta", None)
    return d


def _start(st: Station, board: Board, req: CalibrateRequest) -> dict[str, Any]:
    why = st.stopped()
    if why:
        raise HTTPException(409, f"{why}: re-arm the devices on the Setup page first")
    board.connect()
    s = _state(board)
    rev = s.get("rev", 0)
    s.clear()
    s.update(
        rev=rev,
        state="running",
        probe=req.probe,
        request=req.model_dump(),
        points=[],
        expected=req.settings().points,
        fit=None,
        started_at=time.time(),
        finished_at=None,
        duration_s=req.settings().duration_s,
        message=f"calibrating {req.probe}",
        time_scale=board.link.info.time_scale if board.link and board.link.info else 1.0,
    )
    board.start_job("probe calibration", lambda: _calibrate(st, board, req))
    return _public(_publish(st, board))


@router.post("/calibrate")
def calibrate(
    req: CalibrateRequest,
    request: Request,
    who: Principal = Depends(require_control),
    st: Station = Depends(get_station),
    board: Board = Depends(get_board),
) -> dict[str, Any]:
    if board.busy:
        raise HTTPException(409, f"the rig controller is busy with a {board.job_kind}; wait or stop it")
    out = _start(st, board, req)
    st.db.audit(who.name, "probe.calibrate", target=req.probe, client=client_of(request))
    return out


@router.post("/home")
def home(
    request: Request,
    who: Principal = Depends(require_control),
    st: Station = Depends(get_station),
    board: Board = Depends(get_board),
) -> dict[str, Any]:
    """Home the probe rail (after a fault, say); 409 while e-stopped or while the board is busy."""
    start_homing(
        st,
        board,
        lambda **changes: _publish(st, board, **changes),
        message="homing the rail against the limit switch",
        fit=None,
        points=[],
    )
    st.db.audit(who.name, "probe.home", client=client_of(request))
    return _public(_state(board))


@router.get("/calibration")
def calibration(_: Principal = Depends(current_user), board: Board = Depends(get_board)) -> dict[str, Any]:
    return _public(_state(board))


def _pending(board: Board) -> pc.ProbeCalibration:
    cal = _state(board).get("_cal")
    if _state(board).get("state") != "fitted" or not isinstance(cal, pc.ProbeCalibration):
        raise HTTPException(409, "no calibration waiting to be accepted: run one first")
    return cal


@router.post("/calibration/accept")
def accept(
    request: Request,
    who: Principal = Depends(require_control),
    st: Station = Depends(get_station),
    board: Board = Depends(get_board),
) -> dict[str, Any]:
    cal = _pending(board)
    cal = dataclasses.replace(cal, meta={**cal.meta, "accepted_by": who.name})
    path = pc.store(cal, st.data_dir)
    st.db.audit(who.name, "probe.accept", target=cal.probe, client=client_of(request), gain=cal.gain)
    s = _publish(
        st,
        board,
        state="accepted",
        _cal=None,
        file=str(path),
        message=f"{cal.probe}: calibration stored in {path.relative_to(st.data_dir).as_posix()}",
    )
    return _public(s)


@router.post("/calibration/redo")
def redo(
    request: Request,
    who: Principal = Depends(require_control),
    st: Station = Depends(get_station),
    board: Board = Depends(get_board),
) -> dict[str, Any]:
    s = _state(board)
    if s.get("state") not in ("fitted", "failed", "stopped"):
        raise HTTPException(409, f"nothing to redo (calibration is {s.get('state')})")
    req = CalibrateRequest(**s["request"])
    st.db.audit(who.name, "probe.redo", target=req.probe, client=client_of(request))
    return _start(st, board, req)


@router.post("/calibration/stop")
def stop(
    request: Request,
    who: Principal = Depends(require_control),
    st: Station = Depends(get_station),
    board: Board = Depends(get_board),
) -> dict[str, Any]:
    if board.link is not None and board.link.info is not None and board.busy:
        try:
            board.link.request(p.Cmd.ESTOP, timeout_s=1.0)
        except DriverError as exc:
            raise HTTPException(503, f"stop did not reach the board: {exc}") from None
    st.db.audit(who.name, "probe.stop", client=client_of(request))
    board.wait(5.0)
    return _public(_state(board))


def _row(cal: pc.ProbeCalibration) -> dict[str, Any]:
    return {
        "probe": cal.probe,
        "gain": cal.gain,
        "offset": cal.offset,
        "r2": cal.r2,
        "points": cal.points,
        "hysteresis_mm": cal.hysteresis_mm,
        "residual_rms_mm": cal.residual_rms_mm,
        "created_unix": cal.created_unix,
        "accepted_by": cal.meta.get("accepted_by"),
    }


@router.get("")
def probes(_: Principal = Depends(current_user), st: Station = Depends(get_station)) -> dict[str, Any]:
    out = []
    for f in sorted((st.data_dir / "probes").glob("*.json")):
        try:
            current, history = pc.load(st.data_dir, f.stem)
        except (PipelineError, ValueError, KeyError, TypeError):
            continue
        out.append(_row(current) | {"calibrations": len(history)})
    return {"probes": out}


@router.get("/{probe}/history")
def history(probe: str, _: Principal = Depends(current_user), st: Station = Depends(get_station)) -> dict[str, Any]:
    try:
        _current, hist = pc.load(st.data_dir, probe)
    except PipelineError as exc:
        raise HTTPException(404, str(exc)) from None
    return {"probe": probe, "history": [_row(h) for h in reversed(hist)]}
