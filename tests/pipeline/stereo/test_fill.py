import numpy as np
from tankside.pipeline.stereo.fill import fill_missing


def test_fills_single_holes_from_neighbours_and_flags_them():
    z = np.add.outer(np.arange(5.0), 10 * np.arange(6.0))  # planar field: neighbour mean is exact
    holes = [(2, 3), (0, 0), (4, 5)]
    zz = z.copy()
    for h in holes:
        zz[h] = np.nan
    filled, mask = fill_missing(zz)
    assert mask.sum() == 3 and all(mask[h] for h in holes)
    np.testing.assert_allclose(filled[2, 3], z[2, 3])
    assert np.isfinite(filled).all()
    np.testing.assert_array_equal(filled[~mask], z[~mask])  # measured values untouched


def test_points_and_time_axis_and_wide_holes():
    p = np.random.default_rng(0).random((4, 6, 7, 3))
    p[:, 2:5, 2:5] = np.nan  # 3×3 hole
    _one, m1 = fill_missing(p, points=True, passes=1)
    assert m1[:, 3, 3].sum() == 0 and m1[:, 2, 2].all()
    full, m2 = fill_missing(p, points=True, passes=3)
    assert m2[:, 2:5, 2:5].all() and np.isfinite(full).all()
    assert not m2[:, 0, 0].any()
