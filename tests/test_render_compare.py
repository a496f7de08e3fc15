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


def test_view_geometry_maps_viewport_to_frame_pixels():
    from app.views.player import ViewGeometry

    # 640×480 frame letterboxed into a 2:1 viewport → framed 960×480 with x0 = 160
    g = ViewGeometry(960, 480, 160, 0, "split", 640, 480)
    assert g.to_frame(0.5, 0.5) == (320.0, 240.0)
    assert g.to_frame(0.0, 0.0) == (0.0, 0.0)  # in the padding: clipped to the frame
    assert g.box((160 / 960, 0.25), (480 / 960, 0.75)) == (0, 120, 320, 240)
    sbs = ViewGeometry(1284, 480, 0, 0, "side-by-side", 640, 480)
    x, y = sbs.to_frame((644 + 100) / 1284, 0.5)
    assert abs(x - 100.0) < 1e-6 and y == 240.0  # right half = same pixels


def test_draw_roi_outlines_both_halves_side_by_side():
    from app.views.player import draw_roi

    shown = np.zeros((50, 2 * 60 + 4, 3), np.uint8)
    out = draw_roi(shown, (10, 10, 20, 20), "side-by-side", 60)
    assert out[10, 20].any() and out[10, 20 + 64].any() and not out[20, 20].any()
