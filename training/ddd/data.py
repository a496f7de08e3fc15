"""Render the DDD training / held-out sets from the synthetic data engine into /tmp shards.

    python -m training.ddd.data --out /tmp/ddd_data --train 1500 --test 200

Each shard `train_XXX.npz` / `test_XXX.npz` holds `images (n, H, W, 3) uint8` (the degraded
render), `boxes` (object array of (k, 4) float32 xyxy pixel boxes) and `labels` (object array of
(k,) uint8: 0 = diver, 1 = robot). Scenes: 0–3 divers (any motion), 0–2 robots (AUV / ROV /
instrument), 0–2 fish schools, the data engine's `default` water preset (all ten Jerlov types,
tuned to the real-dev statistics). Train seed 0, held-out seed 1 (disjoint worlds).
"""

from __future__ import annotations

import argparse
import os
from dataclasses import replace
from pathlib import Path

import numpy as np

HD, RO = 1, 4
SIZE = (320, 240)


def spec():
    from synth.scene.world import SPECS

    return replace(SPECS["divers"], divers=(0, 3), robots=(0, 2), fish_schools=(0, 2))


def render_shard(out: Path, name: str, seed: int, start: int, n: int) -> None:
    from synth.samples import SampleGenerator

    gen = SampleGenerator("divers", SIZE, seed, spec=spec())
    imgs, boxes, labels = [], [], []
    for i in range(start, start + n):
        s = gen.sample(i)
        keep = np.isin(s.box_classes, (HD, RO))
        b = s.boxes[keep].astype(np.float32)
        lab = np.where(s.box_classes[keep] == HD, 0, 1).astype(np.uint8)
        imgs.append(s.degraded)
        boxes.append(b)
        labels.append(lab)
    bo = np.empty(len(boxes), object)
    lo = np.empty(len(labels), object)
    for k in range(len(boxes)):
        bo[k], lo[k] = boxes[k], labels[k]
    tmp = out / f".{name}.tmp.npz"
    np.savez(tmp, images=np.stack(imgs), boxes=bo, labels=lo)
    os.replace(tmp, out / f"{name}.npz")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", type=Path, default=Path("/tmp/ddd_data"))
    ap.add_argument("--train", type=int, default=1500)
    ap.add_argument("--test", type=int, default=200)
    ap.add_argument("--shard", type=int, default=100)
    a = ap.parse_args()
    a.out.mkdir(parents=True, exist_ok=True)
    plan = [("test", 1, k) for k in range(0, a.test, a.shard)][:1]
    plan = [("train", 0, k) for k in range(0, min(a.train, 3 * a.shard), a.shard)] + plan
    plan += [("train", 0, k) for k in range(3 * a.shard, a.train, a.shard)]
    plan += [("test", 1, k) for k in range(a.shard, a.test, a.shard)]
    for split, seed, k in plan:
        name = f"{split}_{k // a.shard:03d}"
        if (a.out / f"{name}.npz").exists():
            continue
        render_shard(a.out, name, seed, k, a.shard)
        print("done", name, flush=True)


if __name__ == "__main__":
    main()
