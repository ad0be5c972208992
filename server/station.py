"""The running station: configuration, database, devices, lease, events and the 3D view.

One :class:`Station` per app (``app.state.station``); routers reach it with :func:`get_station`.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fastapi import Request
from tankside.pipeline.stereo.camera import StereoRig
from tankside.server.live.events import EventHub
from tankside.server.live.scene_geometry import sim_rig
from tankside.server.live.view3d import SceneView
from tankside.server.security.auth import LoginLimiter
from tankside.server.security.lease import ControlLease

from ..drivers.registry import DeviceRegistry, simulated_registry
from ..pipeline.calibration.formats import read_calibration
from .config import RigConfig
from .db import Database

log = logging.getLogger(__name__)


def version() -> str:
    from importlib.metadata import PackageNotFoundError
    from importlib.metadata import version as _v

    try:
        return _v("tankside")
    except PackageNotFoundError:  # running from a source tree without install
        return "0+unknown"


@dataclass
class Station:
    config: RigConfig
    db: Database
    registry: DeviceRegistry
    data_dir: Path
    config_id: int = 0
    lease: ControlLease = field(default_factory=ControlLease)
    hub: EventHub | None = None
    view: SceneView | None = None
    limiter: LoginLimiter = field(default_factory=LoginLimiter)
    rig: StereoRig | None = None
    board: Any = None  # the rig controller (server/rig_board.Board), created on first use
    # the one recording in progress (server/routes/record.py): recorder, thread, run id, error; and the earlier
    # runs whose products are still being made beside it ("finishing": {run id: thread})
    recording: dict[str, Any] = field(
        default_factory=lambda: {"recorder": None, "thread": None, "run_id": None, "error": "", "finishing": {}}
    )
    estop_reason: str = ""  # set by the emergency stop until the devices are re-armed
    _live_cameras: Any = field(default=None, repr=False)  # LiveCameras, created by server/routes/cameras.py

    @classmethod
    def open(cls, config: RigConfig, registry: DeviceRegistry | None = None) -> Station:
        """Open the data directory and database, store the effective config, build the devices."""
        data_dir = Path(config.station.data_dir).resolve()
        (data_dir / "runs").mkdir(parents=True, exist_ok=True)
        db = Database.in_data_dir(data_dir, config.station.database_url)
        cid = db.store_config(config.digest(), config.effective(), config.source or "")
        if registry is None:
            registry = simulated_registry([c.name for c in config.cameras])
        st = cls(config, db, registry, data_dir, cid)
        st.limiter = LoginLimiter(config.station.login_attempts, 60.0)
        st.hub = EventHub(registry.health)
        st.rig = read_calibration(config.calibration) if config.calibration else sim_rig(config)
        return st

    @property
    def runs_dir(self) -> Path:
        """Root of the run archive's files (what ``/api/files/`` serves)."""
        return self.data_dir / "runs"

    def start_view(self) -> None:
        if self.config.station.viser and self.view is None:
            self.view = SceneView(self.config, self.rig, self.config.station.viser_port)

    def publish(self, event: dict[str, Any]) -> None:
        if self.hub is not None:
            self.hub.publish(event)

    def stopped(self) -> str:
        """Why nothing may move now (``""`` when the rig is armed): the e-stop, or a device left stopped."""
        if self.estop_reason:
            return self.estop_reason
        stopped = [d.name for d in self.registry if d.state.value == "stopped"]
        return f"{', '.join(stopped)} stopped" if stopped else ""

    def estop(self, who: str) -> dict[str, str]:
        """The emergency stop, one call for everything that moves: every device halts (movers first), a
        recording in progress ends ``aborted`` naming the stop and who pressed it; returns each device's result."""
        self.estop_reason = f"emergency stop by {who}"
        result = self.registry.stop_all()
        rec = self.recording.get("recorder")
        if rec is not None:
            rec.request_stop(self.estop_reason)
        return result

    def rearm(self) -> None:
        """Leave the emergency stop: every stopped device re-armed."""
        self.registry.rearm_all()
        self.estop_reason = ""

    def close(self) -> None:
        if self._live_cameras is not None:  # the Setup page's previews (server/live/cameras.py)
            self._live_cameras.close()
            self._live_cameras = None
        if self.view is not None:
            self.view.close()
            self.view = None
        self.registry.close_all()
        if self.board is not None:
            self.board.close()
        self.db.close()


def get_station(request: Request) -> Station:
    st: Station = request.app.state.station
    return st
