"""The real VGG-19 trunk (relu3_1) content loss and the real-EUVP FUnIE-GAN data builder."""

import cv2
import numpy as np
import pytest

torch = pytest.importorskip("torch")

from conftest import shared_path, underwater_image  # noqa: E402

from training import euvp_real  # noqa: E402
from training import losses as L  # noqa: E402

CAFFE_MEAN_BGR = (103.939, 116.779, 123.68)


@pytest.fixture(scope="module")
def trunk_path():
    return shared_path("reference", "pretrained", "vgg19_normalised_to_relu3_1.pth")


@pytest.fixture(scope="module")
def content(trunk_path):
    return L.make_content(trunk_path)


def test_layer0_is_the_caffe_preprocessing(content):
    """Read correctly, layer 0 maps RGB [0, 1] to BGR × 255 − the ImageNet mean (Caffe VGG)."""
    x = torch.rand(1, 3, 8, 8)
    with torch.no_grad():
        y = content.trunk[0](x)
    want = torch.stack(
        [x[:, 2] * 255 - CAFFE_MEAN_BGR[0], x[:, 1] * 255 - CAFFE_MEAN_BGR[1], x[:, 0] * 255 - CAFFE_MEAN_BGR[2]], 1
    )
    assert torch.allclose(y, want, atol=1e-3)


def test_trunk_layout_and_frozen(content):
    convs = [m for m in content.trunk if isinstance(m, torch.nn.Conv2d)]
    assert [c.out_channels for c in convs] == [3, 64, 64, 128, 128, 256]
    assert not any(p.requires_grad for p in content.parameters())
    content.train()
    assert not content.trunk.training  # stays in eval mode inside a training loop


def test_relu1_1_detects_edges_and_relu3_1_is_not_degenerate(content):
    """conv1_1 of a real VGG answers a step edge far more than a flat field; relu3_1 features of an
    underwater-looking image are neither all zero nor all active."""
    flat = torch.full((1, 3, 32, 32), 0.5)
    edge = flat.clone()
    edge[..., 16:] = 0.9
    relu1_1 = torch.nn.Sequential(*list(content.trunk)[:4])
    with torch.no_grad():
        d_flat = (relu1_1(flat) - relu1_1(flat)[..., 8:9, 8:9]).abs().mean()
        d_edge = (relu1_1(edge) - relu1_1(flat)).abs()[..., 4:28, 12:20].mean()
    assert float(d_flat) < 1e-4 and float(d_edge) > 0.3
    img = torch.from_numpy(underwater_image(128, 96).astype(np.float32) / 255).permute(2, 0, 1)[None]
    with torch.no_grad():
        f = content.trunk(img)
    active = float((f > 0).float().mean())
    assert f.shape == (1, 256, 24, 32) and 0.05 < active < 0.95


def test_content_term_zero_on_identical_grows_with_distortion_and_has_gradient(content):
    rng = np.random.default_rng(0)
    ref = underwater_image(128, 128, seed=1).astype(np.float32) / 127.5 - 1
    ref_t = torch.from_numpy(ref).permute(2, 0, 1)[None]
    noisy = (ref_t + torch.from_numpy(rng.normal(0, 0.05, ref_t.shape).astype(np.float32))).clamp(-1, 1)
    blurred = torch.from_numpy(cv2.GaussianBlur(ref, (0, 0), 3)).permute(2, 0, 1)[None]
    other = torch.flip(ref_t, dims=(2, 3))  # the same colours, other content at every place
    assert float(content(ref_t, ref_t)) == 0.0
    l_noise, l_blur, l_other = (
        float(content(noisy, ref_t)),
        float(content(blurred, ref_t)),
        float(content(other, ref_t)),
    )
    assert 0 < l_noise < l_blur and l_noise < l_other  # mild noise is closer in feature space than lost detail
    assert 0.05 < l_other < 10.0  # relative feature error: O(1) for unrelated content
    p = noisy.clone().requires_grad_(True)
    content(p, ref_t).backward()
    assert p.grad is not None and float(p.grad.abs().sum()) > 0


def test_funie_objective_includes_the_content_term(content):
    """L = λadv·L_cGAN + 0.7·L1 + 0.3·L_con (Ch. 5): removing L_con changes the total."""
    a = torch.rand(2, 3, 64, 64) * 2 - 1
    b = torch.rand(2, 3, 64, 64) * 2 - 1
    t = L.funie_paired_g(a, b, None, content)
    assert float(t["content"]) > 0
    assert float(t["total"]) == pytest.approx(0.7 * float(t["l1"]) + 0.3 * float(t["content"]), rel=1e-5)


def test_content_crop_is_a_window_of_both_images(trunk_path):
    c = L.VGGTrunkContent(trunk_path, crop=32)
    x = torch.rand(1, 3, 64, 64) * 2 - 1
    y = x.clone()
    y[..., :, :] = x  # identical → zero whatever window is drawn
    assert float(c(x, y)) == 0.0
    y[..., 0, 0] += 1.0  # a difference only in one corner pixel: most windows miss it
    vals = [float(c(x, y)) for _ in range(12)]
    assert min(vals) == 0.0


def _fake_euvp(root, names):
    for sub in ("distorted", "reference"):
        (root / sub).mkdir(parents=True, exist_ok=True)
    for i, n in enumerate(names):
        img = underwater_image(256, 256, seed=i)
        cv2.imwrite(str(root / "reference" / f"{n}.jpg"), img[..., ::-1])
        cv2.imwrite(str(root / "distorted" / f"{n}.jpg"), (img * 0.6).astype(np.uint8)[..., ::-1])
    (root / "distorted" / "orphan.jpg").write_bytes((root / "distorted" / f"{names[0]}.jpg").read_bytes())


def test_euvp_split_is_fixed_by_name_and_the_mix_yields_training_batches(tmp_path):
    names = [f"im_{i:03d}" for i in range(40)]
    _fake_euvp(tmp_path, names)
    val = {p.stem for p, _ in euvp_real.euvp_pairs("val", tmp_path)}
    train = {p.stem for p, _ in euvp_real.euvp_pairs("train", tmp_path)}
    assert val == {n for n in names if euvp_real.is_validation(n)} and val and not (val & train)
    assert val | train == set(names)  # the orphan (no reference) is skipped
    with pytest.raises(ValueError):
        euvp_real.euvp_pairs("test", tmp_path)
    items, desc = euvp_real.training_mix(root=tmp_path)
    assert len(items) == 3 * len(train) and desc["data"] == "euvp-real"
    w = np.array([i.weight for i in items])
    assert w[: len(train)].sum() / w.sum() == pytest.approx(
        euvp_real.PAIR_WEIGHT / (euvp_real.PAIR_WEIGHT + euvp_real.DEGRADED_WEIGHT + euvp_real.IDENTITY_WEIGHT)
    )
    from training.data import Sampler

    x, y = Sampler(items, 0).enhance_batch(3, 256)
    assert x.shape == y.shape == (3, 3, 256, 256) and x.dtype == np.float32
    assert x.min() >= -1 and x.max() <= 1 and y.min() >= -1 and y.max() <= 1


def test_euvp_mix_without_data_is_a_clear_error(tmp_path):
    with pytest.raises(FileNotFoundError, match="EUVP"):
        euvp_real.training_mix(root=tmp_path)


def test_real_euvp_split_sizes():
    root = shared_path("data", "train", "euvp_dark")
    assert (len(euvp_real.euvp_pairs("train", root)), len(euvp_real.euvp_pairs("val", root))) == (1071, 129)


def test_euvp_scenes_mix_adds_suim_training_frames_at_a_fixed_share(tmp_path):
    names = [f"im_{i:03d}" for i in range(30)]
    _fake_euvp(tmp_path / "euvp", names)
    suim = tmp_path / "suim"
    (suim / "images").mkdir(parents=True)
    (suim / "masks").mkdir()
    stems = [f"s_{i:03d}" for i in range(25)]
    for i, n in enumerate(stems):
        cv2.imwrite(str(suim / "images" / f"{n}.jpg"), underwater_image(320, 240, seed=50 + i)[..., ::-1])
        cv2.imwrite(str(suim / "masks" / f"{n}.png"), np.zeros((240, 320, 3), np.uint8))
    items, desc = euvp_real.training_mix(root=tmp_path / "euvp", weights=euvp_real.SCENE_WEIGHTS, suim_dir=suim)
    assert desc["data"] == "euvp-real-scenes" and "SUIM training frames" in desc["real"]
    scene = [i for i in items if i.name.startswith("suim:")]
    assert {i.name.split(":")[1][:-4] for i in scene} == {n for n in stems if not euvp_real.is_validation(n)}
    assert all(i.input is None and i.degrade == "shallow" for i in scene)  # degraded on the fly
    w = np.array([i.weight for i in items])
    share = sum(i.weight for i in scene) / w.sum()
    assert share == pytest.approx(euvp_real.SCENE_WEIGHTS[3] / sum(euvp_real.SCENE_WEIGHTS))
    from training.data import Sampler

    x, y = Sampler(scene, 0).enhance_batch(2, 128)
    assert x.shape == y.shape == (2, 3, 128, 128) and not np.array_equal(x, y)
