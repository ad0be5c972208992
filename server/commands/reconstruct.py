"""``tankside reconstruct``: frame folders (or videos) of two cameras → run NetCDF of 3D grid points."""

from __future__ import annotations

import sys
from pathlib import Path

import typer
from tankside.sessions.products.nc_lock import NC_LOCK

from ...pipeline.errors import PipelineError
from ...sessions.errors import SessionsError
from .common import fail


def register(app: typer.Typer) -> None:
    app.command("reconstruct")(reconstruct)


def reconstruct(
    left: Path = typer.Option(..., "--left", help="Folder of left-camera frames (PNG/TIFF, name order) or a video."),
    right: Path = typer.Option(..., "--right", help="Folder of right-camera frames or a video."),
    calibration: Path = typer.Option(
        ..., "--calibration", help="Calibration file: Tankside JSON, OpenCV YAML/XML or DLT CSV."
    ),
    grid: str = typer.Option(..., "--grid", help="Projected grid as ROWSxCOLS, e.g. 27x50 (rows != cols)."),
    out: Path = typer.Option(..., "--out", help="Output NetCDF4 file (written atomically)."),
    fps: float = typer.Option(100.0, "--fps", help="Frame rate in Hz (sets the time coordinate)."),
    pixel_origin: str = typer.Option(
        "opencv", "--pixel-origin", help="DLT CSV pixel convention: opencv, matlab or bottom-left."
    ),
    image_height: int = typer.Option(0, "--image-height", help="Image height in px (for --pixel-origin bottom-left)."),
    partial_grid: bool = typer.Option(
        False, "--partial-grid", help="Accept a first frame that does not show the whole grid."
    ),
    max_residual: float = typer.Option(
        1.0, "--max-residual-px", help="Reject points whose reprojection residual exceeds this (px)."
    ),
    no_tracking: bool = typer.Option(False, "--no-tracking", help="Detect dots in the whole frame every frame."),
) -> None:
    """Reconstruct the 3D grid points of every frame pair (raw positions, NaN where not measured)."""
    if fps <= 0:
        raise fail(f"--fps {fps} Hz must be > 0")
    if max_residual <= 0:
        raise fail(f"--max-residual-px {max_residual} px must be > 0")
    # Deferred: the command's own imports (numpy, OpenCV, netCDF4, the pipeline) load only once the options are
    # known good; the compiled kernels load on a thread while the first pairs decode (sessions.offline).
    from tankside.pipeline.stereo.reconstruction import ReconstructionConfig
    from tankside.sessions.reconstruct.offline import parse_grid, reconstruct_run

    try:
        rows, cols = parse_grid(grid)
    except ValueError as e:
        raise fail(str(e)) from None
    cfg = ReconstructionConfig(
        rows=rows,
        cols=cols,
        tracking=not no_tracking,
        allow_partial_grid=partial_grid,
        max_reprojection_px=max_residual,
    )
    progress = None
    bar = None
    if sys.stderr.isatty():
        from rich.progress import Progress

        bar = Progress(transient=True)
        task = bar.add_task("reconstructing", total=None)
        bar.start()

        def progress(done: int, total: int) -> None:
            bar.update(task, completed=done, total=total)

    try:
        summary = reconstruct_run(
            left,
            right,
            calibration,
            (rows, cols),
            out,
            fps=fps,
            config=cfg,
            pixel_origin=pixel_origin,
            image_height=image_height or None,
            progress=progress,
        )
    except (PipelineError, SessionsError, OSError) as e:
        raise fail(str(e)) from None
    finally:
        if bar is not None:
            bar.stop()
    typer.echo(
        f"wrote {summary.out}: {summary.frames} frame pairs in {summary.seconds:.2f} s "
        f"({summary.pairs_per_s:.1f} pairs/s), {summary.mean_indexed:.0f} of {rows * cols} nodes measured per frame"
        + (" (partial grid)" if summary.grid_partial else "")
    )


def run_demo(out: str, pairs: int) -> None:
    """Render ``pairs`` frame pairs of the default regular wave, reconstruct them, report accuracy."""
    import cv2
    import numpy as np
    from tankside.sessions.reconstruct.offline import reconstruct_run

    from ...pipeline.calibration.formats import write_json
    from ...pipeline.flume.render import FlumeRenderer
    from ...pipeline.flume.surfaces import RegularWave

    root = Path(out)
    for sub in ("left", "right"):
        (root / sub).mkdir(parents=True, exist_ok=True)
    # Still water first (0.5 s, as in the thesis' runs), then a 1.5 mm, 2 Hz wave front crossing the grid.
    r = FlumeRenderer(surface=RegularWave(start_x_mm=-320.0, start_t_s=0.5), seed=0)
    truth = []
    for i in range(pairs):
        f = r.render(i / 100.0)
        cv2.imwrite(str(root / "left" / f"{i:05d}.png"), f.images[0])
        cv2.imwrite(str(root / "right" / f"{i:05d}.png"), f.images[1])
        truth.append(f.points)
    write_json(r.rig, root / "calibration.json", created={"source": "virtual flume (exact)"})
    summary = reconstruct_run(root / "left", root / "right", root / "calibration.json", (27, 50), root / "run.nc")
    import xarray as xr

    with NC_LOCK, xr.open_dataset(summary.out) as ds:
        z = ds["z"].values
    err = z - np.array(truth)[..., 2]
    typer.echo(
        f"virtual flume: {pairs} pairs of a 1.5 mm, 2 Hz wave rendered to {root}/left and {root}/right\n"
        f"reconstructed to {summary.out} at {summary.pairs_per_s:.1f} pairs/s (PNG decode included); "
        f"Z RMSE against the truth {np.sqrt(np.nanmean(err**2)):.4f} mm\n"
        f"next: tankside analyze {summary.out} --freq 2 --window 1.5:{(pairs - 1) / 100:.2f} "
        f"--out {root / 'products.nc'}"
    )
