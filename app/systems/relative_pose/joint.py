"""Multi-view refinement of the follower poses (deviation from dissertation §3.3.4, which solves one
PnP per follower on the leader's triangulated points).

Why: with a short stereo baseline (0.1–0.3 m at 3–8 m, f ≈ 460 px) one pixel of key-point noise is
0.2–0.4 m of depth error per leader key-point, and PnP on those points leaves several degrees of
follower rotation error. The followers themselves see the same joints from wide angles, so

1. `pose_from_essential_scaled`: each follower's pose from the 2D–2D key-points of leader-left and
   follower (essential matrix, 5-point RANSAC, cheirality — depth-free), its scale from the stereo
   disparities of the same joints (1-D least squares on disparity);
2. `bundle_adjust_fixed`: one bundle adjustment of every follower pose and every key-point's 3D
   position over leader-left, leader-right (both fixed: they fix frame and scale) and all followers
   — Levenberg–Marquardt with analytic Jacobians and Huber weights (dense normal equations: a
   scene has ≤ ~10 cameras and ≤ ~200 points, a few ms per iteration).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from app.systems.relative_pose import geometry as geo

__all__ = ["BAFixedResult", "bundle_adjust_fixed", "pose_from_essential_scaled", "stereo_scale"]


@dataclass
class BAFixedResult:
    T_cams: list[np.ndarray]  # T_cam_frame per camera (fixed ones unchanged)
    points: np.ndarray  # (M, 3)
    residuals: np.ndarray  # (O,) reprojection error (px) per observation after the fit
    rmse_before: float
    rmse_after: float
    iterations: int


def _skew_rows(v: np.ndarray) -> np.ndarray:
    """(N, 3) → (N, 3, 3) cross-product matrices."""
    z = np.zeros(len(v))
    return np.stack(
        [np.stack([z, -v[:, 2], v[:, 1]], 1), np.stack([v[:, 2], z, -v[:, 0]], 1), np.stack([-v[:, 1], v[:, 0], z], 1)],
        1,
    )


def _summer(idx: np.ndarray, n: int):
    """`f(vals)`: the sums of `vals (len(idx), ...)` per index in `[0, n)` — `np.add.at` as one sparse
    product (the indices are fixed for a whole bundle adjustment; add.at is the slow part of it)."""
    from scipy.sparse import csr_matrix

    idx = np.asarray(idx, int)
    P = csr_matrix((np.ones(len(idx)), (idx, np.arange(len(idx)))), shape=(n, len(idx)))

    def f(vals: np.ndarray) -> np.ndarray:
        v = np.asarray(vals, float)
        return np.asarray(P @ v.reshape(len(idx), int(np.prod(v.shape[1:])))).reshape((n,) + v.shape[1:])

    return f


def _project(Rs, ts, Ks, X, oc, op):
    Xc = np.einsum("nij,nj->ni", Rs[oc], X[op]) + ts[oc]
    K = Ks[oc]
    z = np.maximum(Xc[:, 2], 1e-6)
    u = K[:, 0, 0] * Xc[:, 0] / z + K[:, 0, 2]
    v = K[:, 1, 1] * Xc[:, 1] / z + K[:, 1, 2]
    return np.c_[u, v], Xc


def bundle_adjust_fixed(
    T_cams: list[np.ndarray],
    points: np.ndarray,
    obs_cam,
    obs_pt,
    obs_uv,
    Ks,
    n_fixed: int = 2,
    huber_px: float = 2.0,
    iterations: int = 20,
    tol: float = 1e-6,
) -> BAFixedResult:
    """Reprojection bundle adjustment; cameras `[0, n_fixed)` fixed (`T_cams` are `T_cam_frame`).

    Levenberg–Marquardt on `[δθ, δt]` per free camera and `δX` per point; Huber IRLS weights with
    threshold `huber_px`. A camera's rotation pivots about the centroid `c` (camera coordinates) of
    the points it sees: `X_c ← exp(δθ) (X_c − c) + c + δt`. With one or two divers filling a small
    part of the image the cost's valley is the camera orbiting the divers; about the camera centre
    that orbit couples δθ and δt and LM crawls along it (≥ 100 iterations, still 5–20° off), about
    the centroid it is one coordinate.
    """
    oc, op = np.asarray(obs_cam, int), np.asarray(obs_pt, int)
    uv = np.asarray(obs_uv, float).reshape(-1, 2)
    Rs = np.stack([np.asarray(T, float)[:3, :3] for T in T_cams])
    ts = np.stack([np.asarray(T, float)[:3, 3] for T in T_cams])
    Kst = np.stack([np.asarray(k, float) for k in Ks])
    X = np.asarray(points, float).copy()
    nc, M = len(T_cams), len(X)
    nfree = nc - n_fixed

    def cost(Rs_, ts_, X_):
        pr, Xc = _project(Rs_, ts_, Kst, X_, oc, op)
        r = pr - uv
        e = np.linalg.norm(r, axis=1)
        e = np.where(Xc[:, 2] > 1e-6, e, 1e3)
        rho = np.where(e <= huber_px, e**2, 2 * huber_px * e - huber_px**2)
        return float(rho.sum()), r, e, Xc

    c0, r, e, Xc = cost(Rs, ts, X)
    rmse0 = float(np.sqrt(np.mean(e**2))) if len(e) else float("nan")
    lam, it, rel = 1e-3, 0, 1.0
    free = oc >= n_fixed
    cf = oc[free] - n_fixed
    pf_ = op[free]
    pair_a, pair_b = np.nonzero(pf_[:, None] == pf_[None, :])  # observation pairs sharing a point
    sum_cam, sum_pt, sum_all_cam = _summer(cf, nfree), _summer(op, M), _summer(oc, nc)
    sum_pair = _summer(cf[pair_a] * max(nfree, 1) + cf[pair_b], nfree * nfree)
    sum_pt_free = _summer(op[free], M)
    n_per_cam = np.maximum(np.bincount(oc, minlength=nc), 1)[:, None]
    for it in range(1, iterations + 1):  # noqa: B007 (reported after the loop)
        K = Kst[oc]
        z = np.maximum(Xc[:, 2], 1e-6)
        dproj = np.zeros((len(oc), 2, 3))
        dproj[:, 0, 0] = K[:, 0, 0] / z
        dproj[:, 0, 2] = -K[:, 0, 0] * Xc[:, 0] / z**2
        dproj[:, 1, 1] = K[:, 1, 1] / z
        dproj[:, 1, 2] = -K[:, 1, 1] * Xc[:, 1] / z**2
        piv = sum_all_cam(Xc) / n_per_cam  # per-camera pivot: centroid of its points
        RX = Xc - piv[oc]
        dcam = np.concatenate([-_skew_rows(RX), np.broadcast_to(np.eye(3), (len(oc), 3, 3))], axis=2)
        jc = np.einsum("nij,njk->nik", dproj, dcam)[free]  # (Of, 2, 6)
        jp = np.einsum("nij,njk->nik", dproj, Rs[oc])  # (O, 2, 3)
        w = np.where(e <= huber_px, 1.0, huber_px / np.maximum(e, 1e-12))
        # normal equations in blocks (no large BLAS calls: they thrash on a loaded 2-core machine)
        U = sum_cam(np.einsum("nai,naj->nij", jc, jc * w[free, None, None]))
        V = sum_pt(np.einsum("nai,naj->nij", jp, jp * w[:, None, None]))
        Wcp = np.einsum("nai,naj->nij", jc, jp[free] * w[free, None, None])  # (Of, 6, 3)
        gc = sum_cam(np.einsum("nai,na->ni", jc, r[free] * w[free, None]))
        gp = sum_pt(np.einsum("nai,na->ni", jp, r * w[:, None]))
        improved = False
        for _ in range(8):
            Ud = U + lam * np.einsum("nii->ni", U)[:, :, None] * np.eye(6) + 1e-9 * np.eye(6)
            Vd = V + lam * np.einsum("nii->ni", V)[:, :, None] * np.eye(3) + 1e-9 * np.eye(3)
            Vi = np.linalg.inv(Vd)
            dX_g = np.einsum("nij,nj->ni", Vi, gp)  # V⁻¹ g_p
            if nfree:
                S = np.zeros((nfree * 6, nfree * 6))
                for c in range(nfree):
                    S[6 * c : 6 * c + 6, 6 * c : 6 * c + 6] = Ud[c]
                b = gc.reshape(-1).copy()
                fo = np.flatnonzero(free)
                WV = np.einsum("nij,njk->nik", Wcp, Vi[op[fo]])  # (Of, 6, 3)
                b -= sum_cam(np.einsum("nij,nj->ni", WV, gp[op[fo]])).reshape(-1)
                # S -= Σ_p W_cp V_p⁻¹ W_c'pᵀ over every pair of observations of the same point
                ia, ib = pair_a, pair_b
                blk = np.einsum("nij,nkj->nik", WV[ia], Wcp[ib])
                S4 = sum_pair(blk).reshape(nfree, nfree, 6, 6)
                S -= S4.transpose(0, 2, 1, 3).reshape(nfree * 6, nfree * 6)
                try:
                    dc = -np.linalg.solve(S, b).reshape(nfree, 6)
                except np.linalg.LinAlgError:
                    lam *= 10
                    continue
                back = sum_pt_free(np.einsum("nji,nj->ni", Wcp, dc[cf]))
                dXp = -np.einsum("nij,nj->ni", Vi, gp + back)
            else:
                dc = np.zeros((0, 6))
                dXp = -dX_g
            Rn, tn = Rs.copy(), ts.copy()
            for c in range(nfree):
                dR = cv2.Rodrigues(dc[c, :3])[0]
                Rn[n_fixed + c] = dR @ Rs[n_fixed + c]
                pc = piv[n_fixed + c]
                tn[n_fixed + c] = dR @ (ts[n_fixed + c] - pc) + pc + dc[c, 3:]
            Xn = X + dXp
            c1, r1, e1, Xc1 = cost(Rn, tn, Xn)
            if c1 < c0:
                rel = (c0 - c1) / max(c0, 1e-12)
                Rs, ts, X, r, e, Xc = Rn, tn, Xn, r1, e1, Xc1
                c0, lam, improved = c1, max(lam / 3, 1e-7), True
                break
            lam *= 10
        if not improved or rel < tol:
            break
    Ts = [geo.make_T(R, t) for R, t in zip(Rs, ts)]
    return BAFixedResult(Ts, X, e, rmse0, float(np.sqrt(np.mean(e**2))) if len(e) else float("nan"), it)


def stereo_scale(X_unit: np.ndarray, pts_r: np.ndarray, K_r: np.ndarray, T_right_left: np.ndarray) -> float | None:
    """Scale `s` so that `s · X_unit` (leader-left frame) best reprojects onto the right image points.

    1-D robust fit: per point the scale that makes the right projection coincide along x (the
    disparity direction); the median of those, then refined by least squares on the inliers.
    """
    X_unit, pts_r = np.asarray(X_unit, float), np.asarray(pts_r, float)
    if len(X_unit) < 3:
        return None
    R, t = T_right_left[:3, :3], T_right_left[:3, 3]
    fx, cx = K_r[0, 0], K_r[0, 2]
    a = X_unit @ R.T  # s·a + t = right-camera point
    # u = fx (s a_x + t_x) / (s a_z + t_z) + cx  →  s (fx a_x − (u−cx) a_z) = (u−cx) t_z − fx t_x
    du = pts_r[:, 0] - cx
    num = du * t[2] - fx * t[0]
    den = fx * a[:, 0] - du * a[:, 2]
    ok = np.abs(den) > 1e-9
    s_i = num[ok] / den[ok]
    s_i = s_i[np.isfinite(s_i) & (s_i > 0)]
    if len(s_i) < 3:
        return None
    s = float(np.median(s_i))
    keep = np.abs(np.log(s_i / s)) < 0.5
    return float(np.exp(np.mean(np.log(s_i[keep])))) if keep.sum() >= 3 else s


def pose_from_essential_scaled(
    pl: np.ndarray,
    pf: np.ndarray,
    K_l: np.ndarray,
    K_f: np.ndarray,
    pr: np.ndarray | None,
    K_r: np.ndarray,
    T_left_right: np.ndarray,
    threshold_px: float = 2.0,
    seed: int = 0,
) -> tuple[np.ndarray | None, np.ndarray]:
    """Follower extrinsics `T_follower_leader` from leader-left ↔ follower pixels, scaled by stereo.

    `pr`: right-image points of the same key-points (NaN rows: not seen on the right).
    Returns `(T or None, inlier mask)`.
    """
    pl, pf = np.asarray(pl, float), np.asarray(pf, float)
    n = len(pl)
    none = (None, np.zeros(n, bool))
    if n < 8:
        return none
    nl = cv2.undistortPoints(pl.reshape(-1, 1, 2), K_l, None).reshape(-1, 2)
    nf = cv2.undistortPoints(pf.reshape(-1, 1, 2), K_f, None).reshape(-1, 2)
    thr = threshold_px / float(np.sqrt(K_f[0, 0] * K_f[1, 1]))
    cv2.setRNGSeed(seed)
    E, mask = cv2.findEssentialMat(nl, nf, np.eye(3), method=cv2.RANSAC, prob=0.999, threshold=thr)
    if E is None or E.shape != (3, 3):
        return none
    cnt, R, t, mask2 = cv2.recoverPose(E, nl, nf, np.eye(3), mask=mask.copy())
    inl = mask2.ravel() > 0
    if cnt < 6 or pr is None:
        return none
    T_u = geo.make_T(R, t.ravel())
    X = geo.triangulate_dlt(geo.projection(K_l, np.eye(4)), geo.projection(K_f, T_u), pl, pf)
    pr = np.asarray(pr, float)
    use = inl & np.all(np.isfinite(pr), axis=1) & (X[:, 2] > 0)
    s = stereo_scale(X[use], pr[use], K_r, geo.invert(np.asarray(T_left_right, float)))
    if s is None:
        return none
    return geo.make_T(R, t.ravel() * s), inl
