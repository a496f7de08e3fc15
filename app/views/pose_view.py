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

Rendering helpers (`reid_table_html`, `skeleton_segments`, `reconstruction_scene`, `export_bytes`)
are pure functions, tested without a browser.
"""

from __future__ import annotations

import json
import logging
import threading
from pathlib import Path
from typing import Any

import numpy as np

log = logging.getLogger(__name__)

SAMPLE_DIR = Path(__file__).resolve().parents[2] / "sample_media" / "multiview"
#: leader-left camera frame (x right, y down, z forward) → viewer frame (z up)
R_VIEW = np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]])
PALETTE = np.array(
    [
        [230, 25, 75],
        [60, 180, 75],
        [255, 225, 25],
        [0, 130, 200],
        [245, 130, 48],
        [145, 30, 180],
        [70, 240, 240],
        [240, 50, 230],
        [210, 245, 60],
    ],
    np.uint8,
)


def person_color(i: int) -> tuple[int, int, int]:
    return tuple(int(v) for v in PALETTE[i % len(PALETTE)])


def skeleton_segments(points_3d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Bones of every person whose two joints are reconstructed: `(S, 2, 3)` float32 and `(S, 2, 3)` uint8 colours."""
    from app.systems.relative_pose.keypoints import OPENPOSE_PAIRS

    segs, cols = [], []
    for i, person in enumerate(np.asarray(points_3d, float)):
        for a, b in OPENPOSE_PAIRS:
            if np.all(np.isfinite(person[a])) and np.all(np.isfinite(person[b])):
                segs.append([person[a], person[b]])
                cols.append([person_color(i)] * 2)
    if not segs:
        return np.zeros((0, 2, 3), np.float32), np.zeros((0, 2, 3), np.uint8)
    return np.asarray(segs, np.float32), np.asarray(cols, np.uint8)


UNMATCHED = (150, 150, 150)


def annotate_view(img: np.ndarray, kps: np.ndarray, ids: list[int | None], thickness: int = 2) -> np.ndarray:
    """Copy of `img` with each person's 2D skeleton drawn in the colour of its associated leader
    person (`ids[i]`; None = not associated, grey) and labelled `L<id>` — the association made visible
    across views."""
    import cv2

    from app.systems.relative_pose.keypoints import OPENPOSE_PAIRS, valid_mask

    out = np.ascontiguousarray(img).copy()
    for kp, pid in zip(np.asarray(kps, float), ids):
        col = UNMATCHED if pid is None else person_color(int(pid))
        ok = valid_mask(kp)
        for a, b in OPENPOSE_PAIRS:
            if ok[a] and ok[b]:
                cv2.line(
                    out,
                    tuple(int(round(v)) for v in kp[a]),
                    tuple(int(round(v)) for v in kp[b]),
                    col,
                    thickness,
                    cv2.LINE_AA,
                )
        if ok.any():
            x, y = kp[ok].min(0)
            cv2.putText(
                out,
                "?" if pid is None else f"L{pid}",
                (int(x), max(12, int(y) - 4)),
                cv2.FONT_HERSHEY_SIMPLEX,
                0.5,
                col,
                2,
                cv2.LINE_AA,
            )
    return out


def association_ids(result) -> dict[str, list[list[int | None]]]:
    """Leader-person id of every detected person per view: `leader_left` (itself), `leader_right`
    (stereo association), `followers` (one list per follower image)."""
    ids_r = [m.leader for m in sorted(result.stereo_matches, key=lambda m: m.follower)]
    ids_f = []
    for k, f in enumerate(result.followers):
        n = len(result.keypoints_followers[k]) if k < len(result.keypoints_followers) else len(f.matches)
        by = {m.follower: m.leader for m in f.matches}
        ids_f.append([by.get(i) for i in range(n)])
    return {"leader_left": list(range(len(result.keypoints_left))), "leader_right": ids_r, "followers": ids_f}


def reid_table_html(result) -> str:
    """HTML table: per follower, each follower person's leader match, SSIM score and parts."""
    rows = []
    for f in result.followers:
        for m in f.matches:
            parts = ", ".join(f"{k} {v:.2f}" for k, v in m.parts.items()) or "–"
            who = "–" if m.leader is None else f"<b style='color:rgb{person_color(m.leader)}'>L{m.leader}</b>"
            score = "–" if m.score is None else f"{m.score:.3f}"
            ver = {True: "✓", False: "✗", None: ""}[m.verified]
            rows.append(
                f"<tr><td>F{f.index}</td><td>P{m.follower}</td><td>{who}</td><td>{score}</td>"
                f"<td>{ver}</td><td style='font-size:0.8em'>{parts}</td></tr>"
            )
        status = "ok" if f.ok else (f.error or "failed")
        rmse = "" if not np.isfinite(f.rmse_px) else f" · reproj {f.rmse_px:.2f} px (raw {f.rmse_px_raw:.2f})"
        rows.append(
            f"<tr><td colspan=6 style='font-size:0.8em'>F{f.index}: {status} · {f.correspondences} corr, "
            f"{f.inliers} inliers{rmse}</td></tr>"
        )
    head = "<tr><th>cam</th><th>person</th><th>leader</th><th>SSIM</th><th>geo</th><th>parts</th></tr>"
    return f"<table style='font-size:0.85em;width:100%'>{head}{''.join(rows)}</table>"


def correspondences_markdown(result, max_rows: int = 12) -> str:
    lines = ["| cam | leader person, joint | raw (px) | refined (px) |", "|---|---|---|---|"]
    n = 0
    for f in result.followers:
        for (p, j), a, b in zip(f.point_ids, f.points_raw, f.points_refined):
            if n >= max_rows:
                break
            lines.append(f"| F{f.index} | L{p}, {j} | {a[0]:.1f}, {a[1]:.1f} | {b[0]:.1f}, {b[1]:.1f} |")
            n += 1
    return "\n".join(lines) if n else "_no correspondences_"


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
        from app.systems.relative_pose.pipeline import NoPersonError, RelativePoseEstimator

        folder = self.sample_dir / name
        if not folder.is_dir():
            self.gui_status.content = f"**no scene** `{name}`"
            return
        self.gui_run.disabled = True
        try:
            data = load_sample_scene(folder, float(self.gui_noise.value))
            det = None
            kps = data["keypoints"]
            if self.gui_detect.value:
                from app.systems.relative_pose.keypoints import MediapipeMissing
                from app.systems.relative_pose.models import _detector

                try:
                    det, kps = _detector(5, 1, 0.5), None
                except MediapipeMissing as exc:
                    self.gui_status.content = f"**{exc}** — using ground-truth key-points"
            est = RelativePoseEstimator(det, refine=bool(self.gui_refine.value))
            res = est.estimate(
                data["leader_left"],
                data["calibration"],
                data["followers"],
                leader_right=data["leader_right"],
                keypoints=kps,
            )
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
        from app.systems.relative_pose.geometry import rotation_error_deg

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
            lines = []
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
            lines.append(
                f"**{int(np.isfinite(pts[..., 0]).sum())}** 3D key-points, "
                f"{sum(f.ok for f in result.followers)}/{len(result.followers)} followers localised · "
                f"{result.stage_ms.get('total', 0):.0f} ms"
            )
            if gt:
                for f in result.followers:
                    if f.T_leader_follower is not None and f.index < len(gt):
                        G = gt[f.index]
                        rot = rotation_error_deg(f.T_leader_follower[:3, :3], G[:3, :3])
                        tr = np.linalg.norm(f.T_leader_follower[:3, 3] - G[:3, 3]) / np.linalg.norm(G[:3, 3]) * 100
                        lines.append(f"F{f.index}: {rot:.2f}° · {tr:.1f} % of {np.linalg.norm(G[:3, 3]):.1f} m")
            self.gui_status.content = "  \n".join(lines)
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
