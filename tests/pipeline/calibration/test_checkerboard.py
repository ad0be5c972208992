import numpy as np
import pytest
from flume_scenes import small_cameras
from tankside.pipeline.calibration.checkerboard import calibrate_stereo
from tankside.pipeline.errors import CalibrationError
from tankside.pipeline.flume.scene import FlumeScene
from tankside.pipeline.flume.targets import board_pose, render_checkerboard


def poses(n, seed=0):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        yield board_pose(
            rng.uniform(-25, 25), rng.uniform(-25, 25), rng.uniform(-20, 20),
            (rng.uniform(-150, -50), rng.uniform(-100, 0), rng.uniform(-50, 50)),
        )  # fmt: skip


def test_stereo_calibration_recovers_the_rig_and_rejects_a_bad_pair():
    rig = FlumeScene(cameras=small_cameras()).rig()
    L, R = [], []
    for i, (Rb, o) in enumerate(poses(9)):
        L.append(render_checkerboard(rig[0], Rb, o, (9, 6), 30.0, seed=i))
        R.append(render_checkerboard(rig[1], Rb, o, (9, 6), 30.0, seed=50 + i))
    # pair 4: the right camera saw the board a moment later (moved 3 mm): a bad pair
    Rb, o = list(poses(9))[4]
    R[4] = render_checkerboard(rig[1], Rb, o + np.array([3.0, 0, 0]), (9, 6), 30.0, seed=99)
    res = calibrate_stereo(L, R, (9, 6), 30.0, max_pair_error_px=0.25)
    assert 4 in res.rejected and 4 not in res.used
    assert res.rms_px < 0.15
    true_baseline = np.linalg.norm(rig[0].center - rig[1].center)
    assert res.baseline_mm == pytest.approx(true_baseline, rel=2e-3)
    K0, _, _ = rig[0].decompose()
    assert res.rig[0].K is not None
    np.testing.assert_allclose(res.rig[0].K[0, 0], K0[0, 0], rtol=3e-3)
    # the world can be put on a board: the cameras then stand above its plane (Z up) at their true heights
    res_w = calibrate_stereo(L, R, (9, 6), 30.0, max_pair_error_px=0.25, world_pair=0)
    Rb0, o0 = next(iter(poses(9)))
    for cam_true, cam in zip(rig.cameras, res_w.rig.cameras, strict=True):
        height = float(Rb0[:, 2] @ (cam_true.center - o0))
        assert cam.center[2] == pytest.approx(abs(height), rel=3e-3)


def test_too_few_boards_are_refused():
    blank = [np.full((768, 1024), 128, dtype=np.uint8)] * 3
    with pytest.raises(CalibrationError, match="found in 0 pairs"):
        calibrate_stereo(blank, blank, (9, 6), 30.0)
    with pytest.raises(CalibrationError, match="pairs must match"):
        calibrate_stereo(blank, blank[:2], (9, 6), 30.0)
