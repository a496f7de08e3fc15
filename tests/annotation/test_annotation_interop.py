"""Interop round trips: SUIM layout, COCO RLE, PNG index masks + label map, UFO-120 saliency,
manifest; CLI `seascope datasets import/export`. Real data from ../shared when present."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest

from app.annotation import interop
from app.annotation.service import AnnotationService
from app.store.db import Database

SHARED = Path(__file__).resolve().parents[2].parent / "shared"
SUIM = SHARED / "data" / "real-dev" / "suim"
UFO = SHARED / "data" / "real-dev" / "ufo120"


@pytest.fixture
def svc(tmp_path):
    db = Database(f"sqlite:///{tmp_path / 'ann.db'}")
    yield AnnotationService(db, tmp_path / "data")
    db.dispose()


def masks_by_name(svc, ds_id):
    return {it.name: svc.mask(it.id) for it in svc.items(ds_id)}


def assert_same(a: dict, b: dict):
    assert a.keys() == b.keys() and a
    for k in a:
        assert a[k].shape == b[k].shape and np.array_equal(a[k], b[k]), k


def test_real_suim_round_trip_suim_coco_png(svc, tmp_path):
    if not SUIM.is_dir():
        pytest.skip("../shared/data/real-dev/suim absent")
    ds = interop.import_dataset(svc, SUIM, "suim", "suim-real")
    orig = masks_by_name(svc, ds)
    assert len(orig) == 4
    for name, m in orig.items():  # the import equals the official decoding of the BMPs
        bgr = cv2.imread(str(SUIM / "masks" / f"{name}.bmp"))
        from app.metrics.segmentation import rgb_to_suim

        assert np.array_equal(m, rgb_to_suim(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)))
    for fmt in ("suim", "coco", "png"):
        out = interop.export_dataset(svc, ds, fmt, tmp_path / f"out-{fmt}")
        again = interop.import_dataset(svc, out, fmt, f"re-{fmt}")
        assert_same(orig, masks_by_name(svc, again))
        man = json.loads((out / "manifest.json").read_text())
        assert len(man["items"]) == 4 and (out / "manifest.csv").read_text().startswith("item_id,")
    # exported SUIM BMPs hold exact 3-bit colours, byte-identical to the originals' pixels
    out = tmp_path / "out-suim"
    for name in orig:
        a = cv2.imread(str(out / "masks" / f"{name}.bmp"))
        b = cv2.imread(str(SUIM / "masks" / f"{name}.bmp"))
        assert np.array_equal(a, (b >= 128) * np.uint8(255))
        assert (out / "images" / f"{name}.jpg").read_bytes() == (SUIM / "images" / f"{name}.jpg").read_bytes()
    # per-class binary folders alone reconstruct the same masks
    pc = tmp_path / "perclass"
    shutil.copytree(out, pc)
    for p in (pc / "masks").glob("*.bmp"):
        p.unlink()
    assert_same(orig, masks_by_name(svc, interop.import_dataset(svc, pc, "suim", "pc")))
    coco = json.loads((tmp_path / "out-coco" / "annotations.json").read_text())
    assert all(isinstance(a["segmentation"]["counts"], str) for a in coco["annotations"])


def test_real_ufo120_saliency_round_trip(svc, tmp_path):
    if not UFO.is_dir():
        pytest.skip("../shared/data/real-dev/ufo120 absent")
    ds = interop.import_dataset(svc, UFO, "ufo120", "ufo")
    orig = masks_by_name(svc, ds)
    assert len(orig) == 11 and all(set(np.unique(m)) <= {0, 255} for m in orig.values())
    name = sorted(orig)[0]
    gt = cv2.imread(str(UFO / "mask" / f"{name}.jpg"), cv2.IMREAD_GRAYSCALE)
    assert np.array_equal(orig[name], np.where(gt >= 128, 255, 0))
    for fmt in ("ufo120", "coco", "manifest"):
        out = interop.export_dataset(svc, ds, fmt, tmp_path / fmt)
        assert_same(orig, masks_by_name(svc, interop.import_dataset(svc, out, fmt, fmt)))


def test_synthetic_soft_saliency_and_copy(svc, tmp_path):
    ds = svc.create_dataset("soft", "saliency-soft")
    rng = np.random.default_rng(1)
    for k in range(3):
        img = rng.integers(0, 255, (40, 50, 3), dtype=np.uint8)
        svc.add_item(ds.id, img, f"im{k}", mask=rng.integers(0, 256, (40, 50)).astype(np.uint8))
    orig = masks_by_name(svc, ds.id)
    for fmt in ("coco", "png"):
        out = interop.export_dataset(svc, ds.id, fmt, tmp_path / fmt)
        assert_same(orig, masks_by_name(svc, interop.import_dataset(svc, out, fmt, fmt, task="saliency-soft")))
    copy = interop.dataset_from_dataset(svc, ds.id, "copy")
    assert_same(orig, masks_by_name(svc, copy))
    with pytest.raises(ValueError):
        interop.export_dataset(svc, ds.id, "suim", tmp_path / "bad")


def test_cli_import_export(tmp_path, monkeypatch):
    from typer.testing import CliRunner

    from app.cli import _mount_plugins, cli
    from app.core.config import get_settings

    src = tmp_path / "src"
    (src / "images").mkdir(parents=True)
    (src / "masks").mkdir()
    rng = np.random.default_rng(2)
    for k in range(2):
        cv2.imwrite(str(src / "images" / f"a{k}.png"), rng.integers(0, 255, (30, 40, 3), dtype=np.uint8))
        lab = rng.integers(0, 8, (30, 40)).astype(np.uint8)
        from app.metrics.segmentation import suim_to_rgb

        cv2.imwrite(str(src / "masks" / f"a{k}.bmp"), cv2.cvtColor(suim_to_rgb(lab), cv2.COLOR_RGB2BGR))
    monkeypatch.setenv("SEASCOPE_DATA_DIR", str(tmp_path / "data"))
    get_settings.cache_clear()
    try:
        _mount_plugins()
        r = CliRunner().invoke(cli, ["datasets", "import", str(src), "--format", "suim", "--name", "cli"])
        assert r.exit_code == 0, r.output
        ds_id = r.output.strip().splitlines()[-1]
        r = CliRunner().invoke(cli, ["datasets", "export", ds_id, "--format", "suim", str(tmp_path / "out")])
        assert r.exit_code == 0, r.output
        for k in range(2):
            assert np.array_equal(
                cv2.imread(str(tmp_path / "out" / "masks" / f"a{k}.bmp")), cv2.imread(str(src / "masks" / f"a{k}.bmp"))
            )
        r = CliRunner().invoke(cli, ["datasets", "list", "--json"])
        assert json.loads(r.output)[0]["items"] == 2
        r = CliRunner().invoke(cli, ["datasets", "import", str(src), "--format", "nope", "--name", "x"])
        assert r.exit_code == 2
    finally:
        get_settings.cache_clear()
