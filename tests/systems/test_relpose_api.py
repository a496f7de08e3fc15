"""REST: POST /v1/pose/relative and /v1/pose/sfm with caller key-points (no detector needed)."""

import json

import cv2
import numpy as np

from app.systems.relative_pose import geometry as geo

K = np.array([[400.0, 0, 160], [0, 400.0, 120], [0, 0, 1]])


def _png(img):
    ok, buf = cv2.imencode(".png", img)
    assert ok
    return buf.tobytes()


def _skeletons(n=2, seed=0):
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        c = np.array([-0.6 + 1.2 * i, 0.0, 5.0])
        out.append(c + rng.uniform([-0.25, -0.9, -0.2], [0.25, 0.9, 0.2], (18, 3)))
    return np.stack(out)


def _views():
    X = _skeletons()
    T_lr = np.eye(4)
    T_lr[0, 3] = 0.25
    T_lf = geo.make_T(cv2.Rodrigues(np.array([0.0, -0.5, 0.0]))[0], [2.0, 0.0, 0.8])  # follower pose in leader
    kp = {}
    for name, T in (("leader_left", np.eye(4)), ("leader_right", T_lr), ("follower", T_lf)):
        kp[name] = geo.project(K, geo.invert(T), X.reshape(-1, 3)).reshape(2, 18, 2)
    img = np.random.default_rng(1).integers(0, 255, (240, 320, 3)).astype(np.uint8)
    return kp, T_lf, img


def _files(img, n_followers=1):
    files = [("leader_left", ("l.png", _png(img))), ("leader_right", ("r.png", _png(img)))]
    files += [("follower", (f"f{i}.png", _png(img))) for i in range(n_followers)]
    return files


def test_relative_pose_with_caller_keypoints(client):
    kp, T_lf, img = _views()
    body = {
        "calibration": json.dumps({"K": K.tolist(), "baseline": 0.25}),
        "keypoints": json.dumps(
            {
                "leader_left": kp["leader_left"].tolist(),
                "leader_right": kp["leader_right"].tolist(),
                "followers": [kp["follower"].tolist()],
            }
        ),
        # random images carry no structure: SSIM association would be noise, so ReId is checked
        # elsewhere; here δmin = -1 accepts every pair and geometry decides
        "params": json.dumps({"refine": False, "delta_min": -1.0}),
    }
    res = client.post("/v1/pose/relative", data=body, files=_files(img))
    assert res.status_code == 200, res.text
    out = res.json()
    assert out["persons_leader"] == 2 and len(out["points_3d"]) == 36
    f = out["followers"][0]
    assert f["ok"] and f["correspondences"] == 36
    assert np.abs(np.array(f["T_leader_follower"]) - T_lf).max() < 1e-4
    assert set(out["stage_ms"]) >= {"reid", "refine", "triangulate", "pnp", "total"}
    assert [m["leader"] for m in f["matches"]] == [0, 1]


def test_relative_pose_errors(client):
    kp, _, img = _views()
    kps = json.dumps(
        {
            "leader_left": kp["leader_left"].tolist(),
            "leader_right": kp["leader_right"].tolist(),
            "followers": [kp["follower"].tolist()],
        }
    )
    cases = [
        ({"keypoints": kps}, "calibration"),
        ({"calibration": "{not json", "keypoints": kps}, "not valid JSON"),
        ({"calibration": json.dumps({"K": [[1, 2], [3, 4]], "baseline": 0.2}), "keypoints": kps}, "3×3"),
        ({"calibration": json.dumps({"K": K.tolist()}), "keypoints": kps}, "baseline"),
        ({"calibration": json.dumps({"K": K.tolist(), "baseline": -1}), "keypoints": kps}, "baseline must be > 0"),
        (
            {
                "calibration": json.dumps({"K": K.tolist(), "baseline": 0.2}),
                "keypoints": json.dumps({"leader_left": [], "leader_right": [], "followers": [[]]}),
            },
            "no person found",
        ),
        (
            {
                "calibration": json.dumps({"K": K.tolist(), "baseline": 0.2}),
                "keypoints": json.dumps({"leader_left": [[[1, 2]]], "leader_right": [], "followers": [[]]}),
            },
            "N×18×2",
        ),
        (
            {
                "calibration": json.dumps({"K": K.tolist(), "baseline": 0.2}),
                "keypoints": kps,
                "params": json.dumps({"bogus": 1}),
            },
            "unknown params",
        ),
    ]
    for data, needle in cases:
        res = client.post("/v1/pose/relative", data=data, files=_files(img))
        assert res.status_code == 422, (needle, res.text)
        assert needle in res.json()["detail"], (needle, res.json()["detail"])
    res = client.post(
        "/v1/pose/relative",
        data={"calibration": json.dumps({"K": K.tolist(), "baseline": 0.2}), "keypoints": kps},
        files=_files(img)[:1] + _files(img)[2:],
    )
    assert res.status_code == 422 and "leader_right" in res.json()["detail"]


def test_sfm_endpoint_with_caller_keypoints(client):
    X = _skeletons(3, seed=2).reshape(-1, 3)
    Ts = [
        np.eye(4),
        geo.make_T(cv2.Rodrigues(np.array([0.0, -0.2, 0.0]))[0], [0.8, 0.0, 0.1]),
        geo.make_T(cv2.Rodrigues(np.array([0.0, 0.25, 0.0]))[0], [-0.9, 0.05, 0.2]),
    ]
    kps = [geo.project(K, geo.invert(T), X).reshape(3, 18, 2).tolist() for T in Ts]
    img = np.full((240, 320, 3), 128, np.uint8)
    files = [("images", (f"{i}.png", _png(img))) for i in range(3)]
    res = client.post("/v1/pose/sfm", data={"K": json.dumps(K.tolist()), "keypoints": json.dumps(kps)}, files=files)
    assert res.status_code == 200, res.text
    out = res.json()
    assert all(c["registered"] for c in out["cameras"]) and len(out["points_3d"]) == 54
    assert out["reprojection_rmse_px"]["after_ba"] < 1e-3
    T1 = np.array(out["cameras"][1]["T_world_cam"])
    assert geo.rotation_error_deg(T1[:3, :3], Ts[1][:3, :3]) < 1e-3
    res = client.post("/v1/pose/sfm", data={"K": json.dumps(K.tolist())}, files=files[:1])
    assert res.status_code == 422 and "at least 2" in res.json()["detail"]
