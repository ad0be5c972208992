"""``tankside calibrate``: DLT from control points or a two-level plate, checkerboard stereo, conversions."""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import typer

if TYPE_CHECKING:
    from tankside.pipeline.calibration.dlt import DLTResult
    from tankside.pipeline.stereo.camera import StereoRig

from ...pipeline.errors import PipelineError
from ...sessions.errors import SessionsError
from .common import fail

cal_app = typer.Typer(help="Camera calibration: DLT, plates, checkerboards, file conversion.", no_args_is_help=True)

OUT_HELP = "Output calibration file(s); the format follows the suffix: .json, .yml/.yaml/.xml, .csv (DLT)."


def register(app: typer.Typer) -> None:
    app.add_typer(cal_app, name="calibrate")


def _write_all(rig: StereoRig, outs: list[Path], created: dict[str, object]) -> None:
    """Every output or none (:func:`~tankside.pipeline.calibration.formats.write_calibrations`)."""
    from ...pipeline.calibration.formats import write_calibrations

    for out in write_calibrations(rig, outs, created):
        typer.echo(f"wrote {out}")


def _report_dlt(results: list[DLTResult], as_json: bool) -> None:
    if as_json:
        doc = [
            {
                "camera": i,
                "rms_px": r.rms_px,
                "residuals_px": r.residuals_px.tolist(),
                "leave_one_out_px": [None if not np.isfinite(v) else v for v in r.loo_px],
                "K": r.K.tolist(),
                "R": r.R.tolist(),
                "t_mm": r.t.tolist(),
            }
            for i, r in enumerate(results)
        ]
        typer.echo(json.dumps(doc))
        return
    for i, r in enumerate(results):
        loo = r.loo_px[np.isfinite(r.loo_px)]
        typer.echo(
            f"camera {i}: RMS reprojection {r.rms_px:.4f} px, worst point {r.residuals_px.max():.4f} px "
            f"(#{int(np.argmax(r.residuals_px))}), leave-one-out RMS "
            f"{np.sqrt(np.mean(loo**2)) if len(loo) else float('nan'):.4f} px, focal {r.K[0, 0]:.1f} px"
        )


@cal_app.command("dlt")
def dlt(
    points: Path = typer.Option(..., "--points", help="CSV: X,Y,Z (mm) then u,v (px) for each camera; '#' comments."),
    out: list[Path] = typer.Option(..., "--out", help=OUT_HELP),
    no_refine: bool = typer.Option(False, "--no-refine", help="Linear DLT only (no Levenberg-Marquardt)."),
    as_json: bool = typer.Option(False, "--json", help="Print residuals and decomposition as JSON."),
) -> None:
    """DLT calibration of every camera from ≥ 6 non-coplanar control points (thesis eq. 2.8–2.11)."""
    from tankside.pipeline.stereo.camera import Camera, StereoRig

    from ...pipeline.calibration.dlt import dlt_calibrate

    try:
        table = np.genfromtxt(points, delimiter=",", comments="#", dtype=np.float64)
    except (OSError, ValueError) as e:
        raise fail(f"{points}: cannot read control points ({e})") from None
    table = np.atleast_2d(table)
    if np.isnan(table[0]).all():
        table = table[1:]  # header line
    if table.shape[1] < 5 or (table.shape[1] - 3) % 2:
        raise fail(f"{points}: {table.shape[1]} columns; expected X,Y,Z then u,v per camera")
    X = table[:, :3]
    try:
        results = []
        for k in range((table.shape[1] - 3) // 2):
            uv = table[:, 3 + 2 * k : 5 + 2 * k]
            ok = np.all(np.isfinite(uv), axis=1)
            results.append(dlt_calibrate(X[ok], uv[ok], refine=not no_refine))
        rig = StereoRig([Camera(P=r.P, name=f"cam{i}") for i, r in enumerate(results)])
        _report_dlt(results, as_json)
        _write_all(rig, out, {"method": "DLT", "points": str(points), "rms_px": [r.rms_px for r in results]})
    except PipelineError as e:
        raise fail(str(e)) from None


@cal_app.command("plate")
def plate(
    images: list[Path] = typer.Option(..., "--image", help="One image of the plate per camera (camera order)."),
    grid: str = typer.Option(..., "--plate", help="Plate dots as ROWSxCOLS (rows != cols)."),
    pitch: float = typer.Option(..., "--pitch", help="Dot pitch in mm."),
    step: float = typer.Option(2.0, "--step", help="Level step in mm (odd rows lie this far below even rows)."),
    out: list[Path] = typer.Option(..., "--out", help=OUT_HELP),
    as_json: bool = typer.Option(False, "--json", help="Print residuals and decomposition as JSON."),
) -> None:
    """DLT calibration from one image per camera of a two-level dot plate (thesis §2.5.1)."""
    from tankside.pipeline.stereo.camera import Camera, StereoRig
    from tankside.sessions.reconstruct.frames import read_image
    from tankside.sessions.reconstruct.offline import parse_grid

    from ...pipeline.calibration.dlt import dlt_calibrate
    from ...pipeline.calibration.targets import detect_plate, two_level_plate

    try:
        rows, cols = parse_grid(grid)
    except ValueError as e:
        raise fail(str(e)) from None
    try:
        X = two_level_plate(rows, cols, pitch, step).reshape(-1, 3)
        results = []
        for img_path in images:
            uv = detect_plate(read_image(img_path), rows, cols).reshape(-1, 2)
            ok = np.all(np.isfinite(uv), axis=1)
            results.append(dlt_calibrate(X[ok], uv[ok]))
        rig = StereoRig([Camera(P=r.P, name=f"cam{i}") for i, r in enumerate(results)])
        _report_dlt(results, as_json)
        _write_all(rig, out, {"method": "DLT, two-level plate", "plate": grid, "pitch_mm": pitch, "step_mm": step})
    except (PipelineError, SessionsError) as e:
        raise fail(str(e)) from None


@cal_app.command("stereo")
def stereo(
    left: str = typer.Option(
        ...,
        "--left",
        help="Left checkerboard images: a folder (every OpenCV-readable image, "
        "PNG/TIFF/JPEG/BMP…, in name order) or a quoted pattern such as 'data/left*.jpg'.",
    ),
    right: str = typer.Option(..., "--right", help="Right checkerboard images (same poses, same order)."),
    board: str = typer.Option(..., "--board", help="Inner corners as COLSxROWS, e.g. 9x6."),
    square: float = typer.Option(..., "--square", help="Square size in mm."),
    max_pair_error: float = typer.Option(0.06, "--max-pair-error-px", help="Drop pairs above this RMS error (px)."),
    world_pair: int = typer.Option(
        -1, "--world-pair", help="Pair whose board defines the world frame (-1: left camera)."
    ),
    out: list[Path] = typer.Option(..., "--out", help=OUT_HELP),
    keep_all: bool = typer.Option(
        False,
        "--keep-all",
        help="Use every pair with corners, even above --max-pair-error-px (they are listed as warnings).",
    ),
) -> None:
    """Checkerboard stereo calibration with OpenCV, rejecting bad pairs (thesis §2.4.1).

    Pairs above --max-pair-error-px are dropped with a warning naming them (and the rig recalibrated); when
    fewer than 3 would remain the calibration is refused. Nothing is written unless every --out can be.
    """
    from tankside.sessions.reconstruct.calib_images import image_pairs
    from tankside.sessions.reconstruct.frames import read_image
    from tankside.sessions.reconstruct.offline import parse_grid

    from ...pipeline.calibration.checkerboard import calibrate_stereo

    try:
        c, r = parse_grid(board)
        lf, rf = image_pairs(left, right)
        L = [read_image(p) for p in lf]
        R = [read_image(p) for p in rf]
        res = calibrate_stereo(
            L, R, (c, r), square, max_pair_error, None if world_pair < 0 else world_pair, keep_all=keep_all
        )
    except (ValueError, PipelineError, SessionsError) as e:
        raise fail(str(e)) from None
    for i, err in enumerate(res.pair_errors_px):
        mark = "rejected" if i in res.rejected else ("no corners" if i in res.no_corners else "used")
        if i in res.over_cut:
            mark = "used (above the cut, --keep-all)"
        typer.echo(
            f"pair {i:3d} ({lf[i].name}, {rf[i].name}): {'-' if not np.isfinite(err) else f'{err:.4f} px'} {mark}"
        )
    if res.rejected:
        typer.echo(
            f"warning: dropped {len(res.rejected)} pair(s) above --max-pair-error-px {max_pair_error:g} px: "
            + ", ".join(f"{i} ({lf[i].name}, {e:.3f} px)" for i, e in res.rejected_errors_px.items())
            + f"; recalibrated on {len(res.used)}",
            err=True,
        )
    if res.over_cut:
        typer.echo(
            f"warning: {len(res.over_cut)} pair(s) used above --max-pair-error-px {max_pair_error:g} px "
            "(--keep-all): " + ", ".join(f"{i} ({res.pair_errors_px[i]:.3f} px)" for i in res.over_cut),
            err=True,
        )
    if res.no_corners:
        typer.echo(f"warning: no {board} corners in pair(s) " + ", ".join(str(i) for i in res.no_corners), err=True)
    typer.echo(f"stereo RMS {res.rms_px:.4f} px over {len(res.used)} pairs, baseline {res.baseline_mm:.2f} mm")
    try:
        _write_all(
            res.rig,
            out,
            {
                "method": "checkerboard stereo",
                "board": board,
                "square_mm": square,
                "rms_px": res.rms_px,
                "pairs_used": res.used,
                "pairs_dropped": res.rejected,
                "max_pair_error_px": max_pair_error,
                "keep_all": keep_all,
            },
        )
    except PipelineError as e:
        raise fail(str(e)) from None


@cal_app.command("convert")
def convert(
    src: Path = typer.Argument(..., help="Calibration in any supported format (detected from content)."),
    out: list[Path] = typer.Option(..., "--out", help=OUT_HELP),
    pixel_origin: str = typer.Option("opencv", "--pixel-origin", help="Pixel convention of a DLT CSV input."),
    image_height: int = typer.Option(0, "--image-height", help="Image height in px (bottom-left origin)."),
) -> None:
    """Convert a calibration between DLT CSV, OpenCV YAML/XML and Tankside JSON (every --out or none)."""
    from ...pipeline.calibration.formats import orientation_warnings, read_calibration

    try:
        rig = read_calibration(src, pixel_origin=pixel_origin, image_height=image_height or None)
        for w in orientation_warnings(rig):
            typer.echo(f"warning: {w}", err=True)
        _write_all(rig, out, {"converted_from": str(src), "pixel_origin": pixel_origin})
    except PipelineError as e:
        raise fail(str(e)) from None


@cal_app.command("show")
def show(
    src: Path = typer.Argument(..., help="Calibration file."),
    pixel_origin: str = typer.Option(
        "opencv",
        "--pixel-origin",
        help="Pixel convention of a DLT CSV input: opencv "
        "(top-left 0,0), matlab (top-left 1,1: DLTdv8), bottom-left (DLTdv1–7, Argus).",
    ),
    image_height: int = typer.Option(0, "--image-height", help="Image height in px (bottom-left origin)."),
) -> None:
    """Print each camera's centre, focal length and orientation (warning when a camera looks away from the
    world origin: a DLT file read with the wrong pixel origin)."""
    from ...pipeline.calibration.formats import detect_format, orientation_warnings, read_calibration

    try:
        rig = read_calibration(src, pixel_origin=pixel_origin, image_height=image_height or None)
        typer.echo(
            f"{src}: {detect_format(src)}, {len(rig)} camera(s)"
            + (f", pixel origin {pixel_origin}" if detect_format(src) == "dlt-csv" else "")
        )
        for c in rig.cameras:
            K, R, _ = c.decompose()
            view = np.degrees(np.arccos(np.clip(-R[2, 2], -1, 1)))
            typer.echo(
                f"  {c.name}: centre {np.round(c.center, 1).tolist()} mm, focal {K[0, 0]:.1f} px, "
                f"{view:.1f}° from straight down, distortion {'yes' if c.dist is not None else 'no'}"
            )
        for w in orientation_warnings(rig):
            typer.echo(f"warning: {w}", err=True)
    except PipelineError as e:
        raise fail(str(e)) from None
