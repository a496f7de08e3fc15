"""Real-SUIM targets, the fixed validation split, `eval detect` numbers and the pretrained encoder."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest
from conftest import shared_path, underwater_image

from app.metrics.detect_eval import boxes_from_suim_mask, evaluate_detections, operating_point
from app.metrics.segmentation import suim_to_rgb
from training.suim_real import boxes_from_labels, is_validation, saliency_from_labels


def _labels() -> np.ndarray:
    lab = np.zeros((60, 80), np.uint8)  # BW
    lab[5:25, 5:20] = 1  # HD diver 1: x 5..19, y 5..24
    lab[30:50, 50:70] = 1  # HD diver 2
    lab[40:55, 10:30] = 4  # RO robot
    lab[0:10, 60:80] = 6  # FV fish (salient, not a box)
    lab[50:60, 35:45] = 7  # SR sea floor (not salient)
    lab[2:4, 40:42] = 1  # a 4-pixel HD speck: below min_area
    return lab


def test_saliency_target_is_divers_robots_fish_and_wrecks_only():
    lab = _labels()
    lab[0:3, 0:3] = 3  # WR
    sal = saliency_from_labels(lab)
    assert sal.dtype == np.uint8 and set(np.unique(sal)) == {0, 1}
    assert sal[10, 10] == 1 and sal[45, 20] == 1 and sal[5, 70] == 1 and sal[1, 1] == 1
    assert sal[55, 40] == 0 and sal[58, 2] == 0


def test_boxes_are_connected_components_of_hd_and_ro():
    boxes = boxes_from_labels(_labels(), min_area=16)
    divers = sorted(b["box"] for b in boxes if b["label"] == "diver")
    robots = [b["box"] for b in boxes if b["label"] == "robot"]
    assert divers == [[5, 5, 15, 20], [50, 30, 20, 20]]
    assert robots == [[10, 40, 20, 15]]
    # the same boxes from the SUIM RGB mask (what `eval detect --gt <masks>` reads)
    assert sorted(map(lambda b: (b["label"], b["box"]), boxes_from_suim_mask(suim_to_rgb(_labels()), 16))) == sorted(
        map(lambda b: (b["label"], b["box"]), boxes)
    )


def test_validation_split_is_fixed_and_about_ten_percent():
    stems = [f"d_r_{i}_" for i in range(2000)]
    share = np.mean([is_validation(s) for s in stems])
    assert 0.08 < share < 0.12
    assert [is_validation(s) for s in stems[:50]] == [is_validation(s) for s in stems[:50]]
    assert is_validation("d_r_103_") == is_validation("d_r_103_")


def test_detection_operating_point_counts_one_to_one_matches():
    gts = [
        [{"label": "diver", "box": [0, 0, 10, 10]}, {"label": "diver", "box": [50, 50, 10, 10]}],
        [{"label": "robot", "box": [0, 0, 20, 20]}],
    ]
    dets = [
        [
            {"label": "diver", "box": [1, 1, 10, 10], "score": 0.9},  # IoU 0.68 → TP
            {"label": "diver", "box": [0, 0, 10, 10], "score": 0.8},  # duplicate of a taken gt → FP
            {"label": "diver", "box": [80, 80, 5, 5], "score": 0.3},
        ],  # below the score threshold
        [{"label": "robot", "box": [10, 10, 20, 20], "score": 0.7}],
    ]  # IoU 100/700 = 0.14 → FP
    assert operating_point(dets, gts, "diver", 0.3, 0.5) == (1, 2, 2)
    res = evaluate_detections(dets, gts, "m", ["a", "b"], iou_thr=0.3, score_thr=0.5)
    by = {s.label: s for s in res.labels}
    assert by["diver"].recall == pytest.approx(0.5) and by["diver"].precision == pytest.approx(0.5)
    assert by["robot"].recall == 0.0 and by["robot"].precision == 0.0
    # AP over all scores: TP at rank 1 (P 1, R 0.5), then FPs → AP 0.5
    assert by["diver"].ap == pytest.approx(0.5)


def test_cli_eval_detect_reads_json_ground_truth_and_plots(tmp_path):
    from typer.testing import CliRunner

    from app.cli import cli

    (tmp_path / "img").mkdir()
    (tmp_path / "gt").mkdir()
    for i in range(2):
        cv2.imwrite(str(tmp_path / "img" / f"f{i}.png"), underwater_image(160, 120, seed=i))
        (tmp_path / "gt" / f"f{i}.json").write_text(
            json.dumps({"boxes": [{"label": "diver", "box": [10, 10, 40, 60]}]})
        )
    res = CliRunner().invoke(
        cli,
        [
            "eval",
            "detect",
            "--model",
            "ddd",
            "--images",
            str(tmp_path / "img"),
            "--gt",
            str(tmp_path / "gt"),
            "--plot",
            str(tmp_path / "pr.png"),
        ],
    )
    assert res.exit_code == 0, res.output
    rows = json.loads(res.stdout)
    assert rows[0]["model"] == "ddd" and rows[0]["n"] == 2
    assert rows[0]["labels"][0]["label"] == "diver" and rows[0]["labels"][0]["n_gt"] == 2
    assert cv2.imread(str(tmp_path / "pr.png")) is not None


def test_cli_eval_detect_missing_folder_is_a_clear_error(tmp_path):
    from typer.testing import CliRunner

    from app.cli import cli

    res = CliRunner().invoke(
        cli, ["eval", "detect", "--model", "ddd", "--images", str(tmp_path / "nope"), "--gt", str(tmp_path)]
    )
    assert res.exit_code == 2
    assert "folder not found" in res.output


def test_pretrained_mobilenet_v2_is_read_correctly():
    """The ImageNet MobileNetV2 read from its int8 tflite file recognises a real diver frame: ImageNet
    class 983 'scuba diver' is among the top 5 (with the file's own 1×1 conv + classifier on top)."""
    torch = pytest.importorskip("torch")
    pytest.importorskip("tflite")
    from training.models.mnv2_seg import MobileNetV2Encoder, load_tflite_mobilenet_v2, read_tflite_convs

    path = shared_path("reference", "pretrained", "mobilenet_v2_imagenet_int8.tflite")
    img_path = shared_path("data", "real-dev", "suim", "images", "d_r_47_.jpg")
    enc = MobileNetV2Encoder().eval()
    assert load_tflite_mobilenet_v2(enc, path) == 51
    layers = read_tflite_convs(path)
    assert layers[0]["weight"].shape == (32, 3, 3, 3) and layers[1]["depthwise"]
    img = cv2.cvtColor(
        cv2.resize(cv2.imread(str(img_path)), (224, 224), interpolation=cv2.INTER_AREA), cv2.COLOR_BGR2RGB
    )
    x = torch.from_numpy(img.astype(np.float32) / 255).permute(2, 0, 1)[None]
    import tflite

    from training.models.mnv2_seg import _tensor_array

    model = tflite.Model.GetRootAsModel(path.read_bytes(), 0)
    g = model.Subgraphs(0)
    fc = None
    for i in range(g.OperatorsLength()):
        op = g.Operators(i)
        code = model.OperatorCodes(op.OpcodeIndex())
        if max(code.BuiltinCode(), code.DeprecatedBuiltinCode()) == tflite.BuiltinOperator.FULLY_CONNECTED:
            wq, ws, wz = _tensor_array(model, g, op.Inputs(1))
            bq, bs, bz = _tensor_array(model, g, op.Inputs(2))
            fc = ((wq.astype(np.float32) - wz.reshape(-1, 1)) * ws.reshape(-1, 1), (bq - bz) * bs)
    last = layers[-1]
    with torch.no_grad():
        f = enc(x)[-1]
        f = torch.nn.functional.relu6(
            torch.nn.functional.conv2d(f, torch.from_numpy(last["weight"]), torch.from_numpy(last["bias"]))
        )
    logits = fc[0] @ f.mean((2, 3)).numpy()[0] + fc[1]
    assert 983 in np.argsort(-logits)[:5]
