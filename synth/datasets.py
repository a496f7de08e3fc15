"""Iterable datasets for training code (no files needed) and low-resolution versions.

``SyntheticDataset(task, n, size, seed)`` yields per-task tuples of numpy arrays, generated on the
fly and deterministic per index (``ds[i]`` works too, so it can back a map-style torch dataset;
``shard(k, n)`` splits the index space between workers)::

    enhance   -> (degraded, clean)                         EUVP-like paired
    sesr      -> (lrd, hr_clean, saliency)                 UFO-120 (lrd = degraded, 7x7 GB + BD)
    sr        -> (lr, hr)                                  USR-248 (hr = clean render)
    saliency  -> (degraded, saliency)
    suim      -> (degraded, classes)                       8 SUIM classes
    divers    -> (degraded, boxes, keypoints, visible)
    sample    -> the full :class:`~synth.samples.Sample`

LR images follow the dissertation (Ch. 6, UFO-120 / USR-248 preparation): Gaussian blur (GB)
with a 7x7 kernel and bicubic down-sampling (BD) by 2x/3x/4x/8x, in the Set-U (GB then BD),
Set-F (order swapped with probability 0.5) or Set-O (BD then GB) orders. LR size is
``(W // f, H // f)`` exactly.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from synth.lowres import GB_KERNEL, GB_SIGMA, lr_size, make_lr  # noqa: F401 (re-exported)
from synth.samples import SampleGenerator

__all__ = ["make_lr", "lr_size", "SyntheticDataset", "TASKS", "LR_FACTORS"]

TASKS = ("enhance", "sesr", "sr", "saliency", "suim", "divers", "sample")
LR_FACTORS = (2, 3, 4, 8)


class SyntheticDataset:
    """Iterable / indexable synthetic dataset.

    Args:
        task: one of :data:`TASKS`.
        n: number of samples (``None`` = endless iteration; indexing always works).
        size: HR ``(width, height)``.
        seed: base seed; sample ``i`` depends only on ``(seed, i)``.
        factor: LR factor for ``sr`` / ``sesr``.
        order: LR order ``U`` / ``F`` / ``O``.
        water: fixed water overrides (e.g. ``{"jerlov": "II"}``); preset: randomisation preset.
    """

    def __init__(
        self,
        task: str = "enhance",
        n: int | None = 1000,
        size: tuple[int, int] = (320, 240),
        seed: int = 0,
        factor: int = 2,
        order: str = "U",
        water: dict | None = None,
        preset: str = "default",
        start: int = 0,
        step: int = 1,
    ) -> None:
        if task not in TASKS:
            raise ValueError(f"unknown task {task!r}; choose from {', '.join(TASKS)}")
        mode = {"sample": "enhance"}.get(task, task)
        self.task, self.n, self.factor, self.order = task, n, factor, order
        self.gen = SampleGenerator(mode, size, seed, water, preset)
        self.start, self.step = start, step

    def __len__(self) -> int:
        if self.n is None:
            raise TypeError("endless dataset has no length")
        return len(range(self.start, self.n, self.step))

    def shard(self, k: int, n_shards: int) -> SyntheticDataset:
        """Worker ``k`` of ``n_shards`` gets indices ``k, k + n, ...``."""
        out = SyntheticDataset.__new__(SyntheticDataset)
        out.__dict__.update(self.__dict__)
        out.start, out.step = self.start + k * self.step, self.step * n_shards
        return out

    def __getitem__(self, i: int):
        s = self.gen.sample(int(i))
        t = self.task
        if t == "sample":
            return s
        if t == "enhance":
            return s.degraded, s.clean
        if t == "sesr":
            rng = np.random.default_rng([self.gen.seed, int(i), 7])
            return make_lr(s.degraded, self.factor, self.order, rng), s.clean, s.saliency
        if t == "sr":
            rng = np.random.default_rng([self.gen.seed, int(i), 7])
            return make_lr(s.clean, self.factor, self.order, rng), s.clean
        if t == "saliency":
            return s.degraded, s.saliency
        if t == "suim":
            return s.degraded, s.classes
        return s.degraded, s.boxes, s.keypoints, s.keypoints_visible

    def __iter__(self) -> Iterator:
        i = self.start
        while self.n is None or i < self.n:
            yield self[i]
            i += self.step
