"""Triangulation, RGB-D, PnP, 8-point F, essential/cheirality and bundle adjustment on exact data."""

import cv2
import numpy as np
import pytest

from app.systems.relative_pose import geometry as geo

K = np.array([[500.0, 0, 320], [0, 500.0, 240], [0, 0, 1]])


def _pose(rvec, t):
    return geo.make_T(cv2.Rodrigues(np.asarray(rvec, float))[0], t)


def _points(n=40, seed=0):
    rng = np.random.default_rng(seed)
    return rng.uniform([-1.5, -1.0, 4.0], [1.5, 1.0, 7.0], (n, 3))


def test_stereo_triangulation_exact_and_epipolar_check():
    X = _points()
    T_lr = np.eye(4)
    T_lr[0, 3] = 0.2
    xl = geo.project(K, np.eye(4), X)
    xr = geo.project(K, geo.invert(T_lr), X)
    Xt, valid, d = geo.triangulate_stereo(K, K, T_lr, xl, xr)
    assert valid.all() and d.max() < 1e-6
    assert np.abs(Xt - X).max() / np.abs(X).max() < 1e-6
    xr_bad = xr.copy()
    xr_bad[0, 1] += 10.0  # off the epipolar line
    _, valid, d = geo.triangulate_stereo(K, K, T_lr, xl, xr_bad, max_epipolar_px=3)
    assert not valid[0] and valid[1:].all() and d[0] == pytest.approx(10.0, rel=1e-6)


def test_rgbd_backprojection():
    X = _points(10)
    depth = np.zeros((480, 640), np.float32)
    x = geo.project(K, np.eye(4), X)
    xi = np.round(x)
    Z = X[:, 2]
    for (u, v), z in zip(xi.astype(int), Z):
        depth[v, u] = z
    Xb, ok = geo.backproject_depth(K, depth, xi, window=0)
    assert ok.all()
    ref = np.c_[(xi[:, 0] - 320) / 500 * Z, (xi[:, 1] - 240) / 500 * Z, Z]
    assert np.abs(Xb - ref).max() < 1e-5


def test_pnp_noiseless_recovers_pose_and_rejects_outliers():
    X = _points(30)
    T_f_l = _pose([0.1, -0.8, 0.05], [1.0, -0.2, 0.5])
    x = geo.project(K, T_f_l, X)
    x[:5] += 60.0  # five gross outliers
    r = geo.solve_pnp(X, x, K)
    assert r.ok and set(range(5)).isdisjoint(r.inliers)
    assert np.abs(r.T_cam_frame - T_f_l).max() < 1e-6
    assert np.abs(r.T_frame_cam - geo.invert(T_f_l)).max() < 1e-6
    assert not geo.solve_pnp(X[:3], x[:3], K).ok


def test_eight_point_ransac_essential_and_cheirality():
    X = _points(40, seed=3)
    T2 = _pose([0.05, -0.3, 0.02], [-1.0, 0.1, 0.2])
    x1, x2 = geo.project(K, np.eye(4), X), geo.project(K, T2, X)
    x2o = x2.copy()
    x2o[:4] += [25.0, -30.0]
    F, inl = geo.fundamental_ransac(x1, x2o, 1.0, seed=0)
    assert not inl[:4].any() and inl[4:].all()
    h1, h2 = np.c_[x1, np.ones(40)], np.c_[x2, np.ones(40)]
    assert np.abs((h2 @ F * h1).sum(1)).max() < 1e-6
    E = geo.essential_from_fundamental(F, K, K)
    R, t, front = geo.pose_from_essential(E, K, K, x1[4:], x2[4:])
    assert front.all()
    assert geo.rotation_error_deg(R, T2[:3, :3]) < 1e-6
    assert np.abs(t - T2[:3, 3] / np.linalg.norm(T2[:3, 3])).max() < 1e-6


def test_sfm_three_views_up_to_scale():
    X = _points(45, seed=4)
    Ts = [np.eye(4), _pose([0.0, -0.25, 0.0], [-0.8, 0.0, 0.1]), _pose([0.02, 0.3, 0.0], [0.9, 0.05, 0.2])]
    tracks = np.stack([geo.project(K, T, X) for T in Ts])
    tracks[2, :5] = np.nan  # not seen in view 2
    res = geo.sfm(tracks, [K] * 3)
    assert all(res.registered)
    s = np.linalg.norm(geo.invert(Ts[1])[:3, 3])
    for T_est, T_gt in zip(res.T_cams, Ts):
        assert geo.rotation_error_deg(T_est[:3, :3], T_gt[:3, :3]) < 1e-5
        assert np.abs(T_est[:3, 3] * s - T_gt[:3, 3]).max() < 1e-5
    ok = np.isfinite(res.points[:, 0])
    # a track is reconstructed when two registered views see it inside the image (x, y >= 0)
    seen = (np.isfinite(tracks) & (tracks >= 0)).all(2).sum(0) >= 2
    assert (ok == seen).all() and ok.sum() >= 40
    assert np.abs(res.points[ok] * s - X[ok]).max() < 1e-5
    assert res.rmse_after_ba < 1e-6


def test_bundle_adjustment_reduces_reprojection_error():
    X = _points(40, seed=5)
    Ts = [np.eye(4), _pose([0.0, -0.25, 0.0], [-0.8, 0.0, 0.1]), _pose([0.02, 0.3, 0.0], [0.9, 0.05, 0.2])]
    oc, op, uv = [], [], []
    for c, T in enumerate(Ts):
        x = geo.project(K, T, X)
        oc += [c] * len(X)
        op += list(range(len(X)))
        uv += list(x)
    rng = np.random.default_rng(0)
    Xp = X + rng.normal(0, 0.05, X.shape)
    Tp = [Ts[0]] + [
        _pose(cv2.Rodrigues(T[:3, :3])[0].ravel() + rng.normal(0, 0.02, 3), T[:3, 3] + rng.normal(0, 0.03, 3))
        for T in Ts[1:]
    ]
    ba = geo.bundle_adjust(Tp, Xp, np.array(oc), np.array(op), np.array(uv), [K] * 3, loss="linear")
    assert ba.rmse_before > 1.0
    assert ba.rmse_after < 1e-4 * ba.rmse_before
