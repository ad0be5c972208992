"""``tankside sim gige``: virtual-flume GigE Vision cameras on loopback (Aravis' own fake camera, one per serial).

The scene is the simulated rig's (:class:`~tankside.sessions.recording.sim_rig.SimRigSpec`: two cameras over the
projected dot grid, ``--width``/``--height``/``--grid``), a regular wave of ``--freq``/``--amplitude`` that starts
``--wave-start`` s after the first trigger (a recording's pre-roll).  Prints one JSON line when every camera is
discoverable — ``ready``, the Aravis ``devices``, ``serials``, ``trigger_in`` (give it to the simulated board:
``[serial] sim_trigger_out`` in the rig TOML, or ``TANKSIDE_SIM_TRIGGER_OUT``), the calibration file and, with
``--rig-out``, a rig TOML that records through these cameras — and runs until stopped (Ctrl-C, SIGTERM), then
prints ``{"stopped": true, "final": [...]}`` with each camera's frames sent and triggers missed.
"""

from __future__ import annotations

import json
import os
import signal
import threading
from pathlib import Path
from typing import Any

import typer

sim_app = typer.Typer(help="Simulated hardware: virtual-flume GigE Vision cameras.", no_args_is_help=True)


def register(app: typer.Typer) -> None:
    app.add_typer(sim_app, name="sim")


def _fail(msg: str, code: int = 2) -> typer.Exit:
    typer.echo(f"error: {msg}", err=True)
    return typer.Exit(code)


def rig_toml(
    serials: list[str],
    width: int,
    height: int,
    rows: int,
    cols: int,
    calibration: Path,
    trigger_in: str,
    packet_size: int = 8192,
) -> str:
    """A rig TOML recording through these cameras and the simulated board wired to them."""
    lines = [
        "# Written by `tankside sim gige`: record through its virtual-flume GigE Vision cameras.",
        f'calibration = "{calibration}"',
        "",
        "[grid]",
        f"rows = {rows}",
        f"cols = {cols}",
        "",
    ]
    for i, s in enumerate(serials[:2]):
        lines += [
            "[[cameras]]",
            f'name = "cam{i}"',
            'driver = "aravis"',
            f'device_id = "{s}"',
            f"width_px = {width}",
            f"height_px = {height}",
            'trigger_source = "Software"  # the fake camera fires on TriggerSoftware: the trigger cable',
            f"packet_size = {packet_size}  # loopback carries jumbo GVSP packets",
            "",
        ]
    lines += ["[serial]", 'port = "sim"', f'sim_trigger_out = ["{trigger_in}"]', ""]
    return "\n".join(lines)


@sim_app.command("gige")
def gige(
    serial: list[str] = typer.Option(
        ...,
        "--serial",
        help="Camera serial (1..15 characters); repeat for more "
        "cameras: the first shows the left view, the second the right, and so on.",
    ),
    fps: float = typer.Option(25.0, "--fps", help="Free-run frame rate, Hz (trigger mode: one frame per pulse)."),
    width: int = typer.Option(320, "--width", help="Sensor width, px."),
    height: int = typer.Option(240, "--height", help="Sensor height, px."),
    grid: str = typer.Option("9x14", "--grid", help="Projected dot grid ROWSxCOLS."),
    lost_ratio: float = typer.Option(0.0, "--lost-ratio", help="Probability that a GVSP packet is lost (0..1)."),
    freq: float = typer.Option(2.0, "--freq", help="Wave frequency, Hz."),
    amplitude: float = typer.Option(1.5, "--amplitude", help="Wave amplitude, mm."),
    wave_start: float = typer.Option(0.5, "--wave-start", help="Still water for this long after trigger 1, s."),
    phases: int = typer.Option(32, "--phases", help="Rendered instants per wave period."),
    trigger_port: int = typer.Option(0, "--trigger-port", help="UDP port of the trigger input (0: any free one)."),
    seed: int = typer.Option(1, "--seed", help="Seed of the lost packets and the sensor noise."),
    calibration_out: Path = typer.Option(
        None,
        "--calibration-out",
        help="Write the scene's stereo calibration "
        "(JSON) here (default: beside --rig-out, else beside the frame bank).",
    ),
    rig_out: Path = typer.Option(None, "--rig-out", help="Write a rig TOML for these cameras here."),
    packet_size: int = typer.Option(
        None,
        "--packet-size",
        help="GVSP packet size the rig TOML sets, bytes (576-65000; default 8192, or 64000 from 1 MP: 2 × "
        "2048×1536 at 125 fps over loopback lost 730 of 1000 pairs with 8192 and 7-40 with 64000 here).",
    ),
) -> None:
    """Run virtual-flume GigE Vision cameras until stopped (see the module docstring)."""
    from ...drivers.cameras.gige_sim import GigeSimConfig, GigeSimulator, default_bank_path, write_bank
    from ...drivers.errors import CameraError
    from ...pipeline.calibration.formats import write_json
    from ...sessions.recording.sim_rig import SimRigSpec

    try:
        rows, cols = (int(v) for v in grid.lower().split("x"))
    except ValueError:
        raise _fail(f"--grid {grid!r}: expected ROWSxCOLS such as 9x14") from None
    if not (16 <= width <= 8192 and 16 <= height <= 8192):
        raise _fail(f"--width/--height {width}×{height} px must be within 16-8192 px")
    if not (0 < freq <= 20 and 0 <= amplitude <= 100 and wave_start >= 0):
        raise _fail(
            f"wave {freq:g} Hz / {amplitude:g} mm / start {wave_start:g} s: need 0 < freq <= 20 Hz, "
            "0 <= amplitude <= 100 mm, start >= 0 s"
        )
    if packet_size is None:
        packet_size = 64000 if width * height >= 1_000_000 else 8192
    if not 576 <= packet_size <= 65000:
        raise _fail(f"--packet-size {packet_size} B must be within 576-65000 B (loopback's MTU is 65536 B)")
    config = GigeSimConfig(tuple(serial), fps=fps, lost_ratio=lost_ratio, trigger_port=trigger_port, seed=seed)
    try:
        config.check()
    except CameraError as exc:
        raise _fail(str(exc)) from None
    spec = SimRigSpec(
        width=width,
        height=height,
        rows=rows,
        cols=cols,
        amplitude_mm=amplitude,
        freq_hz=freq,
        wave_start_s=wave_start,
        seed=seed,
    )
    renderer = spec.renderer()
    bank = default_bank_path()
    cal = (
        calibration_out
        or (rig_out.with_suffix(".calibration.json") if rig_out is not None else bank.with_suffix(".calibration.json"))
    ).resolve()
    write_json(renderer.scene.rig(), cal)
    stop = threading.Event()
    for s in (signal.SIGTERM, signal.SIGINT):
        signal.signal(s, lambda *_: stop.set())
    sim: GigeSimulator | None = None
    final: list[dict[str, Any]] = []
    try:
        info = write_bank(bank, renderer, freq, wave_start, phases=phases, stop=stop)
        sim = GigeSimulator(bank, config)
        devices = sim.wait_discoverable()
        warm = sim.wait_cache(120.0)
        rig = None
        if rig_out is not None:
            rig = rig_out.resolve()
            toml = rig_toml(list(serial), width, height, rows, cols, cal, sim.trigger_in, packet_size)
            rig.write_text(toml, encoding="utf-8")
        typer.echo(
            json.dumps(
                {
                    "ready": True,
                    "devices": devices,
                    "serials": list(serial),
                    "trigger_in": sim.trigger_in,
                    "cameras": sim.ready["cameras"],
                    "lost_ratio": lost_ratio,
                    "calibration": str(cal),
                    "rig": str(rig) if rig else None,
                    "bank": info.as_dict(),
                    "cache_warm": warm,
                    "pid": os.getpid(),
                    "simulator_pid": sim.pid,
                }
            ),
            nl=True,
        )
        while not stop.wait(0.2):
            if sim.proc.poll() is not None:
                raise _fail(f"camera simulator exited ({sim.proc.returncode}): {' '.join(sim.stderr_tail[-3:])}", 1)
    except CameraError as exc:
        raise _fail(str(exc), 1) from None
    finally:
        if sim is not None:
            final = sim.close()
        for p in (bank, bank.with_name(bank.name + ".tmp")):
            p.unlink(missing_ok=True)
    typer.echo(json.dumps({"stopped": True, "final": final}))
