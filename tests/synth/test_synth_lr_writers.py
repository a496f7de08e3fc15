import json

import numpy as np
import pytest

from synth.datasets import SyntheticDataset, make_lr
from synth.samples import SampleGenerator
from synth.writers import DatasetWriter, read_dataset


@pytest.mark.parametrize("size", [(640, 480), (320, 240), (250, 170)])
@pytest.mark.parametrize("factor", [2, 3, 4, 8])
@pytest.mark.parametrize("order", ["U", "F", "O"])
def test_lr_sizes_are_exact(size, factor, order):
    img = np.random.default_rng(0).integers(0, 255, (size[1], size[0], 3), dtype=np.uint8)
    lr = make_lr(img, factor, order, np.random.default_rng(1))
    assert lr.shape == (size[1] // factor, size[0] // factor, 3) and lr.dtype == np.uint8


def test_set_orders_differ():
    img = np.random.default_rng(0).integers(0, 255, (96, 128, 3), dtype=np.uint8)
    assert not np.array_equal(make_lr(img, 4, "U"), make_lr(img, 4, "O"))


def test_iterable_dataset_tasks():
    ds = SyntheticDataset("sesr", n=2, size=(96, 72), seed=1, factor=3)
    items = list(ds)
    assert len(items) == 2 == len(ds)
    lrd, hr, sal = items[0]
    assert lrd.shape == (24, 32, 3) and hr.shape == (72, 96, 3) and sal.shape == (72, 96)
    a, b = ds.shard(0, 2), ds.shard(1, 2)
    assert len(a) == 1 and len(b) == 1
    assert np.array_equal(next(iter(b))[1], items[1][1])


@pytest.mark.parametrize("layout", ["euvp", "ufo120", "usr248", "suim", "saliency", "full"])
def test_writers_round_trip(tmp_path, layout):
    gen = SampleGenerator("suim", (96, 72), seed=7)
    samples = [gen.sample(i) for i in range(2)]
    with DatasetWriter(tmp_path, layout, {"mode": "suim"}, factor=2, factors=(2, 4)) as w:
        for s in samples:
            w.add(s)
    man, arrays = read_dataset(tmp_path)
    assert man["layout"] == layout and len(man["samples"]) == 2
    json.dumps(man)
    e = man["samples"][0]
    assert e["water"] == samples[0].water.to_dict() and e["camera"]["K"] == samples[0].camera.K.tolist()
    a, s = arrays[0], samples[0]
    if layout == "euvp":
        assert np.abs(a["A"].astype(int) - s.degraded).mean() < 6 and np.abs(a["B"].astype(int) - s.clean).mean() < 6
    elif layout == "ufo120":
        assert a["lrd"].shape == (36, 48, 3) and np.array_equal(a["mask"] > 127, s.saliency > 0)
    elif layout == "usr248":
        assert np.array_equal(a["hr"], s.clean) and a["lr_2x"].shape == (36, 48, 3) and a["lr_4x"].shape == (18, 24, 3)
    elif layout == "suim":
        assert np.array_equal(a["mask"], s.class_rgb)
    elif layout == "saliency":
        assert np.array_equal(a["mask"] > 127, s.saliency > 0)
    else:
        assert np.array_equal(a["clean"], s.clean) and np.array_equal(a["degraded"], s.degraded)
        assert np.array_equal(a["classes"], s.class_rgb) and np.array_equal(a["instances"], s.instances)
        assert np.allclose(a["depth"] / 1000.0, s.depth, atol=6e-4)


def test_writer_multiview_round_trip(tmp_path):
    mv = SampleGenerator("multiview", (80, 60), seed=1, followers=1).sample(0)
    with DatasetWriter(tmp_path, "full") as w:
        w.add(mv, "scene")
    man, arrays = read_dataset(tmp_path)
    assert set(man["samples"][0]["files"]) == {"leader_left", "leader_right", "follower_0"}
    assert np.array_equal(arrays[0]["follower_0/degraded"], mv.followers[0].degraded)
    assert np.allclose(np.asarray(man["samples"][0]["T_leader_follower"][0]), mv.T_leader_follower[0])
