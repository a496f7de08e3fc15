"""Mixed-Domain Periodic Motion (MDPM) tracker (Islam & Sattar, ICRA 2017; dissertation Ch. 2 §2.3,
Appendix A.1) — pure numpy.

Model, as published:
- each frame is split into M non-overlapping windows (default 30×30 px; the grid covers
  `H // wh` rows × `W // ww` columns, the right/bottom remainder is ignored); a window's intensity
  I(w) is the mean of the Gaussian-filtered grey image over the window (σ = `sigma` px);
- HMM: hidden state G_t = the window holding the flippers; evidence
  P(e_t | G_t = w) = 1 − ε if I(w) ∈ R, else ε (ε = 0.1); R is an intensity range `[lo, hi]`
  (8-bit grey levels) or `"auto"`, and an optional colour range in RGB or HSV (window means of the
  blurred image; both must hold when given);
- transitions P(G_{t+1} = j | G_t = i) ∝ 1 / Dist(w_j, w_i), Dist = 1 + the Euclidean distance of
  the window centres in window units (the 1 + keeps the self-transition finite). One constant Z
  (the largest row sum) normalises every row, so the self-transition has the same probability in
  every window (per-row normalisation would favour border windows, which have fewer neighbours,
  and bias the DP towards the image edges); rows near the border are sub-stochastic = the
  flippers may leave the view. `max_jump` (windows, default 4; 0 = the full dense kernel)
  zeroes transitions farther than that — flippers do not cross 4 windows (120 px) in one frame,
  and the truncated kernel turns the update into sparse predecessor lists, O(M·K·p) instead of
  O(M²·p) (VGA: ≈ 80 ms instead of ≈ 850 ms per frame on this CPU), same results where the
  dropped transitions would not have won;
- dynamic programming of μ*(T) = argmax P(G_0:T | e_0:T) by the recursion of Appendix A.1, keeping
  the **p most likely sequences** (list Viterbi: the p best partial paths ending in each window;
  the pool μ*(T, p) is the p best over all end windows). The table is updated once per frame,
  O(M²·p) (O(M²) per kept rank), in the log domain, re-normalised every frame;
- pool size p (not given in the dissertation; default 64 here): with R = "auto" dozens of windows
  (the whole diver, rocks, reef) share the best likelihood, and a pool smaller than that lets
  tie-breaking, not the flippers, decide what survives the pruning — on the synthetic VGA
  evaluation clips p = 16 gave 23 % correct detections, p = 64 76 % (`seascope bench follow`);
- frequency-domain validation: for each pool trajectory v the intensity vector x_v (the window
  intensities along v over the last T frames, T = slide-size, default 15) is mean-removed and
  transformed with an FFT of length `nfft` ≥ T (a zero-padded DFT = the DTFT sampled on nfft
  points); frequencies k·fps/nfft use the footage's true frame rate;
- the trajectory with the largest amplitude in the 1–2 Hz band wins (near-ties within 3 % go to
  the more likely sequence); detection when that amplitude exceeds δ (default 75). The box is the
  winner's window in the current frame.

**Amplitude normalisation (what δ means).** amplitude[k] = |X[k]| · 15 / Σw with X the DFT of the
mean-removed 8-bit intensity vector times a taper w and no 1/N factor — without taper (`taper`
= "none", Σw = T) the raw DFT magnitude rescaled to the published slide-size T = 15. The default
taper is a Hann window (Σw ≈ T/2, compensated): without it, a trajectory that hops onto a window
of different brightness in its last frame has a step in x_v whose spectral leakage into 1–2 Hz
beats a genuine flipper oscillation. Before the taper the intensity vector is de-trended (least-
squares line removed; `detrend` = "mean" keeps only the published mean removal): with T = 15 at
10 fps the frequency resolution is 0.67 Hz, and slow intensity drifts from camera / diver motion
would otherwise leak into the 1 Hz bin. A sinusoidal intensity oscillation of peak amplitude a
grey levels at a band frequency gives ≈ 7.5·a (a little less after de-trending), so δ = 75 ⇔ a flipper
window whose mean intensity swings by about ±10 grey levels. (The dissertation gives δ = 75 without its
normalisation; 8-bit intensities and an unnormalised DFT at T = 15 is the reading under which 75 is a
plausible threshold.)

**R = "auto"** (default here, a configuration choice): the published R encodes prior knowledge of
the flippers' colour against the water. With no such prior, "auto" puts a window in R when its
intensity departs from its local background — the median over the `auto_size`×`auto_size`
neighbouring windows — by more than `auto_k` × the frame's median absolute deviation of those
departures (at least `auto_min` grey levels), i.e. "stands out from the water / seabed around
it" (a global water level fails when the seabed fills half the view). Give
`intensity_range=[lo, hi]` to use a fixed range as in the paper.

**Likely sequences only.** A pool trajectory whose windows are in R in fewer than `min_in_range`
(default 1.0, i.e. all) of its T frames is an unlikely state sequence (its evidence is mostly ε); it is
dropped before the frequency test, so a frame where nothing stands out yields no detection.

Bootstrapping: the first T frames fill the table; from frame T−1 on, a detection is made at every
frame (sliding window). `score` = min(1, amplitude / (2δ)), so score ≥ 0.5 ⇔ detected.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np

NEG = -1e30


@dataclass
class MDPMConfig:
    window: tuple[int, int] = (30, 30)  #: (width, height) px
    slide: int = 15  #: T
    epsilon: float = 0.1
    intensity_range: Any = "auto"  #: "auto" or (lo, hi) grey levels
    color_range: dict | None = None  #: {"space": "rgb"|"hsv", "lo": [..3], "hi": [..3]} (OpenCV HSV: H 0-179)
    pool: int = 64  #: p
    delta: float = 75.0
    band: tuple[float, float] = (1.0, 2.0)
    nfft: int = 64
    sigma: float = 2.0
    taper: str = "hann"  #: "hann" | "none"
    detrend: str = "linear"  #: "linear" | "mean"
    max_jump: float = 4.0  #: windows; 0 = the full (dense) kernel
    auto_k: float = 2.5
    auto_min: float = 6.0
    auto_size: int = 5  #: neighbourhood (windows) of the local background median for R = "auto"
    min_in_range: float = 1.0  #: fraction of a pool trajectory's windows that must be in R

    def __post_init__(self) -> None:
        ww, wh = (int(v) for v in self.window)
        if ww < 2 or wh < 2:
            raise ValueError("window must be at least 2×2 px")
        self.window = (ww, wh)
        if int(self.slide) < 4:
            raise ValueError("slide (T) must be >= 4")
        self.slide = int(self.slide)
        if not 0.0 < float(self.epsilon) < 0.5:
            raise ValueError("epsilon must be in (0, 0.5)")
        if int(self.pool) < 1:
            raise ValueError("pool (p) must be >= 1")
        self.pool = int(self.pool)
        self.nfft = max(int(self.nfft), self.slide)
        if isinstance(self.intensity_range, str):
            if self.intensity_range != "auto":
                raise ValueError("intensity_range must be 'auto' or [lo, hi]")
        else:
            lo, hi = (float(v) for v in self.intensity_range)
            if hi < lo:
                raise ValueError("intensity_range: hi < lo")
            self.intensity_range = (lo, hi)
        if self.color_range:
            cr = dict(self.color_range)
            if str(cr.get("space", "rgb")).lower() not in ("rgb", "hsv"):
                raise ValueError("color_range.space must be 'rgb' or 'hsv'")
            if len(cr.get("lo", ())) != 3 or len(cr.get("hi", ())) != 3:
                raise ValueError("color_range needs 3-element 'lo' and 'hi'")
            self.color_range = cr
        b0, b1 = (float(v) for v in self.band)
        if not 0 <= b0 < b1:
            raise ValueError("band must be (lo, hi) Hz with lo < hi")
        self.band = (b0, b1)
        if self.detrend not in ("linear", "mean"):
            raise ValueError("detrend must be 'linear' or 'mean'")
        if self.taper not in ("hann", "none"):
            raise ValueError("taper must be 'hann' or 'none'")


# -- pure functions --------------------------------------------------------------------------------


def grid_shape(image_hw: tuple[int, int], window: tuple[int, int]) -> tuple[int, int]:
    """(rows, cols) of non-overlapping `window` = (w, h) windows in an image of (H, W)."""
    H, W = image_hw
    ww, wh = window
    rows, cols = H // wh, W // ww
    if rows < 1 or cols < 1:
        raise ValueError(f"image {W}×{H} is smaller than one {ww}×{wh} window")
    return rows, cols


def window_means(image: np.ndarray, window: tuple[int, int], sigma: float = 2.0) -> tuple[np.ndarray, np.ndarray]:
    """Gaussian-filtered window means.

    Args:
        image: `(H, W, 3) uint8 RGB`.
    Returns:
        `(M,) float32` grey intensities and `(M, 3) float32` RGB means, row-major window order.
    """
    ww, wh = window
    rows, cols = grid_shape(image.shape[:2], window)
    img = np.ascontiguousarray(image[: rows * wh, : cols * ww])
    if sigma > 0:
        img = cv2.GaussianBlur(img.astype(np.float32), (0, 0), float(sigma))
    else:
        img = img.astype(np.float32)
    # INTER_AREA on an exact integer down-scale = the block means
    rgb = cv2.resize(img, (cols, rows), interpolation=cv2.INTER_AREA).reshape(-1, 3)
    grey = rgb @ np.array([0.299, 0.587, 0.114], np.float32)
    return grey.astype(np.float32), rgb.astype(np.float32)


def window_boxes(rows: int, cols: int, window: tuple[int, int]) -> np.ndarray:
    """`(M, 4)` [x, y, w, h] of every window."""
    ww, wh = window
    r, c = np.divmod(np.arange(rows * cols), cols)
    return np.stack([c * ww, r * wh, np.full_like(r, ww), np.full_like(r, wh)], 1).astype(np.float64)


def transition_log_matrix(rows: int, cols: int, max_jump: float = 0.0) -> np.ndarray:
    """`(M, M)` log P(G_{t+1}=j | G_t=i) ∝ 1 / (1 + |c_i − c_j|) (window units), one normaliser for all rows
    (that of the full, untruncated kernel, so truncation only removes far transitions)."""
    r, c = np.divmod(np.arange(rows * cols), cols)
    d = np.hypot(r[:, None] - r[None, :], c[:, None] - c[None, :])
    A = 1.0 / (1.0 + d)
    A /= A.sum(1).max()
    if max_jump > 0:
        A[d > max_jump] = 0.0
    with np.errstate(divide="ignore"):
        return np.where(A > 0, np.log(A), NEG)


def local_median(g: np.ndarray, size: int) -> np.ndarray:
    """Median over a `size`×`size` neighbourhood of a `(rows, cols)` grid (edges replicated)."""
    r = max(1, int(size)) // 2
    pad = np.pad(g, r, mode="edge")
    win = np.lib.stride_tricks.sliding_window_view(pad, (2 * r + 1, 2 * r + 1))
    return np.median(win.reshape(*g.shape, -1), axis=-1)


def neighbour_table(log_A: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Predecessor lists of a (truncated) transition matrix: `(nbr (M, K) int, log_a (M, K))` with
    nbr[j] = the windows i with A[i, j] > 0 (padded with j itself at probability 0)."""
    M = log_A.shape[0]
    valid = log_A > NEG / 2
    K = int(valid.sum(0).max())
    nbr = np.tile(np.arange(M)[:, None], (1, K))
    la = np.full((M, K), NEG)
    for j in range(M):
        idx = np.nonzero(valid[:, j])[0]
        nbr[j, : len(idx)] = idx
        la[j, : len(idx)] = log_A[idx, j]
    return nbr, la


def in_range(grey: np.ndarray, rgb: np.ndarray, cfg: MDPMConfig, grid: tuple[int, int] | None = None) -> np.ndarray:
    """`(M,) bool`: I(w) ∈ R (and the window colour in the colour range when one is given)."""
    if cfg.intensity_range == "auto":
        if grid is None:
            raise ValueError("intensity_range 'auto' needs the window grid (rows, cols)")
        g = grey.reshape(grid)
        dev = np.abs(g - local_median(g, cfg.auto_size)).ravel()
        mad = float(np.median(dev)) * 1.4826
        ok = dev > max(cfg.auto_k * mad, cfg.auto_min)
    else:
        lo, hi = cfg.intensity_range
        ok = (grey >= lo) & (grey <= hi)
    if cfg.color_range:
        cr = cfg.color_range
        vals = rgb
        if str(cr.get("space", "rgb")).lower() == "hsv":
            vals = cv2.cvtColor(np.clip(rgb, 0, 255).astype(np.uint8)[None], cv2.COLOR_RGB2HSV)[0].astype(np.float32)
        lo, hi = np.asarray(cr["lo"], np.float32), np.asarray(cr["hi"], np.float32)
        ok &= np.all((vals >= lo) & (vals <= hi), axis=1)
    return ok


def log_evidence(ok: np.ndarray, epsilon: float) -> np.ndarray:
    """log P(e | G = w): log(1 − ε) inside R, log ε outside."""
    return np.asarray(np.where(ok, np.log1p(-epsilon), np.log(epsilon)))


def kbest_step(
    scores: np.ndarray, paths: np.ndarray, log_A: np.ndarray, log_ev: np.ndarray, p: int
) -> tuple[np.ndarray, np.ndarray]:
    """One step of the p-best recursion of μ*(T) (Appendix A.1, list-Viterbi form).

    Args:
        scores: `(M, p)` log-probabilities of the p best paths ending in each window (NEG = none).
        paths: `(M, p, L)` their last L states (int, −1 = before the start).
        log_A: `(M, M)` log transitions (from, to). log_ev: `(M,)` log evidence of the new frame.
    Returns:
        new `(scores, paths)` after appending the frame: for every window j the p best of
        scores[i, r] + log A[i, j] over (i, r), plus log_ev[j].
    """
    M = scores.shape[0]
    if isinstance(log_A, tuple):  # sparse predecessor lists (max_jump > 0): O(M·K·p)
        nbr, la = log_A
        K = nbr.shape[1]
        cand = (scores[nbr] + la[:, :, None]).reshape(M, K * p)  # (j, k·p + r)
        kp = min(p, K * p)
        top = (
            np.argpartition(-cand, kp - 1, axis=1)[:, :kp]
            if K * p > kp
            else np.broadcast_to(np.arange(K * p), (M, K * p))
        )
        vals = np.take_along_axis(cand, top, 1)
        order = np.argsort(-vals, axis=1, kind="stable")
        top = np.take_along_axis(top, order, 1)
        vals = np.take_along_axis(vals, order, 1)
        if kp < p:
            top = np.pad(top, ((0, 0), (0, p - kp)))
            vals = np.pad(vals, ((0, 0), (0, p - kp)), constant_values=NEG)
        k_idx, prev_r = np.divmod(top, p)
        prev_i = np.take_along_axis(nbr, k_idx, 1)
        new_scores = np.where(vals <= NEG / 2, NEG, vals + log_ev[:, None])
        new_paths = np.empty_like(paths)
        new_paths[:, :, :-1] = paths[prev_i, prev_r, 1:]
        new_paths[:, :, -1] = np.arange(M)[:, None]
        return new_scores, new_paths
    cand = (scores[:, :, None] + log_A[:, None, :]).reshape(M * p, M)  # (i·p + r, j)
    if M * p > p:
        top = np.argpartition(-cand, p - 1, axis=0)[:p]  # (p, M) unsorted best
    else:
        top = np.broadcast_to(np.arange(M * p)[:, None], (M * p, M))
    vals = np.take_along_axis(cand, top, 0)
    order = np.argsort(-vals, axis=0, kind="stable")
    top = np.take_along_axis(top, order, 0)
    vals = np.take_along_axis(vals, order, 0)
    prev_i, prev_r = np.divmod(top, p)  # (p, M)
    new_scores = (vals + log_ev[None, :]).T  # (M, p)
    new_scores = np.where(vals.T <= NEG / 2, NEG, new_scores)
    new_paths = np.empty_like(paths)
    new_paths[:, :, :-1] = paths[prev_i.T, prev_r.T, 1:]
    new_paths[:, :, -1] = np.arange(M)[:, None]
    return new_scores, new_paths


def init_table(log_ev: np.ndarray, p: int, length: int) -> tuple[np.ndarray, np.ndarray]:
    """Table after the first frame: uniform prior × evidence, one path per window."""
    M = log_ev.shape[0]
    scores = np.full((M, p), NEG)
    scores[:, 0] = np.log(1.0 / M) + log_ev
    paths = np.full((M, p, length), -1, np.int64)
    paths[:, :, -1] = np.arange(M)[:, None]
    return scores, paths


def mu_star(log_ev_seq: np.ndarray, log_A: np.ndarray, p: int) -> tuple[np.ndarray, np.ndarray]:
    """The p most likely state sequences μ*(T, p) for evidence `(T, M)`: `(paths (p, T), log-probs (p,))`,
    best first (batch form of the recursion; the tracker runs the same step once per frame)."""
    T = log_ev_seq.shape[0]
    scores, paths = init_table(log_ev_seq[0], p, T)
    for t in range(1, T):
        scores, paths = kbest_step(scores, paths, log_A, log_ev_seq[t], p)
    return pool_of(scores, paths, p)


def pool_of(scores: np.ndarray, paths: np.ndarray, p: int) -> tuple[np.ndarray, np.ndarray]:
    """μ*(T, p): the p most likely *distinct* trajectories (over the kept L steps), best first.

    The online table ranks whole histories; two histories that differ only before the last L
    frames give the same trajectory vector, so duplicates are dropped (keeping the better one)."""
    flat = scores.ravel()
    order = np.argsort(-flat, kind="stable")
    order = order[flat[order] > NEG / 2]
    P = paths.reshape(-1, paths.shape[-1])[order]
    weights = np.random.default_rng(12345).integers(1, 2**61, P.shape[-1], dtype=np.int64)
    key = (P + 1) @ weights  # wrapping int64 hash of each trajectory
    _, first = np.unique(key, return_index=True)
    keep = np.sort(first)[:p]
    return P[keep], flat[order][keep]


def band_spectrum(
    x: np.ndarray, fps: float, nfft: int, band: tuple[float, float], taper: str = "hann", detrend: str = "linear"
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Amplitude spectra of intensity vectors.

    Args:
        x: `(n, T)` intensity vectors (grey levels). fps: true frame rate. nfft: DFT length ≥ T.
    Returns:
        `(freqs (K,), amplitudes (n, K), band_peak (n,))` with amplitudes = |DFT(w·(x − mean))| · 15 / Σw
        (w = Hann taper or 1; see the module docstring) and band_peak the maximum over the band.
    """
    T = x.shape[-1]
    w = np.hanning(T + 2)[1:-1] if taper == "hann" else np.ones(T)
    x = x - x.mean(-1, keepdims=True)
    if detrend == "linear":  # least-squares line removed: slow drifts (camera motion) leak into 1 Hz at T = 15
        t = np.arange(T) - (T - 1) / 2.0
        x = x - np.outer(x @ t / (t @ t), t) if x.ndim == 2 else x - (x @ t / (t @ t)) * t
    X = np.fft.rfft(x * w, n=nfft, axis=-1)
    amp = np.abs(X) * (15.0 / w.sum())
    freqs = np.fft.rfftfreq(nfft, d=1.0 / fps)
    m = (freqs >= band[0] - 1e-9) & (freqs <= band[1] + 1e-9)
    peak = amp[:, m].max(-1) if m.any() else np.zeros(len(x))
    return freqs, amp, peak


# -- the tracker ---------------------------------------------------------------------------------


@dataclass
class MDPMTracker:
    """Stateful MDPM over a frame sequence: `step(image, fps, index)` per frame."""

    cfg: MDPMConfig = field(default_factory=MDPMConfig)

    def __post_init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        self.shape: tuple[int, int] | None = None
        self.n = 0
        # arrays set by _setup / step (None before the first frame); log_A is the (M, M) matrix or its neighbour table
        self.scores: Any = None
        self.paths: Any = None
        self.log_A: Any = None
        self.boxes: Any = None
        self.hist: Any = None  # (T, M) intensities, chronological ring
        self.frames: list[int] = []

    def _setup(self, hw: tuple[int, int]) -> None:
        rows, cols = grid_shape(hw, self.cfg.window)
        self.shape = hw
        self.grid = (rows, cols)
        self.log_A = transition_log_matrix(rows, cols, self.cfg.max_jump)
        if self.cfg.max_jump > 0:
            self.log_A = neighbour_table(self.log_A)
        self.boxes = window_boxes(rows, cols, self.cfg.window)
        self.hist = np.zeros((self.cfg.slide, rows * cols), np.float32)
        self.ok_hist = np.zeros((self.cfg.slide, rows * cols), bool)
        self.n = 0
        self.frames = []

    def step(self, image: np.ndarray, fps: float, index: int | None = None) -> dict[str, Any]:
        """Add one frame (`(H, W, 3) uint8 RGB`); returns the per-frame output dict."""
        cfg = self.cfg
        if fps <= 0:
            raise ValueError("MDPM needs the footage's frame rate (fps > 0)")
        if self.shape != image.shape[:2]:
            self._setup(image.shape[:2])
        grey, rgb = window_means(image, cfg.window, cfg.sigma)
        ok = in_range(grey, rgb, cfg, self.grid)
        lev = log_evidence(ok, cfg.epsilon)
        T = cfg.slide
        if self.n == 0:
            self.scores, self.paths = init_table(lev, cfg.pool, T)
        else:
            self.scores, self.paths = kbest_step(self.scores, self.paths, self.log_A, lev, cfg.pool)
            self.scores -= self.scores.max()
        self.hist = np.roll(self.hist, -1, axis=0)
        self.hist[-1] = grey
        self.ok_hist = np.roll(self.ok_hist, -1, axis=0)
        self.ok_hist[-1] = ok
        self.frames = (self.frames + [self.n if index is None else int(index)])[-T:]
        self.n += 1
        out: dict[str, Any] = {
            "detected": False,
            "box": None,
            "score": 0.0,
            "bootstrapping": self.n < T,
            "trajectory": [],
            "spectrum": None,
            "in_range": int(ok.sum()),
            "windows": int(ok.size),
            "fps": float(fps),
        }
        if self.n < T:
            return out
        paths, logp = pool_of(self.scores, self.paths, cfg.pool)
        frac = self.ok_hist[np.arange(T)[None, :], paths].mean(1)
        keep = frac >= cfg.min_in_range
        if not keep.any():
            return out
        paths, logp = paths[keep], logp[keep]
        x = self.hist[np.arange(T)[None, :], paths]  # (n, T)
        freqs, amp, peak = band_spectrum(x.astype(np.float64), fps, cfg.nfft, cfg.band, cfg.taper, cfg.detrend)
        # the highest band amplitude wins; near-ties (within 3 %) go to the more likely sequence
        # (the pool is in likelihood order), so a one-frame hop cannot steal the box
        w = int(np.nonzero(peak >= peak.max() * 0.97)[0][0])
        best = float(peak[w])
        win = paths[w]
        box = self.boxes[win[-1]]
        traj = [
            {"frame": int(f), "window": int(s), "box": [float(v) for v in self.boxes[s]]}
            for f, s in zip(self.frames, win)
        ]
        out.update(
            {
                "detected": bool(best > cfg.delta),
                "box": [float(v) for v in box],
                "score": round(min(1.0, best / (2.0 * cfg.delta)), 4),
                "trajectory": traj,
                "spectrum": {
                    "freqs": np.round(freqs, 4).tolist(),
                    "amplitudes": np.round(amp[w], 3).tolist(),
                    "band": list(cfg.band),
                    "delta": cfg.delta,
                    "peak_amplitude": round(best, 3),
                    "peak_hz": round(
                        float(
                            freqs[int(np.argmax(np.where((freqs >= cfg.band[0]) & (freqs <= cfg.band[1]), amp[w], -1)))]
                        ),
                        4,
                    ),
                    "pool_peaks": np.round(peak, 2).tolist(),
                },
                "log_prob": round(float(logp[w]), 3),
            }
        )
        return out
