import numpy as np
import pytest
from tankside.pipeline.calibration.dlt import (
    decompose_projection,
    dlt_calibrate,
    dlt_coefficients,
    project,
    projection_from_coefficients,
)
from tankside.pipeline.calibration.targets import two_level_plate
from tankside.pipeline.errors import CalibrationError
from tankside.pipeline.stereo.camera import camera_from_krt, look_at


def true_camera():
    K = np.array([[4800.0, 0.5, 1020.0], [0, 4790.0, 770.0], [0, 0, 1]])
    R, t = look_at(np.array([-200.0, -500.0, 1900.0]), np.zeros(3))
    return camera_from_krt(K, R, t), K, R, t


def control_points(n=40, seed=1):
    rng = np.random.default_rng(seed)
    return rng.uniform([-300, -150, -40], [300, 150, 40], size=(n, 3))


def test_dlt_recovers_known_projection_without_noise():
    cam, K, R, t = true_camera()
    X = control_points()
    uv = cam.project(X)
    res = dlt_calibrate(X, uv)
    assert res.rms_px < 1e-6
    P = res.P / res.P[2, 3] * cam.P[2, 3]
    np.testing.assert_allclose(P, cam.P, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(res.K, K, rtol=1e-6, atol=1e-4)
    np.testing.assert_allclose(res.R, R, atol=1e-8)
    np.testing.assert_allclose(res.t, t, atol=1e-5)


def test_noise_gives_matching_residuals_and_larger_leave_one_out():
    cam, *_ = true_camera()
    X = control_points(60)
    rng = np.random.default_rng(2)
    uv = cam.project(X) + rng.normal(0, 0.1, (60, 2))
    res = dlt_calibrate(X, uv)
    assert 0.07 < res.rms_px < 0.13
    assert np.all(np.isfinite(res.loo_px))
    assert np.sqrt(np.mean(res.loo_px**2)) > res.rms_px
    # refinement never makes the reprojection error worse than the linear solution
    lin = dlt_calibrate(X, uv, refine=False, leave_one_out=False)
    assert res.rms_px <= lin.rms_px + 1e-12


def test_two_level_plate_is_a_valid_control_point_source():
    cam, *_ = true_camera()
    X = two_level_plate(7, 9, 25.0, 2.0).reshape(-1, 3)
    assert set(np.unique(X[:, 2])) == {0.0, -2.0}
    res = dlt_calibrate(X, cam.project(X))
    assert res.rms_px < 1e-5


def test_coplanar_and_too_few_points_are_refused():
    cam, *_ = true_camera()
    X = control_points()
    X[:, 2] = 0.0
    with pytest.raises(CalibrationError, match="coplanar"):
        dlt_calibrate(X, cam.project(X))
    with pytest.raises(CalibrationError, match="at least 6"):
        dlt_calibrate(X[:5], cam.project(X[:5]))
    with pytest.raises(CalibrationError, match="shape"):
        dlt_calibrate(control_points(), np.zeros((3, 2)))
    with pytest.raises(CalibrationError, match="step 0"):
        two_level_plate(5, 6, 10.0, 0.0)


def test_coefficients_round_trip_and_decomposition_signs():
    cam, K, R, _ = true_camera()
    L = dlt_coefficients(cam.P)
    P = projection_from_coefficients(L)
    X = control_points(5)
    np.testing.assert_allclose(project(P, X), cam.project(X), atol=1e-8)
    K2, R2, _ = decompose_projection(-3.0 * cam.P)  # any scale and sign
    np.testing.assert_allclose(K2, K, rtol=1e-9)
    np.testing.assert_allclose(R2, R, atol=1e-9)
    assert np.linalg.det(R2) == pytest.approx(1.0)
