import numpy as np
import pytest
from flume_scenes import renderer, small_cameras
from tankside.pipeline.errors import GridError
from tankside.pipeline.flume.scene import Projector
from tankside.pipeline.flume.surfaces import Still
from tankside.pipeline.stereo.detection import detect_dots
from tankside.pipeline.stereo.grid import assign_nodes, fit_grid


def indexed(r, frame, cam):
    """Detect, back-project and index one camera's dots; return (row, col, truth row, truth col)."""
    m = detect_dots(frame.images[cam])
    uv = m.uv[m.ok]
    xy = r.rig[cam].pixels_to_plane(uv)
    return uv, xy


def truth_index(frame, cam, uv):
    t = frame.uv[cam].reshape(-1, 2)
    d = np.linalg.norm(t[None, :, :] - uv[:, None, :], axis=2)
    k = d.argmin(axis=1)
    cols = frame.uv.shape[2]
    return k // cols, k % cols, d.min(axis=1)


@pytest.mark.parametrize(
    "cams, proj",
    [
        (small_cameras(), Projector()),
        (small_cameras(roll_deg=35.0), Projector(roll_deg=-20.0)),  # in-plane rotation of cameras and pattern
        (small_cameras(roll_deg=90.0), Projector()),  # rows run down the image: sort-by-y would fail
        (small_cameras(oblique=True), Projector(position_mm=(-300.0, -250.0, 1300.0))),  # strong perspective
    ],
    ids=["level", "rotated", "quarter-turn", "oblique"],
)
def test_same_index_as_the_pattern_in_both_cameras(cams, proj):
    r = renderer(surface=Still(), cameras=cams, projector=proj)
    f = r.render(0.0)
    uv0, xy0 = indexed(r, f, 0)
    uv1, xy1 = indexed(r, f, 1)
    model = fit_grid(xy0, 27, 50, extra=xy1)
    assert not model.partial
    for cam, uv, xy in ((0, uv0, xy0), (1, uv1, xy1)):
        row, col, _ = assign_nodes(model, xy)
        tr, tc, _d = truth_index(f, cam, uv)
        ok = row >= 0
        assert ok.mean() > 0.99
        np.testing.assert_array_equal(row[ok], tr[ok])
        np.testing.assert_array_equal(col[ok], tc[ok])


def test_missing_dots_do_not_shift_indices():
    holes = (*tuple((r, c) for r in range(0, 27, 4) for c in range(3, 50, 7)), (13, 25), (13, 26), (14, 25))
    r = renderer(surface=Still(), projector=Projector(missing=holes))
    f = r.render(0.0)
    uv, xy = indexed(r, f, 0)
    model = fit_grid(xy, 27, 50)
    row, col, _ = assign_nodes(model, xy)
    tr, tc, _ = truth_index(f, 0, uv)
    assert (row >= 0).all()
    np.testing.assert_array_equal(row, tr)
    np.testing.assert_array_equal(col, tc)
    assert not {(a, b) for a, b in zip(row, col, strict=True)} & set(holes)


def test_a_partial_grid_is_refused_unless_allowed():
    cams = small_cameras()
    # Both cameras look off to −X so that the last columns fall outside both images.
    for c in cams:
        c.target_mm = (-180.0, 0.0, 0.0)
    r = renderer(surface=Still(), cameras=cams)
    f = r.render(0.0)
    assert not f.visible[:, :, -1].any() and f.visible[:, :, 0].any()
    _, xy0 = indexed(r, f, 0)
    _, xy1 = indexed(r, f, 1)
    with pytest.raises(GridError, match="not seen whole"):
        fit_grid(xy0, 27, 50, extra=xy1)
    assert fit_grid(xy0, 27, 50, allow_partial=True, extra=xy1).partial


def test_wrong_grid_size_and_bad_input_are_refused():
    r = renderer(surface=Still())
    f = r.render(0.0)
    _, xy = indexed(r, f, 0)
    with pytest.raises(GridError, match="more than the expected"):
        fit_grid(xy, 20, 40)
    with pytest.raises(GridError, match="not square"):
        fit_grid(xy, 27, 27)
    with pytest.raises(GridError, match="only 3 dots"):
        fit_grid(xy[:3], 27, 50)


def test_spurious_points_between_nodes_get_no_index():
    r = renderer(surface=Still())
    f = r.render(0.0)
    _, xy = indexed(r, f, 0)
    model = fit_grid(xy, 27, 50)
    between = (xy[:50] + xy[1:51]) / 2  # halfway between neighbouring dots
    row, _col, _ = assign_nodes(model, np.concatenate([xy, between]))
    assert (row[len(xy) :] == -1).all()
    # two points on the same node: only the nearer keeps it
    row, _, _ = assign_nodes(model, np.concatenate([xy[:1], xy[:1] + 0.5]))
    assert list(row >= 0) == [True, False]


@pytest.mark.parametrize("n", [3, 7, 1350, 6000])
def test_nearest_neighbours_equal_a_kd_tree(n):
    """grid.nearest_neighbours (brute force in blocks, no scipy.spatial import) = cKDTree.query, and the
    detector's duplicate sweep = the second members of cKDTree.query_pairs."""
    from scipy.spatial import cKDTree
    from tankside.pipeline.stereo.grid import nearest_neighbours
    from tankside.pipeline.stereo.kernels import later_of_close_pairs

    rng = np.random.default_rng(n)
    xy = rng.uniform(0, 40.0 * np.sqrt(n), (n, 2))
    d0, i0 = cKDTree(xy).query(xy, k=5)
    d1, i1 = nearest_neighbours(xy, 5)
    np.testing.assert_array_equal(i1, i0)
    np.testing.assert_allclose(d1, d0, rtol=1e-12)
    r = 8.0
    pairs = cKDTree(xy).query_pairs(r, output_type="ndarray")
    expect = np.zeros(n, dtype=bool)
    expect[pairs[:, 1]] = True
    assert expect.any() or n < 10
    np.testing.assert_array_equal(later_of_close_pairs(xy, r), expect)
