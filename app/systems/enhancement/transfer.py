"""Full-resolution output from one network-size inference: an edge-aware colour transfer.

The enhancer runs once on the frame resized to its own input size (256² for FUnIE-GAN, Ch. 5 of the
dissertation: the generator is a 256² fully-convolutional network). Its correction is carried to full
resolution with a learned-free, per-pixel local *affine colour model* — the colour-guide guided filter of
He, Sun & Tang ("Guided Image Filtering", TPAMI 2013, eq. 14–16) in its fast form (He & Sun, "Fast
Guided Filter", 2015): in every window the network output ``q`` is fitted as ``q ≈ A·I + b`` from the
network's own low-resolution input ``I`` (``A`` a 3×3 matrix, ``b`` a 3-vector, ridge ``eps``), the
coefficients are averaged over the windows that cover each pixel, up-sampled bilinearly and applied to the
full-resolution frame. Edges stay the frame's own (the model is applied to full-res pixels, not
interpolated outputs), colours follow the network.

Cost at 640×480: one 256² network run instead of six overlapping tiles, plus the fit (at 128², box
filters) and, per full-res pixel, 12 bilinear coefficient planes and 9 fused multiply-adds on float32
planes straight from the uint8 frame (`apply_affine_u8`): 12 ms of CPU per frame on 2 heavily loaded
AVX2 cores, 2.2× less than the float-frame version it replaced (26 ms, same frames, interleaved). Quality on the
real-dev references at full size (FUnIE-GAN, `transfer_quality`): UFO-120 640×480 24.52 dB vs 23.15 dB
tiled (the network sees the whole scene), EUVP ×2.5 20.51 vs 20.52 dB.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

#: defaults fitted on the real-dev UFO-120 / EUVP frames (see `seascope bench live`, "transfer")
DEFAULT_RADIUS = 4  # pixels at the fitting size (half the network size: 128² for FUnIE-GAN)
DEFAULT_EPS = 1e-3
DEFAULT_FIT_SCALE = 0.5


@dataclass(frozen=True)
class AffineField:
    """Per-pixel affine colour model at low resolution, planar: ``out_c = Σ_i A[c, i]·in_i + b[c]``."""

    A: np.ndarray  # (3, 3, h, w) float32
    b: np.ndarray  # (3, h, w) float32


def _box(x: np.ndarray, r: int) -> np.ndarray:
    return cv2.boxFilter(x, -1, (2 * r + 1, 2 * r + 1), normalize=True, borderType=cv2.BORDER_REFLECT)


def _inv_sym3(c: dict) -> dict:
    """Inverse of a field of symmetric positive-definite 3×3 matrices given by planes ``c[(i, j)]``, i ≤ j."""
    a, b, cc = c[0, 0], c[0, 1], c[0, 2]
    d, e, f = c[1, 1], c[1, 2], c[2, 2]
    i00, i01, i02 = d * f - e * e, cc * e - b * f, b * e - cc * d
    i11, i12, i22 = a * f - cc * cc, b * cc - a * e, a * d - b * b
    rdet = 1.0 / (a * i00 + b * i01 + cc * i02)
    inv = {(0, 0): i00, (0, 1): i01, (0, 2): i02, (1, 1): i11, (1, 2): i12, (2, 2): i22}
    out = {k: v * rdet for k, v in inv.items()}
    for i, j in list(out):
        out[j, i] = out[i, j]
    return out


def fit_affine(
    guide: np.ndarray, target: np.ndarray, radius: int = DEFAULT_RADIUS, eps: float = DEFAULT_EPS
) -> AffineField:
    """Fit ``target ≈ A·guide + b`` in every (2r+1)² window (He et al. 2013, colour guide, eq. 14–15)
    and average the coefficients over overlapping windows (eq. 16). Both images ``(h, w, 3)`` float32
    in [0, 1], same size."""
    if guide.shape != target.shape or guide.ndim != 3 or guide.shape[2] != 3:
        raise ValueError(f"guide {guide.shape} and target {target.shape} must both be (h, w, 3)")
    I = [np.ascontiguousarray(guide[..., i], np.float32) for i in range(3)]  # noqa: E741 - the guide I of He et al.
    P = [np.ascontiguousarray(target[..., c], np.float32) for c in range(3)]
    r = int(radius)
    mI = [_box(v, r) for v in I]
    mP = [_box(v, r) for v in P]
    cov = {(i, j): _box(I[i] * I[j], r) - mI[i] * mI[j] for i in range(3) for j in range(i, 3)}
    for i in range(3):
        cov[i, i] += np.float32(eps)
    cross = {(i, c): _box(I[i] * P[c], r) - mI[i] * mP[c] for i in range(3) for c in range(3)}
    inv = _inv_sym3(cov)
    h, w = I[0].shape
    A = np.empty((3, 3, h, w), np.float32)
    b = np.empty((3, h, w), np.float32)
    for c in range(3):
        bc = mP[c].copy()
        for i in range(3):
            a_ci = inv[i, 0] * cross[0, c] + inv[i, 1] * cross[1, c] + inv[i, 2] * cross[2, c]
            bc -= a_ci * mI[i]
            A[c, i] = _box(a_ci, r)
        b[c] = _box(bc, r)
    return AffineField(A, b)


def _up(plane: np.ndarray, H: int, W: int) -> np.ndarray:
    h, w = plane.shape
    return plane.copy() if (h, w) == (H, W) else cv2.resize(plane, (W, H), interpolation=cv2.INTER_LINEAR)


def _apply_planes(field: AffineField, x: list[np.ndarray], b_scale: float) -> list[np.ndarray]:
    """``out_c = up(b_c)·b_scale + Σ_i up(A_ci)·x_i`` on float32 planes: one bilinear up-sampling per
    coefficient plane and one fused multiply-add (`cv2.accumulateProduct`) per term, in place, so no
    full-size temporaries beyond the up-sampled plane (He & Sun 2015: the only full-res work)."""
    H, W = x[0].shape
    outs = []
    for c in range(3):
        acc = _up(field.b[c] * np.float32(b_scale) if b_scale != 1.0 else field.b[c], H, W)
        for i in range(3):
            cv2.accumulateProduct(_up(field.A[c, i], H, W), x[i], acc)
        outs.append(acc)
    return outs


def apply_affine(field: AffineField, image: np.ndarray) -> np.ndarray:
    """Up-sample the coefficients bilinearly to `image`'s size and apply them: ``(H, W, 3)`` float32."""
    x = [np.ascontiguousarray(p, np.float32) for p in cv2.split(np.asarray(image, np.float32))]
    return cv2.merge(_apply_planes(field, x, 1.0))


def apply_affine_u8(field: AffineField, image: np.ndarray) -> np.ndarray:
    """`apply_affine` for a ``(H, W, 3)`` uint8 frame in [0, 255] (the fit in [0, 1]): ``A`` is
    scale-free, ``b`` is scaled by 255, and each plane is rounded and saturated to uint8 by OpenCV —
    the same result as ``clip(rint(255·apply_affine(field, image / 255)))`` up to 1 LSB of float
    rounding, without the full-size float frame and its four extra passes."""
    x = [p.astype(np.float32) for p in cv2.split(image)]
    outs = _apply_planes(field, x, 255.0)
    return cv2.merge([cv2.convertScaleAbs(cv2.max(p, 0.0)) for p in outs])


def transfer(
    full: np.ndarray,
    low_in: np.ndarray,
    low_out: np.ndarray,
    radius: int = DEFAULT_RADIUS,
    eps: float = DEFAULT_EPS,
    fit_scale: float = DEFAULT_FIT_SCALE,
) -> np.ndarray:
    """Carry the low-resolution correction ``low_in → low_out`` to the full-resolution frame ``full``.

    ``full``, ``low_in`` and ``low_out`` are ``(·, ·, 3)`` uint8 RGB (``low_in`` is the frame as the
    network saw it, ``low_out`` the network's output at the same size). The model is fitted at
    ``fit_scale`` × the network size (the coefficients are smooth: 0.5 cost 0.01 dB on the real-dev
    frames and a quarter of the fitting time), `radius` in pixels of that fitting size. Returns
    ``(H, W, 3)`` uint8.
    """
    if low_in.shape != low_out.shape:
        raise ValueError(f"low_in {low_in.shape} and low_out {low_out.shape} must have the same size")
    if fit_scale != 1.0:
        h, w = low_in.shape[:2]
        size = (max(8, round(w * fit_scale)), max(8, round(h * fit_scale)))
        low_in = cv2.resize(low_in, size, interpolation=cv2.INTER_AREA)
        low_out = cv2.resize(low_out, size, interpolation=cv2.INTER_AREA)
    scale = np.float32(1.0 / 255.0)
    fld = fit_affine(low_in.astype(np.float32) * scale, low_out.astype(np.float32) * scale, radius, eps)
    return apply_affine_u8(fld, np.ascontiguousarray(full, np.uint8))
