"""``tankside analyze``, ``tankside rao``, ``tankside spectrum`` and ``tankside bench-analysis``.

Every command validates its input before writing; on bad input it exits with status 2 and a
message naming the problem, and leaves no output file behind (products are written atomically).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import typer
from tankside.pipeline.errors import PipelineError
from tankside.sessions.errors import SessionsError

from ..values import parse_window
from .common import fail


def _parse_window(text: str | None) -> tuple[float, float] | None:
    try:
        return parse_window(text)
    except ValueError as exc:
        raise PipelineErrorText(str(exc)) from None


class PipelineErrorText(PipelineError):
    """A command-line value that could not be parsed."""


def analyze(
    run: Path = typer.Argument(..., help="Reconstructed run (NetCDF, time x row x col)."),
    freq: float = typer.Option(..., "--freq", help="Forcing frequency, Hz."),
    out: Path = typer.Option(..., "--out", help="PRODUCTS.nc to write."),
    still_frames: int = typer.Option(50, "--still-frames", help="Frames of still water at the start."),
    window: str | None = typer.Option(None, "--window", help="Fit window t0:t1 in s (default: see --help)."),
    still_tolerance: float = typer.Option(0.5, "--still-tolerance", help="Max RMS motion of still frames, mm."),
    detrend: str = typer.Option("still", "--detrend", help="still, none, mean or linear (per node)."),
    sigma_t: float = typer.Option(0.0, "--sigma-t", help="Temporal Gaussian sigma, frames (0 = off)."),
    sigma_xy: float = typer.Option(0.0, "--sigma-xy", help="Spatial Gaussian sigma, nodes (0 = off)."),
    flume_length: float | None = typer.Option(None, "--flume-length", help="Wavemaker-to-wall length, mm."),
    depth: float | None = typer.Option(None, "--depth", help="Still-water depth, mm."),
    t_start: float = typer.Option(0.0, "--t-start", help="Time the wavemaker starts, s."),
    superpose: int = typer.Option(1, "--superpose", help="Phase-aligned copies M (eq. 2.39), 1..3."),
    repair_threshold: float | None = typer.Option(
        None, "--repair-threshold", help="3x3 repair of nodes deviating by more than this, mm (eq. 2.41)."
    ),
) -> None:
    """Elevation, amplitude and phase maps of a regular-wave run.

    The fit window defaults to the reflection-free window when --flume-length and --depth are given
    (ROI taken from the node positions), else to the whole record after the still frames.
    """
    from tankside.sessions.products import wave_analysis as core

    try:
        ds = core.analyze_file(
            run,
            freq,
            still_frames=still_frames,
            window=_parse_window(window),
            still_tolerance_mm=still_tolerance,
            detrend=detrend,
            sigma_t=sigma_t,
            sigma_xy=sigma_xy,
            flume_length_mm=flume_length,
            depth_mm=depth,
            t_start_s=t_start,
            superpose=superpose,
            repair_threshold_mm=repair_threshold,
        )
        core.write(ds, out)
    except (PipelineError, SessionsError) as exc:
        raise fail(exc) from exc
    typer.echo(
        f"wrote {out} (window {ds.attrs['window_s']} s, median amplitude "
        f"{float(np.nanmedian(ds['amplitude'].values)):.3f} mm)"
    )


def rao(
    with_run: Path = typer.Argument(..., help="Run with the structure: run NetCDF or its PRODUCTS.nc."),
    without_run: Path = typer.Argument(..., help="Run without the structure, same waveform (either kind)."),
    freq: float = typer.Option(..., "--freq", help="Forcing frequency, Hz."),
    out: Path = typer.Option(..., "--out", help="RAO.nc to write."),
    window: str | None = typer.Option(None, "--window", help="Fit window t0:t1 in s."),
    still_frames: int = typer.Option(50, "--still-frames", help="Frames of still water at the start."),
    png: Path | None = typer.Option(None, "--png", help="Also draw the RAO map to this PNG (or .svg)."),
    outline: str | None = typer.Option(None, "--outline", help="Structure polygon 'x,y;x,y;...' in mm."),
) -> None:
    """Wave-Surface RAO map (thesis eq. 3.2) between two runs of the same waveform."""
    from tankside.sessions.products import wave_analysis as core

    try:
        poly = core.parse_outline(outline)
        ds = core.rao_files(
            with_run, without_run, freq, window=_parse_window(window), still_frames=still_frames, outline=poly
        )
        if png is not None:
            from tankside.sessions.products.figures import rao_figure

            core.check_figure_path(png)
        core.write(ds, out)
        if png is not None:
            rao_figure(ds, png, outline=poly)
    except (PipelineError, SessionsError) as exc:
        raise fail(exc) from exc
    typer.echo(f"wrote {out} (median RAO {float(np.nanmedian(ds['rao'].values)):.3f})")


def spectrum(
    run: Path = typer.Argument(
        ...,
        help="Reconstructed run (NetCDF), or a plain time series (CSV: t_s and one "
        "column ending in _mm or _m, e.g. a probe or buoy record).",
    ),
    node: str | None = typer.Option(None, "--node", help="ROW,COL of a grid node."),
    mean: bool = typer.Option(False, "--mean", help="Spectrum of the field-mean elevation."),
    as_json: bool = typer.Option(False, "--json", help="Print JSON with the parameters and arrays."),
    still_frames: int = typer.Option(50, "--still-frames", help="Frames of still water at the start (runs only)."),
    window: str | None = typer.Option(None, "--window", help="Analysis window t0:t1 in s."),
    segment: float | None = typer.Option(None, "--segment", help="Welch segment length, s."),
    column: str | None = typer.Option(None, "--column", help="CSV value column (when there are several)."),
    g: float = typer.Option(
        9.80665,
        "--g",
        help="Gravity, m/s² (wavelength at Tp, energy flux); stated in the output. Validation data often uses 9.81.",
    ),
    depth: float | None = typer.Option(
        None, "--depth", help="Water depth, mm (finite-depth dispersion; default deep water)."
    ),
    rho: float = typer.Option(1025.0, "--rho", help="Water density for the energy flux, kg/m³."),
) -> None:
    """Welch spectrum of one node, of the field mean, or of a plain time series, with Hm0, Tp, Te and Tm02.

    Also the wavelength at Tp and the energy flux J = ρ g Σ S c_g Δf (W/m), with the g used stated.
    """
    from tankside.pipeline.waves.spectra import check_gravity, gravity_products, series_spectrum
    from tankside.sessions.products import wave_analysis as core

    try:
        check_gravity(g)
        if run.suffix.lower() == ".csv":
            if node is not None or mean:
                raise PipelineErrorText("--node and --mean apply to a reconstructed run, not to a CSV time series")
            from tankside.sessions.products.wave_series import read_series_csv

            t, eta, name = read_series_csv(run, column)
            win = _parse_window(window)
            if win is not None:
                sel = (t >= win[0] - 1e-9) & (t <= win[1] + 1e-9)
                if sel.sum() < 8:
                    raise PipelineErrorText(
                        f"--window {window} s holds {int(sel.sum())} samples of the record "
                        f"{t[0]:g}:{t[-1]:g} s; need ≥ 8"
                    )
                t, eta = t[sel], eta[sel]
            res = {
                "source": str(run),
                "series": name,
                "window_s": [float(t[0]), float(t[-1])],
                **series_spectrum(t, eta, segment, g_m_s2=g, depth_mm=depth, rho_kg_m3=rho),
            }
        else:
            if node is not None and mean:
                raise PipelineErrorText("give either --node ROW,COL or --mean, not both")
            res = core.spectrum_file(
                run, node=node, still_frames=still_frames, window=_parse_window(window), segment_s=segment
            )
            res.update(
                gravity_products(
                    np.asarray(res["frequency_hz"]), np.asarray(res["density_mm2_hz"]), res["tp_s"], g, depth, rho
                )
            )
    except (PipelineError, SessionsError) as exc:
        raise fail(exc) from exc
    if as_json:
        typer.echo(json.dumps(res))
    else:
        typer.echo(
            f"{res['source']} ({res['series']}): Hm0 {res['hm0_mm']:.3f} mm, Tp {res['tp_s']:.3f} s, "
            f"Te {res['te_s']:.3f} s, Tm02 {res['tm02_s']:.3f} s; wavelength at Tp "
            f"{res['wavelength_tp_mm']:.1f} mm ({res['water']}), energy flux {res['energy_flux_w_per_m']:.4g} "
            f"W/m (g {res['g_m_s2']:g} m/s², ρ {res['rho_kg_m3']:g} kg/m³)"
        )


def bench_analysis(
    as_json: bool = typer.Option(False, "--json", help="Print the timings as JSON."),
    repeats: int = typer.Option(5, "--repeats", help="Timed repetitions."),
) -> None:
    """Time `analyze` (read, elevation, harmonic fit, atomic write) on a 5 s, 100 fps, 27x50 run."""
    from tankside.sessions.products import wave_analysis as core

    res = core.bench(repeats=max(1, repeats))
    if as_json:
        typer.echo(json.dumps(res))
    else:
        typer.echo(
            f"analysis of a {res['frames']}-frame {res['grid']} run: best {res['best_s']:.3f} s, "
            f"median {res['median_s']:.3f} s over {res['repeats']} runs (target < 1 s)"
        )


def register(app: typer.Typer) -> None:
    """Add the analysis commands to the ``tankside`` app."""
    app.command("analyze")(analyze)
    app.command("rao")(rao)
    app.command("spectrum")(spectrum)
    app.command("bench-analysis")(bench_analysis)
