import numpy as np
import pytest
from flume_scenes import renderer
from scipy.spatial import cKDTree
from tankside.pipeline.errors import DetectionError
from tankside.pipeline.flume.render import FlumeRenderer, Optics
from tankside.pipeline.stereo.detection import BORDER, SATURATED, detect_dots, refine_dots


def matched(meas_uv, truth_uv, tol=1.0):
    d, i = cKDTree(truth_uv).query(meas_uv)
    return d < tol, i, d


def test_full_frame_detection_reaches_the_noise_limit():
    r = FlumeRenderer(seed=3)  # the full 2048×1536 rig, noise σ = 2 DN
    f = r.render(0.13)
    truth = f.uv[0].reshape(-1, 2)
    m = detect_dots(f.images[0])
    ok = m.ok
    hit, idx, _ = matched(m.uv[ok], truth)
    assert hit.all() and len(set(idx)) == len(idx) == 1350
    err = m.uv[ok] - truth[idx]
    # Cramér–Rao bound for a Gaussian spot: σ_x = sqrt(2/π)·σ_n/peak; the peak falls to ~0.75·150 DN at the corners.
    crlb = np.sqrt(2 / np.pi) * 2.0 / (0.75 * 150)
    assert np.abs(err.mean(axis=0)).max() < 0.003  # unbiased
    assert err.std(axis=0).max() < 1.5 * crlb
    assert np.abs(err).max() < 0.07


def test_refine_follows_dots_from_an_offset_prediction():
    r = FlumeRenderer(seed=4)
    f = r.render(0.0)
    truth = f.uv[1].reshape(-1, 2)
    start = truth + np.random.default_rng(0).uniform(-1.5, 1.5, truth.shape)
    m = refine_dots(f.images[1], start)
    assert m.ok.mean() > 0.99
    assert np.abs(m.uv[m.ok] - truth[m.ok]).max() < 0.07


def test_glare_is_masked_never_centroided():
    r = renderer(optics=Optics(spot_mm=0.9, blur_px=0.8, glare=2), seed=5)
    f = r.render(0.0)
    img = f.images[0]
    m = detect_dots(img)
    sat = img >= 254
    assert sat.sum() > 500  # the scene does have glare
    for u, v in m.uv[m.ok]:
        x, y = round(u), round(v)
        assert not sat[y - 4 : y + 5, x - 4 : x + 5].any()
    # a dot inside the glare patch, asked for directly, is reported saturated
    ys, xs = np.nonzero(sat)
    probe = np.array([[xs[len(xs) // 2], ys[len(ys) // 2]]], dtype=float)
    assert refine_dots(img, probe).reason[0] == SATURATED


def test_dust_and_bubbles_never_give_a_wrong_centre():
    r = renderer(optics=Optics(spot_mm=0.9, blur_px=0.8, dust=25, bubbles=25), seed=6)
    f = r.render(0.0)
    truth = f.uv[0].reshape(-1, 2)
    m = detect_dots(f.images[0])
    uv = m.uv[m.ok]
    hit, _, d = matched(uv, truth, tol=3.0)
    # accepted detections near a dot are accurate (a dot half under a dust shadow may keep a ≤ 0.3 px bias in
    # about 1 of 1000 cases); detections away from dots are isolated specks that the grid step rejects
    assert np.all(d[hit] < 0.3)
    assert (d[hit] > 0.15).mean() <= 0.001
    clean = f.visible[0].ravel()
    got = np.zeros(len(truth), dtype=bool)
    got[cKDTree(uv).query(truth)[0] < 0.15] = True
    assert got[clean].mean() > 0.99


def test_border_dots_are_rejected():
    r = renderer(seed=7)
    f = r.render(0.0)
    img = f.images[0]
    pts = np.array([[2.0, 300.0], [img.shape[1] - 3.0, 100.0], [500.0, 1.0]])
    assert np.all(refine_dots(img, pts).reason == BORDER)


def test_sixteen_bit_images_give_the_same_centres():
    r8 = renderer(seed=8)
    r16 = renderer(seed=8, optics=Optics(spot_mm=0.9, blur_px=0.8, bit_depth=16))
    f8, f16 = r8.render(0.0), r16.render(0.0)
    assert f16.images[0].dtype == np.uint16
    m8, m16 = detect_dots(f8.images[0]), detect_dots(f16.images[0])
    assert abs(int(m8.ok.sum()) - int(m16.ok.sum())) <= 2
    truth = f16.uv[0].reshape(-1, 2)
    hit, _, d = matched(m16.uv[m16.ok], truth)
    assert hit.all() and d.max() < 0.1


def test_bad_images_are_refused():
    with pytest.raises(DetectionError, match="2-D"):
        detect_dots(np.zeros((10, 10, 3), dtype=np.uint8))
    with pytest.raises(DetectionError, match="float32"):
        detect_dots(np.zeros((10, 10), dtype=np.float32))


@pytest.mark.parametrize(
    "scene",
    ["full-rig", "dust-bubbles-glare", "sixteen-bit"],
)
def test_compiled_detector_equals_the_numpy_reference(scene):
    """The compiled kernels (pipeline/stereo/kernels.py) give today's numpy results: every reason code and every
    accepted centre within 1e-3 px, for windows on the dots, off by up to 1.5 px, on specks and at the border."""
    from tankside.pipeline.stereo.detection import DetectorConfig, _refine_numpy

    if scene == "full-rig":
        r = FlumeRenderer(seed=12)
    elif scene == "dust-bubbles-glare":
        r = renderer(optics=Optics(spot_mm=0.9, blur_px=0.8, dust=25, bubbles=25, glare=2), seed=13)
    else:
        r = renderer(optics=Optics(spot_mm=0.9, blur_px=0.8, bit_depth=16), seed=14)
    f = r.render(0.07)
    rng = np.random.default_rng(2)
    checked = 0
    for k, img in enumerate(f.images):
        truth = f.uv[k].reshape(-1, 2)
        h, w = img.shape
        specks = rng.uniform([0, 0], [w, h], (200, 2))  # background, specks, glare and the border
        starts = np.concatenate([truth + rng.uniform(-1.5, 1.5, truth.shape), specks, [[np.nan, 3.0], [2.0, 2.0]]])
        free = _refine_numpy(img, starts, consistency=False)
        ref = (1.05 * float(np.median(free.sigma[free.ok])), 0.9 * float(np.median(free.flux[free.ok])))
        for kw in ({}, {"reference": ref}, {"consistency": False}):
            new = refine_dots(img, starts, **kw)
            old = _refine_numpy(img, starts, **kw)
            np.testing.assert_array_equal(new.reason, old.reason)
            ok = new.ok
            assert ok.sum() > 0.5 * len(truth)
            assert np.abs(new.uv[ok] - old.uv[ok]).max() < 1e-3
            np.testing.assert_allclose(new.sigma[ok], old.sigma[ok], atol=1e-3)
            np.testing.assert_allclose(new.flux[ok], old.flux[ok], rtol=1e-4)
            checked += int(ok.sum())
        cfg = DetectorConfig(weight_sigma_px=1.5, iterations=3)  # a fixed weight and more iterations
        new, old = refine_dots(img, starts, cfg), _refine_numpy(img, starts, cfg)
        np.testing.assert_array_equal(new.reason, old.reason)
        assert np.abs(new.uv[new.ok] - old.uv[old.ok]).max() < 1e-3
    assert checked > 1000


def test_a_dot_on_a_sloping_background_is_rejected_as_a_misfit():
    """A dot on the edge of a dust shadow or a bubble's halo: its background slopes across the window and pulls
    the centroid.  The gradient left after the fitted spot rejects it; the same dots on a flat background pass."""
    from tankside.pipeline.stereo.detection import MISFIT, DetectorConfig

    rng = np.random.default_rng(4)
    yy, xx = np.mgrid[0:200, 0:400].astype(np.float64)
    centres = np.array([[30.0 + 20 * i + 0.3 * (i % 3), 100.0 - 0.2 * (i % 4)] for i in range(18)])
    spots = sum(150 * np.exp(-((xx - u) ** 2 + (yy - v) ** 2) / (2 * 1.2**2)) for u, v in centres)
    flat = 30 + spots + rng.normal(0, 3, xx.shape)
    slope = flat + np.where(xx > 200, 4.0 * (yy - 100), 0.0)  # 4 DN/px across the right half's dots
    for image, expect_misfit in ((flat, False), (slope, True)):
        img = np.clip(np.rint(image), 0, 255).astype(np.uint8)
        m = refine_dots(img, centres, DetectorConfig())
        right = centres[:, 0] > 200
        assert (m.reason[~right] == 0).all()
        assert (m.reason[right] == MISFIT).all() if expect_misfit else (m.reason[right] == 0).all(), m.reason
    off = refine_dots(np.clip(np.rint(slope), 0, 255).astype(np.uint8), centres, DetectorConfig(max_gradient=0.0))
    assert (off.reason[~right] == 0).all() and (off.reason[right] == 0).sum() >= 7  # 0 turns the test off
