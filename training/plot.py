"""A small cv2 line plot (matplotlib is not a dependency): loss curves → PNG."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

COLOURS = [(31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189), (140, 86, 75)]


def _smooth(v: np.ndarray, k: int) -> np.ndarray:
    if len(v) < k or k <= 1:
        return v
    c = np.cumsum(np.insert(v, 0, 0.0))
    s = (c[k:] - c[:-k]) / k
    return np.concatenate([v[: k - 1], s])


def line_plot(
    path: str | Path,
    series: dict[str, tuple[list[float], list[float]]],
    title: str = "",
    log_y: bool = False,
    size: tuple[int, int] = (900, 420),
    smooth: int = 1,
) -> Path:
    """Draw `series` {name: (x, y)} as lines with axes, ticks and a legend; write a PNG."""
    w, h = size
    img = np.full((h, w, 3), 255, np.uint8)
    left, right, top, bottom = 70, 20, 30, 40
    pts = {k: (np.asarray(x, float), np.asarray(y, float)) for k, (x, y) in series.items() if len(x)}
    if pts:
        xs = np.concatenate([p[0] for p in pts.values()])
        ys = np.concatenate([_smooth(p[1], smooth) for p in pts.values()])
        ys = ys[np.isfinite(ys)]
        if log_y:
            ys = np.log10(np.clip(ys, 1e-8, None))
        x0, x1 = float(xs.min()), float(max(xs.max(), xs.min() + 1))
        y0, y1 = (float(np.percentile(ys, 1)), float(np.percentile(ys, 99.5))) if len(ys) else (0.0, 1.0)
        if y1 - y0 < 1e-9:
            y1 = y0 + 1.0

        def px(x, y):
            return (
                int(left + (x - x0) / (x1 - x0) * (w - left - right)),
                int(h - bottom - (np.clip(y, y0, y1) - y0) / (y1 - y0) * (h - top - bottom)),
            )

        cv2.rectangle(img, (left, top), (w - right, h - bottom), (0, 0, 0), 1)
        for t in np.linspace(y0, y1, 5):
            p = px(x0, t)
            lab = f"{10**t:.3g}" if log_y else f"{t:.3g}"
            cv2.putText(img, lab, (5, p[1] + 4), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 1, cv2.LINE_AA)
            cv2.line(img, (left, p[1]), (w - right, p[1]), (225, 225, 225), 1)
        for t in np.linspace(x0, x1, 6):
            p = px(t, y0)
            cv2.putText(
                img, f"{t:.0f}", (p[0] - 12, h - bottom + 16), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 1, cv2.LINE_AA
            )
        for i, (name, (x, y)) in enumerate(pts.items()):
            y = _smooth(y, smooth)
            if log_y:
                y = np.log10(np.clip(y, 1e-8, None))
            col = COLOURS[i % len(COLOURS)][::-1]
            poly = np.array([px(a, b) for a, b in zip(x, y) if np.isfinite(b)], np.int32)
            if len(poly) > 1:
                cv2.polylines(img, [poly], False, col, 1, cv2.LINE_AA)
            elif len(poly) == 1:
                cv2.circle(img, tuple(poly[0]), 3, col, -1)
            cv2.putText(
                img, name, (w - right - 170, top + 16 + 16 * i), cv2.FONT_HERSHEY_SIMPLEX, 0.45, col, 1, cv2.LINE_AA
            )
    cv2.putText(img, title, (left, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
    cv2.putText(img, "step", (w // 2, h - 8), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1, cv2.LINE_AA)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), img)
    return path
