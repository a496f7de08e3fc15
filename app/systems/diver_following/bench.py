"""`seascope bench follow --json`: the diver-following evaluation on data-engine ground truth.

1. **MDPM detection accuracy** in the dissertation's table format (correct / missed / wrong;
   closed vs open water × straight-on vs sideways). Clips are rendered by the data engine (one
   diver, flippers kicking at a known frequency drawn from [1, 2] Hz, marine snow, fish):
   - closed water = clear Jerlov types I and II (oceanic, pool-like clarity); open water = turbid
     coastal types 3C and 5C (`--closed`, `--open` to change);
   - straight-on = the camera follows behind the diver (the data engine's following-ROV camera),
     sideways = the camera looks at the diver from the side while it crosses the view;
   - per frame after bootstrapping (the first T frames): *correct* = a detection whose window
     overlaps the diver's ground-truth box (true positive on target windows), or no detection in
     a frame without a visible diver (true negative); *missed* = no detection while the diver is
     visible; *wrong* = a detection on a non-target window. Also reported: the stricter rate of
     detections within 1.5 windows of an ankle key-point (where the fins attach).
   Rendered clips are cached under `--cache` (default /tmp/seascope-follow-eval).
2. **DDD**: mAP@0.5 (VOC all-point AP, averaged over diver / robot) and mean IoU of matched
   detections on the held-out synthetic shards (`--ddd-test`, default /tmp/ddd_data/test_*.npz,
   rendered by `python -m training.ddd.data`), single mode (target = the largest object of each
   class) and multi mode (all objects ≥ 0.4 % of the frame); FPS on this CPU (1 onnxruntime thread).
3. **Servo closed loop**: a simulated robot integrating yaw / pitch / surge commands follows a
   simulated diver doing a slalom; mean / max normalised centring error and size error.
4. `--real-video PATH`: qualitative overlay video of a real frame folder (`--real`, default the
   real-dev diver sequence): MDPM window + DDD boxes + servo commands burned in (not committed).
"""

from __future__ import annotations

import json
import time
from dataclasses import replace
from pathlib import Path
from typing import Any, Optional

import numpy as np
import typer

SHARED_DIVERS = Path(__file__).resolve().parents[3].parent / "shared" / "data" / "real-dev" / "divers" / "sequence"
HD = 1
R_ANKLE, L_ANKLE = 10, 13


# -- 1. MDPM ------------------------------------------------------------------------------------


def render_eval_clip(
    seed: int,
    jerlov: str,
    motion: str,
    fps: float = 10.0,
    seconds: float = 6.0,
    size: tuple[int, int] = (320, 240),
    follow_distance: float = 3.5,
) -> dict[str, Any]:
    """One data-engine clip with per-frame diver boxes and fin (ankle) projections."""
    from synth.camera import Camera, look_at
    from synth.render import EmbreeLayer
    from synth.samples import render_view
    from synth.scene.world import build_world
    from synth.video import SequenceConfig, Snow, _camera_at
    from synth.water import random_water

    cfg = SequenceConfig(seconds, fps, size, seed, {"jerlov": jerlov})
    rng0 = np.random.default_rng(np.random.SeedSequence([seed, 91]))
    kick = float(rng0.uniform(1.0, 2.0))
    cfg.kick_hz = kick
    cfg.follow_distance = follow_distance
    cfg.spec = replace(cfg.spec, diver_motion=motion, kick_hz=kick, diver_range=(3.0, 4.5))
    rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, 77]))
    world = build_world(int(rng.integers(2**31)), cfg.spec)
    water = random_water(rng, cfg.preset, **cfg.water)
    static = EmbreeLayer(world.static)
    snow = Snow(rng, water.snow)
    W, H = size
    frames: list[np.ndarray] = []
    boxes: list[list[float] | None] = []
    fins: list[Any] = []
    d = world.divers[0]
    for k in range(cfg.n_frames):
        t = k / fps
        dyn, joints = world.dynamic_at(t)
        layers = [static, EmbreeLayer(dyn, dynamic=True)]
        if motion == "sideways":
            chest = d.traj.position(t)
            fwd = d.traj.direction()
            fwd[2] = 0
            fwd /= max(np.linalg.norm(fwd), 1e-9)
            side = np.array([-fwd[1], fwd[0], 0.0])
            start = d.traj.position(0.0)
            # the camera stays put on the side of the path and pans slowly with the diver
            eye = start + fwd * 1.2 + side * (follow_distance + 1.0) + np.array([0, 0, 0.3])
            eye = eye + fwd * 0.6 * d.traj.speed * t
            T = look_at(eye, chest + np.array([0, 0, -0.1]), roll=0.02 * np.sin(0.6 * t))
        else:
            T = _camera_at(world, cfg, t)
        cam = Camera.create(W, H, cfg.hfov, T, "cam")
        frng = np.random.default_rng(np.random.SeedSequence([cfg.seed, 78, k]))
        s = render_view(world, cam, water, frng, t, layers, joints, snow.project(cam, t), {})
        frames.append(s.degraded)
        sel = np.nonzero(s.box_classes == HD)[0]
        if len(sel):
            b = s.boxes[sel[0]]
            boxes.append([float(b[0]), float(b[1]), float(b[2] - b[0]), float(b[3] - b[1])])
        else:
            boxes.append(None)
        kp, vis = s.keypoints[0], s.keypoints_visible[0]
        fins.append([kp[j].tolist() for j in (R_ANKLE, L_ANKLE) if vis[j]])
    return {
        "frames": np.stack(frames),
        "boxes": boxes,
        "fins": fins,
        "fps": fps,
        "kick_hz": kick,
        "jerlov": jerlov,
        "motion": motion,
        "seed": seed,
    }


def load_or_render(
    cache: Path,
    seed: int,
    jerlov: str,
    motion: str,
    fps: float,
    seconds: float,
    size: tuple[int, int] = (320, 240),
    follow_distance: float = 3.5,
) -> dict[str, Any]:
    cache.mkdir(parents=True, exist_ok=True)
    tag = "" if (tuple(size), follow_distance) == ((320, 240), 3.5) else f"_{size[0]}x{size[1]}_{follow_distance:g}m"
    f = cache / f"clip_{motion}_{jerlov}_{seed}_{fps:g}_{seconds:g}{tag}.npz"
    if f.is_file():
        z = np.load(f)
        return {"frames": z["frames"], **json.loads(str(z["meta"]))}
    clip = render_eval_clip(seed, jerlov, motion, fps, seconds, size, follow_distance)
    meta = json.dumps({k: v for k, v in clip.items() if k != "frames"})
    np.savez_compressed(f, frames=clip["frames"], meta=np.array(meta))
    return clip


def _overlaps(a: list[float], b: list[float]) -> bool:
    return a[0] < b[0] + b[2] and b[0] < a[0] + a[2] and a[1] < b[1] + b[3] and b[1] < a[1] + a[3]


def score_mdpm_clip(clip: dict[str, Any], params: dict[str, Any] | None = None) -> dict[str, Any]:
    from app.systems.diver_following.mdpm import MDPMTracker
    from app.systems.diver_following.stage import MDPM_DEFAULTS, mdpm_config

    p = {**MDPM_DEFAULTS, **(params or {})}
    cfg = mdpm_config(p)
    tr = MDPMTracker(cfg)
    ww, wh = cfg.window
    c: dict[str, Any] = {"correct": 0, "missed": 0, "wrong": 0, "frames": 0, "on_fin": 0, "detections": 0, "ms": 0.0}
    for k, img in enumerate(clip["frames"]):
        t0 = time.perf_counter()
        o = tr.step(img, float(clip["fps"]), k)
        c["ms"] += (time.perf_counter() - t0) * 1000
        if o["bootstrapping"]:
            continue
        c["frames"] += 1
        gt = clip["boxes"][k]
        if o["detected"]:
            c["detections"] += 1
            box = o["box"]
            if gt is not None and _overlaps(box, gt):
                c["correct"] += 1
                cx, cy = box[0] + ww / 2, box[1] + wh / 2
                if any(abs(cx - fx) <= 1.5 * ww and abs(cy - fy) <= 1.5 * wh for fx, fy in clip["fins"][k]):
                    c["on_fin"] += 1  # window centre within 1.5 windows of an ankle key-point
            else:
                c["wrong"] += 1
        elif gt is None:
            c["correct"] += 1
        else:
            c["missed"] += 1
    c["ms"] = round(c["ms"] / max(1, len(clip["frames"])), 2)
    return c


def mdpm_table(
    cache: Path,
    clips_per_cell: int = 2,
    fps: float = 10.0,
    seconds: float = 5.0,
    closed: tuple[str, ...] = ("I", "II"),
    open_: tuple[str, ...] = ("3C", "5C"),
    params: dict[str, Any] | None = None,
    progress=None,
    size: tuple[int, int] = (320, 240),
    follow_distance: float = 3.5,
) -> dict[str, Any]:
    cells: dict[str, Any] = {}
    for env, types in (("closed", closed), ("open", open_)):
        for motion in ("straight-on", "sideways"):
            tot = {"correct": 0, "missed": 0, "wrong": 0, "frames": 0, "on_fin": 0, "detections": 0}
            clips = []
            for j in range(clips_per_cell):
                jer = types[j % len(types)]
                seed = 1000 + 17 * j + (0 if motion == "straight-on" else 7) + (0 if env == "closed" else 300)
                clip = load_or_render(cache, seed, jer, motion, fps, seconds, size, follow_distance)
                r = score_mdpm_clip(clip, params)
                for k in tot:
                    tot[k] += r[k]
                clips.append(
                    {
                        "seed": seed,
                        "jerlov": jer,
                        "kick_hz": round(float(clip["kick_hz"]), 3),
                        "ms_per_frame": r["ms"],
                        **{k: r[k] for k in ("correct", "missed", "wrong", "frames")},
                    }
                )
                if progress:
                    progress(f"{env}/{motion}/{jer}: {r}")
            n = max(1, tot["frames"])
            cells[f"{env}/{motion}"] = {
                **tot,
                "correct_pct": round(100 * tot["correct"] / n, 1),
                "missed_pct": round(100 * tot["missed"] / n, 1),
                "wrong_pct": round(100 * tot["wrong"] / n, 1),
                "near_ankle_pct_of_detections": round(100 * tot["on_fin"] / max(1, tot["detections"]), 1),
                "clips": clips,
            }
    return {
        "closed_water_types": list(closed),
        "open_water_types": list(open_),
        "fps": fps,
        "seconds": seconds,
        "size": list(size),
        "follow_distance_m": follow_distance,
        "clips_per_cell": clips_per_cell,
        "params": {**(params or {})},
        "cells": cells,
    }


def format_mdpm_table(res: dict[str, Any]) -> str:
    cols = ["closed/straight-on", "closed/sideways", "open/straight-on", "open/sideways"]
    c = res["cells"]
    lines = [
        "| Cases | Closed straight-on | Closed sideways | Open straight-on | Open sideways |",
        "|---|---|---|---|---|",
    ]
    for row, key in (("Correct detection", "correct"), ("Missed detection", "missed"), ("Wrong detection", "wrong")):
        lines.append(f"| {row} | " + " | ".join(f"{c[k][key]} ({c[k][key + '_pct']}%)" for k in cols) + " |")
    return "\n".join(lines)


# -- 2. DDD -------------------------------------------------------------------------------------


def average_precision(tp: np.ndarray, scores: np.ndarray, n_gt: int) -> float:
    """VOC all-point interpolated AP."""
    if n_gt == 0:
        return float("nan")
    if len(scores) == 0:
        return 0.0
    order = np.argsort(-scores, kind="stable")
    tp = np.asarray(tp, float)[order]
    ctp, cfp = np.cumsum(tp), np.cumsum(1 - tp)
    rec = ctp / n_gt
    prec = ctp / np.maximum(ctp + cfp, 1e-12)
    mrec = np.concatenate([[0], rec, [1]])
    mpre = np.concatenate([[0], prec, [0]])
    for i in range(len(mpre) - 2, -1, -1):
        mpre[i] = max(mpre[i], mpre[i + 1])
    idx = np.nonzero(mrec[1:] != mrec[:-1])[0]
    return float(np.sum((mrec[idx + 1] - mrec[idx]) * mpre[idx + 1]))


def detection_metrics(preds: list[list[dict]], gts: list[list[dict]], iou_thr: float = 0.5) -> dict[str, Any]:
    """mAP@iou_thr over labels and the mean IoU of matched (true-positive) detections."""
    from app.core.values import box_iou, xywh_to_xyxy
    from app.systems.diver_following.ddd import CLASSES

    aps, ious = {}, []
    for lab in CLASSES:
        tp, sc, n_gt = [], [], 0
        for P, G in zip(preds, gts):
            g = xywh_to_xyxy(np.array([x["box"] for x in G if x["label"] == lab], float).reshape(-1, 4))
            n_gt += len(g)
            used = np.zeros(len(g), bool)
            for p in sorted([x for x in P if x["label"] == lab], key=lambda x: -x["score"]):
                sc.append(p["score"])
                if len(g):
                    ov = box_iou(xywh_to_xyxy(p["box"]), g)[0]
                    ov[used] = -1
                    j = int(np.argmax(ov))
                    if ov[j] >= iou_thr:
                        used[j] = True
                        tp.append(1)
                        ious.append(float(ov[j]))
                        continue
                tp.append(0)
        aps[lab] = average_precision(np.array(tp), np.array(sc), n_gt)
    valid = [v for v in aps.values() if np.isfinite(v)]
    return {
        "mAP": round(100 * float(np.mean(valid)), 2) if valid else None,
        "AP": {k: (round(100 * v, 2) if np.isfinite(v) else None) for k, v in aps.items()},
        "IoU": round(100 * float(np.mean(ious)), 2) if ious else None,
        "matched": len(ious),
    }


def ddd_eval(test_glob: str = "/tmp/ddd_data/test_*.npz", limit: int = 200, fps_frames: int = 30) -> dict[str, Any]:
    import glob

    from app.systems.diver_following.ddd import ONNX_PATH, DDDetector

    files = sorted(glob.glob(test_glob))
    if not ONNX_PATH.is_file():
        return {"skipped": f"no {ONNX_PATH}"}
    if not files:
        return {"skipped": f"no held-out shards {test_glob} (python -m training.ddd.data)"}
    imgs, boxes, labels = [], [], []
    for f in files:
        z = np.load(f, allow_pickle=True)
        imgs.extend(z["images"])
        boxes.extend(z["boxes"])
        labels.extend(z["labels"])
    imgs, boxes, labels = imgs[:limit], boxes[:limit], labels[:limit]
    det = DDDetector(threads=1)
    names = ("diver", "robot")
    res: dict[str, Any] = {
        "images": len(imgs),
        "size": f"{imgs[0].shape[1]}x{imgs[0].shape[0]}",
        "data": "data-engine held-out set (seed 1, disjoint from training worlds)",
    }
    for mode in ("single", "multi"):
        preds: list[Any] = []
        gts: list[Any] = []
        t0 = time.perf_counter()
        n_timed = 0
        for im, b, lab in zip(imgs, boxes, labels):
            H, W = im.shape[:2]
            objs: list[dict[str, Any]] = [
                {"label": names[int(c)], "box": [float(x[0]), float(x[1]), float(x[2] - x[0]), float(x[3] - x[1])]}
                for x, c in zip(b, lab)
                if (x[2] - x[0]) * (x[3] - x[1]) >= 0.004 * W * H
            ]
            if mode == "single":  # the single-object task: the largest object of each class
                g: list[dict[str, Any]] = []
                for nm in names:
                    cand = [o for o in objs if o["label"] == nm]
                    if cand:
                        g.append(max(cand, key=lambda o: o["box"][2] * o["box"][3]))
                objs = g
            gts.append(objs)
            if mode == "multi" and len(preds) >= 50:
                break
            preds.append(det.detect(im, mode, score_threshold=0.05))
            n_timed += 1
        el = time.perf_counter() - t0
        m = detection_metrics(preds, gts[: len(preds)])
        m["images"] = len(preds)
        res[mode] = m
        res[f"{mode}_ms_per_frame_incl_scoring"] = round(1000 * el / max(1, n_timed), 1)
    # FPS: full predict path (pre/post-processing included) on a 320x240 frame, after warm-up
    for mode in ("single", "multi"):
        det.detect(imgs[0], mode)
        n = fps_frames if mode == "single" else max(5, fps_frames // 6)
        t0 = time.perf_counter()
        for k in range(n):
            det.detect(imgs[k % len(imgs)], mode)
        res[f"fps_{mode}"] = round(n / (time.perf_counter() - t0), 2)
    return res


# -- 3. servo closed loop -----------------------------------------------------------------------


def simulate_follow(
    seconds: float = 60.0,
    fps: float = 10.0,
    hfov_deg: float = 70.0,
    size=(640, 480),
    noise_px: float = 3.0,
    dropout: float = 0.1,
    seed: int = 0,
    params: dict | None = None,
    blackout: tuple[float, float] | None = None,
) -> dict[str, Any]:
    """Robot (yaw, pitch angles, range) following a diver doing a slalom in bearing / elevation /
    range; detections are the projected diver box plus noise, with random dropouts (score 0.3) and
    an optional blackout interval (no detections). Returns error statistics and the state trace."""
    from app.systems.diver_following.servo import ServoConfig, ServoController

    rng = np.random.default_rng(seed)
    W, H = size
    f = (W / 2) / np.tan(np.radians(hfov_deg) / 2)
    ctrl = ServoController(ServoConfig.from_params(params or {}))
    yaw = pitch = 0.0
    rng_m = 3.0
    max_yaw_rate, max_pitch_rate, max_speed = np.radians(40), np.radians(25), 0.8
    errs, size_errs, states = [], [], []
    diver_w, diver_h = 0.6, 1.0
    for k in range(int(seconds * fps)):
        t = k / fps
        d_bear = np.radians(25) * np.sin(2 * np.pi * t / 20.0) + np.radians(10) * np.sin(2 * np.pi * t / 7.0)
        d_elev = np.radians(8) * np.sin(2 * np.pi * t / 15.0)
        d_speed = 0.4 + 0.2 * np.sin(2 * np.pi * t / 30.0)
        rel_b, rel_e = d_bear - yaw, d_elev - pitch
        cx = W / 2 + f * np.tan(rel_b)
        cy = H / 2 - f * np.tan(rel_e)
        bw, bh = f * diver_w / rng_m, f * diver_h / rng_m
        visible = abs(cx - W / 2) < W / 2 and abs(cy - H / 2) < H / 2
        in_blackout = blackout is not None and blackout[0] <= t < blackout[1]
        target = None
        if visible and not in_blackout:
            nx, ny = rng.normal(0, noise_px, 2)
            score = 0.3 if rng.random() < dropout else float(rng.uniform(0.6, 0.99))
            target = {"box": [cx - bw / 2 + nx, cy - bh / 2 + ny, bw, bh], "score": score, "label": "diver"}
        cmd = ctrl.step(target, W, H, t=t)
        states.append(cmd["state"])
        if visible:
            errs.append(np.hypot((cx - W / 2) / (W / 2), (cy - H / 2) / (H / 2)))
            size_errs.append(abs(np.sqrt(bw * bh / (W * H)) - ctrl.cfg.target_size) / ctrl.cfg.target_size)
        dt = 1 / fps
        yaw += cmd["yaw"] * max_yaw_rate * dt
        pitch += cmd["pitch"] * max_pitch_rate * dt
        rng_m = max(0.5, rng_m + (d_speed - cmd["surge"] * max_speed) * dt)
    errs_a = np.array(errs) if errs else np.array([np.inf])
    settle = errs_a[int(5 * fps) :] if len(errs_a) > 5 * fps else errs_a
    return {
        "mean_centre_error": round(float(settle.mean()), 4),
        "max_centre_error": round(float(settle.max()), 4),
        "mean_size_error": round(float(np.mean(size_errs[int(5 * fps) :] or [np.inf])), 4),
        "visible_fraction": round(len(errs) / max(1, len(states)), 4),
        "final_range_m": round(rng_m, 3),
        "states": {s: states.count(s) for s in set(states)},
        "trace": states,
    }


# -- 4. qualitative real-sequence overlay ----------------------------------------------------------


def real_overlay_video(folder: Path, out: Path, fps: float = 10.0, mdpm_params: dict | None = None) -> dict[str, Any]:
    import cv2

    from app.render.overlay import BoxAnnotator
    from app.systems.diver_following.ddd import ONNX_PATH, DDDetector
    from app.systems.diver_following.mdpm import MDPMTracker
    from app.systems.diver_following.servo import ServoController, pick_target
    from app.systems.diver_following.stage import MDPM_DEFAULTS, mdpm_config

    files = sorted(
        (p for p in folder.iterdir() if p.suffix.lower() in (".jpg", ".jpeg", ".png")),
        key=lambda p: (len(p.stem), p.stem),
    )
    tr = MDPMTracker(mdpm_config({**MDPM_DEFAULTS, **(mdpm_params or {})}))
    det = DDDetector() if ONNX_PATH.is_file() else None
    ctrl = ServoController()
    writer = None
    stats: dict[str, Any] = {"frames": 0, "mdpm_detections": 0, "ddd_diver_frames": 0, "states": {}}
    for k, p in enumerate(files):
        bgr = cv2.imread(str(p))
        assert bgr is not None, p  # listed by iterdir, so readable
        img = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
        o = tr.step(img, fps, k)
        boxes = det.detect(img, "single", 0.5) if det else []
        tgt = pick_target(boxes, "diver")
        cmd = ctrl.step(tgt, img.shape[1], img.shape[0], t=k / fps)
        vis = img.copy()
        if o["trajectory"]:
            for j, tp in enumerate(o["trajectory"]):
                x, y, w, h = (int(v) for v in tp["box"])
                cv2.rectangle(vis, (x, y), (x + w, y + h), (255, int(255 * j / len(o["trajectory"])), 0), 1)
        show = list(boxes)
        if o["detected"]:
            show.append({"label": "MDPM flippers", "score": o["score"], "box": o["box"]})
            stats["mdpm_detections"] += 1
        vis = BoxAnnotator().annotate(vis, show)
        stats["ddd_diver_frames"] += int(tgt is not None)
        spec = o["spectrum"] or {}
        lines = [
            f"frame {p.stem}  MDPM {'DET' if o['detected'] else '-'} amp {spec.get('peak_amplitude', 0):.0f} "
            f"@ {spec.get('peak_hz', 0):.2f} Hz (delta {spec.get('delta', 75):.0f})",
            f"servo {cmd['state']}: yaw {cmd['yaw']:+.2f} pitch {cmd['pitch']:+.2f} surge {cmd['surge']:+.2f}",
        ]
        for i, ln in enumerate(lines):
            cv2.putText(vis, ln, (8, 22 + 22 * i), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (0, 0, 0), 3, cv2.LINE_AA)
            cv2.putText(vis, ln, (8, 22 + 22 * i), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (255, 255, 255), 1, cv2.LINE_AA)
        if writer is None:
            out.parent.mkdir(parents=True, exist_ok=True)
            writer = cv2.VideoWriter(str(out), cv2.VideoWriter.fourcc(*"mp4v"), fps, (vis.shape[1], vis.shape[0]))
        writer.write(cv2.cvtColor(vis, cv2.COLOR_RGB2BGR))
        stats["frames"] += 1
        stats["states"][cmd["state"]] = stats["states"].get(cmd["state"], 0) + 1
    if writer is not None:
        writer.release()
    return {"video": str(out), **stats}


def register(bench_cli: typer.Typer) -> None:
    @bench_cli.command("follow")
    def follow(
        json_out: bool = typer.Option(False, "--json", help="print JSON"),
        cache: Path = typer.Option(Path("/tmp/seascope-follow-eval"), help="rendered-clip cache"),
        clips_per_cell: int = typer.Option(2, min=1, help="MDPM clips per table cell"),
        seconds: float = typer.Option(5.0, min=2.0, help="MDPM clip length (s)"),
        fps: float = typer.Option(10.0, help="MDPM clip frame rate"),
        size: str = typer.Option("640x480", help="MDPM clip size WxH"),
        follow_distance: float = typer.Option(2.5, help="camera-diver distance of the MDPM clips (m)"),
        mdpm_params: str = typer.Option("", help="JSON object of mdpm params"),
        ddd_test: str = typer.Option("/tmp/ddd_data/test_*.npz", help="held-out DDD shards"),
        skip: str = typer.Option("", help="comma-separated parts to skip: mdpm,ddd,servo"),
        real_video: Optional[Path] = typer.Option(None, help="write the qualitative real-sequence overlay here"),
        real: Path = typer.Option(SHARED_DIVERS, help="real frame folder for --real-video"),
        real_mdpm_params: str = typer.Option(
            '{"intensity_range": "0,70"}',
            help="MDPM params for the real video (default: the dark-fin prior "
            "R = [0, 70] grey levels, the published way of setting R)",
        ),
        write_card: bool = typer.Option(False, help="store the DDD metrics in app/models/ddd/card.json"),
    ) -> None:
        """MDPM detection table, DDD mAP/IoU/FPS, servo closed-loop error (synthetic ground truth)."""
        skip_set = {s.strip() for s in skip.split(",") if s.strip()}
        res: dict[str, Any] = {}

        def log(m: str) -> None:
            typer.echo(m, err=True)

        if "servo" not in skip_set:
            sim = simulate_follow()
            sim.pop("trace")
            res["servo_closed_loop"] = sim
        if "mdpm" not in skip_set:
            wh: Any = tuple(int(v) for v in size.lower().split("x"))
            res["mdpm"] = mdpm_table(
                cache,
                clips_per_cell,
                fps,
                seconds,
                params=json.loads(mdpm_params) if mdpm_params else None,
                progress=log,
                size=wh,
                follow_distance=follow_distance,
            )
            res["mdpm_table_markdown"] = format_mdpm_table(res["mdpm"])
        if "ddd" not in skip_set:
            res["ddd"] = ddd_eval(ddd_test)
            if write_card and "skipped" not in res["ddd"]:
                from app.systems.diver_following.ddd import META_PATH

                meta = json.loads(META_PATH.read_text()) if META_PATH.is_file() else {}
                meta.setdefault("metrics", {}).update(
                    {"heldout_synthetic": res["ddd"], "cpu": "2-core AMD EPYC (AVX2), onnxruntime 1 thread"}
                )
                META_PATH.write_text(json.dumps(meta, indent=2))
        if real_video is not None:
            res["real_overlay"] = real_overlay_video(real, real_video, mdpm_params=json.loads(real_mdpm_params or "{}"))
        if json_out:
            typer.echo(json.dumps(res, indent=2, default=str))
        else:
            if "mdpm_table_markdown" in res:
                typer.echo(res["mdpm_table_markdown"])
            typer.echo(
                json.dumps(
                    {k: v for k, v in res.items() if k not in ("mdpm", "mdpm_table_markdown")}, indent=2, default=str
                )
            )
