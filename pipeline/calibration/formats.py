"""Calibration files: DLT coefficient CSV, OpenCV FileStorage (YAML/XML) and Tankside JSON.

Any of the three can be given wherever a calibration is asked for; :func:`read_calibration` detects
the format from the file's content, not its name.

Pixel conventions.  Tankside uses OpenCV's: the top-left pixel centre is (0, 0).  DLT files from
other tools are converted on read and write with ``pixel_origin``:

* ``"opencv"`` – top-left pixel centre (0, 0) (Tankside, OpenCV, Argus' undistorted top-left data);
* ``"matlab"`` – top-left pixel centre (1, 1) (DLTdv8 and other 1-based MATLAB tools):
  ``u = u_file - 1``, ``v = v_file - 1``;
* ``"bottom-left"`` – v counted upwards from the bottom edge (DLTdv1–7, Argus), 1-based u:
  ``u = u_file - 1``, ``v = H - 1 - v_file`` with H the image height in pixels.

Camera 0 is the left camera, camera 1 the right one.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
import os
import tempfile
from pathlib import Path
from typing import Literal

import cv2
import numpy as np
from tankside.pipeline.stereo.camera import Camera, StereoRig, camera_from_krt
from tankside.pipeline.types import Array

from ..errors import CalibrationError
from .dlt import decompose_projection, dlt_coefficients, projection_from_coefficients

PixelOrigin = Literal["opencv", "matlab", "bottom-left"]
Format = Literal["dlt-csv", "opencv", "json"]
JSON_FORMAT = "tankside-calibration"


def _origin_transform(origin: str, height: int | None) -> Array:
    """3×3 matrix T with ``uv_opencv = T @ uv_file`` (homogeneous)."""
    if origin == "opencv":
        return np.eye(3)
    if origin == "matlab":
        return np.array([[1.0, 0, -1], [0, 1, -1], [0, 0, 1]])
    if origin == "bottom-left":
        if height is None or height <= 0:
            raise CalibrationError(f"pixel origin 'bottom-left' needs the image height in pixels (got {height})")
        return np.array([[1.0, 0, -1], [0, -1, height - 1.0], [0, 0, 1]])
    raise CalibrationError(f"unknown pixel origin {origin!r}; use opencv, matlab or bottom-left")


def detect_format(path: str | Path) -> Format:
    """Name the calibration format of ``path`` from its content."""
    p = Path(path)
    try:
        head = p.read_bytes()[:4096].decode("utf-8", errors="replace").lstrip("\ufeff").lstrip()
    except OSError as e:
        raise CalibrationError(f"{p}: cannot read calibration file ({e.strerror})") from e
    if head.startswith("{"):
        return "json"
    if head.startswith("%YAML") or "<opencv_storage>" in head or head.startswith("<?xml"):
        return "opencv"
    lines = [ln for ln in head.splitlines() if ln.strip()]
    try:
        [float(v) for ln in lines[:11] for v in ln.replace(";", ",").replace("\t", ",").split(",") if v.strip()]
    except ValueError:
        raise CalibrationError(
            f"{p}: not a calibration file (expected Tankside JSON, OpenCV YAML/XML or an 11-row DLT CSV)"
        ) from None
    return "dlt-csv"


def orientation_warnings(rig: StereoRig) -> list[str]:
    """Cameras that see the world origin (where a DLT calibration frame stands) behind them: the sign of a
    pixel axis is wrong, as when a bottom-left-origin file (DLTdv1–7, Argus, easyWand) is read as top-left."""
    out = []
    for c in rig.cameras:
        d = float(c.depth(np.zeros((1, 3)))[0])
        if d < 0:
            out.append(
                f"{c.name}: the world origin lies {-d:.0f} mm behind the camera (negative depth): the file's "
                "v axis probably counts up from the bottom (DLTdv1–7, Argus, easyWand); read it with "
                "--pixel-origin bottom-left --image-height H (H in px)"
            )
    return out


def calibration_hash(path: str | Path) -> str:
    """SHA-256 of the calibration file's bytes (recorded in every product made with it)."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def read_calibration(
    path: str | Path, pixel_origin: PixelOrigin = "opencv", image_height: int | None = None
) -> StereoRig:
    """Read any supported calibration file into a :class:`StereoRig` (pixel origin converted to OpenCV's)."""
    p = Path(path)
    fmt = detect_format(p)
    if fmt == "json":
        return read_json(p)
    if fmt == "opencv":
        return read_opencv(p)
    return read_dlt_csv(p, pixel_origin=pixel_origin, image_height=image_height)


# --- DLT CSV ---------------------------------------------------------------------------------
def read_dlt_csv(path: str | Path, pixel_origin: PixelOrigin = "opencv", image_height: int | None = None) -> StereoRig:
    """Read a DLTdv/Argus coefficient CSV: 11 rows, one column per camera, no header."""
    p = Path(path)
    rows = []
    for n, line in enumerate(p.read_text().splitlines(), 1):
        if not line.strip():
            continue
        try:
            rows.append([float(v) for v in line.replace(";", ",").replace("\t", ",").split(",") if v.strip()])
        except ValueError:
            raise CalibrationError(f"{p}: line {n} is not numeric: {line[:60]!r}") from None
    if len(rows) != 11:
        raise CalibrationError(f"{p}: DLT CSV has {len(rows)} rows, expected 11 (one coefficient per row)")
    widths = {len(r) for r in rows}
    if len(widths) != 1:
        raise CalibrationError(f"{p}: DLT CSV rows have different numbers of columns {sorted(widths)}")
    L = np.array(rows, dtype=np.float64)
    T = _origin_transform(pixel_origin, image_height)
    cams = []
    for i in range(L.shape[1]):
        P = T @ projection_from_coefficients(L[:, i])
        size = None
        cams.append(Camera(P=P, image_size=size, name=f"cam{i}"))
    return StereoRig(cams, meta={"source_format": "dlt-csv", "pixel_origin": pixel_origin})


def write_dlt_csv(
    rig: StereoRig, path: str | Path, pixel_origin: PixelOrigin = "opencv", image_height: int | None = None
) -> None:
    """Write the rig's cameras as an 11-row DLT CSV (ideal pixels: lens distortion is not representable)."""
    T = np.linalg.inv(_origin_transform(pixel_origin, image_height))
    cols = [dlt_coefficients(T @ c.P) for c in rig.cameras]
    text = "\n".join(",".join(f"{v:.17g}" for v in row) for row in np.column_stack(cols)) + "\n"
    _atomic_write_text(Path(path), text)


# --- OpenCV FileStorage ----------------------------------------------------------------------
def read_opencv(path: str | Path) -> StereoRig:
    """Read OpenCV FileStorage YAML/XML as written by OpenCV's stereo calibration sample.

    ``M1 D1 M2 D2 R T`` give the two cameras with the world frame = camera 1's frame
    (``x2 = R x1 + T``).  When ``tankside_world`` is 1 (files Tankside writes), ``P1 P2`` are the
    cameras' projection matrices in Tankside's world frame and are used with ``D1 D2``.  A file
    with only ``P1 P2`` uses them as they are (for OpenCV's sample these are *rectified* cameras,
    valid for points measured in rectified images).
    """
    p = Path(path)
    fs = cv2.FileStorage(str(p), cv2.FILE_STORAGE_READ)
    if not fs.isOpened():
        raise CalibrationError(f"{p}: OpenCV cannot open this FileStorage file")
    try:

        def mat(name: str) -> Array | None:
            node = fs.getNode(name)
            if node.empty():
                return None
            m = node.mat()
            return None if m is None else np.asarray(m, dtype=np.float64)

        M1, D1, M2, D2, R, T = (mat(k) for k in ("M1", "D1", "M2", "D2", "R", "T"))
        P1, P2 = mat("P1"), mat("P2")
        world_node = fs.getNode("tankside_world")
        tankside_world = (not world_node.empty()) and int(world_node.real()) == 1
        sizes = []
        for k in ("image_size1", "image_size2"):
            m = mat(k)
            sizes.append(None if m is None else (int(m.ravel()[0]), int(m.ravel()[1])))
    finally:
        fs.release()
    meta: dict[str, object] = {"source_format": "opencv"}
    if tankside_world and P1 is not None and P2 is not None:
        cams = [
            Camera(P=P1, K=M1, dist=D1, image_size=sizes[0], name="cam0"),
            Camera(P=P2, K=M2, dist=D2, image_size=sizes[1], name="cam1"),
        ]
        return StereoRig(cams, meta=meta)
    if M1 is not None and M2 is not None and R is not None and T is not None:
        if R.size == 3:
            R = np.asarray(cv2.Rodrigues(R.reshape(3))[0], dtype=np.float64)
        cams = [
            camera_from_krt(M1, np.eye(3), np.zeros(3), dist=D1, image_size=sizes[0], name="cam0"),
            camera_from_krt(M2, R.reshape(3, 3), T.reshape(3), dist=D2, image_size=sizes[1], name="cam1"),
        ]
        meta["world_frame"] = "camera 0"
        return StereoRig(cams, meta=meta)
    if P1 is not None and P2 is not None:
        meta["note"] = "P1/P2 used as given (rectified cameras in OpenCV's sample)"
        return StereoRig([Camera(P=P1, name="cam0"), Camera(P=P2, name="cam1")], meta=meta)
    raise CalibrationError(f"{p}: OpenCV file has neither M1 D1 M2 D2 R T nor P1 P2")


def write_opencv(rig: StereoRig, path: str | Path) -> None:
    """Write a two-camera rig as OpenCV FileStorage (``.yml``/``.yaml`` or ``.xml`` by suffix).

    Writes ``M1 D1 M2 D2 R T`` (camera 1 relative to camera 0) and ``P1 P2`` in Tankside's world frame
    with ``tankside_world: 1``, so OpenCV tools and Tankside both read it back.
    """
    rig.require(2, "OpenCV stereo file")
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix not in (".yml", ".yaml", ".xml"):
        raise CalibrationError(f"{p}: OpenCV files end in .yml, .yaml or .xml, not {suffix!r}")
    Ks, Rs, ts, Ds = [], [], [], []
    for c in rig.cameras[:2]:
        K, R, t = decompose_projection(c.P) if c.K is None else (c.K, *_rt_from(c))
        Ks.append(K)
        Rs.append(R)
        ts.append(t)
        Ds.append(np.zeros(5) if c.dist is None else c.dist)
    R_rel = Rs[1] @ Rs[0].T
    T_rel = ts[1] - R_rel @ ts[0]
    fd, tmp = tempfile.mkstemp(prefix=p.name + ".", suffix=suffix, dir=p.parent or ".")
    os.close(fd)
    try:
        fs = cv2.FileStorage(tmp, cv2.FILE_STORAGE_WRITE)
        fs.write("M1", Ks[0])
        fs.write("D1", np.asarray(Ds[0]).reshape(1, -1))
        fs.write("M2", Ks[1])
        fs.write("D2", np.asarray(Ds[1]).reshape(1, -1))
        fs.write("R", R_rel)
        fs.write("T", T_rel.reshape(3, 1))
        fs.write("P1", rig.cameras[0].P)
        fs.write("P2", rig.cameras[1].P)
        for i, c in enumerate(rig.cameras[:2], 1):
            if c.image_size is not None:
                fs.write(f"image_size{i}", np.array(c.image_size, dtype=np.float64).reshape(1, 2))
        fs.write("tankside_world", 1)
        fs.write("units", "mm")
        fs.release()
        os.replace(tmp, p)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _rt_from(c: Camera) -> tuple[Array, Array]:
    """R, t of a camera with known K: [R | t] = K⁻¹ P, scaled to a proper rotation."""
    assert c.K is not None
    Rt = np.linalg.solve(c.K, c.P)
    s = np.cbrt(np.linalg.det(Rt[:, :3]))
    Rt = Rt / s
    return Rt[:, :3], Rt[:, 3]


# --- Tankside JSON ---------------------------------------------------------------------------
def read_json(path: str | Path) -> StereoRig:
    """Read Tankside's calibration JSON (see :func:`write_json`)."""
    p = Path(path)
    try:
        doc = json.loads(p.read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise CalibrationError(f"{p}: not valid JSON ({e})") from e
    if doc.get("format") != JSON_FORMAT:
        raise CalibrationError(f"{p}: JSON 'format' is {doc.get('format')!r}, expected {JSON_FORMAT!r}")
    if doc.get("units", "mm") != "mm":
        raise CalibrationError(f"{p}: units {doc.get('units')!r} not supported, expected 'mm'")
    cams = []
    for i, c in enumerate(doc.get("cameras", [])):
        if "P" not in c:
            raise CalibrationError(f"{p}: camera {i} has no 'P' (3×4 projection matrix)")
        size = (int(c["image_size"][0]), int(c["image_size"][1])) if c.get("image_size") else None
        cam = Camera(
            P=np.array(c["P"], dtype=np.float64),
            K=None if c.get("K") is None else np.array(c["K"], dtype=np.float64),
            dist=None if c.get("dist") is None else np.array(c["dist"], dtype=np.float64),
            image_size=size,
            name=str(c.get("name", f"cam{i}")),
        )
        cams.append(cam)
    if not cams:
        raise CalibrationError(f"{p}: JSON holds no cameras")
    return StereoRig(cams, meta={"source_format": "json", "created": doc.get("created", {})})


def write_json(rig: StereoRig, path: str | Path, created: dict[str, object] | None = None) -> None:
    """Write Tankside's calibration JSON: per camera ``P`` (3×4), optional ``K``, ``dist``, ``R``, ``t``,
    ``image_size`` [width, height]; ``units`` mm; pixel origin at the top-left pixel centre; creation info."""
    from importlib.metadata import version

    cams = []
    for c in rig.cameras:
        entry: dict[str, object] = {"name": c.name, "P": c.P.tolist()}
        if c.K is not None:
            R, t = _rt_from(c)
            entry.update({"K": c.K.tolist(), "R": R.tolist(), "t": t.tolist()})
        if c.dist is not None:
            entry["dist"] = np.asarray(c.dist).tolist()
        if c.image_size is not None:
            entry["image_size"] = list(c.image_size)
        cams.append(entry)
    info: dict[str, object] = {"tankside_version": version("tankside"), "utc": _dt.datetime.now(_dt.UTC).isoformat()}
    info.update(created or {})
    doc = {
        "format": JSON_FORMAT,
        "version": 1,
        "units": "mm",
        "pixel_origin": "top-left pixel centre is (0, 0) (OpenCV)",
        "world_frame": "X along the flume, Y across, Z up",
        "created": info,
        "cameras": cams,
    }
    _atomic_write_text(Path(path), json.dumps(doc, indent=2) + "\n")


def write_calibration(rig: StereoRig, path: str | Path, fmt: Format | None = None, **kw: object) -> None:
    """Write ``rig`` as ``fmt`` (default from the suffix: .json, .yml/.yaml/.xml, .csv)."""
    p = Path(path)
    if fmt is None:
        suffix = p.suffix.lower()
        fmt = {".json": "json", ".yml": "opencv", ".yaml": "opencv", ".xml": "opencv", ".csv": "dlt-csv"}.get(suffix)  # type: ignore[assignment]
        if fmt is None:
            raise CalibrationError(f"{p}: cannot tell the format from suffix {suffix!r}; use .json .yml .xml .csv")
    if fmt == "json":
        write_json(rig, p, **kw)  # type: ignore[arg-type]
    elif fmt == "opencv":
        write_opencv(rig, p)
    else:
        write_dlt_csv(rig, p, **kw)  # type: ignore[arg-type]


def write_calibrations(rig: StereoRig, paths: list[Path], created: dict[str, object] | None = None) -> list[Path]:
    """Write ``rig`` to every path (format by suffix) all or nothing: each is written to a temporary name beside
    it first, and only when every one succeeded are they renamed into place; on any failure the temporaries are
    removed and no output appears (an existing file keeps its old content).  ``created`` goes into JSON files."""
    outs = [Path(p) for p in paths]
    if len({o.resolve() for o in outs}) != len(outs):
        raise CalibrationError(f"outputs {[str(o) for o in outs]} name one file twice")
    suffixes = {".json", ".yml", ".yaml", ".xml", ".csv"}
    for o in outs:
        if o.suffix.lower() not in suffixes:
            raise CalibrationError(
                f"{o}: cannot tell the format from suffix {o.suffix!r}; use .json .yml .xml .csv (nothing written)"
            )
        if not (o.parent if str(o.parent) else Path(".")).is_dir():
            raise CalibrationError(f"{o}: folder {o.parent} does not exist (nothing written)")
        if o.suffix.lower() != ".json" and o.suffix.lower() != ".csv":
            rig.require(2, f"{o} (an OpenCV stereo file)")
    temps: list[Path] = []
    try:
        for o in outs:
            fd, tmp = tempfile.mkstemp(prefix=f".{o.name}.", suffix=o.suffix, dir=o.parent or ".")
            os.close(fd)
            temps.append(Path(tmp))
            if o.suffix.lower() == ".json":
                write_json(rig, tmp, created=created)
            else:
                write_calibration(rig, tmp)
    except BaseException as exc:
        for t in temps:
            t.unlink(missing_ok=True)
        if isinstance(exc, (CalibrationError, OSError)):
            raise CalibrationError(
                f"{outs[len(temps) - 1]}: {exc} (nothing written: {', '.join(map(str, outs))})"
            ) from exc
        raise
    for t, o in zip(temps, outs, strict=True):
        os.replace(t, o)
    return outs


def _atomic_write_text(path: Path, text: str) -> None:
    fd, tmp = tempfile.mkstemp(prefix=path.name + ".", suffix=".tmp", dir=path.parent or ".")
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
