"""Gesture close-ups (issue: one hand filling the frame, no body, no context, gets the right token).

The close-ups are made at run time by cropping the real-dev gesture frames tightly around each hand
(the full-frame detection's landmark box plus 10 % each side); nothing is written to disk. The right
token of a close-up is the token the recogniser gives that hand in the full frame.
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from conftest import shared_path


def _closeups(margin: float = 0.10):
    pytest.importorskip("mediapipe")
    from app.systems.gestures.landmarks import HandDetector
    from app.systems.gestures.tokens import classify_hand

    root = shared_path("data", "real-dev", "gestures")
    det = HandDetector(static_image_mode=True, refine="halves")
    out = []
    for f in sorted(root.glob("*/*.jpg")):
        img = cv2.cvtColor(cv2.imread(str(f)), cv2.COLOR_BGR2RGB)
        H, W = img.shape[:2]
        for d in det.detect(img):
            ref = classify_hand(d.landmarks, 0.4, 0.0).token
            if ref is None:
                continue
            x0, y0, x1, y1 = d.box
            mx, my = margin * (x1 - x0), margin * (y1 - y0)
            crop = img[int(max(0, y0 - my)) : int(min(H, y1 + my)), int(max(0, x0 - mx)) : int(min(W, x1 + mx))]
            out.append((f.name, np.ascontiguousarray(crop), ref))
    det.close()
    return out


def test_tight_hand_closeups_get_the_full_frame_token():
    from app.inference.registry import Registry

    crops = _closeups()
    assert len(crops) >= 40
    model = Registry().get("robochatgest")
    correct = 0
    for _name, crop, ref in crops:
        hands = model.predict(crop)["tokens"]["hands"]
        correct += any(h.get("token") == ref for h in hands)
    # measured 46 / 51 (0.90) with the close-up passes; 28 / 51 without them (3 % margin: 44 vs 28)
    assert correct / len(crops) >= 0.88
