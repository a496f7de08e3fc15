"""Token classifier on synthetic hands, left/right pairing, timeline lanes, robot-panel text."""

from __future__ import annotations

import numpy as np
import pytest

from app.systems.gestures.handmodel import hand_landmarks
from app.systems.gestures.pairing import HandToken, pair_hands
from app.systems.gestures.timeline import timeline_lanes
from app.systems.gestures.tokens import TOKENS, classify_hand
from app.views.robot_panel import describe_action, describe_instruction, describe_state

FLIP = {"left": "right", "right": "left"}


def _expected(token: str, roll: float, mirror: bool) -> str:
    if token not in FLIP:
        return token
    flipped = mirror ^ (abs(roll) > 90)
    return FLIP[token] if flipped else token


@pytest.mark.parametrize("token", TOKENS)
def test_tokens_invariant_to_rotation_scale_and_hand(token):
    for roll in (0, 35, -40, 180):  # left/right: thumb within 60° of the image x axis
        for mirror in (False, True):
            for scale, center in ((25, (60, 50)), (220, (500, 400))):
                pts = hand_landmarks(token, center, scale, roll_deg=roll, mirror=mirror)
                r = classify_hand(pts)
                assert r.token == _expected(token, roll, mirror), (token, roll, mirror, scale, r.scores)
                assert 0.5 < r.confidence <= 1.0
                assert classify_hand(pts[:, :2]).token == r.token  # 2-D landmarks work too


@pytest.mark.parametrize("token", TOKENS)
def test_tokens_with_tilt_and_noise(token):
    rng = np.random.default_rng(1)
    for k in range(6):
        tilt = tuple(float(v) for v in rng.uniform(-25, 25, 2))
        roll = float(rng.uniform(-40, 40))
        pts = hand_landmarks(token, roll_deg=roll, tilt_deg=tilt, noise=0.015, seed=k)
        assert classify_hand(pts, z_weight=1.0).token == token, (token, tilt, roll)


def test_unrecognised_shape_has_no_token():
    pts = hand_landmarks("1")
    pts[17:21] = hand_landmarks("4")[17:21]  # index + pinky up ("rock"): not a RoboChatGest token
    r = classify_hand(pts)
    assert r.token is None and r.confidence < 0.4
    with pytest.raises(ValueError, match="21"):
        classify_hand(np.zeros((20, 3)))


def _h(tok, x, label="?", score=0.9):
    return HandToken(tok, 0.9, x, label, score)


def test_pairing_conventions():
    a, b = _h("0", 100, "Left"), _h("pic", 500, "Right")
    assert pair_hands([b, a], 640, "image") == (a, b)
    assert pair_hands([a, b], 640, "diver") == (b, a)
    # handedness: the person's left hand is MediaPipe's "Right" (selfie convention)
    assert pair_hands([a, b], 640, "handedness") == (b, a)
    # one hand: by image half (mirrored for diver); or dropped
    assert pair_hands([a], 640, "image") == (a, None)
    assert pair_hands([b], 640, "image") == (None, b)
    assert pair_hands([a], 640, "diver") == (None, a)
    assert pair_hands([a], 640, "image", "drop") == (None, None)
    assert pair_hands([], 640) == (None, None)
    # three hands: the two most confident
    c = _h("ok", 300, score=0.1)
    assert pair_hands([a, b, c], 640) == (a, b)
    with pytest.raises(ValueError):
        pair_hands([a], 640, "nope")


def test_timeline_lanes_from_pipeline_like_results():
    frames = []
    for i in range(8):
        left = {"token": "ok", "confidence": 0.9} if i < 5 else None
        right = {"token": "ok" if i < 4 else "3", "confidence": 0.8}
        ins = {"text": "MENU 3", "start_frame": 0, "end_frame": 6, "mode": "MENU"} if i == 6 else None
        frames.append(
            {
                "frame_index": i,
                "timestamp": i / 10,
                "outputs": {
                    "tokens": {"left": left, "right": right, "hands": []},
                    "fsm_state": {"state": "IDLE" if i < 2 else "MENU"},
                    "instruction": ins,
                },
            }
        )
    lanes = timeline_lanes(frames)
    assert [(s["start"], s["end"], s["label"]) for s in lanes["left"]] == [(0, 4, "ok")]
    assert [(s["start"], s["end"], s["label"]) for s in lanes["right"]] == [(0, 3, "ok"), (4, 7, "3")]
    assert [(s["start"], s["end"], s["label"]) for s in lanes["fsm"]] == [(0, 1, "IDLE"), (2, 7, "MENU")]
    assert lanes["right"][1]["start_s"] == pytest.approx(0.4) and lanes["right"][1]["end_s"] == pytest.approx(0.7)
    assert [(s["start"], s["end"], s["label"]) for s in lanes["instructions"]] == [(0, 6, "MENU 3")]
    # decode-CLI frames work too
    cli = timeline_lanes([{"index": 0, "left": "0", "right": None}, {"index": 1, "left": "0", "right": "0"}])
    assert cli["left"] == [{"start": 0, "end": 1, "label": "0"}] and cli["right"] == [
        {"start": 1, "end": 1, "label": "0"}
    ]


def test_robot_panel_text():
    ins = {
        "mode": "STOP",
        "actions": [{"task": "HOVER", "duration_s": 50}],
        "text": "STOP HOVER 5 0 GO",
        "start_frame": 3,
        "end_frame": 70,
        "start_s": 0.2,
        "end_s": 4.7,
    }
    md = describe_instruction(ins)
    assert "STOP" in md and "hover in place for 50 s" in md and "STOP HOVER 5 0 GO" in md
    assert (
        describe_action({"task": "PARAM", "param": 3, "name": "turn_rate", "op": "DECREASE", "steps": 1})
        == "decrease parameter #3 (turn_rate) by 1 step"
    )
    assert "program #1" in describe_action({"task": "EXEC", "program": 1, "program_name": "x"})
    assert "No instruction" in describe_instruction(None)
    st = describe_state(
        {"state": "HOVER", "partial": "STOP HOVER", "candidate": {"pair": ["ok", "5"], "count": 4, "needed": 10}}
    )
    assert "HOVER" in st and "4/10" in st
