import numpy as np
import pytest

torch = pytest.importorskip("torch")

from training import losses as L  # noqa: E402
from training.models.srdrm import SRDRM  # noqa: E402


def _img(v):  # [0,1] intensity v → [-1,1] RGB tensor
    return torch.full((1, 3, 8, 8), v) * 2 - 1


def test_cmi_of_known_mask():
    img = _img(0.2)
    img[:, :, :4] = 0.8 * 2 - 1  # top half bright
    mask = torch.zeros(1, 1, 8, 8)
    mask[:, :, :4] = 1
    assert float(L.cmi(img, mask)) == pytest.approx((0.8 - 0.2) / (0.8 + 0.2), abs=1e-5)
    assert float(L.contrast_loss(img, img, mask, mask)) == pytest.approx(0.0, abs=1e-10)


def test_chrominance_terms_zero_for_identical_and_positive_otherwise():
    a = torch.rand(2, 3, 16, 16) * 2 - 1
    assert float(L.chroma_lr(a, a)) == 0.0 and float(L.chroma_hr(a, a)) == 0.0
    b = a.clone()
    b[:, 0] += 0.2
    assert float(L.chroma_lr(b, a)) == pytest.approx(4 * 0.1**2 + 0.1**2, rel=1e-4)
    assert float(L.chroma_hr(b, a)) > 0


def test_sobel_sharpness():
    x = torch.zeros(1, 3, 16, 16) - 1
    x[:, :, :, 8:] = 1  # a vertical edge
    assert float(L.sharpness(x, x)) == 0.0
    blurred = torch.nn.functional.avg_pool2d(x, 3, 1, 1, count_include_pad=False)
    assert float(L.sharpness(blurred, x)) > 0
    ix, iy = L.sobel(L.intensity(x))
    assert float(iy.abs().max()) == 0.0 and float(ix.abs().max()) == pytest.approx(4.0)


def test_ssim_and_substitute():
    a = torch.rand(1, 3, 32, 32)
    assert float(L.ssim(a, a)) == pytest.approx(1.0, abs=1e-5)
    x = a * 2 - 1
    assert float(L.content_substitute(x, x)) == pytest.approx(0.0, abs=1e-5)


def test_deep_sesr_loss_terms():
    enh, lr = torch.rand(2, 3, 8, 8) * 2 - 1, torch.rand(2, 3, 8, 8) * 2 - 1
    sr, hr = torch.rand(2, 3, 16, 16) * 2 - 1, torch.rand(2, 3, 16, 16) * 2 - 1
    sal = torch.rand(2, 1, 8, 8) * 0.8 + 0.1
    mask = (torch.rand(2, 1, 8, 8) > 0.5).float()
    t = L.deep_sesr_loss((enh, sr, sal), lr, hr, mask, torch.tensor([1.0, 0.0]), L.content_substitute)
    for k in ("saliency", "contrast", "colour_lr", "colour_hr", "content_lr", "content_hr", "sharpness"):
        assert np.isfinite(float(t[k])), k
    same = L.deep_sesr_loss((lr, hr, mask.clamp(0.001, 0.999)), lr, hr, mask, torch.ones(2), L.content_substitute)
    assert float(same["colour_lr"]) == 0 and float(same["sharpness"]) == 0 and float(same["contrast"]) < 1e-6


def test_one_training_step_decreases_the_loss_on_a_fixed_batch():
    torch.manual_seed(0)
    net = SRDRM(2, width=0.25, n_res=1)
    opt = torch.optim.Adam(net.parameters(), 1e-3)
    lr = torch.rand(2, 3, 12, 12) * 2 - 1
    hr = torch.nn.functional.interpolate(lr, scale_factor=2, mode="bilinear")
    net.train()
    before = float(L.srdrm_loss(net(lr), hr)["total"])
    for _ in range(3):
        loss = L.srdrm_loss(net(lr), hr)["total"]
        opt.zero_grad()
        loss.backward()
        opt.step()
    after = float(L.srdrm_loss(net(lr), hr)["total"])
    assert after < before


def test_ssim_only_substitute_and_its_choice():
    a = torch.rand(1, 3, 32, 32) * 2 - 1
    b = (a + 0.3 * torch.randn_like(a)).clamp(-1, 1)
    assert float(L.content_ssim(a, a)) == pytest.approx(0.0, abs=1e-5)
    assert 0.0 < float(L.content_ssim(a, b)) < float(L.content_substitute(a, b))
    assert L.make_content(None, substitute="ssim") is L.content_ssim
    with pytest.raises(ValueError, match="unknown content substitute"):
        L.make_content(None, substitute="vgg")
