"""The station's 3D view: one ``viser.ViserServer`` on 127.0.0.1, reached only through the proxy.

Scene tree (rerun-style paths, metres): ``/tank`` (edges, still-water line), ``/cameras/<name>``
(frusta from the calibration), ``/surface/live`` (the latest reconstructed surface, coloured by
elevation), ``/run/surface`` (a selected run's animation, with a time slider), ``/rao/<name>`` (RAO
maps with the structure outline).

The reconstruction calls :meth:`SceneView.update_surface` for every surface it finishes; each call
replaces the live mesh at once (measured: see ``tankside bench``-style numbers in the report).
"""

from __future__ import annotations

import socket
import threading
import time
from typing import Any

import numpy as np
import trimesh
import viser
from numpy.typing import NDArray
from tankside.pipeline.stereo.camera import StereoRig
from tankside.server.config import RigConfig
from tankside.server.errors import ServerError
from tankside.server.live.scene_geometry import M_PER_MM, colours, grid_mesh, symmetric_limit, tank_edges, waterline

Array = NDArray[np.float64]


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


def _mesh(x: Array, y: Array, z: Array, colour_values: Array, limit: float) -> trimesh.Trimesh:
    v, f, _ = grid_mesh(x, y, z)
    f = np.concatenate([f, f[:, ::-1]])  # both windings: visible from above and below
    return trimesh.Trimesh(
        vertices=v * M_PER_MM, faces=f, vertex_colors=colours(colour_values, limit), process=False
    )


class SceneView:
    """The viser server and the station's scene in it."""

    def __init__(self, cfg: RigConfig, rig: StereoRig | None, port: int = 0) -> None:
        self.cfg = cfg
        self.port = port or free_port()
        self.server = viser.ViserServer(host="127.0.0.1", port=self.port, label="Tankside", verbose=False)
        self._lock = threading.Lock()
        self.updates = 0
        self.last_update: float | None = None
        self._anim: dict[str, Any] | None = None
        self._draw_tank()
        centre = np.array([cfg.tank.length_mm / 2, 0.0, 0.0]) * M_PER_MM
        cam = self.server.initial_camera
        cam.position = tuple(centre + np.array([-0.6, -0.9, 0.8]))
        cam.look_at = tuple(centre)
        cam.up = (0.0, 0.0, 1.0)
        if rig is not None:
            self.show_cameras(rig)
        self._legend = self.server.gui.add_markdown("**Surface elevation**: waiting for a surface")

    # --- static parts ------------------------------------------------------------------
    def _draw_tank(self) -> None:
        s = self.server.scene
        s.add_line_segments("/tank/edges", tank_edges(self.cfg) * M_PER_MM, (40, 40, 40), thickness=0.004)
        s.add_line_segments(
            "/tank/waterline", waterline(self.cfg) * M_PER_MM, (30, 110, 220), thickness=0.004
        )

    def show_cameras(self, rig: StereoRig) -> None:
        """Draw a frustum per camera at its calibrated pose (OpenCV camera axes, as viser's)."""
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

    # --- live surface ------------------------------------------------------------------
    def update_surface(self, x: Any, y: Any, z: Any) -> None:
        """Show the latest surface: x, y, z arrays (rows, cols) in world mm, NaN = missing.

        Coloured by elevation z on a symmetric scale; cells with a missing corner are left open.
        """
        x, y, z = _check_grid(x, y, z)
        limit = symmetric_limit(z)
        mesh = _mesh(x, y, z, z, limit)
        with self._lock:
            self.server.scene.add_mesh_trimesh("/surface/live", mesh)
            self._legend.content = (
                f"**Surface elevation** (blue −{limit:.1f} mm … red +{limit:.1f} mm), "
                f"{int(np.isfinite(z).sum())}/{z.size} points"
            )
            self.updates += 1
            self.last_update = time.time()

    # --- a run's animation -------------------------------------------------------------
    def show_animation(self, x: Any, y: Any, z_t: Any, times_s: Any) -> None:
        """A run's surfaces z_t (time, rows, cols) mm on grid x, y (rows, cols), with a time slider."""
        z_t = np.asarray(z_t, dtype=np.float64)
        times = np.asarray(times_s, dtype=np.float64).ravel()
        if z_t.ndim != 3 or len(times) != z_t.shape[0]:
            raise ServerError(
                f"animation: z_t must be (time, rows, cols) with one time per frame; "
                f"got z_t {z_t.shape} and {len(times)} times"
            )
        x, y, _ = _check_grid(x, y, z_t[0], "animation")
        limit = symmetric_limit(z_t)
        if self._anim is None:
            slider = self.server.gui.add_slider("Run time (s)", 0, max(len(times) - 1, 1), 1, 0)
            slider.on_update(lambda _e: self._show_frame(int(slider.value)))
            self._anim = {"slider": slider}
        self._anim.update(x=x, y=y, z_t=z_t, times=times, limit=limit)
        slider = self._anim["slider"]
        slider.max = max(len(times) - 1, 1)
        slider.value = 0
        self._show_frame(0)

    def _show_frame(self, i: int) -> None:
        a = self._anim
        assert a is not None
        i = int(np.clip(i, 0, len(a["times"]) - 1))
        z = a["z_t"][i]
        self.server.scene.add_mesh_trimesh("/run/surface", _mesh(a["x"], a["y"], z, z, a["limit"]))

    # --- RAO maps ----------------------------------------------------------------------
    def show_rao_map(self, name: str, x: Any, y: Any, value: Any, outline_xy: Any = None) -> None:
        """An RAO (or amplitude) map: ``value`` (rows, cols) drawn flat at Z = 0 and coloured on
        [0, max]; ``outline_xy`` (N, 2) mm is the structure's outline, drawn closed."""
        x, y, value = _check_grid(x, y, value, "RAO map")
        vmax = symmetric_limit(value, floor=1e-9)
        flat = np.where(np.isfinite(value), 0.0, np.nan)
        # map [0, vmax] onto the upper half of the symmetric colour scale's range [-vmax, vmax]
        mesh = _mesh(x, y, flat, 2 * value - vmax, vmax)
        self.server.scene.add_mesh_trimesh(f"/rao/{name}/map", mesh)
        if outline_xy is not None:
            o = np.asarray(outline_xy, dtype=np.float64).reshape(-1, 2)
            pts = np.c_[o, np.full(len(o), 1.0)]  # 1 mm above the map
            seg = np.stack([pts, np.roll(pts, -1, axis=0)], axis=1)
            self.server.scene.add_line_segments(
                f"/rao/{name}/outline", seg * M_PER_MM, (0, 0, 0), thickness=0.004
            )

    # --- state -------------------------------------------------------------------------
    def status(self) -> dict[str, Any]:
        return {
            "port": self.port,
            "clients": len(self.server.get_clients()),
            "updates": self.updates,
            "last_update": self.last_update,
        }

    def close(self) -> None:
        self.server.stop()
