"""Person association across views by several cues in one Hungarian assignment.

Extends the dissertation's SSIM ReId (§3.3.2, δmin = 0.4), which alone ranks the right diver first
for only ~20 % of wide-angle follower views of look-alike divers (same suit, same texture: the
appearance differs mostly by viewpoint). Each cue is an `(N_f, N_l)` cost in [0, 1]
(NaN: not computable, e.g. no mutually visible part):

- `ssim`: 1 − the dissertation's mean part SSIM;
- `shape`: skeleton shape after normalisation — the leader person's 3D skeleton (triangulated)
  fitted to the follower person's 2D joints by a scaled-orthographic camera (rotation, scale,
  2D translation); cost = residual RMS / the follower skeleton's RMS radius. (Deviation: the
  issue names 2D limb-length ratios; those change with foreshortening, and the leader's 3D limb
  lengths carry ±0.2 m stereo noise, so the viewpoint-invariant comparison used is the
  projection fit of the whole 3D skeleton.)
- `geometry`: epipolar / reprojection consistency. With known calibration (leader stereo pair)
  the median epipolar distance of the joints. For a follower (pose unknown) every candidate pair
  yields a PnP pose hypothesis; under a hypothesis each pair's cost is the mean of its median
  Sampson (epipolar) distance and median reprojection error, each scaled by a tolerance and
  capped at 1; the hypothesis whose Hungarian assignment costs least wins.
- `temporal`: agreement with the previous frame's association (0 same pair, 1 contradicts it,
  0.5 unknown), persons matched to the previous frame by nearest skeleton.

Combined cost = Σ_c w_c · cost_c / Σ_c w_c over the cues available for that pair; one
`scipy.optimize.linear_sum_assignment`; a pair whose combined cost exceeds `max_cost` is rejected.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.optimize import linear_sum_assignment

from app.systems.relative_pose import geometry as geo
from app.systems.relative_pose.keypoints import valid_mask

__all__ = [
    "CUES",
    "DEFAULT_WEIGHTS",
    "Association",
    "combine",
    "hungarian",
    "shape_cost",
    "epipolar_cost",
    "geometry_cost_hypotheses",
    "temporal_cost",
    "rank1",
]

CUES = ("ssim", "shape", "geometry", "temporal")
DEFAULT_WEIGHTS = {"ssim": 0.5, "shape": 0.5, "geometry": 3.0, "temporal": 0.5}
MAX_COST = 0.7
BIG = 1e3


@dataclass
class Association:
    pairs: dict[int, int]  # follower person -> leader person
    cost: np.ndarray  # combined (N_f, N_l)
    cues: dict[str, np.ndarray] = field(default_factory=dict)
    hypothesis_T: np.ndarray | None = None  # follower T_cam_leader of the winning hypothesis
    sim: np.ndarray | None = None  # SSIM ReId similarities the pipeline attaches (for the matches)
    parts: Any = field(default_factory=dict)  # per-part SSIM scores of the ReId cue (per pair)


def combine(cues: dict[str, np.ndarray], weights: dict[str, float] | None = None) -> np.ndarray:
    """Weighted mean of the available cues per pair (NaN where no cue is available)."""
    w = DEFAULT_WEIGHTS if weights is None else weights
    num: Any = None
    den: Any = None
    for k, c in cues.items():
        wk = float(w.get(k, 0.0))
        if wk <= 0 or c is None:
            continue
        c = np.asarray(c, float)
        ok = np.isfinite(c)
        n_, d_ = np.where(ok, wk * c, 0.0), ok * wk
        num, den = (n_, d_) if num is None else (num + n_, den + d_)
    if num is None:
        raise ValueError("no cue to combine")
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(den > 0, num / np.maximum(den, 1e-12), np.nan)


def hungarian(cost: np.ndarray, max_cost: float = MAX_COST) -> tuple[dict[int, int], float]:
    """Minimum-cost one-to-one assignment; pairs over `max_cost` (or NaN) are left unassigned.

    Returns `(pairs, total)` where `total` counts every unassigned follower row as `max_cost`.
    """
    cost = np.asarray(cost, float)
    nf = cost.shape[0]
    if cost.size == 0:
        return {}, float(nf * max_cost)
    c = np.where(np.isfinite(cost), cost, BIG)
    r, k = linear_sum_assignment(c)
    pairs = {int(i): int(j) for i, j in zip(r, k) if c[i, j] <= max_cost}
    total = sum(c[i, j] for i, j in pairs.items()) + (nf - len(pairs)) * max_cost
    return pairs, float(total)


def _mutual(kf: np.ndarray, kl: np.ndarray, P3: np.ndarray | None = None) -> np.ndarray:
    ok = valid_mask(kf) & valid_mask(kl)
    if P3 is not None:
        ok &= np.all(np.isfinite(P3), axis=-1)
    return ok


def shape_cost(kf: np.ndarray, P3: np.ndarray, min_joints: int = 6) -> np.ndarray:
    """Scaled-orthographic fit residual of each leader 3D skeleton to each follower 2D skeleton."""
    nf, nl = len(kf), len(P3)
    out = np.full((nf, nl), np.nan)
    for i in range(nf):
        for j in range(nl):
            ok = valid_mask(kf[i]) & np.all(np.isfinite(P3[j]), axis=1)
            if ok.sum() < min_joints:
                continue
            x, X = kf[i][ok].astype(float), P3[j][ok]
            xc, Xc = x - x.mean(0), X - X.mean(0)
            rad = np.sqrt((xc**2).sum(1).mean())
            if rad < 1e-6:
                continue
            M = np.linalg.lstsq(Xc, xc, rcond=None)[0].T  # 2×3 affine
            U, S, Vt = np.linalg.svd(M, full_matrices=False)
            Ms = S.mean() * U @ Vt  # nearest scaled orthographic
            res = np.sqrt(((Xc @ Ms.T - xc) ** 2).sum(1).mean())
            out[i, j] = min(res / rad, 1.0)
    return out


def epipolar_cost(
    kf: np.ndarray, kl: np.ndarray, F: np.ndarray, tol_px: float = 3.0, min_joints: int = 3
) -> np.ndarray:
    """Median epipolar distance (image f, lines of `F` from image l) / tol, capped at 1."""
    out = np.full((len(kf), len(kl)), np.nan)
    for i in range(len(kf)):
        for j in range(len(kl)):
            ok = _mutual(kf[i], kl[j])
            if ok.sum() < min_joints:
                continue
            d = geo.epipolar_distance(F, kl[j][ok].astype(float), kf[i][ok].astype(float))
            out[i, j] = min(float(np.median(d)) / tol_px, 1.0)
    return out


def _masked_median(x: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Median over the last axis of the entries where `mask` (inf where none) — np.nanmedian is slow here."""
    srt = np.sort(np.where(mask, np.nan_to_num(x, nan=np.inf), np.inf), axis=-1)
    n = mask.sum(-1)
    lo = np.take_along_axis(srt, np.maximum((n - 1) // 2, 0)[..., None], -1)[..., 0]
    hi = np.take_along_axis(srt, np.maximum(n // 2, 0)[..., None], -1)[..., 0]
    with np.errstate(invalid="ignore"):
        return np.where(n > 0, 0.5 * (lo + hi), np.inf)


def _hyp_costs(kf, kl, P3, K_f, K_l, Ts: np.ndarray, tol_epi: float, tol_rep: float, min_joints: int = 3) -> np.ndarray:
    """`(H, N_f, N_l)` geometric cost of every person pair under each pose `Ts[h]` (T_cam_leader).

    Per pair: mean of median Sampson distance / `tol_epi` and median reprojection error of the
    leader 3D / `tol_rep` (each capped at 1); Sampson only where no 3D joint is mutual.
    """
    kf, kl = np.asarray(kf, float), np.asarray(kl, float)
    Ts = np.asarray(Ts, float).reshape(-1, 4, 4)
    R, t = Ts[:, :3, :3], Ts[:, :3, 3]
    tx = np.zeros((len(Ts), 3, 3))
    tx[:, 0, 1], tx[:, 0, 2], tx[:, 1, 2] = -t[:, 2], t[:, 1], -t[:, 0]
    tx[:, 1, 0], tx[:, 2, 0], tx[:, 2, 1] = t[:, 2], -t[:, 1], t[:, 0]
    F = np.linalg.inv(K_f).T[None] @ tx @ R @ np.linalg.inv(K_l)[None]  # (H, 3, 3)
    vf, vl = valid_mask(kf), valid_mask(kl)
    mut = vf[:, None] & vl[None]  # (Nf, Nl, 18)
    hl = np.concatenate([kl, np.ones(kl.shape[:2] + (1,))], -1)  # (Nl, 18, 3)
    hf = np.concatenate([kf, np.ones(kf.shape[:2] + (1,))], -1)  # (Nf, 18, 3)
    Fx1 = np.einsum("hab,ljb->hlja", F, hl)  # (H, Nl, 18, 3)
    Ftx2 = np.einsum("hba,fjb->hfja", F, hf)  # (H, Nf, 18, 3)
    num = np.einsum("fjc,hljc->hflj", hf, Fx1) ** 2
    den = (
        Fx1[:, None, :, :, 0] ** 2
        + Fx1[:, None, :, :, 1] ** 2
        + Ftx2[:, :, None, :, 0] ** 2
        + Ftx2[:, :, None, :, 1] ** 2
    )
    de = np.sqrt(num / np.maximum(den, 1e-12))  # (H, Nf, Nl, 18)
    with np.errstate(invalid="ignore", divide="ignore"):
        Xc = np.einsum("hab,ljb->hlja", R, P3) + t[:, None, None, :]  # (H, Nl, 18, 3)
        uv = np.stack(
            [K_f[0, 0] * Xc[..., 0] / Xc[..., 2] + K_f[0, 2], K_f[1, 1] * Xc[..., 1] / Xc[..., 2] + K_f[1, 2]], -1
        )
        er = np.linalg.norm(uv[:, None] - kf[None, :, None], axis=-1)  # (H, Nf, Nl, 18)
        er = np.where((Xc[..., 2] > 0)[:, None], er, 1e6)
    m3 = mut & np.all(np.isfinite(P3), -1)[None]
    n_m, n_3 = mut.sum(-1), m3.sum(-1)
    c_e = np.minimum(_masked_median(de, np.broadcast_to(mut, de.shape)) / tol_epi, 1.0)
    c_r = np.minimum(_masked_median(er, np.broadcast_to(m3, er.shape)) / tol_rep, 1.0)
    out = np.where(n_3 >= min_joints, 0.5 * (c_e + c_r), c_e)
    return np.where(n_m >= min_joints, out, np.nan)


def _hyp_cost(kf, kl, P3, K_f, K_l, T, tol_epi: float, tol_rep: float, min_joints: int = 3) -> np.ndarray:
    """`(N_f, N_l)` geometric cost under one pose `T` (see `_hyp_costs`)."""
    return _hyp_costs(kf, kl, P3, K_f, K_l, np.asarray(T)[None], tol_epi, tol_rep, min_joints)[0]


def geometry_cost_hypotheses(
    kf,
    kl,
    P3,
    K_f,
    K_l,
    prior: np.ndarray | None = None,
    top: int = 3,
    min_joints: int = 6,
    max_people: int = 5,
    tol_epi: float = 6.0,
    tol_rep: float = 25.0,
) -> list[tuple[np.ndarray, np.ndarray]]:
    """`[(T_cam_leader hypothesis, (N_f, N_l) geometric cost)]`.

    A hypothesis is the PnP pose (SQPnP, no RANSAC) of the joints of *two* candidate person pairs
    (two people metres apart constrain the rotation far better than one noisy stereo skeleton);
    with one follower person, one pair. Candidates per follower row: its `top` best columns of
    `prior` (the appearance/shape cost), all columns without a prior; only the `max_people`
    follower people with the most joints seen in 3D anchor hypotheses (cost: C(max_people, 2)·top²
    PnP solves instead of C(N_f, 2)·N_l²).
    """
    import cv2

    nf, nl = len(kf), len(kl)
    mut3 = [[_mutual(kf[i], kl[j], P3[j]) for j in range(nl)] for i in range(nf)]
    cand = []
    for i in range(nf):
        js = [j for j in range(nl) if mut3[i][j].sum() >= 4]
        if prior is not None and len(js) > top:
            pr = np.where(np.isfinite(prior[i, js]), prior[i, js], 2.0)
            js = [js[k] for k in np.argsort(pr, kind="stable")[:top]]
        cand.append(js)
    combos: list[tuple[tuple[int, int], ...]] = []
    # the follower people with the most joints seen in 3D anchor the hypotheses
    rich = sorted(range(nf), key=lambda i: -max([int(mut3[i][j].sum()) for j in range(nl)] + [0]))[:max_people]
    if nf == 1 or nl == 1:
        combos = [((i, j),) for i in rich for j in cand[i]]
    else:
        for a_, i1 in enumerate(rich):
            for i2 in rich[a_ + 1 :]:
                combos += [((i1, j1), (i2, j2)) for j1 in cand[i1] for j2 in cand[i2] if j1 != j2]
    Ts = []
    for combo in combos:
        X = np.concatenate([P3[j][mut3[i][j]] for i, j in combo])
        x = np.concatenate([kf[i][mut3[i][j]] for i, j in combo]).astype(np.float64)
        if len(X) < min_joints:
            continue
        ok, rv, tv = cv2.solvePnP(np.ascontiguousarray(X), np.ascontiguousarray(x), K_f, None, flags=cv2.SOLVEPNP_SQPNP)
        if not ok:
            continue
        Ts.append(geo.make_T(cv2.Rodrigues(rv)[0], tv.ravel()))
    if not Ts:
        return []
    G = _hyp_costs(kf, kl, P3, K_f, K_l, np.stack(Ts), tol_epi, tol_rep)
    return list(zip(Ts, G))


def temporal_cost(kf: np.ndarray, kl: np.ndarray, prev: dict | None, gate_px: float = 40.0) -> np.ndarray | None:
    """Cost from the previous frame's association `prev = {"kf", "kl", "pairs"}` (None: no cue)."""
    if not prev or prev.get("pairs") is None:
        return None

    def nearest(a: np.ndarray, pool: np.ndarray) -> int | None:
        best, bi = np.inf, None
        for n, b in enumerate(pool):
            ok = valid_mask(a) & valid_mask(b)
            if ok.sum() < 3:
                continue
            d = float(np.median(np.linalg.norm(a[ok] - b[ok], axis=1)))
            if d < best:
                best, bi = d, n
        return bi if best <= gate_px else None

    pkf, pkl, pp = np.asarray(prev["kf"]), np.asarray(prev["kl"]), dict(prev["pairs"])
    mf = [nearest(k, pkf) for k in kf]
    ml = [nearest(k, pkl) for k in kl]
    out = np.full((len(kf), len(kl)), 0.5)
    for i, a in enumerate(mf):
        for j, b in enumerate(ml):
            if a is None or b is None:
                continue
            if pp.get(a) == b:
                out[i, j] = 0.0
            elif a in pp or b in pp.values():
                out[i, j] = 1.0
    return out


def associate_follower(
    kf,
    kl,
    P3,
    K_f,
    K_l,
    ssim_cost: np.ndarray | None,
    weights: dict | None = None,
    prev: dict | None = None,
    max_cost: float = MAX_COST,
    min_joints: int = 6,
    refine_rounds: int = 1,
    keep_best: int = 3,
    top: int = 3,
    tol_epi: float = 10.0,
    tol_rep: float = 25.0,
) -> Association:
    """Multi-cue association of one follower image's people with the leader's (see module doc)."""
    w = dict(DEFAULT_WEIGHTS if weights is None else weights)
    cues: dict[str, np.ndarray] = {}
    if ssim_cost is not None and w.get("ssim", 0) > 0:
        cues["ssim"] = ssim_cost
    if w.get("shape", 0) > 0:
        cues["shape"] = shape_cost(kf, P3, min_joints)
    tc = temporal_cost(kf, kl, prev) if w.get("temporal", 0) > 0 else None
    if tc is not None:
        cues["temporal"] = tc
    best = None
    if w.get("geometry", 0) > 0:
        prior = combine(cues, w) if cues else None
        scored = []
        hyps = geometry_cost_hypotheses(
            kf, kl, P3, K_f, K_l, prior, top=top, min_joints=min_joints, tol_epi=tol_epi, tol_rep=tol_rep
        )
        if hyps:  # combined cost of every hypothesis at once: (Σ_c w_c c + w_g g_h) / (Σ_c w_c + w_g)
            wg = float(w["geometry"])
            num = sum(np.where(np.isfinite(c), float(w.get(k, 0)) * c, 0.0) for k, c in cues.items()) if cues else 0.0
            den = sum(np.isfinite(c) * float(w.get(k, 0)) for k, c in cues.items()) if cues else 0.0
            G = np.stack([g for _, g in hyps])
            okg = np.isfinite(G)
            d_all = den + okg * wg
            with np.errstate(invalid="ignore", divide="ignore"):
                C = np.where(d_all > 0, (num + np.where(okg, wg * G, 0.0)) / np.maximum(d_all, 1e-12), np.nan)
            for (T, g), c in zip(hyps, C):
                scored.append((hungarian(c, max_cost)[1], T, g))
        scored.sort(key=lambda v: v[0])
        for _, T, g in scored[:keep_best]:  # re-assign / re-solve rounds for the best few
            for _ in range(refine_rounds + 1):
                c = combine({**cues, "geometry": g}, w)
                pairs, tot = hungarian(c, max_cost)
                if best is None or tot < best[0]:
                    best = (tot, pairs, c, g, T)
                T2 = _pose_from_pairs(kf, kl, P3, K_f, pairs, T, min_joints)
                if T2 is None:
                    break
                T = T2
                g = _hyp_cost(kf, kl, P3, K_f, K_l, T, tol_epi, tol_rep)
    if best is None:
        c = combine(cues, w) if cues else np.full((len(kf), len(kl)), np.nan)
        pairs, _ = hungarian(c, max_cost)
        return Association(pairs, c, cues)
    _, pairs, c, g, T = best
    cues["geometry"] = g
    return Association(pairs, c, cues, T)


def _pose_from_pairs(kf, kl, P3, K_f, pairs, T0, min_joints):
    """LM pose (from `T0`) on the mutual joints of every assigned pair; None when too few."""
    import cv2

    if not pairs:
        return None
    X = np.concatenate([P3[j][_mutual(kf[i], kl[j], P3[j])] for i, j in pairs.items()])
    x = np.concatenate([kf[i][_mutual(kf[i], kl[j], P3[j])] for i, j in pairs.items()]).astype(float)
    if len(X) < min_joints:
        return None
    rv = cv2.Rodrigues(T0[:3, :3])[0]
    tv = T0[:3, 3].reshape(3, 1).copy()
    e = geo.reprojection_errors(K_f, T0, X, x)
    keep = e < max(3 * np.median(e), 10.0)
    if keep.sum() < min_joints:
        return None
    rv, tv = cv2.solvePnPRefineLM(
        np.ascontiguousarray(X[keep]), np.ascontiguousarray(x[keep]), K_f, np.zeros(5), rv, tv
    )
    return geo.make_T(cv2.Rodrigues(rv)[0], tv.ravel())


def rank1(cost: np.ndarray, gt: list[int | None]) -> tuple[int, int]:
    """(rows whose minimum-cost column is the true one, rows with a true column and a finite cost)."""
    hits = n = 0
    cost = np.asarray(cost, float)
    for i, g in enumerate(gt):
        if g is None or i >= len(cost) or not np.isfinite(cost[i]).any():
            continue
        n += 1
        hits += int(np.nanargmin(cost[i]) == g)
    return hits, n
