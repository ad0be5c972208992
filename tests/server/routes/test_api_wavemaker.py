"""Wavemaker page API: planning and refusals, roles and lease, arm/start/stop and e-stop on the simulator."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest
from fastapi.testclient import TestClient
from station_helpers import login
from tankside.drivers import protocol as p
from tankside.drivers.base import DeviceState
from tankside.drivers.sim_board import SimOptions
from tankside.pipeline.wavemaker.step_schedule import StepPlan

REGULAR = {"type": "regular", "freq_hz": 2.0, "amp_mm": 1.5, "cycles": 3}
SHORT = {"type": "regular", "freq_hz": 0.5, "amp_mm": 0.5, "cycles": 2}  # 2000 steps, 4 s simulated
LONG = {"type": "regular", "freq_hz": 0.5, "amp_mm": 0.5, "cycles": 30}  # 30000 steps, 60 s simulated
OVER = {"type": "regular", "freq_hz": 4.0, "amp_mm": 5.0, "cycles": 2}  # peak speed 126 mm/s > 100 mm/s


@pytest.fixture
def tech(client: TestClient, as_role: Callable[[str], TestClient], simulator: None) -> TestClient:
    """Technician holding control on a station whose simulator runs 10× fast."""
    client.app.state.board_sim = SimOptions(speed=10.0)
    t = as_role("technician")
    assert t.post("/api/control/take", json={}).status_code == 200
    return t


def test_plan_preview_matches_the_waveform(as_role: Callable[[str], TestClient]) -> None:
    c = as_role("supervisor")  # planning changes nothing: read-only users may preview
    r = c.post("/api/wavemaker/plan", json=REGULAR)
    assert r.status_code == 200, r.text
    out = r.json()
    s, pv = out["summary"], out["preview"]
    assert s["total_steps"] == 3 * 2 * round(3.0 / s["step_mm"]) and s["duration_s"] == pytest.approx(1.5)
    assert s["speed_max_mm_s"] == pytest.approx(2 * np.pi * 2.0 * 1.5, rel=1e-3)
    t, x, planned = (np.array(pv[k]) for k in ("t_s", "plunger_mm", "planned_mm"))
    np.testing.assert_allclose(x, 1.5 * (1 - np.cos(2 * np.pi * 2.0 * t)), atol=1e-4)
    # the steps follow the motion within one micro-step (+ the preview's 1e-5 mm rounding of each series)
    assert np.abs(planned - x).max() <= s["step_mm"] + 2e-5
    eta = np.array(pv["eta_mm"])  # default transfer table: H/S = 0.5 → η amplitude 0.5 × 1.5 mm
    assert eta.max() == pytest.approx(0.75, rel=0.02) and eta.min() == pytest.approx(-0.75, rel=0.02)
    assert out["limits"]["max_speed_mm_s"] == 100.0


def test_every_waveform_type_plans(client: TestClient, as_role: Callable[[str], TestClient]) -> None:
    t = as_role("technician")
    for body in (
        {"type": "stokes", "freq_hz": 2.0, "wave_height_mm": 3.0, "ramp_cycles": 1},
        {"type": "solitary", "wave_height_mm": 1.0},
        {"type": "jonswap", "hs_mm": 4.0, "tp_s": 1.1, "duration_s": 20.0, "seed": 2},
        {"type": "regular", "freq_hz": 1.0, "wave_height_mm": 2.0, "transfer": "theory"},
        {**REGULAR, "method": "pulse-rate"},
    ):
        r = t.post("/api/wavemaker/plan", json=body)
        assert r.status_code == 200, (body, r.text)
        assert r.json()["summary"]["total_steps"] > 0
    eta = np.array(
        t.post("/api/wavemaker/plan", json={"type": "solitary", "wave_height_mm": 1.0}).json()["preview"]["eta_mm"]
    )
    assert eta.max() == pytest.approx(1.0, rel=0.02)  # the volume relation gives back the asked height
    series = "t_s,x_mm\n" + "\n".join(f"{k * 0.01:.2f},{2 * np.sin(np.pi * k / 200) ** 2:.6f}" for k in range(201))
    up = t.post("/api/wavemaker/csv", json={"filename": "bump.csv", "text": series})
    assert up.status_code == 200, up.text
    r = t.post("/api/wavemaker/plan", json={"type": "csv", "csv_id": up.json()["csv_id"]})
    assert r.status_code == 200 and r.json()["summary"]["position_max_mm"] == pytest.approx(2.0, rel=1e-3)
    bad = t.post("/api/wavemaker/csv", json={"text": "time,x\n0,0\n"})
    assert bad.status_code == 422 and "t_s,x_mm" in bad.json()["detail"]["message"]


def test_over_limit_names_limit_value_and_time(client: TestClient) -> None:
    login(client, "technician")
    r = client.post("/api/wavemaker/plan", json=OVER)
    assert r.status_code == 422
    d = r.json()["detail"]
    assert d["limit"] == "max_speed_mm_s" and d["unit"] == "mm/s" and d["limit_value"] == 100.0
    assert d["value"] == pytest.approx(100.0) and d["t_s"] == pytest.approx(0.0366, abs=1e-4)
    assert d["peak_value"] == pytest.approx(2 * np.pi * 4.0 * 5.0, rel=1e-3)  # how far past the limit it goes
    assert "max_speed_mm_s = 100 mm/s" in d["message"] and "first at t = 0.0366" in d["message"]
    assert len(d["preview"]["plunger_mm"]) > 100  # the page still plots what was asked
    r = client.post("/api/wavemaker/plan", json={"type": "regular", "freq_hz": 7.0, "amp_mm": 0.5})
    assert r.status_code == 422 and r.json()["detail"]["limit"] == "max_frequency_hz"
    r = client.post("/api/wavemaker/plan", json={"type": "regular", "amp_mm": 1.0})
    assert r.status_code == 422 and r.json()["detail"]["message"] == "regular needs frequency (Hz)"
    r = client.post("/api/wavemaker/plan", json={**REGULAR, "amp_mm": -1})
    assert r.status_code == 422 and r.json()["detail"][0]["loc"][-1] == "amp_mm"


def test_roles_and_lease(client: TestClient, as_role: Callable[[str], TestClient]) -> None:
    sup = as_role("supervisor")
    assert sup.post("/api/wavemaker/arm", json=REGULAR).status_code == 403
    assert sup.post("/api/wavemaker/start").status_code == 403
    tech = as_role("technician")
    r = tech.post("/api/wavemaker/arm", json=REGULAR)
    assert r.status_code == 409 and "take control" in r.json()["detail"]
    assert not (client.app.state.station.data_dir / "wavemaker" / "plans").exists()


def test_arm_keeps_plan_and_run_finishes(client: TestClient, tech: TestClient) -> None:
    st = client.app.state.station
    r = tech.post("/api/wavemaker/arm", json=SHORT)
    assert r.status_code == 200, r.text
    armed = r.json()
    path = st.data_dir / armed["plan_file"]
    assert path.parent == st.data_dir / "wavemaker" / "plans" and path.name.startswith("PLAN-")
    plan = StepPlan.read_csv(path)
    assert plan.total_steps == armed["summary"]["total_steps"] == 2000
    assert isinstance(st.registry.get("wavemaker"), type(client.app.state.board.wavemaker))
    with tech.websocket_connect("/api/events") as ws:
        assert ws.receive_json()["type"] == "hello"
        assert tech.post("/api/wavemaker/start").json()["state"] == "running"
        seen = []
        while not seen or seen[-1]["state"] == "running":
            ev = ws.receive_json()
            if ev["type"] == "wavemaker":
                seen.append(ev)
    assert seen[-1]["state"] == "done", seen[-1]
    assert seen[-1]["executed_steps"] == 2000 and seen[-1]["position_steps"] == 0
    assert any(0 < e.get("executed_steps", 0) < 2000 for e in seen)  # progress came while it ran
    assert tech.post("/api/wavemaker/start").status_code == 409  # a plan runs once; arm again


def test_refused_plan_sends_no_frame(client: TestClient, tech: TestClient) -> None:
    assert tech.post("/api/wavemaker/arm", json=SHORT).status_code == 200
    board = client.app.state.board
    link = board.link
    sent: list[bytes] = []
    real = link.send_raw
    link.send_raw = lambda data: (sent.append(data), real(data))[1]  # count every frame written
    before = link.status()
    sent.clear()
    plans = sorted((client.app.state.station.data_dir / "wavemaker" / "plans").iterdir())
    r = tech.post("/api/wavemaker/arm", json=OVER)
    assert r.status_code == 422 and r.json()["detail"]["limit"] == "max_speed_mm_s"
    assert sent == []  # nothing reached the board
    assert sorted((client.app.state.station.data_dir / "wavemaker" / "plans").iterdir()) == plans
    after = link.status()
    assert (after.executed_steps, after.position_steps, after.queued) == (
        before.executed_steps,
        before.position_steps,
        0,
    )
    assert tech.get("/api/wavemaker/state").json()["summary"]["total_steps"] == 2000  # previous arm kept


def test_arm_refuses_a_plan_over_the_boards_step_ceiling(client: TestClient, tech: TestClient) -> None:
    """A board that steps at most 15 kHz: REGULAR (9.4 kHz) arms; 3 mm at 2 Hz (18.8 kHz, inside the rig's 50 kHz
    and 100 mm/s) is refused with the board's limit named, and no plan file is written."""
    client.app.state.board_sim = SimOptions(speed=10.0, board_max_step_rate_hz=15_000)
    assert tech.post("/api/wavemaker/arm", json=REGULAR).status_code == 200
    folder = client.app.state.station.data_dir / "wavemaker" / "plans"
    plans = sorted(folder.iterdir())
    r = tech.post("/api/wavemaker/arm", json={**REGULAR, "amp_mm": 3.0})
    assert r.status_code == 422, r.text
    d = r.json()["detail"]
    assert d["limit"] == "max_step_rate_hz" and d["limit_value"] == 15_000 and d["value"] > 15_000
    assert "this board steps at most 15000 Hz" in d["message"]
    assert sorted(folder.iterdir()) == plans
    assert client.app.state.board.link.status().queued == 0
    # Connected now: the page's limits and the planner use the board's ceiling, and say whose limit it is.
    assert tech.get("/api/wavemaker/rig").json()["limits"]["max_step_rate_hz"] == 15_000
    r = tech.post("/api/wavemaker/plan", json={**REGULAR, "amp_mm": 3.0})
    assert r.status_code == 422 and r.json()["detail"]["limit"] == "max_step_rate_hz", r.text
    assert r.json()["detail"]["message"].endswith("(this board steps at most 15000 Hz)")
    assert tech.post("/api/wavemaker/plan", json=REGULAR).status_code == 200


def test_estop_stops_the_wavemaker_driver(client: TestClient, tech: TestClient) -> None:
    assert tech.post("/api/wavemaker/arm", json=LONG).status_code == 200
    st, board = client.app.state.station, client.app.state.board
    assert tech.post("/api/wavemaker/start").status_code == 200
    _wait_steps(tech, 500)
    assert tech.post("/api/estop").status_code == 200
    assert board.wait(5.0)
    s = tech.get("/api/wavemaker/state").json()
    assert s["state"] == "stopped" and "ESTOP" in s["message"]
    assert st.registry.get("wavemaker").state == DeviceState.STOPPED
    sts = board.link.status()
    assert sts.fault == p.Fault.ESTOP and not sts.armed and 0 < sts.executed_steps < 30 * 1000
    r = tech.post("/api/wavemaker/arm", json=SHORT)
    assert r.status_code == 409 and "re-arm" in r.json()["detail"]
    assert tech.post("/api/devices/rearm").status_code == 200
    assert tech.post("/api/wavemaker/arm", json=SHORT).status_code == 200


def test_user_stop_halts_and_leaves_it_ready(client: TestClient, tech: TestClient) -> None:
    assert tech.post("/api/wavemaker/arm", json=LONG).status_code == 200
    st, board = client.app.state.station, client.app.state.board
    assert tech.post("/api/wavemaker/start").status_code == 200
    _wait_steps(tech, 500)
    s = tech.post("/api/wavemaker/stop").json()
    assert s["state"] == "stopped" and "stopped by the user" in s["message"]
    executed = board.link.status().executed_steps
    assert 0 < executed < 30 * 1000 and board.link.status().mode == 0
    assert st.registry.get("wavemaker").state == DeviceState.OK
    assert tech.post("/api/wavemaker/arm", json=SHORT).status_code == 200


def _wait_steps(c: TestClient, n: int) -> None:
    import time

    end = time.monotonic() + 10
    while c.get("/api/wavemaker/state").json().get("executed_steps", 0) < n:
        assert time.monotonic() < end, "the run never got going"
        time.sleep(0.05)
