import numpy as np
import pytest
from tankside.pipeline.calibration.formats import (
    detect_format,
    read_calibration,
    write_dlt_csv,
    write_json,
    write_opencv,
)
from tankside.pipeline.errors import CalibrationError
from tankside.pipeline.stereo.camera import Camera, StereoRig, camera_from_krt, look_at

POINTS = np.random.default_rng(0).uniform([-300, -150, -20], [300, 150, 20], size=(25, 3))


def rig(distortion=False):
    cams = []
    for i, y in enumerate((-400.0, 400.0)):
        K = np.array([[5000.0, 0, 1023.5], [0, 5000.0, 767.5], [0, 0, 1]])
        R, t = look_at(np.array([-150.0, y, 1950.0]), np.zeros(3))
        dist = np.array([-0.05, 0.01, 0.0005, -0.0002, 0.0]) if distortion else None
        cams.append(camera_from_krt(K, R, t, dist=dist, image_size=(2048, 1536), name=f"cam{i}"))
    return StereoRig(cams)


def same_projection(a: StereoRig, b: StereoRig, tol=1e-6):
    assert len(a) == len(b)
    for ca, cb in zip(a.cameras, b.cameras, strict=True):
        np.testing.assert_allclose(ca.project(POINTS), cb.project(POINTS), atol=tol)


@pytest.mark.parametrize("name", ["cal.json", "cal.yml", "cal.xml"])
def test_round_trip_keeps_projection_and_distortion(tmp_path, name):
    r = rig(distortion=True)
    path = tmp_path / name
    (write_json if name.endswith("json") else write_opencv)(r, path)
    back = read_calibration(path)
    same_projection(r, back)
    assert back[1].dist is not None and back[1].image_size == (2048, 1536)


@pytest.mark.parametrize("origin", ["opencv", "matlab", "bottom-left"])
def test_dlt_csv_round_trip_in_each_pixel_convention(tmp_path, origin):
    r = rig()
    path = tmp_path / "coefs.csv"
    write_dlt_csv(r, path, pixel_origin=origin, image_height=1536)
    text = path.read_text().strip().splitlines()
    assert len(text) == 11 and all(len(line.split(",")) == 2 for line in text)
    same_projection(r, read_calibration(path, pixel_origin=origin, image_height=1536))


def test_dlt_pixel_conventions_shift_as_documented(tmp_path):
    r = rig()
    path = tmp_path / "coefs.csv"
    write_dlt_csv(r, path)  # OpenCV convention
    matlab = read_calibration(path, pixel_origin="matlab")  # same numbers read as 1-based
    bl = read_calibration(path, pixel_origin="bottom-left", image_height=1536)
    uv = r[0].project(POINTS)
    np.testing.assert_allclose(matlab[0].project(POINTS), uv - 1.0, atol=1e-6)
    expect = np.column_stack([uv[:, 0] - 1.0, 1535.0 - uv[:, 1]])
    np.testing.assert_allclose(bl[0].project(POINTS), expect, atol=1e-6)
    with pytest.raises(CalibrationError, match="image height"):
        read_calibration(path, pixel_origin="bottom-left")


def test_format_is_detected_from_content_not_name(tmp_path):
    r = rig()
    for writer, fmt, suffix in ((write_json, "json", ".json"), (write_opencv, "opencv", ".yml")):
        p = tmp_path / f"a{suffix}"
        writer(r, p)
        renamed = tmp_path / f"calibration_{fmt}.txt"
        p.rename(renamed)
        assert detect_format(renamed) == fmt
        same_projection(r, read_calibration(renamed))
    p = tmp_path / "x.dat"
    write_dlt_csv(r, p)
    assert detect_format(p) == "dlt-csv"


def test_opencv_sample_file_uses_camera_zero_as_world(tmp_path):
    import cv2

    r = rig()
    K0, R0, t0 = r[0].decompose()
    K1, R1, t1 = r[1].decompose()
    Rr = R1 @ R0.T
    Tr = t1 - Rr @ t0
    p = tmp_path / "extrinsics.yml"
    fs = cv2.FileStorage(str(p), cv2.FILE_STORAGE_WRITE)
    for k, v in (("M1", K0), ("D1", np.zeros((1, 5))), ("M2", K1), ("D2", np.zeros((1, 5))), ("R", Rr), ("T", Tr)):
        fs.write(k, v)
    fs.release()
    back = read_calibration(p)
    assert back.meta["world_frame"] == "camera 0"
    cam_pts = POINTS @ R0.T + t0  # the points in camera 0's frame
    for a, b in zip(r.cameras, back.cameras, strict=True):
        np.testing.assert_allclose(b.project(cam_pts), a.project(POINTS), atol=1e-6)


def test_bad_files_are_refused_with_the_file_named(tmp_path):
    p = tmp_path / "notes.txt"
    p.write_text("hello, world\n")
    with pytest.raises(CalibrationError, match=r"notes\.txt"):
        read_calibration(p)
    p.write_text("\n".join(["1.0,2.0"] * 10))
    with pytest.raises(CalibrationError, match="10 rows, expected 11"):
        read_calibration(p)
    p.write_text('{"format": "something-else"}')
    with pytest.raises(CalibrationError, match="format"):
        read_calibration(p)
    with pytest.raises(CalibrationError, match="cannot read"):
        read_calibration(tmp_path / "missing.json")


def test_camera_rejects_bad_matrices():
    with pytest.raises(CalibrationError, match="shape"):
        Camera(P=np.zeros((3, 3)))
    with pytest.raises(CalibrationError, match="non-finite"):
        Camera(P=np.full((3, 4), np.nan))
