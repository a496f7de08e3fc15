import numpy as np

from app.render.overlay import BoxAnnotator, HudAnnotator, burn, frame_hud_lines


def test_box_annotator_draws_on_the_box_edges_only():
    img = np.zeros((60, 80, 3), np.uint8)
    out = BoxAnnotator(thickness=1).annotate(img, [{"label": "", "box": [10, 20, 30, 15]}])
    assert out[20, 25].any() and out[35, 25].any() and out[27, 10].any()
    assert not out[27, 25].any()  # inside stays untouched
    assert not img.any()  # input not modified


def test_hud_lines_and_burn():
    lines = frame_hud_lines(7, 0.5, {"uiqm": 2.5, "name": "x", "flag": True}, {"a": 3.0, "b": 4.0})
    assert lines == ["frame 7  t=0.50s", "uiqm: 2.500", "7 ms"]
    img = np.zeros((120, 160, 3), np.uint8)
    assert HudAnnotator().annotate(img, lines)[:60].any()
    out = burn(img, 0, 0.0, {"boxes": [{"label": "diver", "score": 0.9, "box": [50, 50, 40, 40]}]}, {})
    assert out[50, 70].any()
