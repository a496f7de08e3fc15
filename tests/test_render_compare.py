import numpy as np

from app.render.compare import fit_to_aspect, side_by_side, split_view
from app.views.player import compose


def test_split_view_left_original_right_processed():
    a = np.zeros((10, 20, 3), np.uint8)
    b = np.full((20, 40, 3), 200, np.uint8)  # larger (SR) output is resized to the original
    out = split_view(a, b, 0.25, line=0)
    assert out.shape == (10, 20, 3)
    assert (out[:, :5] == 0).all() and (out[:, 5:] == 200).all()


def test_side_by_side_shape():
    a = np.zeros((10, 20, 3), np.uint8)
    out = side_by_side(a, np.zeros((10, 20), np.uint8), gap=4)
    assert out.shape == (10, 44, 3)


def test_fit_to_aspect_pads_without_distortion():
    img = np.full((48, 64, 3), 99, np.uint8)
    out, (x0, y0) = fit_to_aspect(img, 2.0)
    assert out.shape == (48, 96, 3) and (x0, y0) == (16, 0)
    assert (out[:, x0 : x0 + 64] == 99).all() and (out[:, :x0] != 99).all()
    out, (x0, y0) = fit_to_aspect(img, 1.0)
    assert out.shape == (64, 64, 3) and y0 == 8


def test_compose_modes():
    a = np.zeros((30, 40, 3), np.uint8)
    b = np.full((30, 40, 3), 255, np.uint8)
    assert compose(a, b, "side-by-side", 0.5).shape == (30, 84, 3)
    assert compose(a, None, "split", 0.5).shape == (30, 40, 3)
    assert compose(a, b, "processed", 0.5)[28, 38].tolist() == [255, 255, 255]
    assert compose(a, b, "original", 0.5)[28, 38].tolist() == [0, 0, 0]
