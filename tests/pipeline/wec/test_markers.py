"""Marker tracking on virtual-flume renders of markers moving on known trajectories; rigid-body poses."""

from __future__ import annotations

import numpy as np
import pytest
from tankside.pipeline.errors import MarkerError
from tankside.pipeline.flume.render import FlumeRenderer, Optics
from tankside.pipeline.flume.scene import CameraSpec, FlumeScene
from tankside.pipeline.wec.markers import CLOSE, MEASURED, epipolar_distance, fundamental_matrix, track_markers
from tankside.pipeline.wec.rigid_body import angles_from_rotation, kabsch, rigid_body_poses, rotation_from_angles

MARKER_OPTICS = Optics(spot_mm=1.0)  # sticker markers: σ ≈ 2.7 px at 2 m on the full rig
BODY = np.array([[0.0, 0.0, 60.0], [45.0, 12.0, 60.0], [-25.0, 40.0, 55.0], [12.0, -38.0, 65.0]])


def _small_scene() -> FlumeScene:
    """The default rig's geometry (≈ 2 m, focal 5000 px) cropped to 640×480 to keep renders fast."""
    specs = [CameraSpec(position_mm=(-150.0, y, 1950.0), image_size=(640, 480)) for y in (-400.0, 400.0)]
    return FlumeScene(cameras=specs)


def _render(r: FlumeRenderer, truth: np.ndarray, present: np.ndarray | None = None) -> list[tuple[np.ndarray, ...]]:
    out = []
    for i, p in enumerate(truth):
        f = r.render_points(p[None], None if present is None else present[i][None])
        out.append((f.images[0], f.images[1]))
    return out


def _identity(tracks_xyz0: np.ndarray, truth0: np.ndarray) -> np.ndarray:
    d = np.linalg.norm(tracks_xyz0[:, None] - truth0[None], axis=2)
    order = d.argmin(axis=1)
    assert len(set(order.tolist())) == len(order)
    return order


def _body_motion(t: float) -> tuple[np.ndarray, float]:
    pitch = np.deg2rad(8.0) * np.sin(2 * np.pi * 0.7 * t)
    R = rotation_from_angles(0.0, pitch, 0.0)
    return BODY @ R.T + np.array([0.0, 0.0, 20.0 * np.sin(2 * np.pi * 0.7 * t + 0.3)]), pitch


def test_rigid_body_tracking_accuracy_default_rig() -> None:
    """Default geometry (2048×1536, ≈ 2 m, noise σ = 2 DN): 3D RMSE < 0.05 mm, no swap, pitch recovered."""
    r = FlumeRenderer(scene=FlumeScene(), optics=MARKER_OPTICS, seed=1)
    assert r.optics.noise_dn == 2.0 and r.rig.cameras[0].image_size == (2048, 1536)
    motion = [_body_motion(i / 100.0) for i in range(30)]
    truth = np.array([m[0] for m in motion])
    tr = track_markers(_render(r, truth), r.rig, fps=100.0, n_markers=4)
    order = _identity(tr.xyz[0], truth[0])
    assert tr.measured.all()
    err = np.linalg.norm(tr.xyz - truth[:, order], axis=2)
    rmse = float(np.sqrt(np.mean(err**2)))
    print(
        f"\n3D marker tracking RMSE {rmse * 1000:.1f} µm (max {err.max() * 1000:.1f} µm), "
        f"median residual {np.median(tr.residual_px):.4f} px"
    )
    assert rmse < 0.05
    assert np.nanmax(err) < 0.15
    poses = rigid_body_poses(tr.xyz)
    pitch_true = np.array([m[1] for m in motion])
    pitch_err = np.degrees(poses.angles[:, 1] - (pitch_true - pitch_true[0]))
    # Expected noise: √2 σ_z / √Σx² ≈ 1.4 · 0.03 mm / 53 mm ≈ 0.05° per frame (markers ±45 mm apart).
    print(f"pitch error RMS {np.sqrt(np.mean(pitch_err**2)):.4f}°, max {np.max(np.abs(pitch_err)):.4f}°")
    assert np.sqrt(np.mean(pitch_err**2)) < 0.06 and np.max(np.abs(pitch_err)) < 0.15  # degrees
    assert np.nanmax(poses.residual_mm) < 0.1


@pytest.mark.parametrize(
    "layout",
    [
        "side_by_side",  # same height, 4 mm apart across the flume: spots merge in both cameras
        "over_under",  # 12 mm apart in height, crossing through each other's line of sight
    ],
)
def test_crossing_markers_never_swap(layout: str) -> None:
    r = FlumeRenderer(scene=_small_scene(), optics=MARKER_OPTICS, seed=2)

    def pts(t: float) -> np.ndarray:
        x = 30.0 * np.cos(2 * np.pi * 0.5 * t)
        if layout == "side_by_side":
            return np.array([[x, 2.0, 50.0], [-x, -2.0, 50.0], [0.0, 25.0, 50.0]])
        return np.array([[x, 0.0, 50.0], [-x, 0.0, 62.0], [0.0, 25.0, 50.0]])

    truth = np.array([pts(i / 100.0) for i in range(110)])  # the pair crosses at t = 0.5 s
    tr = track_markers(_render(r, truth), r.rig, fps=100.0)
    order = _identity(tr.xyz[0], truth[0])
    err = np.linalg.norm(tr.xyz - truth[:, order], axis=2)
    measured = tr.status == MEASURED
    assert np.all(np.isfinite(err[measured])) and np.all(np.isnan(tr.xyz[~measured]))
    assert err[measured].max() < 0.15  # every measured point is its own marker's, before and after
    assert (tr.status == CLOSE).any()  # the crossing was seen and bridged by prediction
    assert measured[-30:].all()  # ...and every marker is back after it
    assert measured.mean() > 0.9


def test_gap_is_nan_then_reacquired() -> None:
    r = FlumeRenderer(scene=_small_scene(), optics=MARKER_OPTICS, seed=3)
    t = np.arange(80) / 100.0
    truth = np.stack(
        [
            np.stack([20 * np.sin(2 * np.pi * 0.6 * t), np.zeros_like(t), 50 + 0 * t], 1),
            np.stack([-10 + 0 * t, 30 + 5 * np.sin(2 * np.pi * 0.6 * t), 55 + 0 * t], 1),
        ],
        axis=1,
    )
    present = np.ones((80, 2), dtype=bool)
    present[20:50, 0] = False  # hidden for 30 frames, longer than max_gap_frames = 20
    tr = track_markers(_render(r, truth, present), r.rig, fps=100.0)
    order = _identity(tr.xyz[0], truth[0])
    k = int(np.flatnonzero(order == 0)[0])
    assert np.all(np.isnan(tr.xyz[20:50, k]))  # never filled
    back = np.isfinite(tr.xyz[:, k, 0])
    assert back[55:].all()
    err = np.linalg.norm(tr.xyz - truth[:, order], axis=2)
    assert np.nanmax(err) < 0.15


def test_epipolar_ambiguity_refused_and_first_match_by_hand() -> None:
    r = FlumeRenderer(scene=_small_scene(), optics=MARKER_OPTICS, seed=4)
    truth = np.array([[[0.0, -20.0, 50.0], [0.0, 25.0, 50.0]]] * 3)  # same X: one epipolar plane
    frames = _render(r, truth)
    with pytest.raises(MarkerError, match="ambiguous"):
        track_markers(frames, r.rig)
    uv = np.stack([np.stack([cam.project(p) for cam in r.rig.cameras]) for p in truth[0]])  # (N, cam, 2)
    tr = track_markers(frames, r.rig, initial_uv=uv + 1.5)
    assert np.allclose(tr.xyz, truth, atol=0.1)


def test_marker_count_checked() -> None:
    r = FlumeRenderer(scene=_small_scene(), optics=MARKER_OPTICS, seed=5)
    frames = _render(r, np.array([[[0.0, 0.0, 50.0], [20.0, 10.0, 50.0]]]))
    with pytest.raises(MarkerError, match="expected 3"):
        track_markers(frames, r.rig, n_markers=3)


def test_epipolar_distance_zero_for_true_pairs() -> None:
    rig = FlumeScene().rig()
    X = np.array([[0.0, 0.0, 0.0], [100.0, -50.0, 30.0], [-80.0, 60.0, -20.0]])
    u0, u1 = rig.cameras[0].project(X), rig.cameras[1].project(X)
    d = epipolar_distance(fundamental_matrix(rig.cameras[0].P, rig.cameras[1].P), u0, u1)
    assert np.all(np.diag(d) < 1e-6)
    assert d[0, 1] > 5 and d[1, 2] > 5


def test_kabsch_and_angles() -> None:
    rng = np.random.default_rng(0)
    body = rng.normal(0, 50, (5, 3))
    R = rotation_from_angles(0.3, -0.2, 1.1)
    assert np.allclose(angles_from_rotation(R), [0.3, -0.2, 1.1])
    world = body @ R.T + [10.0, -5.0, 200.0]
    R2, t2, res = kabsch(body, world)
    assert np.allclose(R2, R) and np.allclose(t2, [10.0, -5.0, 200.0]) and res < 1e-9
    with pytest.raises(MarkerError, match="collinear"):
        kabsch(np.outer(np.arange(4.0), [1, 2, 3]), np.outer(np.arange(4.0), [1, 2, 3]))
    xyz = np.stack([world, world]).copy()
    xyz[1, :3] = np.nan  # two of five left: no pose
    poses = rigid_body_poses(xyz, body=body)
    assert np.allclose(poses.angles[0], [0.3, -0.2, 1.1]) and np.all(np.isnan(poses.angles[1]))


def test_angle_zero_first_last_mean() -> None:
    """The pose taken as zero: first or last fully measured frame exactly; the mean pose of an oscillation about
    its equilibrium to first order (a regular pitch of 3° about level: the mean-pose angles are the pitch itself)."""
    from tankside.pipeline.flume.body import PitchingBody

    decay = PitchingBody(motion="decay", release_s=0.0)
    t = np.arange(300) / 100.0
    xyz = np.array([decay.markers(ti) for ti in t])
    xyz[0, 1] = np.nan  # frame 0 incomplete: "first" is frame 1
    theta = decay.pitch_rad(t)
    first = rigid_body_poses(xyz, zero="first").angles[:, 1]
    last = rigid_body_poses(xyz, zero="last").angles[:, 1]
    assert np.allclose(first[1:], theta[1:] - theta[1], atol=1e-9)
    assert np.allclose(last[1:], theta[1:] - theta[-1], atol=1e-9)
    regular = PitchingBody(motion="regular", amplitude_deg=3.0, freq_hz=1.0, start_s=-5.0)  # fully ramped up
    xyz = np.array([regular.markers(ti) for ti in t])  # three whole periods
    mean = rigid_body_poses(xyz, zero="mean").angles[:, 1]
    assert np.max(np.abs(mean - regular.pitch_rad(t))) < np.deg2rad(0.01)
    with pytest.raises(MarkerError, match="angle zero 'middle' must be one of first, last, mean"):
        rigid_body_poses(xyz, zero="middle")
