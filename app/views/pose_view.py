"""Relative-pose 3D view (viser): leader/follower cameras, reconstructed skeletons, ReId panel.

`build(client, services)` adds a "Relative pose" folder to the current GUI container and returns a
`PoseView`. It can estimate a multi-view scene from `sample_media/multiview/` (the data engine's
leader stereo + followers with ground truth; key-points = ground truth + noise, or BlazePose when
mediapipe is installed), and `view.show(result, ...)` draws any `RelativePoseResult` (from the
REST endpoint's pipeline, a stream loop, …):

- leader left/right and follower cameras as frustums textured with their current images
  (OpenCV camera convention; the scene is the leader-left frame turned so that −y_cam is up);
- triangulated 3D key-points and skeleton bones per leader person, coloured by ReId identity;
- follower trajectories over successive estimates; ground-truth follower frustums when known;
- a ReId table (follower person → leader person, SSIM per mutually visible part, verification) and
  the refined correspondences; export of the reconstruction as PLY or GLB (trimesh);
- the association across views: every camera's thumbnail shows its 2D skeletons in the colour of
  the leader person they were associated with (`L<id>`, grey `?` = not associated), the same
  colours as the 3D skeletons (`annotate_view`, `association_ids`).

The drawing helpers (`reid_table_html`, `skeleton_segments`, `annotate_view`, `association_ids`) are
`app.render.pose`; the sample loader and the exports (`load_sample_scene`, `reconstruction_scene`,
`export_bytes`) are `app.pipeline.pose_scene` (re-exported here).
"""

from __future__ import annotations

import logging
import threading
from pathlib import Path

import numpy as np

from app.pipeline.pose_scene import (  # noqa: F401 - re-exported: they lived here
    SAMPLE_DIR,
    estimate_sample,
    export_bytes,
    load_sample_scene,
    reconstruction_scene,
)
from app.render.pose import (  # noqa: F401 - re-exported: they lived here
    PALETTE,
    UNMATCHED,
    Association,
    annotate_view,
    association_ids,
    correspondences_markdown,
    person_color,
    reid_table_html,
    skeleton_segments,
    status_markdown,
)

log = logging.getLogger(__name__)

#: leader-left camera frame (x right, y down, z forward) → viewer frame (z up)
R_VIEW = np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]])


def _wxyz(R: np.ndarray) -> np.ndarray:
    import viser.transforms as vtf

    return vtf.SO3.from_matrix(R).wxyz


def _fov(K: np.ndarray, h: int) -> float:
    return float(2 * np.arctan2(h / 2.0, K[1, 1]))


class PoseView:
    def __init__(self, client, services=None, sample_dir: Path = SAMPLE_DIR) -> None:
        self.client, self.svc, self.sample_dir = client, services, Path(sample_dir)
        self.history: dict[int, list[np.ndarray]] = {}
        self.result = None
        self._lock = threading.Lock()
        gui, scene = client.gui, client.scene
        self.root = scene.add_frame("/pose", wxyz=_wxyz(R_VIEW), show_axes=False)
        scenes = (
            sorted(p.name for p in self.sample_dir.glob("scene_*") if p.is_dir()) if self.sample_dir.is_dir() else []
        )
        with gui.add_folder("Relative pose", expand_by_default=True):
            self.gui_scene = gui.add_dropdown(
                "Scene", options=scenes or ["(none)"], initial_value=(scenes or ["(none)"])[0]
            )
            self.gui_noise = gui.add_slider("Key-point noise (px)", min=0.0, max=5.0, step=0.5, initial_value=1.0)
            self.gui_detect = gui.add_checkbox("BlazePose detection", initial_value=False)
            self.gui_refine = gui.add_checkbox("Refine key-points", initial_value=True)
            self.gui_gt = gui.add_checkbox("Show ground truth", initial_value=True)
            self.gui_assoc = gui.add_checkbox("Association on images", initial_value=True)
            self.gui_run = gui.add_button("Estimate", disabled=not scenes)
            self.gui_status = gui.add_markdown("_Pick a scene and press Estimate._")
            with gui.add_folder("ReId", expand_by_default=True):
                self.gui_reid = gui.add_html("<i>no estimate yet</i>")
            with gui.add_folder("Correspondences", expand_by_default=False):
                self.gui_corr = gui.add_markdown("_none_")
            self.gui_clear = gui.add_button("Clear trajectories")
            self.gui_ply = gui.add_button("Export PLY", disabled=True)
            self.gui_glb = gui.add_button("Export GLB", disabled=True)

        @self.gui_run.on_click
        def _(_event) -> None:
            self.run_sample(self.gui_scene.value)

        @self.gui_clear.on_click
        def _(_event) -> None:
            self.history.clear()

        @self.gui_ply.on_click
        def _(_event) -> None:
            self.download("ply")

        @self.gui_glb.on_click
        def _(_event) -> None:
            self.download("glb")

    # -- actions -----------------------------------------------------------------------------------
    def run_sample(self, name: str) -> None:
        """Estimate the sample scene `name` with the panel's options and draw it."""
        from app.systems.relative_pose.pipeline import NoPersonError

        folder = self.sample_dir / name
        if not folder.is_dir():
            self.gui_status.content = f"**no scene** `{name}`"
            return
        self.gui_run.disabled = True
        try:
            data, res, note = estimate_sample(
                folder, float(self.gui_noise.value), bool(self.gui_detect.value), bool(self.gui_refine.value)
            )
            if note:
                self.gui_status.content = note
            self.show(
                res,
                data["leader_left"],
                data["followers"],
                data["calibration"],
                data["leader_right"],
                gt=data["gt_T_leader_follower"] if self.gui_gt.value else None,
            )
        except NoPersonError as exc:
            self.gui_status.content = f"**failed:** {exc}"
        except Exception as exc:  # keep the GUI alive
            log.exception("pose view estimate failed")
            self.gui_status.content = f"**error:** {exc}"
        finally:
            self.gui_run.disabled = False

    def download(self, fmt: str) -> None:
        if self.result is None:
            return
        self.client.send_file_download(f"reconstruction.{fmt}", export_bytes(self.result, fmt))

    # -- drawing -----------------------------------------------------------------------------------
    def show(
        self,
        result,
        leader_left: np.ndarray,
        followers: list[np.ndarray],
        calibration,
        leader_right: np.ndarray | None = None,
        gt: list[np.ndarray] | None = None,
    ) -> None:
        """Draw one estimate (leader-left frame) and update the panels."""
        scene = self.client.scene
        with self._lock, self.client.atomic():
            self.result = result
            h, w = leader_left.shape[:2]
            if bool(getattr(self.gui_assoc, "value", True)):
                ids = association_ids(result)
                leader_left = annotate_view(leader_left, result.keypoints_left, ids["leader_left"])
                if leader_right is not None and result.keypoints_right is not None:
                    leader_right = annotate_view(leader_right, result.keypoints_right, ids["leader_right"])
                followers = [
                    annotate_view(im, result.keypoints_followers[k], ids["followers"][k])
                    if k < len(result.keypoints_followers)
                    else im
                    for k, im in enumerate(followers)
                ]
            self._frustum("/pose/leader_left", np.eye(4), calibration.K_left, leader_left, (255, 255, 255))
            if leader_right is not None:
                self._frustum(
                    "/pose/leader_right", calibration.T_left_right, calibration.K_right, leader_right, (200, 200, 200)
                )
            for f, img in zip(result.followers, followers):
                if f.T_leader_follower is None:
                    continue
                self._frustum(
                    f"/pose/follower_{f.index}",
                    f.T_leader_follower,
                    calibration.K_follower(f.index),
                    img,
                    (255, 160, 0),
                )
                self.history.setdefault(f.index, []).append(f.T_leader_follower[:3, 3].copy())
            for k, traj in self.history.items():
                if len(traj) > 1:
                    segs = np.stack([np.asarray(traj[:-1]), np.asarray(traj[1:])], axis=1).astype(np.float32)
                    scene.add_line_segments(f"/pose/trajectory_{k}", segs, (255, 160, 0), thickness=0.01)
            if gt:
                for k, T in enumerate(gt):
                    scene.add_camera_frustum(
                        f"/pose/gt_follower_{k}",
                        fov=_fov(calibration.K_follower(k), h),
                        aspect=w / h,
                        scale=0.25,
                        color=(0, 200, 0),
                        wxyz=_wxyz(T[:3, :3]),
                        position=T[:3, 3],
                    )
            pts = result.points_3d
            for i, person in enumerate(pts):
                ok = np.all(np.isfinite(person), axis=1)
                if ok.any():
                    scene.add_point_cloud(
                        f"/pose/person_{i}/joints",
                        person[ok].astype(np.float32),
                        colors=person_color(i),
                        point_size=0.04,
                    )
            segs, cols = skeleton_segments(pts)
            if len(segs):
                scene.add_line_segments("/pose/bones", segs, cols, thickness=0.02)
            self.gui_reid.content = reid_table_html(result)
            self.gui_corr.content = correspondences_markdown(result)
            self.gui_status.content = status_markdown(result, gt)
            self.gui_ply.disabled = self.gui_glb.disabled = False

    def _frustum(self, name: str, T: np.ndarray, K: np.ndarray, img: np.ndarray, color) -> None:
        import cv2

        h, w = img.shape[:2]
        thumb = cv2.resize(img, (min(w, 256), int(round(min(w, 256) * h / w))), interpolation=cv2.INTER_AREA)
        self.client.scene.add_camera_frustum(
            name,
            fov=_fov(K, h),
            aspect=w / h,
            scale=0.3,
            color=color,
            image=thumb,
            format="jpeg",
            wxyz=_wxyz(T[:3, :3]),
            position=T[:3, 3],
        )


def build(client, services=None) -> PoseView:
    """Add the relative-pose panel and scene to `client` (a viser ClientHandle)."""
    return PoseView(client, services)
