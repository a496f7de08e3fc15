"""The real-HR SR training data (training.sr_real): the by-name hold-out, the mix weights, the
batches SRDRM trains on, the deterministic validation LR (USR-248 recipe) and a clear error
without data."""

import numpy as np
import pytest

pytest.importorskip("torch")

from conftest import shared_path, underwater_image

from training import sr_real
from training.data import Sampler, jpeg, resize
from training.suim_real import held_out


def _fake_roots(tmp, names_suim, names_euvp):
    from PIL import Image

    (tmp / "suim" / "images").mkdir(parents=True)
    (tmp / "euvp" / "reference").mkdir(parents=True)
    for i, n in enumerate(names_suim):
        Image.fromarray(underwater_image(160, 120, seed=i)).save(tmp / "suim" / "images" / f"{n}.jpg", quality=95)
    for i, n in enumerate(names_euvp):
        Image.fromarray(underwater_image(64, 64, seed=100 + i)).save(tmp / "euvp" / "reference" / f"{n}.jpg")
    (tmp / "suim" / "images" / "notes.txt").write_text("not an image")
    return tmp / "suim", tmp / "euvp"


def test_split_mix_and_batches(tmp_path):
    ns, ne = [f"s_{i:03d}" for i in range(30)], [f"e_{i:03d}" for i in range(20)]
    suim, euvp = _fake_roots(tmp_path, ns, ne)
    val = {p.stem for p in sr_real.hr_paths("val", suim, euvp)}
    train = {p.stem for p in sr_real.hr_paths("train", suim, euvp)}
    assert val == {n for n in ns + ne if held_out(n)} and val and not (val & train)
    assert val | train == set(ns + ne)  # the text file is not an image
    with pytest.raises(ValueError):
        sr_real.hr_paths("test", suim, euvp)
    items, desc = sr_real.training_items_sr([], suim, euvp)
    assert len(items) == len(train) and desc["data"] == "sr-real"
    w = {i.name.split(":")[1][0]: i.weight for i in items}
    assert w == {"s": sr_real.SUIM_WEIGHT, "e": sr_real.EUVP_WEIGHT}
    lr, hr = Sampler(items, 0).sr_batch(4, 16, 2)
    assert lr.shape == (4, 3, 16, 16) and hr.shape == (4, 3, 32, 32) and lr.dtype == hr.dtype == np.float32
    assert -1 <= lr.min() and lr.max() <= 1 and -1 <= hr.min() and hr.max() <= 1


def test_validation_lr_is_bicubic_plus_jpeg75_and_deterministic(tmp_path):
    ns = [n for n in (f"v_{i:03d}" for i in range(60)) if held_out(n)][:2]
    suim, euvp = _fake_roots(tmp_path, ns, [])
    a = sr_real.validation_triples(4, suim_dir=suim, euvp_dir=euvp)
    b = sr_real.validation_triples(4, suim_dir=suim, euvp_dir=euvp)
    assert len(a) == 2 and all(np.array_equal(x[1], y[1]) for x, y in zip(a, b))
    name, lr, hr, _ = a[0]
    assert hr.shape == (120, 160, 3) and lr.shape == (30, 40, 3)
    assert np.array_equal(lr, jpeg(resize(hr, (40, 30)), 75))


def test_without_data_is_a_clear_error(tmp_path):
    with pytest.raises(FileNotFoundError, match="real training data is missing"):
        sr_real.training_items_sr([], tmp_path / "none", tmp_path / "none")


def test_real_split_sizes():
    root = shared_path("data", "train")
    n_val = len(sr_real.hr_paths("val", root / "suim", root / "euvp_dark"))
    n_train = len(sr_real.hr_paths("train", root / "suim", root / "euvp_dark"))
    assert n_train + n_val == 1493 + 1200 and 0.07 < n_val / (n_train + n_val) < 0.13
