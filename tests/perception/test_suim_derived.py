"""Saliency and diver boxes derived from the SUIM segmenter (`suim_saliency`, `suim_boxes` decoders), the
cards that reuse its weights file (`weights_from`), and the `saliency` / `divers` pipelines that pick them."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest
from conftest import shared_path

from app.core.values import Boxes
from app.inference.base import ParamError
from app.inference.card import ModelCard, OutputSpec
from app.inference.decoders import decoders
from app.inference.registry import SHIPPED_MODELS_DIR, Registry
from app.metrics.detect_eval import boxes_from_labels, evaluate_detections
from app.pipeline.best import TASK_PIPELINES, resolve
from app.systems.segmentation.derived import boxes_from_probs8, saliency_from_probs8

ROOT = Path(__file__).resolve().parents[2]
BASE = "suim-mobilenetv2"
DERIVED = {
    "suim-mobilenetv2-saliency": ("saliency", "suim_saliency"),
    "suim-mobilenetv2-divers": ("detect", "suim_boxes"),
}
SEQUENCE_BOXES = ROOT / "tests" / "data" / "diver_sequence_boxes.json"


def _onehot(labels: np.ndarray, p: float = 0.9) -> np.ndarray:
    """(8, H, W) softmax-like probabilities: `p` on each pixel's label, the rest spread evenly."""
    out = np.full((8,) + labels.shape, (1 - p) / 7, np.float32)
    np.put_along_axis(out, labels[None].astype(np.int64), p, axis=0)
    return out


def _labels() -> np.ndarray:
    lab = np.zeros((60, 80), np.uint8)
    lab[5:25, 5:20] = 1  # HD diver 15x20
    lab[30:50, 50:70] = 1  # HD diver 20x20
    lab[40:55, 10:30] = 4  # RO robot 20x15
    lab[0:10, 60:80] = 6  # FV fish: salient, no box
    lab[50:60, 35:45] = 5  # RI reef: not salient by default
    lab[2:4, 40:42] = 1  # a 4-pixel HD speck: under min_area
    return lab


# -- the derivations ------------------------------------------------------------------------------


def test_saliency_is_the_sum_of_hd_ro_fv_wr_probabilities():
    p = np.zeros((8, 2, 3), np.float32)
    p[0] = 1.0  # BW everywhere …
    p[:, 0, 0] = [0.1, 0.3, 0.0, 0.2, 0.1, 0.2, 0.1, 0.0]  # HD .3 + WR .2 + RO .1 + FV .1 = .7, RI .2
    p[:, 0, 1] = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.35, 0.65]  # FV .35
    raw = saliency_from_probs8(p, reefs=0.0, norm_floor=1.0)  # no normalisation
    assert raw[0, 0] == pytest.approx(0.7) and raw[0, 1] == pytest.approx(0.35) and raw[1, 0] == 0.0
    assert saliency_from_probs8(p, reefs=1.0, norm_floor=1.0)[0, 0] == pytest.approx(0.9)
    norm = saliency_from_probs8(p)  # peak 0.7 ≥ floor 0.25 → divided by it
    assert norm[0, 0] == pytest.approx(1.0) and norm[0, 1] == pytest.approx(0.5)
    faint = saliency_from_probs8(p * np.array([1, 0.1, 1, 0.1, 0.1, 1, 0.1, 1], np.float32)[:, None, None])
    assert faint.max() == pytest.approx(0.07 / 0.25)  # peak under the floor: not stretched to 1


def test_boxes_follow_the_ground_truth_component_rule():
    lab = _labels()
    got = boxes_from_probs8(_onehot(lab), (80, 60), min_area=16 / lab.size).to_json(box_decimals=1, score_decimals=4)
    want = boxes_from_labels(lab, min_area=16)  # the rule that makes the SUIM ground-truth boxes
    assert sorted((b["label"], b["box"]) for b in got) == sorted(
        (b["label"], [float(v) for v in b["box"]]) for b in want
    )
    assert all(b["score"] == pytest.approx(0.9) for b in got)
    # boxes scale to the input size; the score is the mean class probability over the component
    p = _onehot(lab)
    p[1, 5:15, 5:20], p[0, 5:15, 5:20] = 0.5, 0.5 - 6 * (0.1 / 7)  # half the first diver at 0.5
    big = boxes_from_probs8(p, (160, 120), min_area=0.005)
    by_x = sorted(zip(big.xywh.tolist(), big.confidence.tolist(), big.labels.tolist()))
    assert by_x[0] == ([10.0, 10.0, 30.0, 40.0], pytest.approx(0.7), "diver")
    assert len(big) == 3  # the 4-px speck is under 0.5 % of the frame
    assert len(boxes_from_probs8(p, (160, 120), score_threshold=0.8)) == 2  # the 0.7 diver dropped


def test_decoders_are_registered_and_check_their_params():
    table = decoders()
    assert {"suim", "suim_saliency", "suim_boxes", "ddd"} <= set(table)
    card = ModelCard(id="x", name="x", task="saliency", outputs=[OutputSpec(name="saliency", kind="image")])
    img = np.zeros((8, 8, 3), np.uint8)
    with pytest.raises(ParamError):
        table["suim_saliency"].prepare(img, card, {"reefs": 2.0, "norm_floor": 0.25})
    with pytest.raises(ParamError):
        table["suim_boxes"].prepare(img, card, {"min_area": 0.01, "score_threshold": 1.5})


# -- cards that share a weights file --------------------------------------------------------------


def _copy_card(src: Path, dst: Path, **changes) -> None:
    dst.mkdir(parents=True)
    card = json.loads((src / "card.json").read_text())
    card.update(changes)
    (dst / "card.json").write_text(json.dumps(card))


def test_a_card_runs_a_sibling_models_weights_named_by_weights_from(tmp_path):
    base, sal = SHIPPED_MODELS_DIR / BASE, SHIPPED_MODELS_DIR / "suim-mobilenetv2-saliency"
    (tmp_path / BASE).mkdir()
    shutil.copy(base / "model.onnx", tmp_path / BASE / "model.onnx")
    shutil.copy(base / "card.json", tmp_path / BASE / "card.json")
    _copy_card(sal, tmp_path / "derived")
    _copy_card(sal, tmp_path / "no-key", id="no-key", weights_from=None)  # outside file without weights_from
    _copy_card(sal, tmp_path / "wrong-key", id="wrong-key", weights_from="derived")  # names another folder
    reg = Registry(intra_op_threads=1, user_dir=tmp_path, builtin=False)
    assert sorted(reg.ids()) == [BASE, "suim-mobilenetv2-saliency"]
    assert sum("outside the card's folder" in p for p in reg.problems) == 2
    img = np.random.default_rng(2).integers(0, 256, (45, 61, 3), dtype=np.uint8)
    s = reg.get("suim-mobilenetv2-saliency").predict(img)["saliency"]
    assert s.shape == (45, 61) and s.dtype == np.uint8
    # the same network as the segmenter: saliency is high where its mask says diver / robot / fish / wreck
    mask = reg.get(BASE).predict(img)["mask"]
    salient = np.isin(mask.reshape(-1, 3).astype(int) @ [4, 2, 1], [1, 3, 4, 6]).reshape(45, 61)
    if salient.any() and (~salient).any():
        assert s[salient].mean() > s[~salient].mean()


def test_shipped_derived_cards_carry_the_segmenters_weights_record_and_no_copy():
    base = json.loads((SHIPPED_MODELS_DIR / BASE / "card.json").read_text())
    for mid, (task, decoder) in DERIVED.items():
        folder = SHIPPED_MODELS_DIR / mid
        card = json.loads((folder / "card.json").read_text())
        assert card["task"] == task and card["decoder"] == decoder and card["weights_from"] == BASE
        # retraining the segmenter without re-measuring these cards fails here (and at load: sha mismatch)
        assert card["weights"] == {**base["weights"], "file": f"../{BASE}/{base['weights']['file']}"}
        assert not list(folder.glob("*.onnx"))
        assert card["metrics"]["validation"]["score"] > 0


# -- the pipelines read the best model from the cards ---------------------------------------------


def _best_from_card_files(task: str, output: str) -> str:
    """The best model of a task, computed from the card JSON files (independently of Registry.best)."""
    best = []
    for p in SHIPPED_MODELS_DIR.glob("*/card.json"):
        c = json.loads(p.read_text())
        score = (c.get("metrics") or {}).get("validation", {}).get("score")
        if c["task"] == task and output in {o["name"] for o in c["outputs"]} and isinstance(score, (int, float)):
            best.append((score, c["id"]))
    return max(best)[1]


@pytest.mark.parametrize("pid", ["saliency", "divers"])
def test_task_pipeline_runs_the_card_with_the_best_validation_score(pid):
    tp = next(t for t in TASK_PIPELINES if t.id == pid)
    reg = Registry(intra_op_threads=1)
    model, why = resolve(reg, tp)
    assert model == _best_from_card_files(tp.task, tp.output) and "best validation" in why
    # a card with a higher score takes over without a code change
    top = ModelCard(
        id=f"better-{pid}",
        name="b",
        task=tp.task,
        kind="classical",
        metrics={"validation": {"score": 1.5, "split": "t"}},
        outputs=[OutputSpec(name=tp.output, kind="image")],
    )
    reg.register(top, lambda: None)
    assert resolve(reg, tp)[0] == f"better-{pid}"


# -- real-dev frames through the CLI and REST -----------------------------------------------------


def _frame() -> Path:
    return shared_path("data", "real-dev", "divers", "sequence", "1000.jpg")


@pytest.mark.parametrize("pid", ["saliency", "divers"])
def test_cli_run_on_a_real_dev_frame_writes_the_contract_files(tmp_path, pid):
    from typer.testing import CliRunner

    from app.cli import cli

    src = _frame()
    res = CliRunner().invoke(cli, ["run", pid, str(src), str(tmp_path)])
    assert res.exit_code == 0, res.output
    doc = json.loads((tmp_path / "1000.json").read_text())
    if pid == "saliency":
        sal = cv2.imread(str(tmp_path / "1000.saliency.png"), cv2.IMREAD_UNCHANGED)
        assert sal is not None and sal.shape == (600, 800) and sal.dtype == np.uint8
        assert sal.max() == 255 and sal[300:420, 330:460].mean() > 2 * sal[500:, :].mean()  # the diver's fins
    else:
        boxes = doc["outputs"]["boxes"] if "outputs" in doc else doc["boxes"]
        divers = [b for b in boxes if b["label"] == "diver" and b["score"] >= 0.5]
        assert divers and set(divers[0]) == {"label", "score", "box"}
        x, y, w, h = divers[0]["box"]
        assert 250 < x + w / 2 < 600 and 100 < y + h / 2 < 450  # the diver in the middle of the frame
        # the box JSON round-trips through the value type
        assert Boxes.from_json(boxes).to_json(box_decimals=1, score_decimals=4) == boxes


def test_rest_infer_runs_the_saliency_and_divers_pipelines_on_a_real_dev_frame(client):
    import base64

    data = _frame().read_bytes()
    r = client.post("/v1/infer/divers", files={"file": ("1000.jpg", data, "image/jpeg")})
    assert r.status_code == 200, r.text
    body = r.json()
    assert (body["width"], body["height"]) == (800, 600)
    boxes = body["outputs"]["boxes"]
    assert any(b["label"] == "diver" and b["score"] >= 0.5 for b in boxes)
    assert Boxes.from_json(boxes).to_json(box_decimals=1, score_decimals=4) == boxes
    r = client.post("/v1/infer/saliency?output=saliency&format=png", files={"file": ("1000.jpg", data, "image/jpeg")})
    assert r.status_code == 200 and r.headers["content-type"] == "image/png"
    sal = cv2.imdecode(np.frombuffer(r.content, np.uint8), cv2.IMREAD_UNCHANGED)
    assert sal.shape == (600, 800) and sal.dtype == np.uint8
    r = client.post("/v1/infer/saliency", files={"file": ("1000.jpg", data, "image/jpeg")})
    png = base64.b64decode(r.json()["images"]["saliency"].split(",", 1)[1])
    assert np.array_equal(cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_UNCHANGED), sal)


# -- hand-drawn diver boxes on real-dev/divers/sequence -------------------------------------------

#: measured (tests/data/diver_sequence_boxes.json, IoU ≥ 0.3, score ≥ 0.5) with the best divers
#: pipeline when it was suim-mobilenetv2-divers; the test allows this minus a small margin
SEQUENCE_MEASURED = {"recall": 1.0, "precision": 10 / 11}  # 10 of 10 divers, 1 extra box (1020.jpg)
MARGIN = 0.1


def test_hand_drawn_boxes_file_is_coordinates_only():
    gt = json.loads(SEQUENCE_BOXES.read_text())
    assert len(gt) == 10 and all(n.endswith(".jpg") for n in gt)
    for boxes in gt.values():
        for x, y, w, h in boxes:
            assert 0 <= x and 0 <= y and w > 0 and h > 0 and x + w <= 800 and y + h <= 600


def test_best_divers_pipeline_finds_the_hand_drawn_divers():
    folder = shared_path("data", "real-dev", "divers", "sequence")
    from app.frames import Frame
    from app.metrics.folders import read_rgb
    from app.pipeline.registry import Pipelines

    gt = json.loads(SEQUENCE_BOXES.read_text())
    run = Pipelines(Registry(intra_op_threads=1)).build("divers")
    dets = [run.process(Frame(read_rgb(folder / name), index=0, timestamp=0.0)).outputs["boxes"] for name in gt]
    gts = [[{"label": "diver", "box": b} for b in boxes] for boxes in gt.values()]
    diver = next(s for s in evaluate_detections(dets, gts, "divers", list(gt), 0.3, 0.5).labels if s.label == "diver")
    assert diver.recall >= SEQUENCE_MEASURED["recall"] - MARGIN
    assert diver.precision >= SEQUENCE_MEASURED["precision"] - MARGIN
