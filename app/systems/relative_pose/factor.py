"""A joint start for the follower poses: affine factorization of all views + a linear solve.

Why: each follower's own start (PnP on the leader's stereo points, or the essential matrix
leader-left ↔ follower) fails when one or two divers fill only a small part of the image. With
0.1–0.3 m of stereo baseline at 4–8 m, one pixel of key-point noise is 0.3–2.5 m of depth error per
leader joint, so PnP on those points lands 20–140° off; the essential matrix of ~12 joints that span
10–20° of the field of view is no better (many wrong models fit within 2 px). The bundle
adjustment of every view then converges to a wrong minimum, although the problem itself is well
posed: started from the true poses, the same bundle on the same noisy key-points (σ = 1 px) ends
within 0.2° (measured on the single-diver scenes of `seascope bench pose`).

The joints of a diver span a small angle, so every view is close to a *scaled orthographic*
camera — the regime where Tomasi–Kanade factorization is exact and the essential matrix is not:

1. `factorize_rotations`: the measurement matrix of normalised image coordinates (leader-left +
   every follower, the joints all of them see) is rank 3; its SVD and the orthographic metric
   constraints (rows of each view orthogonal, of equal norm) give every view's rotation up to
   the Necker reversal `R → D R D`, `D = diag(1, 1, −1)`;
2. `solve_known_rotations`: with the rotations fixed, the structure and the follower translations
   are linear in the observations (`[x̂]× (R X + t) = 0` per observation; leader-left and the
   leader's right camera fixed, which fixes frame and scale); both reversal candidates are solved
   and the one with the lower reprojection error kept;
3. the caller registers followers left out of the factorization by PnP on that structure and
   runs the bundle adjustment from there.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from app.systems.relative_pose import geometry as geo
from app.systems.relative_pose.joint import stereo_scale

__all__ = ["factorize_rotations", "solve_known_rotations", "joint_start", "choose_views"]

_D = np.diag([1.0, 1.0, -1.0])


def _normalised(K: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Pixels `(N, 2)` → normalised image coordinates `(N, 2)` (pinhole, no distortion)."""
    K = np.asarray(K, float)
    uv = np.asarray(uv, float).reshape(-1, 2)
    return np.c_[(uv[:, 0] - K[0, 2]) / K[0, 0], (uv[:, 1] - K[1, 2]) / K[1, 1]]


def factorize_rotations(obs: Sequence[np.ndarray]) -> list[np.ndarray] | None:
    """Scaled-orthographic rotations `R_v` (world → view v) of `V ≥ 3` views from `obs[v] (P, 2)`:
    the normalised coordinates of the same `P ≥ 4` points in every view.

    Returned with `R_0 = I` (the frame of view 0), up to the Necker reversal `R_v → D R_v D`.
    None when the measurement matrix is degenerate (rank < 3, or no positive-definite metric).
    """
    V = len(obs)
    W = np.concatenate([np.asarray(o, float).T for o in obs])  # (2V, P)
    if V < 3 or W.shape[1] < 4:
        return None
    W = W - W.mean(axis=1, keepdims=True)
    U, S, _ = np.linalg.svd(W, full_matrices=False)
    if S[2] < 1e-9 * max(S[0], 1e-12):
        return None
    M = U[:, :3] * np.sqrt(S[:3])  # (2V, 3) affine motion
    # metric constraints on Q = A Aᵀ (6 unknowns): a Q aᵀ = b Q bᵀ, a Q bᵀ = 0; a₀ Q a₀ᵀ = 1
    iu = np.triu_indices(3)

    def row(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        o = np.outer(x, y)
        o = o + o.T - np.diag(np.diag(o))
        return o[iu]

    A_rows, rhs = [], []
    for v in range(V):
        a, b = M[2 * v], M[2 * v + 1]
        A_rows += [row(a, a) - row(b, b), row(a, b)]
        rhs += [0.0, 0.0]
    a0, b0 = M[0], M[1]
    A_rows += [row(a0, a0), row(b0, b0)]
    rhs += [1.0, 1.0]
    q = np.linalg.lstsq(np.asarray(A_rows), np.asarray(rhs), rcond=None)[0]
    Q = np.zeros((3, 3))
    Q[iu] = q
    Q = Q + Q.T - np.diag(np.diag(Q))
    w, E = np.linalg.eigh(Q)
    if w[-1] <= 0:
        return None
    w = np.maximum(w, 1e-6 * w[-1])  # nearest positive definite
    A = E * np.sqrt(w)
    Rs = []
    for v in range(V):
        a, b = M[2 * v] @ A, M[2 * v + 1] @ A
        na, nb = np.linalg.norm(a), np.linalg.norm(b)
        if na < 1e-12 or nb < 1e-12:
            return None
        R0 = np.stack([a / na, b / nb, np.cross(a / na, b / nb)])
        u_, _, vt = np.linalg.svd(R0)  # nearest rotation
        R = u_ @ vt
        if np.linalg.det(R) < 0:
            R = u_ @ np.diag([1.0, 1.0, -1.0]) @ vt
        Rs.append(R)
    R0t = Rs[0].T
    return [R @ R0t for R in Rs]


def solve_known_rotations(
    Rs: Sequence[np.ndarray],
    ts_fixed: dict[int, np.ndarray],
    Ks: Sequence[np.ndarray],
    oc: np.ndarray,
    op: np.ndarray,
    uv: np.ndarray,
    n_points: int,
    reweight: int = 2,
) -> tuple[np.ndarray, list[np.ndarray]] | None:
    """Structure `(n_points, 3)` and the translations of the cameras not in `ts_fixed`, linear
    given the rotations `Rs`.

    Every observation `(camera oc, point op, pixel uv)` gives `[x̂]× (R X + t) = 0` (two rows); the
    fixed cameras (leader-left at the origin and the leader's right camera, whose translation is
    the only non-zero right-hand side) fix frame and scale. With `reweight` rounds each row is
    divided by the point's depth in that camera from the previous solve (the algebraic error then
    approximates the angular one). The scale of the result is biased low (it rests on one short
    baseline): the caller rescales it with the robust stereo-disparity fit.
    """
    oc, op = np.asarray(oc, int), np.asarray(op, int)
    uv = np.asarray(uv, float).reshape(-1, 2)
    ncam = len(Rs)
    free = [c for c in range(ncam) if c not in ts_fixed]
    col = np.full(ncam, -1)
    for k, c in enumerate(free):
        col[c] = 3 * n_points + 3 * k
    xh = np.ones((len(oc), 3))
    for c in range(ncam):
        m = oc == c
        if m.any():
            xh[m, :2] = _normalised(Ks[c], uv[m])
    Rst = np.stack([np.asarray(R, float) for R in Rs])
    tfix = np.zeros((ncam, 3))
    for c, t in ts_fixed.items():
        tfix[c] = np.asarray(t, float)
    n_obs = len(oc)
    # rows 1, 2 of [x̂]× for x̂ = (x, y, 1): (0, −1, y), (1, 0, −x)
    Sx = np.zeros((n_obs, 2, 3))
    Sx[:, 0, 1], Sx[:, 0, 2] = -1.0, xh[:, 1]
    Sx[:, 1, 0], Sx[:, 1, 2] = 1.0, -xh[:, 0]
    SR = np.einsum("nab,nbc->nac", Sx, Rst[oc])
    fc = col[oc] >= 0
    fidx = np.full(ncam, -1)
    fidx[free] = np.arange(len(free))
    nfree = len(free)
    w = np.ones(n_obs)
    X: np.ndarray | None = None
    ts: list[np.ndarray] = []
    for _ in range(reweight + 1):
        # normal equations by blocks (3 × 3 per point, 3 × 3 per free camera), points eliminated
        # (Schur complement): no large dense solve, which thrashes on a loaded 2-core machine
        iw2 = 1.0 / w**2
        b = -np.einsum("nab,nb->na", Sx, tfix[oc])  # right-hand side per row pair
        V = np.zeros((n_points, 3, 3))
        np.add.at(V, op, np.einsum("nai,naj->nij", SR, SR) * iw2[:, None, None])
        rp = np.zeros((n_points, 3))
        np.add.at(rp, op, np.einsum("nai,na->ni", SR, b) * iw2[:, None])
        V += 1e-12 * np.eye(3)
        try:
            Vi = np.linalg.inv(V)
        except np.linalg.LinAlgError:
            return None
        t_free = np.zeros((nfree, 3))
        if nfree:
            U = np.zeros((nfree, 3, 3))
            np.add.at(U, fidx[oc[fc]], np.einsum("nai,naj->nij", Sx[fc], Sx[fc]) * iw2[fc, None, None])
            rc = np.zeros((nfree, 3))
            np.add.at(rc, fidx[oc[fc]], np.einsum("nai,na->ni", Sx[fc], b[fc]) * iw2[fc, None])
            Wd = np.zeros((n_points, nfree, 3, 3))
            np.add.at(Wd, (op[fc], fidx[oc[fc]]), np.einsum("nai,naj->nij", SR[fc], Sx[fc]) * iw2[fc, None, None])
            S = np.zeros((nfree, 3, nfree, 3))
            S[np.arange(nfree), :, np.arange(nfree), :] = U
            S -= np.einsum("pfba,pbc,pgcd->fagd", Wd, Vi, Wd)
            r = rc - np.einsum("pfba,pbc,pc->fa", Wd, Vi, rp)
            try:
                t_free = np.linalg.solve(S.reshape(3 * nfree, 3 * nfree), r.ravel()).reshape(nfree, 3)
            except np.linalg.LinAlgError:
                return None
            rp = rp - np.einsum("pfab,fb->pa", Wd, t_free)
        X = np.einsum("pab,pb->pa", Vi, rp)
        ts = [tfix[c] if fidx[c] < 0 else t_free[fidx[c]] for c in range(ncam)]
        z = np.einsum("nij,nj->ni", Rst[oc], X[op])[:, 2] + np.array([ts[c][2] for c in oc])
        if not np.all(np.isfinite(z)):
            return None
        w = np.maximum(np.abs(z), 1e-3)
    if X is None:
        return None
    return X, ts


def choose_views(seen: dict[int, set], min_points: int = 6) -> tuple[list[int], list]:
    """Followers `seen[view] = {point keys}` whose common points (with the leader-left view, which
    sees them all) make the best factorization: greedily drop the view whose removal most raises
    `(views) · min(common points, 12)`, keeping ≥ 2 views and ≥ `min_points` common points."""
    views = [v for v, s in seen.items() if len(s) >= min_points]

    def common(vs):
        return set.intersection(*[seen[v] for v in vs]) if vs else set()

    def score(vs):
        n = len(common(vs))
        return len(vs) * min(n, 12) if n >= min_points and len(vs) >= 2 else -1

    while len(views) > 2:
        base = score(views)
        best = max(((score([w for w in views if w != v]), v) for v in views), key=lambda t: t[0])
        if best[0] <= base and base > 0:
            break
        views = [w for w in views if w != best[1]]
    if score(views) < 0:
        return [], []
    return views, sorted(common(views))


def joint_start(
    kl_pts: dict,
    right_pts: dict,
    fol_obs: dict[int, dict],
    K_l: np.ndarray,
    K_r: np.ndarray,
    T_left_right: np.ndarray,
    K_f: dict[int, np.ndarray],
    ransac_px: float = 4.0,
    min_points: int = 6,
    close: float = 2.0,
) -> list[tuple[dict[int, np.ndarray], dict]]:
    """Follower extrinsics `T_cam_leader` and 3D points (leader-left frame) from all views at once.

    Args:
        kl_pts, right_pts: point key → pixel in leader-left / leader-right.
        fol_obs: follower index → {point key → pixel}.
    Returns `[({follower: T_cam_leader}, {point key: X})]`: the Necker-reversal candidates, the one
    with the lower (truncated) reprojection error first; the second only when its error is within
    `close` × the first's (with one or two divers weak perspective barely tells them apart and the
    caller's bundle adjustment decides; with several it does at once). Empty when no factorization
    is possible.
    """
    seen = {f: set(o) & set(kl_pts) for f, o in fol_obs.items()}
    views, pts_c = choose_views(seen, min_points)
    if not views:
        return []
    obs = [_normalised(K_l, np.array([kl_pts[k] for k in pts_c]))]
    obs += [_normalised(K_f[f], np.array([fol_obs[f][k] for k in pts_c])) for f in views]
    Rs = factorize_rotations(obs)
    if Rs is None:
        return []
    keys = sorted(set(kl_pts) | set().union(*[set(fol_obs[f]) & set(kl_pts) for f in views]))
    pid = {k: n for n, k in enumerate(keys)}
    T_rl = geo.invert(np.asarray(T_left_right, float))  # right camera extrinsics
    oc, op, uv = [], [], []
    for k in keys:
        oc.append(0)
        op.append(pid[k])
        uv.append(kl_pts[k])
        if k in right_pts:
            oc.append(1)
            op.append(pid[k])
            uv.append(right_pts[k])
    for c, f in enumerate(views):
        for k, x in fol_obs[f].items():
            if k in pid:
                oc.append(2 + c)
                op.append(pid[k])
                uv.append(x)
    oc_a, op_a, uv_a = np.array(oc), np.array(op), np.asarray(uv, float).reshape(-1, 2)
    Ks = [K_l, K_r] + [K_f[f] for f in views]
    rk = [k for k in keys if k in right_pts]
    cands: list[tuple[float, list[np.ndarray], np.ndarray]] = []
    for flip in (False, True):
        Rv = [np.eye(3), T_rl[:3, :3]] + ([_D @ R @ _D for R in Rs[1:]] if flip else list(Rs[1:]))
        sol = solve_known_rotations(Rv, {0: np.zeros(3), 1: T_rl[:3, 3]}, Ks, oc_a, op_a, uv_a, len(keys))
        if sol is None:
            continue
        X, ts = sol
        s_ = (
            stereo_scale(X[[pid[k] for k in rk]], np.array([right_pts[k] for k in rk], float).reshape(-1, 2), K_r, T_rl)
            if len(rk) >= 3
            else None
        )
        if s_ is None:
            continue
        X, ts = X * s_, [t * s_ for t in ts]
        ts[1] = T_rl[:3, 3]
        Ts_all = [geo.make_T(R, t) for R, t in zip(Rv, ts)]
        cost = 0.0
        for c, (T, K) in enumerate(zip(Ts_all, Ks)):
            m = oc_a == c
            idx, px = op_a[m], uv_a[m]
            if len(idx) == 0:
                continue
            Xc = X[idx] @ T[:3, :3].T + T[:3, 3]
            e = np.nan_to_num(geo.reprojection_errors(K, T, X[idx], px), nan=1e6)
            e = np.where(Xc[:, 2] > 0, e, 1e6)
            cost += float((np.minimum(e, 3 * ransac_px) ** 2).sum())
        cands.append((cost, Ts_all, X))
    out: list[tuple[dict[int, np.ndarray], dict]] = []
    cands.sort(key=lambda c: c[0])
    for cost, Ts, X in cands:
        if out and cost > close * cands[0][0]:
            break  # the reversal explains the key-points far worse already under this start
        T_out = {f: Ts[2 + c] for c, f in enumerate(views)}
        points = {k: X[pid[k]] for k in keys}
        # followers outside the factorization: PnP on the jointly solved structure
        for f, o in fol_obs.items():
            if f in T_out:
                continue
            ks = [k for k in o if k in points]
            if len(ks) < min_points:
                continue
            r = geo.solve_pnp(
                np.array([points[k] for k in ks]),
                np.array([o[k] for k in ks], float),
                K_f[f],
                ransac_px=ransac_px * 2,
                min_inliers=min_points,
            )
            if r.ok:
                T_out[f] = r.T_cam_frame
        out.append((T_out, points))
    return out
