"""The rig configuration: one TOML file, validated at start.

Sections (all optional; the defaults describe the simulated rig that ``make run`` starts)::

    [station]   host, port, data_dir, database_url, session_hours, viser_port, login_attempts, login_ceiling,
                trusted_proxies, allowed_hosts, tls   (security keys: docs/security.md)
    [tank]      length_mm, width_mm, depth_mm, water_depth_mm
    [grid]      rows, cols, spacing_mm           # projected dot grid
    calibration = "file"                 # top level: stereo calibration (DLT CSV, OpenCV YAML, JSON)
    [[cameras]] name, driver ("sim" | "aravis"), device_id (Aravis id or serial), width_px, height_px,
                trigger_source (the camera's input wired to the board's trigger, default "Line0"),
                packet_size (GigE Vision bytes, default the camera's)   (camera i = calibration i)
    [serial]    port ("sim" or a device path such as /dev/ttyACM0), baud, sim_trigger_out (the simulated
                board's trigger line to simulated cameras: ["HOST:PORT", …] from `tankside sim gige`)
    [sim]       width_px, height_px, grid_rows, grid_cols: what the station's simulated cameras record (the
                virtual flume's image size and projected grid; default 320×240 px, 9×14 dots, light enough
                for a laptop running the pages; a GenICam rig records with [[cameras]] and [grid] instead)
    [wavemaker] the fields of pipeline.wavemaker_rig.WavemakerRig: lead_mm_per_rev, microstepping,
                max_speed_mm_s, max_frequency_hz, max_accel_mm_s2, travel_min_mm, travel_max_mm, …

Unknown keys are errors, so a typo never silently falls back to a default.  Every message names the
key, e.g. ``rig.toml: tank.length_mm: Input should be greater than 0 (got -5)``.
World frame: X along the flume from the wavemaker, Y across, Z up, still water at Z = 0.
"""

from __future__ import annotations

import hashlib
import ipaddress
import json
import re
import tomllib
from dataclasses import fields as dataclass_fields
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, create_model, field_validator, model_validator
from sqlalchemy.engine import make_url
from tankside.pipeline.wavemaker.rig import WavemakerRig

from ..pipeline.errors import WaveformError
from .errors import ConfigError

_LABEL = r"[A-Za-z0-9](?:[A-Za-z0-9-]{0,61}[A-Za-z0-9])?"
_HOSTNAME = re.compile(rf"^(?=.{{1,253}}$){_LABEL}(?:\.{_LABEL})*\.?$")


def redact_url(url: str | None) -> str | None:
    """``url`` with its password replaced by ``***`` (a database URL may carry one); None stays None."""
    if not url:
        return url
    try:
        return make_url(url).render_as_string(hide_password=True)
    except Exception:  # not an SQLAlchemy URL: show nothing of it rather than a secret
        return "***"


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class StationConfig(_Section):
    host: str = "127.0.0.1"
    port: int = Field(default=8000, ge=1, le=65535)
    data_dir: str = "data"
    database_url: str | None = None  # default: SQLite file tankside.sqlite in data_dir
    session_hours: float = Field(default=12.0, gt=0, le=24 * 14)
    viser_port: int = Field(default=0, ge=0, le=65535)  # 0: pick a free port on 127.0.0.1
    viser: bool = True
    # free failed sign-ins per (account, client) before each further one waits twice as long (1 s, 2 s, … 300 s)
    login_attempts: int = Field(default=5, ge=1, le=100)
    # failed sign-ins per minute, all accounts and clients together, before browsers not yet known wait
    login_ceiling: int = Field(default=30, ge=1, le=10_000)
    # addresses or networks (CIDR) of reverse proxies whose X-Forwarded-For / -Proto are believed; empty: none
    trusted_proxies: list[str] = Field(default_factory=list, max_length=64)
    # Host header names answered besides 127.0.0.1, localhost, ::1 and `host` (DNS rebinding); e.g. the proxy's name
    allowed_hosts: list[str] = Field(default_factory=list, max_length=64)
    tls: bool = False  # behind a TLS-terminating proxy: cookies get Secure

    @field_validator("trusted_proxies")
    @classmethod
    def _networks(cls, v: list[str]) -> list[str]:
        for item in v:
            try:
                ipaddress.ip_network(item, strict=False)
            except ValueError:
                raise ValueError(f"{item!r} is not an IP address or network (e.g. 10.0.0.5 or 10.0.0.0/24)") from None
        return v

    @field_validator("allowed_hosts")
    @classmethod
    def _hostnames(cls, v: list[str]) -> list[str]:
        for item in v:
            try:
                ipaddress.ip_address(item.strip("[]"))
                continue
            except ValueError:
                pass
            if not _HOSTNAME.match(item):
                raise ValueError(f"{item!r} is not a host name (letters, digits, '-', '.'; no port, no scheme)")
        return [h.lower().strip("[]") for h in v]


class TankConfig(_Section):
    """The flume; the defaults are the thesis' desktop flume (§2.3: 1530 mm × 600 mm, 50 mm still water)."""

    length_mm: float = Field(default=1530.0, gt=0)
    width_mm: float = Field(default=600.0, gt=0)
    depth_mm: float = Field(default=600.0, gt=0)
    water_depth_mm: float = Field(default=50.0, gt=0)

    @model_validator(mode="after")
    def _water_fits(self) -> TankConfig:
        if self.water_depth_mm > self.depth_mm:
            raise ValueError(f"water_depth_mm {self.water_depth_mm} mm exceeds tank depth_mm {self.depth_mm} mm")
        return self


class GridConfig(_Section):
    rows: int = Field(default=27, ge=2, le=2000)
    cols: int = Field(default=50, ge=2, le=2000)
    spacing_mm: float = Field(default=10.0, gt=0)


class SimConfig(_Section):
    """[sim]: the virtual flume the station's simulated cameras record (sessions/recording/sim_rig.py's defaults)."""

    width_px: int = Field(default=320, ge=16, le=8192)
    height_px: int = Field(default=240, ge=16, le=8192)
    grid_rows: int = Field(default=9, ge=2, le=2000)
    grid_cols: int = Field(default=14, ge=2, le=2000)


class CameraConfig(_Section):
    name: str = Field(pattern=r"^[A-Za-z][A-Za-z0-9_-]{0,31}$")
    driver: Literal["sim", "aravis"] = "sim"
    device_id: str | None = None
    width_px: int = Field(default=1280, ge=16, le=20000)
    height_px: int = Field(default=1024, ge=16, le=20000)
    trigger_source: str = Field(default="Line0", pattern=r"^[A-Za-z][A-Za-z0-9_]{0,31}$")
    packet_size: int | None = Field(default=None, ge=576, le=65000)


class SerialConfig(_Section):
    port: str = "sim"
    baud: int = Field(default=115200, ge=300, le=4_000_000)
    sim_trigger_out: list[str] = Field(default_factory=list, max_length=4)

    @field_validator("sim_trigger_out")
    @classmethod
    def _host_ports(cls, v: list[str]) -> list[str]:
        for a in v:
            host, _, port = a.rpartition(":")
            try:
                ipaddress.IPv4Address(host)
                ok = 0 < int(port) < 65536
            except ValueError:
                ok = False
            if not ok:
                raise ValueError(f"{a!r} is not an IPv4 HOST:PORT such as 127.0.0.1:40000")
        return v


class _WavemakerBase(_Section):
    """[wavemaker]: exactly the fields of :class:`tankside.pipeline.wavemaker.rig.WavemakerRig` (the one
    definition of the drive and its limits), checked by building it."""

    @model_validator(mode="after")
    def _valid_rig(self) -> _WavemakerBase:
        try:
            self.rig()
        except WaveformError as e:
            raise ValueError(str(e)) from None
        return self

    def rig(self) -> WavemakerRig:
        return WavemakerRig(**self.model_dump())


_TYPES = {"float": float, "int": int, "bool": bool}
WavemakerConfig: type[_WavemakerBase] = create_model(  # type: ignore[call-overload]
    "WavemakerConfig",
    __base__=_WavemakerBase,
    **{f.name: (_TYPES[str(f.type)], f.default) for f in dataclass_fields(WavemakerRig)},
)


def _default_cameras() -> list[CameraConfig]:
    return [CameraConfig(name="cam0"), CameraConfig(name="cam1")]


class RigConfig(_Section):
    """The whole rig; ``RigConfig()`` is the simulated rig."""

    station: StationConfig = Field(default_factory=StationConfig)
    tank: TankConfig = Field(default_factory=TankConfig)
    grid: GridConfig = Field(default_factory=GridConfig)
    cameras: list[CameraConfig] = Field(default_factory=_default_cameras, min_length=1, max_length=8)
    serial: SerialConfig = Field(default_factory=SerialConfig)
    sim: SimConfig = Field(default_factory=SimConfig)
    wavemaker: WavemakerConfig = Field(default_factory=WavemakerConfig)  # type: ignore[valid-type]
    calibration: str | None = None  # stereo calibration file; None or "": the simulated geometry
    source: str | None = None  # the file it came from (informative)

    @model_validator(mode="after")
    def _one_still_water_depth(self) -> RigConfig:
        """The tank's still water and the depth the wavemaker plans with are one number (pages, plans and
        the reflection stop all read the same depth)."""
        wm: Any = self.wavemaker  # a model generated from WavemakerRig's fields
        tank, plunger = self.tank.water_depth_mm, float(wm.depth_mm)
        if abs(tank - plunger) > 1e-9:
            raise ValueError(
                f"tank.water_depth_mm {tank:g} mm differs from wavemaker.depth_mm {plunger:g} mm: "
                "the still-water depth is one number, set both to it"
            )
        return self

    @model_validator(mode="after")
    def _unique_cameras(self) -> RigConfig:
        names = [c.name for c in self.cameras]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"camera names must be unique; repeated: {', '.join(dup)}")
        return self

    @property
    def simulated(self) -> bool:
        """True when every part is a simulated twin."""
        return all(c.driver == "sim" for c in self.cameras) and self.serial.port == "sim"

    def with_station(self, **changes: Any) -> RigConfig:
        """Copy with ``[station]`` fields replaced (command-line overrides), re-validated."""
        station = self.station.model_dump() | {k: v for k, v in changes.items() if v is not None}
        return parse_config(self.model_dump() | {"station": station}, self.source or "<overrides>")

    def effective(self) -> dict[str, Any]:
        """The effective configuration as a JSON-able dict (stored with every run, shown by ``/api/config``).

        Secrets are redacted: a password in ``station.database_url`` reads ``***``."""
        out = self.model_dump(mode="json")
        out["station"]["database_url"] = redact_url(self.station.database_url)
        return out

    def digest(self) -> str:
        """SHA-256 of the effective configuration's canonical JSON."""
        text = json.dumps(self.effective(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()


def _format(source: str, exc: ValidationError) -> str:
    lines = []
    for err in exc.errors():
        key = ".".join(str(p) for p in err["loc"]) or "(top level)"
        msg = err["msg"]
        if err["type"] == "extra_forbidden":
            msg = "unknown key (check the spelling)"
        got = err.get("input")
        extra = (
            f" (got {got!r})"
            if err["type"] not in ("extra_forbidden", "missing") and not isinstance(got, dict | list)
            else ""
        )
        lines.append(f"{source}: {key}: {msg}{extra}")
    return "\n".join(lines)


def parse_config(data: dict[str, Any], source: str = "<config>") -> RigConfig:
    """Validate a config dict; raises :class:`ConfigError` naming every bad key."""
    try:
        return RigConfig.model_validate(data | {"source": source})
    except ValidationError as exc:
        raise ConfigError(_format(source, exc)) from None


def load_config(path: str | Path | None) -> RigConfig:
    """Read and validate ``path`` (TOML); ``None`` gives the simulated rig."""
    if path is None:
        return RigConfig()
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"{p}: cannot read rig configuration: {exc.strerror}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{p}: not valid TOML: {exc}") from None
    if "source" in data:
        raise ConfigError(f"{p}: source: unknown key (check the spelling)")
    return parse_config(data, str(p))
