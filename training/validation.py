"""Measure shipped perception models on the held-out real SUIM validation split and write the result
into each card's ``metrics.validation`` — the number the task pipelines (`suim`, `saliency`,
`divers`; :mod:`app.pipeline.best`) choose by.

    python -m training.validation segment suim-net-rsb suim-mobilenetv2
    python -m training.validation saliency svam-net svam-net-light
    python -m training.validation detect ddd

Scores (higher is better): segmentation = 5-class mean F (HD, WR, RO, RI, FV; the dissertation's
SUIM-Net metric), saliency = Fβmax (β² = 0.3), detection = diver F1 at IoU ≥ 0.3, score ≥ 0.5. The
split is :func:`training.suim_real.is_validation` (≈ 10 % of ../shared/data/train/suim, never trained on).
"""

from __future__ import annotations

import json
import sys
import tempfile
from pathlib import Path

MODELS_DIR = Path(__file__).resolve().parents[1] / "app" / "models"
SPLIT = "real SUIM validation split (md5(stem) % 10 == 0 of ../shared/data/train/suim; never trained on)"


def card_file(model_id: str, models_dir: Path = MODELS_DIR) -> Path:
    """The JSON file that holds a shipped model's card metadata."""
    folder = models_dir / model_id
    for name in ("card.json", "suim.json", "ddd.json"):
        if (folder / name).is_file():
            return folder / name
    raise FileNotFoundError(f"no card file for {model_id!r} under {folder}")


def write_validation(model_id: str, validation: dict, models_dir: Path = MODELS_DIR) -> Path:
    """Set ``metrics.validation`` of one card file (atomically). A card that runs another model's
    weights (``weights_from``) also takes that model's current ``weights`` record (sha256, bytes), so the
    score and the file it was measured with stay together. A card with ``tta`` is measured with it (its
    default); the ``tta`` / ``no_tta`` keys that ``training.suim_tta --ship`` wrote are kept."""
    p = card_file(model_id, models_dir)
    meta = json.loads(p.read_text(encoding="utf-8"))
    old = meta.setdefault("metrics", {}).get("validation") or {}
    if meta.get("tta"):  # measured with the card's test-time augmentation: keep its record and the one without
        validation = {**validation, **{k: old[k] for k in ("tta", "no_tta") if k in old}}
    meta["metrics"]["validation"] = validation
    if meta.get("weights_from"):
        base = json.loads(card_file(meta["weights_from"], models_dir).read_text(encoding="utf-8"))["weights"]
        meta["weights"] = {**base, "file": f"../{meta['weights_from']}/{base['file']}"}
    tmp = p.with_suffix(".tmp")
    tmp.write_text(json.dumps(meta, indent=2, ensure_ascii=False) + "\n", encoding="utf-8")
    tmp.replace(p)
    return p


def measure(task: str, model_ids: list[str], folder: Path) -> dict[str, dict]:
    """Validation records of ``model_ids`` measured on the split linked under ``folder``."""
    from app.cli import _registry
    from training.suim_real import link_split, write_targets

    link_split("val", folder)
    write_targets("val", folder)
    reg = _registry()
    out: dict[str, dict] = {}
    if task == "segment":
        from app.metrics.suim_eval import evaluate_models

        r5 = evaluate_models(reg, model_ids, folder / "images", folder / "masks", 5)
        r8 = evaluate_models(reg, model_ids, folder / "images", folder / "masks", 8)
        for a, b in zip(r5, r8):
            out[a.model] = {
                "split": SPLIT,
                "n": a.n,
                "metric": "5-class mean F",
                "score": round(a.mean_f or 0.0, 4),
                "mean_f5": a.mean_f,
                "miou5": a.miou,
                "mean_f8": b.mean_f,
                "miou8": b.miou,
                "pixel_accuracy8": b.pixel_accuracy,
                "per_class_f5": {c.code: c.f_score for c in a.per_class},
                "per_class_iou5": {c.code: c.iou for c in a.per_class},
                "reproduce": f"python -m training.validation segment {a.model}",
            }
    elif task == "saliency":
        from app.metrics.saliency_eval import evaluate_models

        rep = evaluate_models(reg, model_ids, folder / "images", folder / "saliency", 128)
        for m in rep.models:
            if m.status == "ok":
                out[m.model] = {
                    "split": SPLIT,
                    "n": len(rep.names),
                    "metric": "Fβmax (β²=0.3)",
                    "score": round(float(m.fbeta_max), 4),
                    "s_measure": m.s_measure,
                    "mae": m.mae,
                    "target": "HD ∪ RO ∪ FV ∪ WR",
                    "reproduce": f"python -m training.validation saliency {m.model}",
                }
    elif task == "detect":
        from app.metrics.detect_eval import evaluate_model, pair_gt

        pairs = pair_gt(folder / "images", folder / "boxes")
        for mid in model_ids:
            m = reg.get(mid)
            r = evaluate_model(lambda img, m=m: m.predict(img)["boxes"], pairs, mid, 0.3, 0.5)
            d = next((s for s in r.labels if s.label == "diver"), None)
            rec, prec = (d.recall or 0.0, d.precision or 0.0) if d else (0.0, 0.0)
            f1 = 2 * rec * prec / (rec + prec) if rec + prec > 0 else 0.0
            out[mid] = {
                "split": SPLIT,
                "n": r.n,
                "metric": "diver F1 (IoU ≥ 0.3, score ≥ 0.5)",
                "score": round(f1, 4),
                "diver_recall": round(rec, 4),
                "diver_precision": round(prec, 4),
                "per_label": {
                    s.label: {"recall": s.recall, "precision": s.precision, "ap": s.ap, "n_gt": s.n_gt}
                    for s in r.labels
                },
                "reproduce": f"python -m training.validation detect {mid}",
            }
    else:
        raise ValueError("task must be segment, saliency or detect")
    return out


def main(argv: list[str]) -> int:
    if len(argv) < 2:
        print(__doc__)
        return 2
    task, ids = argv[0], argv[1:]
    with tempfile.TemporaryDirectory(prefix="suim-val-") as tmp:
        res = measure(task, ids, Path(tmp))
    for mid, rec in res.items():
        write_validation(mid, rec)
        print(f"{mid}: {rec['metric']} {rec['score']}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
