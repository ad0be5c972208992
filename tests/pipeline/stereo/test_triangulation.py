import numpy as np
import pytest
from flume_scenes import renderer
from tankside.pipeline.errors import TriangulationError
from tankside.pipeline.stereo.triangulation import triangulate


def test_exact_points_are_recovered_with_zero_residual():
    rig = renderer().rig
    X = np.random.default_rng(0).uniform([-250, -120, -30], [250, 120, 30], (500, 3))
    X_hat, res = triangulate([c.P for c in rig.cameras], [c.project(X) for c in rig.cameras])
    np.testing.assert_allclose(X_hat, X, atol=1e-7)
    assert res.max() < 1e-7


def test_refinement_reduces_residual_and_mismatches_show():
    rig = renderer().rig
    rng = np.random.default_rng(1)
    X = rng.uniform([-250, -120, -30], [250, 120, 30], (300, 3))
    uv = [c.project(X) + rng.normal(0, 0.3, (300, 2)) for c in rig.cameras]
    _, r_lin = triangulate([c.P for c in rig.cameras], uv, refine=False)
    _X_gn, r_gn = triangulate([c.P for c in rig.cameras], uv, refine=True)
    assert r_gn.mean() <= r_lin.mean() + 1e-9
    swapped = [uv[0], np.roll(uv[1], 1, axis=0)]  # wrong correspondences
    _, r_bad = triangulate([c.P for c in rig.cameras], swapped)
    assert np.median(r_bad) > 20 * np.median(r_gn)


def test_points_seen_by_one_camera_are_nan():
    rig = renderer().rig
    X = np.array([[0.0, 0.0, 0.0], [10.0, 5.0, 1.0]])
    uv = [c.project(X) for c in rig.cameras]
    uv[1][1] = np.nan
    X_hat, res = triangulate([c.P for c in rig.cameras], uv)
    assert np.isfinite(X_hat[0]).all() and np.isnan(X_hat[1]).all() and np.isnan(res[1])
    with pytest.raises(TriangulationError):
        triangulate([rig[0].P], [uv[0]])


def test_compiled_two_camera_path_equals_the_batched_numpy_form():
    """triangulate() runs a compiled kernel for two cameras without refinement: same X and residual."""
    from tankside.pipeline.stereo.triangulation import _triangulate_numpy

    rig = renderer().rig
    rng = np.random.default_rng(3)
    X = rng.uniform([-250, -120, -30], [250, 120, 30], (400, 3))
    uv = [c.project(X) + rng.normal(0, 0.2, (400, 2)) for c in rig.cameras]
    P = [c.P for c in rig.cameras]
    X_new, r_new = triangulate(P, uv, refine=False)
    X_old, r_old = _triangulate_numpy(np.stack(P), uv, False, 1)
    np.testing.assert_allclose(X_new, X_old, atol=1e-9)
    np.testing.assert_allclose(r_new, r_old, atol=1e-9)
    assert r_new.mean() > 0.05  # the noise shows in the residual: the comparison is not between zeros
