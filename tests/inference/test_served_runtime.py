"""Cards tell the truth at run time: once a model has run, `GET /v1/models/{id}` fills `runtime` and
puts the served precision next to the card's; `seascope models --json` shows the pinned / cached choice."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import jpeg_bytes, underwater_image


@pytest.mark.parametrize("model_id", ["ddd", "suim-net-rsb"])
def test_runtime_filled_once_loaded(client, model_id):
    before = client.get(f"/v1/models/{model_id}").json()
    if before["kind"] != "onnx":
        pytest.skip(f"{model_id} is not shipped as ONNX here")
    assert before["runtime"] is None and before["loaded"] is False
    assert before["precision"] == {"card": before["weights"]["precision"], "served": None, "same": None}
    r = client.post(
        f"/v1/infer/{model_id}?images=false", files={"file": ("a.jpg", jpeg_bytes(underwater_image(128, 96)))}
    )
    assert r.status_code == 200, r.text
    after = client.get(f"/v1/models/{model_id}").json()
    rt = after["runtime"]
    assert after["loaded"] and rt is not None, after
    # the tests pin onnxruntime:fp32 (tests/conftest.py): exactly that is reported as served
    assert (rt["backend"], rt["precision"], rt["selected_by"]) == ("onnxruntime", "fp32", "pin")
    assert after["precision"]["served"] == "fp32"
    assert after["precision"]["same"] == (after["weights"]["precision"] == "fp32")
    listed = {c["id"]: c for c in client.get("/v1/models").json()}
    assert listed[model_id]["runtime"] == rt


def test_cli_models_json_shows_served_next_to_card_precision(tmp_path):
    exe = Path(sys.executable).with_name("seascope")
    env = {**os.environ, "SEASCOPE_BACKEND": "onnxruntime:int8", "SEASCOPE_DATA_DIR": str(tmp_path)}
    res = subprocess.run(
        [str(exe), "models", "--json", "--task", "enhance"], capture_output=True, text=True, env=env, timeout=120
    )
    assert res.returncode == 0, res.stderr
    cards = {c["id"]: c for c in json.loads(res.stdout)}
    onnx = [c for c in cards.values() if c["kind"] == "onnx"]
    if not onnx:
        pytest.skip("no ONNX enhancer shipped")
    for c in onnx:
        assert c["precision"]["card"] == c["weights"]["precision"]
        assert c["precision"]["served"] == "int8" and c["runtime"]["selected_by"] == "pin"
        assert c["precision"]["same"] == (c["weights"]["precision"] == "int8")
    classical = next(c for c in cards.values() if c["kind"] != "onnx")
    assert classical["runtime"] is None and classical["precision"] is None
