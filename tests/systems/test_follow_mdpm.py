"""MDPM tracker: periodic window detection, static scene, DP recursion vs brute force."""

import itertools

import numpy as np
import pytest

from app.systems.diver_following.mdpm import (
    MDPMConfig,
    MDPMTracker,
    band_spectrum,
    kbest_step,
    mu_star,
    transition_log_matrix,
    window_means,
)


def _frames(n, fps, hz, periodic=True, seed=0, size=(240, 320)):
    rng = np.random.default_rng(seed)
    H, W = size
    for k in range(n):
        img = np.full((H, W, 3), 100, np.int16) + rng.integers(-2, 3, (H, W, 3))
        img[30:60, 30:60] = 50  # a static dark object (in R, no periodicity)
        v = 60 + (25 * np.sin(2 * np.pi * hz * k / fps) if periodic else 0)
        img[90:120, 150:180] = v  # the "flipper" window (row 3, col 5)
        yield np.clip(img, 0, 255).astype(np.uint8)


@pytest.mark.parametrize("hz,fps", [(1.5, 15.0), (1.2, 10.0), (1.8, 12.0)])
def test_periodic_window_detected_with_peak_at_true_frequency(hz, fps):
    tr = MDPMTracker(MDPMConfig())
    outs = [tr.step(f, fps, k) for k, f in enumerate(_frames(40, fps, hz))]
    assert all(o["bootstrapping"] for o in outs[:14]) and not outs[14]["bootstrapping"]
    o = outs[-1]
    assert o["detected"] and o["score"] >= 0.5
    assert o["box"] == [150.0, 90.0, 30.0, 30.0]
    assert all(t["window"] == 3 * 10 + 5 for t in o["trajectory"])
    sp = o["spectrum"]
    df = fps / 64
    assert abs(sp["peak_hz"] - hz) <= df + 1e-9
    assert sp["peak_amplitude"] > sp["delta"]


def test_static_scene_no_detection():
    tr = MDPMTracker(MDPMConfig())
    outs = [tr.step(f, 15.0, k) for k, f in enumerate(_frames(30, 15.0, 1.5, periodic=False))]
    assert not any(o["detected"] for o in outs)


def test_uniform_scene_no_detection_even_with_noise():
    rng = np.random.default_rng(1)
    tr = MDPMTracker(MDPMConfig())
    for k in range(25):
        o = tr.step(rng.integers(90, 110, (120, 160, 3)).astype(np.uint8), 10.0, k)
    assert not o["detected"]


def test_dp_recursion_equals_brute_force():
    rng = np.random.default_rng(3)
    M, T, p = 4, 4, 6
    lev = np.log(rng.uniform(0.05, 1.0, (T, M)))
    lA = transition_log_matrix(2, 2)
    paths, lp = mu_star(lev, lA, p)
    brute = []
    for s in itertools.product(range(M), repeat=T):
        v = np.log(1 / M) + lev[0, s[0]] + sum(lA[s[t - 1], s[t]] + lev[t, s[t]] for t in range(1, T))
        brute.append((v, s))
    brute.sort(key=lambda z: -z[0])
    np.testing.assert_allclose(lp, [b[0] for b in brute[:p]], rtol=1e-12)
    assert [tuple(x) for x in paths] == [b[1] for b in brute[:p]]


def test_kbest_step_keeps_p_per_window():
    M, p = 5, 3
    scores = np.log(np.random.default_rng(0).uniform(0.1, 1, (M, p)))
    paths = np.zeros((M, p, 4), np.int64)
    s2, p2 = kbest_step(scores, paths, transition_log_matrix(1, 5), np.zeros(M), p)
    assert s2.shape == (M, p) and p2.shape == (M, p, 4)
    assert np.all(np.diff(s2, axis=1) <= 1e-12)  # sorted per window
    assert np.all(p2[:, :, -1] == np.arange(M)[:, None])


def test_transitions_favour_near_windows_and_equal_self_transition():
    A = np.exp(transition_log_matrix(3, 4))
    assert A[0, 1] > A[0, 2] > A[0, 11]
    assert np.allclose(np.diag(A), A[0, 0])
    assert np.all(A.sum(1) <= 1 + 1e-9)


def test_amplitude_normalisation():
    fps, T = 15.0, 15
    t = np.arange(T) / fps
    x = 100 + 10 * np.sin(2 * np.pi * 2.0 * t)  # exactly 2 cycles
    _, _, peak = band_spectrum(x[None], fps, 60, (1.0, 2.0), taper="none", detrend="mean")
    assert peak[0] == pytest.approx(75.0, rel=0.02)  # δ = 75 ⇔ ±10 grey levels at T = 15
    _, _, ph = band_spectrum(x[None], fps, 60, (1.0, 2.0), detrend="mean")
    assert ph[0] == pytest.approx(75.0, rel=0.1)  # Hann taper, gain compensated
    _, _, pl = band_spectrum(x[None], fps, 60, (1.0, 2.0))
    assert pl[0] == pytest.approx(75.0, rel=0.2)  # + linear de-trending (removes a little of the sine)
    x30 = 100 + 10 * np.sin(2 * np.pi * 2.0 * np.arange(30) / fps)
    _, _, p30 = band_spectrum(x30[None], fps, 60, (1.0, 2.0), taper="none", detrend="mean")
    assert p30[0] == pytest.approx(75.0, rel=0.02)  # rescaled to T = 15


def test_window_means_and_fixed_range():
    img = np.zeros((60, 90, 3), np.uint8)
    img[:30, :30] = 200
    g, rgb = window_means(img, (30, 30), sigma=0)
    assert g.shape == (6,) and g[0] == pytest.approx(200, abs=0.5) and g[1] == 0
    cfg = MDPMConfig(intensity_range=(150, 255))
    from app.systems.diver_following.mdpm import in_range

    assert in_range(g, rgb, cfg).tolist() == [True, False, False, False, False, False]
    cfg = MDPMConfig(intensity_range=(0, 255), color_range={"space": "hsv", "lo": [0, 0, 150], "hi": [179, 255, 255]})
    assert in_range(g, rgb, cfg).tolist()[0] and not in_range(g, rgb, cfg).tolist()[1]


def test_bad_config():
    with pytest.raises(ValueError):
        MDPMConfig(slide=2)
    with pytest.raises(ValueError):
        MDPMConfig(intensity_range="bright")
    with pytest.raises(ValueError):
        MDPMTracker().step(np.zeros((10, 10, 3), np.uint8), 10.0)
