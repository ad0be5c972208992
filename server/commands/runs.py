"""``tankside record``, ``tankside runs list|export`` and ``tankside reprocess``: the run archive from the shell."""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path
from typing import Any

import typer

from .common import fail

runs_app = typer.Typer(help="The run archive: list runs, export them.", no_args_is_help=True)
DATA_HELP = "Data directory (archive database and run files); env TANKSIDE_DATA, default ./data."
DB_HELP = (
    "SQLAlchemy URL of the archive index (PostgreSQL…); env TANKSIDE_DATABASE_URL, default SQLite in the data dir."
)


def register(app: typer.Typer) -> None:
    app.command("record")(record)
    app.add_typer(runs_app, name="runs")
    app.command("reprocess")(reprocess)


def _archive(data: str | None, url: str | None) -> Any:
    from tankside.sessions.archive.index import Archive

    return Archive(
        Path(data or os.environ.get("TANKSIDE_DATA") or "data"), url or os.environ.get("TANKSIDE_DATABASE_URL") or None
    )


def record(
    session: str = typer.Option(..., "--session", help="Session name (created if new)."),
    plan: Path = typer.Option(
        None,
        "--plan",
        help="PLAN.csv from 'tankside wavemaker plan' (none: the "
        "wavemaker stays still, e.g. a free-decay test with --body decay).",
    ),
    duration: str = typer.Option(
        ...,
        "--duration",
        help="Recording duration, s; or 'reflection': stop when the "
        "wall reflection reaches the region of interest (the session's flume length, "
        "region and depth; see --flume-length, --roi, --depth).",
    ),
    flume_length: float = typer.Option(
        None, "--flume-length", help="Store on the session: wavemaker-to-wall length, mm."
    ),
    roi: str = typer.Option(
        None, "--roi", help="Store on the session: measured region along the flume X0:X1, mm from the wavemaker."
    ),
    depth: float = typer.Option(None, "--depth", help="Store on the session: still-water depth, mm."),
    config: Path = typer.Option(
        None,
        "--config",
        help="Rig TOML: the board ([serial] port), limits "
        "([wavemaker]) and cameras this run uses, as the station does (none: the "
        'simulated rig); [[cameras]] with driver = "aravis" record through GenICam '
        "cameras triggered by the board (calibration and [grid] from the file).",
    ),
    sim_speed: float = typer.Option(1.0, "--sim-speed", help="Firmware simulator time scale ([serial] port sim)."),
    mode: str = typer.Option("raw", "--mode", help="raw (every frame) | dots (centroids + decimated raw frames)."),
    fps: float = typer.Option(100.0, "--fps", help="Trigger frame rate, Hz."),
    preroll: float = typer.Option(0.5, "--preroll", help="Still-water pre-roll before the wavemaker starts, s."),
    width: int = typer.Option(320, "--width", help="Simulated camera width, px."),
    height: int = typer.Option(240, "--height", help="Simulated camera height, px."),
    grid: str = typer.Option("9x14", "--grid", help="Simulated projected grid ROWSxCOLS."),
    decimate: int = typer.Option(10, "--decimate", help="Dots mode: keep raw frames every N frames."),
    camera_process: bool = typer.Option(False, "--camera-process", help="Simulated cameras in a child process."),
    cameras: str = typer.Option(
        "flume",
        "--cameras",
        help="flume (virtual flume with a still-water pre-roll) | "
        "drivers (the camera drivers' simulated pair, periodic wave).",
    ),
    prerender: bool = typer.Option(
        None,
        "--prerender/--no-prerender",
        help="Simulated cameras: cache the "
        "still-water pre-roll and one wave period before the run so rendering never "
        "limits the recorder (default: above 640×480 px).",
    ),
    body: str = typer.Option(
        "",
        "--body",
        help="Simulated rig: watch sticker markers on a pitching float instead "
        "of the dot grid: decay (released from 8° after the pre-roll) | regular (pitches "
        "at the plan's wave frequency).",
    ),
    operator: str = typer.Option("", "--operator", help="Operator name stored with the run."),
    data: str = typer.Option(None, "--data-dir", help=DATA_HELP),
    url: str = typer.Option(None, "--database-url", help=DB_HELP),
    as_json: bool = typer.Option(False, "--json", help="Print the run record as one JSON object."),
) -> None:
    """Record one run: presets → arm → trigger + wavemaker on one tick → store, reconstruct, stop."""
    from tankside.sessions.archive.index import run_record
    from tankside.sessions.recording.runner import SimRunRequest, record_run
    from tankside.sessions.recording.sequence import RecordSettings
    from tankside.sessions.recording.sim_rig import SimRigSpec

    from ...drivers.sim_board import SimOptions
    from ...sessions.errors import SessionsError
    from ..config import load_config
    from ..errors import ConfigError
    from ..record_cameras import genicam_source, sim_driver_source
    from ..rig_board import Board, BoardUnavailable

    if cameras not in ("flume", "drivers"):
        raise fail(f"--cameras {cameras!r}: choose flume or drivers")
    try:
        cfg = load_config(config)
    except ConfigError as exc:
        raise fail(str(exc)) from None
    genicam = any(c.driver == "aravis" for c in cfg.cameras)
    if genicam:
        drivers = [c.driver for c in cfg.cameras[:2]]
        if drivers != ["aravis", "aravis"]:
            raise fail(
                f'{config}: a GenICam recording needs the first two [[cameras]] with driver = "aravis" (got {drivers})'
            )
        if cameras != "flume" or body or camera_process or prerender is not None:
            raise fail(
                "--cameras, --body, --camera-process and --prerender are for the simulated cameras; "
                f"{config} names GenICam cameras"
            )
    if not sim_speed > 0:
        raise fail(f"--sim-speed {sim_speed:g} must be > 0")
    try:
        rows, cols = (int(v) for v in grid.lower().split("x"))
    except ValueError:
        raise fail(f"--grid {grid!r}: expected ROWSxCOLS such as 9x14") from None
    if not (16 <= width <= 8192 and 16 <= height <= 8192):
        raise fail(f"--width/--height {width}×{height} px must be within 16-8192 px")
    stop = "reflection" if duration.strip().lower() == "reflection" else "duration"
    try:
        duration_s = 0.0 if stop == "reflection" else float(duration)
    except ValueError:
        raise fail(f"--duration {duration!r}: a number of seconds or 'reflection'") from None
    flume = _flume_fields(flume_length, roi, depth)
    settings = RecordSettings(duration_s=duration_s, fps=fps, preroll_s=preroll, mode=mode, decimate=decimate)
    if body not in ("", "decay", "regular"):
        raise fail(f"--body {body!r}: choose decay or regular (or leave it out for the water surface)")
    if body and mode != "raw":
        raise fail(f"--body {body} needs --mode raw (markers are tracked from raw frames), got --mode {mode}")
    if body and cameras != "flume":
        raise fail(f"--body {body} needs --cameras flume")
    if genicam:  # the real cameras' grid and image size: the rig file's
        rows, cols = cfg.grid.rows, cfg.grid.cols
        width, height = cfg.cameras[0].width_px, cfg.cameras[0].height_px
    spec = SimRigSpec(width=width, height=height, rows=rows, cols=cols, body=body)
    archive = _archive(data, url)
    board = Board.for_config(cfg, SimOptions(speed=sim_speed))
    try:
        if flume:
            archive.get_or_create_session(session, water_depth_mm=50.0)
            archive.update_session(session, **flume)
        req = SimRunRequest(
            session,
            plan,
            settings,
            spec,
            operator=operator,
            camera_process=camera_process,
            stop=stop,
            prerender=prerender,
        )
        source = genicam_source(cfg, board) if genicam else sim_driver_source if cameras == "drivers" else None
        devices = board.run_devices(wavemaker=plan is not None, cameras=source)
        recorders: list[Any] = []
        row = record_run(
            archive,
            req,
            devices,
            on_progress=_progress_printer() if not as_json else None,
            on_recorder=recorders.append,
        )
        rec = run_record(row, session)
        if recorders and recorders[0].camera_stats:  # per camera: delivered, incomplete, dropped, pairs lost
            rec["cameras"] = recorders[0].camera_stats
            rec["pairs_lost"] = recorders[0].pairs_lost
    except (SessionsError, BoardUnavailable) as exc:
        raise fail(str(exc)) from None
    finally:
        board.close()
        archive.close()
    if as_json:
        typer.echo(json.dumps(rec))
    else:
        typer.echo(
            f"run {rec['id']} {rec['state']}: {rec['frames_recorded']} frames, {rec['frames_dropped']} dropped"
            + (f" — {rec['reason']}" if rec["reason"] else "")
        )
    if rec["state"] != "complete":
        raise typer.Exit(1)


def _flume_fields(length_mm: float | None, roi: str | None, depth_mm: float | None) -> dict[str, Any]:
    """Session fields from --flume-length/--roi/--depth (checked; nothing is stored when one is bad)."""
    rig: dict[str, Any] = {}
    out: dict[str, Any] = {}
    if length_mm is not None:
        if not 0 < length_mm <= 1e6:
            raise fail(f"--flume-length {length_mm:g} mm must be in (0, 1000000] mm")
        rig["flume_length_mm"] = float(length_mm)
    if roi is not None:
        try:
            x0, x1 = (float(v) for v in roi.split(":"))
        except ValueError:
            raise fail(f"--roi {roi!r}: expected X0:X1 in mm, such as 1500:2500") from None
        if not 0 <= x0 < x1:
            raise fail(f"--roi {roi!r}: need 0 <= X0 < X1 mm")
        rig["roi_x_mm"] = [x0, x1]
    if depth_mm is not None:
        if not 0 < depth_mm <= 10_000:
            raise fail(f"--depth {depth_mm:g} mm must be in (0, 10000] mm")
        out["water_depth_mm"] = float(depth_mm)
    if rig:
        out["rig_config"] = rig
    return out


def _progress_printer() -> Any:
    if not sys.stderr.isatty():
        return None

    def show(ev: dict[str, Any]) -> None:
        sys.stderr.write(f"\r{ev['frames_recorded']}/{ev['frames_planned']} frames, {ev['frames_dropped']} dropped")
        sys.stderr.flush()

    return show


@runs_app.command("list")
def list_runs(
    session: str = typer.Option(None, "--session", help="Only this session."),
    state: str = typer.Option(None, "--state", help="Only runs in this state."),
    data: str = typer.Option(None, "--data-dir", help=DATA_HELP),
    url: str = typer.Option(None, "--database-url", help=DB_HELP),
    as_json: bool = typer.Option(False, "--json", help="Print a JSON list."),
) -> None:
    """List runs: id, session, state, frames recorded/dropped, times, products."""
    from tankside.sessions.archive.index import run_record

    archive = _archive(data, url)
    try:
        recs = [run_record(r, s) for r, s in archive.runs(session, state)]
    finally:
        archive.close()
    if as_json:
        typer.echo(json.dumps(recs))
        return
    for r in recs:
        typer.echo(
            f"{r['id']:>5} {r['session']:<20} {r['state']:<12} {r['frames_recorded']:>7} frames "
            f"{r['frames_dropped']:>5} dropped  {r['started'] or '-'}  {', '.join(r['products'])}"
        )


@runs_app.command("bench-record")
def bench_record(
    width: int = typer.Option(2048, "--width", help="Camera width, px."),
    height: int = typer.Option(1536, "--height", help="Camera height, px."),
    fps: float = typer.Option(100.0, "--fps", help="Trigger rate of the paced run, Hz."),
    duration: float = typer.Option(10.0, "--duration", help="Paced run duration, s."),
    mode: str = typer.Option("raw", "--mode", help="raw | dots"),
    writers: int = typer.Option(2, "--writers", min=1, help="Store writer threads."),
    preroll: float = typer.Option(0.5, "--preroll", min=0.0, help="Still-water pre-roll of the paced run, s."),
    burst: float = typer.Option(5.0, "--burst", min=0.5, help="Unpaced capacity measurement, s."),
    recon_threads: int = typer.Option(
        None,
        "--recon-threads",
        min=1,
        help="Live reconstruction's detection threads (default: the reconstruction config's).",
    ),
    data: str = typer.Option(None, "--data-dir", help=DATA_HELP),
    write_limit: bool = typer.Option(False, "--write-limit", help="Store the measured rate; the recorder enforces it."),
) -> None:
    """Measure the sustainable recording rate and memory on this station (prints JSON)."""
    from tankside.sessions.bench.record import run_record_bench

    d = Path(data or os.environ.get("TANKSIDE_DATA") or "data")
    d.mkdir(parents=True, exist_ok=True)
    out = run_record_bench(
        width,
        height,
        fps,
        duration,
        mode,
        burst_s=burst,
        writers=writers,
        data_dir=d,
        write_limit=write_limit,
        preroll_s=preroll,
        recon_threads=recon_threads,
    )
    typer.echo(json.dumps(out))


@runs_app.command("export")
def export_run(
    run_id: int = typer.Argument(..., help="Run id (see 'tankside runs list')."),
    fmt: str = typer.Option(..., "--format", help="netcdf | csv | png | rrd"),
    out: Path = typer.Option(..., "--out", help="Output file (written atomically)."),
    data: str = typer.Option(None, "--data-dir", help=DATA_HELP),
    url: str = typer.Option(None, "--database-url", help=DB_HELP),
) -> None:
    """Export a run as NetCDF, CSV, PNG or a Rerun .rrd recording."""
    from tankside.sessions.archive.export import export

    from ...sessions.errors import SessionsError

    archive = _archive(data, url)
    try:
        path = export(archive, run_id, fmt, out)
    except SessionsError as exc:
        raise fail(str(exc)) from None
    finally:
        archive.close()
    typer.echo(str(path))


def reprocess(
    session: str = typer.Option(..., "--session", help="Session whose runs are re-processed."),
    scheduler: str = typer.Option(
        None, "--scheduler", help="Dask scheduler address, e.g. tcp://HOST:8786 (default: a local cluster)."
    ),
    workers: int = typer.Option(2, "--workers", min=1, help="Local cluster worker processes."),
    force: bool = typer.Option(False, "--force", help="Redo runs whose products are current."),
    connect_timeout: float = typer.Option(10.0, "--connect-timeout", help="Seconds to reach --scheduler."),
    data: str = typer.Option(None, "--data-dir", help=DATA_HELP),
    url: str = typer.Option(None, "--database-url", help=DB_HELP),
    as_json: bool = typer.Option(False, "--json", help="Print a JSON summary."),
) -> None:
    """Re-run reconstruction over a session's runs with Dask (idempotent, resumable)."""
    import time

    from tankside.sessions.reconstruct.reprocess import reprocess_session

    from ...sessions.errors import SessionsError

    archive = _archive(data, url)
    bar = None
    if sys.stderr.isatty() and not as_json:
        from rich.progress import Progress

        bar = Progress(transient=True)
        task = bar.add_task("reprocessing", total=None)
        bar.start()
    t0 = time.perf_counter()
    try:

        def progress(done: int, total: int, res: dict[str, Any]) -> None:
            if bar is not None:
                bar.update(task, completed=done, total=total)

        results = reprocess_session(archive, session, scheduler, workers, force, progress, connect_timeout)
    except (SessionsError, OSError) as exc:
        raise fail(str(exc)) from None
    finally:
        if bar is not None:
            bar.stop()
        archive.close()
    summary = {
        "session": session,
        "runs": len(results),
        "processed": sum(not r["skipped"] for r in results),
        "skipped": sum(r["skipped"] for r in results),
        "seconds": time.perf_counter() - t0,
        "workers": workers if scheduler is None else None,
        "scheduler": scheduler,
    }
    typer.echo(
        json.dumps(summary)
        if as_json
        else f"{summary['processed']} runs processed, {summary['skipped']} already current ({summary['seconds']:.1f} s)"
    )
