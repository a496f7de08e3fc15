"""The joint start of the follower poses (`factor`: affine factorization + linear known-rotation
solve), the bundle's centroid pivot, and the single-diver scene they fix; the summed-area SSIM
box sums."""

import cv2
import numpy as np
from test_relpose_association import K, _follower_pose, _people, _project

from app.systems.relative_pose import geometry as geo
from app.systems.relative_pose.factor import _D, choose_views, factorize_rotations, joint_start, solve_known_rotations
from app.systems.relative_pose.joint import bundle_adjust_fixed
from app.systems.relative_pose.pipeline import RelativePoseEstimator, StereoCalibration
from app.systems.relative_pose.ssim import box_sum, box_sum_adjoint


def _rot(rng, scale=1.0):
    return cv2.Rodrigues(rng.normal(0, scale, 3))[0]


def _angle(Ra, Rb):
    return geo.rotation_error_deg(Ra, Rb)


def test_factorization_recovers_orthographic_rotations_up_to_the_necker_reversal():
    rng = np.random.default_rng(0)
    X = rng.normal(0, 1, (12, 3))
    Rs = [np.eye(3)] + [_rot(rng) for _ in range(4)]
    obs = [0.3 * (X @ R.T)[:, :2] + rng.normal(0, 1, 2) for R in Rs]  # scaled orthographic views
    got = factorize_rotations(obs)
    assert got is not None and np.allclose(got[0], np.eye(3))
    direct = max(_angle(g, R) for g, R in zip(got[1:], Rs[1:]))
    flipped = max(_angle(_D @ g @ _D, R) for g, R in zip(got[1:], Rs[1:]))
    assert min(direct, flipped) < 1e-6


def test_factorization_rejects_degenerate_points():
    collinear = np.c_[np.arange(6.0), 2 * np.arange(6.0), np.zeros(6)]
    rng = np.random.default_rng(1)
    obs = [(collinear @ _rot(rng).T)[:, :2] for _ in range(3)]
    assert factorize_rotations(obs) is None


def _views(X, Ts):
    oc, op, uv = [], [], []
    for c, T in enumerate(Ts):
        oc += [c] * len(X)
        op += list(range(len(X)))
        uv += list(geo.project(K, T, X))
    return np.array(oc), np.array(op), np.array(uv)


def test_known_rotation_solve_is_exact_without_noise():
    """Structure and follower translations from exact pixels and rotations (Schur-complement solve)."""
    X = _people(2, seed=3).reshape(-1, 3)
    T_lr = np.eye(4)
    T_lr[0, 3] = 0.2
    Ts = [np.eye(4), geo.invert(T_lr)] + [geo.invert(_follower_pose(a)) for a in (40.0, 100.0)]
    oc, op, uv = _views(X, Ts)
    sol = solve_known_rotations([T[:3, :3] for T in Ts], {0: np.zeros(3), 1: Ts[1][:3, 3]}, [K] * 4, oc, op, uv, len(X))
    assert sol is not None
    Xs, ts = sol
    assert np.allclose(Xs, X, atol=1e-6)
    for t, T in zip(ts[2:], Ts[2:]):
        assert np.allclose(t, T[:3, 3], atol=1e-6)


def test_choose_views_keeps_the_followers_with_common_joints():
    seen = {0: set(range(10)), 1: set(range(2, 12)), 2: set(range(3, 14)), 3: {0, 1, 2}}
    views, common = choose_views(seen, min_points=6)
    assert 3 not in views and set(views) <= {0, 1, 2} and len(views) >= 2
    assert len(common) >= 6 and all(k in seen[v] for v in views for k in common)


def _single_diver_scene(noise, seed):
    """One diver (18 joints, 1.8 m) at 5 m; stereo baseline 0.2 m; followers orbiting at 40–130°."""
    X = _people(1, seed=seed)
    T_lr = np.eye(4)
    T_lr[0, 3] = 0.2
    poses = [
        _follower_pose(a, dist=d) for a, d in ((40.0, 5.0), (-60.0, 6.0), (85.0, 7.0), (-110.0, 6.5), (130.0, 8.0))
    ]
    rng = np.random.default_rng(seed)

    def noisy(kp):
        return (kp + rng.normal(0, noise, kp.shape)).astype(np.float32)

    kps = {
        "leader_left": noisy(_project(X, np.eye(4))),
        "leader_right": noisy(_project(X, T_lr)),
        "followers": [noisy(_project(X, T)) for T in poses],
    }
    return X, T_lr, poses, kps


def test_joint_start_lands_in_the_bundles_basin_for_one_diver():
    X, T_lr, poses, kps = _single_diver_scene(1.0, seed=4)
    kl = {(0, j): kps["leader_left"][0, j].astype(float) for j in range(18)}
    kr = {(0, j): kps["leader_right"][0, j].astype(float) for j in range(18)}
    fol = {f: {(0, j): kps["followers"][f][0, j].astype(float) for j in range(18)} for f in range(len(poses))}
    cands = joint_start(kl, kr, fol, K, K, T_lr, {f: K for f in fol})
    assert len(cands) == 2
    errs = [max(_angle(geo.invert(T)[:3, :3], poses[f][:3, :3]) for f, T in c[0].items()) for c in cands]
    assert min(errs) < 25.0  # weak perspective + 1 px noise: a start, not the answer


def test_bundle_pivot_converges_along_the_orbit_of_a_single_diver():
    """A follower moved 12° along its orbit around one diver: LM about the points' centroid is back in
    a few iterations (about the camera centre it crawled, ≥ 100 iterations)."""
    X = _people(1, seed=5).reshape(-1, 3)
    T_lr = np.eye(4)
    T_lr[0, 3] = 0.2
    T_true = [geo.invert(_follower_pose(a)) for a in (50.0, 100.0)]
    Ts = [np.eye(4), geo.invert(T_lr)] + T_true
    oc, op, uv = _views(X, Ts)
    init = Ts[:2] + [geo.invert(_follower_pose(a)) for a in (62.0, 88.0)]
    ba = bundle_adjust_fixed(init, X, oc, op, uv, [K] * 4, n_fixed=2, iterations=30)
    assert ba.rmse_after < 1e-3 and ba.iterations < 30
    for T, T0 in zip(ba.T_cams[2:], T_true):
        assert _angle(T[:3, :3], T0[:3, :3]) < 1e-3


def test_single_diver_scene_is_solved_with_noisy_keypoints():
    """One diver seen by the stereo leader and five followers, σ = 1 px: every follower posed, a few
    degrees off at most (the bench's 1-diver scenes failed 94 % before the joint start and pivot;
    this constructed scene — a standing skeleton, all 18 joints seen — is easier than those)."""
    img = np.random.default_rng(6).integers(0, 255, (480, 640, 3)).astype(np.uint8)
    worst = []
    for seed in (7, 8):
        X, T_lr, poses, kps = _single_diver_scene(1.0, seed=seed)
        res = RelativePoseEstimator(refine=False).estimate(
            img, StereoCalibration(K, K, T_lr, [K]), [img] * len(poses), leader_right=img, keypoints=kps
        )
        assert "joint_start" in res.stage_ms
        for fe, T in zip(res.followers, poses):
            assert fe.ok, fe.error
            worst.append(_angle(fe.T_leader_follower[:3, :3], T[:3, :3]))
    assert np.median(worst) < 4.0 and max(worst) < 7.0, worst
    assert RelativePoseEstimator(refine=False, joint_start=False).joint_start is False


def test_box_sums_match_the_padded_reference_and_are_adjoint():
    rng = np.random.default_rng(9)
    a = rng.normal(size=(2, 3, 13, 11))
    m = rng.normal(size=(2, 3, 6, 4))
    c = np.pad(np.cumsum(np.cumsum(a, -1), -2), [(0, 0), (0, 0), (1, 0), (1, 0)])
    ref = c[..., 8:, 8:] - c[..., :-8, 8:] - c[..., 8:, :-8] + c[..., :-8, :-8]
    assert np.allclose(box_sum(a, 8), ref)
    assert np.isclose((box_sum(a, 8) * m).sum(), (a * box_sum_adjoint(m, 8)).sum())


def test_pnp_on_a_degenerate_point_set_fails_cleanly():
    X = np.tile([[0.1, 0.2, 5.0]], (8, 1))  # SQPnP asserts on coincident points
    x = geo.project(K, np.eye(4), X)
    r = geo.solve_pnp(X, x, K)
    assert not r.ok and r.reason
    X[0, 0] = np.nan
    assert not geo.solve_pnp(X, x, K).ok
