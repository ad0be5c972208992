"""Alarms that can be acknowledged, and board faults that reach them (issue 15: status that lies).

A board job (wavemaker run, probe calibration, homing) reports its end in its own event; a fault or a failure
there (WATCHDOG, UNDERRUN, …) must become an alarm, once, while the user's own stop and the emergency stop
(which has its own alarm) do not.  Every alarm carries an id; acknowledging it names who and when, on every
page, and is kept for pages that connect later."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from fastapi.testclient import TestClient
from tankside.drivers.base import SimDevice
from tankside.server.live.events import EventHub
from tankside.server.rig_board import publish_job


def _until(ws: Any, kind: str, limit: int = 50) -> dict[str, Any]:
    for _ in range(limit):
        msg = ws.receive_json()
        if msg["type"] == kind:
            return dict(msg)
    raise AssertionError(f"no {kind} message in {limit}")


class _St:  # what publish_job needs of a station: publish()
    def __init__(self, hub: EventHub) -> None:
        self.hub = hub

    def publish(self, ev: dict[str, Any]) -> None:
        self.hub.publish(ev)


def test_board_faults_of_jobs_become_alarms_once() -> None:
    hub = EventHub(dict)
    st: Any = _St(hub)
    wm: dict[str, Any] = {"state": "running"}
    publish_job(st, wm, "wavemaker", executed_steps=10)
    assert list(hub.alarms) == []
    fault = "wavemaker stopped by the board: WATCHDOG at position 412 steps"
    publish_job(st, wm, "wavemaker", state="stopped", finished_at=5.0, message=fault)
    hub.publish({"type": "wavemaker", **wm})  # the job publishes its end a second time (plan dropped)
    assert [a["text"] for a in hub.alarms] == [f"wavemaker stopped: {fault}"]
    assert hub.alarms[0]["level"] == "error" and hub.alarms[0]["acked_by"] is None
    cal: dict[str, Any] = {"state": "running"}
    publish_job(
        st,
        cal,
        "probe_cal",
        state="stopped",
        finished_at=6.0,
        message="probe calibration stopped by the board: UNDERRUN",
    )
    publish_job(
        st, cal, "probe_cal", state="failed", finished_at=7.0, message="received 12 calibration points, expected 53"
    )
    # on purpose: the user's Stop, the Stop button's ESTOP, the emergency stop's latch, a disarm
    for msg in (
        "stopped by the user: wavemaker stopped by the board: ESTOP at position 3 steps",
        "probe calibration stopped by the board: ESTOP",
        "emergency stop (ESTOP) latched: ARM not sent; re-arm the devices first",
        "disarmed",
    ):
        publish_job(st, wm, "wavemaker", state="stopped", finished_at=8.0, message=msg)
    texts = [a["text"] for a in hub.alarms]
    assert texts[1:] == [
        "probe calibration stopped: probe calibration stopped by the board: UNDERRUN",
        "probe calibration failed: received 12 calibration points, expected 53",
    ], texts
    assert len({a["id"] for a in hub.alarms}) == 3 and hub.unacked == 3


def test_lost_link_raises_an_alarm_once() -> None:
    cam = SimDevice("cam0", "camera")
    hub = EventHub(lambda: {cam.name: cam.health()})
    hub._last_health = hub._health()
    cam.set_lost("no frames for 2 s")
    hub.check_health()
    hub.check_health()
    assert [a["text"] for a in hub.alarms] == ["cam0: link lost (no frames for 2 s)"]
    cam.set_ok()
    hub.check_health()
    assert len(hub.alarms) == 1


def test_acknowledge_an_alarm_through_the_api(as_role: Callable[[str], TestClient]) -> None:
    tech, sup = as_role("technician"), as_role("supervisor")
    hub = tech.app.state.station.hub  # type: ignore[attr-defined]
    with sup.websocket_connect("/api/events") as ws:
        _until(ws, "hello")
        hub.alarm("error", "wavemaker stopped: WATCHDOG")
        alarm = _until(ws, "alarm")
        assert alarm["acked_by"] is None and isinstance(alarm["id"], int)
        assert sup.post(f"/api/alarms/{alarm['id']}/ack").status_code == 403  # supervisors watch
        r = tech.post(f"/api/alarms/{alarm['id']}/ack")
        assert r.status_code == 200 and r.json()["acked_by"] == "technician", r.text
        ack = _until(ws, "alarm_ack")
        assert ack["id"] == alarm["id"] and ack["by"] == "technician" and ack["at"] > 0
    assert tech.post(f"/api/alarms/{alarm['id']}/ack").json()["acked_by"] == "technician"  # kept
    assert tech.post("/api/alarms/999999/ack").status_code == 404
    with sup.websocket_connect("/api/events") as ws:  # a page connecting later sees it acknowledged
        hello = _until(ws, "hello")
        got = next(a for a in hello["alarms"] if a["id"] == alarm["id"])
        assert got["acked_by"] == "technician"
    assert hub.unacked == 0
