"""Test-time augmentation settings of the SUIM segmenter and its derived cards, measured on the held-out
real SUIM validation split with the protocols of :mod:`training.validation` (which writes the cards'
``metrics.validation``): segmentation 5-/8-class scores as ``app.metrics.suim_eval.evaluate_predictor``,
saliency Fβmax as ``app.metrics.saliency_eval.score_model``, diver recall / precision as
``app.metrics.detect_eval.evaluate_model`` (IoU ≥ 0.3, score ≥ 0.5).

    python -m training.suim_tta [--seg suim-mobilenetv2] [--sal suim-mobilenetv2-saliency]
                                [--det suim-mobilenetv2-divers] [--limit N] [--time N] [--out runs/suim_tta.json]

Every setting runs through the shipped path (`OnnxModel` with a `tta` card field, `app.inference.tta`);
the network runs of one image are memoised across the settings and the three decoders (the derived
cards run the same weights file), so each view is computed once. ``--time N``: median ms per frame of
each setting on N images, one intra-op thread, no memo.

    python -m training.suim_tta --ship NAME [--out runs/suim_tta.json]

writes setting NAME of a measured results file into the three cards: the `tta` field, param
``tta: true``, ``metrics.validation`` = the numbers with TTA (the record without TTA kept under its
``no_tta`` key) and ``metrics.validation_tta_settings`` = every measured setting (segmenter card).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import statistics
import tempfile
import time
from collections import OrderedDict
from pathlib import Path

import cv2
import numpy as np

SETTINGS: dict[str, dict | None] = {
    "none": None,
    "flip": {"flip": True, "scales": [1.0]},
    "scales_0.75_1_1.25": {"flip": False, "scales": [0.75, 1.0, 1.25]},
    "flip_scales_0.75_1_1.25": {"flip": True, "scales": [0.75, 1.0, 1.25]},
    "scales_1_1.25_1.5": {"flip": False, "scales": [1.0, 1.25, 1.5]},
    "flip_scales_1_1.25_1.5": {"flip": True, "scales": [1.0, 1.25, 1.5]},
    "flip_scales_1_1.25": {"flip": True, "scales": [1.0, 1.25]},
    "flip_scales_0.75_1": {"flip": True, "scales": [0.75, 1.0]},
    "flip_scales_1_1.5": {"flip": True, "scales": [1.0, 1.5]},
}


class Memo:
    """``run_tensor`` memoised by the input's bytes (LRU): the views shared by settings run once."""

    def __init__(self, run, size: int = 64) -> None:
        self.run, self.size, self.cache, self.calls = run, size, OrderedDict(), 0

    def __call__(self, x: np.ndarray) -> list[np.ndarray]:
        key = hashlib.blake2b(np.ascontiguousarray(x).tobytes(), digest_size=16).digest()
        hit = self.cache.get(key)
        if hit is None:
            self.calls += 1
            hit = [np.array(o, copy=True) for o in self.run(x)]
            self.cache[key] = hit
            if len(self.cache) > self.size:
                self.cache.popitem(last=False)
        else:
            self.cache.move_to_end(key)
        return hit


def with_tta(model, setting: dict | None):
    """The model's card with this setting (None = TTA off) — set on the model object itself."""
    from app.inference.card import TtaSpec

    card = model.card
    params = dict(card.params)
    if setting is None:
        params.pop("tta", None)
        model.card = card.model_copy(update={"tta": None, "params": params})
    else:
        params["tta"] = True
        model.card = card.model_copy(update={"tta": TtaSpec(**setting), "params": params})
    return model


def _rounded(v):
    if isinstance(v, float):
        return round(v, 4)
    if isinstance(v, dict):
        return {k: _rounded(x) for k, x in v.items()}
    return v


def ship(result: dict, names: str, seg: str, sal: str, det: str) -> list[Path]:
    """Write measured settings of a results file (see the module docstring) into the three cards:
    ``names`` is one setting for all, or ``segment:NAME,saliency:NAME,detect:NAME``."""
    from app.inference.card import TtaSpec
    from app.inference.tta import runs_per_frame
    from training.validation import SPLIT, card_file

    rows, ms = result["rows"], result.get("ms_per_frame", {})
    chosen = dict(part.split(":", 1) for part in names.split(",")) if ":" in names else {}
    base = rows["none"]
    out = []
    for mid, make in ((seg, "segment"), (sal, "saliency"), (det, "detect")):
        name = chosen.get(make, names)
        setting = result["settings"][name]
        if setting is None:
            raise SystemExit("--ship needs a TTA setting, not 'none'")
        row = rows[name]
        spec = TtaSpec(**setting).model_dump()
        how = {
            **spec,
            "runs_per_frame": runs_per_frame(spec["flip"], spec["scales"], (320, 240)),
            "ms_per_frame": ms.get(name),
            "ms_per_frame_no_tta": ms.get("none"),
            "timing": result.get("timing_note", ""),
            "chosen": f"setting {name}: the best for this card's metric (cheapest on a tie) of "
            f"{len(rows) - 1} settings measured on this split (training.suim_tta); "
            f"live per-frame runs use tta=false",
        }
        p = card_file(mid)
        card = json.loads(p.read_text(encoding="utf-8"))
        old = card.setdefault("metrics", {}).get("validation", {})
        no_tta = old.get("no_tta") or {k: v for k, v in old.items() if k not in ("split", "reproduce")}
        if make == "segment":
            new = {
                "metric": "5-class mean F",
                "score": round(row["mean_f5"], 4),
                **{
                    k: row[k]
                    for k in (
                        "mean_f5",
                        "miou5",
                        "mean_f8",
                        "miou8",
                        "pixel_accuracy8",
                        "per_class_f5",
                        "per_class_iou5",
                    )
                },
            }
            card["metrics"]["validation_tta_settings"] = {
                "split": SPLIT,
                "n": result["n"],
                "note": "every setting through the shipped path (OnnxModel + app.inference.tta), same protocols as "
                "training.validation; ms: seascope predict of one frame (classes=5), median",
                **{
                    n: {
                        **({"tta": result["settings"][n]} if result["settings"][n] else {}),
                        **_rounded(
                            {
                                k: r[k]
                                for k in (
                                    "mean_f5",
                                    "miou5",
                                    "mean_f8",
                                    "miou8",
                                    "saliency_fbeta_max",
                                    "diver_recall",
                                    "diver_precision",
                                )
                            }
                        ),
                        "ms_per_frame": ms.get(n),
                    }
                    for n, r in rows.items()
                },
            }
        elif make == "saliency":
            new = {
                "metric": "Fβmax (β²=0.3)",
                "score": round(row["saliency_fbeta_max"], 4),
                "s_measure": row["saliency_s_measure"],
                "mae": row["saliency_mae"],
                "target": "HD ∪ RO ∪ FV ∪ WR",
            }
        else:
            new = {
                "metric": "diver F1 (IoU ≥ 0.3, score ≥ 0.5)",
                "score": round(row["diver_f1"], 4),
                "diver_recall": round(row["diver_recall"], 4),
                "diver_precision": round(row["diver_precision"], 4),
                "per_label": row["per_label"],
            }
        card["metrics"]["validation"] = {
            "split": SPLIT,
            "n": result["n"],
            **new,
            "tta": how,
            "reproduce": f"python -m training.validation {make} {mid}",
            "no_tta": {
                **no_tta,
                "remeasured": _rounded(
                    {
                        "segment": {"mean_f5": base["mean_f5"], "miou5": base["miou5"]},
                        "saliency": {"fbeta_max": base["saliency_fbeta_max"]},
                        "detect": {"diver_recall": base["diver_recall"], "diver_precision": base["diver_precision"]},
                    }[make]
                ),
                "reproduce": "python -m training.suim_tta --settings none",
            },
        }
        card["tta"] = spec
        card.setdefault("params", {})["tta"] = True
        p.write_text(json.dumps(card, indent=2, ensure_ascii=False) + "\n", encoding="utf-8")
        out.append(p)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seg", default="suim-mobilenetv2")
    ap.add_argument("--sal", default="suim-mobilenetv2-saliency")
    ap.add_argument("--det", default="suim-mobilenetv2-divers")
    ap.add_argument("--settings", default=",".join(SETTINGS))
    ap.add_argument("--limit", type=int, default=0, help="first N validation images only (0 = all)")
    ap.add_argument("--time", type=int, default=0, help="time each setting on N images (0 = no timing)")
    ap.add_argument("--out", type=Path, default=Path("runs/suim_tta.json"))
    ap.add_argument("--no-eval", action="store_true", help="only time (--time); merge into an existing --out")
    ap.add_argument("--cpu", default="2-core AMD EPYC (AVX2), loaded by a training", help="CPU named with the timing")
    ap.add_argument("--ship", default="", help="write this measured setting of --out into the cards")
    a = ap.parse_args(argv)
    if a.ship:
        for p in ship(json.loads(a.out.read_text()), a.ship, a.seg, a.sal, a.det):
            print(p)
        return 0

    from app.cli import _registry
    from app.metrics.detect_eval import evaluate_detections, pair_gt
    from app.metrics.folders import read_gray, read_rgb
    from app.metrics.saliency import evaluate_saliency_maps
    from app.metrics.saliency_eval import saliency_map
    from app.metrics.segmentation import rgb_to_suim
    from app.metrics.suim_eval import pair_folder, score_label_maps
    from training.suim_real import link_split, write_targets

    names = [s for s in a.settings.split(",") if s]
    reg = _registry()
    seg, sal, det = reg.get(a.seg), reg.get(a.sal), reg.get(a.det)
    memo = Memo(seg.run_tensor)
    for m in (seg, sal, det):
        m.run_tensor = memo  # same weights file: one memo of network runs for all three decoders
    import app.inference.tta as tta_mod

    plain_augmented = tta_mod.augmented
    views: OrderedDict = OrderedDict()

    def memo_augmented(net, x, flip=False, scales=(1.0,)):  # the four decoders share one TTA mean per setting
        key = (hashlib.blake2b(np.ascontiguousarray(x).tobytes(), digest_size=16).digest(), flip, tuple(scales))
        if key not in views:
            views[key] = plain_augmented(net, x, flip, scales)
            if len(views) > 16:
                views.popitem(last=False)
        return views[key]

    tta_mod.augmented = memo_augmented  # OnnxModel imports it at call time
    result: dict = {"settings": {n: SETTINGS[n] for n in names}, "models": [a.seg, a.sal, a.det]}
    with tempfile.TemporaryDirectory(prefix="suim-tta-") as tmp:
        folder = Path(tmp)
        link_split("val", folder)
        write_targets("val", folder)
        pairs = pair_folder(folder / "images", folder / "masks")
        boxes = {s: g for s, _, g in pair_gt(folder / "images", folder / "boxes")}
        if a.limit:
            pairs = pairs[: a.limit]
        if a.no_eval:
            result = {**json.loads(a.out.read_text()), **{"models": result["models"]}} if a.out.is_file() else result
            names_eval: list[str] = []
        else:
            names_eval = names
        preds: dict = {n: {5: [], 8: [], "sal": [], "det": []} for n in names_eval}
        gts, sal_gts, box_gts = [], [], []
        t0 = time.perf_counter()
        for i, (stem, ip, mp) in enumerate(pairs if names_eval else []):
            img = read_rgb(ip)
            gt = rgb_to_suim(read_rgb(mp))
            gts.append(gt)
            sg = read_gray(folder / "saliency" / f"{stem}.png") >= 128
            sal_gts.append(sg)
            box_gts.append(boxes[stem])
            for n in names_eval:
                for m in (seg, sal, det):
                    with_tta(m, SETTINGS[n])
                for classes in (5, 8):
                    mask = np.asarray(seg.predict(img, classes=classes)["mask"])
                    if mask.shape[:2] != gt.shape:
                        mask = cv2.resize(mask, (gt.shape[1], gt.shape[0]), interpolation=cv2.INTER_NEAREST)
                    preds[n][classes].append(rgb_to_suim(mask))
                preds[n]["sal"].append(saliency_map(sal.predict(img), (sg.shape[1], sg.shape[0])))
                preds[n]["det"].append(list(det.predict(img)["boxes"]))
            if i % 10 == 0:
                print(
                    f"{i + 1}/{len(pairs)} images, {memo.calls} network runs, {time.perf_counter() - t0:.0f} s",
                    flush=True,
                )
        rows = {}
        for n in names_eval:
            r5, r8 = score_label_maps(preds[n][5], gts, 5), score_label_maps(preds[n][8], gts, 8)
            rs = evaluate_saliency_maps(preds[n]["sal"], sal_gts)
            rd = evaluate_detections(preds[n]["det"], box_gts, a.det, [s for s, _, _ in pairs], 0.3, 0.5)
            d = next((s for s in rd.labels if s.label == "diver"), None)
            rec, prec = (d.recall or 0.0, d.precision or 0.0) if d else (0.0, 0.0)
            rows[n] = {
                "mean_f5": r5["mean_f"],
                "miou5": r5["miou"],
                "mean_f8": r8["mean_f"],
                "miou8": r8["miou"],
                "pixel_accuracy8": r8["pixel_accuracy"],
                "per_class_f5": {c.code: c.f_score for c in r5["per_class"]},
                "per_class_iou5": {c.code: c.iou for c in r5["per_class"]},
                "saliency_fbeta_max": rs["fbeta_max"],
                "saliency_s_measure": rs["s_measure"],
                "saliency_mae": rs["mae"],
                "diver_recall": rec,
                "diver_precision": prec,
                "diver_f1": 2 * rec * prec / (rec + prec) if rec + prec else 0.0,
                "per_label": {
                    s.label: {"recall": s.recall, "precision": s.precision, "ap": s.ap, "n_gt": s.n_gt}
                    for s in rd.labels
                },
            }
            print(
                f"{n:26s} F5 {r5['mean_f']:.4f} mIoU5 {r5['miou']:.4f} F8 {r8['mean_f']:.4f} "
                f"mIoU8 {r8['miou']:.4f} | sal Fβmax {rs['fbeta_max']:.4f} | diver R {rec:.4f} P {prec:.4f}",
                flush=True,
            )
        if names_eval:
            result.update(n=len(pairs), rows=rows)
        if a.time:
            tta_mod.augmented = plain_augmented
            for m in (seg, sal, det):
                vars(m).pop("run_tensor", None)  # the real runner again, no memo
            ts: dict[str, list[float]] = {n: [] for n in names}
            imgs = [read_rgb(ip) for _, ip, _ in pairs[: a.time]]
            seg.predict(imgs[0], classes=5)  # warm
            for img in imgs:  # settings interleaved per image: a changing load hits all of them alike
                for n in names:
                    with_tta(seg, SETTINGS[n])
                    t = time.perf_counter()
                    seg.predict(img, classes=5)
                    ts[n].append((time.perf_counter() - t) * 1000)
            timing = {n: round(statistics.median(v), 1) for n, v in ts.items()}
            for n in names:
                print(f"{n:26s} {timing[n]:.1f} ms/frame", flush=True)
            result["ms_per_frame"] = timing
            result["threads"] = seg.intra_op_threads
            result["timing_note"] = (
                f"median of {len(imgs)} validation frames, {seg.intra_op_threads} intra-op thread(s), {a.cpu}"
            )
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text(json.dumps(result, indent=2))
    print(a.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
