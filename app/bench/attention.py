"""`seascope bench attention`: saliency-guided RoI enhancement vs full-frame tiling (Islam 2021, Ch. 7
"SVAM-Net for Salient RoI Enhancement" / Ch. 1 Fig. 1.6b: FUnIE-GAN on all 256×256 patches of a
high-resolution frame vs SVAM-Net Light → salient RoIs → FUnIE-GAN on the RoIs only; "saves 45%").

Per frame size (640×480 and 1280×960, frames upscaled at run time) and frame:
- `full_ms`: FUnIE-GAN over the whole frame (the registry's overlapping 256×256 tiles);
- `roi_ms`: the `roi-enhance` pipeline (saliency = `--saliency`, default svam-net-light);
- `saved_pct` = 100·(1 − roi_ms / full_ms); `enhanced_share`: fraction of pixels sent to the enhancer;
- `roi_psnr_db`: PSNR of the RoI pixels of the roi-enhance output vs the same pixels of the
  full-frame-enhanced image (how close RoI enhancement is to enhancing everything).
Plus ms/frame of SVAM-Net vs SVAM-Net Light (registry, 640×480 frame; and bare ONNX at the
network size) and their ratio (dissertation: 49.82 vs 11.60 ms on a GTX 1080, ≈ 4.3×).
Frames: the project's own `sample_media/stills/degraded`, plus real-dev UFO-120 `hr` when present.
Timings are medians; the machine load is recorded (other work inflates them).
"""

from __future__ import annotations

import json
import statistics
import time
from typing import Any

import cv2
import numpy as np
import typer

from app.core.paths import SAMPLE_MEDIA_DIR

SIZES = ((640, 480), (1280, 960))
DISSERTATION = {
    "svam_net_ms_gtx1080": 49.82,
    "svam_net_light_ms_gtx1080": 11.60,
    "ratio": round(49.82 / 11.60, 2),
    "roi_enhancement_time_saved_pct": "45 (1080×768 on AGX Xavier: 131 vs 250 ms); up to 75",
}


def frame_sources(max_frames: int, include_real: bool = True) -> list[tuple[str, np.ndarray]]:
    from app.metrics.folders import list_images, read_rgb
    from app.metrics.saliency_eval import default_real_dev

    own = [(f"sample_media/{p.name}", read_rgb(p)) for p in list_images(SAMPLE_MEDIA_DIR / "stills" / "degraded")]
    real = (
        [(f"ufo120/hr/{p.name}", read_rgb(p)) for p in list_images(default_real_dev() / "ufo120" / "hr")]
        if include_real
        else []
    )
    if not own:
        rng = np.random.default_rng(0)
        own = [("random", rng.integers(0, 256, (480, 640, 3), dtype=np.uint8))]
    return own[:max_frames] + real[:max_frames]


def roi_psnr(a: np.ndarray, b: np.ndarray, boxes: list[list[int]]) -> float | None:
    """PSNR (dB, 8-bit RGB) over the union of `boxes` [x, y, w, h]; None without boxes."""
    m = np.zeros(a.shape[:2], bool)
    for x, y, w, h in boxes:
        m[y : y + h, x : x + w] = True
    if not m.any():
        return None
    mse = float(np.mean((a[m].astype(np.float64) - b[m].astype(np.float64)) ** 2))
    return 99.0 if mse == 0 else round(10 * np.log10(255.0**2 / mse), 2)


def _median_ms(fn, repeats: int) -> float:
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        ts.append((time.perf_counter() - t0) * 1000)
    return round(statistics.median(ts), 2)


def saliency_speed(reg, frame: np.ndarray, repeats: int) -> dict[str, Any]:
    """SVAM-Net vs Light: registry predict on `frame` and bare ONNX at the network size."""
    out: dict[str, Any] = {}
    for mid in ("svam-net", "svam-net-light"):
        if mid not in reg:
            out[mid] = {"status": "not registered"}
            continue
        m = reg.get(mid)
        m.predict(frame)
        row = {
            "status": "ok",
            "frame": [frame.shape[1], frame.shape[0]],
            "predict_ms": _median_ms(lambda m=m: m.predict(frame), repeats),
        }
        size = reg.card(mid).inputs[0].network_size
        if size:
            x = np.zeros((1, 3, size[1], size[0]), np.float32)
            row["network_size"] = list(size)
            row["network_ms"] = _median_ms(lambda m=m, x=x: m.run_tensor(x), repeats)
        out[mid] = row
    a, b = out.get("svam-net", {}), out.get("svam-net-light", {})
    if a.get("status") == "ok" and b.get("status") == "ok":
        out["ratio_predict"] = round(a["predict_ms"] / b["predict_ms"], 2)
        if "network_ms" in a and "network_ms" in b:
            out["ratio_network"] = round(a["network_ms"] / b["network_ms"], 2)
    return out


def run_bench(
    frames: int = 2,
    repeats: int = 3,
    saliency: str = "svam-net-light",
    enhancer: str = "funie-gan",
    sizes: tuple[tuple[int, int], ...] = SIZES,
    include_real: bool = True,
    registry=None,
) -> dict[str, Any]:
    """The whole bench; `registry` defaults to a fresh one (engine backend selection as in production)."""
    from app.bench.restoration import machine_load
    from app.frames import Frame
    from app.inference.registry import Registry
    from app.pipeline.registry import Pipelines

    reg = registry if registry is not None else Registry(intra_op_threads=2)
    res: dict[str, Any] = {
        "bench": "attention",
        "machine_before": machine_load(),
        "dissertation": DISSERTATION,
        "saliency": saliency,
        "enhancer": enhancer,
        "repeats": repeats,
    }
    missing = [m for m in (saliency, enhancer) if m not in reg]
    if missing:
        res["status"] = f"not registered: {', '.join(missing)}"
        return res
    enh = reg.get(enhancer)
    pipe = Pipelines(reg).build("roi-enhance", {"roi-enhance": {"saliency": saliency, "enhancer": enhancer}})
    src = frame_sources(frames, include_real)
    rows: list[dict[str, Any]] = []
    for w, h in sizes:
        for name, img in src:
            frame = cv2.resize(img, (w, h), interpolation=cv2.INTER_CUBIC)
            full = enh.predict(frame)["enhanced"]
            roi = pipe.process(Frame(frame))
            full_ms = _median_ms(lambda frame=frame: enh.predict(frame), repeats)
            roi_ms = _median_ms(lambda frame=frame: pipe.process(Frame(frame)), repeats)
            boxes = [r["box"] for r in roi.outputs["rois"]]
            rows.append(
                {
                    "frame": name,
                    "size": [w, h],
                    "full_ms": full_ms,
                    "roi_ms": roi_ms,
                    "saved_pct": round(100 * (1 - roi_ms / full_ms), 1),
                    "enhanced_share": round(float(roi.outputs["enhanced_share"]), 3),
                    "rois": len(boxes),
                    "roi_psnr_db": roi_psnr(roi.outputs["enhanced"], full, boxes),
                }
            )
    res["frames"] = rows
    summary = {}
    for w, h in sizes:
        rs = [r for r in rows if r["size"] == [w, h]]
        ps = [r["roi_psnr_db"] for r in rs if r["roi_psnr_db"] is not None]
        summary[f"{w}x{h}"] = {
            "n": len(rs),
            "full_ms": round(statistics.median(r["full_ms"] for r in rs), 1),
            "roi_ms": round(statistics.median(r["roi_ms"] for r in rs), 1),
            "saved_pct": round(statistics.median(r["saved_pct"] for r in rs), 1),
            "enhanced_share": round(statistics.median(r["enhanced_share"] for r in rs), 3),
            "roi_psnr_db": round(statistics.median(ps), 2) if ps else None,
        }
    res["summary"] = summary
    res["svam_speed"] = saliency_speed(reg, cv2.resize(src[0][1], (640, 480)), max(repeats, 3))
    res["machine_after"] = machine_load()
    res["status"] = "ok"
    return res


def register(bench_cli: typer.Typer) -> None:
    @bench_cli.command("attention")
    def attention(
        frames: int = typer.Option(2, "--frames", min=1, help="frames per source (sample_media, real-dev UFO-120 hr)"),
        repeats: int = typer.Option(3, "--repeats", min=1, help="timed runs per frame (median)"),
        saliency: str = typer.Option("svam-net-light", help="saliency model of the roi-enhance pipeline"),
        enhancer: str = typer.Option("funie-gan", help="enhancement model (full frame and RoIs)"),
        small: bool = typer.Option(False, "--small", help="only 640×480 frames (quick check)"),
    ) -> None:
        """Salient-RoI enhancement vs full-frame tiling (ms, % saved, RoI PSNR) and SVAM-Net vs Light speed."""
        res = run_bench(frames, repeats, saliency, enhancer, SIZES[:1] if small else SIZES)
        typer.echo(json.dumps(res, indent=2))
