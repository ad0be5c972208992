"""The 3D view (issue 15, item 4): framed on the measured region, labelled, the recorded surface where the
cameras look, a run's animation with per-viewer time and Play, the RAO as a coloured mesh, one camera per viewer.

Viewers are real viser clients: websockets that send the first camera message as a browser does."""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable, Iterator
from typing import Any

import msgspec
import numpy as np
import pytest
import viser
import websockets
from fastapi.testclient import TestClient
from station_helpers import login
from tankside.pipeline.flume.surfaces import Still
from tankside.server.archive_access import open_archive
from tankside.server.config import parse_config
from tankside.server.live.scene_geometry import measured_region, sim_rig
from tankside.server.live.view3d import SceneView
from tankside.sessions.recording.sim_rig import SimRigSpec

CAMERA = {
    "type": "ViewerCameraMessage",
    "wxyz": [1.0, 0.0, 0.0, 0.0],
    "position": [0.0, 0.0, 1.0],
    "fov": 1.0,
    "near": 0.01,
    "far": 100.0,
    "image_height": 600,
    "image_width": 800,
    "look_at": [0.0, 0.0, 0.0],
    "up_direction": [0.0, 0.0, 1.0],
}


@pytest.fixture
def view() -> Iterator[SceneView]:
    cfg = parse_config({}, "view-test")
    v = SceneView(cfg, sim_rig(cfg))
    yield v
    v.close()


def _viewers(view: SceneView, n: int) -> tuple[asyncio.AbstractEventLoop, list[Any]]:
    """``n`` viser clients connected to ``view`` (each sends its first camera message, as a browser does)."""
    loop = asyncio.new_event_loop()

    async def connect() -> list[Any]:
        out = []
        for _ in range(n):
            ws = await websockets.connect(
                f"ws://127.0.0.1:{view.port}/",
                max_size=None,
                subprotocols=[websockets.Subprotocol(f"viser-v{viser.__version__}")],
            )
            await ws.send(msgspec.msgpack.encode(CAMERA))
            out.append(ws)
        return out

    conns = loop.run_until_complete(connect())
    end = time.monotonic() + 10
    while len(view.viewers()) < n:
        assert time.monotonic() < end, f"{len(view.viewers())} of {n} viewers connected"
        loop.run_until_complete(asyncio.sleep(0.05))
    return loop, conns


def _close(loop: asyncio.AbstractEventLoop, conns: list[Any]) -> None:
    async def close() -> None:
        for ws in conns:
            await ws.close()

    loop.run_until_complete(close())
    loop.close()


def test_framed_on_the_measured_region_and_labelled(view: SceneView) -> None:
    (x0, y0), (x1, y1) = view.region
    dots = SimRigSpec().scene().intersect(Still(), 0.0)  # the dot grid the cameras see
    assert x0 < np.nanmin(dots[..., 0]) and np.nanmax(dots[..., 0]) < x1
    assert y0 < np.nanmin(dots[..., 1]) and np.nanmax(dots[..., 1]) < y1
    look = view.home_look_at_mm
    assert x0 < look[0] < x1 and y0 < look[1] < y1  # looks at the middle of the region …
    dist = np.linalg.norm(view.home_position_mm - look)
    assert dist < 4 * max(x1 - x0, y1 - y0)  # … from close enough that it fills the view (was: the tank's end)
    nodes = set(view.server.scene._handle_from_node_name)
    for name in (
        "/labels/wavemaker",
        "/labels/probe0",
        "/labels/probe2",
        "/labels/cam0",
        "/labels/cam1",
        "/labels/scale",
        "/scale/bar",
        "/region/outline",
        "/tank/wavemaker",
        "/probes/probe1",
    ):
        assert name in nodes, name
    # the tank is drawn from the wavemaker's end, upstream of the measured region
    edges = view.server.scene._handle_from_node_name["/tank/edges"]
    assert edges is not None


def test_the_recorded_surface_lies_in_the_measured_region(view: SceneView) -> None:
    spec = SimRigSpec()
    xyz = spec.scene().intersect(spec.surface(), 1.0)  # where the recording's cameras see the water
    view.update_surface(xyz[..., 0], xyz[..., 1], xyz[..., 2])
    box = view.status()["surface_box_mm"]
    (x0, y0), (x1, y1) = measured_region(spec.scene().rig())
    assert x0 <= box[0][0] and box[1][0] <= x1 and y0 <= box[0][1] and box[1][1] <= y1, box


def test_each_viewer_scrubs_and_plays_a_run_on_its_own(view: SceneView) -> None:
    loop, conns = _viewers(view, 2)
    try:
        tech, sup = sorted(view.viewers())
        x, y = np.meshgrid(np.linspace(-150, 150, 14), np.linspace(-100, 100, 9))
        z_t = np.stack([np.sin(x / 50 - k) for k in range(20)])
        view.show_animation(x, y, z_t, np.arange(20) * 0.05, title="run 7", start=3)  # both start at frame 3
        clients = view.server.get_clients()
        for cid in (tech, sup):  # each viewer has its own slider and Play button, and its own run mesh
            v = view._viewers[cid]
            assert {"slider", "play", "home"} <= set(v.gui), v.gui
            assert "/run/surface" in clients[cid].scene._handle_from_node_name
        view.show_frame(sup, 12)  # the supervisor scrubs …
        assert view.viewers()[sup]["frame"] == 12 and view.viewers()[tech]["frame"] == 3  # the technician stays
        assert view._viewers[sup].gui["slider"].value == pytest.approx(0.6)
        assert view._viewers[tech].gui["slider"].value == pytest.approx(0.15)
        view.play(tech)
        loop.run_until_complete(asyncio.sleep(0.6))
        got = view.viewers()
        assert got[tech]["playing"] and got[tech]["frame"] != 3 and got[sup] == {"frame": 12, "playing": False}, got
        # a camera put back on the region is that viewer's only (viser cameras are per client)
        clients[sup].camera.position = (2.0, 2.0, 2.0)
        view.frame_camera(tech)
        assert np.allclose(clients[tech].camera.position, view.home_position_mm * 1e-3)
    finally:
        _close(loop, conns)


def test_rao_map_is_a_coloured_mesh_and_a_uniform_one_says_so(view: SceneView) -> None:
    x, y = np.meshgrid(np.linspace(-150, 150, 14), np.linspace(-100, 100, 9))
    rao = 1.0 + 0.5 * np.exp(-(x**2 + y**2) / 5000)
    view.show_rao_map("pair", x, y, rao, label="RAO of run 2 / run 1")
    assert "/rao/pair/map" in view.server.scene._handle_from_node_name
    assert f"1 … {rao.max():.3g}" in view._rao_legend.content and "RAO of run 2 / run 1" in view._rao_legend.content
    view.show_rao_map("flat", x, y, np.ones_like(x))
    assert view._rao_legend.content.endswith(": 1 everywhere"), view._rao_legend.content  # not "1e-14+1"


def test_a_run_is_shown_as_an_animation_through_the_api(app_factory: Callable[..., TestClient]) -> None:
    """POST /api/runs/{id}/view loads the run's surfaces as an animation (decimated) and its frame as live."""
    from tankside.sessions.recording.runner import SimRunRequest, record_run
    from tankside.sessions.recording.sequence import RecordSettings

    c = app_factory(viser=True)
    login(c, "supervisor")  # viewing only: any signed-in user
    st = c.app.state.station  # type: ignore[attr-defined]
    a = open_archive(c.app, st)
    row = record_run(
        a, SimRunRequest("V", None, RecordSettings(duration_s=0.5, fps=20.0, preroll_s=0.0), wavemaker=False)
    )
    r = c.post(f"/api/runs/{row.id}/view", params={"frame": 3})
    assert r.status_code == 200, r.text
    assert r.json()["frames"] == 10 and r.json()["shown"] is True
    assert st.view.status()["animation_frames"] == 10 and st.view.updates == 1
    assert c.post(f"/api/runs/{row.id}/view", params={"what": "rao"}).status_code == 404  # no reference run
