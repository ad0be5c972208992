"""Every role against every control route; the lease, hand-over, e-stop and re-arm."""

from __future__ import annotations

from collections.abc import Callable

import pytest
from fastapi.testclient import TestClient
from tankside.drivers.base import DeviceState, SimDevice

# route → expected status per role, for a user who does not hold control
CONTROL_ROUTES: dict[str, dict[str, int]] = {
    "/api/control/take": {"technician": 200, "supervisor": 403, "admin": 403},
    "/api/control/release": {"technician": 409, "supervisor": 403, "admin": 403},
    "/api/estop": {"technician": 200, "supervisor": 403, "admin": 403},
    "/api/devices/rearm": {"technician": 409, "supervisor": 403, "admin": 403},
    "/api/users": {"technician": 403, "supervisor": 403, "admin": 422},  # admin: body missing → 422
}


@pytest.mark.parametrize("role", ["technician", "supervisor", "admin"])
@pytest.mark.parametrize("route", list(CONTROL_ROUTES))
def test_role_matrix(as_role: Callable[[str], TestClient], client: TestClient, role: str, route: str) -> None:
    st = client.app.state.station  # type: ignore[attr-defined]
    c = as_role(role)
    body = {} if route != "/api/users" else None
    r = c.post(route, json=body) if body is not None else c.post(route)
    assert r.status_code == CONTROL_ROUTES[route][role], r.text
    halts = sum(d.halts for d in st.registry if isinstance(d, SimDevice))
    assert halts == (len(st.registry) if (route == "/api/estop" and role == "technician") else 0)


def test_supervisor_never_moves_hardware(as_role: Callable[[str], TestClient], client: TestClient) -> None:
    st = client.app.state.station  # type: ignore[attr-defined]
    sup = as_role("supervisor")
    for route in ("/api/control/take", "/api/estop", "/api/devices/rearm", "/api/control/release"):
        assert sup.post(route, json={"handover": True}).status_code == 403
    assert st.lease.holder is None
    assert all(d.state == DeviceState.OK and d.halts == 0 for d in st.registry)
    assert sup.get("/api/control").status_code == 200  # but sees everything
    assert sup.get("/api/devices").status_code == 200


def test_lease_conflict_and_logged_handover(app_factory: Callable[..., TestClient]) -> None:
    c = app_factory()
    from station_helpers import login
    from tankside.server.security.accounts import add_user

    st = c.app.state.station  # type: ignore[attr-defined]
    add_user(st.db, "tech2", "technician", "correct horse battery")
    a, b = TestClient(c.app), TestClient(c.app)
    login(a, "technician")
    login(b, "tech2")
    assert a.post("/api/control/take", json={}).json()["holder"] == "technician"
    r = b.post("/api/control/take", json={})
    assert r.status_code == 409 and "held by technician" in r.json()["detail"]
    assert b.post("/api/devices/rearm").status_code == 409
    r = b.post("/api/control/take", json={"handover": True, "reason": "shift change"})
    assert r.status_code == 200 and r.json()["holder"] == "tech2"
    assert a.get("/api/me").json()["has_control"] is False
    entries = b.get("/api/audit").json()["entries"]
    ho = next(e for e in entries if e["action"] == "control.handover")
    assert ho["user"] == "tech2" and ho["target"] == "technician" and ho["detail"]["reason"] == "shift change"
    assert a.post("/api/control/release").status_code == 409
    assert b.post("/api/control/release").status_code == 200
    assert st.lease.holder is None


def test_estop_any_technician_stops_everything_and_rearm_needs_control(
    as_role: Callable[[str], TestClient], client: TestClient
) -> None:
    st = client.app.state.station  # type: ignore[attr-defined]
    tech = as_role("technician")
    r = tech.post("/api/estop")  # without holding control
    assert r.status_code == 200
    assert set(r.json()["stopped"]) == {d.name for d in st.registry}
    assert all(d.state == DeviceState.STOPPED and d.halts == 1 for d in st.registry)
    health = tech.get("/api/health").json()["devices"]
    assert {h["state"] for h in health.values()} == {"stopped"}
    assert tech.post("/api/devices/rearm").status_code == 409
    tech.post("/api/control/take", json={})
    assert tech.post("/api/devices/rearm").status_code == 200
    assert all(d.state == DeviceState.OK for d in st.registry)
    actions = [e["action"] for e in tech.get("/api/audit").json()["entries"]]
    assert {"estop", "control.take", "devices.rearm"} <= set(actions)


def test_estop_keeps_going_when_one_device_fails(client: TestClient, as_role: Callable[[str], TestClient]) -> None:
    st = client.app.state.station  # type: ignore[attr-defined]

    class Broken(SimDevice):
        def _halt(self) -> None:
            raise OSError("serial port gone")

    st.registry.add(Broken("bad", "trigger"))
    r = as_role("technician").post("/api/estop")
    assert r.status_code == 200
    assert r.json()["stopped"]["bad"].startswith("error: serial port gone")
    assert st.registry.get("wavemaker").state == DeviceState.STOPPED


def test_admin_manages_users(as_role: Callable[[str], TestClient]) -> None:
    adm = as_role("admin")
    r = adm.post("/api/users", json={"name": "rev", "role": "supervisor", "password": "short"})
    assert r.status_code == 422 and "at least 10" in r.json()["detail"]
    r = adm.post("/api/users", json={"name": "rev", "role": "supervisor", "password": "long enough pw"})
    assert r.status_code == 201
    assert {"name": "rev", "role": "supervisor", "active": True} in adm.get("/api/users").json()["users"]
    rev = TestClient(adm.app)
    from station_helpers import login

    login(rev, "rev", "long enough pw")
    assert adm.post("/api/users/rev/disable").status_code == 200
    assert rev.get("/api/me").status_code == 401
