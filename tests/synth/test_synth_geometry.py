import cv2
import numpy as np

from synth.camera import Camera, invert, look_at, stereo_pair
from synth.samples import SampleGenerator


def _project_cv(pts_cam, K):
    uv, _ = cv2.projectPoints(pts_cam.reshape(-1, 1, 3).astype(np.float64), np.zeros(3), np.zeros(3), K, None)
    return uv.reshape(-1, 2)


def test_camera_projection_matches_opencv():
    T = look_at([1, 2, 3], [4, 9, 1])
    cam = Camera.create(320, 240, 70, T)
    P = np.random.default_rng(0).uniform(-3, 3, (50, 3)) + [4, 9, 1]
    uv, z = cam.project(P)
    assert np.all(z > 0)
    assert np.allclose(uv, _project_cv(cam.to_cam(P), cam.K), atol=1e-6)
    assert np.allclose(invert(invert(T)), T)


def test_stereo_pair_reprojection_and_disparity():
    s = SampleGenerator("stereo", (160, 120), seed=2, baseline=0.2).sample(0)
    L, R = s.left, s.right
    assert np.allclose(s.T_left_right[:3, 3], [0.2, 0, 0]) and np.allclose(s.T_left_right[:3, :3], np.eye(3))
    P = L.keypoints_3d.reshape(-1, 3)
    Pl = L.camera.to_cam(P)
    Pr = (invert(s.T_left_right) @ np.c_[Pl, np.ones(len(Pl))].T).T[:, :3]
    ok = Pl[:, 2] > 0.1
    assert np.abs(_project_cv(Pr[ok], R.camera.K) - R.keypoints.reshape(-1, 2)[ok]).max() < 0.5
    disp = L.keypoints.reshape(-1, 2)[ok, 0] - R.keypoints.reshape(-1, 2)[ok, 0]
    assert np.allclose(disp, L.camera.K[0, 0] * 0.2 / Pl[ok, 2], atol=0.5)


def test_multiview_relative_poses_reproject_within_half_a_pixel():
    mv = SampleGenerator("multiview", (160, 120), seed=5, followers=2).sample(1)
    leader = mv.leader.left
    P = leader.keypoints_3d.reshape(-1, 3)
    assert len(P) >= 18 * 2  # the group scene has several divers
    Pl = leader.camera.to_cam(P)
    for f, T_lf in zip(mv.followers, mv.T_leader_follower):
        Pf = (invert(T_lf) @ np.c_[Pl, np.ones(len(Pl))].T).T[:, :3]
        ok = Pf[:, 2] > 0.1
        err = np.abs(_project_cv(Pf[ok], f.camera.K) - f.keypoints.reshape(-1, 2)[ok])
        assert err.max() < 0.5
        assert f.keypoints_visible.any()


def test_stereo_pair_helper():
    cam = Camera.create(64, 48, 60, look_at([0, 0, 1], [0, 5, 1]))
    r = stereo_pair(cam, 0.3)
    assert np.allclose(r.center - cam.center, cam.R[:, 0] * 0.3)
