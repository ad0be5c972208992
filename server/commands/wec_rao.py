"""``tankside wec rao``: regular-wave response (RAO, eq. 4.10) over a frequency sweep and damping configurations.

Hangs on the ``wec`` group of :mod:`.wec`.  Tests come from files (MOTION with its --probe, in order) or from
recorded runs (--run, each with its tracks.nc, probes and plan frequency).  Bad input exits with status 2.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING

import typer

from ...pipeline.errors import PipelineError
from ...sessions.errors import SessionsError
from .common import fail, window_option
from .wec import wec_app

if TYPE_CHECKING:
    from tankside.sessions.wec.rao import RaoTest


def register(app: typer.Typer) -> None:
    """The command is added to the ``wec`` group (registered by :mod:`.wec`)."""
    wec_app.command("rao")(rao)


def rao(
    motions: list[Path] = typer.Argument(None, help="Motion traces: TRACKS.nc, TRACE.csv or QTM TSV (one per test)."),
    probe: list[Path] = typer.Option(
        None, "--probe", help="Incoming-wave probe CSV (t_s + a _mm column), one per MOTION, in order."
    ),
    run: list[int] = typer.Option(None, "--run", help="Recorded run id (its tracks.nc, front probe, plan frequency)."),
    freq: list[float] = typer.Option(
        None, "--freq", help="Wave frequency per test, Hz (default: the plan's, else the probe's dominant frequency)."
    ),
    config: list[str] = typer.Option(None, "--config", help="Damping configuration per test (e.g. '6 holes')."),
    quantity: str | None = typer.Option(None, "--quantity", help="Motion quantity of TRACKS/TSV (pitch, distance…)."),
    column: str | None = typer.Option(None, "--column", help="Motion CSV column."),
    probe_column: str | None = typer.Option(None, "--probe-column", help="Probe CSV column, or the run's probe name."),
    window: str | None = typer.Option(None, "--window", help="Fit window t0:t1, s (default: the whole record)."),
    scale: float = typer.Option(10.0, "--scale", help="Froude scale factor λ for the full-scale columns."),
    data: Path = typer.Option(Path("data"), "--data", help="Station data folder holding the run archive (--run)."),
    plot: Path | None = typer.Option(None, "--plot", help="Write RAO curves, model and full scale (PNG/SVG)."),
    zero: str = typer.Option("first", "--zero", help="Angles of TRACKS.nc: the pose taken as 0 (first, last, mean)."),
    as_json: bool = typer.Option(False, "--json", help="Print the table as JSON."),
) -> None:
    """Motion amplitude (harmonic fit) over incoming wave amplitude, per test; one curve per configuration."""
    from tankside.sessions.wec.rao import RaoTest, rao_table
    from tankside.sessions.wec.traces import load_trace

    motions, probe, run, freq, config = motions or [], probe or [], run or [], freq or [], config or []
    n = len(motions) + len(run)
    if n == 0:
        raise fail("give MOTION files with --probe, or --run RUN_ID (one per test)")
    if len(probe) != len(motions):
        raise fail(f"{len(motions)} MOTION file(s) need as many --probe files, got {len(probe)}")
    for name, vals in (("--freq", freq), ("--config", config)):
        if vals and len(vals) != n:
            raise fail(f"{name} given {len(vals)} time(s) for {n} test(s): give it once per test or not at all")
    if any(not (f > 0) for f in freq):
        raise fail(f"--freq {min(freq)} Hz must be > 0 Hz")
    win = window_option(window)
    tests: list[RaoTest] = []
    try:
        for i, (m, p) in enumerate(zip(motions, probe, strict=True)):
            tests.append(
                RaoTest(
                    name=str(m),
                    motion=load_trace(m, quantity, column=column, zero=zero),
                    probe=load_trace(p, column=probe_column),
                    freq_hz=freq[i] if freq else None,
                    config=config[i] if config else "",
                    freq_from="given",
                )
            )
        if run:
            tests += _run_tests(run, data, quantity, probe_column, config[len(motions) :] if config else None, zero)
            if freq:
                for t, f in zip(tests[len(motions) :], freq[len(motions) :], strict=True):
                    t.freq_hz, t.freq_from = f, "given"
        rows = rao_table(tests, win, scale)
        if plot is not None:
            from tankside.sessions.wec.figures import rao_curves

            rao_curves(rows, plot)
    except (PipelineError, SessionsError, OSError) as exc:
        raise fail(str(exc)) from None
    if as_json:
        typer.echo(json.dumps({"tests": rows}))
        return
    typer.echo(f"{'config':<14}{'f (Hz)':>9}{'motion':>11}{'wave (mm)':>11}{'RAO':>12}   full scale 1:{scale:g}")
    for r in rows:
        fs = r["full_scale"]
        typer.echo(
            f"{r['config'] or '-':<14}{r['freq_hz']:>9.4f}{r['motion_amplitude']:>9.4g} {r['motion_unit']:<2}"
            f"{r['wave_amplitude_mm']:>10.4g}{r['rao']:>9.4g} {r['rao_unit']}   T {fs['period_s']:.3g} s, "
            f"RAO {fs['rao']:.4g} {fs['rao_unit']}  ({r['test']})"
        )


def _run_tests(
    ids: list[int], data: Path, quantity: str | None, probe: str | None, configs: list[str] | None, zero: str = "first"
) -> list[RaoTest]:
    from tankside.sessions.archive.index import Archive
    from tankside.sessions.wec.rao import run_test

    if not (data / "tankside.sqlite").is_file():
        raise SessionsError(f"no run archive in {data} (tankside.sqlite missing); give --data")
    arch = Archive(data)
    try:
        out = []
        for i, rid in enumerate(ids):
            row = arch.get_run(rid)
            label = configs[i] if configs else (json.dumps(row.factors, sort_keys=True) if row.factors else "")
            out.append(run_test(arch.run_dir(row), quantity, probe, name=f"run {rid}", config=label, zero=zero))
        return out
    finally:
        arch.close()
