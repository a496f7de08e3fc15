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


def test_timeline_lanes_from_records():
    from app.views.timeline import build_lanes, events, render_lanes, runs

    assert [(s.start, s.end, s.label) for s in runs([(0, "a"), (1, "a"), (2, None), (3, "b"), (5, "b")])] == [
        (0, 1, "a"),
        (3, 3, "b"),
        (5, 5, "b"),
    ]
    records = [
        {"frame_index": i, "timestamp": i / 10, "outputs": {"uiqm": float(i), "state": "A" if i < 5 else "B"}}
        for i in range(10)
    ]
    lanes = build_lanes(records)
    assert {ln.name for ln in lanes} == {"uiqm", "state"}
    assert [(t.split(": ")[-1], f) for t, f in events(lanes)] == [("A", 0), ("B", 5)]
    img = render_lanes(lanes, 10, playhead=5, width=400)
    assert img.shape[1] == 400 and img.shape[0] == 2 * 22 + 14
    assert (img[:, :, 0] == 255).any()  # playhead drawn in red


def test_gesture_lanes_become_timeline_events():
    from app.views.timeline import build_lanes, events

    recs = []
    for i in range(12):
        tok = "ok" if i < 6 else "3"
        ins = {"text": "MENU 3", "start_frame": 0, "end_frame": 11, "mode": "MENU", "actions": []} if i == 11 else None
        recs.append(
            {
                "frame_index": i,
                "timestamp": i / 15,
                "outputs": {
                    "tokens": {"left": {"token": tok, "confidence": 0.9}, "right": {"token": tok, "confidence": 0.9}},
                    "fsm_state": {"state": "MENU" if i > 5 else "IDLE"},
                    "instruction": ins,
                },
            }
        )
    lanes = {ln.name: ln for ln in build_lanes(recs)}
    assert [s.label for s in lanes["left hand"].segments] == ["ok", "3"]
    assert lanes["instructions"].is_events and lanes["instructions"].segments[0].label == "MENU 3"
    assert events(list(lanes.values())) == [("    0 · instructions: MENU 3", 0)]
