"""The station's 3D view: one ``viser.ViserServer`` on 127.0.0.1, reached only through the proxy.

Scene tree (rerun-style paths, metres, in the recordings' world frame: :mod:`.scene_geometry`):
``/tank`` (edges, still-water line, the wavemaker's face), ``/region`` (the part of the water both cameras
see), ``/probes/<name>``, ``/cameras/<name>`` (frusta from the calibration), ``/labels/…`` (wavemaker,
probes, cameras, a 100 mm scale bar), ``/surface/live`` (the latest reconstructed surface, coloured by
elevation), ``/run/surface`` (a run's animation), ``/rao/<name>`` (RAO maps as coloured meshes, with the
structure outline).

**Per viewer.** Every browser that opens the view is its own viser client: its camera starts framed on the
measured region (:func:`~.scene_geometry.framing`) and only that browser moves it; its run controls (time
slider, Play, "Frame the measured region") are client-scoped GUI elements, and the run frame it shows is a
client-scoped mesh, so a supervisor scrubbing a run does not move the technician's view or frame.

The reconstruction calls :meth:`SceneView.update_surface` for every surface it finishes; each call
replaces the live mesh at once.
"""

from __future__ import annotations

import socket
import threading
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import trimesh
import viser
from tankside.pipeline.stereo.camera import StereoRig
from tankside.pipeline.types import Array
from tankside.server.config import RigConfig
from tankside.server.errors import ServerError
from tankside.server.live.scene_geometry import (
    M_PER_MM,
    box_outline,
    colours,
    framing,
    grid_mesh,
    measured_region,
    probe_positions,
    symmetric_limit,
    tank_edges,
    waterline,
)

PLAY_TICK_S = 0.1  # how often a playing view advances (it skips frames to keep the run's own pace)


def free_port(host: str = "127.0.0.1") -> int:
    """A TCP port that is free on ``host`` right now."""
    with socket.socket() as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


def _check_grid(x: Any, y: Any, z: Any, what: str = "surface") -> tuple[Array, Array, Array]:
    arrs = [np.asarray(a, dtype=np.float64) for a in (x, y, z)]
    shapes = {a.shape for a in arrs}
    if len(shapes) != 1 or arrs[2].ndim != 2:
        raise ServerError(f"{what}: x, y, z must share one (rows, cols) shape; got {[a.shape for a in arrs]}")
    if min(arrs[2].shape) < 2:
        raise ServerError(f"{what}: grid {arrs[2].shape} is too small; need at least 2 x 2 (rows x cols)")
    return arrs[0], arrs[1], arrs[2]


def _mesh(
    x: Array, y: Array, z: Array, colour_values: Array, limit: float, cmap: str = "coolwarm", lo: float | None = None
) -> trimesh.Trimesh:
    v, f, _ = grid_mesh(x, y, z)
    f = np.concatenate([f, f[:, ::-1]])  # both windings: visible from above and below
    return trimesh.Trimesh(
        vertices=v * M_PER_MM, faces=f, vertex_colors=colours(colour_values, limit, cmap, lo), process=False
    )


@dataclass
class _Viewer:
    """One browser's controls and state (client-scoped: nobody else's view follows them)."""

    client: Any
    frame: int = 0
    playing: bool = False
    last_tick: float = 0.0
    gui: dict[str, Any] = field(default_factory=dict)


class SceneView:
    """The viser server and the station's scene in it."""

    def __init__(self, cfg: RigConfig, rig: StereoRig | None, port: int = 0) -> None:
        self.cfg = cfg
        self.port = port or free_port()
        self.server = viser.ViserServer(host="127.0.0.1", port=self.port, label="Tankside", verbose=False)
        self._lock = threading.RLock()
        self.updates = 0
        self.last_update: float | None = None
        self.surface_box: Array | None = None  # the latest live surface's extent [[x, y, z] min, max] mm
        self._anim: dict[str, Any] | None = None
        self._viewers: dict[int, _Viewer] = {}
        self.region = measured_region(rig)
        self.home_position_mm, self.home_look_at_mm = framing(self.region)
        cam = self.server.initial_camera
        cam.position = tuple(self.home_position_mm * M_PER_MM)
        cam.look_at = tuple(self.home_look_at_mm * M_PER_MM)
        cam.up = (0.0, 0.0, 1.0)
        self._draw_tank()
        if rig is not None:
            self.show_cameras(rig)
        self._legend = self.server.gui.add_markdown("**Surface elevation**: waiting for a surface")
        self._rao_legend = self.server.gui.add_markdown("")
        self.server.on_client_connect(self._connect)
        self.server.on_client_disconnect(self._disconnect)
        self._stop = threading.Event()
        self._player = threading.Thread(target=self._play_loop, name="view3d-play", daemon=True)
        self._player.start()

    # --- static parts ------------------------------------------------------------------
    def _draw_tank(self) -> None:
        s, cfg = self.server.scene, self.cfg
        s.add_line_segments("/tank/edges", tank_edges(cfg) * M_PER_MM, (40, 40, 40), thickness=0.004)
        s.add_line_segments("/tank/waterline", waterline(cfg) * M_PER_MM, (30, 110, 220), thickness=0.004)
        wm = tank_edges(cfg)[0, 0, 0]  # the wavemaker's end
        w, h = cfg.tank.width_mm, cfg.tank.water_depth_mm
        face = np.array(
            [
                [[wm, -w / 2, 0], [wm, w / 2, 0]],
                [[wm, -w / 2, -h], [wm, w / 2, -h]],
                [[wm, -w / 2, -h], [wm, -w / 2, 0]],
                [[wm, w / 2, -h], [wm, w / 2, 0]],
            ]
        )
        s.add_line_segments("/tank/wavemaker", face * M_PER_MM, (160, 30, 160), thickness=0.008)
        s.add_label(
            "/labels/wavemaker",
            "wavemaker (x = 0 of the flume)",
            position=(wm * M_PER_MM, 0.0, 0.06),
            anchor="bottom-center",
        )
        s.add_line_segments("/region/outline", box_outline(self.region, 0.5) * M_PER_MM, (0, 150, 70), thickness=0.004)
        (x0, y0), (x1, _y1) = self.region
        s.add_label(
            "/labels/region",
            "measured region (both cameras)",
            position=(x0 * M_PER_MM, y0 * M_PER_MM, 0.0),
            anchor="top-left",
        )
        for i, (px, py) in enumerate(probe_positions()):
            name = f"probe{i}"
            s.add_line_segments(
                f"/probes/{name}", np.array([[[px, py, -h], [px, py, 80.0]]]) * M_PER_MM, (20, 20, 20), thickness=0.006
            )
            s.add_label(f"/labels/{name}", name, position=(px * M_PER_MM, py * M_PER_MM, 0.085), anchor="bottom-center")
        bar_y = y0 - 30.0
        bar = np.array(
            [
                [[x0, bar_y, 0], [x0 + 100.0, bar_y, 0]],
                [[x0, bar_y - 8, 0], [x0, bar_y + 8, 0]],
                [[x0 + 100, bar_y - 8, 0], [x0 + 100, bar_y + 8, 0]],
            ]
        )
        s.add_line_segments("/scale/bar", bar * M_PER_MM, (0, 0, 0), thickness=0.006)
        s.add_label(
            "/labels/scale",
            "100 mm",
            position=((x0 + 50) * M_PER_MM, (bar_y - 10) * M_PER_MM, 0.0),
            anchor="top-center",
        )
        s.add_label(
            "/labels/x", "x → (down the flume)", position=(x1 * M_PER_MM, bar_y * M_PER_MM, 0.0), anchor="center-left"
        )

    def show_cameras(self, rig: StereoRig) -> None:
        """Draw a frustum and a label per camera at its calibrated pose (OpenCV camera axes, as viser's)."""
        for i, cam in enumerate(rig.cameras):
            K, R, t = cam.decompose()
            centre = -R.T @ t
            if cam.image_size is not None:
                w, h = cam.image_size
            else:
                w, h = 2 * K[0, 2] + 1, 2 * K[1, 2] + 1
            fov = 2 * np.arctan2(h / 2, K[1, 1])
            name = cam.name if cam.name != "cam" else f"cam{i}"
            self.server.scene.add_camera_frustum(
                f"/cameras/{name}",
                fov=float(fov),
                aspect=float(w / h),
                scale=0.15,
                color=(200, 120, 0),
                wxyz=viser.transforms.SO3.from_matrix(R.T).wxyz,
                position=centre * M_PER_MM,
            )
            self.server.scene.add_label(
                f"/labels/{name}", f"{name} ({w}×{h} px)", position=centre * M_PER_MM, anchor="bottom-center"
            )

    # --- viewers -----------------------------------------------------------------------
    def _connect(self, client: Any) -> None:
        v = _Viewer(client)
        with self._lock:
            self._viewers[client.client_id] = v
        self.frame_camera(client.client_id)
        home = client.gui.add_button("Frame the measured region")
        home.on_click(lambda _e: self.frame_camera(client.client_id))
        v.gui["home"] = home
        if self._anim is not None:
            self._add_run_controls(v)

    def _disconnect(self, client: Any) -> None:
        with self._lock:
            self._viewers.pop(client.client_id, None)

    def viewers(self) -> dict[int, dict[str, Any]]:
        """Each connected browser's state: ``{client_id: {frame, playing, camera_look_at_mm}}``."""
        with self._lock:
            return {cid: {"frame": v.frame, "playing": v.playing} for cid, v in self._viewers.items()}

    def frame_camera(self, client_id: int) -> None:
        """Put one browser's camera back on the measured region (the others stay where they are)."""
        v = self._viewers.get(client_id)
        if v is None:
            return
        with v.client.atomic():
            v.client.camera.up_direction = (0.0, 0.0, 1.0)
            v.client.camera.position = tuple(self.home_position_mm * M_PER_MM)
            v.client.camera.look_at = tuple(self.home_look_at_mm * M_PER_MM)

    # --- live surface ------------------------------------------------------------------
    def update_surface(self, x: Any, y: Any, z: Any) -> None:
        """Show the latest surface: x, y, z arrays (rows, cols) in world mm, NaN = missing.

        Coloured by elevation z on a symmetric scale; cells with a missing corner are left open.
        """
        x, y, z = _check_grid(x, y, z)
        limit = symmetric_limit(z)
        mesh = _mesh(x, y, z, z, limit)
        pts = np.stack([x, y, z], axis=-1).reshape(-1, 3)
        pts = pts[np.all(np.isfinite(pts), axis=1)]
        with self._lock:
            self.server.scene.add_mesh_trimesh("/surface/live", mesh)
            self._legend.content = (
                f"**Surface elevation** (blue −{limit:.1f} mm … red +{limit:.1f} mm), "
                f"{int(np.isfinite(z).sum())}/{z.size} points"
            )
            self.updates += 1
            self.last_update = time.time()
            if len(pts):
                self.surface_box = np.array([pts.min(axis=0), pts.max(axis=0)])

    # --- a run's animation -------------------------------------------------------------
    def show_animation(self, x: Any, y: Any, z_t: Any, times_s: Any, title: str = "run", start: int = 0) -> None:
        """A run's surfaces z_t (time, rows, cols) mm on grid x, y (rows, cols), with a time slider and Play
        in every viewer (each viewer scrubs and plays on its own), every viewer at frame ``start`` first."""
        z_t = np.asarray(z_t, dtype=np.float64)
        times = np.asarray(times_s, dtype=np.float64).ravel()
        if z_t.ndim != 3 or len(times) != z_t.shape[0]:
            raise ServerError(
                f"animation: z_t must be (time, rows, cols) with one time per frame; "
                f"got z_t {z_t.shape} and {len(times)} times"
            )
        x, y, _ = _check_grid(x, y, z_t[0], "animation")
        limit = symmetric_limit(z_t)
        with self._lock:
            start = int(np.clip(start, 0, len(times) - 1))
            self._anim = {"x": x, "y": y, "z_t": z_t, "times": times, "limit": limit, "title": title, "start": start}
            viewers = list(self._viewers.values())
        self.server.scene.add_mesh_trimesh("/run/surface", _mesh(x, y, z_t[start], z_t[start], limit))
        for v in viewers:
            self._add_run_controls(v)

    def _add_run_controls(self, v: _Viewer) -> None:
        a = self._anim
        assert a is not None
        for h in v.gui.pop("run", []):
            h.remove()
        g = v.client.gui
        n = len(a["times"])
        folder = g.add_folder(f"{a['title']}: {n} frames, {a['times'][-1] - a['times'][0]:.2f} s")
        with folder:
            slider = g.add_slider(
                "Run time (s)",
                float(a["times"][0]),
                float(a["times"][-1]),
                float(np.median(np.diff(a["times"]))) if n > 1 else 1.0,
                float(a["times"][0]),
            )
            play = g.add_button("Play")
        v.frame, v.playing = 0, False

        def moved(_e: Any) -> None:
            i = int(np.argmin(np.abs(a["times"] - float(slider.value))))
            if i != v.frame:
                self.show_frame(v.client.client_id, i, move_slider=False)

        def toggle(_e: Any) -> None:
            v.playing = not v.playing
            v.last_tick = time.monotonic()
            play.label = "Pause" if v.playing else "Play"

        slider.on_update(moved)
        play.on_click(toggle)
        v.gui["run"] = [folder]
        v.gui["slider"], v.gui["play"] = slider, play
        self.show_frame(v.client.client_id, int(a.get("start", 0)))

    def show_frame(self, client_id: int, i: int, move_slider: bool = True) -> None:
        """Show frame ``i`` of the run in one viewer (its own mesh: no other viewer changes)."""
        a, v = self._anim, self._viewers.get(client_id)
        if a is None or v is None:
            return
        i = int(np.clip(i, 0, len(a["times"]) - 1))
        v.frame = i
        z = a["z_t"][i]
        v.client.scene.add_mesh_trimesh("/run/surface", _mesh(a["x"], a["y"], z, z, a["limit"]))
        if move_slider and "slider" in v.gui:
            v.gui["slider"].value = float(a["times"][i])

    def play(self, client_id: int, on: bool = True) -> None:
        """Start (or stop) one viewer's playback, as its Play button does."""
        v = self._viewers.get(client_id)
        if v is not None:
            v.playing, v.last_tick = on, time.monotonic()

    def _play_loop(self) -> None:
        while not self._stop.wait(PLAY_TICK_S):
            a = self._anim
            if a is None:
                continue
            now = time.monotonic()
            with self._lock:
                playing = [v for v in self._viewers.values() if v.playing]
            for v in playing:
                t = a["times"][v.frame] + (now - v.last_tick)
                v.last_tick = now
                i = int(np.searchsorted(a["times"], t))
                if i >= len(a["times"]):
                    i = 0  # loop
                try:
                    self.show_frame(v.client.client_id, i)
                except Exception:  # a viewer that went away mid-tick
                    v.playing = False

    # --- RAO maps ----------------------------------------------------------------------
    def show_rao_map(self, name: str, x: Any, y: Any, value: Any, outline_xy: Any = None, label: str = "RAO") -> None:
        """An RAO (or amplitude) map: ``value`` (rows, cols) drawn as a mesh at Z = 0, coloured (viridis) from
        its smallest to its largest value (a uniform map gets one colour, and the legend says so);
        ``outline_xy`` (N, 2) mm is the structure's outline, drawn closed."""
        x, y, value = _check_grid(x, y, value, "RAO map")
        finite = value[np.isfinite(value)]
        lo, hi = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
        flat = np.where(np.isfinite(value), 0.0, np.nan)
        mesh = _mesh(x, y, flat, value, hi if hi > lo else lo + 1.0, "viridis", lo)
        self.server.scene.add_mesh_trimesh(f"/rao/{name}/map", mesh)
        self._rao_legend.content = (
            f"**{label} `{name}`** (viridis): {lo:.3g} … {hi:.3g}"
            if hi - lo > 1e-9 * max(abs(hi), 1.0)
            else f"**{label} `{name}`**: {lo:.3g} everywhere"
        )
        if outline_xy is not None:
            o = np.asarray(outline_xy, dtype=np.float64).reshape(-1, 2)
            pts = np.c_[o, np.full(len(o), 1.0)]  # 1 mm above the map
            seg = np.stack([pts, np.roll(pts, -1, axis=0)], axis=1)
            self.server.scene.add_line_segments(f"/rao/{name}/outline", seg * M_PER_MM, (0, 0, 0), thickness=0.004)

    # --- state -------------------------------------------------------------------------
    def status(self) -> dict[str, Any]:
        return {
            "port": self.port,
            "clients": len(self.server.get_clients()),
            "updates": self.updates,
            "last_update": self.last_update,
            "region_mm": self.region.tolist(),
            "surface_box_mm": None if self.surface_box is None else self.surface_box.tolist(),
            "animation_frames": 0 if self._anim is None else len(self._anim["times"]),
        }

    def close(self) -> None:
        self._stop.set()
        self.server.stop()
