"""The live-events WebSocket, the viser proxy and the 3D scene's surface updates."""

from __future__ import annotations

import socket
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
import viser
from fastapi.testclient import TestClient
from starlette.websockets import WebSocketDisconnect
from tankside.drivers.base import SimDevice
from tankside.server.errors import ServerError


def _until(ws: Any, kind: str, limit: int = 50) -> dict[str, Any]:
    for _ in range(limit):
        msg = ws.receive_json()
        if msg["type"] == kind:
            return dict(msg)
    raise AssertionError(f"no {kind} message in {limit}")


def test_events_need_a_session(client: TestClient) -> None:
    with pytest.raises(WebSocketDisconnect) as exc, client.websocket_connect("/api/events") as ws:
        ws.receive_json()
    assert exc.value.code == 1008


def test_events_refuse_foreign_origin(as_role: Callable[[str], TestClient]) -> None:
    c = as_role("supervisor")
    with (
        pytest.raises(WebSocketDisconnect),
        c.websocket_connect("/api/events", headers={"origin": "https://evil.example"}) as ws,
    ):
        ws.receive_json()


def test_events_hello_lost_device_estop_alarm(as_role: Callable[[str], TestClient]) -> None:
    tech = as_role("technician")
    st = tech.app.state.station  # type: ignore[attr-defined]
    with tech.websocket_connect("/api/events", headers={"origin": "http://testserver"}) as ws:
        hello = ws.receive_json()
        assert hello["type"] == "hello" and hello["user"] == "technician"
        assert set(hello["health"]) == {d.name for d in st.registry} and hello["lease"]["holder"] is None
        cam = st.registry.get("cam1")
        assert isinstance(cam, SimDevice)
        cam.set_lost("GigE link down")
        h = _until(ws, "health")
        assert h["devices"]["cam1"]["state"] == "lost" and h["devices"]["cam1"]["detail"] == "GigE link down"
        tech.post("/api/control/take", json={})
        assert _until(ws, "lease")["holder"] == "technician"
        tech.post("/api/estop")
        alarm = _until(ws, "alarm")
        assert alarm["level"] == "error" and "EMERGENCY STOP by technician" in alarm["text"]
        assert abs(alarm["at"] - time.time()) < 60  # the page shows when it happened
        st.hub.publish({"type": "run", "state": "recording", "progress": 0.25})
        assert _until(ws, "run")["progress"] == 0.25


@pytest.fixture
def viser_client(app_factory: Callable[..., TestClient]) -> TestClient:
    return app_factory(viser=True)


def test_viser_listens_on_loopback_only_and_is_proxied(viser_client: TestClient) -> None:
    from station_helpers import login

    st = viser_client.app.state.station  # type: ignore[attr-defined]
    port = st.view.port
    assert viser_client.get("/viser/").status_code == 401
    with socket.create_connection(("127.0.0.1", port), timeout=2):
        pass
    # every non-loopback address of this machine refuses the viser port
    others = {a[4][0] for a in socket.getaddrinfo(socket.gethostname(), None, socket.AF_INET)}
    for addr in others - {"127.0.0.1", "127.0.1.1"}:
        with pytest.raises(OSError), socket.create_connection((addr, port), timeout=2):
            pass
    login(viser_client, "supervisor")
    page = viser_client.get("/viser/")
    assert page.status_code == 200 and b"Viser" in page.content
    with (
        pytest.raises(WebSocketDisconnect),
        TestClient(viser_client.app).websocket_connect("/viser") as ws,
    ):
        ws.receive_bytes()
    proto = f"viser-v{viser.__version__}"
    with viser_client.websocket_connect("/viser", subprotocols=[proto]) as ws:
        assert ws.accepted_subprotocol == proto
        first = ws.receive_bytes()  # msgpack scene messages from viser
        assert len(first) > 0
    assert st.view.status()["port"] == port


def test_update_surface_meshes_and_checks_shapes(viser_client: TestClient) -> None:
    view = viser_client.app.state.station.view  # type: ignore[attr-defined]
    x, y = np.meshgrid(np.linspace(1800, 2300, 50), np.linspace(-135, 135, 27))
    z = 5 * np.sin(x / 40)
    z[3, 4] = np.nan
    view.update_surface(x, y, z)
    assert view.updates == 1
    node = view.server.scene._handle_from_node_name["/surface/live"]
    assert node is not None
    with pytest.raises(ServerError, match=r"share one \(rows, cols\) shape"):
        view.update_surface(x, y, z[:, :10])
    with pytest.raises(ServerError, match="too small"):
        view.update_surface(x[:1], y[:1], z[:1])
    assert view.updates == 1
    view.show_animation(x, y, np.stack([z, -z, z]), [0.0, 0.04, 0.08])
    view.show_rao_map("wec", x, y, np.abs(z), [[1900, -50], [2000, -50], [2000, 50]])
    with pytest.raises(ServerError, match="one time per frame"):
        view.show_animation(x, y, np.stack([z, z]), [0.0])
