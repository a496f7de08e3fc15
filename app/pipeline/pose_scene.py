"""Relative-pose scenes off the GUI: a data-engine multi-view sample read from disk (images,
calibration, key-points = ground truth + noise, ground-truth poses) and the reconstruction
exported as PLY (key-points + camera centres) or GLB (points + bones) through trimesh."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from app.render.pose import person_color, skeleton_segments

SAMPLE_DIR = Path(__file__).resolve().parents[2] / "sample_media" / "multiview"


def reconstruction_scene(result):
    """A trimesh Scene: key-points (PointCloud, ReId colours), bones (Path3D), follower camera centres."""
    import trimesh

    scene = trimesh.Scene()
    pts, cols = [], []
    for i, person in enumerate(result.points_3d):
        ok = np.all(np.isfinite(person), axis=1)
        pts.extend(person[ok])
        cols.extend([list(person_color(i)) + [255]] * int(ok.sum()))
    if pts:
        scene.add_geometry(
            trimesh.PointCloud(np.asarray(pts), colors=np.asarray(cols, np.uint8)), node_name="keypoints"
        )
    segs, _ = skeleton_segments(result.points_3d)
    if len(segs):
        scene.add_geometry(trimesh.load_path(segs.astype(np.float64)), node_name="bones")
    cams = [np.zeros(3)] + [f.T_leader_follower[:3, 3] for f in result.followers if f.T_leader_follower is not None]
    scene.add_geometry(
        trimesh.PointCloud(np.asarray(cams), colors=np.tile([255, 255, 255, 255], (len(cams), 1))), node_name="cameras"
    )
    return scene


def export_bytes(result, fmt: str = "ply") -> bytes:
    """The reconstruction as PLY (key-points + camera centres, coloured) or GLB (points + bones)."""
    import trimesh

    if fmt == "ply":
        pts, cols = [], []
        for i, person in enumerate(result.points_3d):
            ok = np.all(np.isfinite(person), axis=1)
            pts.extend(person[ok])
            cols.extend([list(person_color(i)) + [255]] * int(ok.sum()))
        for f in result.followers:
            if f.T_leader_follower is not None:
                pts.append(f.T_leader_follower[:3, 3])
                cols.append([255, 255, 255, 255])
        pts.append(np.zeros(3))
        cols.append([255, 255, 255, 255])
        return trimesh.PointCloud(np.asarray(pts), colors=np.asarray(cols, np.uint8)).export(file_type="ply")
    if fmt == "glb":
        return reconstruction_scene(result).export(file_type="glb")
    raise ValueError("fmt must be 'ply' or 'glb'")


def load_sample_scene(folder: Path, noise_px: float = 1.0, seed: int = 0) -> dict[str, Any]:
    """A data-engine multi-view scene from disk: images, calibration, key-points (GT + noise), GT poses."""
    from app.media import read_image
    from app.systems.relative_pose.keypoints import sort_left_to_right
    from app.systems.relative_pose.pipeline import StereoCalibration

    folder = Path(folder)
    rng = np.random.default_rng(seed)
    views = sorted(p.name for p in folder.iterdir() if (p / "sample.json").is_file())
    fol = [v for v in views if v.startswith("follower")]
    meta = {v: json.loads((folder / v / "sample.json").read_text()) for v in views}

    def kp(v):
        m = meta[v]
        k = np.asarray(m["keypoints"], float) + rng.normal(0, noise_px, np.shape(m["keypoints"]))
        k[~np.asarray(m["keypoints_visible"], bool)] = -1
        k = k[(k >= 0).all(2).sum(1) >= 4]
        return sort_left_to_right(k) if len(k) else np.zeros((0, 18, 2), np.float32)

    T_w = {v: np.asarray(meta[v]["camera"]["T_world_cam"], float) for v in views}
    inv = np.linalg.inv
    cal = StereoCalibration(
        np.asarray(meta["leader_left"]["camera"]["K"]),
        np.asarray(meta["leader_right"]["camera"]["K"]),
        inv(T_w["leader_left"]) @ T_w["leader_right"],
        [np.asarray(meta[v]["camera"]["K"]) for v in fol],
    )
    return {
        "name": folder.name,
        "leader_left": read_image(folder / "leader_left" / "degraded.png"),
        "leader_right": read_image(folder / "leader_right" / "degraded.png"),
        "followers": [read_image(folder / v / "degraded.png") for v in fol],
        "calibration": cal,
        "keypoints": {
            "leader_left": kp("leader_left"),
            "leader_right": kp("leader_right"),
            "followers": [kp(v) for v in fol],
        },
        "gt_T_leader_follower": [inv(T_w["leader_left"]) @ T_w[v] for v in fol],
    }


def estimate_sample(
    folder: Path, noise_px: float = 1.0, detect: bool = False, refine: bool = True
) -> tuple[dict[str, Any], Any, str | None]:
    """Estimate a sample scene: `(scene data, RelativePoseResult, note)`. Key-points are the ground
    truth + `noise_px` noise, or BlazePose when `detect` (the note says so when mediapipe is absent
    and the ground truth is used instead)."""
    from app.systems.relative_pose.pipeline import RelativePoseEstimator

    data = load_sample_scene(folder, noise_px)
    det, kps, note = None, data["keypoints"], None
    if detect:
        from app.systems.relative_pose.keypoints import MediapipeMissing
        from app.systems.relative_pose.models import _detector

        try:
            det, kps = _detector(5, 1, 0.5), None
        except MediapipeMissing as exc:
            note = f"**{exc}** — using ground-truth key-points"
    res = RelativePoseEstimator(det, refine=refine).estimate(
        data["leader_left"], data["calibration"], data["followers"], leader_right=data["leader_right"], keypoints=kps
    )
    return data, res, note
