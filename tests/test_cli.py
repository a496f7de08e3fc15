"""The `seascope` CLI as a user runs it (typer CliRunner on the real command tree)."""

from __future__ import annotations

import json

import cv2
import pytest
from conftest import index_clip, shared_path, underwater_image
from typer.testing import CliRunner

from app.cli import _mount_plugins, cli

_mount_plugins()
runner = CliRunner()


def invoke(*args):
    return runner.invoke(cli, [str(a) for a in args])


def test_version_and_help():
    r = invoke("version")
    assert r.exit_code == 0 and r.output.strip() == "0.1.0"
    r = invoke("run", "--help")
    assert r.exit_code == 0 and "<output>.png" in r.output and ".mp4" in r.output


def test_models_json_cards():
    r = invoke("models", "--json")
    assert r.exit_code == 0
    cards = json.loads(r.output)
    enh = [c for c in cards if c["task"] == "enhance"]
    assert len(enh) >= 5
    for c in cards:
        for key in ("id", "name", "task", "version", "license", "outputs"):
            assert c[key], (c["id"], key)


@pytest.fixture()
def image_file(tmp_path):
    p = tmp_path / "scene.jpg"
    cv2.imwrite(str(p), cv2.cvtColor(underwater_image(80, 60), cv2.COLOR_RGB2BGR))
    return p


def test_every_model_runs_on_an_image(tmp_path, image_file):
    cards = json.loads(invoke("models", "--json").output)
    for card in cards:
        out = tmp_path / card["id"]
        r = invoke("run", card["id"], image_file, out)
        assert r.exit_code == 0, (card["id"], r.output)
        record = json.loads((out / "scene.json").read_text())
        for o in card["outputs"]:
            if o["kind"] in ("image", "mask", "score_map"):
                img = cv2.imread(str(out / f"scene.{o['name']}.png"))
                upscaled = o["kind"] == "image" and card["task"] in ("superres", "sesr") and o["name"] != "enhanced_lr"
                k = card.get("scale", 1) if upscaled else 1
                assert img is not None and img.shape[:2] == (60 * k, 80 * k), (card["id"], o["name"])
            else:
                assert o["name"] in record["outputs"], (card["id"], o["name"])


def test_every_model_runs_on_a_video(tmp_path):
    clip = index_clip(tmp_path / "clip.mp4", n=6)
    cards = json.loads(invoke("models", "--json").output)
    from app.media import open_media

    for card in cards:
        out = tmp_path / ("v-" + card["id"])
        r = invoke("run", card["id"], clip, out, "--frames")
        assert r.exit_code == 0, (card["id"], r.output)
        index = json.loads((out / "clip.json").read_text())
        assert [e["frame_index"] for e in index["results"]] == list(range(6))
        for o in card["outputs"]:
            if o["kind"] == "image":
                k = card.get("scale", 1) if card["task"] in ("superres", "sesr") and o["name"] != "enhanced_lr" else 1
                with open_media(out / f"clip.{o['name']}.mp4") as src:
                    assert len(src) == 6 and (src.info.width, src.info.height) == (96 * k, 64 * k)
                assert (out / "clip" / "000005" / f"{o['name']}.png").exists()


def test_run_on_folder_and_params(tmp_path, image_file):
    r = invoke("run", "gw-clahe", image_file.parent, tmp_path / "o", "-p", "clip_limit=4.0")
    assert r.exit_code == 0, r.output
    assert (tmp_path / "o" / "scene.enhanced.png").exists()


def test_run_errors_have_exit_codes(tmp_path, image_file):
    r = invoke("run", "nope", image_file, tmp_path / "o")
    assert r.exit_code == 2 and "unknown model" in r.output
    r = invoke("run", "gw-clahe", tmp_path / "missing.jpg", tmp_path / "o")
    assert r.exit_code == 2 and "does not exist" in r.output
    r = invoke("run", "gw-clahe", image_file, tmp_path / "o", "-p", "clip_limit=-1")
    assert r.exit_code == 2
    r = invoke("run", "gw-clahe", image_file, tmp_path / "o", "-p", "bogus=1")
    assert r.exit_code == 2 and "bogus" in r.output
    bad = tmp_path / "bad.mp4"
    bad.write_text("not a video at all\n" * 50)
    r = invoke("run", "gw-clahe", bad, tmp_path / "o")
    assert r.exit_code == 3


def test_eval_enhance_on_generated_pairs(tmp_path):
    pred, ref = tmp_path / "pred", tmp_path / "ref"
    pred.mkdir()
    ref.mkdir()
    for i in range(3):
        img = underwater_image(64, 64, seed=i)
        cv2.imwrite(str(ref / f"{i}.png"), img)
        cv2.imwrite(str(pred / f"{i}.png"), img)
    r = invoke("eval", "enhance", "--pred", pred, "--ref", ref, "--json", tmp_path / "r.json")
    assert r.exit_code == 0, r.output
    res = json.loads(r.output.strip().splitlines()[-1])
    assert res["n"] == 3 and res["ssim"]["mean"] == pytest.approx(1.0)
    assert json.loads((tmp_path / "r.json").read_text())["n"] == 3
    r = invoke("eval", "enhance", "--ref", ref)
    assert r.exit_code == 2


@pytest.mark.shared
def test_eval_classical_model_on_real_euvp():
    euvp = shared_path("data", "real-dev", "euvp")
    r = invoke("eval", "enhance", "--model", "gw-clahe", "--input", euvp / "distorted", "--ref", euvp / "reference")
    assert r.exit_code == 0, r.output
    res = json.loads(r.output.strip().splitlines()[-1])
    assert res["n"] == 11 and 10 < res["psnr"]["mean"] < 40 and 0 < res["ssim"]["mean"] <= 1


def test_run_video_with_overlay_burns_hud(tmp_path):
    clip = index_clip(tmp_path / "clip.mp4", n=4, size=(320, 256))
    from app.media import open_media

    assert invoke("run", "enhance-uiqm", clip, tmp_path / "plain").exit_code == 0
    r = invoke("run", "enhance-uiqm", clip, tmp_path / "hud", "--overlay")
    assert r.exit_code == 0, r.output
    with (
        open_media(tmp_path / "plain" / "clip.enhanced.mp4") as a,
        open_media(tmp_path / "hud" / "clip.enhanced.mp4") as b,
    ):
        fa, fb = a.read(1).astype(int), b.read(1).astype(int)
    left = abs(fa[:, :120] - fb[:, :120]).mean()
    right = abs(fa[:, -60:] - fb[:, -60:]).mean()
    assert left > 5 * (right + 0.5)  # HUD text burned along the left edge only
