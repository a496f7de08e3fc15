"""Pure 'where to look' renderers: pixel values at known places, shares, contours, gauge, legend."""

import numpy as np
import pytest

from app.metrics.segmentation import SUIM_CODES, suim_to_rgb
from app.render import attention as A


def blob(h=60, w=80, box=(20, 10, 30, 20)) -> np.ndarray:
    s = np.zeros((h, w), np.float32)
    x, y, bw, bh = box
    s[y : y + bh, x : x + bw] = 1.0
    return s


def test_saliency_overlay_green_intensity_and_red_contours():
    img = np.full((60, 80, 3), 100, np.uint8)
    sal = blob()
    out = A.saliency_overlay(img, sal, opacity=0.5, threshold=0.5, thickness=1)
    assert tuple(out[0, 0]) == (50, 50, 50)  # s = 0: (1 - 0.5)·100
    assert tuple(out[20, 35]) == (50, 178, 50)  # inside: G = 50 + 0.5·255 = 177.5 → 178
    assert tuple(out[10, 35]) == (255, 0, 0)  # the object's boundary is a red contour
    assert tuple(out[10 + 19, 20 + 29]) == (255, 0, 0)
    assert not img[0, 0, 1] == out[0, 0, 1]  # input untouched, output differs
    assert np.all(img == 100)
    pure = A.saliency_overlay(img, sal, opacity=1.0, contours=False)
    assert tuple(pure[0, 0]) == (0, 0, 0) and tuple(pure[20, 35]) == (0, 255, 0)
    assert np.array_equal(A.saliency_overlay(img, sal, opacity=0.0, contours=False), img)
    with pytest.raises(ValueError):
        A.saliency_overlay(img, sal, opacity=1.5)


def test_saliency_map_resizes_and_scales_8bit():
    s8 = (blob(30, 40, (10, 5, 15, 10)) * 255).astype(np.uint8)
    m = A.saliency_map(s8, (60, 80))
    assert m.shape == (60, 80) and m.dtype == np.float32 and m.max() == pytest.approx(1.0)
    assert m[0, 0] == 0.0 and m[20, 40] == pytest.approx(1.0)
    assert A.saliency_map(np.ones((4, 4, 1), np.uint8), (4, 4)).max() == pytest.approx(1 / 255)  # 8-bit by dtype
    assert len(A.object_contours(blob(), 0.5)) == 1
    two = blob() + blob(box=(60, 40, 10, 10))
    assert len(A.object_contours(two, 0.5)) == 2


def suim_mask() -> np.ndarray:
    labels = np.zeros((40, 100), np.uint8)  # BW background
    labels[:, :30] = SUIM_CODES.index("HD")  # 30 %
    labels[:, 30:40] = SUIM_CODES.index("FV")  # 10 %
    return suim_to_rgb(labels)


def test_class_shares_sum_to_one_and_match_areas():
    shares = A.class_shares(suim_mask())
    assert list(shares) == SUIM_CODES and sum(shares.values()) == pytest.approx(1.0)
    assert shares["HD"] == pytest.approx(0.3) and shares["FV"] == pytest.approx(0.1)
    assert shares["BW"] == pytest.approx(0.6)
    assert shares["RO"] == 0.0


def test_suim_overlay_shows_only_visible_classes_in_official_colours():
    img = np.full((40, 100, 3), 100, np.uint8)
    mask = suim_mask()
    out = A.suim_overlay(img, mask, visible=["HD"], opacity=1.0)
    assert tuple(out[5, 5]) == (0, 0, 255)  # HD: blue
    assert tuple(out[5, 35]) == (100, 100, 100)  # FV hidden → the image's pixels
    both = A.suim_overlay(img, mask, visible=None, opacity=0.5)
    assert tuple(both[5, 35]) == (178, 178, 50)  # FV yellow blended 50 %
    assert tuple(both[5, 80]) == (50, 50, 50)  # BW black blended 50 %
    with pytest.raises(ValueError, match="unknown SUIM class"):
        A.suim_overlay(img, mask, visible=["XX"])


def test_class_aware_saliency_restricts_to_chosen_classes():
    mask = suim_mask()
    sal = np.full((40, 100), 0.8, np.float32)
    ca = A.class_aware_saliency(mask, ["FV"], sal)
    assert ca[5, 35] == pytest.approx(0.8) and ca[5, 5] == 0.0 and ca[5, 80] == 0.0
    ind = A.class_aware_saliency(mask, ["HD", "FV"])
    assert ind.mean() == pytest.approx(0.4)


def test_roi_boxes_drawing_and_hit_testing():
    img = np.zeros((60, 80, 3), np.uint8)
    out = A.draw_rois(img, [(10, 10, 30, 20)], thickness=1, numbers=False)
    assert tuple(out[10, 20]) == A.ROI_COLOR and tuple(out[29, 20]) == A.ROI_COLOR
    assert not out[20, 20].any()
    boxes = [(0, 0, 80, 60), (10, 10, 20, 20)]
    assert A.roi_at(boxes, 15, 15) == 1  # the smallest containing box
    assert A.roi_at(boxes, 50, 50) == 0
    assert A.roi_at(boxes[1:], 50, 50) is None
    assert A.scale_boxes([(10, 20, 30, 40)], 0.5) == [(20, 40, 60, 80)]


def test_quality_gauge_fill_colour_and_threshold_marker():
    g = A.quality_gauge(0.25, 0.0, 1.0, threshold=0.5, size=(101, 20))
    assert g.shape == (20, 101, 3)
    assert tuple(g[10, 10]) == (220, 60, 50)  # below threshold: red fill
    assert tuple(g[10, 40]) == (40, 40, 40)  # beyond the value: track
    assert tuple(g[10, 50]) == (255, 255, 255)  # threshold marker at 0.5 → column 50
    good = A.quality_gauge(0.9, 0.0, 1.0, threshold=0.5, size=(101, 20))
    assert tuple(good[10, 80]) == (60, 200, 90)
    assert tuple(A.quality_gauge(float("nan"), 0, 1, 0.5, size=(101, 20))[10, 10]) == (40, 40, 40)
    with pytest.raises(ValueError):
        A.quality_gauge(0.5, 1.0, 1.0)


def test_legend_html_lists_swatches_and_shares():
    html = A.legend_html({"HD": 0.3, "FV": 0.1}, visible=["HD"])
    assert html.count("<div") == 8
    assert "background:rgb(0,0,255)" in html and "30.0%" in html and "10.0%" in html
    fv_row = next(r for r in html.splitlines() if "<b>FV</b>" in r)
    assert "line-through" in fv_row  # hidden class dimmed
