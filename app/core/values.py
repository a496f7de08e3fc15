"""Validated value types that flow out of models: `Boxes`, `Mask`, `SaliencyMap`, `Keypoints`
(the `supervision` pattern: parallel NumPy arrays, checked on construction, slicing returns a new
value, foreign results enter through `from_<source>` classmethods, JSON leaves through `to_json`).

Geometry conventions: boxes are `xyxy` `(n, 4)` float64 in continuous pixel coordinates (area =
(x2 - x1)·(y2 - y1), no "+1"; a box with x2 <= x1 or y2 <= y1 has zero area). The REST / CLI box
format stays `[x, y, w, h]` (top-left corner, width, height): `to_json()` converts.

This module is a leaf: it imports NumPy only (no systems, no models, no views).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, TypedDict, cast

import numpy as np

__all__ = [
    "as_boxes",
    "xywh_to_xyxy",
    "xyxy_to_xywh",
    "box_iou",
    "nms_indices",
    "Boxes",
    "Mask",
    "SaliencyMap",
    "normalize_saliency",
    "Keypoints",
    "BoxJSON",
    "KeypointsJSON",
]


class BoxJSON(TypedDict, total=False):
    """One box as REST / CLI JSON: `{"label", "score", "box": [x, y, w, h]}` (label / score optional)."""

    label: str
    score: float
    box: list[float]


class KeypointsJSON(TypedDict, total=False):
    """One instance's keypoints as JSON: `{"keypoints": [[x, y] | None, ...], "score"?}`."""

    keypoints: list[list[float] | None]
    score: float


# -- box geometry -----------------------------------------------------------------------------


def as_boxes(a: Any, what: str = "boxes") -> np.ndarray:
    """Any box-like input (one `(4,)` box, an `(n, 4)` array or list, empty) → `(n, 4)` float64;
    `ValueError` naming `what` and the shape otherwise."""
    b = np.asarray(a, dtype=np.float64)
    if b.size == 0:
        return b.reshape(0, 4)
    if b.ndim == 1:
        b = b[None, :]
    if b.ndim != 2 or b.shape[1] != 4:
        raise ValueError(f"{what}: expected shape (n, 4) or (4,), got {b.shape}")
    return b


def xywh_to_xyxy(boxes: Any) -> np.ndarray:
    """`(n, 4)` (or one `(4,)`) `[x, y, w, h]` → `(n, 4)` float64 `[x1, y1, x2, y2]`."""
    b = as_boxes(boxes, "xywh boxes").copy()
    b[:, 2:] += b[:, :2]
    return b


def xyxy_to_xywh(boxes: Any) -> np.ndarray:
    """`(n, 4)` (or one `(4,)`) `[x1, y1, x2, y2]` → `(n, 4)` float64 `[x, y, w, h]`."""
    b = as_boxes(boxes, "xyxy boxes").copy()
    b[:, 2:] -= b[:, :2]
    return b


def box_iou(a: Any, b: Any) -> np.ndarray:
    """Pairwise IoU of xyxy boxes `a (n, 4)` and `b (m, 4)` → float64 `(n, m)` in [0, 1].

    IoU = intersection area / union area (Islam 2021, Appendix "Object Detection Performance").
    Degenerate boxes have zero area; pairs whose union is 0 get IoU 0. The project's only IoU.
    """
    A = as_boxes(a, "a")
    B = as_boxes(b, "b")
    iw = np.clip(np.minimum(A[:, None, 2], B[None, :, 2]) - np.maximum(A[:, None, 0], B[None, :, 0]), 0, None)
    ih = np.clip(np.minimum(A[:, None, 3], B[None, :, 3]) - np.maximum(A[:, None, 1], B[None, :, 1]), 0, None)
    inter = iw * ih
    area_a = np.clip(A[:, 2] - A[:, 0], 0, None) * np.clip(A[:, 3] - A[:, 1], 0, None)
    area_b = np.clip(B[:, 2] - B[:, 0], 0, None) * np.clip(B[:, 3] - B[:, 1], 0, None)
    union = area_a[:, None] + area_b[None, :] - inter
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(union > 0, inter / np.where(union > 0, union, 1.0), 0.0)


def nms_indices(xyxy: Any, scores: Any, iou_threshold: float = 0.45) -> np.ndarray:
    """Greedy non-maximum suppression: indices kept, best score first (ties: input order).

    A box is suppressed when its IoU with an already kept box is `> iou_threshold`.
    """
    boxes = as_boxes(xyxy, "boxes")
    order = list(np.argsort(-np.asarray(scores, np.float64).reshape(-1), kind="stable"))
    keep: list[int] = []
    while order:
        i = order.pop(0)
        keep.append(int(i))
        if order:
            ov = box_iou(boxes[i : i + 1], boxes[order])[0]
            order = [j for j, o in zip(order, ov) if o <= iou_threshold]
    return np.asarray(keep, dtype=np.intp)


# -- Boxes --------------------------------------------------------------------------------------


def _index(index: Any) -> Any:
    """A slice as is; an int as a one-element list; lists / arrays as bool masks or intp indices
    (so an empty list selects nothing instead of failing as a float array)."""
    if isinstance(index, slice):
        return index
    if isinstance(index, (int, np.integer)):
        return np.asarray([int(index)], np.intp)
    idx = np.asarray(index)
    return idx if idx.dtype == bool else idx.astype(np.intp)


def _check_len(name: str, arr: np.ndarray | None, n: int) -> None:
    if arr is not None and len(arr) != n:
        raise ValueError(f"Boxes.{name}: expected length {n} (one per box), got {len(arr)}")


@dataclass(frozen=True, eq=False)
class Boxes:
    """Detections as parallel arrays.

    Attributes:
        xyxy: `(n, 4)` float64 `[x1, y1, x2, y2]` in pixels.
        confidence: `(n,)` float64 scores or None.
        class_id: `(n,)` int64 class indices or None.
        labels: `(n,)` object array of per-box names (e.g. "diver") or None.
        data: extra per-box arrays, each of length n (sliced with the boxes).
    """

    xyxy: np.ndarray
    confidence: np.ndarray | None = None
    class_id: np.ndarray | None = None
    labels: np.ndarray | None = None
    data: dict[str, np.ndarray] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "xyxy", as_boxes(self.xyxy, "Boxes.xyxy"))
        n = len(self.xyxy)
        if self.confidence is not None:
            object.__setattr__(self, "confidence", np.asarray(self.confidence, np.float64).reshape(-1))
        if self.class_id is not None:
            object.__setattr__(self, "class_id", np.asarray(self.class_id, np.int64).reshape(-1))
        if self.labels is not None:
            lab = np.empty(len(self.labels), dtype=object)
            lab[:] = [str(v) for v in self.labels]
            object.__setattr__(self, "labels", lab)
        object.__setattr__(self, "data", {k: np.asarray(v) for k, v in self.data.items()})
        for name in ("confidence", "class_id", "labels"):
            _check_len(name, getattr(self, name), n)
        for k, v in self.data.items():
            _check_len(f"data[{k!r}]", v, n)

    # -- constructors -------------------------------------------------------------------------
    @classmethod
    def empty(cls) -> Boxes:
        return cls(np.zeros((0, 4)), np.zeros(0), np.zeros(0, np.int64), np.empty(0, dtype=object))

    @classmethod
    def from_xywh(
        cls,
        xywh: Any,
        confidence: Any = None,
        class_id: Any = None,
        labels: Any = None,
        data: Mapping[str, Any] | None = None,
    ) -> Boxes:
        """From `(n, 4)` `[x, y, w, h]` boxes."""
        return cls(xywh_to_xyxy(xywh), confidence, class_id, labels, dict(data or {}))

    @classmethod
    def from_json(cls, items: Iterable[Mapping[str, Any]], class_names: Sequence[str] | None = None) -> Boxes:
        """From the REST / CLI format `[{"label", "score", "box": [x, y, w, h]}, ...]`.

        `class_names` maps labels to `class_id` (their index); without it `class_id` is None.
        """
        items = list(items)
        if not items:
            return cls.empty()
        xywh = [it["box"] for it in items]
        scores = [float(it.get("score", 1.0)) for it in items]
        labels = [str(it.get("label", "")) for it in items]
        ids = None
        if class_names is not None:
            ids = [list(class_names).index(lab) for lab in labels]
        return cls.from_xywh(xywh, scores, ids, labels)

    @classmethod
    def from_ddd(
        cls,
        regions_xywh: np.ndarray,
        scores: np.ndarray,
        boxes: np.ndarray,
        class_names: Sequence[str],
        score_threshold: float = 0.5,
        nms_iou: float | None = 0.45,
    ) -> Boxes:
        """Decode the deep diver detector (Islam 2021 Ch. 2, 'CNN-based Model for Single Diver Detection').

        Args:
            regions_xywh: `(B, 4)` the `[x, y, w, h]` pixel region each network input was cut from.
            scores: `(B, C)` per-class presence probabilities.
            boxes: `(B, C, 4)` per-class box, normalised `(x1, y1, x2, y2)` of its region.
            class_names: the C class names.
            score_threshold: a class counts in a region when its score is `>= score_threshold`.
            nms_iou: per-class NMS threshold (multi-region mode); None keeps only each class's
                best region (single mode).
        Returns:
            Boxes of every class (class order, best first within a class); widths / heights >= 1 px.
        """
        regions = as_boxes(regions_xywh, "regions")
        scores = np.asarray(scores, np.float64)
        boxes = np.asarray(boxes, np.float64)
        parts = []
        for c, label in enumerate(class_names):
            sel = np.nonzero(scores[:, c] >= score_threshold)[0]
            if not len(sel):
                continue
            r = regions[sel]
            nb = np.clip(boxes[sel, c], 0, 1)
            x1 = r[:, 0] + nb[:, 0] * r[:, 2]
            y1 = r[:, 1] + nb[:, 1] * r[:, 3]
            x2 = r[:, 0] + nb[:, 2] * r[:, 2]
            y2 = r[:, 1] + nb[:, 3] * r[:, 3]
            xywh = np.stack([x1, y1, np.maximum(x2 - x1, 1), np.maximum(y2 - y1, 1)], 1)
            part = cls.from_xywh(xywh, scores[sel, c], np.full(len(sel), c), [label] * len(sel))
            part = (
                part.with_nms(nms_iou)
                if nms_iou is not None
                else part[[int(np.argmax(cast(np.ndarray, part.confidence)))]]
            )
            parts.append(part)
        return cls.merge(parts)

    @classmethod
    def merge(cls, parts: Sequence[Boxes]) -> Boxes:
        """Concatenate (fields missing in any part are dropped; `data` keys must agree)."""
        parts = [p for p in parts if len(p)]
        if not parts:
            return cls.empty()

        def cat(name: str) -> np.ndarray | None:
            vals = [getattr(p, name) for p in parts]
            return None if any(v is None for v in vals) else np.concatenate(vals)

        keys = set(parts[0].data)
        if any(set(p.data) != keys for p in parts):
            raise ValueError("Boxes.merge: parts carry different data keys")
        return cls(
            np.concatenate([p.xyxy for p in parts]),
            cat("confidence"),
            cat("class_id"),
            cat("labels"),
            {k: np.concatenate([p.data[k] for p in parts]) for k in keys},
        )

    # -- views ----------------------------------------------------------------------------------
    def __len__(self) -> int:
        return len(self.xyxy)

    def __getitem__(self, index: Any) -> Boxes:
        """Slice, integer list / array, or boolean mask → new Boxes (an int gives one box)."""
        idx = _index(index)

        def pick(a: np.ndarray | None) -> np.ndarray | None:
            return None if a is None else a[idx]

        return Boxes(
            self.xyxy[idx],
            pick(self.confidence),
            pick(self.class_id),
            pick(self.labels),
            {k: v[idx] for k, v in self.data.items()},
        )

    @property
    def xywh(self) -> np.ndarray:
        return xyxy_to_xywh(self.xyxy)

    @property
    def area(self) -> np.ndarray:
        b = self.xyxy
        return np.clip(b[:, 2] - b[:, 0], 0, None) * np.clip(b[:, 3] - b[:, 1], 0, None)

    def with_nms(self, iou_threshold: float = 0.45, class_agnostic: bool = False) -> Boxes:
        """Greedy NMS (per class unless `class_agnostic` or no `class_id`); kept boxes best first."""
        scores = self.confidence if self.confidence is not None else np.ones(len(self))
        if class_agnostic or self.class_id is None:
            return self[nms_indices(self.xyxy, scores, iou_threshold)]
        keep = [np.nonzero(self.class_id == c)[0] for c in dict.fromkeys(self.class_id.tolist())]
        kept = [k[nms_indices(self.xyxy[k], scores[k], iou_threshold)] for k in keep]
        order = np.concatenate(kept) if kept else np.zeros(0, np.intp)
        return self[order[np.argsort(-scores[order], kind="stable")]]

    def sorted_by_confidence(self, decimals: int | None = None) -> Boxes:
        """Best first (stable); `decimals` compares the scores as rounded for JSON."""
        if self.confidence is None:
            return self
        key = [-(round(float(s), decimals) if decimals is not None else float(s)) for s in self.confidence]
        return self[sorted(range(len(self)), key=lambda i: key[i])]

    # -- output -----------------------------------------------------------------------------------
    def to_json(self, box_decimals: int | None = None, score_decimals: int | None = None) -> list[BoxJSON]:
        """The REST / CLI format: `[{"label", "score", "box": [x, y, w, h]}, ...]` (plain Python types)."""
        xywh = self.xywh
        out: list[BoxJSON] = []
        for i in range(len(self)):
            d: BoxJSON = {}
            if self.labels is not None:
                d["label"] = str(self.labels[i])
            if self.confidence is not None:
                s = float(self.confidence[i])
                d["score"] = round(s, score_decimals) if score_decimals is not None else s
            d["box"] = [round(float(v), box_decimals) if box_decimals is not None else float(v) for v in xywh[i]]
            out.append(d)
        return out


# -- Mask -----------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Mask:
    """A label map with its colours.

    Attributes:
        class_id: `(H, W)` uint8 class indices.
        palette: `(K, 3)` uint8 RGB colour of each class (index = class id).
        names: optional K class names.
    """

    class_id: np.ndarray
    palette: np.ndarray
    names: tuple[str, ...] | None = None

    def __post_init__(self) -> None:
        ids = np.asarray(self.class_id)
        if ids.ndim != 2:
            raise ValueError(f"Mask.class_id: expected shape (H, W), got {ids.shape}")
        if not np.issubdtype(ids.dtype, np.integer):
            raise ValueError(f"Mask.class_id: expected an integer dtype, got {ids.dtype}")
        pal = np.asarray(self.palette, np.uint8)
        if pal.ndim != 2 or pal.shape[1] != 3 or len(pal) < 1:
            raise ValueError(f"Mask.palette: expected shape (K, 3), got {pal.shape}")
        if ids.size and (int(ids.min()) < 0 or int(ids.max()) >= len(pal)):
            raise ValueError(
                f"Mask.class_id: values must lie in 0..{len(pal) - 1}, got {int(ids.min())}..{int(ids.max())}"
            )
        if self.names is not None and len(self.names) != len(pal):
            raise ValueError(f"Mask.names: expected {len(pal)} names (one per palette colour), got {len(self.names)}")
        object.__setattr__(self, "class_id", ids.astype(np.uint8, copy=False))
        object.__setattr__(self, "palette", pal)

    @property
    def shape(self) -> tuple[int, int]:
        return int(self.class_id.shape[0]), int(self.class_id.shape[1])

    def to_rgb(self) -> np.ndarray:
        """`(H, W, 3)` uint8: each pixel's palette colour."""
        return self.palette[self.class_id.astype(np.intp)]

    def shares(self) -> np.ndarray:
        """`(K,)` float64 fraction of pixels of each class (sums to 1 for a non-empty mask)."""
        counts = np.bincount(self.class_id.ravel(), minlength=len(self.palette)).astype(np.float64)
        return counts / max(1, self.class_id.size)


# -- SaliencyMap ----------------------------------------------------------------------------------


def normalize_saliency(raw: Any) -> np.ndarray:
    """Any saliency output → `(H, W)` float32 in [0, 1]: the project's one "is this 8-bit?" rule.

    `(H, W, C)` keeps channel 0; bool → 0/1; integer dtypes are 8-bit (/255); float maps whose
    maximum exceeds 1 are 8-bit values stored as float (/255); the result is clipped to [0, 1].
    """
    a = np.asarray(raw)
    if a.ndim == 3:
        a = a[..., 0]
    if a.ndim != 2:
        raise ValueError(f"saliency map: expected shape (H, W), got {a.shape}")
    if a.dtype == bool:
        return a.astype(np.float32)
    s = a.astype(np.float32)
    if np.issubdtype(a.dtype, np.integer) or (s.size and float(np.nanmax(s)) > 1.0):
        s = s / 255.0
    return np.clip(s, 0.0, 1.0)


@dataclass(frozen=True, eq=False)
class SaliencyMap:
    """Attributes: `map` `(H, W)` float32 in [0, 1] (1 = most salient)."""

    map: np.ndarray

    def __post_init__(self) -> None:
        m = np.asarray(self.map)
        if m.ndim != 2:
            raise ValueError(f"SaliencyMap.map: expected shape (H, W), got {m.shape}")
        if m.dtype != np.float32:
            raise ValueError(f"SaliencyMap.map: expected float32, got {m.dtype} (use SaliencyMap.from_array)")
        if m.size and (float(np.nanmin(m)) < 0.0 or float(np.nanmax(m)) > 1.0):
            raise ValueError("SaliencyMap.map: values must lie in [0, 1] (use SaliencyMap.from_array)")

    @classmethod
    def from_array(cls, raw: Any) -> SaliencyMap:
        """From any model output (float [0, 1], 8-bit, bool, 1- or 3-channel); see `normalize_saliency`."""
        return cls(normalize_saliency(raw))

    @property
    def shape(self) -> tuple[int, int]:
        return int(self.map.shape[0]), int(self.map.shape[1])

    def resized(self, shape: tuple[int, int]) -> SaliencyMap:
        """Bilinear resize to `shape = (H, W)` (same object when the size already matches)."""
        if self.shape == tuple(shape):
            return self
        import cv2

        h, w = shape
        return SaliencyMap(np.clip(cv2.resize(self.map, (w, h), interpolation=cv2.INTER_LINEAR), 0.0, 1.0))

    def to_uint8(self) -> np.ndarray:
        """`(H, W)` uint8 `round(255·s)`."""
        return np.clip(np.rint(self.map * 255.0), 0, 255).astype(np.uint8)


# -- Keypoints ------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Keypoints:
    """Attributes: `xy` `(n, k, 2)` float64 pixels; `visible` `(n, k)` bool; optional `confidence` `(n,)`."""

    xy: np.ndarray
    visible: np.ndarray = None  # type: ignore[assignment]  # None = all visible: an array after __post_init__
    confidence: np.ndarray | None = None

    def __post_init__(self) -> None:
        xy = np.asarray(self.xy, np.float64)
        if xy.ndim != 3 or xy.shape[2] != 2:
            raise ValueError(f"Keypoints.xy: expected shape (n, k, 2), got {xy.shape}")
        vis = np.ones(xy.shape[:2], bool) if self.visible is None else np.asarray(self.visible, bool)
        if vis.shape != xy.shape[:2]:
            raise ValueError(f"Keypoints.visible: expected shape {xy.shape[:2]}, got {vis.shape}")
        object.__setattr__(self, "xy", xy)
        object.__setattr__(self, "visible", vis)
        if self.confidence is not None:
            conf = np.asarray(self.confidence, np.float64).reshape(-1)
            if len(conf) != len(xy):
                raise ValueError(f"Keypoints.confidence: expected length {len(xy)}, got {len(conf)}")
            object.__setattr__(self, "confidence", conf)

    @classmethod
    def from_openpose(cls, kp: Any) -> Keypoints:
        """From `(n, k, 2)` with `(-1, -1)` for joints that are not visible (the OpenPose convention)."""
        xy = np.asarray(kp, np.float64)
        return cls(xy, ~np.all(xy == -1, axis=-1))

    def __len__(self) -> int:
        return len(self.xy)

    def __getitem__(self, index: Any) -> Keypoints:
        idx = _index(index)
        return Keypoints(self.xy[idx], self.visible[idx], None if self.confidence is None else self.confidence[idx])

    def to_json(self, decimals: int | None = None) -> list[KeypointsJSON]:
        """`[{"keypoints": [[x, y] | None, ...], "score"?}]`, invisible joints as None."""
        out = []
        for i in range(len(self)):
            pts = [
                [round(float(x), decimals) if decimals is not None else float(x) for x in p] if v else None
                for p, v in zip(self.xy[i], self.visible[i])
            ]
            d: KeypointsJSON = {"keypoints": pts}
            if self.confidence is not None:
                d["score"] = float(self.confidence[i])
            out.append(d)
        return out
