"""``tankside probe calibrate|show|stream``: wave-probe auto-calibration and probe streaming through the rig
firmware (the library code: drivers/probe.py, drivers/probe_stream.py)."""

from __future__ import annotations

import json
from pathlib import Path

import typer

from .common import DATA_HELP, data_dir, fail

probe_app = typer.Typer(
    help="Wave probes: auto-calibration (53 points), calibration history, streaming.", no_args_is_help=True
)


def register(app: typer.Typer) -> None:
    app.add_typer(probe_app, name="probe")


@probe_app.command("calibrate")
def calibrate_cmd(
    probe: str = typer.Option(
        None, "--probe", help="Probe name, e.g. P1 (without --channel: board input 0). Default: probe{CHANNEL}."
    ),
    channel: int = typer.Option(
        None,
        "--channel",
        help="Board probe input to calibrate (0..the board's inputs - 1); stored as probe{CHANNEL}, the calibration "
        "recordings convert that channel with.",
    ),
    port: str = typer.Option(
        None,
        "--port",
        help="sim | serial device of the board driving the probe rail "
        "(default: the rig TOML's [serial] port; sim without one).",
    ),
    usb: str = typer.Option(None, "--usb", help="Board by USB identity VID:PID[:SERIAL]."),
    config: Path = typer.Option(None, "--config", help="Rig TOML ([serial] board), as the station uses it."),
    step_mm: float = typer.Option(4.0, "--step-mm", help="Rail move per step, mm."),
    n_up: int = typer.Option(13, "--n-up"),
    n_down: int = typer.Option(26, "--n-down"),
    n_up2: int = typer.Option(13, "--n-up2"),
    move_s: float = typer.Option(2.0, "--move-s", help="Duration of each move, s."),
    dwell_s: float = typer.Option(4.0, "--dwell-s", help="Dwell (sampling) after each move, s."),
    sample_hz: int = typer.Option(50, "--sample-hz", help="Probe ADC sampling during dwells, Hz."),
    settle: float = typer.Option(0.25, "--settle", help="Fraction of each dwell skipped before averaging."),
    sim_speed: float = typer.Option(250.0, "--sim-speed", help="Simulator time scale (--port sim only)."),
    sim_gains: str = typer.Option(
        None, "--sim-gains", help="G0,G1,…: each simulated probe input's counts per mm (--port sim only)."
    ),
    data: str = typer.Option(None, "--data-dir", help=DATA_HELP),
    as_json: bool = typer.Option(False, "--json", help="Print gain, offset, r2, points and the stored file."),
) -> None:
    """Run the 13 up / 26 down / 13 up routine on a board probe input, fit the line and store it in the probe's
    history."""
    from tankside.pipeline.probes import calibration as pc

    from ...drivers.errors import DriverError
    from ...drivers.probe import CalibrationSettings, ProbeCalibrator
    from ...drivers.sim_board import SimOptions
    from ...pipeline.errors import PipelineError
    from ..config import load_config
    from ..errors import ConfigError
    from ..rig_board import Board

    try:
        cfg = load_config(config)
    except ConfigError as exc:
        raise fail(exc) from exc
    try:
        probe, chan = pc.routine_probe(probe, channel)
        gains = tuple(float(g) for g in sim_gains.split(",")) if sim_gains else ()
    except PipelineError as exc:
        raise fail(exc) from exc
    except ValueError:
        raise fail(f"--sim-gains {sim_gains!r}: numbers expected (G0,G1,…)") from None
    settings = CalibrationSettings(step_mm, n_up, n_down, n_up2, move_s, dwell_s, sample_hz)
    board = Board.for_config(cfg, SimOptions(speed=sim_speed, probe_channel_gains=gains), port, usb)
    try:
        board.open()
        assert board.link is not None
        points = ProbeCalibrator(board.link, settings, chan).run()  # a channel the board lacks: refused, unmoved
        cal = pc.fit_points(probe, points, settings, settle, board.config.serial.port, channel)
        path = pc.store(cal, data_dir(data))
    except (DriverError, PipelineError) as exc:
        raise fail(exc, 1) from exc
    finally:
        board.close()
    if as_json:
        typer.echo(
            json.dumps(
                {
                    "probe": probe,
                    "channel": chan,
                    "gain": cal.gain,
                    "offset": cal.offset,
                    "r2": cal.r2,
                    "points": cal.points,
                    "hysteresis_mm": cal.hysteresis_mm,
                    "residual_rms_mm": cal.residual_rms_mm,
                    "file": str(path),
                }
            )
        )
    else:
        typer.echo(
            f"{probe} (board input {chan}): gain {cal.gain:.6g} per mm, offset {cal.offset:.6g}, R² {cal.r2:.6f}, "
            f"{cal.points} points, hysteresis {cal.hysteresis_mm:.4f} mm -> {path}"
        )


@probe_app.command("show")
def show_cmd(
    probe: str = typer.Option(..., "--probe"),
    data: str = typer.Option(None, "--data-dir", help=DATA_HELP),
    as_json: bool = typer.Option(False, "--json"),
) -> None:
    """Current calibration and history of a probe."""
    from tankside.pipeline.probes import calibration as pc

    from ...pipeline.errors import PipelineError

    try:
        current, history = pc.load(data_dir(data), probe)
    except PipelineError as exc:
        raise fail(exc) from exc
    rows = [{"gain": h.gain, "offset": h.offset, "r2": h.r2, "created_unix": h.created_unix} for h in history]
    if as_json:
        typer.echo(json.dumps({"probe": probe, "current": rows[-1], "history": rows}))
        return
    typer.echo(f"{probe}: gain {current.gain:.6g}, offset {current.offset:.6g}, R² {current.r2:.6f}")
    for r in rows:
        typer.echo(f"  {r['created_unix']:.0f}: gain {r['gain']:.6g} offset {r['offset']:.6g} R² {r['r2']:.6f}")


@probe_app.command("stream")
def stream_cmd(
    port: str = typer.Option(
        None,
        "--port",
        help="sim | serial device of the board with the probe ADC "
        "(default: the rig TOML's [serial] port; sim without one).",
    ),
    usb: str = typer.Option(None, "--usb", help="Board by USB identity VID:PID[:SERIAL]."),
    config: Path = typer.Option(None, "--config", help="Rig TOML ([serial] board), as the station uses it."),
    seconds: float = typer.Option(..., "--seconds", help="Board time to stream, s."),
    rate_hz: int = typer.Option(100, "--rate-hz", help="Samples per second per channel (1..2000)."),
    channels: str = typer.Option("0", "--channels", help="Probe ADC channels, comma-separated (e.g. 0,1)."),
    sim_speed: float = typer.Option(1.0, "--sim-speed", help="Simulator time scale (--port sim only)."),
    sim_wave: str = typer.Option(
        None, "--sim-wave", help="MM:HZ, a regular wave at the simulated probe (--port sim only; default a still tank)."
    ),
    as_json: bool = typer.Option(
        False, "--json", help="Print samples ([board_time_s, counts…] rows), rate_hz, channels."
    ),
) -> None:
    """Stream raw probe ADC counts from the board, sampled on board time (PROBE_STREAM)."""
    from ...drivers.errors import DriverError
    from ...drivers.sim_board import SimOptions
    from ..config import load_config
    from ..errors import ConfigError
    from ..rig_board import Board

    try:
        chans = tuple(int(c) for c in channels.split(",") if c.strip())
        wave = tuple(float(v) for v in sim_wave.split(":")) if sim_wave else None
    except ValueError:
        raise fail(f"--channels {channels!r} / --sim-wave {sim_wave!r}: numbers expected") from None
    if wave is not None and len(wave) != 2:
        raise fail(f"--sim-wave {sim_wave!r}: MM:HZ expected")
    try:
        cfg = load_config(config)
    except ConfigError as exc:
        raise fail(exc) from exc
    sim = SimOptions(speed=sim_speed, probe_wave=(wave[0], wave[1]) if wave else None)
    board = Board.for_config(cfg, sim, port, usb)
    try:
        board.open()
        assert board.link is not None
        s = board.link.probe_stream(seconds, rate_hz, chans)
    except DriverError as exc:
        raise fail(exc, 1) from exc
    finally:
        board.close()
    t = s.board_time_s
    measured = (len(t) - 1) / (t[-1] - t[0]) if len(t) > 1 else 0.0
    if as_json:
        typer.echo(json.dumps({**s.as_dict(), "measured_rate_hz": round(measured, 6)}))
    else:
        typer.echo(
            f"{len(t)} samples of channels {list(s.channels)} at {s.rate_hz:.6g} Hz (period {s.period_us} µs), "
            f"board time {t[0]:.6f}..{t[-1]:.6f} s"
        )
