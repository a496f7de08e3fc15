"""Automatic RoI selection from a saliency map (Ch. 6 'Operational Feasibility & Design Choices':
density-gradient estimation by mean-shift on the saliency map, Comaniciu & Meer 1999; plus a
contour-based variant).

`meanshift_rois`: weighted mean-shift of salient pixels (weights = saliency) with a flat kernel
of radius `bandwidth`, started on a grid; converged modes are merged within `bandwidth / 2`, and
each mode's RoI is the bounding box of the salient pixels that converged to it.
`contour_rois`: threshold (mean + k·std, or Otsu), external contours, boxes above a minimum area.
Boxes are `(x, y, w, h)` in map pixels, sorted by saliency mass (largest first).
"""

from __future__ import annotations

import cv2
import numpy as np


def _salient_points(sal: np.ndarray, thr: float, max_points: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    ys, xs = np.nonzero(sal >= thr)
    w = sal[ys, xs].astype(np.float64)
    pts = np.stack([xs, ys], axis=1).astype(np.float64)
    if len(pts) > max_points:
        idx = np.random.default_rng(seed).choice(len(pts), max_points, replace=False, p=w / w.sum())
        pts, w = pts[idx], np.ones(max_points)
    return pts, w


def meanshift_rois(
    sal: np.ndarray,
    bandwidth: float | None = None,
    thr: float = 0.5,
    max_rois: int = 5,
    min_area: int = 64,
    max_points: int = 4000,
    iters: int = 30,
) -> list[tuple[int, int, int, int]]:
    """RoIs around the modes of the saliency density (see module docstring). `sal` in [0, 1]."""
    h, w = sal.shape
    bw = float(bandwidth or max(8.0, 0.15 * max(h, w)))
    pts, wts = _salient_points(sal, thr, max_points)
    if len(pts) == 0:
        return []
    gy, gx = np.mgrid[bw / 2 : h : bw, bw / 2 : w : bw]
    modes = np.stack([gx.ravel(), gy.ravel()], axis=1)
    for _ in range(iters):
        d2 = ((modes[:, None, :] - pts[None, :, :]) ** 2).sum(-1)
        k = (d2 <= bw * bw) * wts[None, :]
        mass = k.sum(1)
        keep = mass > 0
        modes, k, mass = modes[keep], k[keep], mass[keep]
        new = (k @ pts) / mass[:, None]
        if np.abs(new - modes).max(initial=0) < 0.5:
            modes = new
            break
        modes = new
    merged: list[np.ndarray] = []
    for m in modes[np.argsort(-mass)]:
        if all(np.linalg.norm(m - q) > bw / 2 for q in merged):
            merged.append(m)
    centers = np.array(merged)
    owner = np.argmin(((pts[:, None, :] - centers[None]) ** 2).sum(-1), axis=1)
    boxes = []
    for j in range(len(centers)):
        p = pts[owner == j]
        if len(p) == 0:
            continue
        x0, y0 = p.min(0)
        x1, y1 = p.max(0)
        bx = (int(x0), int(y0), int(x1 - x0 + 1), int(y1 - y0 + 1))
        if bx[2] * bx[3] >= min_area:
            boxes.append((float(wts[owner == j].sum()), bx))
    return [b for _, b in sorted(boxes, key=lambda t: -t[0])[:max_rois]]


def contour_rois(
    sal: np.ndarray, k: float = 1.0, otsu: bool = False, min_area: int = 64, max_rois: int = 5
) -> list[tuple[int, int, int, int]]:
    """Bounding boxes of external contours of the thresholded map, largest saliency mass first."""
    s8 = np.clip(sal * 255.0, 0, 255).astype(np.uint8)
    if otsu:
        _, mask = cv2.threshold(s8, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    else:
        thr = float(s8.mean() + k * s8.std())
        mask = (s8 >= thr).astype(np.uint8) * 255
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    boxes = []
    for c in contours:
        x, y, w, h = cv2.boundingRect(c)
        if w * h >= min_area:
            boxes.append((float(sal[y : y + h, x : x + w].sum()), (x, y, w, h)))
    return [b for _, b in sorted(boxes, key=lambda t: -t[0])[:max_rois]]
