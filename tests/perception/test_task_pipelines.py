"""The task pipelines (`suim`, `saliency`, `divers`) follow the cards' validation scores."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import underwater_image

from app.inference.card import ModelCard, OutputSpec
from app.inference.registry import Registry
from app.pipeline.best import TASK_PIPELINES
from app.pipeline.registry import Pipelines


class _Seg:
    def __init__(self, card: ModelCard, value: int) -> None:
        self.card, self.value = card, value

    def predict(self, image: np.ndarray, **_: object) -> dict:
        return {"mask": np.full(image.shape, self.value, np.uint8)}


def _seg_card(mid: str, score: float | None) -> ModelCard:
    metrics = (
        {} if score is None else {"validation": {"split": "test split", "metric": "5-class mean F", "score": score}}
    )
    return ModelCard(
        id=mid,
        name=mid,
        task="segment",
        kind="classical",
        metrics=metrics,
        outputs=[OutputSpec(name="mask", kind="mask")],
    )


def _registry(scores: dict[str, float | None]) -> Registry:
    reg = Registry(builtin=False)
    for i, (mid, score) in enumerate(scores.items()):
        card = _seg_card(mid, score)
        reg.register(card, lambda card=card, i=i: _Seg(card, 40 * (i + 1)))
    return reg


def test_suim_pipeline_runs_the_model_with_the_best_validation_score():
    reg = _registry({"seg-a": 0.41, "seg-b": 0.77, "seg-c": None})
    spec = Pipelines(reg).spec("suim")
    assert [s.model for s in spec.stages] == ["seg-b"]
    assert "0.77" in spec.description
    from app.frames import Frame

    out = Pipelines(reg).build("suim").process(Frame(image=np.zeros((8, 8, 3), np.uint8), index=0, timestamp=0.0))
    assert int(out.outputs["mask"][0, 0, 0]) == 80  # seg-b's predictor ran


def test_a_better_card_takes_over_the_pipeline_without_code_changes():
    assert Pipelines(_registry({"seg-a": 0.41, "seg-b": 0.77})).spec("suim").stages[0].model == "seg-b"
    assert Pipelines(_registry({"seg-a": 0.91, "seg-b": 0.77})).spec("suim").stages[0].model == "seg-a"


def test_without_validation_scores_the_first_model_of_the_task_is_used_and_said():
    spec = Pipelines(_registry({"seg-x": None, "seg-y": None})).spec("suim")
    assert spec.stages[0].model == "seg-x"
    assert "no card carries a validation score" in spec.description


def test_registry_best_ignores_other_tasks_and_missing_outputs():
    reg = _registry({"seg-a": 0.5})
    sal = ModelCard(
        id="sal",
        name="sal",
        task="saliency",
        kind="classical",
        metrics={"validation": {"score": 0.99}},
        outputs=[OutputSpec(name="saliency", kind="score_map")],
    )
    reg.register(sal, lambda: None)
    assert reg.best("segment").id == "seg-a"
    assert reg.best("segment", output="saliency") is None
    assert reg.best("saliency").id == "sal"
    assert reg.best("detect") is None


def test_shipped_registry_lists_the_three_task_pipelines():
    pipes = Pipelines(Registry())
    ids = {p.id for p in pipes.specs()}
    assert {tp.id for tp in TASK_PIPELINES} <= ids
    for tp in TASK_PIPELINES:
        model = pipes.spec(tp.id).stages[0].model
        assert pipes.registry.card(model).task == tp.task


def test_cli_pipelines_json_lists_id_name_stages(capsys):
    from typer.testing import CliRunner

    from app.cli import cli

    res = CliRunner().invoke(cli, ["pipelines", "--json"])
    assert res.exit_code == 0, res.output
    rows = json.loads(res.stdout)
    by_id = {r["id"]: r for r in rows}
    for pid in ("suim", "saliency", "divers", "enhance-uiqm"):
        assert pid in by_id and by_id[pid]["name"] and by_id[pid]["stages"]


@pytest.mark.parametrize("pid, files", [("suim", ["mask.png"]), ("saliency", ["saliency.png"]), ("divers", [])])
def test_cli_run_task_pipeline_writes_the_contract_files(tmp_path, pid, files):
    import cv2
    from typer.testing import CliRunner

    from app.cli import cli

    img = underwater_image(200, 150, seed=3)
    src = tmp_path / "frame.png"
    cv2.imwrite(str(src), cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
    out = tmp_path / "out"
    res = CliRunner().invoke(cli, ["run", pid, str(src), str(out)])
    assert res.exit_code == 0, res.output
    for f in files:
        written = cv2.imread(str(out / f"frame.{f}"), cv2.IMREAD_UNCHANGED)
        assert written is not None and written.shape[:2] == (150, 200)
        assert written.dtype == np.uint8
    if pid == "suim":  # SUIM colours: every channel 0 or 255
        m = cv2.imread(str(out / "frame.mask.png"))
        assert set(np.unique(m)) <= {0, 255}
    if pid == "divers":
        doc = json.loads((out / "frame.json").read_text())
        boxes = doc["outputs"]["boxes"] if "outputs" in doc else doc["boxes"]
        assert isinstance(boxes, list)
        for b in boxes:
            assert set(b) >= {"label", "score", "box"} and len(b["box"]) == 4
