"""The `follow` pipeline's detector is the `divers` pipeline's (best validation score in the cards);
`detector = "ddd"` pins the dissertation's DDD; only `diver` boxes are followed (issue #17 item 5)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from conftest import jpeg_bytes, shared_path

from app.frames import Frame
from app.inference.base import ParamError
from app.inference.card import ModelCard, OutputSpec
from app.inference.registry import Registry
from app.pipeline.registry import Pipelines

HAND_BOXES = Path(__file__).resolve().parents[1] / "data" / "diver_sequence_boxes.json"
FRAME = "1000.jpg"  # one diver right of centre; hand-drawn box in HAND_BOXES


class _Det:
    def __init__(self, boxes: list[dict]) -> None:
        self.boxes, self.calls = boxes, []

    def predict(self, image: np.ndarray, **params: object) -> dict:
        self.calls.append(params)
        return {"boxes": [dict(b) for b in self.boxes]}


def _det_card(mid: str, score: float | None, params: dict | None = None) -> ModelCard:
    metrics = {} if score is None else {"validation": {"split": "test split", "metric": "diver F1", "score": score}}
    return ModelCard(
        id=mid,
        name=mid,
        task="detect",
        kind="classical",
        metrics=metrics,
        params=params or {},
        outputs=[OutputSpec(name="boxes", kind="boxes", dtype="json")],
    )


def _fake_registry(scores: dict[str, float | None]) -> tuple[Registry, dict[str, _Det]]:
    """Detectors whose boxes name them: a robot box scored above a diver box, so a follower that
    takes the best box of any label would steer to the robot."""
    reg, dets = Registry(builtin=False), {}
    for i, (mid, score) in enumerate(scores.items()):
        x = 10.0 + 20 * i
        dets[mid] = _Det(
            [
                {"label": "robot", "score": 0.99, "box": [0.0, 0.0, 20.0, 20.0]},
                {"label": "diver", "score": 0.7, "box": [x, 30.0, 20.0, 40.0]},
            ]
        )
        reg.register(_det_card(mid, score, {"score_threshold": 0.5}), lambda d=dets[mid]: d)
    return reg, dets


def _frame(w: int = 160, h: int = 120) -> Frame:
    return Frame(np.zeros((h, w, 3), np.uint8), index=0, timestamp=0.0)


def test_follow_runs_the_best_scored_detector_and_a_better_card_takes_over():
    for scores, want in (
        ({"det-a": 0.3, "det-b": 0.8, "det-c": None}, "det-b"),
        ({"det-a": 0.9, "det-b": 0.8}, "det-a"),
    ):
        reg, dets = _fake_registry(scores)
        pl = Pipelines(reg)
        assert pl.spec("divers").stages[0].model == want  # the same choice as the `divers` pipeline
        out = pl.build("follow").process(_frame()).outputs
        assert out["detector"]["id"] == want and out["detector"]["chosen"].startswith("best")
        assert len(dets[want].calls) == 1 and all(not d.calls for m, d in dets.items() if m != want)
        assert dets[want].calls[0] == {"score_threshold": 0.5}  # no DDD-only `mode` for this card
        # diver boxes only: the robot box (score 0.99) is never the target
        assert out["follow"]["target"]["label"] == "diver"
        assert out["follow"]["target"]["box"] == dets[want].boxes[1]["box"]


def test_pinning_a_detector_and_bad_detectors():
    reg, dets = _fake_registry({"det-a": 0.3, "det-b": 0.8})
    pl = Pipelines(reg)
    out = pl.build("follow", {"detect": {"detector": "det-a"}}).process(_frame()).outputs
    assert out["detector"] == {"id": "det-a", "chosen": "pinned"} and dets["det-a"].calls and not dets["det-b"].calls
    with pytest.raises(ParamError, match="not a registered model"):
        pl.build("follow", {"detect": {"detector": "yolo"}})
    with pytest.raises(ParamError, match="no parameter"):  # `mode` is DDD's; this card has none
        pl.build("follow", {"detect": {"mode": "multi"}})
    reg.register(
        ModelCard(
            id="seg", name="seg", task="segment", kind="classical", outputs=[OutputSpec(name="mask", kind="mask")]
        ),
        lambda: None,
    )
    with pytest.raises(ParamError, match="without a `boxes` output"):
        pl.build("follow", {"detect": {"detector": "seg"}})
    with pytest.raises(ParamError, match="no diver detector"):
        Pipelines(Registry(builtin=False)).build("follow")


def test_shipped_follow_uses_the_best_card_and_follow_ddd_pins_ddd():
    reg = Registry(intra_op_threads=1)
    best = reg.best("detect", "boxes")
    assert best is not None
    pl = Pipelines(reg)
    assert pl.spec("divers").stages[0].model == best.id
    # the stage resolves at build time (no model loaded): its effective `detector` is the model id
    assert pl.build("follow").stages[0].params["detector"] == best.id
    assert pl.build("follow-ddd").stages[0].params["detector"] == "ddd"
    assert pl.build("follow", {"detect": {"detector": "ddd", "mode": "multi"}}).stages[0].model_params == {
        "mode": "multi",
        "score_threshold": 0.5,
    }
    assert pl.build("follow-mdpm").stages[0].params["detector"] == "mdpm"


def _iou(a, b) -> float:
    ax, ay, aw, ah = a
    bx, by, bw, bh = b
    iw = max(0.0, min(ax + aw, bx + bw) - max(ax, bx))
    ih = max(0.0, min(ay + ah, by + bh) - max(ay, by))
    return iw * ih / (aw * ah + bw * bh - iw * ih)


@pytest.fixture(scope="module")
def diver_frame():
    import cv2

    from app.systems.diver_following.ddd import ONNX_PATH

    if not ONNX_PATH.is_file():
        pytest.skip("ddd weights not built (training/ddd)")

    path = shared_path("data", "real-dev", "divers", "sequence", FRAME)
    img = cv2.imread(str(path))[:, :, ::-1].copy()
    return img, json.loads(HAND_BOXES.read_text())[FRAME][0]


@pytest.fixture(scope="module")
def shipped():
    return Registry(intra_op_threads=1)


def test_real_diver_frame_follow_best_and_pinned_ddd(diver_frame, shipped):
    img, hand = diver_frame
    best = shipped.best("detect", "boxes")
    pl = Pipelines(shipped)
    for params, want in ((None, best.id), ({"detect": {"detector": "ddd"}}, "ddd")):
        out = pl.build("follow", params).process(Frame(img, index=0, timestamp=0.0)).outputs
        assert out["detector"]["id"] == want
        # the stage's boxes are the detector's own output on the frame (format unchanged); following
        # runs a card's test-time augmentation off (one network run per frame of the control loop)
        no_tta = {"tta": False} if shipped.card(want).tta is not None else {}
        assert out["boxes"] == shipped.get(want).predict(img, **no_tta)["boxes"]
        assert all(set(b) == {"label", "score", "box"} and b["label"] in ("diver", "robot") for b in out["boxes"])
        target = out["follow"]["target"]
        assert target["label"] == "diver" and _iou(target["box"], hand) >= 0.3, (want, target, hand)
        assert out["state"] == "tracking" and out["yaw"] > 0  # the diver is right of centre (x ≈ 455 of 800)
    old = pl.build("follow-ddd").process(Frame(img, index=0, timestamp=0.0)).outputs
    assert old["boxes"] == shipped.get("ddd").predict(img, mode="single")["boxes"]


def test_rest_detect_and_step_use_the_best_detector(diver_frame, client):
    img, hand = diver_frame
    reg = client.app.state.services.registry
    best = reg.best("detect", "boxes").id
    files = {"file": ("d.jpg", jpeg_bytes(img), "image/jpeg")}
    r = client.post("/v1/follow/detect", files=files)
    assert r.status_code == 200, r.text
    body = r.json()
    assert body["model"] == best and body["chosen"].startswith("best") and (body["width"], body["height"]) == (800, 600)
    assert any(b["label"] == "diver" and _iou(b["box"], hand) >= 0.3 for b in body["boxes"])
    r = client.post("/v1/follow/step?detector=ddd&mode=single", files=files)
    assert r.status_code == 200, r.text
    assert r.json()["detector"] == "ddd" and r.json()["target"]["label"] == "diver"
    assert client.post("/v1/follow/detect?detector=nope", files=files).status_code == 422
    sid = client.post("/v1/follow/sessions", json={"detector": "best"})
    assert sid.status_code == 201 and sid.json()["detector"] == best


def test_follow_view_names_the_detector():
    from app.views.follow_view import NO_DETECTOR_ID, describe_detector

    reg, _ = _fake_registry({"det-a": 0.3, "det-b": 0.8})
    out = Pipelines(reg).build("follow").process(_frame()).outputs
    line = describe_detector(out["detector"])
    assert "`det-b`" in line and "best" in line
    assert "`det-a` — pinned" in describe_detector(
        Pipelines(reg).build("follow", {"detect": {"detector": "det-a"}}).process(_frame()).outputs["detector"]
    )
    assert describe_detector(None) == NO_DETECTOR_ID and "MDPM" in describe_detector(None, mdpm=True)
