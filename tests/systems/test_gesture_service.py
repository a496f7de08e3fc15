"""Gestures in the product: REST decode/recognize, CLI decode --tokens, the FSM stage / pipeline,
and (with mediapipe + ../shared) the real-dev menu3 sequence."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from conftest import jpeg_bytes, underwater_image

SHARED = Path(__file__).resolve().parents[2].parent / "shared"
MENU3 = SHARED / "data" / "real-dev" / "gestures" / "menu3_sequence"
N1 = [["0", "0"], ["5", "5"], ["ok", "5"], ["ok", "0"], ["ok", "ok"]]


def test_rest_decode(client):
    frames = [{"left": lt, "right": rt, "repeat": 4} for lt, rt in N1]
    res = client.post("/v1/gestures/decode", json={"frames": frames, "consecutive": 3, "fps": 10})
    assert res.status_code == 200, res.text
    body = res.json()
    assert body["consecutive"] == 3 and body["frames"] == 20
    assert [i["text"] for i in body["instructions"]] == ["STOP HOVER 5 0 GO"]
    assert body["instructions"][0]["end_s"] == pytest.approx(body["instructions"][0]["end_frame"] / 10)
    bad = client.post("/v1/gestures/decode", json={"frames": [["0", "fist"]]})
    assert bad.status_code == 422 and "fist" in bad.json()["detail"]
    assert bad.headers["content-type"].startswith("application/problem+json")


def test_rest_recognize_classical_and_errors(client):
    img = jpeg_bytes(underwater_image(96, 64))
    res = client.post("/v1/gestures/recognize?model=robochatgest-classical", files={"file": ("a.jpg", img)})
    assert res.status_code == 200, res.text
    body = res.json()
    assert set(body) >= {"left", "right", "hands"} and body["width"] == 96
    res = client.post("/v1/gestures/recognize?model=robochatgest-classical", files={"file": ("a.txt", b"hello")})
    assert res.status_code == 415
    res = client.post(
        "/v1/gestures/recognize?model=robochatgest-classical&params=%7B%22pairing%22%3A%22x%22%7D",
        files={"file": ("a.jpg", img)},
    )
    assert res.status_code == 422


def test_cli_decode_tokens(tmp_path):
    from typer.testing import CliRunner

    from app.cli import _mount_plugins, cli

    _mount_plugins()
    path = tmp_path / "t.json"
    path.write_text(json.dumps([pr for pr in N1 for _ in range(3)]))
    res = CliRunner().invoke(cli, ["gestures", "decode", "--tokens", str(path), "--consecutive", "3", "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.output)
    assert len(out["frames"]) == 15 and out["frames"][0] == {"index": 0, "left": "0", "right": "0"}
    assert [i["text"] for i in out["instructions"]] == ["STOP HOVER 5 0 GO"]
    res = CliRunner().invoke(cli, ["gestures", "decode", "--tokens", str(path), str(path)])
    assert res.exit_code == 2


def test_fsm_stage_and_pipeline_spec():
    from app.frames import Frame
    from app.inference.base import ParamError
    from app.inference.registry import Registry
    from app.pipeline.core import STAGE_TYPES, StageSpec
    from app.pipeline.registry import Pipelines

    pipes = Pipelines(Registry())
    spec = pipes.spec("gestures")
    assert spec.stateful and [s.name for s in spec.stages] == ["recognize", "decode"]
    stage = STAGE_TYPES["gesture-fsm"](StageSpec(model="gesture-fsm", name="decode", params={"consecutive": 2}), None)
    img = underwater_image(32, 24)
    outs = []
    for i, (lt, rt) in enumerate(pr for pr in N1 for _ in range(2)):
        ctx = {"tokens": {"left": {"token": lt, "confidence": 1.0}, "right": {"token": rt, "confidence": 1.0}}}
        outs.append(stage(Frame(img, i, i / 5.0), ctx))
    done = [o["instruction"] for o in outs if o["instruction"]]
    assert [d["text"] for d in done] == ["STOP HOVER 5 0 GO"] and done[0]["end_s"] == pytest.approx(1.8)
    assert outs[-1]["instructions_so_far"] == done and outs[3]["fsm_state"]["state"] == "HOVER"
    stage.reset()
    assert stage.decoder.instructions == []
    with pytest.raises(ParamError):
        STAGE_TYPES["gesture-fsm"](StageSpec(model="gesture-fsm", params={"nope": 1}), None)
    with pytest.raises(ParamError):
        pipes.build("gestures", {"decode": {"consecutive": -1}})


def test_menu3_real_sequence_pipeline():
    pytest.importorskip("mediapipe")
    if not MENU3.is_dir():
        pytest.skip(f"{MENU3} not available")
    from app.inference.registry import Registry
    from app.media import open_media
    from app.pipeline.registry import Pipelines

    run = Pipelines(Registry()).build("gestures", {"decode": {"consecutive": 3}})
    truth = ["ok"] * 9 + ["3"] * 7
    correct = total = 0
    instructions = []
    with open_media(MENU3) as src:
        assert len(src) == 16
        for frame in src.frames():
            res = run.process(frame)
            toks = res.outputs["tokens"]
            for slot in ("left", "right"):
                total += 1
                correct += bool(toks[slot]) and toks[slot]["token"] == truth[frame.index]
            if res.outputs["instruction"]:
                instructions.append(res.outputs["instruction"])
    assert [(i["mode"], i["menu"]) for i in instructions] == [("MENU", 3)]
    assert correct / total >= 0.9, f"per-hand token accuracy {correct}/{total}"


def test_rest_recognize_mediapipe_on_a_real_frame(client):
    pytest.importorskip("mediapipe")
    frame = MENU3 / "12.jpg"
    if not frame.is_file():
        pytest.skip(f"{frame} not available")
    res = client.post("/v1/gestures/recognize", files={"file": ("12.jpg", frame.read_bytes())})
    assert res.status_code == 200, res.text
    body = res.json()
    assert body["left"]["token"] == "3" and body["right"]["token"] == "3"
    assert all(0 < h["confidence"] <= 1 for h in body["hands"])
