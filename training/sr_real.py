"""Real high-resolution frames for the SR models (Islam 2021, Ch. 8 §USR-248 / SRDRM): SUIM images
and EUVP references from ``../shared/data/train``, with the by-name hold-out of
:func:`training.suim_real.held_out` (``md5(stem) % 10 == 0`` → validation), so the SR validation
images are the same ones the perception and enhancement cards hold out.

LR is made on the fly by :func:`training.data.make_lr` — the USR-248 recipe measured in
``training/README.md`` (light Gaussian, PIL bicubic ↓, JPEG q 60–92 with p 0.85). Validation LR is
deterministic: no blur, PIL bicubic ↓, JPEG q 75 (USR-248's own quality). Files are read at run
time; nothing is copied into the project.

Mix (``--data sr-real``): SUIM training frames (480 px wide, 1,343) carry weight 1 each, EUVP
references (256², 1,071) 0.5 each (smaller, and from one camera family), and the real-dev SR mix
(UFO-120 hr, EUVP-dev references, USOD, diver sequence; never USR-248, the evaluation set) 1 each.
"""

from __future__ import annotations

import numpy as np

from .suim_real import SUIM_DIR, held_out

SUIM_WEIGHT = 1.0
EUVP_WEIGHT = 0.5
VAL_JPEG_Q = 75


def hr_paths(split: str, suim_dir=None, euvp_dir=None) -> list:
    """HR image paths of one split (``train`` | ``val``): SUIM images then EUVP references, sorted."""
    from pathlib import Path

    from .euvp_real import EUVP_DIR

    if split not in ("train", "val"):
        raise ValueError("split must be train or val")
    out = []
    for folder in (Path(suim_dir or SUIM_DIR) / "images", Path(euvp_dir or EUVP_DIR) / "reference"):
        if folder.is_dir():
            out += [
                p
                for p in sorted(folder.iterdir())
                if p.suffix.lower() in (".jpg", ".jpeg", ".png") and (split == "val") == held_out(p.stem)
            ]
    return out


def validation_triples(
    scale: int, limit: int = 0, suim_dir=None, euvp_dir=None
) -> list[tuple[str, np.ndarray, np.ndarray, None]]:
    """(name, LR, HR, None) of the held-out frames: HR cropped to a multiple of `scale`, LR = PIL
    bicubic ↓ + JPEG q 75 (no blur), the USR-248 recipe without randomness."""
    from .data import jpeg, read_rgb, resize

    out = []
    for p in hr_paths("val", suim_dir, euvp_dir)[: limit or None]:
        hr = read_rgb(p)
        h, w = (hr.shape[0] // scale) * scale, (hr.shape[1] // scale) * scale
        hr = np.ascontiguousarray(hr[:h, :w])
        lr = jpeg(resize(hr, (w // scale, h // scale)), VAL_JPEG_Q)
        out.append((p.parent.parent.name + ":" + p.name, lr, hr, None))
    return out


def training_items_sr(real_dev_items: list, suim_dir=None, euvp_dir=None) -> tuple[list, dict]:
    """The ``--data sr-real`` items (see the module docstring): SUIM + EUVP-reference training frames
    plus `real_dev_items` (the existing real-dev SR mix, already built by the caller)."""
    from .data import Item, read_rgb
    from .euvp_real import EUVP_DIR

    paths = hr_paths("train", suim_dir, euvp_dir)
    if not paths:
        raise FileNotFoundError(
            f"no SUIM images under {suim_dir or SUIM_DIR}/images nor EUVP references under "
            f"{euvp_dir or EUVP_DIR}/reference: the real training data is missing"
        )
    items = []
    n_suim = n_euvp = 0
    for p in paths:
        euvp = p.parent.name == "reference"  # SUIM frames sit in images/, EUVP references in reference/
        items.append(Item(read_rgb(p), None, None, EUVP_WEIGHT if euvp else SUIM_WEIGHT, f"sr-real:{p.name}"))
        n_euvp += euvp
        n_suim += not euvp
    items += [Item(i.target, None, None, 1.0, i.name) for i in real_dev_items]
    n_val = len(hr_paths("val", suim_dir, euvp_dir))
    desc = {
        "data": "sr-real",
        "real": (
            f"SUIM training images ({n_suim}, weight {SUIM_WEIGHT}) + EUVP underwater_dark references "
            f"({n_euvp}, weight {EUVP_WEIGHT}) from ../shared/data/train, {n_val} frames held out by "
            f"md5(stem) % 10 == 0; + the real-dev SR mix ({len(real_dev_items)}: UFO-120 hr, EUVP "
            "references, USOD-mixed, diver sequence; never USR-248). LR = 7×7 Gaussian (σ 0–0.6), PIL "
            "bicubic ↓, JPEG q 60–92 with p 0.85"
        ),
        "licence": "SUIM and EUVP (Islam et al. 2020) research dataset terms",
        "n_items": len(items),
    }
    return items, desc


def write_validation_folder(scale: int, dest) -> tuple:
    """The held-out triples as files for :func:`training.evaluate.evaluate_model`: ``dest/lr_{s}x`` and
    ``dest/hr`` (PNG, so the validation LR is not compressed twice). Returns (lr_dir, hr_dir).
    `dest` should live under the ignored ``runs/``: these are crops of the shared data."""
    from pathlib import Path

    from PIL import Image

    dest = Path(dest)
    lr_dir, hr_dir = dest / f"lr_{scale}x", dest / "hr"
    lr_dir.mkdir(parents=True, exist_ok=True)
    hr_dir.mkdir(parents=True, exist_ok=True)
    for name, lr, hr, _ in validation_triples(scale):
        stem = name.replace(":", "_").rsplit(".", 1)[0] + ".png"
        Image.fromarray(lr).save(lr_dir / stem)
        if not (hr_dir / stem).exists():
            Image.fromarray(hr).save(hr_dir / stem)
    return lr_dir, hr_dir


def check_run(model_id: str, run, limit_val: int = 0) -> dict:
    """A finished run's ``final.pt`` (torch, before any export) against bicubic on the held-out frames and
    on real-dev USR-248 (the acceptance set), with the same paired-quality protocol as the cards."""
    from pathlib import Path

    import torch

    from .cli import _validate, validation_set
    from .zoo import build, spec

    sp = spec(model_id)
    ck = torch.load(Path(run) / "final.pt", map_location="cpu", weights_only=False)
    cfg = ck["config"]
    net = build(model_id, cfg["width"], cfg["residual"])
    net.load_state_dict(ck["model"])
    torch.set_num_threads(2)
    out = {"model": model_id, "run": str(run), "step": ck.get("step")}
    out["held_out"] = _validate(net, sp.family, sp.scale, validation_triples(sp.scale, limit_val), False)
    out["usr248"] = _validate(net, sp.family, sp.scale, validation_set(sp.family, sp.scale, limit=100), False)
    for k in ("held_out", "usr248"):
        out[k]["gain_db"] = round(out[k]["psnr"] - out[k]["baseline_psnr"], 3)
    return out


def card_validation(model_id: str, work=None) -> dict:
    """The shipped model (through the registry, as served) against bicubic on the held-out frames,
    written into the card as ``metrics.validation`` (no ``score`` key: SR models are not ranked by
    ``Registry.best``)."""
    from pathlib import Path

    from .evaluate import evaluate_model
    from .export import update_card
    from .zoo import spec

    scale = spec(model_id).scale
    lr_dir, hr_dir = write_validation_folder(scale, Path(work or "runs/.cache/sr-val"))
    res = evaluate_model(model_id, lr_dir, hr_dir)
    keep = ("n", "psnr", "ssim", "bicubic_psnr", "bicubic_ssim")
    val = {
        "split": f"held-out SUIM images + EUVP references of ../shared/data/train (md5(stem) % 10 == 0, "
        f"{res['n']} frames), LR = PIL bicubic ↓{scale} + JPEG q {VAL_JPEG_Q}",
        **{k: res[k] for k in keep if k in res},
    }
    val["gain_db"] = round(val["psnr"] - val["bicubic_psnr"], 3)
    update_card(model_id, metrics={"validation": val})
    return val


if __name__ == "__main__":  # python -m training.sr_real check MODEL RUN_DIR | card MODEL
    import json
    import sys

    if sys.argv[1] == "check":
        print(
            json.dumps(
                check_run(sys.argv[2], sys.argv[3], int(sys.argv[4]) if len(sys.argv) > 4 else 64),
                indent=2,
                default=float,
            )
        )
    elif sys.argv[1] == "card":
        print(json.dumps(card_validation(sys.argv[2]), indent=2, default=float))
    else:
        raise SystemExit("usage: python -m training.sr_real check MODEL RUN_DIR | card MODEL")
