"""Multi-cue association (SSIM + shape + geometry + temporal, one Hungarian) on constructed scenes
with known identities, incl. look-alikes whose SSIM is swapped; the multi-view bundle; the full
multi-cue pipeline on exact key-points."""

import cv2
import numpy as np
import pytest

from app.systems.relative_pose import associate as A
from app.systems.relative_pose import geometry as geo
from app.systems.relative_pose.joint import bundle_adjust_fixed, pose_from_essential_scaled, stereo_scale
from app.systems.relative_pose.pipeline import RelativePoseEstimator, StereoCalibration

K = np.array([[460.0, 0, 320], [0, 460.0, 240], [0, 0, 1]])
# a standing skeleton (OpenPose-18, metres, person frame: x right, y down, z toward the camera)
TEMPLATE = np.array(
    [
        [0, -0.75, -0.1],
        [0, -0.55, 0],
        [-0.2, -0.55, 0],
        [-0.3, -0.25, 0.05],
        [-0.3, 0.0, 0.15],
        [0.2, -0.55, 0],
        [0.3, -0.25, 0.05],
        [0.3, 0.0, 0.15],
        [-0.12, 0.0, 0],
        [-0.12, 0.45, 0.05],
        [-0.12, 0.9, 0],
        [0.12, 0.0, 0],
        [0.12, 0.45, -0.05],
        [0.12, 0.9, 0],
        [-0.04, -0.8, -0.12],
        [0.04, -0.8, -0.12],
        [-0.09, -0.78, -0.05],
        [0.09, -0.78, -0.05],
    ]
)


def _rot_y(a):
    return cv2.Rodrigues(np.array([0.0, a, 0.0]))[0]


def _people(n, seed=0):
    """Look-alike divers (same skeleton) with their own yaw and arm pose, spread around (0, 0, 5)."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        sk = TEMPLATE.copy()
        sk[[3, 4]] += rng.uniform(-0.2, 0.2, 3)  # arm poses differ per person
        sk[[6, 7]] += rng.uniform(-0.2, 0.2, 3)
        c = np.array([-1.5 + 3.0 * i / max(n - 1, 1), rng.uniform(-0.3, 0.3), 5.0 + rng.uniform(-1.0, 1.0)])
        out.append(sk @ _rot_y(rng.uniform(-0.6, 0.6)).T + c)
    return np.stack(out)


def _follower_pose(angle_deg, focus=(0.0, 0.0, 5.0), dist=6.0):
    """Follower camera orbiting `focus` by `angle_deg` (about the vertical), looking at it."""
    a = np.radians(angle_deg)
    focus = np.asarray(focus, float)
    c = focus + dist * np.array([np.sin(a), 0.1, -np.cos(a)])
    z = (focus - c) / np.linalg.norm(focus - c)
    x = np.cross([0, 1.0, 0], z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return geo.make_T(np.stack([x, y, z], 1), c)  # T_leader_follower


def _project(X, T_leader_cam):
    return geo.project(K, geo.invert(T_leader_cam), X.reshape(-1, 3)).reshape(len(X), 18, 2).astype(np.float32)


def test_hungarian_rejects_over_max_cost_and_counts_unassigned():
    c = np.array([[0.1, 0.9], [0.2, 0.95], [np.nan, np.nan]])
    pairs, total = A.hungarian(c, max_cost=0.7)
    assert pairs == {0: 0}  # row 1 would only get column 1 (0.95 > 0.7): rejected
    assert total == pytest.approx(0.1 + 2 * 0.7)
    comb = A.combine({"a": np.array([[0.0, 1.0]]), "b": np.array([[np.nan, 0.0]])}, {"a": 1.0, "b": 3.0})
    assert comb[0, 0] == pytest.approx(0.0) and comb[0, 1] == pytest.approx(0.25)  # (1·1 + 3·0) / 4


@pytest.mark.parametrize("angle", [60.0, 110.0, 135.0])
def test_geometry_beats_swapped_lookalike_ssim(angle):
    X = _people(4, seed=1)
    kl = _project(X, np.eye(4))
    T_lf = _follower_pose(angle)
    perm = np.array([2, 0, 3, 1])  # follower row i shows leader person perm[i]
    rng = np.random.default_rng(2)
    kf = _project(X[perm], T_lf) + rng.normal(0, 0.7, (4, 18, 2)).astype(np.float32)
    P3 = X + np.random.default_rng(3).normal(0, 0.1, X.shape)  # noisy stereo 3D (10 cm)
    # look-alikes with the appearance evidence swapped: SSIM prefers the wrong person in every row
    ssim_cost = np.full((4, 4), 0.6)
    for i in range(4):
        ssim_cost[i, perm[(i + 1) % 4]] = 0.2
    a = A.associate_follower(kf, kl, P3, K, K, ssim_cost)
    assert a.pairs == {i: int(j) for i, j in enumerate(perm)}
    assert A.rank1(a.cues["ssim"], list(perm)) == (0, 4)  # SSIM alone: every row wrong
    assert A.rank1(a.cues["geometry"], list(perm)) == (4, 4)
    assert a.hypothesis_T is not None
    T = geo.invert(a.hypothesis_T)
    assert geo.rotation_error_deg(T[:3, :3], T_lf[:3, :3]) < 3.0


def test_follower_seeing_a_stranger_leaves_it_unassigned():
    X = _people(3, seed=4)
    stranger = X[1] + np.array([0.0, 0.0, 4.0])  # someone the leader does not see
    kl = _project(X[[0, 2]], np.eye(4))
    T_lf = _follower_pose(70.0)
    kf = _project(np.stack([X[2], stranger, X[0]]), T_lf)
    a = A.associate_follower(kf, kl, X[[0, 2]], K, K, None)
    assert a.pairs == {0: 1, 2: 0}


def test_shape_cue_prefers_the_same_skeleton_under_any_view():
    X = _people(2, seed=5)
    X[1] = TEMPLATE @ _rot_y(0.3).T + [1.0, 0, 6]  # second person: different arm pose
    X[1][[4, 7]] += [[0, -0.5, 0], [0.3, -0.4, 0]]
    kf = _project(X, _follower_pose(120.0))
    c = A.shape_cost(kf, X)
    assert c[0, 0] < 0.05 and c[1, 1] < 0.05
    assert c[0, 1] > 2 * c[0, 0] and c[1, 0] > 2 * c[1, 1]


def test_epipolar_cue_with_known_stereo_calibration():
    X = _people(3, seed=6)
    T_lr = np.eye(4)
    T_lr[0, 3] = 0.2
    kl, kr = _project(X, np.eye(4)), _project(X[::-1], T_lr)
    F = geo.fundamental_from_pose(K, K, geo.invert(T_lr))
    c = A.epipolar_cost(kr, kl, F)
    assert [int(np.argmin(r)) for r in c] == [2, 1, 0]
    assert np.allclose(np.diag(c[:, ::-1]), 0.0, atol=1e-6)


def test_temporal_cue_follows_the_previous_association():
    kf = _project(_people(2, seed=7), _follower_pose(80.0))
    kl = _project(_people(2, seed=7), np.eye(4))
    prev = {"kf": kf + 3.0, "kl": kl - 2.0, "pairs": {0: 1}}  # both moved a few pixels since
    t = A.temporal_cost(kf, kl, prev)
    assert t[0, 1] == 0.0 and t[0, 0] == 1.0  # follower 0 was with leader 1
    assert t[1, 1] == 1.0 and t[1, 0] == 0.5  # leader 1 is taken; (1, 0) unknown
    assert A.temporal_cost(kf, kl, None) is None
    far = {"kf": kf + 200.0, "kl": kl, "pairs": {0: 1}}
    assert np.all(A.temporal_cost(kf, kl, far) == 0.5)  # nobody within the gate


def test_stereo_scale_and_essential_pose_are_exact_without_noise():
    X = _people(3, seed=8).reshape(-1, 3)
    T_lr = np.eye(4)
    T_lr[0, 3] = 0.15
    pr = geo.project(K, geo.invert(T_lr), X)
    assert stereo_scale(X / 3.0, pr, K, geo.invert(T_lr)) == pytest.approx(3.0, rel=1e-9)
    T_lf = _follower_pose(100.0)
    pl, pf = geo.project(K, np.eye(4), X), geo.project(K, geo.invert(T_lf), X)
    T, inl = pose_from_essential_scaled(pl, pf, K, K, pr, K, T_lr)
    assert inl.all()
    assert np.allclose(geo.invert(T), T_lf, atol=1e-5)


def test_bundle_adjust_fixed_recovers_perturbed_followers():
    X = _people(3, seed=9).reshape(-1, 3)
    T_lr = np.eye(4)
    T_lr[0, 3] = 0.2
    T_f = [_follower_pose(a) for a in (50.0, 95.0, 140.0)]
    cams = [np.eye(4), geo.invert(T_lr)] + [geo.invert(T) for T in T_f]
    oc, op, uv = [], [], []
    for c, T in enumerate(cams):
        x = geo.project(K, T, X)
        oc += [c] * len(X)
        op += list(range(len(X)))
        uv += list(x)
    rng = np.random.default_rng(0)
    init = cams[:2] + [
        geo.make_T(cv2.Rodrigues(rng.normal(0, 0.03, 3))[0] @ T[:3, :3], T[:3, 3] + rng.normal(0, 0.2, 3))
        for T in cams[2:]
    ]
    X0 = X + rng.normal(0, 0.15, X.shape)
    ba = bundle_adjust_fixed(init, X0, oc, op, uv, [K] * len(cams), n_fixed=2, iterations=50)
    assert ba.rmse_before > 5 and ba.rmse_after < 1e-4
    for T, T_gt in zip(ba.T_cams[2:], cams[2:]):
        assert np.allclose(T, T_gt, atol=1e-5)
    assert np.allclose(ba.points, X, atol=1e-5)
    assert np.array_equal(ba.T_cams[1], cams[1])  # fixed cameras untouched


def test_multi_cue_pipeline_exact_on_shuffled_followers():
    X = _people(3, seed=10)
    T_lr = np.eye(4)
    T_lr[0, 3] = 0.2
    poses = [_follower_pose(a) for a in (45.0, 90.0, 130.0)]
    perms = [np.array([1, 0, 2]), np.array([2, 1, 0]), np.array([0, 2, 1])]
    img = np.random.default_rng(1).integers(0, 255, (480, 640, 3)).astype(np.uint8)  # no appearance signal
    kps = {
        "leader_left": _project(X, np.eye(4)),
        "leader_right": _project(X, T_lr),
        "followers": [_project(X[p], T) for p, T in zip(perms, poses)],
    }
    cal = StereoCalibration(K, K, T_lr, [K])
    est = RelativePoseEstimator(refine=False)
    res = est.estimate(img, cal, [img] * 3, leader_right=img, keypoints=kps)
    assert set(res.stage_ms) >= {"reid", "association", "pnp", "joint_ba", "total"}
    for fe, p, T in zip(res.followers, perms, poses):
        assert fe.ok, fe.error
        assert {m.follower: m.leader for m in fe.matches} == {i: int(j) for i, j in enumerate(p)}
        assert np.allclose(fe.T_leader_follower, T, atol=1e-4)
        assert set(fe.cues) >= {"ssim", "shape", "geometry", "combined"}
    d = res.as_dict()
    assert d["followers"][0]["association_cues"]["geometry"]


def test_tracking_keeps_the_previous_association():
    X = _people(2, seed=11)
    T_lr = np.eye(4)
    T_lr[0, 3] = 0.2
    img = np.random.default_rng(2).integers(0, 255, (480, 640, 3)).astype(np.uint8)
    kps = {
        "leader_left": _project(X, np.eye(4)),
        "leader_right": _project(X, T_lr),
        "followers": [_project(X[::-1], _follower_pose(80.0))],
    }
    est = RelativePoseEstimator(refine=False, track=True)
    r1 = est.estimate(img, StereoCalibration(K, K, T_lr, [K]), [img], leader_right=img, keypoints=kps)
    assert {m.follower: m.leader for m in r1.followers[0].matches} == {0: 1, 1: 0}
    r2 = est.estimate(img, StereoCalibration(K, K, T_lr, [K]), [img], leader_right=img, keypoints=kps)
    assert "temporal" in r2.followers[0].cues
    assert r2.followers[0].cues["temporal"][0, 1] == 0.0 and r2.followers[0].cues["temporal"][0, 0] == 1.0
    est.reset_tracking()
    r3 = est.estimate(img, StereoCalibration(K, K, T_lr, [K]), [img], leader_right=img, keypoints=kps)
    assert "temporal" not in r3.followers[0].cues
