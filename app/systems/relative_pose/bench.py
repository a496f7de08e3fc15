"""`seascope bench pose --json`: relative-pose accuracy and speed on synthetic ground truth.

Scenes come from the data engine (`synth`, imported inside the command): leader stereo pair plus
followers at known 6-DOF poses around 1–5 divers at 2–8 m, cycling water types. Key-points are the
engine's exact OpenPose-18 projections of the visible joints plus Gaussian detector noise
(`--noise-px 0,1,2` evaluates the same renders at several levels), or BlazePose detections
(`--detector blazepose`, needs mediapipe; it finds almost none of the engine's swimming mesh
divers). The leader's 3D comes from its stereo pair or, with `--leader rgbd|both`, from the
engine's depth map. Every follower is estimated with and without key-point refinement. Reported:
rotation error (deg) and translation error (% of the leader–follower distance) distributions, ReId rank-1 (follower→leader and
right→left), failure rate by leader–human–follower angle (incl. > 135°), PnP reprojection RMSE with
and without refinement, per-stage milliseconds versus the dissertation's 375–420 ms per estimate on a
Jetson TX2 (195–240 ms of it ReId + refinement).

Defaults: 50 scenes × 6 followers through the full pipeline (`association="multi-cue"`), noisy-GT
key-points (σ = 1 px; the output's `keypoints` says which). Also reported: p90 errors, ReId rank-1
per cue (ssim, shape, geometry, temporal when present) and of the final association by
leader–human–follower angle bin, failure rate by diver count, ms per stage (wall clock) and the
estimate's process CPU time, and the acceptance checks of issue #23. `--compare-unrefined` also
runs every estimate without refinement (the former default; doubles the time).
"""

from __future__ import annotations

import json
import statistics
import time
from dataclasses import replace
from typing import Any

import numpy as np
import typer

WATER_CYCLE = ("IB", "II", "III", "1C", "3C", "5C")
ANGLE_BINS = ((0, 45), (45, 90), (90, 135), (135, 180))
FAIL_ROT_DEG, FAIL_TRANS_PCT = 5.0, 10.0


def _pct(v: list[float], q: float) -> float | None:
    return None if not v else round(float(np.percentile(v, q)), 4)


def _dist(v: list[float]) -> dict[str, Any]:
    return {
        "n": len(v),
        "median": _pct(v, 50),
        "p90": _pct(v, 90),
        "mean": None if not v else round(float(np.mean(v)), 4),
        "max": None if not v else round(float(np.max(v)), 4),
    }


def _noisy(sample, sigma: float, rng: np.random.Generator, min_joints: int = 4):
    """Detector stand-in: visible GT joints + N(0, σ²) px; returns (KP sorted, diver ids per row)."""
    from app.systems.relative_pose.keypoints import sort_left_to_right

    kp = sample.keypoints.astype(np.float64).copy()
    vis = sample.keypoints_visible.copy()
    kp += rng.normal(0, sigma, kp.shape)
    w, h = sample.size
    vis &= (kp[..., 0] >= 0) & (kp[..., 0] <= w - 1) & (kp[..., 1] >= 0) & (kp[..., 1] <= h - 1)
    kp[~vis] = -1
    keep = vis.sum(1) >= min_joints
    kp, ids = kp[keep], np.asarray(sample.diver_instances)[keep]
    if len(kp) == 0:
        return np.zeros((0, 18, 2), np.float32), ids
    kp, order = sort_left_to_right(kp, return_order=True)
    return kp, ids[order]


def _ok_le(v, limit):
    return None if v is None else bool(v <= limit)


def _rank1(matches, ids_f, ids_l) -> tuple[int, int, int, int]:
    """(rank-1 hits, queries, accepted correct, accepted) for one image pair."""
    hits = queries = acc_ok = acc = 0
    for m in matches:
        cand = np.array([-np.inf if c is None else c for c in m.candidates])
        if not np.isfinite(cand).any():
            continue
        gt = np.flatnonzero(ids_l == ids_f[m.follower])
        if len(gt) == 0:
            continue
        queries += 1
        hits += int(np.argmax(cand) == gt[0])
        if m.leader is not None:
            acc += 1
            acc_ok += int(m.leader == gt[0])
    return hits, queries, acc_ok, acc


def _scenes(scenes: int, followers: int, size: tuple[int, int], seed: int):
    from synth.samples import SampleGenerator
    from synth.scene.world import SPECS

    spec = replace(SPECS["group"], divers=(1, 5), diver_range=(2.0, 8.0))
    for s in range(scenes):
        water = WATER_CYCLE[s % len(WATER_CYCLE)]
        gen = SampleGenerator("multiview", size, seed=seed, water={"jerlov": water}, spec=spec, followers=followers)
        t0 = time.perf_counter()
        mv = gen(s)
        yield s, water, mv, time.perf_counter() - t0


def _oracle_estimator():
    """An estimator whose follower→leader person association is the ground truth (diagnostics:
    separates association errors from geometry errors). Set `.gt = (leader ids, [follower ids])`."""
    from app.systems.relative_pose.pipeline import RelativePoseEstimator

    class Oracle(RelativePoseEstimator):
        gt: tuple = ((), [])
        _k = 0

        def estimate(self, *a, **k):
            self._k = 0
            return super().estimate(*a, **k)

        def _gt_pairs(self, fi, kf_n):
            idl, idf = self.gt[0], self.gt[1][fi]
            out = {}
            for i in range(kf_n):
                g = np.flatnonzero(np.asarray(idl) == idf[i])
                if len(g):
                    out[i] = int(g[0])
            return out

        def _associate_follower(self, fi, img, kf, img_l, kl, P3, K, K_l, ms):
            a = super()._associate_follower(fi, img, kf, img_l, kl, P3, K, K_l, ms)
            a.pairs = self._gt_pairs(fi, len(kf))
            return a

        def _reassociate_hook(self, fi, a):
            a.pairs = self._gt_pairs(fi, len(a.cost))
            return a

        def _verify(self, matches, kf, kl, P3, K):
            idl, idf = self.gt[0], self.gt[1][self._k]
            self._k += 1
            for m in matches:
                g = np.flatnonzero(np.asarray(idl) == idf[m.follower])
                m.leader = int(g[0]) if len(g) else None
                m.verified = True
                m.score = None if m.leader is None else m.candidates[m.leader]
                m.parts = {} if m.leader is None else m.parts_all[m.leader]

    return Oracle


def _cue_rank1(by_bin: dict, ang: float | None, cues: dict, matches, ids_f, ids_l) -> None:
    """Accumulate per-cue rank-1 (argmin of each cue's cost) and the final association's hits."""
    from app.systems.relative_pose.associate import rank1

    if ang is None:
        return
    key = next((f"{lo}-{hi}" for lo, hi in ANGLE_BINS if lo <= ang < hi), None)
    if key is None:
        return
    gt = []
    for i in range(len(ids_f)):
        g = np.flatnonzero(np.asarray(ids_l) == ids_f[i])
        gt.append(int(g[0]) if len(g) else None)
    b = by_bin.setdefault(key, {})
    for name, c in cues.items():
        if name == "combined":
            continue
        h, n = rank1(c, gt)
        v = b.setdefault(name, [0, 0])
        v[0] += h
        v[1] += n
    fin = b.setdefault("final_association", [0, 0])
    for m in matches:
        if m.follower < len(gt) and gt[m.follower] is not None:
            fin[1] += 1
            fin[0] += int(m.leader == gt[m.follower])


def _evaluate(
    rendered,
    noise_px: float,
    det,
    seed: int,
    leader: str = "stereo",
    oracle: bool = False,
    compare_unrefined: bool = False,
    association: str | None = None,
) -> dict[str, Any]:
    from app.systems.relative_pose.geometry import rotation_error_deg
    from app.systems.relative_pose.pipeline import NoPersonError, RelativePoseEstimator, StereoCalibration

    cls: Any = _oracle_estimator() if oracle else RelativePoseEstimator
    kw: dict[str, Any] = {} if association is None else {"association": association}
    est_ref = cls(det, refine=True, **kw)
    est_raw = cls(det, refine=False, **kw) if compare_unrefined else None
    cue_bins: dict[str, dict] = {}
    cpu: list[float] = []
    rng = np.random.default_rng(seed + 99)
    rows: list[dict[str, Any]] = []
    stage: dict[str, list[float]] = {}
    reid = np.zeros(4, int)
    reid_stereo = np.zeros(4, int)
    for s, water, mv in rendered:
        L, R = mv.leader.left, mv.leader.right
        cal = StereoCalibration(L.camera.K, R.camera.K, mv.leader.T_left_right, [f.camera.K for f in mv.followers])
        imgs = [f.degraded for f in mv.followers]
        kps = None
        ids = {}
        if det is None:
            kl, ids["l"] = _noisy(L, noise_px, rng)
            kr, ids["r"] = _noisy(R, noise_px, rng)
            kf = [_noisy(f, noise_px, rng) for f in mv.followers]
            ids["f"] = [k[1] for k in kf]
            kps = {"leader_left": kl, "leader_right": kr, "followers": [k[0] for k in kf]}
            if oracle:
                for e_ in (est_ref, est_raw):
                    if e_ is not None:
                        e_.gt = (ids["l"], ids["f"])
        centroid = np.nanmean(L.keypoints_3d.reshape(-1, 3), axis=0)
        cl = L.camera.center
        base = {"scene": s, "water": water, "divers": int(len(L.diver_instances))}
        extra = {"leader_right": R.degraded} if leader == "stereo" else {"leader_depth": L.depth}
        try:
            c0 = time.process_time()
            res = est_ref.estimate(L.degraded, cal, imgs, keypoints=kps, **extra)
            cpu.append((time.process_time() - c0) * 1000)
            res_raw = est_raw.estimate(L.degraded, cal, imgs, keypoints=kps, **extra) if est_raw is not None else None
        except NoPersonError as exc:
            for k in range(len(imgs)):
                rows.append({**base, "follower": k, "ok": False, "error": str(exc), "angle_deg": None})
            continue
        for k_, v in res.stage_ms.items():
            stage.setdefault(k_, []).append(v)
        if det is None and leader == "stereo":
            reid_stereo += _rank1(res.stereo_matches, ids["r"], ids["l"])
        raw_f = res_raw.followers if res_raw is not None else [None] * len(res.followers)
        for k, (f, fe, fr) in enumerate(zip(mv.followers, res.followers, raw_f)):
            T_gt = mv.T_leader_follower[k]
            d = float(np.linalg.norm(T_gt[:3, 3]))
            a, b = cl - centroid, f.camera.center - centroid
            ang = float(np.degrees(np.arccos(np.clip(a @ b / (np.linalg.norm(a) * np.linalg.norm(b)), -1, 1))))
            row = {
                **base,
                "follower": k,
                "distance_m": round(d, 3),
                "angle_deg": round(ang, 1),
                "ok": fe.ok,
                "error": fe.error or None,
                "correspondences": fe.correspondences,
                "inliers": fe.inliers,
                "rmse_px": fe.rmse_px,
                "rmse_px_raw_follower": fe.rmse_px_raw,
            }
            for tag, T in (
                ("", fe.T_leader_follower if fe.ok else None),
                ("_noref", None if fr is None or not fr.ok else fr.T_leader_follower),
            ):
                if T is not None:
                    row["rot_deg" + tag] = rotation_error_deg(T[:3, :3], T_gt[:3, :3])
                    row["trans_pct" + tag] = float(np.linalg.norm(T[:3, 3] - T_gt[:3, 3]) / d * 100)
            row["rmse_px_noref"] = None if fr is None else fr.rmse_px
            if det is None:
                reid += _rank1(fe.matches, ids["f"][k], ids["l"])
                _cue_rank1(cue_bins, ang, fe.cues or {}, fe.matches, ids["f"][k], ids["l"])
            rows.append(row)

    def failed(r, tag=""):
        return (
            not r.get("ok")
            or ("rot_deg" + tag) not in r
            or r["rot_deg" + tag] > FAIL_ROT_DEG
            or r["trans_pct" + tag] > FAIL_TRANS_PCT
        )

    ok_rows = [r for r in rows if "rot_deg" in r]
    within = [r for r in ok_rows if r["angle_deg"] is not None and r["angle_deg"] <= 135]
    noref = [r for r in rows if "rot_deg_noref" in r]
    by_angle = {}
    for lo, hi in ANGLE_BINS:
        sel = [r for r in rows if r.get("angle_deg") is not None and lo <= r["angle_deg"] < hi]
        by_angle[f"{lo}-{hi}"] = {
            "n": len(sel),
            "failure_rate": None if not sel else round(sum(map(failed, sel)) / len(sel), 3),
            "rot_deg_median": _pct([r["rot_deg"] for r in sel if "rot_deg" in r], 50),
            "trans_pct_median": _pct([r["trans_pct"] for r in sel if "trans_pct" in r], 50),
        }
    fin = lambda v: [x for x in v if x is not None and np.isfinite(x)]  # noqa: E731 - a one-line local formatter
    rank1_bins = {
        b: {k: {"rank1": None if not v[1] else round(v[0] / v[1], 3), "queries": v[1]} for k, v in d.items()}
        for b, d in sorted(cue_bins.items(), key=lambda kv: int(kv[0].split("-")[0]))
    }
    tot = [sum(d.get("final_association", [0, 0])[i] for d in cue_bins.values()) for i in (0, 1)]
    up135 = [
        sum(d.get("final_association", [0, 0])[i] for b, d in cue_bins.items() if int(b.split("-")[1]) <= 135)
        for i in (0, 1)
    ]
    total_ms = stage.get("total", [])
    out: dict[str, Any] = {
        "leader": leader,
        "association": "ground truth (oracle)" if oracle else est_ref.association,
        "noise_px": noise_px,
        "keypoints": f"noisy-GT: exact GT projections + N(0, {noise_px}^2) px noise (not detected)"
        if det is None
        else "detected: BlazePose (mediapipe)",
        "estimates": len(rows),
        "rotation_error_deg": _dist([r["rot_deg"] for r in ok_rows]),
        "translation_error_pct": _dist([r["trans_pct"] for r in ok_rows]),
        "within_135deg": {
            "rotation_error_deg": _dist([r["rot_deg"] for r in within]),
            "translation_error_pct": _dist([r["trans_pct"] for r in within]),
        },
        "reprojection_rmse_px": {
            "refined": _dist(fin([r.get("rmse_px") for r in ok_rows])),
            "unrefined_follower_points": _dist(fin([r.get("rmse_px_raw_follower") for r in ok_rows])),
            "no_refinement_at_all": _dist(fin([r.get("rmse_px_noref") for r in rows])),
        },
        "failure_rate": None if not rows else round(sum(map(failed, rows)) / len(rows), 3),
        "failure_by_angle_deg": by_angle,
        "failure_by_divers": {
            str(n): {"n": len(sel), "failure_rate": round(sum(map(failed, sel)) / len(sel), 3)}
            for n in sorted({r["divers"] for r in rows})
            for sel in [[r for r in rows if r["divers"] == n]]
        },
        "reid": {
            "rank1_follower_ssim": None if not reid[1] else round(float(reid[0] / reid[1]), 3),
            "queries": int(reid[1]),
            "final_association_precision": None if not reid[3] else round(float(reid[2] / reid[3]), 3),
            "final_associations": int(reid[3]),
            "association": est_ref.association,
            "rank1_stereo_ssim": None if not reid_stereo[1] else round(float(reid_stereo[0] / reid_stereo[1]), 3),
        },
        "stage_ms_per_estimate": {
            k: {
                "median": round(statistics.median(v), 1),
                "p90": round(float(np.percentile(v, 90)), 1),
                "mean": round(statistics.fmean(v), 1),
            }
            for k, v in stage.items()
        },
        "estimate_ms": {
            "median": _pct(total_ms, 50),
            "p90": _pct(total_ms, 90),
            "cpu_median": _pct(cpu, 50),
            "cpu_p90": _pct(cpu, 90),
            "per": "one leader pair + all followers of a scene (association + refinement + PnP + bundle); "
            "median/p90 = wall clock, cpu_* = process CPU time (less sensitive to a loaded machine)",
        },
        "reid_rank1_by_angle_deg": rank1_bins,
        "association_rank1": {
            "all": None if not tot[1] else round(tot[0] / tot[1], 3),
            "up_to_135deg": None if not up135[1] else round(up135[0] / up135[1], 3),
            "queries": tot[1],
        },
        "per_follower": [{k: (round(v, 4) if isinstance(v, float) else v) for k, v in r.items()} for r in rows],
    }
    if compare_unrefined:
        out["without_refinement"] = {
            "rotation_error_deg": _dist([r["rot_deg_noref"] for r in noref]),
            "translation_error_pct": _dist([r["trans_pct_noref"] for r in noref]),
            "failure_rate": None if not rows else round(sum(failed(r, "_noref") for r in rows) / len(rows), 3),
        }
    out["acceptance"] = {
        "median_rotation_le_1deg": _ok_le(out["rotation_error_deg"]["median"], 1.0),
        "median_translation_le_2pct": _ok_le(out["translation_error_pct"]["median"], 2.0),
        "failures_le_10pct": _ok_le(out["failure_rate"], 0.10),
        "median_estimate_le_500ms": _ok_le(out["estimate_ms"]["median"], 500.0),
        "rank1_ge_0.9_up_to_135deg": None if up135[1] == 0 else bool(up135[0] / up135[1] >= 0.9),
    }
    return out


def run_bench(
    scenes: int = 50,
    followers: int = 6,
    size: tuple[int, int] = (640, 480),
    seed: int = 0,
    noise_px: float | list[float] = 1.0,
    detector: str = "noisy-gt",
    progress: bool = False,
    leader: str = "stereo",
    oracle: bool = False,
    compare_unrefined: bool = False,
    association: str | None = None,
) -> dict[str, Any]:
    """Render `scenes` multi-view scenes once, evaluate them at each key-point noise level.

    `leader`: "stereo" (triangulate the leader's pair), "rgbd" (the engine's exact depth map of the
    leader-left view, i.e. surface depth at the key-point pixel) or "both".
    """
    det = None
    if detector == "blazepose":
        from app.systems.relative_pose.keypoints import BlazePoseDetector

        det = BlazePoseDetector()
    levels = [float(noise_px)] if isinstance(noise_px, (int, float, np.number)) else [float(v) for v in noise_px]
    rendered, render_s = [], 0.0
    for s, water, mv, dt in _scenes(scenes, followers, size, seed):
        rendered.append((s, water, mv))
        render_s += dt
        if progress:
            typer.echo(f"rendered scene {s + 1}/{scenes}", err=True)
    results = []
    for mode in ("stereo", "rgbd") if leader == "both" else (leader,):
        for lv in levels:
            results.append(
                _evaluate(rendered, lv, det, seed, mode, oracle and det is None, compare_unrefined, association)
            )
            if progress:
                typer.echo(f"evaluated {mode} noise {lv} px", err=True)
    out = {
        "benchmark": "pose",
        "data": {
            "source": "synth multiview (SampleGenerator('multiview'))",
            "scenes": scenes,
            "followers_per_scene": followers,
            "size": list(size),
            "seed": seed,
            "divers": "1-5",
            "diver_distance_m": [2.0, 8.0],
            "water_types": sorted({w for _, w, _ in rendered}),
            "render_s": round(render_s, 1),
        },
        "failure_definition": f"no pose, or rotation error > {FAIL_ROT_DEG} deg, or translation error > {FAIL_TRANS_PCT} %",
        "dissertation": "375-420 ms end-to-end per estimate on a Jetson TX2 "
        "(OpenPose ~180 ms/image; ReId + refinement 195-240 ms)",
        "results": results,
    }
    if det is None:
        out["detect_note"] = "detection not timed (noisy ground truth); `--detect-ms` times BlazePose on diver renders"
    return out


def bench_detector(size: tuple[int, int] = (640, 480), images: int = 4, seed: int = 0) -> dict[str, Any]:
    """BlazePose (mediapipe) ms per image on synthetic diver renders, and persons found vs GT."""
    from app.systems.relative_pose.keypoints import BlazePoseDetector
    from synth.samples import SampleGenerator

    det = BlazePoseDetector()
    gen = SampleGenerator("divers", size, seed=seed)
    times, found, gt = [], 0, 0
    for i in range(images):
        s = gen(i)
        t0 = time.perf_counter()
        kp = det(s.degraded)
        times.append((time.perf_counter() - t0) * 1000)
        found += len(kp)
        gt += int((s.keypoints_visible.sum(1) >= 4).sum())
    return {
        "detector": "blazepose (mp.solutions.pose, sequential masking)",
        "images": images,
        "ms_per_image_median": round(statistics.median(times), 1),
        "persons_found": found,
        "persons_visible_gt": gt,
    }


def register(bench_cli: typer.Typer) -> None:
    @bench_cli.command("pose")
    def pose(
        json_out: bool = typer.Option(False, "--json", help="print JSON"),
        scenes: int = typer.Option(50, min=1, help="multi-view scenes to render"),
        followers: int = typer.Option(6, min=1, help="followers per scene (≥ 5 reaches angles over 135°)"),
        size: str = typer.Option("640x480", help="WxH"),
        seed: int = typer.Option(0),
        noise_px: str = typer.Option("1.0", help="detector noise σ (px) added to the GT key-points; comma list"),
        detector: str = typer.Option("noisy-gt", help="noisy-gt | blazepose"),
        leader: str = typer.Option("stereo", help="stereo | rgbd | both (leader 3D source)"),
        oracle_reid: bool = typer.Option(False, "--oracle-reid", help="diagnostic: ground-truth person association"),
        detect_ms: bool = typer.Option(False, "--detect-ms", help="also time BlazePose on diver renders"),
        per_follower: bool = typer.Option(False, "--per-follower", help="keep the per-follower rows"),
        compare_unrefined: bool = typer.Option(
            False, "--compare-unrefined", help="also run every estimate without refinement"
        ),
        association: str = typer.Option("multi-cue", help="multi-cue | reid | reid+geometry"),
    ) -> None:
        """Relative pose on synthetic multi-view scenes: errors, ReId rank-1, failure rate, ms per stage."""
        w, h = (int(v) for v in size.lower().split("x"))
        levels = [float(v) for v in noise_px.split(",") if v.strip()]
        res = run_bench(
            scenes,
            followers,
            (w, h),
            seed,
            levels,
            detector,
            progress=not json_out,
            leader=leader,
            oracle=oracle_reid,
            compare_unrefined=compare_unrefined,
            association=association,
        )
        if detect_ms:
            try:
                res["detector_speed"] = bench_detector((w, h))
            except Exception as exc:  # noqa: BLE001 - mediapipe missing (or failing): reported as skipped
                res["detector_speed"] = {"skipped": str(exc)}
        if not per_follower:
            for r in res["results"]:
                r.pop("per_follower")
        if json_out:
            typer.echo(json.dumps(res, indent=2))
        else:
            for r in res["results"]:
                typer.echo(f"{r['leader']} leader, noise {r['noise_px']} px")
                for k in (
                    "keypoints",
                    "rotation_error_deg",
                    "translation_error_pct",
                    "failure_rate",
                    "reid",
                    "reid_rank1_by_angle_deg",
                    "association_rank1",
                    "stage_ms_per_estimate",
                    "estimate_ms",
                    "acceptance",
                ):
                    typer.echo(f"  {k}: {r[k]}")
