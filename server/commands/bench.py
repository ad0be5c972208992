"""``tankside bench``: benchmarks run and reported (speed goals live here, not in timed tests)."""

from __future__ import annotations

import json
from pathlib import Path

import typer

bench_app = typer.Typer(help="Benchmarks on the virtual flume.", no_args_is_help=True)


def register(app: typer.Typer) -> None:
    app.add_typer(bench_app, name="bench")


@bench_app.command("reconstruct")
def bench_reconstruct(
    pairs: int = typer.Option(100, "--pairs", min=2, help="Frame pairs rendered and kept in memory."),
    baseline_pairs: int = typer.Option(20, "--baseline-pairs", min=1, help="Pairs for the HoughCircles baseline."),
    png_pairs: int = typer.Option(0, "--png-pairs", min=0, help="Also time PNG decode vs reconstruct on N pairs."),
    live_fps: float = typer.Option(
        0.0,
        "--live-fps",
        min=0,
        max=1000,
        help="Also pace the pairs at this rate (Hz) as a dots-mode recording "
        "does and report the cores used (the thesis' rate: 125); 0 = off.",
    ),
    live_s: float = typer.Option(10.0, "--live-s", min=0.1, help="Seconds of the paced live run."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object."),
) -> None:
    """Reconstruction speed and accuracy against the ground truth, with the Hough baseline side by side."""
    from tankside.sessions.bench.reconstruct import run_benchmark

    r = run_benchmark(pairs=pairs, baseline_pairs=baseline_pairs, png_pairs=png_pairs, live_fps=live_fps, live_s=live_s)
    if as_json:
        typer.echo(json.dumps(r))
        return
    st = r["stage_ms"]
    assert isinstance(st, dict)
    lines = [
        f"frames: {r['pairs']} pairs {r['image_size'][0]}x{r['image_size'][1]} px, grid {r['grid']}",
        f"tankside : {r['pairs_per_s']:.1f} pairs/s steady state, {r['cpu_ms_per_pair']:.2f} ms CPU per pair "
        f"(all {r['threads']} threads; detect {st['detect']:.2f} ms, index {st['index']:.2f} ms, "
        f"triangulate {st['triangulate']:.2f} ms per pair; "
        f"first pair with grid acquisition {r['first_pair_s'] * 1000:.0f} ms)",
        f"           Z RMSE {r['z_rmse_mm']:.4f} mm, XY RMSE {r['xy_rmse_mm']:.4f} mm, "
        f"max |dZ| {r['max_abs_z_mm']:.3f} mm, "
        f"coverage {100 * r['coverage']:.2f} %, wrong index {r['wrong_index']}, spurious {r['spurious']}",
        f"baseline : {r['baseline_pairs_per_s']:.1f} pairs/s (HoughCircles, {r['baseline_pairs']} pairs, "
        f"{r['baseline_cpu_ms_per_pair']:.1f} ms CPU per pair; tankside {r['speedup_over_baseline']:.1f}x), "
        f"Z RMSE {r['baseline_z_rmse_mm']:.4f} mm, XY RMSE {r['baseline_xy_rmse_mm']:.4f} mm, "
        f"coverage {100 * r['baseline_coverage']:.2f} %",
        f"memory   : peak RSS {r['peak_rss_mb']:.0f} MB "
        f"({r['frames_in_memory_mb']:.0f} MB of it the frames held in memory)",
    ]
    if "live_fps" in r:
        lines.append(
            f"live     : {r['live_fps']:g} pairs/s paced for {r['live_wall_s']:.1f} s: {r['live_cores']:.2f} of "
            f"{r['cpus']} cores, {r['live_cpu_ms_per_pair']:.2f} ms CPU per pair, {r['live_dropped']} dropped, "
            f"max lag {r['live_max_lag_ms']:.0f} ms"
        )
    lines.append(f"load     : {r['load_avg_before']} before, {r['load_avg_after']} after (1/5/15 min)")
    if "png_pairs" in r:
        lines.append(
            f"PNG      : decode only {r['png_decode_s']:.2f} s, reconstruct {r['png_reconstruct_s']:.2f} s "
            f"for {r['png_pairs']} pairs (ratio {r['png_reconstruct_over_decode']:.2f})"
        )
    typer.echo("\n".join(lines))


@bench_app.command("soak")
def bench_soak(
    runs: int = typer.Option(20, "--runs", min=0, help="Wave recordings started one after another."),
    plan: str = typer.Option(
        "regular", "--plan", help="regular (2 Hz, 3 mm, 16 cycles) | jonswap (60 s) | none (still water, --still-s)."
    ),
    still_s: float = typer.Option(60.0, "--still-s", min=0.1, max=3600, help="--plan none: seconds a run records."),
    mode: str = typer.Option("raw", "--mode", help="raw (every frame) | dots (centroids + every 10th frame)."),
    width: int = typer.Option(320, "--width", min=16, max=8192, help="Simulated cameras' width, px (rig [sim])."),
    height: int = typer.Option(240, "--height", min=16, max=8192, help="Simulated cameras' height, px."),
    grid: str = typer.Option("9x14", "--grid", help="Simulated projected grid ROWSxCOLS, e.g. 27x50."),
    fps: float = typer.Option(100.0, "--fps", min=1, max=1000, help="Recording frame rate, Hz."),
    probe_routines: int = typer.Option(
        0, "--probe-routines", min=0, help="53-point probe calibrations after the runs."
    ),
    busy: int = typer.Option(2, "--busy", min=0, help="Processes that keep a CPU busy meanwhile."),
    pollers: int = typer.Option(10, "--pollers", min=0, help="Clients polling /api/runs, /api/devices, /api/record."),
    readers: int = typer.Option(
        0,
        "--readers",
        min=0,
        help="Clients reading maps, series and NetCDF exports of the first run while the others record.",
    ),
    browser: bool = typer.Option(
        False, "--browser/--no-browser", help="Headless Chromium with the Record page and the 3D view open throughout."
    ),
    drive: str = typer.Option(
        "api",
        "--drive",
        help="api: runs started through the API; browser: by clicks "
        "in the Record and Probes pages and the header's E-STOP (implies a browser).",
    ),
    estop: bool = typer.Option(True, "--estop/--no-estop", help="Finish with a recording e-stopped 2 s in."),
    prerender: bool = typer.Option(
        True,
        "--prerender/--no-prerender",
        help="Simulated cameras render each run before it starts (they take no CPU while it records, as real cameras).",
    ),
    keep: Path = typer.Option(None, "--keep", help="Keep the station's data directory here."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object."),
) -> None:
    """A real station under load, driven through its API: run outcomes, board faults, 5xx, queue level, e-stop."""
    from ..soak import SoakSettings, run_soak
    from .common import fail

    try:
        settings = SoakSettings(
            runs=runs,
            plan=plan,
            fps=fps,
            probe_routines=probe_routines,
            busy=busy,
            pollers=pollers,
            readers=readers,
            browser=browser,
            drive=drive,
            estop=estop,
            keep=keep,
            prerender=prerender,
            mode=mode,
            width=width,
            height=height,
            grid=grid,
            still_s=still_s,
        )
        r = run_soak(settings)
    except ValueError as exc:  # settings the soak cannot run: named, nothing started
        raise fail(str(exc)) from None
    if as_json:
        typer.echo(json.dumps(r))
        return
    typer.echo(
        f"{r['complete']}/{r['runs']} runs complete, {r['plan_played']} played their whole plan "
        f"({r['plan_s']:.1f} s plans), faults {r['faults']}, "
        f"5xx {r['http_5xx']}, station alive {r['station_alive']}, worst queue {r['worst_queue_s']} s, "
        f"e-stop {r['estop']}, probes {r['probe_routines']}"
    )


@bench_app.command("markers")
def bench_markers(
    pairs: int = typer.Option(100, "--pairs", min=3, help="Frame pairs of the float rendered and kept in memory."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object."),
) -> None:
    """Marker-tracking speed and accuracy on the full rig (a float with four markers in free decay)."""
    from tankside.sessions.bench.markers import run_marker_benchmark

    r = run_marker_benchmark(pairs=pairs)
    if as_json:
        typer.echo(json.dumps(r))
        return
    typer.echo(
        f"frames: {r['pairs']} pairs {r['image_size'][0]}x{r['image_size'][1]} px, {r['markers']} markers\n"
        f"speed : {r['pairs_per_s']:.1f} pairs/s steady state ({r['cpu_ms_per_pair']:.2f} ms CPU per pair); "
        f"first pair (full-frame search, epipolar match) {r['first_pair_ms']:.0f} ms\n"
        f"accuracy: 3D RMSE {r['rmse_mm'] * 1000:.1f} µm, max {r['max_error_mm'] * 1000:.1f} µm, "
        f"{r['measured_percent']:.1f} % measured, {r['swaps']} identity swaps, pitch RMSE "
        f"{r['pitch_rmse_deg']:.4f}°"
    )
