"""Training data: paired (clean J, degraded I) patches, LR/HR(+saliency mask) patches.

Sources (the split is fixed per model so that nothing is evaluated on what it trained on):

* **synthetic** — ``synth.sample_clip`` renders (clean and degraded frames of the same scene and
  seed; the object mask — fish and diver — is recovered from the renderer's per-pixel range map
  and serves as the saliency label), plus our own on-the-fly random underwater degradation of
  clean images (:func:`random_degrade`: per-channel attenuation e^{-βz} with red fastest, veiling
  light, forward-scatter blur, noise, JPEG), randomised per sample, and its shallow-range forms
  (:func:`mild_degrade`: the contrast loss and veil measured on real pairs; :func:`revised_degrade`:
  backscatter on its own coefficient, green/blue hue shift, auto-exposure; ``--shallow`` picks);
* **real-dev** (``../shared/data/real-dev``, read at run time, never copied into the project):

  ============  ==========================================  =========================
  model         trains on                                   evaluated on
  ============  ==========================================  =========================
  funie-gan     UFO-120 lrd→hr pairs (hr ↓ to lrd size),     EUVP pairs
                USR-248 hr + UFO-120 hr shallow-degraded,
                synthetic
  deep-sesr     EUVP pairs (LR = ↓ distorted, HR = ref),     UFO-120 (lrd→hr, mask)
                USR-248 hr + EUVP ref shallow-degraded,
                synthetic
  srdrm         UFO-120 hr + EUVP reference (LR = 7×7        USR-248
                Gaussian blur + bicubic ↓), synthetic clean
  ============  ==========================================  =========================

``data`` values: ``synth`` (synthetic only), ``mix`` (the real-dev split above + synthetic), or
a folder: ``DIR/distorted`` + ``DIR/reference`` (paired), ``DIR/hr`` [+ ``DIR/lrd``, ``DIR/mask``],
or a flat folder of clean images (degraded on the fly); folder data is mixed with synthetic.
"""

from __future__ import annotations

import io
import os
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from PIL import Image

REPO = Path(__file__).resolve().parents[1]
REAL_DEV = Path(os.environ.get("SEASCOPE_REAL_DEV", REPO.parent / "shared" / "data" / "real-dev"))
IMAGE_EXT = (".jpg", ".jpeg", ".png", ".bmp")


def list_images(folder: str | Path) -> list[Path]:
    folder = Path(folder)
    if not folder.is_dir():
        return []
    return sorted(p for p in folder.iterdir() if p.suffix.lower() in IMAGE_EXT)


def read_rgb(path: str | Path) -> np.ndarray:
    img = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if img is None:
        raise FileNotFoundError(path)
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)


def read_mask(path: str | Path, size: tuple[int, int] | None = None) -> np.ndarray:
    m = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    if size is not None:
        m = cv2.resize(m, size, interpolation=cv2.INTER_LINEAR)
    return (m >= 128).astype(np.uint8) * 255


def resize(img: np.ndarray, size: tuple[int, int], bicubic: bool = True) -> np.ndarray:
    """PIL resize to (w, h): antialiased bicubic (what the authors' Pillow ≥ 7 scripts did)."""
    return np.asarray(Image.fromarray(img).resize(size, Image.BICUBIC if bicubic else Image.BILINEAR))


def jpeg(img: np.ndarray, q: int) -> np.ndarray:
    buf = io.BytesIO()
    Image.fromarray(img).save(buf, format="JPEG", quality=int(q))
    return np.asarray(Image.open(io.BytesIO(buf.getvalue())).convert("RGB"))


def make_lr(
    hr: np.ndarray, scale: int, rng: np.random.Generator | None = None, sigma: float | None = None
) -> np.ndarray:
    """LR of an HR image: optional light 7×7 Gaussian blur + PIL bicubic down-sampling + JPEG.

    USR-248's own LR images match PIL (antialiased) bicubic followed by JPEG at PIL's default
    quality 75 (35.2 dB agreement on the real-dev HR/LR pairs, vs 31.8 dB without the JPEG step and
    ≤ 30 dB for a σ 1.5 Gaussian first), so training LR is JPEG-compressed most of the time
    (q 60–92, p 0.85) with σ ∈ [0, 0.6] when `rng` is given; a super-resolver trained on clean LR
    sharpens the block artefacts and falls below bicubic there."""
    if sigma is None:
        sigma = float(rng.uniform(0.0, 0.6)) if rng is not None else 0.0
    x = cv2.GaussianBlur(hr, (7, 7), sigma) if sigma > 0.05 else hr
    h, w = hr.shape[:2]
    lr = resize(x, (w // scale, h // scale))
    if rng is not None and rng.random() < 0.85:
        lr = jpeg(lr, int(rng.integers(60, 93)))
    return lr


def random_degrade(clean: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Random underwater image formation on a clean uint8 RGB image → degraded uint8.

    I_c = J_c·e^{−β_c z}·g + B_c·(1 − e^{−β_c z}), β red fastest (green/blue order randomised for
    green or blue water), z a random range with a vertical gradient, B a blue-green veiling
    light, then forward-scatter blur, a low-contrast/gamma tweak, Gaussian noise and JPEG.
    """
    j = clean.astype(np.float32) / 255.0
    h, w = j.shape[:2]
    beta = np.array([rng.uniform(0.25, 0.7), rng.uniform(0.04, 0.2), rng.uniform(0.03, 0.15)], np.float32)
    if rng.random() < 0.4:  # green water: blue attenuated more than green
        beta[1], beta[2] = min(beta[1], beta[2]), max(beta[1], beta[2]) * 1.5
    z0 = rng.uniform(1.0, 6.0)
    ramp = np.linspace(0, 1, h, dtype=np.float32)[:, None]
    if rng.random() < 0.5:
        ramp = ramp[::-1]
    z = z0 * (1 + rng.uniform(0, 0.8) * ramp)
    trans = np.exp(-beta[None, None, :] * z[:, :, None])
    veil = np.array([rng.uniform(0.0, 0.15), rng.uniform(0.2, 0.6), rng.uniform(0.2, 0.7)], np.float32)
    gain = rng.uniform(0.9, 1.4)
    img = j * trans * gain + veil[None, None, :] * (1 - trans)
    if rng.random() < 0.7:
        s = rng.uniform(0.3, 1.5)
        img = img * 0.5 + cv2.GaussianBlur(img, (0, 0), s) * 0.5
    if rng.random() < 0.5:
        m = img.mean()
        img = m + (img - m) * rng.uniform(0.6, 1.0)
    img = np.clip(img, 0, 1) ** rng.uniform(0.8, 1.2)
    img = img + rng.standard_normal(img.shape).astype(np.float32) * rng.uniform(0.0, 0.02)
    out = np.clip(img * 255 + 0.5, 0, 255).astype(np.uint8)
    if rng.random() < 0.5:
        out = jpeg(out, int(rng.integers(70, 96)))
    return out


def _vertical_ramp(t: np.ndarray, h: int, rng: np.random.Generator) -> np.ndarray:
    """Per-channel transmissions (3,) → (h, 1, 3) with a small vertical gradient (the scene's range
    changes from the top of the frame to the bottom)."""
    ramp = np.linspace(-0.5, 0.5, h, dtype=np.float32)[:, None, None] * rng.uniform(-0.15, 0.15)
    return np.clip(t[None, None, :] * (1 + ramp), 0.2, 1.0)


def _shallow_camera(img: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """The camera end of the shallow-range models: light blur (p 0.3), sensor noise, 8 bits, JPEG (p 0.5)."""
    if rng.random() < 0.3:
        s = rng.uniform(0.3, 0.8)
        img = img * 0.5 + cv2.GaussianBlur(img, (0, 0), s) * 0.5
    img = img + rng.standard_normal(img.shape).astype(np.float32) * rng.uniform(0.0, 0.01)
    out = np.clip(img * 255 + 0.5, 0, 255).astype(np.uint8)
    if rng.random() < 0.5:
        out = jpeg(out, int(rng.integers(75, 96)))
    return out


def mild_degrade(clean: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """The same image-formation model at shallow range: I_c = J_c·t_c + B_c·(1 − t_c) with the
    transmission t drawn directly (red 0.35–0.9, green/blue 0.65–1.0, a small vertical gradient) and a
    blue-green veil B, then light blur, noise and JPEG.

    Real paired underwater data looks like this rather than like :func:`random_degrade`: a per-channel
    least-squares fit input ≈ a·reference + b over the real-dev UFO-120 pairs gives slopes a (R, G, B)
    ≈ 0.82 / 0.97 / 0.91 (red down to 0.59) and offsets b ≈ −0.03 / 0.07 / 0.08 — a loss of contrast
    (most in red) plus a veil, at transmissions the deep renders of the data engine rarely produce.
    An enhancer must learn to undo that contrast loss, which UFO-120 pairs alone barely teach
    (their luminance contrast ratio reference/input is ≈ 1.0).
    """
    j = clean.astype(np.float32) / 255.0
    h = j.shape[0]
    t = np.array([rng.uniform(0.35, 0.9), rng.uniform(0.65, 1.0), rng.uniform(0.65, 1.0)], np.float32)
    t = _vertical_ramp(t, h, rng)
    veil = np.array([rng.uniform(0.0, 0.15), rng.uniform(0.3, 0.7), rng.uniform(0.3, 0.8)], np.float32)
    img = j * t + veil[None, None, :] * (1 - t)
    return _shallow_camera(img, rng)


def revised_degrade(clean: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Shallow-range formation with the direct signal and the backscatter on separate coefficients
    (Akkaynak & Treibitz 2018, the revised model the dissertation cites in §5.1):
    I_c = g·(J_c·e^{−β^D_c z} + B^∞_c·(1 − e^{−β^B_c z})), then light blur, noise and JPEG.

    :func:`mild_degrade` ties both terms to one transmission, so a bright veil always comes with a
    strong loss of contrast and an image with high transmission has almost no cast. With β^B ≠ β^D
    the veil can dominate a frame whose objects are still sharp — the "dominating green or blue hue"
    of §5.1 — which is what the enhancer must learn to take out. The water is blue or green (the
    brighter veil channel), the backscatter fraction 1 − e^{−β^B z} is 0.05–0.45 with little spectral
    spread, and g models the camera's auto-exposure: the mean luminance stays within 0.85–1.15 of
    the scene's. On the real clean training frames the input PSNR is 24.3 ± 3.2 dB (p10–p90 20.9–28.3),
    between :func:`mild_degrade` (27.1 ± 3.6, like the UFO-120 training pairs' 26.7) and the deep
    renders (20.2 ± 3.4); the published EUVP test inputs are 17.27 ± 2.88 dB (Table 5.3). With p 0.6
    a share a of the red signal (0.1–0.45) reappears in the water's colour: the red → green/blue hue
    shift of the learned (CycleGAN) distortions the EUVP and UFO-120 pairs are made with (§5.2, §6.3),
    which neither image-formation model produces.
    """
    j = clean.astype(np.float32) / 255.0
    h = j.shape[0]
    green = rng.random() < 0.5
    t = np.array([rng.uniform(0.3, 0.9), rng.uniform(0.6, 1.0), rng.uniform(0.6, 1.0)], np.float32)
    veil = np.array([rng.uniform(0.03, 0.2), rng.uniform(0.35, 0.65), rng.uniform(0.5, 0.85)], np.float32)
    if green:  # green water: green the brighter veil channel, blue attenuated faster
        veil[1], veil[2] = veil[2], veil[1]
        t[1], t[2] = max(t[1], t[2]), min(t[1], t[2])
    t = _vertical_ramp(t, h, rng)
    back = rng.uniform(0.05, 0.45) * rng.uniform(0.85, 1.15, 3).astype(np.float32)
    img = j * t + veil[None, None, :] * np.clip(back, 0, 0.6)[None, None, :]
    if rng.random() < 0.6:  # hue shift: part of the red signal reappears in the water's colour
        a = rng.uniform(0.1, 0.45)
        mix = np.eye(3, dtype=np.float32)
        mix[0, 0] = 1 - a
        w = rng.uniform(0.55, 0.9)
        mix[1, 0], mix[2, 0] = (a * w, a * (1 - w)) if green else (a * (1 - w), a * w)
        img = img @ mix.T
    lum = np.array([0.299, 0.587, 0.114], np.float32)
    gain = float((j @ lum).mean() * rng.uniform(0.85, 1.15) / max(float((img @ lum).mean()), 1e-3))
    img = img * gain
    return _shallow_camera(img, rng)


def shallow_degrade(clean: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Either shallow-range model with equal odds: :func:`mild_degrade` (one transmission for both
    terms, the UFO-120 statistics) or :func:`revised_degrade` (separate backscatter)."""
    return (mild_degrade if rng.random() < 0.5 else revised_degrade)(clean, rng)


DEGRADERS = {"strong": random_degrade, "mild": mild_degrade, "revised": revised_degrade, "shallow": shallow_degrade}


# ----------------------------------------------------------------------------------------------
# synthetic renders
# ----------------------------------------------------------------------------------------------


def synth_frames(n: int = 96, size: tuple[int, int] = (320, 240), seed: int = 0) -> list[dict]:
    """Clean/degraded/mask triples from the data engine (deterministic per seed).

    Uses ``synth.datasets`` when it offers ``iter_samples`` (the data engine's future API),
    else ``synth.sample_clip`` (the mask is recovered from its range map; ``mask`` is None when
    that private structure is unavailable).
    """
    try:
        from synth import datasets as ds  # type: ignore

        if hasattr(ds, "iter_samples"):
            out = []
            for s in ds.iter_samples(n=n, size=size, seed=seed):
                out.append({"clean": s["clean"], "degraded": s["degraded"], "mask": s.get("mask")})
            if out:
                return out
    except Exception:  # noqa: BLE001 - fall back to the sample clip
        pass
    from synth import sample_clip as sc_mod

    out: list[dict] = []
    per_scene = 12
    scenes = max(1, (n + per_scene - 1) // per_scene)
    for k in range(scenes):
        s_seed = seed * 1000 + 7 + k
        try:
            sc = sc_mod._make_scene(size, 15.0, s_seed)
            for i in range(per_scene):
                fi = int(i * 15 * 1.3 + k * 3)
                t = fi / sc.fps
                img, rng_map = sc_mod._render_seabed(sc, t)
                base = rng_map.copy()
                sc_mod._draw_fish(img, rng_map, sc, t)
                sc_mod._draw_diver(img, rng_map, sc, t)
                mask = (np.abs(rng_map - base) > 1e-3).astype(np.uint8) * 255
                clean = np.clip(img, 0, 1)
                deg = sc_mod._degrade(sc, clean, rng_map, t, fi)
                out.append({"clean": sc_mod._to_u8(clean), "degraded": sc_mod._to_u8(deg), "mask": mask})
        except AttributeError:
            clean = list(sc_mod.render_sample_frames(per_scene * 1.3, 1 / 1.3, size, s_seed, clean=True))
            deg = list(sc_mod.render_sample_frames(per_scene * 1.3, 1 / 1.3, size, s_seed, clean=False))
            out += [{"clean": c, "degraded": d, "mask": None} for c, d in zip(clean, deg)]
        if len(out) >= n:
            break
    return out[:n]


def cached_synth(cache_dir: Path, n: int = 96, size: tuple[int, int] = (320, 240), seed: int = 0) -> list[dict]:
    cache = Path(cache_dir) / f"synth_{n}_{size[0]}x{size[1]}_{seed}.npz"
    if cache.exists():
        z = np.load(cache)
        masks = z["mask"] if "mask" in z else [None] * len(z["clean"])
        return [
            {"clean": c, "degraded": d, "mask": m if m is not None and m.any() else None}
            for c, d, m in zip(z["clean"], z["degraded"], masks)
        ]
    items = synth_frames(n, size, seed)
    cache.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(
        cache,
        clean=np.stack([i["clean"] for i in items]),
        degraded=np.stack([i["degraded"] for i in items]),
        mask=np.stack(
            [i["mask"] if i["mask"] is not None else np.zeros(i["clean"].shape[:2], np.uint8) for i in items]
        ),
    )
    return items


# ----------------------------------------------------------------------------------------------
# items and samplers
# ----------------------------------------------------------------------------------------------


@dataclass
class Item:
    """One training image: `target` (clean/reference), optional `input` (aligned degraded; None =
    degrade `target` on the fly) and optional saliency `mask` (H×W uint8, aligned with target)."""

    target: np.ndarray
    input: np.ndarray | None = None
    mask: np.ndarray | None = None
    weight: float = 1.0
    name: str = ""
    degrade: str = "strong"  # how `input` is made on the fly when None: a key of DEGRADERS


def _paired_folder(folder: Path, name: str) -> list[Item]:
    items = []
    for p in list_images(folder / "distorted"):
        ref = folder / "reference" / p.name
        if ref.exists():
            a, b = read_rgb(p), read_rgb(ref)
            if a.shape != b.shape:
                a = resize(a, (b.shape[1], b.shape[0]))
            items.append(Item(b, a, name=f"{name}:{p.name}"))
    return items


def _ufo_pairs(folder: Path) -> list[Item]:
    items = []
    for p in list_images(folder / "lrd"):
        hr = folder / "hr" / p.name
        if hr.exists():
            lrd = read_rgb(p)
            items.append(Item(resize(read_rgb(hr), (lrd.shape[1], lrd.shape[0])), lrd, name=f"ufo120:{p.name}"))
    return items


def _clean_folder(folder: Path, name: str, max_side: int = 640) -> list[Item]:
    items = []
    for p in list_images(folder):
        img = read_rgb(p)
        items.append(Item(img, None, name=f"{name}:{p.name}"))
    return items


def _folder_items(folder: Path) -> list[Item]:
    if (folder / "distorted").is_dir():
        return _paired_folder(folder, folder.name)
    if (folder / "lrd").is_dir():
        return _ufo_pairs(folder)
    if (folder / "hr").is_dir():
        return _clean_folder(folder / "hr", folder.name)
    return _clean_folder(folder, folder.name)


def _synth_items(cache_dir: Path, seed: int, with_pairs: bool = True, n: int = 0) -> list[Item]:
    n = n or int(os.environ.get("SEASCOPE_SYNTH_N", "96"))
    items = []
    for s in cached_synth(cache_dir, n=n, seed=seed):
        items.append(Item(s["clean"], s["degraded"] if with_pairs else None, s["mask"], name="synth"))
        if with_pairs:  # the same clean frame with our own random degradation
            items.append(Item(s["clean"], None, s["mask"], name="synth-rand"))
    return items


def training_items(
    model: str, data: str, cache_dir: Path, seed: int = 0, identity_weight: float = 0.4, shallow: str = "mild"
) -> tuple[list[Item], dict]:
    """The training items for a model family (`funie`, `sesr`, `srdrm`) and a data choice.
    `identity_weight`: sampling weight of each clean real frame as an identity pair in the enhancement
    mixes (0.4 ≈ 9 % of samples). `shallow`: the DEGRADERS key that degrades the clean real and
    synthetic frames of those mixes on the fly (``mild``, ``revised`` or ``shallow`` = either)."""
    if shallow not in DEGRADERS:
        raise ValueError(f"unknown degradation {shallow!r}: one of {sorted(DEGRADERS)}")
    family = model_family(model)
    items: list[Item] = []
    desc: dict = {"data": data}
    if data in ("euvp-real", "euvp-real-broad", "euvp-real-scenes"):  # real pairs, no renders (training.euvp_real)
        if family not in ("funie", "funie-up"):
            raise ValueError(f"--data {data} is a FUnIE-GAN training mix")
        from .euvp_real import BROAD_WEIGHTS, SCENE_WEIGHTS, training_mix

        return training_mix(
            shallow if shallow != "mild" else "shallow",
            weights={"euvp-real-broad": BROAD_WEIGHTS, "euvp-real-scenes": SCENE_WEIGHTS}.get(data),
        )
    if data == "sr-real":  # real HR frames from ../shared/data/train (see training.sr_real)
        if family != "srdrm":
            raise ValueError("--data sr-real is an SRDRM training mix")
        from .sr_real import training_items_sr

        rd = REAL_DEV
        dev = (
            _clean_folder(rd / "ufo120" / "hr", "ufo120")
            + _clean_folder(rd / "euvp" / "reference", "euvp")
            + _clean_folder(rd / "usod_mixed", "usod")
            + _clean_folder(rd / "divers" / "sequence", "divers")[::4]
        )
        return training_items_sr(dev)
    if data not in ("synth", "mix"):
        folder = Path(data)
        if not folder.is_dir():
            raise FileNotFoundError(f"--data {data}: not 'synth', 'mix' or a folder")
        items += [Item(i.target, i.input, i.mask, 4.0, i.name) for i in _folder_items(folder)]
    elif data == "mix":
        rd = REAL_DEV
        if family == "funie":
            # real pairs ~45 % of samples, clean real frames under a shallow-range degradation (`shallow`)
            # ~40 %, the data engine's deep renders ~15 %: the deep degradations are much stronger than
            # real distortions and an enhancer fitted mostly to them over-corrects real frames, while
            # UFO-120 pairs alone do not teach the contrast restoration real footage needs
            items += [Item(i.target, i.input, None, 4.0, i.name) for i in _ufo_pairs(rd / "ufo120")]
            items += [
                Item(i.target, None, None, 1.5, i.name, shallow) for i in _clean_folder(rd / "usr248" / "hr", "usr248")
            ]
            items += [Item(i.target, None, None, 1.5, i.name + ":clean", shallow) for i in _ufo_pairs(rd / "ufo120")]
            # identity pairs (~9 %): a frame that is already good must pass through unchanged — without
            # them the enhancer re-coloured clear blue-water frames (−3 dB on such a frame)
            items += [
                Item(i.target, i.target, None, identity_weight, i.name + ":identity")
                for i in _clean_folder(rd / "usr248" / "hr", "usr248") + _ufo_pairs(rd / "ufo120")
            ]
            desc["real"] = (
                "UFO-120 lrd→hr (11 pairs, ~43 % of samples) + USR-248 hr (12) and UFO-120 hr (11) under "
                f"the '{shallow}' shallow-range degradation (~33 %, data.DEGRADERS) "
                "and unchanged (identity pairs, ~9 %)"
            )
        elif family == "sesr":  # the same proportions as FUnIE-GAN, with EUVP (UFO-120 is its eval set)
            items += [Item(i.target, i.input, None, 4.0, i.name) for i in _paired_folder(rd / "euvp", "euvp")]
            items += [
                Item(i.target, None, None, 1.5, i.name, shallow) for i in _clean_folder(rd / "usr248" / "hr", "usr248")
            ]
            items += [
                Item(i.target, None, None, 1.5, i.name + ":clean", shallow) for i in _paired_folder(rd / "euvp", "euvp")
            ]
            items += [
                Item(i.target, i.target, None, identity_weight, i.name + ":identity")
                for i in _clean_folder(rd / "usr248" / "hr", "usr248") + _paired_folder(rd / "euvp", "euvp")
            ]
            desc["real"] = (
                "EUVP pairs (11, ~43 % of samples) + USR-248 hr (12) and EUVP references (11) under "
                f"the '{shallow}' shallow-range degradation (~33 %, data.DEGRADERS) "
                "and unchanged (identity pairs, ~9 %)"
            )
        else:
            items += [Item(i.target, None, None, 3.0, i.name) for i in _clean_folder(rd / "ufo120" / "hr", "ufo120")]
            items += [Item(i.target, None, None, 2.0, i.name) for i in _clean_folder(rd / "euvp" / "reference", "euvp")]
            items += [Item(i.target, None, None, 1.0, i.name) for i in _clean_folder(rd / "usod_mixed", "usod")]
            items += [
                Item(i.target, None, None, 0.3, i.name) for i in _clean_folder(rd / "divers" / "sequence", "divers")
            ]
            desc["real"] = (
                "UFO-120 hr (11) + EUVP reference (11) + USOD-mixed (28) + diver sequence (51 frames), "
                "LR = PIL bicubic ↓ after a 7×7 Gaussian (σ 0–0.6), then JPEG q 60–92 with p 0.85"
            )
        if not items:
            desc["real"] = "real-dev not found: synthetic only"
    synth = _synth_items(cache_dir, seed, with_pairs=family != "srdrm")
    if (
        family in ("funie", "sesr") and data != "synth"
    ):  # see above: deep renders ~15 %, their clean frames mild-degraded
        synth = [
            Item(
                i.target,
                i.input,
                i.mask,
                0.05 if i.input is not None else 0.1,
                i.name,
                "strong" if i.input is not None else shallow,
            )
            for i in synth
        ]
    items += synth
    desc["synthetic"] = (
        "synth.sample_clip renders (clean/degraded/object mask) + random degradation of their clean frames"
    )
    desc["n_items"] = len(items)
    return items, desc


def model_family(model: str) -> str:
    if model.startswith("funie"):
        return "funie"
    if model.startswith("deep-sesr"):
        return "sesr"
    if model.startswith("srdrm"):
        return "srdrm"
    raise ValueError(f"unknown model {model!r}")


class Sampler:
    """Draws augmented batches (numpy, NCHW float32 in [-1, 1]) from weighted items."""

    def __init__(self, items: list[Item], seed: int = 0) -> None:
        if not items:
            raise ValueError("no training items")
        self.items = items
        w = np.array([i.weight for i in items], np.float64)
        self.p = w / w.sum()
        self.rng = np.random.default_rng(seed)

    def _pick(self) -> Item:
        return self.items[int(self.rng.choice(len(self.items), p=self.p))]

    def _crop(self, arrays: list[np.ndarray | None], ph: int, pw: int) -> list[np.ndarray | None]:
        base = next(a for a in arrays if a is not None)
        h, w = base.shape[:2]
        if h < ph or w < pw:
            f = max(ph / h, pw / w)
            arrays = [
                None
                if a is None
                else cv2.resize(
                    a, (int(np.ceil(a.shape[1] * f)), int(np.ceil(a.shape[0] * f))), interpolation=cv2.INTER_CUBIC
                )
                for a in arrays
            ]
            h, w = next(a for a in arrays if a is not None).shape[:2]
        y = int(self.rng.integers(0, h - ph + 1))
        x = int(self.rng.integers(0, w - pw + 1))
        out = [None if a is None else a[y : y + ph, x : x + pw] for a in arrays]
        if self.rng.random() < 0.5:
            out = [None if a is None else a[:, ::-1] for a in out]
        if self.rng.random() < 0.25:
            out = [None if a is None else a[::-1] for a in out]
        return [None if a is None else np.ascontiguousarray(a) for a in out]

    def _rescale(self, item: Item, lo: float, hi: float) -> list[np.ndarray | None]:
        """Random zoom (so scenes appear at several scales); all arrays of the item together."""
        f = float(self.rng.uniform(lo, hi))
        arrs = [item.target, item.input, item.mask]
        if abs(f - 1.0) < 1e-3:
            return arrs
        h, w = item.target.shape[:2]
        size = (max(8, int(w * f)), max(8, int(h * f)))
        return [
            None if a is None else cv2.resize(a, size, interpolation=cv2.INTER_AREA if f < 1 else cv2.INTER_CUBIC)
            for a in arrs
        ]

    # -- enhancement (FUnIE-GAN) -------------------------------------------------------------
    def enhance_batch(self, batch: int, patch: int) -> tuple[np.ndarray, np.ndarray]:
        xs, ys = [], []
        for _ in range(batch):
            it = self._pick()
            tgt, inp, _ = (
                self._rescale(it, 0.45, 0.9) if it.target.shape[0] > 1.5 * patch else (it.target, it.input, None)
            )
            tgt, inp = self._crop([tgt, inp], patch, patch)
            if inp is None:
                inp = DEGRADERS[it.degrade](tgt, self.rng)
            if self.rng.random() < 0.15:  # the authors' blend augmentation (input drawn toward target)
                a = float(self.rng.uniform(0, 0.5))
                inp = (inp.astype(np.float32) * (1 - a) + tgt.astype(np.float32) * a).astype(np.uint8)
            xs.append(inp)
            ys.append(tgt)
        return _nchw(xs), _nchw(ys)

    # -- super-resolution (SRDRM) -------------------------------------------------------------
    def sr_batch(self, batch: int, patch: int, scale: int) -> tuple[np.ndarray, np.ndarray]:
        lrs, hrs = [], []
        for _ in range(batch):
            it = self._pick()
            (hr,) = self._crop([it.target], patch * scale, patch * scale)
            lrs.append(make_lr(hr, scale, self.rng))
            hrs.append(hr)
        return _nchw(lrs), _nchw(hrs)

    # -- SESR ----------------------------------------------------------------------------------
    def sesr_batch(self, batch: int, patch: int, scale: int):
        xs, lr_t, hr_t, masks, has = [], [], [], [], []
        for _ in range(batch):
            it = self._pick()
            tgt, inp, mask = self._crop([it.target, it.input, it.mask], patch * scale, patch * scale)
            if inp is None:
                inp = DEGRADERS[it.degrade](tgt, self.rng)
            x = make_lr(inp, scale, self.rng)
            xs.append(x)
            lr_t.append(resize(tgt, (patch, patch)))
            hr_t.append(tgt)
            if mask is not None:
                m = cv2.resize(mask, (patch, patch), interpolation=cv2.INTER_AREA) >= 128
                masks.append(m.astype(np.float32)[None])
                has.append(1.0)
            else:
                masks.append(np.zeros((1, patch, patch), np.float32))
                has.append(0.0)
        return _nchw(xs), _nchw(lr_t), _nchw(hr_t), np.stack(masks), np.array(has, np.float32)


def _nchw(imgs: list[np.ndarray]) -> np.ndarray:
    a = np.stack(imgs).astype(np.float32) / 127.5 - 1.0
    return np.ascontiguousarray(a.transpose(0, 3, 1, 2))


def to_tensor_img(img: np.ndarray) -> np.ndarray:
    """One uint8 RGB image → 1×3×H×W float32 in [-1, 1]."""
    return _nchw([img])


def from_tensor_img(t: np.ndarray) -> np.ndarray:
    x = np.asarray(t, np.float32)
    if x.ndim == 4:
        x = x[0]
    return np.clip(np.rint((x.transpose(1, 2, 0) + 1.0) * 127.5), 0, 255).astype(np.uint8)
