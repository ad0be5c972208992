"""``tankside wavemaker plan|run``: waveform → checked step schedule (PLAN.csv) → firmware."""

from __future__ import annotations

import json
import time
from pathlib import Path

import typer

from .common import DATA_HELP, data_dir, fail

wm_app = typer.Typer(help="Stepper-plunger wavemaker: plan step schedules and run them.", no_args_is_help=True)


def register(app: typer.Typer) -> None:
    app.add_typer(wm_app, name="wavemaker")


#: The CLI option of each quantity a refused waveform request names (``RequestError.fields``).
OPTION_OF = {
    "freq": "--freq",
    "amp": "--amp",
    "wave_height": "--wave-height",
    "hs": "--hs",
    "tp": "--tp",
    "duration": "--duration",
    "csv_path": "--csv",
    "transfer": "--transfer",
    "wave_type": "--type",
}


@wm_app.command("plan")
def plan_cmd(
    wave_type: str = typer.Option(..., "--type", help="regular | stokes | solitary | jonswap | csv"),
    out: Path = typer.Option(..., "--out", help="PLAN.csv to write (nothing is written if the plan is refused)."),
    freq: float = typer.Option(None, "--freq", help="Wave frequency, Hz (regular, stokes)."),
    amp: float = typer.Option(None, "--amp", help="Plunger motion amplitude, mm (stroke = 2 amp)."),
    wave_height: float = typer.Option(None, "--wave-height", help="Wave height H, mm, via the transfer function."),
    cycles: int = typer.Option(3, "--cycles", min=1, help="Full-amplitude cycles."),
    ramp: int = typer.Option(0, "--ramp", min=0, help="Ramp-up and ramp-down cycles (extra)."),
    hs: float = typer.Option(None, "--hs", help="JONSWAP significant wave height Hm0, mm."),
    tp: float = typer.Option(None, "--tp", help="JONSWAP peak period, s."),
    gamma: float = typer.Option(3.3, "--gamma", help="JONSWAP peak enhancement."),
    duration: float = typer.Option(None, "--duration", help="JONSWAP duration, s."),
    seed: int = typer.Option(1, "--seed", help="JONSWAP random-phase seed."),
    csv_path: Path = typer.Option(None, "--csv", help="Custom plunger series, columns t_s,x_mm."),
    method: str = typer.Option("step-time", "--method", help="step-time (exact amplitude) | pulse-rate (tone)."),
    pieces: int = typer.Option(200, "--pieces", min=4, help="Pulse-rate slices per period."),
    microstepping: int = typer.Option(None, "--microstepping", help="Driver micro-stepping 1-32 (rig default 10)."),
    config: Path = typer.Option(None, "--config", help="Rig TOML; its [wavemaker] table sets geometry and limits."),
    transfer: str = typer.Option("table", "--transfer", help="table (measured H/S) | theory (eq. 2.17)."),
    data: str = typer.Option(None, "--data-dir", help=DATA_HELP),
    bench: bool = typer.Option(False, "--bench", help="Print how long waveform synthesis and planning took."),
) -> None:
    """Plan a waveform into PLAN.csv; a plan over any rig limit exits 2 naming the limit."""
    from tankside.pipeline.errors import PipelineError
    from tankside.pipeline.wavemaker import step_schedule as ss
    from tankside.pipeline.wavemaker.request import RequestError, load_transfer, make_trajectory
    from tankside.pipeline.wavemaker.rig import WavemakerRig

    t0 = time.perf_counter()
    try:
        rig = WavemakerRig.from_toml(config, microstepping=microstepping)
        traj, params = make_trajectory(
            wave_type,
            rig,
            load_transfer(data_dir(data)),
            freq=freq,
            amp=amp,
            wave_height=wave_height,
            cycles=cycles,
            ramp=ramp,
            hs=hs,
            tp=tp,
            gamma=gamma,
            duration=duration,
            seed=seed,
            csv_path=csv_path,
            transfer=transfer,
        )
        t1 = time.perf_counter()
        result = ss.plan(traj, rig, method=method, pieces=pieces, waveform_params=params)
        t2 = time.perf_counter()
    except RequestError as exc:
        raise fail(f"{exc} ({', '.join(OPTION_OF[f] for f in exc.fields)})") from exc
    except PipelineError as exc:
        raise fail(exc) from exc
    result.write_csv(out)
    t3 = time.perf_counter()
    h = result.header
    typer.echo(
        f"{out}: {len(result.t_us)} segments, {h['total_steps']} steps, {h['duration_us'] / 1e6:.6f} s, "
        f"method {h['method']}"
    )
    if "period_error_max" in h:
        typer.echo(f"period error {h['period_error_max']}")
    if bench:
        typer.echo(
            json.dumps(
                {
                    "waveform_s": t1 - t0,
                    "plan_s": t2 - t1,
                    "write_s": t3 - t2,
                    "total_s": t3 - t0,
                    "segments": len(result.t_us),
                    "steps": h["total_steps"],
                }
            )
        )


@wm_app.command("run")
def run_cmd(
    plan_file: Path = typer.Argument(..., help="PLAN.csv written by 'tankside wavemaker plan'."),
    port: str = typer.Option(
        None,
        "--port",
        help="sim | serial device such as /dev/ttyACM0 (default: the rig TOML's [serial] port; sim without one).",
    ),
    usb: str = typer.Option(None, "--usb", help="Open the board by USB identity VID:PID[:SERIAL] (hex)."),
    config: Path = typer.Option(None, "--config", help="Rig TOML ([serial] board, [wavemaker] limits)."),
    trigger_fps: float = typer.Option(125.0, "--trigger-fps", help="Camera trigger frame rate, Hz (0 = off)."),
    trigger_width_us: int = typer.Option(1000, "--trigger-width-us", help="Trigger pulse width, µs."),
    home: bool = typer.Option(False, "--home", help="Home against the limit switch first."),
    sim_speed: float = typer.Option(1.0, "--sim-speed", help="Simulator time scale (--port sim only)."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object."),
) -> None:
    """Check PLAN.csv against the rig, then play it on the rig's board (or the simulator), as the station does."""
    from tankside.pipeline.wavemaker.plan_limits import check_plan
    from tankside.pipeline.wavemaker.step_schedule import StepPlan

    from ...drivers.errors import DriverError
    from ...drivers.sim_board import SimOptions
    from ...drivers.wavemaker import TriggerSettings
    from ...pipeline.errors import PipelineError
    from ..config import load_config
    from ..errors import ConfigError
    from ..rig_board import Board, config_rig

    try:
        cfg = load_config(config)
    except ConfigError as exc:
        raise fail(exc) from exc
    try:
        rig = config_rig(cfg)
        plan = StepPlan.read_csv(plan_file)
        check_plan(plan, rig)
    except PipelineError as exc:
        raise fail(exc) from exc
    trig = TriggerSettings(trigger_fps, trigger_width_us) if trigger_fps > 0 else None
    board = Board.for_config(cfg, SimOptions(speed=sim_speed), port, usb)
    try:
        wm, _rail = board.open()
        assert board.link is not None and board.link.info is not None
        info = board.link.info
        if home:
            wm.configure()
            wm.arm()
            wm.home()
        rep = wm.run(plan, trigger=trig)
    except (DriverError, PipelineError) as exc:
        raise fail(exc, 1) from exc
    finally:
        board.close()
    out = {
        "port": info.port,
        "firmware": info.firmware,
        "executed_steps": rep.executed_steps,
        "planned_steps": plan.total_steps,
        "final_position_steps": rep.final_position_steps,
        "start_us": rep.start_us,
        "last_step_us": rep.last_step_us,
        "trigger_pulses": rep.trigger_pulses,
        "trigger": None if rep.trigger is None else rep.trigger.__dict__,
    }
    if as_json:
        typer.echo(json.dumps(out))
    else:
        typer.echo(
            f"ran {rep.executed_steps}/{plan.total_steps} steps on {info.port} (firmware {info.firmware}); "
            f"last step at {(rep.last_step_us - rep.start_us) / 1e6:.6f} s; trigger pulses {rep.trigger_pulses}"
        )


@wm_app.command("transfer")
def transfer_cmd(
    freq: float = typer.Option(None, "--freq", help="Run frequency, Hz (with --stroke and --measured-height)."),
    stroke: float = typer.Option(None, "--stroke", help="Plunger stroke of the run (2 amp), mm."),
    measured_height: float = typer.Option(None, "--measured-height", help="Wave height measured in the run, mm."),
    depth: float = typer.Option(None, "--depth", help="Water depth, mm (default: the rig's depth_mm)."),
    config: Path = typer.Option(None, "--config", help="Rig TOML ([wavemaker] table)."),
    data: str = typer.Option(None, "--data-dir", help=DATA_HELP),
    as_json: bool = typer.Option(False, "--json", help="Print the table as JSON."),
) -> None:
    """Show the measured transfer table (H/S), or record a run's measured wave height into it."""
    from tankside.pipeline.errors import PipelineError
    from tankside.pipeline.wavemaker import plunger_transfer as pt
    from tankside.pipeline.wavemaker.request import transfer_path
    from tankside.pipeline.wavemaker.rig import WavemakerRig

    path = transfer_path(data_dir(data))
    given = [v is not None for v in (freq, stroke, measured_height)]
    if any(given) and not all(given):
        raise fail("recording a run needs --freq, --stroke and --measured-height together")
    try:
        table = pt.TransferTable.load(path) if path.exists() else pt.TransferTable()
        if all(given):
            d = depth if depth is not None else WavemakerRig.from_toml(config).depth_mm
            table.update(freq, d, stroke, measured_height)
            table.save(path)
    except PipelineError as exc:
        raise fail(exc) from exc
    if as_json:
        typer.echo(json.dumps({"file": str(path), "points": table.points}))
        return
    typer.echo(f"{path}{'' if path.exists() else ' (default, not saved yet)'}: freq_hz, depth_mm, H/S")
    for f, d, r in table.points:
        typer.echo(f"  {f:g}, {d:g}, {r:.4f}")
