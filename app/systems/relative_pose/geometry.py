"""Multi-view geometry: leader 3D (stereo / RGB-D), follower pose (PnP), structure from motion.

Conventions (OpenCV): `x ~ K [R | t] X` maps frame coordinates `X` to pixels, `[R | t]` being the
*extrinsic* `T_cam_frame`; a pose `T_a_b` (4×4) maps frame-b coordinates into frame a (camera b's
pose in frame a). Stereo calibration is `T_left_right` (the right camera's pose in the left frame,
e.g. a translation `[baseline, 0, 0]` for a rectified rig).

Algorithms and whose implementation they are:
- triangulation: linear DLT (Hartley & Zisserman §12.2), own batched numpy SVD;
- epipolar check: point-to-epipolar-line distance in the right image, `F = K_r^-T [t]x R K_l^-1`;
- PnP: `cv2.solvePnPRansac` (SQPnP minimal solver inside RANSAC) + `cv2.solvePnPRefineLM` on the
  inliers;
- fundamental matrix: normalised 8-point algorithm (Hartley 1997) inside RANSAC on the Sampson
  distance, own implementation; essential matrix `K_2^T F K_1` projected onto singular values
  (1, 1, 0); pose by cheirality over the four `(R, t)` decompositions;
- bundle adjustment: `scipy.optimize.least_squares` (trf, Huber loss) with a sparse Jacobian
  pattern (`jac_sparsity`), camera 0 fixed, rotations as Rodrigues vectors.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np

__all__ = [
    "invert",
    "make_T",
    "projection",
    "project",
    "triangulate_dlt",
    "fundamental_from_pose",
    "epipolar_distance",
    "triangulate_stereo",
    "backproject_depth",
    "PnPResult",
    "solve_pnp",
    "fundamental_8point",
    "fundamental_ransac",
    "essential_from_fundamental",
    "decompose_essential",
    "pose_from_essential",
    "bundle_adjust",
    "BAResult",
    "sfm",
    "SfMResult",
    "rotation_error_deg",
    "reprojection_errors",
]


# -- basics ------------------------------------------------------------------------------------------
def invert(T: np.ndarray) -> np.ndarray:
    R, t = T[:3, :3], T[:3, 3]
    out = np.eye(4)
    out[:3, :3] = R.T
    out[:3, 3] = -R.T @ t
    return out


def make_T(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = np.ravel(t)
    return T


def projection(K: np.ndarray, T_cam_frame: np.ndarray) -> np.ndarray:
    """`3 × 4` projection matrix `K [R | t]` of a camera with extrinsic `T_cam_frame`."""
    return np.asarray(K, float) @ np.asarray(T_cam_frame, float)[:3, :]


def project(K: np.ndarray, T_cam_frame: np.ndarray, X: np.ndarray) -> np.ndarray:
    """Pixels `(N, 2)` of frame points `X (N, 3)`."""
    Xc = X @ T_cam_frame[:3, :3].T + T_cam_frame[:3, 3]
    uv = Xc @ np.asarray(K, float).T
    return uv[:, :2] / uv[:, 2:3]


def rotation_error_deg(R_a: np.ndarray, R_b: np.ndarray) -> float:
    c = (np.trace(R_a.T @ R_b) - 1) / 2
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


def reprojection_errors(K, T_cam_frame, X, x) -> np.ndarray:
    return np.linalg.norm(project(K, T_cam_frame, X) - x, axis=1)


def triangulate_dlt(P1: np.ndarray, P2: np.ndarray, x1: np.ndarray, x2: np.ndarray) -> np.ndarray:
    """Linear (DLT) triangulation of `N` correspondences `x1, x2 (N, 2)` → `(N, 3)`."""
    x1, x2 = np.asarray(x1, float).reshape(-1, 2), np.asarray(x2, float).reshape(-1, 2)
    A = np.stack(
        [
            x1[:, 0, None] * P1[2] - P1[0],
            x1[:, 1, None] * P1[2] - P1[1],
            x2[:, 0, None] * P2[2] - P2[0],
            x2[:, 1, None] * P2[2] - P2[1],
        ],
        axis=1,
    )  # (N, 4, 4)
    A = A / np.linalg.norm(A, axis=2, keepdims=True)
    _, _, vt = np.linalg.svd(A)
    Xh = vt[:, -1]
    return Xh[:, :3] / Xh[:, 3:4]


def _skew(t):
    return np.array([[0, -t[2], t[1]], [t[2], 0, -t[0]], [-t[1], t[0], 0]])


def fundamental_from_pose(K1, K2, T_2_1) -> np.ndarray:
    """`F` with `x2^T F x1 = 0` for cameras whose relative extrinsic is `T_2_1` (frame 1 → camera 2)."""
    R, t = T_2_1[:3, :3], T_2_1[:3, 3]
    F = np.linalg.inv(K2).T @ _skew(t) @ R @ np.linalg.inv(K1)
    return F / np.linalg.norm(F)


def epipolar_distance(F, x1, x2) -> np.ndarray:
    """Distance (px) of `x2` to the epipolar line `F x1` in image 2."""
    h1 = np.c_[x1, np.ones(len(x1))]
    h2 = np.c_[x2, np.ones(len(x2))]
    lines = h1 @ F.T
    return np.abs((lines * h2).sum(1)) / np.maximum(np.linalg.norm(lines[:, :2], axis=1), 1e-12)


def triangulate_stereo(
    K_l, K_r, T_left_right, pts_l, pts_r, max_epipolar_px: float = 3.0, max_depth: float = 100.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Triangulate stereo correspondences in the left camera's frame.

    Returns `(X (N, 3), valid (N,) bool, epipolar distance (N,) px)`; a point is valid when its
    epipolar distance is within `max_epipolar_px` and it lies in front of both cameras (depth
    under `max_depth`).
    """
    pts_l, pts_r = np.asarray(pts_l, float).reshape(-1, 2), np.asarray(pts_r, float).reshape(-1, 2)
    if len(pts_l) == 0:
        return np.zeros((0, 3)), np.zeros(0, bool), np.zeros(0)
    T_r_l = invert(np.asarray(T_left_right, float))
    P1, P2 = projection(K_l, np.eye(4)), projection(K_r, T_r_l)
    X = triangulate_dlt(P1, P2, pts_l, pts_r)
    d = epipolar_distance(fundamental_from_pose(K_l, K_r, T_r_l), pts_l, pts_r)
    zr = X @ T_r_l[:3, :3].T[:, 2] + T_r_l[2, 3]
    valid = (d <= max_epipolar_px) & (X[:, 2] > 0) & (zr > 0) & (X[:, 2] < max_depth)
    return X, valid, d


def backproject_depth(
    K, depth: np.ndarray, pts: np.ndarray, depth_scale: float = 1.0, window: int = 1
) -> tuple[np.ndarray, np.ndarray]:
    """RGB-D: pixels `pts (N, 2)` with depth map `(H, W)` (camera Z; 0 = none) → `(X (N, 3), valid)`.

    The depth of a point is the median of the non-zero depths in its `(2·window+1)²` neighbourhood,
    times `depth_scale` (e.g. 0.001 for millimetre PNGs).
    """
    K = np.asarray(K, float)
    h, w = depth.shape[:2]
    pts = np.asarray(pts, float).reshape(-1, 2)
    X = np.full((len(pts), 3), np.nan)
    valid = np.zeros(len(pts), bool)
    for i, (u, v) in enumerate(pts):
        iu, iv = int(round(u)), int(round(v))
        if not (0 <= iu < w and 0 <= iv < h):
            continue
        nb = depth[max(0, iv - window) : iv + window + 1, max(0, iu - window) : iu + window + 1].astype(float)
        nb = nb[nb > 0]
        if nb.size == 0:
            continue
        z = float(np.median(nb)) * depth_scale
        X[i] = [(u - K[0, 2]) / K[0, 0] * z, (v - K[1, 2]) / K[1, 1] * z, z]
        valid[i] = True
    return X, valid


# -- PnP -----------------------------------------------------------------------------------------------
@dataclass
class PnPResult:
    ok: bool
    T_cam_frame: np.ndarray = field(default_factory=lambda: np.eye(4))  # frame (leader) -> follower camera
    inliers: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    rmse_px: float = float("nan")
    reason: str = ""

    @property
    def T_frame_cam(self) -> np.ndarray:
        """The camera's pose in the frame (follower pose in the leader frame, `T_leader_follower`)."""
        return invert(self.T_cam_frame)


def solve_pnp(
    X: np.ndarray,
    x: np.ndarray,
    K: np.ndarray,
    dist: np.ndarray | None = None,
    ransac_px: float = 4.0,
    iterations: int = 300,
    confidence: float = 0.999,
    min_inliers: int = 6,
) -> PnPResult:
    """Follower pose from 3D leader points `X (N, 3)` and follower pixels `x (N, 2)`.

    RANSAC (SQPnP minimal solver, reprojection threshold `ransac_px`) then Levenberg–Marquardt
    refinement on the inliers.
    """
    X = np.ascontiguousarray(np.asarray(X, np.float64).reshape(-1, 3))
    x = np.ascontiguousarray(np.asarray(x, np.float64).reshape(-1, 2))
    K = np.asarray(K, np.float64)
    dist = np.zeros(5) if dist is None else np.asarray(dist, np.float64)
    if len(X) < max(4, min_inliers):
        return PnPResult(False, reason=f"{len(X)} correspondences, need at least {max(4, min_inliers)}")
    if not (np.all(np.isfinite(X)) and np.all(np.isfinite(x))):
        return PnPResult(False, reason="non-finite correspondences")
    try:
        ok, rvec, tvec, inl = cv2.solvePnPRansac(
            X,
            x,
            K,
            dist,
            iterationsCount=iterations,
            reprojectionError=ransac_px,
            confidence=confidence,
            flags=cv2.SOLVEPNP_SQPNP,
        )
    except cv2.error as exc:  # SQPnP asserts on degenerate point sets (e.g. all points coincide)
        return PnPResult(False, reason=f"PnP failed on a degenerate point set ({str(exc).strip().splitlines()[-1]})")
    if not ok or inl is None or len(inl) < min_inliers:
        return PnPResult(False, reason=f"RANSAC found {0 if inl is None else len(inl)} inliers (need {min_inliers})")
    inl = np.asarray(inl).ravel().astype(np.intp)
    rvec, tvec = cv2.solvePnPRefineLM(X[inl], x[inl], K, dist, rvec, tvec)
    R = cv2.Rodrigues(rvec)[0]
    T = make_T(R, tvec)
    err = reprojection_errors(K, T, X[inl], x[inl])
    return PnPResult(True, T, inl, float(np.sqrt(np.mean(err**2))))


# -- structure from motion ----------------------------------------------------------------------------
def _normalise(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    c = x.mean(0)
    s = np.sqrt(2) / max(np.mean(np.linalg.norm(x - c, axis=1)), 1e-12)
    T = np.array([[s, 0, -s * c[0]], [0, s, -s * c[1]], [0, 0, 1]])
    return np.c_[x, np.ones(len(x))] @ T.T, T


def fundamental_8point(x1: np.ndarray, x2: np.ndarray) -> np.ndarray:
    """Normalised 8-point algorithm (≥ 8 correspondences), rank 2 enforced; `x2^T F x1 = 0`."""
    x1, x2 = np.asarray(x1, float), np.asarray(x2, float)
    if len(x1) < 8:
        raise ValueError("the 8-point algorithm needs at least 8 correspondences")
    h1, T1 = _normalise(x1)
    h2, T2 = _normalise(x2)
    A = np.stack(
        [
            h2[:, 0] * h1[:, 0],
            h2[:, 0] * h1[:, 1],
            h2[:, 0],
            h2[:, 1] * h1[:, 0],
            h2[:, 1] * h1[:, 1],
            h2[:, 1],
            h1[:, 0],
            h1[:, 1],
            np.ones(len(h1)),
        ],
        axis=1,
    )
    F = np.linalg.svd(A)[2][-1].reshape(3, 3)
    u, s, vt = np.linalg.svd(F)
    F = u @ np.diag([s[0], s[1], 0]) @ vt
    F = T2.T @ F @ T1
    return F / np.linalg.norm(F)


def sampson_distance(F, x1, x2) -> np.ndarray:
    h1, h2 = np.c_[x1, np.ones(len(x1))], np.c_[x2, np.ones(len(x2))]
    Fx1, Ftx2 = h1 @ F.T, h2 @ F
    num = (h2 * Fx1).sum(1) ** 2
    den = Fx1[:, 0] ** 2 + Fx1[:, 1] ** 2 + Ftx2[:, 0] ** 2 + Ftx2[:, 1] ** 2
    return np.sqrt(num / np.maximum(den, 1e-18))


def fundamental_ransac(
    x1, x2, threshold_px: float = 1.5, iterations: int = 2000, seed: int = 0, confidence: float = 0.999
) -> tuple[np.ndarray, np.ndarray]:
    """RANSAC over 8-point samples (Sampson distance); refit on all inliers. Returns `(F, inlier mask)`.

    The iteration count adapts to the best inlier ratio `w` so far: `log(1 − confidence) / log(1 − w⁸)`.
    """
    x1, x2 = np.asarray(x1, float), np.asarray(x2, float)
    n = len(x1)
    if n < 8:
        raise ValueError(f"{n} correspondences; the 8-point algorithm needs at least 8")
    rng = np.random.default_rng(seed)
    best = np.zeros(n, bool)
    needed, it = iterations, 0
    while it < min(iterations, needed):
        it += 1
        idx = rng.choice(n, 8, replace=False)
        try:
            F = fundamental_8point(x1[idx], x2[idx])
        except np.linalg.LinAlgError:
            continue
        inl = sampson_distance(F, x1, x2) < threshold_px
        if inl.sum() > best.sum():
            best = inl
            w = best.mean()
            if w >= 1.0:
                break
            needed = int(np.ceil(np.log(1 - confidence) / np.log(max(1e-12, 1 - w**8))))
    if best.sum() < 8:
        raise ValueError("RANSAC found fewer than 8 inliers for the fundamental matrix")
    F = fundamental_8point(x1[best], x2[best])
    return F, sampson_distance(F, x1, x2) < threshold_px


def essential_from_fundamental(F, K1, K2) -> np.ndarray:
    E = np.asarray(K2, float).T @ F @ np.asarray(K1, float)
    u, _, vt = np.linalg.svd(E)
    return u @ np.diag([1.0, 1.0, 0.0]) @ vt


def decompose_essential(E) -> list[tuple[np.ndarray, np.ndarray]]:
    u, _, vt = np.linalg.svd(E)
    if np.linalg.det(u) < 0:
        u = -u
    if np.linalg.det(vt) < 0:
        vt = -vt
    W = np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1.0]])
    R1, R2 = u @ W @ vt, u @ W.T @ vt
    t = u[:, 2]
    return [(R1, t), (R1, -t), (R2, t), (R2, -t)]


def pose_from_essential(E, K1, K2, x1, x2) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The `(R, t)` (camera-2 extrinsic, ‖t‖ = 1) putting most points in front of both cameras,
    with those points' cheirality mask."""
    P1 = projection(K1, np.eye(4))
    best: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
    for R, t in decompose_essential(E):
        T = make_T(R, t)
        X = triangulate_dlt(P1, projection(K2, T), x1, x2)
        z2 = X @ R.T[:, 2] + t[2]
        front = (X[:, 2] > 0) & (z2 > 0)
        if best is None or front.sum() > best[2].sum():
            best = (R, t, front)
    if best is None:
        raise ValueError("no decomposition of the essential matrix")
    return best


@dataclass
class BAResult:
    T_cams: list[np.ndarray]  # extrinsics T_cam_world
    points: np.ndarray  # (M, 3)
    rmse_before: float
    rmse_after: float
    nfev: int


def bundle_adjust(
    T_cams: list[np.ndarray],
    points: np.ndarray,
    obs_cam: np.ndarray,
    obs_pt: np.ndarray,
    obs_uv: np.ndarray,
    Ks: list[np.ndarray],
    fix_first: bool = True,
    loss: str = "huber",
    f_scale: float = 2.0,
    max_nfev: int = 200,
    n_fixed: int | None = None,
) -> BAResult:
    """Jointly refine camera extrinsics and 3D points (reprojection error, sparse Jacobian).

    Args:
        T_cams: per camera `T_cam_world` (4×4); camera 0 is held fixed when `fix_first`, the
            first `n_fixed` cameras when that is given (e.g. 2 for a calibrated stereo leader).
        points: `(M, 3)` initial points; `obs_cam, obs_pt (O,)` ints; `obs_uv (O, 2)` pixels.
        Ks: per camera intrinsics.
    """
    from scipy.optimize import least_squares
    from scipy.sparse import lil_matrix

    nc, npnt = len(T_cams), len(points)
    obs_cam, obs_pt = np.asarray(obs_cam, int), np.asarray(obs_pt, int)
    obs_uv = np.asarray(obs_uv, float)
    first = (1 if fix_first else 0) if n_fixed is None else int(n_fixed)
    Kst = np.stack([np.asarray(k, float) for k in Ks])
    cam0 = np.concatenate([np.r_[cv2.Rodrigues(T[:3, :3])[0].ravel(), T[:3, 3]] for T in T_cams])

    def unpack(v):
        cams = cam0.reshape(nc, 6).copy()
        cams[first:] = v[: (nc - first) * 6].reshape(-1, 6)
        return cams, v[(nc - first) * 6 :].reshape(npnt, 3)

    def rotate(pts, rv):  # Rodrigues, vectorised
        th = np.linalg.norm(rv, axis=1, keepdims=True)
        with np.errstate(invalid="ignore", divide="ignore"):
            k = np.where(th > 1e-12, rv / th, 0.0)
        c, s = np.cos(th), np.sin(th)
        return pts * c + np.cross(k, pts) * s + k * (k * pts).sum(1, keepdims=True) * (1 - c)

    def residuals(v):
        cams, pts = unpack(v)
        c = cams[obs_cam]
        Xc = rotate(pts[obs_pt], c[:, :3]) + c[:, 3:]
        K = Kst[obs_cam]
        u = K[:, 0, 0] * Xc[:, 0] / Xc[:, 2] + K[:, 0, 2]
        w = K[:, 1, 1] * Xc[:, 1] / Xc[:, 2] + K[:, 1, 2]
        return np.c_[u - obs_uv[:, 0], w - obs_uv[:, 1]].ravel()

    n_obs = len(obs_cam)
    A = lil_matrix((2 * n_obs, (nc - first) * 6 + npnt * 3), dtype=int)
    rows = np.arange(n_obs)
    for k in range(6):
        m = obs_cam >= first
        A[2 * rows[m], (obs_cam[m] - first) * 6 + k] = 1
        A[2 * rows[m] + 1, (obs_cam[m] - first) * 6 + k] = 1
    for k in range(3):
        A[2 * rows, (nc - first) * 6 + obs_pt * 3 + k] = 1
        A[2 * rows + 1, (nc - first) * 6 + obs_pt * 3 + k] = 1
    v0 = np.r_[cam0.reshape(nc, 6)[first:].ravel(), np.asarray(points, float).ravel()]
    r0 = residuals(v0).reshape(-1, 2)
    res = least_squares(
        residuals, v0, jac_sparsity=A, x_scale="jac", method="trf", loss=loss, f_scale=f_scale, max_nfev=max_nfev
    )
    cams, pts = unpack(res.x)
    r1 = residuals(res.x).reshape(-1, 2)
    Ts = [make_T(cv2.Rodrigues(c[:3])[0], c[3:]) for c in cams]
    rms = lambda r: float(np.sqrt(np.mean((r**2).sum(1))))  # noqa: E731 - a one-line local formatter
    return BAResult(Ts, pts, rms(r0), rms(r1), int(res.nfev))


@dataclass
class SfMResult:
    T_cams: list[np.ndarray]  # per view T_cam_world (view 0 = world, identity); unit first baseline
    points: np.ndarray  # (M, 3) world points (NaN: not reconstructed)
    registered: list[bool]
    rmse_before_ba: float
    rmse_after_ba: float
    inliers_f: int

    @property
    def poses(self) -> list[np.ndarray]:
        """Per view camera pose in the world (view-0) frame, `T_world_cam`."""
        return [invert(T) for T in self.T_cams]


def sfm(
    tracks: np.ndarray, Ks: list[np.ndarray], ransac_px: float = 1.5, seed: int = 0, bundle: bool = True
) -> SfMResult:
    """Structure from motion over `V` views from point tracks.

    Args:
        tracks: `(V, M, 2)` pixels of track `m` in view `v` (NaN or negative = not seen).
        Ks: per view intrinsics.
    Steps: F by 8-point + RANSAC on views 0–1 → E → (R, t) by cheirality (‖t‖ = 1 sets the scale) →
    DLT triangulation → each further view by PnP on the reconstructed tracks, new tracks triangulated
    from view 0 or the first view that saw them → bundle adjustment of everything.
    """
    tracks = np.asarray(tracks, float)
    V, M = tracks.shape[:2]
    seen = np.all(np.isfinite(tracks), axis=2) & np.all(tracks >= 0, axis=2)
    if V < 2:
        raise ValueError("SfM needs at least two views")
    both = seen[0] & seen[1]
    if both.sum() < 8:
        raise ValueError(f"views 0 and 1 share {int(both.sum())} key-points; the 8-point algorithm needs 8")
    idx = np.flatnonzero(both)
    F, inl = fundamental_ransac(tracks[0, idx], tracks[1, idx], ransac_px, seed=seed)
    E = essential_from_fundamental(F, Ks[0], Ks[1])
    R, t, front = pose_from_essential(E, Ks[0], Ks[1], tracks[0, idx[inl]], tracks[1, idx[inl]])
    T_cams: list[Any] = [np.eye(4), make_T(R, t)] + [None] * (V - 2)  # None: not registered
    X = np.full((M, 3), np.nan)
    good = idx[inl]
    X[good] = triangulate_dlt(
        projection(Ks[0], T_cams[0]), projection(Ks[1], T_cams[1]), tracks[0, good], tracks[1, good]
    )
    X[good[~front]] = np.nan
    for v in range(2, V):
        have = seen[v] & np.isfinite(X[:, 0])
        r = solve_pnp(X[have], tracks[v, have], Ks[v], ransac_px=max(ransac_px * 2, 2.0), min_inliers=6)
        if r.ok:
            T_cams[v] = r.T_cam_frame
        # triangulate tracks newly seen with a registered view
        for m in np.flatnonzero(~np.isfinite(X[:, 0])):
            views = [u for u in range(v + 1) if T_cams[u] is not None and seen[u, m]]
            if len(views) >= 2:
                a, b = views[0], views[-1]
                Xm = triangulate_dlt(
                    projection(Ks[a], T_cams[a]), projection(Ks[b], T_cams[b]), tracks[a, m][None], tracks[b, m][None]
                )[0]
                if (T_cams[a][2, :3] @ Xm + T_cams[a][2, 3]) > 0 and (T_cams[b][2, :3] @ Xm + T_cams[b][2, 3]) > 0:
                    X[m] = Xm
    reg = [T is not None for T in T_cams]
    cams = [u for u in range(V) if reg[u]]
    pts = np.flatnonzero(np.isfinite(X[:, 0]))
    o_c, o_p, o_uv = [], [], []
    cam_index = {u: i for i, u in enumerate(cams)}
    pt_index = {m: i for i, m in enumerate(pts)}
    for u in cams:
        for m in pts:
            if seen[u, m]:
                o_c.append(cam_index[u])
                o_p.append(pt_index[m])
                o_uv.append(tracks[u, m])
    Ts: list[np.ndarray] = [T_cams[u] for u in cams]
    before = after = float("nan")
    if bundle and len(o_c):
        ba = bundle_adjust(Ts, X[pts], np.array(o_c), np.array(o_p), np.array(o_uv), [Ks[u] for u in cams])
        Ts, X[pts] = ba.T_cams, ba.points
        before, after = ba.rmse_before, ba.rmse_after
        # re-fix the scale: first baseline = 1
        s = np.linalg.norm(invert(Ts[1])[:3, 3]) if len(Ts) > 1 else 1.0
        if s > 1e-9:
            X = X / s
            Ts = [make_T(T[:3, :3], T[:3, 3] / s) for T in Ts]
    full: list[np.ndarray] = []
    it = iter(Ts)
    for u in range(V):
        full.append(next(it) if reg[u] else np.full((4, 4), np.nan))
    return SfMResult(full, X, reg, before, after, int(inl.sum()))
