"""``tankside cameras list|grab``: find cameras and grab frames with chosen settings.

``grab --json`` prints frames_delivered, frames_dropped, frames_incomplete, fps_measured and the
exposure_us / gain read back from the camera; PNG frames go to ``--out``.  A setting outside the
camera's bounds exits 2 with the bound in the message, before anything is grabbed.
"""

from __future__ import annotations

import json
from pathlib import Path

import typer

cameras_app = typer.Typer(help="Cameras: list what is reachable, grab frames.", no_args_is_help=True)


def register(app: typer.Typer) -> None:
    app.add_typer(cameras_app, name="cameras")


@cameras_app.command("list")
def list_cmd(as_json: bool = typer.Option(False, "--json", help="Print one JSON object.")) -> None:
    """List simulated cameras, Aravis (GigE/USB3 Vision) devices and USB3 Vision devices on USB."""
    from ...drivers.cameras.discovery import list_cameras

    entries, notes = list_cameras()
    if as_json:
        typer.echo(json.dumps({"cameras": [e.as_dict() for e in entries], "notes": notes}))
        return
    for e in entries:
        typer.echo(f"{e.backend:7s} {e.id:24s} {e.vendor} {e.model} serial {e.serial} ({e.protocol}) {e.note}".rstrip())
    for n in notes:
        typer.echo(f"note: {n}")


@cameras_app.command("grab")
def grab_cmd(
    backend: str = typer.Option(..., "--backend", help="sim or aravis."),
    device: str | None = typer.Option(None, "--device", help="Device id (aravis id; sim0/sim1 for sim)."),
    frames: int = typer.Option(..., "--frames", min=1, max=100000, help="How many frames to grab."),
    exposure_us: float | None = typer.Option(None, "--exposure-us", help="Exposure time, µs."),
    gain: float | None = typer.Option(None, "--gain", help="Gain (dB on GenICam cameras)."),
    fps: float | None = typer.Option(None, "--fps", help="Frame rate, Hz."),
    binning: int | None = typer.Option(None, "--binning", help="Sensor binning (sim: 1, 2, 4)."),
    out: Path = typer.Option(..., "--out", help="Folder for the PNG frames."),
    timeout_s: float = typer.Option(5.0, "--timeout-s", help="Give up after this long without a frame, s."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object."),
) -> None:
    """Grab N frames to PNG files and report what the camera delivered."""
    import cv2

    from ...drivers.cameras.base import Camera
    from ...drivers.errors import CameraError

    cam: Camera
    try:
        if backend == "sim":
            from ...drivers.cameras.sim import sim_pair

            index = 1 if device in ("sim1", "cam1", "1") else 0
            if device not in (None, "sim0", "sim1", "cam0", "cam1", "0", "1"):
                raise CameraError(f"no simulated camera {device!r} (sim0 or sim1)")
            cam = sim_pair()[index]
        elif backend == "aravis":
            from ...drivers.cameras.aravis import AravisCamera

            cam = AravisCamera("cam", device)
        else:
            raise CameraError(f"backend {backend!r} is not one of sim, aravis")
        s = cam.configure(exposure_us=exposure_us, gain_db=gain, frame_rate_hz=fps, binning=binning)
    except CameraError as exc:
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(2) from None
    out.mkdir(parents=True, exist_ok=True)
    got = 0
    t_first = t_last = 0.0
    cam.start()
    try:
        while got < frames:
            f = cam.grab(timeout_s)
            if f is None:
                break
            if got == 0:
                t_first = f.timestamp_s
            t_last = f.timestamp_s  # the camera's exposure-start times
            cv2.imwrite(str(out / f"{cam.name}_{got:06d}_id{f.frame_id}.png"), f.image)
            got += 1
    finally:
        cam.stop_acquisition()
        stats = cam.statistics()
        s = cam.settings()
        cam.close()
    fps_measured = (got - 1) / (t_last - t_first) if got > 1 and t_last > t_first else 0.0
    result = {
        "frames_delivered": stats.delivered,
        "frames_dropped": stats.dropped,
        "frames_incomplete": stats.incomplete,
        "frames_written": got,
        "fps_measured": round(fps_measured, 3),
        "exposure_us": s.exposure_us,
        "gain": s.gain_db,
        "frame_rate_hz": s.frame_rate_hz,
        "out": str(out),
    }
    if as_json:
        typer.echo(json.dumps(result))
    else:
        for k, v in result.items():
            typer.echo(f"{k}: {v}")
    if got < frames:
        typer.echo(f"error: only {got} of {frames} frames arrived (timeout {timeout_s:g} s)", err=True)
        raise typer.Exit(1)
