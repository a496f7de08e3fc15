"""Pose view: pure rendering helpers, export round trip, and build/show against a mock client."""

from pathlib import Path
from unittest.mock import MagicMock

import numpy as np
import pytest

from app.systems.relative_pose.pipeline import RelativePoseEstimator
from app.views import pose_view

SCENE = Path(__file__).resolve().parents[2] / "sample_media" / "multiview" / "scene_00"


@pytest.fixture(scope="module")
def estimate():
    if not (SCENE / "leader_left" / "sample.json").is_file():
        pytest.skip("sample_media/multiview is absent")
    data = pose_view.load_sample_scene(SCENE, noise_px=0.0)
    res = RelativePoseEstimator(refine=False).estimate(
        data["leader_left"],
        data["calibration"],
        data["followers"],
        leader_right=data["leader_right"],
        keypoints=data["keypoints"],
    )
    return data, res


def test_sample_scene_estimate_matches_ground_truth(estimate):
    from app.systems.relative_pose.geometry import rotation_error_deg

    data, res = estimate
    done = [f for f in res.followers if f.ok]
    assert done, [f.error for f in res.followers]
    for f in done:  # exact key-points: exact pose
        G = data["gt_T_leader_follower"][f.index]
        assert rotation_error_deg(f.T_leader_follower[:3, :3], G[:3, :3]) < 0.05
        assert np.linalg.norm(f.T_leader_follower[:3, 3] - G[:3, 3]) < 0.01 * np.linalg.norm(G[:3, 3])


def test_helpers_and_exports(estimate):
    import trimesh

    _, res = estimate
    segs, cols = pose_view.skeleton_segments(res.points_3d)
    assert segs.dtype == np.float32 and segs.shape[1:] == (2, 3) and len(segs) == len(cols) > 0
    html = pose_view.reid_table_html(res)
    assert "<table" in html and "SSIM" in html
    ply = pose_view.export_bytes(res, "ply")
    cloud = trimesh.load(trimesh.util.wrap_as_stream(ply), file_type="ply")
    assert len(cloud.vertices) == int(np.isfinite(res.points_3d[..., 0]).sum()) + 1 + sum(f.ok for f in res.followers)
    assert pose_view.export_bytes(res, "glb")[:4] == b"glTF"


def test_build_and_show_with_a_mock_client(estimate):
    data, res = estimate
    client = MagicMock()
    view = pose_view.build(client, None)
    view.show(
        res,
        data["leader_left"],
        data["followers"],
        data["calibration"],
        data["leader_right"],
        gt=data["gt_T_leader_follower"],
    )
    names = [c.args[0] for c in client.scene.add_camera_frustum.call_args_list]
    assert "/pose/leader_left" in names and "/pose/leader_right" in names and any("gt_follower" in n for n in names)
    assert client.scene.add_line_segments.called and client.scene.add_point_cloud.called
    view.show(res, data["leader_left"], data["followers"], data["calibration"])  # second estimate → trajectory
    assert any("trajectory" in c.args[0] for c in client.scene.add_line_segments.call_args_list)
    view.download("ply")
    assert client.send_file_download.call_args.args[0] == "reconstruction.ply"
