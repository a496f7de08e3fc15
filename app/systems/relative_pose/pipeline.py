"""The full estimate: leader stereo pair (or RGB-D) + calibration + follower image(s) → poses.

Default (`association="multi-cue"`): the leader's right persons are associated with the left ones
by SSIM + the epipolar cue (known calibration) in one Hungarian assignment and triangulated; every
follower's persons by SSIM + skeleton shape + pose-hypothesis geometry (+ the previous frame) in one
Hungarian assignment (`associate`); each follower's start pose from the essential matrix
leader-left ↔ follower scaled by the stereo disparities (or PnP RANSAC), only RANSAC inliers kept;
one bundle adjustment of all followers and all key-points with the leader pair fixed (`joint`),
also started from all views at once (`factor`: affine factorization + linear solve, both Necker
candidates when close) — the bundle with the lowest truncated reprojection cost over every
associated key-point wins; association once more on the adjusted 3D and, where it changed, start
pose and bundle again; SSIM refinement (§3.3.3) of the key-points still off by more than
`uncertain_px`, and a last bundle. Deviations from §3.3.4 (one PnP per follower on the
triangulated points) and their reasons: `joint`, `factor` and `associate`.

Measured (`seascope bench pose` defaults: 50 scenes × 6 followers, σ = 1 px noisy-GT key-points,
stereo leader; 2026-12-24, 2-core machine loaded by a training and other jobs): median rotation
0.66°, translation 1.78 %, failures 14.3 % (15 % / 27 % / 6 % / 9 % / 14 % with 1 / 2 / 3 / 4 / 5
divers), final association rank-1 0.907 up to 135°; ≈ 0.6–0.75 s CPU per estimate. Before the
joint start and the bundle's centroid pivot: 1.09°, 2.6 %, 44 % (94 % / 71 % with one / two
divers: the per-follower starts land 20–140° off and the bundle stayed in that minimum — the
problem is not ill-posed, one diver seen by six followers is solved to 1–5°).

`association="reid"` / `"reid+geometry"` keep the earlier per-follower path described next.
Per follower: person ReId against the leader's left image, key-point refinement of the follower
points against the leader's, PnP (RANSAC + LM) on the leader's triangulated 3D key-points. The
leader's own stereo correspondences go through the same ReId (right vs left) and refinement (right
points refined against the left, along their epipolar lines) before triangulation. Every stage is
timed (`stage_ms`).

What `seascope bench pose` measured on the data engine (640×480, leader baseline 0.1–0.3 m,
followers 3–10 m away): with exact key-points and no refinement every follower is exact; SSIM
refinement then *moves* correct points (the 32 × 32 patch's texture — body surface or background —
is not at the joint's depth), and with 1–2 px key-point noise the short stereo baseline leaves
0.3–0.6 m depth error per key-point, which refinement only halves. See the bench output before
relying on defaults; `refine=False` is the better choice for precise key-points.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from app.systems.relative_pose import associate as asc
from app.systems.relative_pose import geometry as geo
from app.systems.relative_pose.keypoints import empty_keypoints, valid_mask
from app.systems.relative_pose.refine import refine_keypoints
from app.systems.relative_pose.reid import DELTA_MIN, Match, match_persons, similarity_matrix

__all__ = [
    "CalibrationError",
    "NoPersonError",
    "StereoCalibration",
    "FollowerEstimate",
    "RelativePoseResult",
    "RelativePoseEstimator",
    "parse_K",
]

STAGES = ("detect", "reid", "refine", "triangulate", "pnp")
#: stages of the multi-cue path (`association="multi-cue"`): SSIM, geometric cues + Hungarian, …
STAGES_MULTI = ("detect", "reid", "association", "triangulate", "pnp", "joint_start", "joint_ba", "refine")


class CalibrationError(ValueError):
    """The calibration is missing, malformed or physically impossible."""


class NoPersonError(ValueError):
    """No person was found where one is needed (leader images, or every follower)."""


def parse_K(value: Any, what: str = "K") -> np.ndarray:
    try:
        K = np.asarray(value, float)
    except (TypeError, ValueError):
        raise CalibrationError(f"{what} must be a 3×3 matrix of numbers") from None
    if K.shape == (4,):  # fx, fy, cx, cy
        K = np.array([[K[0], 0, K[2]], [0, K[1], K[3]], [0, 0, 1.0]])
    if K.shape != (3, 3):
        raise CalibrationError(f"{what} must be 3×3 (or [fx, fy, cx, cy]), got shape {list(K.shape)}")
    if not np.all(np.isfinite(K)) or K[0, 0] <= 0 or K[1, 1] <= 0 or abs(K[2, 2] - 1) > 1e-6 or np.any(K[2, :2] != 0):
        raise CalibrationError(f"{what} must have positive focal lengths and last row [0, 0, 1]")
    return K


def _parse_T(d: dict, what: str) -> np.ndarray:
    if "T_left_right" in d:
        T = np.asarray(d["T_left_right"], float)
        if T.shape != (4, 4):
            raise CalibrationError(f"{what}.T_left_right must be 4×4")
    elif "extrinsics" in d:
        e = d["extrinsics"]
        try:
            R, t = np.asarray(e["R"], float), np.asarray(e["t"], float).ravel()
        except (KeyError, TypeError, ValueError):
            raise CalibrationError(f"{what}.extrinsics needs 'R' (3×3) and 't' (3)") from None
        if R.shape != (3, 3) or t.shape != (3,):
            raise CalibrationError(f"{what}.extrinsics needs 'R' (3×3) and 't' (3)")
        T = geo.make_T(R, t)  # right camera's pose in the left frame
    elif "baseline" in d:
        try:
            b = float(d["baseline"])
        except (TypeError, ValueError):
            raise CalibrationError("baseline must be a number (metres)") from None
        if not np.isfinite(b) or b <= 0:
            raise CalibrationError("baseline must be > 0 metres (the right camera sits at +x of the left)")
        T = np.eye(4)
        T[0, 3] = b
    else:
        raise CalibrationError("calibration needs 'baseline' (m), 'extrinsics' {R, t} or 'T_left_right' (4×4)")
    R = T[:3, :3]
    if not np.all(np.isfinite(T)) or abs(np.linalg.det(R) - 1) > 1e-3 or np.abs(R.T @ R - np.eye(3)).max() > 1e-3:
        raise CalibrationError(f"{what}: the stereo rotation is not a rotation matrix")
    if np.linalg.norm(T[:3, 3]) <= 0:
        raise CalibrationError(f"{what}: the stereo baseline is zero")
    return T


@dataclass
class StereoCalibration:
    """Leader stereo rig (`T_left_right`: right camera pose in the left frame) + follower intrinsics."""

    K_left: np.ndarray
    K_right: np.ndarray
    T_left_right: np.ndarray
    K_followers: list[np.ndarray] = field(default_factory=list)
    depth_scale: float = 1.0

    def K_follower(self, i: int) -> np.ndarray:
        if not self.K_followers:
            return self.K_left
        return self.K_followers[i] if i < len(self.K_followers) else self.K_followers[-1]

    @classmethod
    def from_dict(cls, d: Any, stereo: bool = True) -> StereoCalibration:
        """`{"K": 3×3, ["K_right"], "baseline" | "extrinsics": {R, t} | "T_left_right",
        ["K_follower" | "K_followers": [...]], ["depth_scale"]}` (RGB-D: no stereo part needed)."""
        if not isinstance(d, dict):
            raise CalibrationError("calibration must be a JSON object")
        if "K" not in d and "K_left" not in d:
            raise CalibrationError("calibration needs 'K' (the leader's 3×3 intrinsics)")
        Kl = parse_K(d.get("K_left", d.get("K")), "K")
        Kr = parse_K(d["K_right"], "K_right") if "K_right" in d else Kl
        T = _parse_T(d, "calibration") if stereo else np.eye(4)
        if "K_followers" in d:
            if not isinstance(d["K_followers"], list) or not d["K_followers"]:
                raise CalibrationError("K_followers must be a non-empty list of 3×3 matrices")
            Kf = [parse_K(k, f"K_followers[{i}]") for i, k in enumerate(d["K_followers"])]
        elif "K_follower" in d:
            Kf = [parse_K(d["K_follower"], "K_follower")]
        else:
            Kf = []
        ds = float(d.get("depth_scale", 1.0))
        return cls(Kl, Kr, T, Kf, ds)


@dataclass
class FollowerEstimate:
    index: int
    ok: bool
    T_leader_follower: np.ndarray | None = None  # follower camera pose in the leader-left frame
    matches: list[Match] = field(default_factory=list)
    correspondences: int = 0
    inliers: int = 0
    rmse_px: float = float("nan")  # PnP reprojection RMSE with refined points
    rmse_px_raw: float = float("nan")  # same with the raw (unrefined) points
    points_raw: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    points_refined: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    point_ids: list[tuple[int, int]] = field(default_factory=list)  # (leader person, joint) per point
    T_leader_follower_raw: np.ndarray | None = None
    error: str = ""
    cues: dict[str, np.ndarray] = field(default_factory=dict)  # multi-cue: (N_f, N_l) cost per cue + "combined"

    def as_dict(self) -> dict:
        T = self.T_leader_follower
        r = lambda v: None if v is None or not np.isfinite(v) else round(float(v), 4)  # noqa: E731 - a one-line local formatter
        return {
            "index": self.index,
            "ok": self.ok,
            "error": self.error or None,
            "T_leader_follower": None if T is None else np.round(T, 6).tolist(),
            "rotation_rodrigues": None if T is None else np.round(geo.cv2.Rodrigues(T[:3, :3])[0].ravel(), 6).tolist(),
            "translation": None if T is None else np.round(T[:3, 3], 6).tolist(),
            "matches": [m.as_dict() for m in self.matches],
            "association_cues": {
                k: [[None if not np.isfinite(v) else round(float(v), 4) for v in row] for row in c]
                for k, c in self.cues.items()
            },
            "correspondences": self.correspondences,
            "inliers": self.inliers,
            "reprojection_rmse_px": r(self.rmse_px),
            "reprojection_rmse_px_unrefined": r(self.rmse_px_raw),
            "keypoints": [
                {"leader_person": a, "joint": j, "raw": np.round(p, 2).tolist(), "refined": np.round(q, 2).tolist()}
                for (a, j), p, q in zip(self.point_ids, self.points_raw, self.points_refined)
            ],
        }


@dataclass
class RelativePoseResult:
    keypoints_left: np.ndarray
    keypoints_right: np.ndarray | None
    stereo_matches: list[Match]
    points_3d: np.ndarray  # (N_left, 18, 3) leader-left frame, NaN where not reconstructed
    followers: list[FollowerEstimate]
    stage_ms: dict[str, float]
    keypoints_followers: list[np.ndarray] = field(default_factory=list)

    def as_dict(self) -> dict:
        pts = []
        for i, person in enumerate(self.points_3d):
            for j, X in enumerate(person):
                if np.all(np.isfinite(X)):
                    pts.append({"person": i, "joint": j, "xyz": np.round(X, 5).tolist()})
        return {
            "persons_leader": int(len(self.keypoints_left)),
            "stereo_matches": [m.as_dict() for m in self.stereo_matches],
            "points_3d": pts,
            "followers": [f.as_dict() for f in self.followers],
            "stage_ms": {k: round(v, 2) for k, v in self.stage_ms.items()},
        }


Detector = Callable[[np.ndarray], np.ndarray]
ASSOCIATIONS = ("multi-cue", "reid", "reid+geometry")


def _depth_leader_points(
    cal: StereoCalibration, leader_depth: np.ndarray, kl: np.ndarray, P3: np.ndarray, ms: dict
) -> None:
    """RGB-D leader: back-project each person's valid key-points through the depth image into `P3`
    (in place; the depth-camera variant of the leader's 3-D reconstruction, Ch. 3)."""
    t0 = time.perf_counter()
    for i in range(len(kl)):
        ok = valid_mask(kl[i])
        X, v = geo.backproject_depth(cal.K_left, leader_depth, kl[i][ok], cal.depth_scale)
        P3[i, np.flatnonzero(ok)[v]] = X[v]
    ms["triangulate"] += (time.perf_counter() - t0) * 1000


def _require_leader_points(P3: np.ndarray) -> None:
    if not np.isfinite(P3).any():
        raise NoPersonError("no leader key-point could be reconstructed in 3D (stereo epipolar check / depth)")


def epipolar_project(cal: StereoCalibration, pts_l: np.ndarray, pts_r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Right points moved onto the epipolar lines of their left partners, and the lines' unit directions."""
    F = geo.fundamental_from_pose(cal.K_left, cal.K_right, geo.invert(cal.T_left_right))
    lines = np.c_[pts_l, np.ones(len(pts_l))] @ F.T  # a x + b y + c = 0
    n = np.linalg.norm(lines[:, :2], axis=1, keepdims=True)
    lines = lines / np.maximum(n, 1e-12)
    dist = (np.c_[pts_r, np.ones(len(pts_r))] * lines).sum(1, keepdims=True)
    on = pts_r - dist * lines[:, :2]
    dirs = np.c_[-lines[:, 1], lines[:, 0]]
    return on, dirs


class RelativePoseEstimator:
    """Leader/follower relative pose from mutually visible body-pose key-points.

    Args:
        detector: image → `(N, 18, 2)` key-points (e.g. `BlazePoseDetector`); needed only when the
            caller does not pass key-points.
        delta_min: ReId rejection threshold.
        refine: run the SSIM key-point refinement (stereo and followers).
        max_epipolar_px: stereo epipolar check; `ransac_px`: PnP RANSAC threshold.
        smooth_sigma: Gaussian pre-filter (px) of the images ReId and refinement compare. Sensor
            noise and marine snow make the 8 × 8-window SSIM of two views of the same diver low
            (0.1–0.3 on the data engine's noisy renders, below δmin = 0.4 even for a stereo pair);
            σ = 1.5 px restores the scale δmin was chosen on (0.45–0.85 for true matches).
            0 = the dissertation's exact behaviour (no pre-filter).
        stereo_scan_px: the leader's right key-points are first moved onto the epipolar lines of
            their left partners, then refined *along* those lines: a scan of ±`stereo_scan_px`
            (0.5 px steps) picks the start, gradient descent (η, ≤ 100 iterations) the sub-pixel
            optimum. Unconstrained 2D refinement of stereo points cut the leader's 3D error only
            from 0.67 m to 0.39 m (median, 2 px detector noise, 0.19 m baseline at 5.6 m).
        joint_ba: stereo mode — after PnP, refine the follower pose jointly with the key-points'
            3D positions by bundle adjustment over leader-left, leader-right (both fixed: they fix
            the scale) and the follower, initialised from the PnP pose and from the essential
            matrix between leader-left and follower (8-point + RANSAC, scale from the stereo
            points); the solution with the lower reprojection RMSE wins. Off by default: on the
            data engine's scenes it did not help, because with noisy key-points the person
            association (verified through PnP on the noisy stereo points) is already wrong.
        association: `"multi-cue"` (default, stereo leader) — SSIM, skeleton-shape, epipolar /
            reprojection and temporal cues in one Hungarian assignment (`associate`), then all
            followers' poses refined together with the key-points' 3D by bundle adjustment over the
            leader pair and every follower (`joint`), the association redone once on the refined 3D,
            and SSIM refinement (§3.3.3) only for key-points whose residual stays over
            `uncertain_px`; `"reid"` — the dissertation's SSIM association alone; `"reid+geometry"`
            — every person pair with mutually visible parts yields a PnP hypothesis and
            the hypothesis whose pose explains the most key-points (greedy one-to-one assignment of
            people by inlier count) fixes the associations. SSIM alone ranks the right leader
            person first for only a minority of wide-baseline views of look-alike divers (see
            `seascope bench pose`); the geometric check is what makes those views usable.
        weights, max_cost: multi-cue weights (`associate.DEFAULT_WEIGHTS`) and rejection cost.
        ssim_max_side: multi-cue SSIM patches are shrunk to this longest side (speed; None = full).
        track: multi-cue — use the previous `estimate` call's association as the temporal cue
            (per follower index; reset with `reset_tracking()`).
        assoc_options: keyword arguments of the first association round (`associate_follower`:
            `top`, `keep_best`, `refine_rounds`, tolerances); the second round uses top 2, best 3.
        joint_start: multi-cue, stereo leader — also start the bundle from all views at once
            (`factor`: affine factorization + a linear solve for structure and translations) and
            keep whichever bundle explains the leader's and followers' key-points better. With one or
            two divers the per-follower starts (PnP on the short-baseline stereo points, essential
            matrix of ~12 joints) land 20–140° off and the bundle stays there.
    """

    def __init__(
        self,
        detector: Detector | None = None,
        delta_min: float = DELTA_MIN,
        refine: bool = True,
        max_epipolar_px: float = 3.0,
        ransac_px: float = 4.0,
        refine_iters: int = 100,
        min_correspondences: int = 6,
        smooth_sigma: float = 1.5,
        association: str = "multi-cue",
        stereo_scan_px: float = 8.0,
        joint_ba: bool = False,
        weights: dict[str, float] | None = None,
        max_cost: float = asc.MAX_COST,
        ssim_max_side: int | None = 48,
        track: bool = False,
        uncertain_px: float = 3.0,
        assoc_options: dict | None = None,
        joint_start: bool = True,
    ) -> None:
        self.assoc_options = dict(assoc_options or {})
        self.joint_start = bool(joint_start)
        self.stereo_scan_px = float(stereo_scan_px)
        self.joint_ba = bool(joint_ba)
        if association not in ASSOCIATIONS:
            raise ValueError(f"association must be one of {', '.join(ASSOCIATIONS)}")
        self.weights = dict(asc.DEFAULT_WEIGHTS if weights is None else weights)
        self.max_cost, self.ssim_max_side = float(max_cost), ssim_max_side
        self.track, self.uncertain_px = bool(track), float(uncertain_px)
        self._prev: dict[int, dict] = {}
        self.association = association
        self.detector = detector
        self.delta_min, self.refine = float(delta_min), bool(refine)
        self.max_epipolar_px, self.ransac_px = float(max_epipolar_px), float(ransac_px)
        self.verify_px = 3 * self.ransac_px  # inlier threshold of the association hypotheses
        self.refine_iters, self.min_corr = int(refine_iters), int(min_correspondences)
        self.smooth_sigma = float(smooth_sigma)

    def _prep(self, img: np.ndarray | None) -> np.ndarray | None:
        if img is None or self.smooth_sigma <= 0:
            return img
        import cv2

        return cv2.GaussianBlur(img, (0, 0), self.smooth_sigma)

    def _leader(self, leader_left, leader_right, kpin: dict, ms: dict):
        """The leader's key-points (detected or given) and its prepared left / right images."""
        kl = self._detect(leader_left, kpin.get("leader_left"), ms)
        if len(kl) == 0:
            raise NoPersonError("no person found in the leader image (leader_left)")
        return kl, self._prep(leader_left), self._prep(leader_right)

    def _detect(self, img: np.ndarray, given: np.ndarray | None, ms: dict) -> np.ndarray:
        if given is not None:
            return np.asarray(given, np.float32).reshape(-1, 18, 2)
        if self.detector is None:
            raise ValueError("no key-points given and no detector configured")
        t0 = time.perf_counter()
        kp = self.detector(img)
        ms["detect"] += (time.perf_counter() - t0) * 1000
        return kp if len(kp) else empty_keypoints()

    def estimate(
        self,
        leader_left: np.ndarray,
        calibration: StereoCalibration,
        followers: Sequence[np.ndarray],
        leader_right: np.ndarray | None = None,
        leader_depth: np.ndarray | None = None,
        keypoints: dict[str, Any] | None = None,
    ) -> RelativePoseResult:
        """One estimate.

        Args:
            leader_left: `(H, W, 3) uint8 RGB` leader (left) image.
            calibration: leader rig + follower intrinsics.
            followers: follower images.
            leader_right: right stereo image (stereo mode) — or `leader_depth` `(H, W)` (RGB-D mode,
                camera Z times `calibration.depth_scale` = metres).
            keypoints: optional precomputed key-points `{"leader_left", "leader_right", "followers": [...]}`.
        """
        if leader_right is None and leader_depth is None:
            raise ValueError("give leader_right (stereo) or leader_depth (RGB-D)")
        if self.association == "multi-cue":
            return self._estimate_multi(leader_left, calibration, followers, leader_right, leader_depth, keypoints)
        kpin = keypoints or {}
        ms = {k: 0.0 for k in STAGES}
        t_all = time.perf_counter()
        kl, sl, sr = self._leader(leader_left, leader_right, kpin, ms)
        right_obs: dict[tuple[int, int], np.ndarray] = {}
        kr = None
        stereo_matches: list[Match] = []
        P3 = np.full((len(kl), 18, 3), np.nan)
        if leader_right is not None:
            kr = self._detect(leader_right, kpin.get("leader_right"), ms)
            if len(kr) == 0:
                raise NoPersonError("no person found in the leader's right image (leader_right)")
            t0 = time.perf_counter()
            stereo_matches = match_persons(sr, kr, sl, kl, self.delta_min)
            if self.association == "reid+geometry":
                self._verify_stereo(stereo_matches, kr, kl, calibration)
            ms["reid"] += (time.perf_counter() - t0) * 1000
            ids: list = []
            pl: Any = []
            pr: Any = []
            for m in stereo_matches:
                if m.leader is None:
                    continue
                ok = valid_mask(kl[m.leader]) & valid_mask(kr[m.follower])
                for j in np.flatnonzero(ok):
                    ids.append((m.leader, j))
                    pl.append(kl[m.leader, j])
                    pr.append(kr[m.follower, j])
            pl, pr = np.array(pl, float).reshape(-1, 2), np.array(pr, float).reshape(-1, 2)
            if self.refine and len(pr):
                t0 = time.perf_counter()
                pr, dirs = epipolar_project(calibration, pl, pr)
                pr = refine_keypoints(
                    sl, pl, sr, pr, max_iters=self.refine_iters, directions=dirs, scan=self.stereo_scan_px
                ).points
                ms["refine"] += (time.perf_counter() - t0) * 1000
            t0 = time.perf_counter()
            X, valid, _ = geo.triangulate_stereo(
                calibration.K_left, calibration.K_right, calibration.T_left_right, pl, pr, self.max_epipolar_px
            )
            for (i, j), x, v, r_ in zip(ids, X, valid, pr):
                if v:
                    P3[i, j] = x
                    right_obs[(i, int(j))] = r_
            ms["triangulate"] += (time.perf_counter() - t0) * 1000
        else:
            assert leader_depth is not None  # estimate() checked: one of right / depth is given
            _depth_leader_points(calibration, leader_depth, kl, P3, ms)
        _require_leader_points(P3)

        outs: list[FollowerEstimate] = []
        kfs_all: list[np.ndarray] = []
        kf_given = kpin.get("followers")
        for fi, img in enumerate(followers):
            kf = self._detect(img, None if kf_given is None else kf_given[fi], ms)
            kfs_all.append(kf)
            est = self._follower(fi, self._prep(img), kf, sl, kl, P3, calibration.K_follower(fi), ms)
            if self.joint_ba and leader_right is not None and est.matches:
                t0 = time.perf_counter()
                self._joint_ba(est, kf, kl, P3, right_obs, calibration, calibration.K_follower(fi))
                ms["joint_ba"] = ms.get("joint_ba", 0.0) + (time.perf_counter() - t0) * 1000
            outs.append(est)
        if followers and all(len(k) == 0 for k in kfs_all):
            raise NoPersonError("no person found in any follower image")
        ms["total"] = (time.perf_counter() - t_all) * 1000
        return RelativePoseResult(kl, kr, stereo_matches, P3, outs, ms, kfs_all)

    def reset_tracking(self) -> None:
        self._prev.clear()

    # -- multi-cue path -------------------------------------------------------------------------
    def _associate_follower(self, fi: int, img, kf, img_l, kl, P3, K, K_l, ms) -> asc.Association:
        """SSIM (`reid` stage) + geometric cues and Hungarian (`association` stage) for follower `fi`."""
        t0 = time.perf_counter()
        sim, parts = similarity_matrix(img, kf, img_l, kl, self.ssim_max_side)
        ms["reid"] += (time.perf_counter() - t0) * 1000
        t0 = time.perf_counter()
        prev = self._prev.get(fi) if self.track else None
        a = asc.associate_follower(
            kf, kl, P3, K, K_l, 1.0 - sim, self.weights, prev, self.max_cost, **self.assoc_options
        )
        a.cues["combined"] = a.cost
        a.sim, a.parts = sim, parts
        ms["association"] += (time.perf_counter() - t0) * 1000
        return a

    @staticmethod
    def _matches(a: asc.Association, sim, parts) -> list[Match]:
        out = []
        for i in range(sim.shape[0]):
            j = a.pairs.get(i)
            cand = [None if not np.isfinite(v) else float(v) for v in sim[i]]
            best = int(np.nanargmax(sim[i])) if np.isfinite(sim[i]).any() else None
            out.append(
                Match(
                    i,
                    j,
                    None if j is None else cand[j],
                    parts[i][j] if j is not None else {},
                    cand,
                    ssim_leader=best,
                    verified=j is not None,
                    parts_all=parts[i],
                )
            )
        return out

    def _estimate_multi(self, leader_left, cal: StereoCalibration, followers, leader_right, leader_depth, keypoints):
        from app.systems.relative_pose.joint import bundle_adjust_fixed, pose_from_essential_scaled

        kpin = keypoints or {}
        ms = {k: 0.0 for k in STAGES_MULTI}
        t_all = time.perf_counter()
        kl, sl, sr = self._leader(leader_left, leader_right, kpin, ms)
        P3 = np.full((len(kl), 18, 3), np.nan)
        right_uv = np.full((len(kl), 18, 2), np.nan)
        kr, stereo_matches = None, []
        if leader_right is not None:
            kr = self._detect(leader_right, kpin.get("leader_right"), ms)
            if len(kr) == 0:
                raise NoPersonError("no person found in the leader's right image (leader_right)")
            t0 = time.perf_counter()
            sim, parts = similarity_matrix(sr, kr, sl, kl, self.ssim_max_side)
            ms["reid"] += (time.perf_counter() - t0) * 1000
            t0 = time.perf_counter()
            F = geo.fundamental_from_pose(cal.K_left, cal.K_right, geo.invert(cal.T_left_right))
            cues = {"ssim": 1.0 - sim, "geometry": asc.epipolar_cost(kr, kl, F, self.max_epipolar_px)}
            a_st = asc.Association(
                *asc.hungarian(asc.combine(cues, self.weights), self.max_cost)[:1],
                asc.combine(cues, self.weights),
                cues,
            )
            stereo_matches = self._matches(a_st, sim, parts)
            ms["association"] += (time.perf_counter() - t0) * 1000
            t0 = time.perf_counter()
            for i, j in a_st.pairs.items():
                ok = valid_mask(kl[j]) & valid_mask(kr[i])
                js = np.flatnonzero(ok)
                X, v, _ = geo.triangulate_stereo(
                    cal.K_left,
                    cal.K_right,
                    cal.T_left_right,
                    kl[j, js].astype(float),
                    kr[i, js].astype(float),
                    self.max_epipolar_px,
                )
                P3[j, js[v]] = X[v]
                right_uv[j, js[v]] = kr[i, js[v]]
            ms["triangulate"] += (time.perf_counter() - t0) * 1000
        else:
            _depth_leader_points(cal, leader_depth, kl, P3, ms)
        _require_leader_points(P3)
        kf_given = kpin.get("followers")
        kfs = [self._detect(img, None if kf_given is None else kf_given[fi], ms) for fi, img in enumerate(followers)]
        if followers and all(len(k) == 0 for k in kfs):
            raise NoPersonError("no person found in any follower image")
        imgs = [np.asarray(self._prep(im)) for im in followers]
        Ks = [cal.K_follower(fi) for fi in range(len(followers))]
        assoc: list[asc.Association | None] = [None] * len(followers)
        a: asc.Association | None = None
        for fi, kf in enumerate(kfs):
            if len(kf):
                assoc[fi] = self._associate_follower(fi, imgs[fi], kf, sl, kl, P3, Ks[fi], cal.K_left, ms)
        P3b = P3
        T_f: list[np.ndarray | None] = [None] * len(followers)
        resid: list[np.ndarray] = [np.zeros(0)] * len(followers)
        obs_f: list[tuple] = [((), np.zeros((0, 2)), np.zeros((0, 2)))] * len(followers)
        obs_all: list[tuple] = list(obs_f)  # every associated joint (before the per-follower RANSAC)
        for rnd in range(2 if leader_right is not None else 1):
            if rnd == 1:  # re-associate on the bundle-adjusted 3D
                changed = False
                for fi, kf in enumerate(kfs):
                    if len(kf):
                        t0 = time.perf_counter()
                        prev = self._prev.get(fi) if self.track else None
                        a0 = assoc[fi]
                        assert a0 is not None
                        a = asc.associate_follower(
                            kf,
                            kl,
                            P3b,
                            Ks[fi],
                            cal.K_left,
                            a0.cues.get("ssim"),
                            self.weights,
                            prev,
                            self.max_cost,
                            top=2,
                            keep_best=3,
                        )
                        a.cues["combined"] = a.cost
                        a.sim, a.parts = a0.sim, a0.parts
                        assoc[fi] = a = self._reassociate_hook(fi, a)
                        changed |= a.pairs != a0.pairs
                        ms["association"] += (time.perf_counter() - t0) * 1000
                if not changed:
                    break  # same association as the bundle's: its poses and 3D stand (no second start)
            # per-follower initial pose on the associated joints
            t0 = time.perf_counter()
            for fi, a in enumerate(assoc):
                T_f[fi], obs_f[fi] = None, ((), np.zeros((0, 2)), np.zeros((0, 2)))
                if a is None or not a.pairs:
                    continue
                ids: list = []
                pf: Any = []
                pl: Any = []
                for i, j in a.pairs.items():
                    for jt in np.flatnonzero(valid_mask(kfs[fi][i]) & np.all(np.isfinite(P3b[j]), axis=1)):
                        ids.append((j, int(jt)))
                        pf.append(kfs[fi][i, jt])
                        pl.append(kl[j, jt])
                pf, pl = np.asarray(pf, float).reshape(-1, 2), np.asarray(pl, float).reshape(-1, 2)
                obs_f[fi] = obs_all[fi] = (ids, pf, pl)
                if len(ids) < self.min_corr:
                    continue
                X = np.array([P3b[j, jt] for j, jt in ids])
                r = geo.solve_pnp(
                    X, pf, Ks[fi], ransac_px=self.ransac_px * (1.5 if rnd else 3), min_inliers=self.min_corr
                )
                if rnd == 0 and leader_right is not None:
                    # depth-free start: essential matrix leader-left ↔ follower, scale from the stereo pair
                    pr_ = np.array([right_uv[j, jt] for j, jt in ids])
                    Te, inl_e = pose_from_essential_scaled(
                        pl, pf, cal.K_left, Ks[fi], pr_, cal.K_right, cal.T_left_right
                    )
                    if (
                        Te is not None
                        and inl_e.sum() >= max(self.min_corr, 0.6 * len(ids))
                        and (not r.ok or inl_e.sum() >= len(r.inliers))
                    ):
                        T_f[fi] = Te
                        obs_f[fi] = ([p_ for p_, k_ in zip(ids, inl_e) if k_], pf[inl_e], pl[inl_e])
                        continue
                if r.ok:  # only the RANSAC inliers enter the bundle (a wrong pair must not bend it)
                    T_f[fi] = r.T_cam_frame
                    keep = np.zeros(len(ids), bool)
                    keep[r.inliers] = True
                    obs_f[fi] = ([p_ for p_, k_ in zip(ids, keep) if k_], pf[keep], pl[keep])
                elif a.hypothesis_T is not None:
                    T_f[fi] = a.hypothesis_T
            ms["pnp"] += (time.perf_counter() - t0) * 1000
            if leader_right is None:
                break
            starts = []
            if rnd == 0 and self.joint_start:
                # more starts: all views at once (`factor`, both Necker candidates); the bundle that
                # explains the key-points best wins
                t0 = time.perf_counter()
                starts = self._joint_start(kl, P3, right_uv, obs_all, cal, Ks)
                ms["joint_start"] += (time.perf_counter() - t0) * 1000
            t0 = time.perf_counter()
            P3b, T_f, resid = self._bundle(kl, P3, right_uv, obs_f, T_f, cal, Ks, bundle_adjust_fixed)
            if starts:
                score = self._score(kl, right_uv, P3b, T_f, obs_all, Ks, cal)
                for T_s, X_s in starts:
                    P3j, T_j, res_j = self._bundle(
                        kl, P3, right_uv, obs_all, T_s, cal, Ks, bundle_adjust_fixed, X_init=X_s
                    )
                    sc = self._score(kl, right_uv, P3j, T_j, obs_all, Ks, cal)
                    if sc < score:
                        P3b, T_f, resid, obs_f, score = P3j, T_j, res_j, list(obs_all), sc
            ms["joint_ba"] += (time.perf_counter() - t0) * 1000
        # SSIM refinement (§3.3.3) of the uncertain follower key-points only, then one more bundle
        if self.refine and leader_right is not None:
            t0 = time.perf_counter()
            changed = False
            for fi, (ids, pf, pl) in enumerate(obs_f):
                if len(ids) == 0 or T_f[fi] is None or len(resid[fi]) != len(ids):
                    continue
                unc = np.flatnonzero((resid[fi] > self.uncertain_px) & (resid[fi] < 8 * self.uncertain_px))
                if len(unc):
                    pf = pf.copy()
                    pf[unc] = refine_keypoints(
                        sl, pl[unc], imgs[fi], pf[unc], max_iters=min(self.refine_iters, 30)
                    ).points
                    obs_f[fi] = (ids, pf, pl)
                    changed = True
            ms["refine"] += (time.perf_counter() - t0) * 1000
            if changed:
                t0 = time.perf_counter()
                P3b, T_f, resid = self._bundle(kl, P3, right_uv, obs_f, T_f, cal, Ks, bundle_adjust_fixed)
                ms["joint_ba"] += (time.perf_counter() - t0) * 1000
        outs = []
        for fi, kf in enumerate(kfs):
            a = assoc[fi]
            if a is None:
                outs.append(FollowerEstimate(fi, False, error="no person found in this follower image"))
                continue
            ids, pf, _ = obs_f[fi]
            est = FollowerEstimate(
                fi,
                False,
                matches=self._matches(a, a.sim, a.parts),
                correspondences=len(ids),
                points_raw=np.asarray(
                    [
                        kf[i, jt]
                        for i, j in a.pairs.items()
                        for jt in np.flatnonzero(valid_mask(kf[i]) & np.all(np.isfinite(P3b[j]), axis=1))
                    ],
                    float,
                ).reshape(-1, 2),
                points_refined=pf,
                point_ids=list(ids),
                cues=a.cues,
            )
            if not a.pairs:
                est.error = "no follower person could be associated with a leader person (combined cost > max_cost)"
            elif len(ids) < self.min_corr:
                est.error = f"{len(ids)} key-point correspondences with 3D points; need {self.min_corr}"
            elif (T_fi := T_f[fi]) is None:
                est.error = "no pose: PnP / bundle adjustment failed"
            else:
                e = (
                    resid[fi]
                    if len(resid[fi]) == len(ids)
                    else geo.reprojection_errors(Ks[fi], T_fi, np.array([P3b[j, jt] for j, jt in ids]), pf)
                )
                inl = e < self.ransac_px
                est.inliers, est.rmse_px = (
                    int(inl.sum()),
                    float(np.sqrt(np.mean(e[inl] ** 2))) if inl.any() else float("nan"),
                )
                est.T_leader_follower = geo.invert(T_fi)
                if est.inliers >= self.min_corr:
                    est.ok = True
                else:
                    est.error = (
                        f"{est.inliers} key-points within {self.ransac_px} px after the bundle adjustment; "
                        f"need {self.min_corr}"
                    )
            outs.append(est)
            if self.track:
                self._prev[fi] = {"kf": kf.copy(), "kl": kl.copy(), "pairs": dict(a.pairs)}
        ms["total"] = (time.perf_counter() - t_all) * 1000
        return RelativePoseResult(kl, kr, stereo_matches, P3b, outs, ms, kfs)

    def _reassociate_hook(self, fi: int, a: asc.Association) -> asc.Association:
        return a

    def _joint_start(self, kl, P3, right_uv, obs_all, cal: StereoCalibration, Ks):
        """Follower poses and 3D of every associated joint from all views at once (`factor.joint_start`):
        `[([T_cam_leader or None per follower], (N_l, 18, 3) points)]` per Necker candidate (may be empty)."""
        from app.systems.relative_pose.factor import joint_start

        fin = np.all(np.isfinite(P3), axis=2) & np.all(np.isfinite(right_uv), axis=2)
        kl_pts = {(int(j), int(jt)): kl[j, jt].astype(float) for j, jt in zip(*np.nonzero(fin))}
        right_pts = {k: right_uv[k] for k in kl_pts}
        fol = {
            fi: {(int(j), int(jt)): x for (j, jt), x in zip(ids, pf)}
            for fi, (ids, pf, _) in enumerate(obs_all)
            if len(ids) >= self.min_corr
        }
        if len(fol) < 2:
            return []
        out = []
        for T_c, pts in joint_start(
            kl_pts,
            right_pts,
            fol,
            cal.K_left,
            cal.K_right,
            cal.T_left_right,
            {fi: Ks[fi] for fi in fol},
            self.ransac_px,
            self.min_corr,
        ):
            X = np.full_like(P3, np.nan)
            for (j, jt), x in pts.items():
                X[j, jt] = x
            out.append(([T_c.get(fi) for fi in range(len(obs_all))], X))
        return out

    def _score(self, kl, right_uv, P3b, T_f, obs_all, Ks, cal: StereoCalibration) -> float:
        """Truncated squared reprojection error (τ = `ransac_px`) of every leader and associated
        follower observation under a bundle's result; an observation without a pose or point costs τ²."""
        tau = self.ransac_px
        cost = 0.0
        fin = np.all(np.isfinite(P3b), axis=2)
        for T, K, uvs in ((np.eye(4), cal.K_left, kl), (geo.invert(cal.T_left_right), cal.K_right, right_uv)):
            ok = fin & np.all(np.isfinite(uvs), axis=2)
            e = geo.reprojection_errors(K, T, P3b[ok], uvs[ok].astype(float))
            cost += float((np.minimum(np.nan_to_num(e, nan=tau), tau) ** 2).sum())
        for fi, (ids, pf, _) in enumerate(obs_all):
            if len(ids) == 0:
                continue
            if T_f[fi] is None:
                cost += len(ids) * tau**2
                continue
            X = np.array([P3b[j, jt] for j, jt in ids]).reshape(-1, 3)
            Xc = X @ T_f[fi][:3, :3].T + T_f[fi][:3, 3]
            e = np.where(Xc[:, 2] > 0, geo.reprojection_errors(Ks[fi], T_f[fi], X, pf), tau)
            cost += float((np.minimum(np.nan_to_num(e, nan=tau), tau) ** 2).sum())
        return cost

    def _bundle(self, kl, P3, right_uv, obs_f, T_f, cal, Ks, ba_fn, X_init: np.ndarray | None = None):
        """Leader-left + right (fixed) and every posed follower; a follower whose median residual
        stays over 3 × `ransac_px` is dropped and the bundle redone without it. `X_init`: start
        points (NaN: the stereo point)."""
        pts = {(j, jt): n for n, (j, jt) in enumerate(zip(*np.nonzero(np.all(np.isfinite(P3), axis=2))))}
        keys = list(pts)
        X0 = np.array(
            [P3[j, jt] if X_init is None or not np.all(np.isfinite(X_init[j, jt])) else X_init[j, jt] for j, jt in keys]
        ).reshape(-1, 3)
        use = [fi for fi, T in enumerate(T_f) if T is not None]
        for _ in range(3):
            oc, op, uv = [], [], []
            for (j, jt), n in pts.items():
                oc.append(0)
                op.append(n)
                uv.append(kl[j, jt])
                if np.all(np.isfinite(right_uv[j, jt])):
                    oc.append(1)
                    op.append(n)
                    uv.append(right_uv[j, jt])
            Ts, Kc, cam_of = [np.eye(4), geo.invert(cal.T_left_right)], [cal.K_left, cal.K_right], {}
            for fi in use:
                ids, pf, _ = obs_f[fi]
                cam_of[fi] = len(Ts)
                Ts.append(T_f[fi])
                Kc.append(Ks[fi])
                for pid, x in zip(ids, pf):
                    oc.append(cam_of[fi])
                    op.append(pts[pid])
                    uv.append(x)
            if len(X0) == 0:
                return P3, T_f, [np.zeros(0)] * len(T_f)
            oc_a, op_a, uv_a = np.array(oc), np.array(op), np.array(uv).reshape(-1, 2)
            keep = np.ones(len(oc_a), bool)
            for _r in range(2):  # drop follower observations far off the first fit, refit
                ba = ba_fn(Ts, X0, oc_a[keep], op_a[keep], uv_a[keep], Kc, n_fixed=2)
                res_all = np.full(len(oc_a), np.inf)
                res_all[keep] = ba.residuals
                out = keep & (oc_a >= 2) & (res_all > 2.5 * self.ransac_px)
                if not out.any():
                    break
                keep &= ~out
            bad = [
                fi
                for fi in use
                if not np.any(keep & (oc_a == cam_of[fi]))
                or np.median(res_all[oc_a == cam_of[fi]]) > 3 * self.ransac_px
            ]
            if not bad:
                break
            use = [fi for fi in use if fi not in bad]
        P3b = np.full_like(P3, np.nan)
        for (j, jt), n in pts.items():
            P3b[j, jt] = ba.points[n]
        T_out: list[np.ndarray | None] = [None] * len(T_f)
        res: list[np.ndarray] = [np.zeros(0)] * len(T_f)
        for fi in range(len(T_f)):
            if fi in cam_of and fi in use:
                T_out[fi] = ba.T_cams[cam_of[fi]]
                ids, pf, _ = obs_f[fi]
                X = np.array([P3b[j, jt] for j, jt in ids]).reshape(-1, 3)
                res[fi] = geo.reprojection_errors(Ks[fi], T_out[fi], X, pf)
            elif T_f[fi] is not None:  # dropped: keep its own PnP on the refined points
                ids, pf, _ = obs_f[fi]
                X = np.array([P3b[j, jt] for j, jt in ids])
                r = geo.solve_pnp(X, pf, Ks[fi], ransac_px=self.ransac_px, min_inliers=self.min_corr)
                if r.ok:
                    T_out[fi] = r.T_cam_frame
                    res[fi] = geo.reprojection_errors(Ks[fi], r.T_cam_frame, X, pf)
        return P3b, T_out, res

    def _pairs(self, kf, kl, P3, i, j):
        ok = valid_mask(kf[i]) & valid_mask(kl[j]) & np.all(np.isfinite(P3[j]), axis=1)
        js = np.flatnonzero(ok)
        return js, P3[j, js], kf[i, js].astype(float)

    def _joint_ba(self, est: FollowerEstimate, kf, kl, P3, right_obs, cal: StereoCalibration, K) -> None:
        pairs = [(m.follower, m.leader) for m in est.matches if m.leader is not None]
        ids: list = []
        pl: Any = []
        pf: Any = []
        for i, j in pairs:
            ok = valid_mask(kf[i]) & valid_mask(kl[j])
            for jt in np.flatnonzero(ok):
                ids.append((j, int(jt)))
                pl.append(kl[j, jt])
                pf.append(kf[i, jt])
        if len(ids) < 8:
            return
        pl, pf = np.asarray(pl, float), np.asarray(pf, float)
        if est.point_ids and self.refine:  # use the refined follower points where there are some
            ref = {pid: q for pid, q in zip(est.point_ids, est.points_refined)}
            pf = np.array([ref.get(pid, q) for pid, q in zip(ids, pf)])
        T_r = geo.invert(cal.T_left_right)
        inits = []
        if est.T_leader_follower is not None:
            inits.append(geo.invert(est.T_leader_follower))
        try:
            F, inl = geo.fundamental_ransac(pl, pf, 2.0, iterations=500)
            E = geo.essential_from_fundamental(F, cal.K_left, K)
            R, t, _ = geo.pose_from_essential(E, cal.K_left, K, pl[inl], pf[inl])
            Xu = geo.triangulate_dlt(geo.projection(cal.K_left, np.eye(4)), geo.projection(K, geo.make_T(R, t)), pl, pf)
            p3 = np.array([P3[j, jt] for j, jt in ids])
            okp = np.all(np.isfinite(p3), axis=1) & (Xu[:, 2] > 0)
            if okp.sum() >= 4:
                sc = float(np.median(np.linalg.norm(p3[okp], axis=1) / np.linalg.norm(Xu[okp], axis=1)))
                inits.append(geo.make_T(R, t * sc))
        except (ValueError, np.linalg.LinAlgError):
            pass
        best = None
        for T0 in inits:
            X0 = geo.triangulate_dlt(geo.projection(cal.K_left, np.eye(4)), geo.projection(K, T0), pl, pf)
            if not np.all(np.isfinite(X0)) or (X0[:, 2] <= 0).mean() > 0.5:
                continue
            oc, op, uv = [0] * len(ids) + [2] * len(ids), list(range(len(ids))) * 2, list(pl) + list(pf)
            for n, pid in enumerate(ids):
                if pid in right_obs:
                    oc.append(1)
                    op.append(n)
                    uv.append(right_obs[pid])
            ba = geo.bundle_adjust(
                [np.eye(4), T_r, T0],
                X0,
                np.array(oc),
                np.array(op),
                np.array(uv),
                [cal.K_left, cal.K_right, K],
                n_fixed=2,
                max_nfev=100,
            )
            if best is None or ba.rmse_after < best.rmse_after:
                best = ba
        if best is not None and np.isfinite(best.rmse_after) and best.rmse_after < 4 * self.ransac_px:
            est.T_leader_follower = geo.invert(best.T_cams[2])
            est.ok, est.error = True, ""
            est.rmse_px = best.rmse_after
            est.inliers = len(ids)

    def _verify_stereo(self, matches: list[Match], kr, kl, cal: StereoCalibration) -> None:
        """Stereo association by the epipolar constraint: joints of a (right, left) person pair that
        lie on their epipolar lines with positive depth; greedy one-to-one by that count."""
        counts = {}
        for m in matches:
            for j, c in enumerate(m.candidates):
                if c is None:
                    continue
                ok = valid_mask(kr[m.follower]) & valid_mask(kl[j])
                if ok.sum() == 0:
                    continue
                _, valid, _ = geo.triangulate_stereo(
                    cal.K_left, cal.K_right, cal.T_left_right, kl[j][ok], kr[m.follower][ok], self.max_epipolar_px
                )
                counts[(m.follower, j)] = int(valid.sum())
        used_f, used_l, assign = set(), set(), {}
        for (i, j), n in sorted(
            counts.items(), key=lambda kv: (-kv[1], -(matches[kv[0][0]].candidates[kv[0][1]] or 0))
        ):
            if n < 3 or i in used_f or j in used_l:
                continue
            used_f.add(i)
            used_l.add(j)
            assign[i] = j
        for m in matches:
            m.verified = m.follower in assign
            m.leader = assign.get(m.follower)
            m.score = None if m.leader is None else m.candidates[m.leader]
            m.parts = {} if m.leader is None else m.parts_all[m.leader]

    def _verify(self, matches: list[Match], kf, kl, P3, K) -> None:
        """Geometric verification of the person association (see `association`)."""
        thr = self.verify_px
        cands = [(m.follower, j) for m in matches for j, c in enumerate(m.candidates) if c is not None]
        corr = {(i, j): self._pairs(kf, kl, P3, i, j) for i, j in cands}
        best = None
        for js, X, x in corr.values():
            if len(js) < self.min_corr:
                continue
            r = geo.solve_pnp(X, x, K, ransac_px=thr, min_inliers=max(4, self.min_corr // 2), iterations=100)
            if not r.ok:
                continue
            counts = {}
            for key, (js2, X2, x2) in corr.items():
                if len(js2):
                    Xc = X2 @ r.T_cam_frame[:3, :3].T + r.T_cam_frame[:3, 3]
                    front = Xc[:, 2] > 0
                    e = geo.reprojection_errors(K, r.T_cam_frame, X2, x2)
                    counts[key] = int(((e < thr) & front).sum())
            used_f, used_l, assign, score = set(), set(), {}, 0
            for key, n in sorted(counts.items(), key=lambda kv: -kv[1]):
                if n < 3 or key[0] in used_f or key[1] in used_l:
                    continue
                used_f.add(key[0])
                used_l.add(key[1])
                assign[key[0]] = key[1]
                score += n
            if best is None or score > best[0]:
                best = (score, assign)
        assign = best[1] if best else {}
        for m in matches:
            m.verified = m.follower in assign
            m.leader = assign.get(m.follower)
            m.score = None if m.leader is None else m.candidates[m.leader]
            m.parts = {} if m.leader is None else m.parts_all[m.leader]

    def _follower(self, fi, img, kf, img_l, kl, P3, K, ms) -> FollowerEstimate:
        if len(kf) == 0:
            return FollowerEstimate(fi, False, error="no person found in this follower image")
        t0 = time.perf_counter()
        matches = match_persons(img, kf, img_l, kl, self.delta_min)
        if self.association == "reid+geometry":
            self._verify(matches, kf, kl, P3, K)
        ms["reid"] += (time.perf_counter() - t0) * 1000
        ids: list = []
        pl: Any = []
        pf: Any = []
        X: Any = []
        for m in matches:
            if m.leader is None:
                continue
            ok = valid_mask(kf[m.follower]) & valid_mask(kl[m.leader]) & np.all(np.isfinite(P3[m.leader]), axis=1)
            for j in np.flatnonzero(ok):
                ids.append((m.leader, int(j)))
                pl.append(kl[m.leader, j])
                pf.append(kf[m.follower, j])
                X.append(P3[m.leader, j])
        pl, pf, X = (np.array(a, float).reshape(-1, d) for a, d in ((pl, 2), (pf, 2), (X, 3)))
        est = FollowerEstimate(
            fi, False, matches=matches, correspondences=len(pf), points_raw=pf, points_refined=pf, point_ids=ids
        )
        if not any(m.leader is not None for m in matches):
            est.error = f"no follower person matched a leader person (SSIM < δmin = {self.delta_min})"
            return est
        if len(pf) < self.min_corr:
            est.error = f"{len(pf)} key-point correspondences with 3D points; need {self.min_corr}"
            return est
        pfr = pf
        if self.refine:
            t0 = time.perf_counter()
            pfr = refine_keypoints(img_l, pl, img, pf, max_iters=self.refine_iters).points
            ms["refine"] += (time.perf_counter() - t0) * 1000
            est.points_refined = pfr
        t0 = time.perf_counter()
        raw = geo.solve_pnp(X, pf, K, ransac_px=self.ransac_px, min_inliers=self.min_corr)
        res = geo.solve_pnp(X, pfr, K, ransac_px=self.ransac_px, min_inliers=self.min_corr) if self.refine else raw
        ms["pnp"] += (time.perf_counter() - t0) * 1000
        est.rmse_px_raw = raw.rmse_px
        if raw.ok:
            est.T_leader_follower_raw = raw.T_frame_cam
        if not res.ok:
            est.error = f"PnP failed: {res.reason}"
            return est
        est.ok, est.T_leader_follower, est.inliers, est.rmse_px = True, res.T_frame_cam, len(res.inliers), res.rmse_px
        return est


def sfm_from_images(
    images: Sequence[np.ndarray],
    K: np.ndarray | Sequence[np.ndarray],
    detector: Detector | None = None,
    keypoints: Sequence[np.ndarray] | None = None,
    delta_min: float = DELTA_MIN,
    refine: bool = True,
    smooth_sigma: float = 1.5,
    bundle: bool = True,
) -> dict[str, Any]:
    """Structure from motion with body-pose key-points as the only features (dissertation §3.4.1).

    Image 0 is the reference: every other image's people are associated with image 0's by ReId,
    their key-points refined against image 0's, and each (person of image 0, joint) becomes a track.
    Returns camera poses `T_world_cam` (world = camera 0, scale: ‖baseline 0→1‖ = 1), 3D points,
    reprojection RMSE before/after bundle adjustment and per-stage ms.
    """
    import cv2

    ms = {"detect": 0.0, "reid": 0.0, "refine": 0.0, "sfm": 0.0}
    V = len(images)
    if V < 2:
        raise ValueError("SfM needs at least two images")
    Ks = (
        [parse_K(k, f"K[{i}]") for i, k in enumerate(K)]
        if np.asarray(K, dtype=object).ndim == 1 and len(K) == V and np.asarray(K[0]).ndim == 2
        else [parse_K(K)] * V
    )
    kps = []
    for i, img in enumerate(images):
        if keypoints is not None:
            kps.append(np.asarray(keypoints[i], np.float32).reshape(-1, 18, 2))
            continue
        if detector is None:
            raise ValueError("no key-points given and no detector configured")
        t0 = time.perf_counter()
        kps.append(detector(img))
        ms["detect"] += (time.perf_counter() - t0) * 1000
    if len(kps[0]) == 0:
        raise NoPersonError("no person found in image 0 (the SfM reference image)")
    prep = [cv2.GaussianBlur(im, (0, 0), smooth_sigma) if smooth_sigma > 0 else im for im in images]
    n0 = len(kps[0])
    tracks = np.full((V, n0 * 18, 2), np.nan)
    ok0 = valid_mask(kps[0])
    tracks[0][ok0.ravel()] = kps[0].reshape(-1, 2)[ok0.ravel()]
    all_matches: list[list[dict]] = []
    for v in range(1, V):
        if len(kps[v]) == 0:
            all_matches.append([])
            continue
        t0 = time.perf_counter()
        matches = match_persons(prep[v], kps[v], prep[0], kps[0], delta_min)
        ms["reid"] += (time.perf_counter() - t0) * 1000
        all_matches.append([m.as_dict() for m in matches])
        ids: list = []
        p0: list = []
        pv: Any = []
        for m in matches:
            if m.leader is None:
                continue
            both = valid_mask(kps[v][m.follower]) & valid_mask(kps[0][m.leader])
            for j in np.flatnonzero(both):
                ids.append(m.leader * 18 + j)
                p0.append(kps[0][m.leader, j])
                pv.append(kps[v][m.follower, j])
        pv = np.array(pv, float).reshape(-1, 2)
        if refine and len(pv):
            t0 = time.perf_counter()
            pv = refine_keypoints(prep[0], np.array(p0, float), prep[v], pv).points
            ms["refine"] += (time.perf_counter() - t0) * 1000
        tracks[v, ids] = pv
    t0 = time.perf_counter()
    res = geo.sfm(tracks, Ks, bundle=bundle)
    ms["sfm"] = (time.perf_counter() - t0) * 1000
    pts = [
        {"person": int(m // 18), "joint": int(m % 18), "xyz": np.round(X, 5).tolist()}
        for m, X in enumerate(res.points)
        if np.all(np.isfinite(X))
    ]
    cams = [
        {"index": i, "registered": bool(r), "T_world_cam": np.round(T, 6).tolist() if r else None}
        for i, (T, r) in enumerate(zip(res.poses, res.registered))
    ]
    f = lambda v: None if not np.isfinite(v) else round(float(v), 4)  # noqa: E731 - a one-line local formatter
    return {
        "cameras": cams,
        "points_3d": pts,
        "matches": all_matches,
        "fundamental_inliers": res.inliers_f,
        "reprojection_rmse_px": {"before_ba": f(res.rmse_before_ba), "after_ba": f(res.rmse_after_ba)},
        "scale": "unit baseline between cameras 0 and 1",
        "stage_ms": {k: round(v, 2) for k, v in ms.items()},
    }
