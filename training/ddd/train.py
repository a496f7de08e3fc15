"""Train the DDD CNN on the synthetic shards (resumable, time-budgeted, one intra-op thread).

    python -m training.ddd.train --data /tmp/ddd_data --ckpt /tmp/ddd_ckpt.pt --minutes 50

Each batch mixes (a) whole frames squashed to 224×224 (the single-object mode) and (b) crops
around objects / random background crops (what the multi-object mode's proposals look like).
Targets per class: presence (an object of the class with ≥ 50 % of its area inside the region
and covering ≥ 0.4 % of it) and the box of the largest such object, normalised xyxy.
Loss: sigmoid cross-entropy (classifier) + L2 on the boxes of present classes (regressor),
RMSProp lr 1e-3 (the dissertation's optimiser and rate), batch 16, horizontal flips, brightness /
contrast / colour-cast jitter, 10 % grey-scale.
"""

from __future__ import annotations

import argparse
import glob
import json
import time
from pathlib import Path

import cv2
import numpy as np
import torch
from torch import nn

from training.ddd.model import DiverCNN

NET = 224
MIN_FRAC = 0.004


def load_shards(data: Path, split: str):
    imgs, boxes, labels = [], [], []
    for f in sorted(glob.glob(str(data / f"{split}_*.npz"))):
        z = np.load(f, allow_pickle=True)
        imgs.append(z["images"])
        boxes.extend(z["boxes"])
        labels.extend(z["labels"])
    if not imgs:
        return np.zeros((0, 240, 320, 3), np.uint8), [], []
    return np.concatenate(imgs), boxes, labels


def targets(region, boxes, labels, n=2):
    """Presence (n,) and normalised boxes (n, 4) for objects in `region` (x0, y0, x1, y1)."""
    x0, y0, x1, y1 = region
    rw, rh = x1 - x0, y1 - y0
    pres = np.zeros(n, np.float32)
    tb = np.zeros((n, 4), np.float32)
    best = np.zeros(n)
    for b, c in zip(boxes, labels):
        cb = np.array([max(b[0], x0), max(b[1], y0), min(b[2], x1), min(b[3], y1)], np.float32)
        a = max(0.0, b[2] - b[0]) * max(0.0, b[3] - b[1])
        ca = max(0.0, cb[2] - cb[0]) * max(0.0, cb[3] - cb[1])
        if a <= 0 or ca / a < 0.5 or ca / (rw * rh) < MIN_FRAC:
            continue
        if ca > best[c]:
            best[c] = ca
            pres[c] = 1
            tb[c] = [(cb[0] - x0) / rw, (cb[1] - y0) / rh, (cb[2] - x0) / rw, (cb[3] - y0) / rh]
    return pres, tb


def sample_region(rng, img_wh, boxes):
    W, H = img_wh
    r = rng.random()
    if r < 0.45 or len(boxes) == 0 and r < 0.6:
        return (0.0, 0.0, float(W), float(H))
    if r < 0.8 and len(boxes):
        b = boxes[rng.integers(len(boxes))]
        bw, bh = b[2] - b[0], b[3] - b[1]
        s = rng.uniform(1.05, 3.0)
        cw = max(bw * s * rng.uniform(0.8, 1.25), 12)
        ch = max(bh * s * rng.uniform(0.8, 1.25), 12)
        cx = (b[0] + b[2]) / 2 + rng.uniform(-0.25, 0.25) * cw
        cy = (b[1] + b[3]) / 2 + rng.uniform(-0.25, 0.25) * ch
    else:
        cw, ch = rng.uniform(0.15, 0.7) * W, rng.uniform(0.15, 0.7) * H
        cx, cy = rng.uniform(cw / 2, W - cw / 2), rng.uniform(ch / 2, H - ch / 2)
    x0, y0 = max(0.0, cx - cw / 2), max(0.0, cy - ch / 2)
    x1, y1 = min(float(W), cx + cw / 2), min(float(H), cy + ch / 2)
    if x1 - x0 < 8 or y1 - y0 < 8:
        return (0.0, 0.0, float(W), float(H))
    return (x0, y0, x1, y1)


def make_batch(rng, imgs, boxes, labels, bs):
    X = np.empty((bs, NET, NET, 3), np.float32)
    P = np.empty((bs, 2), np.float32)
    B = np.empty((bs, 2, 4), np.float32)
    for k in range(bs):
        i = int(rng.integers(len(imgs)))
        im = imgs[i]
        H, W = im.shape[:2]
        reg = sample_region(rng, (W, H), boxes[i])
        p, tb = targets(reg, boxes[i], labels[i])
        x0, y0, x1, y1 = (int(round(v)) for v in reg)
        crop = cv2.resize(
            im[y0:y1, x0:x1], (NET, NET), interpolation=cv2.INTER_AREA if x1 - x0 > NET else cv2.INTER_LINEAR
        )
        # the box targets must match the integer crop actually taken
        p, tb = targets((x0, y0, x1, y1), boxes[i], labels[i])
        x = crop.astype(np.float32) / 255.0
        if rng.random() < 0.5:
            x = x[:, ::-1]
            tb = np.stack([1 - tb[:, 2], tb[:, 1], 1 - tb[:, 0], tb[:, 3]], 1)
        x = x * rng.uniform(0.7, 1.3) + rng.uniform(-0.1, 0.1)
        x = x * rng.uniform(0.85, 1.15, 3)[None, None]
        if rng.random() < 0.1:
            x = np.repeat(x.mean(2, keepdims=True), 3, 2)
        X[k] = np.clip(x, 0, 1)
        P[k], B[k] = p, tb
    return torch.from_numpy(X).permute(0, 3, 1, 2).contiguous(), torch.from_numpy(P), torch.from_numpy(B)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", type=Path, default=Path("/tmp/ddd_data"))
    ap.add_argument("--ckpt", type=Path, default=Path("/tmp/ddd_ckpt.pt"))
    ap.add_argument("--minutes", type=float, default=50.0)
    ap.add_argument("--steps", type=int, default=100000)
    ap.add_argument("--batch", type=int, default=16)
    ap.add_argument("--width", type=float, default=0.5)
    ap.add_argument("--lr", type=float, default=1e-3)
    ap.add_argument("--box-weight", type=float, default=5.0)
    a = ap.parse_args()
    torch.set_num_threads(1)
    torch.manual_seed(0)
    net = DiverCNN(a.width)
    opt = torch.optim.RMSprop(net.parameters(), lr=a.lr, alpha=0.9, eps=1e-6)
    step, log = 0, []
    if a.ckpt.exists():
        st = torch.load(a.ckpt, weights_only=False)
        net.load_state_dict(st["model"])
        opt.load_state_dict(st["opt"])
        step, log = st["step"], st.get("log", [])
    rng = np.random.default_rng(step)
    bce = nn.BCEWithLogitsLoss()
    t_end = time.time() + a.minutes * 60
    imgs, boxes, labels = load_shards(a.data, "train")
    n_loaded = len(imgs)
    t0, run = time.time(), []
    net.train()
    while step < a.steps and time.time() < t_end:
        if step % 200 == 0:
            n_files = len(glob.glob(str(a.data / "train_*.npz")))
            if n_files * 100 > n_loaded:
                imgs, boxes, labels = load_shards(a.data, "train")
                n_loaded = len(imgs)
        # cosine-free schedule: lr x0.3 after 70 % of the time budget
        frac = 1 - (t_end - time.time()) / (a.minutes * 60)
        for g in opt.param_groups:
            g["lr"] = a.lr * (0.3 if frac > 0.7 else 1.0)
        X, P, B = make_batch(rng, imgs, boxes, labels, a.batch)
        logits, pb = net(X)
        l_cls = bce(logits, P)
        m = P[..., None]
        l_box = (((pb - B) ** 2) * m).sum() / m.sum().clamp(min=1) / 4
        loss = l_cls + a.box_weight * l_box
        opt.zero_grad()
        loss.backward()
        opt.step()
        step += 1
        run.append((float(l_cls), float(l_box)))
        if step % 50 == 0:
            c, b = np.mean(run, 0)
            run = []
            log.append(
                {
                    "step": step,
                    "cls": round(float(c), 4),
                    "box": round(float(b), 5),
                    "images": n_loaded,
                    "s": round(time.time() - t0, 1),
                }
            )
            print(json.dumps(log[-1]), flush=True)
        if step % 200 == 0:
            torch.save(
                {
                    "model": net.state_dict(),
                    "opt": opt.state_dict(),
                    "step": step,
                    "log": log,
                    "width": a.width,
                    "batch": a.batch,
                },
                a.ckpt,
            )
    torch.save(
        {
            "model": net.state_dict(),
            "opt": opt.state_dict(),
            "step": step,
            "log": log,
            "width": a.width,
            "batch": a.batch,
        },
        a.ckpt,
    )
    print("finished", step, flush=True)


if __name__ == "__main__":
    main()
