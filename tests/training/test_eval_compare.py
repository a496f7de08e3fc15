"""`eval-restoration enhance`: the side-by-side table of the input, the classical and the learned enhancers."""

import hashlib
import json

import numpy as np
import pytest
from PIL import Image

from app.inference.registry import Registry
from app.metrics.uiqm import uiqm
from tests.conftest import underwater_image
from training import evaluate as ev


def _folder(tmp_path, n=3, size=(64, 48), same=True):
    d_in, d_ref = tmp_path / "distorted", tmp_path / "reference"
    d_in.mkdir()
    d_ref.mkdir()
    for i in range(n):
        img = np.clip(underwater_image(*size, seed=i), 0, 240)  # headroom for the +10 method
        Image.fromarray(img).save(d_in / f"{i}.png")
        Image.fromarray(img if same else 255 - img).save(d_ref / f"{i}.png")
    return d_in, d_ref


def test_rows_are_input_then_every_classical_then_every_learned_enhancer():
    reg = Registry(intra_op_threads=1)
    rows = ev.enhancement_methods(reg)
    ids = [r[0] for r in rows]
    kinds = dict((r[0], r[1]) for r in rows)
    assert ids[0] == "input" and kinds["input"] == "input"
    classical = {"gw-clahe", "rghs", "ucm", "ms-fusion", "ms-retinex"}
    assert {i for i, k in kinds.items() if k == "classical"} == classical
    learned = [i for i, k in kinds.items() if k == "learned"]
    assert {"funie-gan", "funie-gan-up"} <= set(learned)
    assert "deep-sesr-2x:enhanced_lr" in learned  # Deep SESR's LR-enhanced output is an enhancer too
    assert max(ids.index(c) for c in classical) < min(ids.index(m) for m in learned)
    kept = [r[0] for r in ev.enhancement_methods(reg, only=["ucm", "deep-sesr-2x"], skip=["deep-sesr-2x"])]
    assert kept == ["input", "ucm"]


def test_identity_is_capped_and_a_known_offset_gives_its_psnr(tmp_path):
    d_in, d_ref = _folder(tmp_path)
    methods = [
        ("input", "input", lambda x: x),
        ("plus10", "learned", lambda x: x + np.uint8(10)),
        ("gw-clahe", "classical", Registry(intra_op_threads=1).get("gw-clahe").predict),
    ]
    methods[2] = ("gw-clahe", "classical", lambda x, f=methods[2][2]: f(x)["enhanced"])
    r = ev.compare_enhancement(methods, ev.compare_pairs("custom", d_in, d_ref))
    assert r["n"] == 3
    idt = r["rows"]["input"]
    assert idt["psnr"] == ev.PSNR_CAP and idt["psnr_l256"] == ev.PSNR_CAP and idt["ssim"] == pytest.approx(1.0)
    img0 = np.asarray(Image.open(d_in / "0.png"))
    u = np.mean([uiqm(np.asarray(Image.open(d_in / f"{i}.png")), (256, 256))["uiqm"] for i in range(3)])
    assert idt["uiqm"] == pytest.approx(u, abs=1e-3)
    # a constant +10 on every channel: MSE 100 → 10·log10(255²/100) = 28.13 dB (RGB, reference size)
    assert r["rows"]["plus10"]["psnr"] == pytest.approx(28.1308, abs=1e-3)
    assert r["rows"]["plus10"]["ssim"] < 1.0
    assert r["rows"]["gw-clahe"]["psnr"] < ev.PSNR_CAP and r["rows"]["gw-clahe"]["kind"] == "classical"
    assert img0.shape == (48, 64, 3)
    m = r["margins"]["plus10"]  # learned rows only: gain over the input and over the best classical method
    assert set(r["margins"]) == {"plus10"} and m["best_classical_psnr"] == "gw-clahe"
    assert m["psnr_over_input"] == pytest.approx(28.1308 - ev.PSNR_CAP, abs=1e-3)
    assert m["psnr_over_best_classical"] == pytest.approx(28.1308 - r["rows"]["gw-clahe"]["psnr"], abs=1e-3)


def test_reference_size_and_output_size_are_reconciled(tmp_path):
    d_in, d_ref = tmp_path / "lrd", tmp_path / "hr"
    d_in.mkdir()
    d_ref.mkdir()
    img = underwater_image(32, 24)
    Image.fromarray(img).save(d_in / "a.png")
    Image.fromarray(np.asarray(Image.fromarray(img).resize((64, 48), Image.BICUBIC))).save(d_ref / "a.png")
    # UFO-120 row: the reference is resized to the input's size; a 2x-sized output is resized to the reference
    methods = [
        ("input", "input", lambda x: x),
        ("up", "learned", lambda x: np.asarray(Image.fromarray(x).resize((64, 48), Image.BICUBIC))),
    ]
    r = ev.compare_enhancement(methods, ev.compare_pairs("ufo120", d_in, d_ref), ref_size=(32, 24))
    assert r["rows"]["input"]["psnr"] > 25 and r["rows"]["up"]["psnr"] > 25


def test_euvp_validation_split_is_md5_of_the_stem(tmp_path):
    stems = [f"img_{i}" for i in range(200)]
    val = [s for s in stems if ev.euvp_val_split(s)]
    assert val == [s for s in stems if int(hashlib.md5(s.encode()).hexdigest(), 16) % 10 == 0]
    assert 8 <= len(val) <= 35
    d_in, d_ref = tmp_path / "d", tmp_path / "r"
    d_in.mkdir()
    d_ref.mkdir()
    for s in stems[:40]:
        for d in (d_in, d_ref):
            Image.fromarray(np.zeros((4, 4, 3), np.uint8)).save(d / f"{s}.png")
    got = [p.stem for p, _ in ev.compare_pairs("euvp-val", d_in, d_ref)]
    assert got == sorted(s for s in stems[:40] if ev.euvp_val_split(s)) and got
    assert len(ev.compare_pairs("euvp", d_in, d_ref)) == 40


def test_table_json_and_plot_from_the_command(tmp_path):
    import typer
    from typer.testing import CliRunner

    d_in, d_ref = _folder(tmp_path, n=2, same=False)
    app = typer.Typer()
    app.command()(ev.eval_restoration)
    out = tmp_path / "r.json"
    res = CliRunner().invoke(
        app,
        [
            "enhance",
            "--input",
            str(d_in),
            "--ref",
            str(d_ref),
            "--json",
            str(out),
            "--table",
            str(tmp_path / "t.md"),
            "--plot",
            str(tmp_path / "p.png"),
            "--only",
            "gw-clahe,ucm,rghs,ms-fusion,ms-retinex",
        ],
    )
    assert res.exit_code == 0, res.output
    data = json.loads(out.read_text())
    rows = data["sets"]["custom"]["rows"]
    assert list(rows) == ["input", "gw-clahe", "rghs", "ucm", "ms-fusion", "ms-retinex"]
    table = (tmp_path / "t.md").read_text()
    for r in rows:
        assert f"| {r} |" in table
    best = max(rows[r]["psnr"] for r in rows if r != "input")
    assert f"**{best:.2f}**" in table
    assert f"| input | input | {rows['input']['psnr']:.2f} |" in table  # the raw input is never bolded
    png = np.asarray(Image.open(tmp_path / "p.png"))
    assert png.ndim == 3 and png.shape[0] == 420 and png.min() < 128  # bars were drawn


def test_missing_folders_and_unknown_sets_exit_2(tmp_path, monkeypatch):
    import typer
    from typer.testing import CliRunner

    app = typer.Typer()
    app.command()(ev.eval_restoration)
    monkeypatch.setattr(ev, "REAL_DEV", tmp_path / "real-dev")
    res = CliRunner().invoke(app, ["enhance"])
    assert res.exit_code == 2 and "real-dev evaluation sets go in" in res.output
    res = CliRunner().invoke(app, ["enhance", "--sets", "nope"])
    assert res.exit_code == 2 and "unknown set" in res.output
