import numpy as np

from app.systems.saliency.roi import contour_rois, meanshift_rois
from app.systems.saliency.spectral_residual import spectral_residual


def _scene():
    rng = np.random.default_rng(0)
    img = np.full((120, 160, 3), 90, np.uint8) + rng.integers(0, 6, (120, 160, 3)).astype(np.uint8)
    img[40:70, 100:130] = (250, 220, 40)  # one conspicuous object
    return img


def test_spectral_residual_peaks_on_the_object():
    sal = spectral_residual(_scene())
    assert sal.shape == (120, 160) and sal.dtype == np.float32 and 0 <= sal.min() and sal.max() <= 1
    assert sal[40:70, 100:130].mean() > 3 * sal[:, :60].mean()


def test_rois_find_two_blobs_largest_first():
    sal = np.zeros((100, 200), np.float32)
    sal[10:40, 10:50] = 1.0  # big
    sal[60:80, 150:170] = 0.9  # small
    for boxes in (meanshift_rois(sal, bandwidth=30), contour_rois(sal)):
        assert len(boxes) == 2
        x, y, w, h = boxes[0]
        assert (x, y) == (10, 10) and (w, h) == (40, 30)
        assert boxes[1][0] == 150
    assert meanshift_rois(np.zeros((50, 50), np.float32)) == []
