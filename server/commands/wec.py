"""``tankside wec track|import|compare|decay|power``: floating-body motion capture and WEC analysis (thesis ch. 4).

Bad input exits with status 2 and a message naming the value, its unit and the limit; nothing is
written then (TRACKS.nc is written atomically).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import typer

from ...pipeline.errors import PipelineError
from ...sessions.errors import SessionsError
from .common import fail, window_option

if TYPE_CHECKING:
    from tankside.pipeline.wec.markers import MarkerTracks

wec_app = typer.Typer(
    help="Floating-body motion capture and WEC analysis (markers, decay, RAO, power).", no_args_is_help=True
)


def register(app: typer.Typer) -> None:
    app.add_typer(wec_app, name="wec")


def _pair(text: str) -> tuple[int, int]:
    try:
        a, b = (int(v) for v in text.split(","))
        return a, b
    except ValueError:
        raise fail(f"--pair {text!r} must read A,B (two marker indices), e.g. 0,1") from None


def _first_match(text: str | None) -> np.ndarray | None:
    if text is None:
        return None
    try:
        vals = [[float(v) for v in item.split(",")] for item in text.split(";") if item.strip()]
        arr = np.asarray(vals, dtype=np.float64)
        if arr.ndim != 2 or arr.shape[1] != 4:
            raise ValueError
    except ValueError:
        raise fail(f"--first-match {text!r} must read 'uL,vL,uR,vR;...' in pixels, one group per marker") from None
    return arr.reshape(-1, 2, 2)


@wec_app.command("track")
def track(
    run_id: str | None = typer.Argument(None, help="Run in the archive (needs the run archive)."),
    left: Path | None = typer.Option(None, "--left", help="Folder of left-camera frames (PNG/TIFF) or a video."),
    right: Path | None = typer.Option(None, "--right", help="Folder of right-camera frames or a video."),
    calibration: Path | None = typer.Option(None, "--calibration", help="Calibration (JSON, OpenCV YAML, DLT CSV)."),
    markers: int | None = typer.Option(None, "--markers", help="Markers expected (else error)."),
    out: Path | None = typer.Option(
        None,
        "--out",
        help="TRACKS.nc to write (atomically). With RUN_ID the default "
        "is the run's own tracks.nc, recorded in its products (the Review page's).",
    ),
    fps: float = typer.Option(100.0, "--fps", help="Frame rate, Hz."),
    first_match: str | None = typer.Option(None, "--first-match", help="First pair by hand: 'uL,vL,uR,vR;...' px."),
    max_residual: float = typer.Option(1.0, "--max-residual-px", help="Refuse points whose residual exceeds this, px."),
    data: Path = typer.Option(Path("data"), "--data", help="Station data folder holding the run archive (RUN_ID)."),
) -> None:
    """Detect, pair and follow sticker markers in both cameras; write their 3D trajectories."""
    from tankside.pipeline.wec.markers import MarkerConfig, track_markers
    from tankside.sessions.reconstruct.frames import PairReader
    from tankside.sessions.wec.tracks_nc import write_tracks

    from ...pipeline.calibration.formats import calibration_hash, read_calibration

    if run_id is not None:
        if left is not None or right is not None or calibration is not None:
            raise fail("give RUN_ID or --left/--right/--calibration, not both")
        try:
            tracks, cal_hash = _track_run(
                run_id, data, markers, fps_opt=None, max_residual=max_residual, init=_first_match(first_match)
            )
            attrs: dict[str, object] = {"calibration_sha256": cal_hash, "run_id": run_id}
            out = write_tracks(out, tracks, attrs) if out is not None else _store_in_run(data, run_id, tracks, attrs)
        except (PipelineError, SessionsError, OSError, KeyError, ValueError) as exc:
            raise fail(f"run {run_id}: {exc}") from None
        typer.echo(
            f"wrote {out}: {len(tracks.t_s)} frames, {len(tracks.names)} markers, "
            f"{100 * tracks.measured.mean():.1f} % measured"
        )
        return
    if left is None or right is None or calibration is None:
        raise fail("give RUN_ID or all of --left DIR --right DIR --calibration FILE")
    if out is None:
        raise fail("--out TRACKS.nc is needed with --left/--right (only a RUN_ID has a place of its own)")
    if fps <= 0:
        raise fail(f"--fps {fps} Hz must be > 0 Hz")
    if max_residual <= 0:
        raise fail(f"--max-residual-px {max_residual} px must be > 0 px")
    init = _first_match(first_match)
    try:
        rig = read_calibration(calibration)
        pairs = ((a, b) for _, a, b in PairReader(left, right))
        tracks = track_markers(
            pairs, rig, MarkerConfig(max_residual_px=max_residual), fps=fps, n_markers=markers, initial_uv=init
        )
        write_tracks(
            out, tracks, {"calibration_sha256": calibration_hash(calibration), "left": str(left), "right": str(right)}
        )
    except (PipelineError, SessionsError, OSError) as exc:
        raise fail(str(exc)) from None
    typer.echo(
        f"wrote {out}: {len(tracks.t_s)} frames, {len(tracks.names)} markers, "
        f"{100 * tracks.measured.mean():.1f} % measured, median residual "
        f"{float(np.nanmedian(tracks.residual_px)):.3f} px"
    )


def _track_run(
    run_id: str, data: Path, markers: int | None, fps_opt: float | None, max_residual: float, init: np.ndarray | None
) -> tuple[MarkerTracks, str]:
    """Track the raw frames of an archived run (raw-mode recordings; frames in journal order)."""
    try:
        from tankside.sessions.archive.index import Archive
        from tankside.sessions.wec.run_tracks import track_run_dir
    except ImportError:
        raise SessionsError(
            "the run archive is not available yet; use --left DIR --right DIR --calibration FILE"
        ) from None
    try:
        rid = int(run_id)
    except ValueError:
        raise SessionsError(f"RUN_ID {run_id!r} must be an integer run id") from None
    if not (data / "tankside.sqlite").is_file():
        raise SessionsError(f"no run archive in {data} (tankside.sqlite missing); give --data or --left/--right")
    arch = Archive(data)
    try:
        d = arch.run_dir(arch.get_run(rid))
    finally:
        arch.close()
    return track_run_dir(d, markers=markers, initial_uv=init, max_residual_px=max_residual, fps=fps_opt)


def _store_in_run(data: Path, run_id: str, tracks: MarkerTracks, attrs: dict[str, object]) -> Path:
    from tankside.sessions.archive.index import Archive
    from tankside.sessions.wec.run_tracks import store_run_tracks

    arch = Archive(data)
    try:
        return store_run_tracks(arch, int(run_id), tracks, attrs)
    finally:
        arch.close()


@wec_app.command("import")
def import_qtm(
    file: Path = typer.Argument(..., help="QTM TSV export (3D markers or 6DOF bodies, any QTM version's layout)."),
    as_json: bool = typer.Option(False, "--json", help="Print kind, rate_hz, frames, t0_s, bodies, markers as JSON."),
) -> None:
    """Read a QTM export as the other commands will and say what it holds (or why it is refused).

    The layout follows the header (NO_OF_BODIES, BODY_NAMES, DATA_INCLUDED) and the column-name row; frames
    QTM could not solve (zeros, Residual -1) and unseen markers (0 0 0) are counted as missing, never used.
    """
    from tankside.sessions.wec.qtm import read_qtm_tsv

    try:
        d = read_qtm_tsv(file)
    except (SessionsError, OSError) as exc:
        raise fail(str(exc)) from None
    info = d.summary()
    if as_json:
        typer.echo(json.dumps(info))
        return
    items = info["bodies"] if d.kind == "6D" else info["markers"]
    assert isinstance(items, list)
    rate = f"{d.frequency_hz:g} Hz" if d.frequency_hz else "external timebase"
    typer.echo(
        f"{file}: QTM {d.kind} export, {len(items)} {'bodies' if d.kind == '6D' else 'markers'}, "
        f"{info['frames']} frames at {rate}, t {info['t0_s']:.4f} to {info['t1_s']:.4f} s"
    )
    for it in items:
        typer.echo(f"  {it['name']}: {it['missing_frames']} frame(s) missing")
    for note in d.notes:
        typer.echo(f"note: {note}")


@wec_app.command("compare")
def compare(
    tracks: Path = typer.Argument(..., help="TRACKS.nc from 'wec track'."),
    reference: Path = typer.Argument(..., help="Reference: QTM 3D TSV export or CSV (t_s + value column)."),
    as_json: bool = typer.Option(False, "--json", help="Print the statistics as JSON."),
    quantity: str = typer.Option(
        "distance",
        "--quantity",
        help="distance (markers --pair), x, y, z of marker A, "
        "or roll, pitch, yaw of the rigid body (deg, against a QTM 6D export).",
    ),
    pair: str = typer.Option("0,1", "--pair", help="Marker indices A,B in both files."),
    column: str | None = typer.Option(None, "--column", help="CSV reference column, or QTM 6D body name."),
    lag: float | None = typer.Option(
        None,
        "--lag",
        help="Known lag, s (default: searched over the whole overlap of the two clocks, with how sure it is).",
    ),
    min_reference: float = typer.Option(
        0.0, "--min-reference", help="Leave |Q| ≤ this out of the percentages (trace units: mm or deg)."
    ),
    remove_offset: bool = typer.Option(
        False,
        "--remove-offset",
        help="Take the mean difference off first (angles: the two systems' body zeros differ).",
    ),
    align: bool = typer.Option(
        False,
        "--align-space",
        help="x/y/z: map the QTM markers into the stereo frame first (rigid fit over all markers, matched by order).",
    ),
    plot: Path | None = typer.Option(None, "--plot", help="Write both traces and their difference (PNG/SVG)."),
    zero: str = typer.Option("first", "--zero", help="Angles of TRACKS.nc: the pose taken as 0 (first, last, mean)."),
) -> None:
    """Stereo trace against a reference (eq. 4.5–4.7): mean and SD of % difference, RMSE, lag.

    x/y/z compare positions as given (both systems in one world frame), or after --align-space.
    roll/pitch/yaw compare the rigid body of all markers (≥ 3) with a QTM 6D export's first body; the
    stereo body's zero is its first frame (--zero), so give --remove-offset unless that is the reference's zero.
    """
    from tankside.sessions.wec.compare import compare_files

    ab = _pair(pair)
    try:
        res, s, q, space = compare_files(
            tracks,
            reference,
            quantity,
            ab,
            column=column,
            lag_s=lag,
            min_reference=min_reference,
            remove_offset=remove_offset,
            align_space=align,
            zero=zero,
        )
        if plot is not None:
            from tankside.sessions.wec.figures import comparison_figure

            comparison_figure(res, plot, s.unit, q.name, s.name)
    except (PipelineError, SessionsError, OSError) as exc:
        raise fail(str(exc)) from None
    d = {**res.as_dict(s.unit), **space}
    if as_json:
        typer.echo(json.dumps(d))
    else:
        typer.echo(
            f"{s.name} vs {q.name}: mean difference {d['mean_percent_difference']:.3f} % "
            f"(SD {d['sd_percent_difference']:.3f} %), RMSE {res.rmse:.4f} {s.unit}, lag {res.lag_s:.4f} s, "
            f"{res.n_samples} samples"
            + (f", offset {res.offset:.4f} {s.unit} removed" if remove_offset else "")
            + (f"; frames aligned to {space['space_rms_mm']:.4f} mm RMS" if align else "")
        )
        if res.lag is not None and res.lag.confidence == "none":
            typer.echo("no lag searched: neither trace moves above its noise, so the clocks are used as given")
        elif res.lag is not None:
            lg = res.lag
            how = f"lag found over {lg.overlap_s:.3g} s of overlap, correlation {lg.correlation:.4f}" + (
                f", next best {lg.runner_up_correlation:.4f} at {lg.runner_up_s:.4f} s"
                if lg.runner_up_s is not None
                else ""
            )
            if lg.confidence == "ambiguous":
                how += (
                    "; ambiguous: equally good at "
                    + ", ".join(f"{c:.3f}" for c in lg.candidates_s)
                    + " s (the trace repeats itself; the one with the most overlap is used, or give --lag)"
                )
            typer.echo(how)
        if res.period_shift:
            typer.echo(f"angles unwrapped; measured moved by {res.period_shift:g} {s.unit} (whole turns)")
        for note in space.get("reference_notes", []):
            typer.echo(f"note: {note}")


@wec_app.command("decay")
def decay(
    traces: list[Path] = typer.Argument(..., help="Free-decay traces: TRACE.csv, TRACKS.nc or QTM TSV (one per test)."),
    inertia: float | None = typer.Option(None, "--inertia", help="Rotational inertia about the pivot, kg·m²."),
    stiffness: float | None = typer.Option(None, "--stiffness", help="Hydrostatic stiffness, N·m/rad."),
    as_json: bool = typer.Option(False, "--json", help="Print the results as JSON."),
    no_pto: Path | None = typer.Option(None, "--no-pto", help="No-PTO test among TRACES (PTO = total − it)."),
    prominence: float | None = typer.Option(
        None,
        "--prominence",
        help="Minimum peak prominence (trace units; default: 5 % of the range, at least 10 × the noise RMS).",
    ),
    start: float | None = typer.Option(
        None,
        "--start",
        help="Analyse from this time on, s (default: the release, found as the start of the largest swing).",
    ),
    max_peaks: int | None = typer.Option(None, "--max-peaks", help="Use only the first N extrema."),
    quantity: str | None = typer.Option(None, "--quantity", help="TRACKS/TSV quantity (pitch, distance, z…)."),
    column: str | None = typer.Option(None, "--column", help="CSV column."),
    plot: Path | None = typer.Option(None, "--plot", help="One trace: write it with the extrema used (PNG/SVG)."),
    zero: str = typer.Option(
        "first",
        "--zero",
        help="Angles of TRACKS.nc: the pose taken as 0 — first or last fully measured frame, or the mean pose.",
    ),
) -> None:
    """Damping ratio (log decrement), damped and natural frequency, critical and PTO damping (Table 4.2).

    A trace that is not a clean free decay is refused with the figures measured (cycles, shrinking swings,
    envelope and damped-sinusoid fit R², one frequency, ζ uncertainty from the noise) instead of numbers.
    """
    from tankside.pipeline.wec.analysis import free_decay, pto_damping
    from tankside.sessions.wec.traces import load_trace

    if no_pto is not None and no_pto not in traces:
        raise fail(f"--no-pto {no_pto} must be one of the traces given")
    if plot is not None and len(traces) != 1:
        raise fail(f"--plot draws one trace; {len(traces)} given")
    try:
        results = {}
        for p in traces:
            tr = load_trace(p, quantity, column=column, zero=zero)
            results[str(p)] = free_decay(
                tr.t_s,
                tr.values,
                min_prominence=prominence,
                start_s=start,
                max_peaks=max_peaks,
                inertia=inertia,
                stiffness=stiffness,
            )
            if plot is not None:
                from tankside.sessions.wec.figures import decay_figure

                decay_figure(tr.t_s, tr.values, results[str(p)], plot, f"{tr.name} ({tr.unit})")
        pto = pto_damping(results, str(no_pto)) if no_pto is not None else {}
    except (PipelineError, SessionsError, OSError) as exc:
        raise fail(str(exc)) from None
    rows = []
    for name, r in results.items():
        d = r.as_dict()
        d.update(pto.get(name, {}))
        rows.append({"trace": name, **d})
    if as_json:
        typer.echo(json.dumps(rows[0] if len(rows) == 1 else {"tests": rows}))
        return
    for d in rows:
        extra = f", critical damping {d['critical_damping']:.4g} N·m·s/rad" if "critical_damping" in d else ""
        if d.get("pto_damping_ratio") is not None:
            extra += f", PTO damping ratio {d['pto_damping_ratio']:.4f}"
        typer.echo(
            f"{d['trace']}: ζ {d['damping_ratio']:.4f}, f_n {d['natural_frequency_hz']:.4f} Hz, "
            f"f_d {d['damped_frequency_hz']:.4f} Hz, {d['peaks_used']} extrema{extra}"
        )
        q = d.get("quality")
        if isinstance(q, dict):
            typer.echo(
                f"  quality: {q['cycles']:g} cycles, envelope fit R² {q['envelope_r2']:.3f}, damped-sinusoid "
                f"R² {q['model_r2']:.3f}, half-periods within {q['half_period_cv']:.1%}, ζ ±"
                f"{q['zeta_uncertainty']:.1%} (1σ), noise RMS {q['noise_rms']:.3g}; start {q['start_s']:.3f} s"
                f"{' (found)' if q['start_auto'] else ''}, prominence {q['prominence']:.4g}"
                f"{' (found)' if q['prominence_auto'] else ''}"
                + (f", {q['dropped_extrema']} extrema below the noise floor left out" if q["dropped_extrema"] else "")
            )


@wec_app.command("power")
def power(
    traces: list[Path] = typer.Argument(
        ...,
        help="TRACE.csv (t_s + an angle _deg/_rad or displacement _mm/_m "
        "column), TRACKS.nc or QTM TSV; several with --sea-state for Tables 4.3/4.4.",
    ),
    damping: float = typer.Option(..., "--damping", help="PTO damping c: N·m·s/rad (angle) or N·s/m (displacement)."),
    stiffness: float = typer.Option(0.0, "--stiffness", help="Stiffness k: N·m/rad or N/m (adds k θ θ̇)."),
    scale: float = typer.Option(10.0, "--scale", help="Froude scale factor λ (10 for a 1:10 model)."),
    window: str | None = typer.Option(None, "--window", help="Mean-power window t0:t1, model-scale s."),
    column: str | None = typer.Option(None, "--column", help="CSV column."),
    quantity: str | None = typer.Option(None, "--quantity", help="TRACKS/TSV quantity (pitch, distance…)."),
    sea_state: list[str] = typer.Option(
        None,
        "--sea-state",
        help="Full-scale HS,TP (m, s) of each trace, in order: tabulates mean and peak full-scale power over Hs × Tp.",
    ),
    plot: Path | None = typer.Option(None, "--plot", help="One trace: write P(t) and its mean (PNG/SVG)."),
    zero: str = typer.Option(
        "first",
        "--zero",
        help="Angles of TRACKS.nc: the pose taken as 0 — first or last fully measured frame, or the mean pose.",
    ),
    as_json: bool = typer.Option(False, "--json", help="Print the results as JSON."),
) -> None:
    """Instantaneous and mean absorbed power P = c θ̇² + k θ θ̇ (eq. 4.11–4.13), model and full scale."""
    from tankside.sessions.wec.power import parse_sea_state, power_grid, power_summary
    from tankside.sessions.wec.traces import load_trace

    win = window_option(window)
    states = sea_state or []
    if states and len(states) != len(traces):
        raise fail(f"--sea-state given {len(states)} time(s) for {len(traces)} trace(s): once per trace")
    if plot is not None and len(traces) != 1:
        raise fail(f"--plot draws one trace; {len(traces)} given")
    try:
        rows = []
        for i, path in enumerate(traces):
            trace = load_trace(path, quantity, column=column, zero=zero)
            d, t_p, p_w = power_summary(trace, damping, stiffness, scale, win)
            if plot is not None:
                from tankside.sessions.wec.figures import power_figure

                power_figure(t_p, p_w, d, plot)
            if states:
                d["hs_full_m"], d["tp_full_s"] = parse_sea_state(states[i])
            rows.append(d)
        tables = {k: power_grid(rows, k) for k in ("mean_power_full_w", "max_power_full_w")} if states else {}
    except (PipelineError, SessionsError, OSError) as exc:
        raise fail(str(exc)) from None
    if as_json:
        typer.echo(json.dumps(rows[0] if len(rows) == 1 and not states else {"tests": rows, **tables}))
        return
    for d in rows:
        where = f" (Hs {d['hs_full_m']:g} m, Tp {d['tp_full_s']:g} s)" if states else ""
        typer.echo(
            f"{d['trace']}{where}: mean power {d['mean_power_w']:.4g} W model, {d['mean_power_full_w']:.4g} W "
            f"full scale (1:{scale:g}); peak {d['max_power_w']:.4g} W model, {d['max_power_full_w']:.4g} W "
            "full scale"
        )
    for key, title in (
        ("mean_power_full_w", "Mean power, full scale (W)"),
        ("max_power_full_w", "Peak instantaneous power, full scale (W)"),
    ):
        if key in tables:
            g = tables[key]
            typer.echo(f"\n{title}\nHs (m) \\ Tp (s)" + "".join(f"{tp:>10g}" for tp in g["tp_full_s"]))
            for hs, cells in zip(g["hs_full_m"], g[key], strict=True):
                typer.echo(f"{hs:<16g}" + "".join(f"{c:>10.2f}" if c is not None else f"{'-':>10}" for c in cells))
