"""The project's own demo footage, rendered by the data engine (deterministic for a seed).

``render_rov_sample(path)`` writes the dashboard's default clip ``rov_sample.mp4`` (12 s, 640x480,
15 FPS): an ROV following a diver over a reef as its pilot sees it -- the embree world with its
procedural textures, seen through the revised image-formation model of ``synth.water`` (Jerlov II
coastal water: range-dependent attenuation and backscatter, forward scatter, the ROV's lamps),
with drifting 3-D marine snow (``synth.video.Snow``), vignetting and sensor noise (``PILOT_WATER``).

``render_sample_media(out_dir, seed=0)`` writes::

    reef_dive.mp4          ~15 s, 640x480, 15 FPS ROV clip following a diver over a reef
                           (fish schools, sea-grass, fins kicking at 1.5 Hz, drifting snow)
    reef_dive.json         per-frame ground truth: boxes, OpenPose-18 key-points, camera K/pose,
                           water parameters, kick frequency
    stereo/left.mp4, stereo/right.mp4, stereo/manifest.json
                           5 s 320x240 stereo clip, baseline 0.2 m
    multiview/             2 multi-robot samples (leader stereo + 2 followers), 'full' layout

Usage: ``python -m synth.sample_media --out sample_media``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from synth.video import SequenceConfig, render_sequence

__all__ = ["render_sample_media", "render_clip", "render_rov_sample", "PILOT_WATER", "PILOT_SEED", "PILOT_AIM_OFFSET"]

#: the pilot's water (``synth.water.WaterParams``): coastal Jerlov II, strong veiling light and
#: forward scatter, ROV lamps on, dense marine snow (5.0 -> 3,000 particles around the camera)
PILOT_WATER = {
    "jerlov": "II",
    "surface_z": 14.0,
    "attenuation_scale": 1.4,
    "veil": 1.0,
    "forward_scatter": 0.6,
    "snow": 5.0,
    "spot_power": 1.5,
    "spot_cone_deg": 35.0,
    "vignetting": 0.4,
    "exposure": 0.40,
    "low_light": 0.0,
    "noise": 0.006,
    "jpeg_quality": 0,
    "caustics": 0.25,
}
#: world seed of the pilot clip for ``seed=0`` (a diver over sand, coral and rocks, kept in view)
PILOT_SEED = 2
#: the ROV aims 1 m beside the diver: the diver crosses the player's split line (x ≈ 0.4-0.5 of the
#: width) instead of sitting in its processed half only
PILOT_AIM_OFFSET = -1.0


def render_rov_sample(
    path: str | Path,
    seconds: float = 12.0,
    seed: int = 0,
    size=(640, 480),
    fps: float = 15.0,
    crf: int = 25,
    progress=None,
) -> Path:
    """Render the dashboard's default clip (the pilot's view, see the module docstring) to ``path``
    as H.264 with a key frame every second (the player seeks). Deterministic for ``seed``."""
    from app.media.writer import VideoWriter

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    cfg = SequenceConfig(
        seconds=seconds,
        fps=fps,
        size=size,
        seed=PILOT_SEED + seed,
        water=PILOT_WATER,
        kick_hz=1.5,
        aim_offset=PILOT_AIM_OFFSET,
    )
    with VideoWriter(path, fps, size=tuple(size), crf=crf, preset="medium", gop_seconds=1.0) as w:
        for _t, s in render_sequence(cfg):
            w.write(s.degraded)  # type: ignore[union-attr]  # mono config: every sample is a `Sample`
            if progress:
                progress()
    return path


def render_clip(path: Path, cfg: SequenceConfig, crf: int = 26, progress=None) -> dict:
    """Render a sequence to ``path`` (+ ``path.json`` ground truth); stereo writes two files."""
    from app.media.writer import VideoWriter

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    frames = []
    stereo = bool(cfg.stereo_baseline)
    paths = [path.parent / "left.mp4", path.parent / "right.mp4"] if stereo else [path]
    writers = [VideoWriter(p, cfg.fps, crf=crf, preset="slow") for p in paths]
    try:
        for t, s in render_sequence(cfg):
            views = [s.left, s.right] if stereo else [s]
            for w, v in zip(writers, views):
                w.write(v.degraded)
            e = {"t": round(t, 4)}
            for name, v in zip(("left", "right") if stereo else ("cam",), views):
                m = v.manifest()
                e[name] = {
                    k: m[k]
                    for k in (
                        "camera",
                        "boxes",
                        "box_classes",
                        "box_instances",
                        "keypoints",
                        "keypoints_visible",
                        "diver_instances",
                    )
                }
            if stereo:
                e["T_left_right"] = s.T_left_right.tolist()
            frames.append(e)
            if progress:
                progress()
    finally:
        for w in writers:
            w.close()
    first = s.left if stereo else s
    gt = {
        "config": cfg.to_dict(),
        "water": first.water.to_dict(),
        "optics": first.meta["optics"],
        "kick_hz": first.meta.get("kick_hz"),
        "keypoint_order": "OpenPose-18",
        "frames": frames,
    }
    gt_path = (path.parent / "manifest.json") if stereo else path.with_suffix(".json")
    gt_path.write_text(json.dumps(gt))
    return {"videos": [str(p) for p in paths], "ground_truth": str(gt_path)}


def render_sample_media(
    out_dir: str | Path = "sample_media",
    seed: int = 0,
    seconds: float = 15.0,
    size=(640, 480),
    fps: float = 15.0,
    stereo_seconds: float = 5.0,
    multiview: int = 2,
    progress=None,
) -> dict:
    """Render the main clip, the stereo clip and the multi-view set into ``out_dir``."""
    from synth.samples import SampleGenerator
    from synth.writers import DatasetWriter

    out = Path(out_dir)
    main_cfg = SequenceConfig(
        seconds=seconds,
        fps=fps,
        size=size,
        seed=seed,
        water={
            "jerlov": "IB",
            "surface_z": 9.0,
            "jpeg_quality": 0,
            "spot_power": 0.0,
            "low_light": 0.0,
            "snow": 0.45,
            "noise": 0.004,
            "exposure": 0.42,
        },
        kick_hz=1.5,
    )
    res = {"clip": render_clip(out / "reef_dive.mp4", main_cfg, progress=progress)}
    st_cfg = SequenceConfig(
        seconds=stereo_seconds,
        fps=fps,
        size=(320, 240),
        seed=seed + 1,
        water={"jerlov": "II", "jpeg_quality": 0, "low_light": 0.0},
        stereo_baseline=0.2,
    )
    res["stereo"] = render_clip(out / "stereo" / "left.mp4", st_cfg, progress=progress)
    gen = SampleGenerator("multiview", (320, 240), seed=seed, water={"jpeg_quality": 0, "low_light": 0.0})
    with DatasetWriter(out / "multiview", "full", {"mode": "multiview", "seed": seed, "size": [320, 240]}) as w:
        for i in range(multiview):
            w.add(gen.sample(i), f"scene_{i:02d}")
    res["multiview"] = str(out / "multiview")
    return res


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="sample_media")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--seconds", type=float, default=15.0)
    a = ap.parse_args()
    print(json.dumps(render_sample_media(a.out, a.seed, a.seconds), indent=2))


if __name__ == "__main__":
    main()
