import numpy as np
import pytest
from flume_scenes import renderer, small_cameras
from tankside.pipeline.errors import GridError, PipelineError
from tankside.pipeline.flume.evaluate import score
from tankside.pipeline.flume.render import FlumeRenderer, Optics
from tankside.pipeline.flume.scene import CameraSpec, FlumeScene, Projector
from tankside.pipeline.flume.surfaces import FocusedWave, RegularWave, SolitaryWave
from tankside.pipeline.stereo.reconstruction import ReconstructionConfig, Reconstructor


def run(r: FlumeRenderer, n: int, tracking: bool = True, step: int = 1, **kw):
    cfg = ReconstructionConfig(tracking=tracking, **kw)
    out, truth, vis, view = [], [], [], []
    with Reconstructor(r.rig, cfg) as rec:
        for i in range(n):
            f = r.render(i * step / 100.0)
            res = rec.process(f.images)
            out.append(res.xyz)
            truth.append(f.points)
            vis.append(f.visible[0] & f.visible[1])
            view.append(f.in_view[0] & f.in_view[1])
        assert rec.model is not None
        return score(out, truth, vis, rec.model.spacing_mm, view), out


def test_default_regular_wave_meets_the_accuracy_targets():
    """The issue's target scene: full 2048×1536 rig, 27×50 grid, 1.5 mm 2 Hz wave, 50 mm deep, σ = 2 DN."""
    acc, _ = run(FlumeRenderer(seed=11), 12)
    assert acc.z_rmse_mm <= 0.05
    assert acc.coverage >= 0.995
    assert acc.wrong_index == 0 and acc.spurious == 0


@pytest.mark.parametrize(
    "scene",
    ["rotated", "oblique", "dust-bubbles-glare", "missing-dots", "focused", "solitary", "sixteen-bit", "distortion"],
)
def test_robustness_scenes(scene):
    kw: dict = {}
    cams = small_cameras()
    optics = Optics(spot_mm=0.9, blur_px=0.8)
    proj = Projector()
    surface = RegularWave(amplitude_mm=2.0, freq_hz=2.5)
    z_limit, cover = 0.08, 0.99
    if scene == "rotated":
        cams = small_cameras(roll_deg=25.0)
        proj = Projector(roll_deg=-15.0)
    elif scene == "oblique":
        cams = small_cameras(oblique=True)
        z_limit = 0.12  # cameras 1.7 m away at 25° from vertical: a different depth geometry
    elif scene == "dust-bubbles-glare":
        optics = Optics(spot_mm=0.9, blur_px=0.8, dust=15, bubbles=20, glare=1)
        cover = 0.97
    elif scene == "missing-dots":
        proj = Projector(missing=tuple((r, (7 * r) % 50) for r in range(27)))
    elif scene == "focused":
        surface = FocusedWave(amplitude_mm=1.5, gain_peak=1.0)
    elif scene == "solitary":
        surface = SolitaryWave(height_mm=6.0, x0_mm=-250.0)
    elif scene == "sixteen-bit":
        optics = Optics(spot_mm=0.9, blur_px=0.8, bit_depth=16)
    elif scene == "distortion":
        cams = [CameraSpec(**{**c.__dict__, "dist": (-0.08, 0.02, 0.0005, -0.0003, 0.0)}) for c in small_cameras()]
    r = renderer(surface=surface, cameras=cams, projector=proj, optics=optics, seed=3)
    acc, _ = run(r, 8, step=3, **kw)
    assert acc.wrong_index == 0, acc
    assert acc.spurious == 0, acc
    assert acc.coverage >= cover, acc
    assert acc.z_rmse_mm <= z_limit, acc


def test_tracking_gives_each_dot_the_same_index_in_every_frame():
    r = renderer(surface=RegularWave(amplitude_mm=4.0, freq_hz=1.5), seed=5)  # large, fast dot motion
    acc, _out = run(r, 25, step=2)
    assert acc.wrong_index == 0 and acc.coverage > 0.995
    full, _ = run(r, 25, step=2, tracking=False)
    assert full.wrong_index == 0
    assert acc.z_rmse_mm <= 1.05 * full.z_rmse_mm  # tracking is as accurate as detecting from scratch


def test_a_dot_lost_in_glare_is_picked_up_again():
    r = renderer(seed=9)
    with Reconstructor(r.rig, ReconstructionConfig()) as rec:
        f = r.render(0.0)
        rec.process(f.images)
        blank = [img.copy() for img in f.images]
        uv = f.uv[0, 10, 20]
        x, y = int(uv[0]), int(uv[1])
        blank[0][y - 20 : y + 20, x - 20 : x + 20] = 255  # a glare flash over one dot in camera 0
        res = rec.process(blank)
        assert np.isnan(res.xyz[10, 20]).all()
        assert np.isfinite(res.xyz[10, 10]).all()
        res = rec.process(r.render(0.01).images)
        assert np.isfinite(res.xyz[10, 20]).all()


def test_bad_pairs_are_refused():
    r = renderer(seed=1)
    f = r.render(0.0)
    with Reconstructor(r.rig, ReconstructionConfig()) as rec:
        with pytest.raises(PipelineError, match="calibration says 1024x768"):
            rec.process([f.images[0][:700], f.images[1]])
        with pytest.raises(PipelineError, match="needs 2 images"):
            rec.process([f.images[0]])
    with Reconstructor(r.rig, ReconstructionConfig(rows=20, cols=30)) as rec:
        with pytest.raises(GridError):
            rec.process(f.images)
    dark = FlumeRenderer(scene=FlumeScene(cameras=small_cameras()), optics=Optics(peak_dn=0.0))
    with Reconstructor(dark.rig, ReconstructionConfig()) as rec:
        with pytest.raises(GridError, match="dots found"):
            rec.process(dark.render(0.0).images)


# Lens models of the fused-path test: OpenCV's radial + tangential (5), rational (8) and thin-prism (12) terms.
_DIST_5 = (-0.08, 0.02, 0.0005, -0.0003, 0.004)
_DIST_12 = (-0.12, 0.05, 0.0007, -0.0004, -0.01, 0.03, -0.02, 0.006, 0.0008, -0.0002, -0.0006, 0.0003)


@pytest.mark.parametrize("lens", ["none", "radial-tangential", "thin-prism", "one-camera"])
def test_fused_tracking_equals_the_step_by_step_path(lens):
    """The compiled tracking step (prediction, windows, undistortion where the lens has distortion, index check in
    one kernel per camera) gives the same nodes, counts and 3D points as the step-by-step path (OpenCV's
    undistortion), frame after frame of a moving wave with dust and glare."""
    dist = {"none": (None, None), "radial-tangential": (_DIST_5, _DIST_5), "thin-prism": (_DIST_12, _DIST_5)}.get(
        lens, (None, _DIST_12)
    )
    cams = [CameraSpec(**{**c.__dict__, "dist": d}) for c, d in zip(small_cameras(), dist, strict=True)]
    r = renderer(cameras=cams, optics=Optics(spot_mm=0.9, blur_px=0.8, dust=10, bubbles=10, glare=1), seed=21)
    assert [cam.dist is not None for cam in r.rig.cameras] == [d is not None for d in dist]
    pairs = [list(r.render(i / 100.0).images) for i in range(7)]
    covered = pairs[4][0].copy()  # camera 0 loses most dots (60 % of the frame covered): re-detected in the whole frame
    covered[:, : int(0.6 * covered.shape[1])] = np.median(covered)
    pairs[4][0] = covered
    recs = [Reconstructor(r.rig, ReconstructionConfig(rows=27, cols=50, threads=1)) for _ in range(2)]
    recs[1].compiled_tracking = False
    assert recs[0]._fused_pair() and not recs[1]._fused_pair()  # whole pair compiled vs step by step
    try:
        for i, images in enumerate(pairs):
            a, b = (rec.process(images) for rec in recs)
            if i == 4:
                assert a.timings["acquire"] > 0 and b.timings["acquire"] > 0  # both took the re-detection
                assert 100 < np.isfinite(a.xyz[..., 2]).sum() < 900
            np.testing.assert_array_equal(np.isnan(a.uv), np.isnan(b.uv))
            assert np.nanmax(np.abs(a.uv - b.uv), initial=0.0) < 1e-9
            np.testing.assert_array_equal(a.n_detected, b.n_detected)
            assert (a.n_indexed, a.n_rejected) == (b.n_indexed, b.n_rejected)
            np.testing.assert_array_equal(np.isnan(a.xyz), np.isnan(b.xyz))  # the same missing points
            np.testing.assert_allclose(a.xyz, b.xyz, atol=1e-9, equal_nan=True)
            np.testing.assert_allclose(a.residual_px, b.residual_px, atol=1e-9, equal_nan=True)
        assert a.n_indexed > 1000 and a.n_rejected > 0  # a real scene: most nodes measured, some rejected
    finally:
        for rec in recs:
            rec.close()


def test_compiled_undistortion_equals_opencv():
    """kernels.undistort_pixels (the fused path's undistortion) equals Camera.undistort_pixels (cv2.undistortPoints,
    same criteria) for 5-, 8- and 12-term models, strong distortion and image corners included; a tilted model
    is left to OpenCV (no kernel coefficients, so the reconstruction takes the step-by-step path)."""
    from tankside.pipeline.stereo.camera import UNDISTORT_EPS_PX, UNDISTORT_MAX_ITER, Camera
    from tankside.pipeline.stereo.kernels import undistort_pixels

    K = np.array([[1500.0, 0.4, 1020.0], [0.0, 1510.0, 770.0], [0.0, 0.0, 1.0]])
    P = K @ np.c_[np.eye(3), [0.0, 0.0, 1000.0]]
    uv = np.random.default_rng(0).uniform([0, 0], [2048, 1536], (3000, 2))
    uv[:4] = [[0, 0], [2047, 0], [0, 1535], [2047, 1535]]
    for d in [_DIST_5, _DIST_12[:8], _DIST_12, (0.5, 0.3, 0.0, 0.0, 0.2), (-0.3, 0.1, 0.002, -0.001, 0.0)]:
        cam = Camera(P=P, K=K, dist=np.array(d))
        kd = cam.kernel_distortion()
        assert kd is not None
        got = undistort_pixels(uv, *kd, UNDISTORT_MAX_ITER, UNDISTORT_EPS_PX)
        ref = cam.undistort_pixels(uv)
        assert np.abs(got - ref).max() < 1e-9, d
        assert np.abs(ref - uv).max() > 1.0  # the model moves points, so equality is not trivial
    tilted = Camera(P=P, K=K, dist=np.array([*_DIST_12, 0.01, 0.0]))
    assert tilted.kernel_distortion() is None
    r = renderer(seed=1)
    r.rig.cameras[1] = tilted
    with Reconstructor(r.rig, ReconstructionConfig(rows=27, cols=50, threads=1)) as rec:
        assert not rec._fused_pair()


def test_points_unlike_their_neighbours_are_flagged():
    """neighbour_outliers: a smooth wave with noise keeps every node; single biased nodes and a small cluster
    biased alike (a dust shadow over two dots) are flagged, at the grid's edge too; NaNs are skipped."""
    from tankside.pipeline.stereo.kernels import full_neighbourhood_filter, neighbour_outliers

    rng = np.random.default_rng(2)
    r, c = np.mgrid[0:27, 0:50].astype(np.float64)
    z = 2.0 * np.sin(2 * np.pi * c / 24 + 0.3 * r) + rng.normal(0, 0.05, r.shape)
    h, v = full_neighbourhood_filter(2)
    bad, sigma = neighbour_outliers(z, 2, 3.5, 2.5, 0.05, h, v)
    assert bad.sum() <= 3 and 0.04 < sigma < 0.07  # pure noise: at most a 3.5 σ tail
    biased = z.copy()
    hits = [(10, 20), (0, 7), (26, 30), (15, 0)]  # inside and on three edges
    cluster = [(5, 30), (5, 31)]
    for rc in hits:
        biased[rc] += 0.4
    for rc in cluster:
        biased[rc] += 0.3
    biased[20, 40] = np.nan
    bad2, _ = neighbour_outliers(biased, 2, 3.5, 2.5, 0.05, h, v)
    for rc in hits + cluster:
        assert bad2[rc], rc
    assert not bad2[20, 40]
    assert (bad2 & ~bad).sum() <= len(hits) + len(cluster) + 2


def test_hardest_scene_keeps_no_biased_point_as_measured():
    """Issue 19 item 6: dust, bubbles and glare at σ = 3 DN — no measured point more than 0.25 mm off, ≥ 98 %
    coverage (before the gradient and neighbour tests the worst was 0.82 mm on this scene)."""
    optics = Optics(spot_mm=0.9, blur_px=0.8, dust=15, bubbles=20, glare=1, noise_dn=3.0)
    r = renderer(surface=RegularWave(amplitude_mm=2.0, freq_hz=2.5), optics=optics, seed=3)
    acc, _ = run(r, 12)
    assert acc.wrong_index == 0 and acc.spurious == 0, acc
    assert acc.max_abs_z_mm <= 0.25, acc
    assert acc.coverage >= 0.98, acc
    assert acc.z_rmse_mm <= 0.06, acc


def test_neighbour_filters_equal_the_node_by_node_fit():
    """The precomputed edge-class filters (and the interior convolution) give the same leave-one-out prediction
    and variance as solving each node's normal equations."""
    from tankside.pipeline.stereo import kernels as k

    rng = np.random.default_rng(7)
    z = rng.normal(size=(9, 12))
    use = np.ones(z.shape, dtype=bool)
    filters, variances = k.full_neighbourhood_filter(2)
    acc, cnt = k._interior_predictions(z, use, 2, filters)
    for r in range(9):
        for c in range(12):
            A, b, m = np.zeros((6, 6)), np.zeros(6), 0
            for i in range(max(-2, -r), min(2, 8 - r) + 1):
                for j in range(max(-2, -c), min(2, 11 - c) + 1):
                    if i or j:
                        m += 1
                        k._accumulate(A, b, i, j, z[r + i, c + j])
            want = k._predict(A, b, m)
            got = k._loo_quadratic(z, use, r, c, 2, filters, variances)
            assert abs(got[0] - want[0]) < 1e-12 and abs(got[1] - want[1]) < 1e-12, (r, c)
            if 2 <= r < 7 and 2 <= c < 10:
                assert cnt[r, c] == 0 and abs(acc[r, c] - want[0]) < 1e-12
