import numpy as np
import pytest

from app.metrics.segmentation import SUIM_CLASSES, rgb_to_suim, suim_to_rgb
from synth.samples import SampleGenerator
from synth.scene.world import SALIENT

SIZE = (160, 120)


@pytest.fixture(scope="module")
def suim_samples():
    gen = SampleGenerator("suim", SIZE, seed=11)
    return [gen.sample(i) for i in range(3)]


def test_same_seed_same_output():
    a = SampleGenerator("enhance", SIZE, seed=4).sample(2)
    b = SampleGenerator("enhance", SIZE, seed=4).sample(2)
    for k in ("clean", "degraded", "depth", "range", "classes", "saliency", "instances", "boxes", "keypoints"):
        assert np.array_equal(getattr(a, k), getattr(b, k)), k
    assert a.water == b.water
    assert a.manifest() == b.manifest()
    c = SampleGenerator("enhance", SIZE, seed=4).sample(3)
    assert not np.array_equal(a.degraded, c.degraded)


def test_layers_shapes_and_types(suim_samples):
    s = suim_samples[0]
    W, H = SIZE
    assert s.clean.shape == s.degraded.shape == (H, W, 3) and s.clean.dtype == np.uint8
    assert s.depth.shape == (H, W) and s.depth.dtype == np.float32
    assert np.all(s.depth[s.instances == 0] == 0) and np.all(s.depth[s.instances > 0] > 0)
    assert np.all(s.range >= s.depth - 1e-4)
    assert s.camera.K.shape == (3, 3) and s.camera.T_world_cam.shape == (4, 4)


def test_class_map_colours_are_exactly_the_suim_codes(suim_samples):
    official = {c.rgb for c in SUIM_CLASSES}
    seen = set()
    for s in suim_samples:
        rgb = s.class_rgb
        colours = {tuple(int(v) for v in c) for c in np.unique(rgb.reshape(-1, 3), axis=0)}
        assert colours <= official
        seen |= colours
        assert np.array_equal(rgb, suim_to_rgb(s.classes))
        assert np.array_equal(rgb_to_suim(rgb), s.classes)
        assert np.array_equal(s.saliency.astype(bool), np.isin(s.classes, SALIENT))
    assert len(seen) >= 4  # water, sea-floor and a few object classes


def test_boxes_enclose_their_instances(suim_samples):
    for s in suim_samples:
        for b, inst in zip(s.boxes.astype(int), s.box_instances):
            ys, xs = np.nonzero(s.instances == inst)
            assert xs.min() == b[0] and ys.min() == b[1] and xs.max() + 1 == b[2] and ys.max() + 1 == b[3]


def test_projected_keypoints_land_on_the_divers_pixels():
    gen = SampleGenerator("divers", (320, 240), seed=3)
    total = 0
    for i in range(4):
        s = gen.sample(i)
        for kp, vis, inst in zip(s.keypoints, s.keypoints_visible, s.diver_instances):
            for (u, v), ok in zip(kp, vis):
                if ok:
                    total += 1
                    assert s.instances[int(round(v)), int(round(u))] == inst
            # the 3-D joints project to the stored 2-D key-points
        uv, _ = s.camera.project(s.keypoints_3d.reshape(-1, 3))
        assert np.allclose(uv.reshape(s.keypoints.shape), s.keypoints, atol=1e-3)
    assert total >= 20
