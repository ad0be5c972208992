"""Probes page API: the auto-calibration wizard and each probe's calibration history.

* ``POST /api/probes/calibrate`` – start the 13 up / 26 down / 13 up routine for a probe (control lease);
* ``GET  /api/probes/calibration`` – the wizard's state: ``points`` so far (index, rail position mm, mean
  reading, pass), then ``fit`` (gain per mm, offset, R², residuals mm, hysteresis mm); the same object is
  published as ``{"type": "probe_cal", ...}`` on every point and state change;
* ``POST /api/probes/calibration/accept`` – store the fit as the probe's current calibration (history kept,
  the CLI's storage ``<data_dir>/probes/<probe>.json``); ``redo`` discards it and runs again; ``stop`` halts;
* ``GET  /api/probes`` and ``GET /api/probes/{probe}/history`` – every probe's current calibration / history;
* ``GET  /api/probes/channels`` – the board's probe inputs (counted once the board is connected and idle) and each
  one's calibration state: the calibration a recording converts that channel with (``probes/probe{c}.json``;
  channel 0 falls back to the newest of another name), or none (its counts are stored as counts).

The routine calibrates one board input (``channel``, checked against the board's inputs before anything moves: the
error names the channel and the inputs there are) and stores it as ``probe{channel}``; a request with a ``probe``
name alone calibrates input 0 under that name, as before channels.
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
from tankside.drivers.probe_stream import MAX_CHANNELS, check_probe_channel, probe_channels
from tankside.pipeline.errors import PipelineError
from tankside.pipeline.probes import calibration as pc
from tankside.server.rig_board import Board, get_board, public_state, publish_job, start_homing
from tankside.server.routes.control import require_control
from tankside.server.security.auth import Principal, client_of, current_user
from tankside.server.station import Station, get_station
from tankside.sessions.recording.board_probes import channel_calibrations

router = APIRouter(prefix="/api/probes")
PROBE_NAME = r"^[A-Za-z0-9_-]{1,64}$"


class CalibrateRequest(BaseModel):
    """The routine's settings (thesis defaults); units in the names."""

    model_config = ConfigDict(extra="forbid")

    probe: str | None = Field(default=None, pattern=PROBE_NAME)  # default: probe{channel}
    channel: int | None = Field(default=None, ge=0)  # the board's probe input; None: input 0 (with a probe name)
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


def _inputs(board: Board) -> int | None:
    """How many probe inputs the board has: counted once per connection (a PROBE_STREAM probe,
    :func:`~tankside.drivers.probe_stream.probe_channels`), only while the board is connected and idle (a running
    job may be streaming its probes); None when not known."""
    link = board.link
    if link is None or link.info is None:
        return None
    key = [id(link), str(link.info.port), str(link.info.firmware)]  # this connection to this board
    known = board.jobs.get("probe_inputs")
    if isinstance(known, dict) and known.get("key") == key:
        return int(known["n"])
    if board.busy:
        return None
    try:
        n = probe_channels(link)
    except DriverError:
        return None
    board.jobs["probe_inputs"] = {"key": key, "n": n}
    return n


def _check_input(board: Board, channel: int) -> None:
    """HTTP 422 naming the channel and the board's inputs when the connected board lacks ``channel``."""
    n = _inputs(board)
    if n is None:
        raise HTTPException(409, "the board's probe inputs cannot be counted now (busy or not connected)")
    try:
        check_probe_channel(channel, n)
    except DriverError as exc:
        raise HTTPException(422, str(exc)) from None


def _calibrate(st: Station, board: Board, req: CalibrateRequest, probe: str, channel: int) -> None:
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

    rail.set_busy(f"calibrating probe {probe} (board input {channel})")
    try:
        points = ProbeCalibrator(board.link, settings, channel).run(on_point=on_point)
        port = board.link.info.port if board.link.info else ""
        cal = pc.fit_points(probe, points, settings, req.settle, port, req.channel)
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
    probe, channel = pc.routine_probe(req.probe, req.channel)  # its PipelineError answers 422 (error_handlers)
    board.connect()
    if req.channel is not None:  # before anything moves
        _check_input(board, channel)
    s = _state(board)
    rev = s.get("rev", 0)
    s.clear()
    s.update(
        rev=rev,
        state="running",
        probe=probe,
        channel=channel,
        request=req.model_dump(),
        points=[],
        expected=req.settings().points,
        fit=None,
        started_at=time.time(),
        finished_at=None,
        duration_s=req.settings().duration_s,
        message=f"calibrating {probe} (board input {channel})",
        time_scale=board.link.info.time_scale if board.link and board.link.info else 1.0,
    )
    board.start_job("probe calibration", lambda: _calibrate(st, board, req, probe, channel))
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
    st.db.audit(who.name, "probe.calibrate", target=out.get("probe"), client=client_of(request))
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
    st.db.audit(who.name, "probe.redo", target=s.get("probe"), client=client_of(request))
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


@router.get("/channels")
def channels(
    _: Principal = Depends(current_user), st: Station = Depends(get_station), board: Board = Depends(get_board)
) -> dict[str, Any]:
    """The board's probe inputs and each one's calibration state (module docstring): ``channels`` (None until the
    board is connected and idle once), ``inputs`` [{channel, probe, calibrated, calibration}] — for every input
    the board has, or, not counted yet, for 0..MAX_CHANNELS - 1."""
    n = _inputs(board)
    cals = channel_calibrations(st.data_dir, n or MAX_CHANNELS)
    rows = []
    for c in range(n or MAX_CHANNELS):
        found = cals.get(c)
        rows.append(
            {
                "channel": c,
                "probe": pc.channel_probe(c),
                "calibrated": found is not None,
                "calibration": None if found is None else _row(found[0]) | {"file": found[1].name},
            }
        )
    why = "" if n is not None else "the board's inputs are counted once it is connected and idle (checked at Start)"
    return {"channels": n, "why": why, "inputs": rows}


@router.get("/{probe}/history")
def history(probe: str, _: Principal = Depends(current_user), st: Station = Depends(get_station)) -> dict[str, Any]:
    try:
        _current, hist = pc.load(st.data_dir, probe)
    except PipelineError as exc:
        raise HTTPException(404, str(exc)) from None
    return {"probe": probe, "history": [_row(h) for h in reversed(hist)]}
