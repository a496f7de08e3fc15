"""SUIM-Net RSB / VGG (Ch. 8; architectures.md §5): parameter counts, shapes, targets, training step."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from training.models.suim_net import (
    FIVE,
    FIVE_INDEX,
    SuimExport,
    SuimNet,
    five_class_target,
    param_count,
    saliency_target,
)


@pytest.mark.parametrize(
    "arch,counts",
    [
        ("rsb", {5: 3_863_941, 8: 3_865_672, 1: 3_861_633}),
        ("vgg", {5: 12_219_525, 8: 12_224_712, 1: 12_212_609}),
    ],
)
def test_published_parameter_counts(arch, counts):
    for n, expected in counts.items():
        assert param_count(arch, n) == expected


@pytest.mark.parametrize(
    "arch,hw", [("rsb", (240, 320)), ("rsb", (120, 160)), ("vgg", (256, 320)), ("vgg", (128, 160))]
)
def test_output_shapes_match_input(arch, hw):
    net = SuimNet(arch, 0.125, heads=("c5", "c8", "sal")).eval()
    with torch.no_grad():
        out = net(torch.rand(1, 3, *hw))
    assert {k: tuple(v.shape) for k, v in out.items()} == {"c5": (1, 5, *hw), "c8": (1, 8, *hw), "sal": (1, 1, *hw)}


def test_export_wrapper_gives_probabilities():
    net = SuimNet("rsb", 0.125).eval()
    with torch.no_grad():
        p5, p8 = SuimExport(net)(torch.rand(1, 3, 120, 160))
    assert float(p5.min()) >= 0 and float(p5.max()) <= 1
    assert torch.allclose(p8.sum(1), torch.ones(1, 120, 160), atol=1e-5)


def test_bad_arguments():
    with pytest.raises(ValueError):
        SuimNet("resnet")
    with pytest.raises(ValueError):
        SuimNet("rsb", heads=("c3",))


def test_targets():
    lab = np.array([[0, 1, 2, 3], [4, 5, 6, 7]], np.uint8)
    t = five_class_target(lab)
    assert t.shape == (5, 2, 4)
    for ch, idx in enumerate(FIVE_INDEX):
        assert np.array_equal(t[ch], (lab == idx).astype(np.float32)), FIVE[ch]
    assert t[:, 0, 0].sum() == 0 and t[:, 0, 2].sum() == 0 and t[:, 1, 3].sum() == 0  # BW, PF, SR = background
    s = saliency_target(lab)
    assert s.tolist() == [[0, 1, 0, 1], [1, 0, 1, 0]]
    assert saliency_target(lab, wr_value=0.8)[0, 3] == pytest.approx(0.8)  # the authors' code value


def test_one_training_step_reduces_loss_on_a_fixed_batch():
    from training.suim_train import sample_batch, suim_loss

    torch.manual_seed(0)
    torch.set_num_threads(1)
    rng = np.random.default_rng(0)
    imgs = rng.integers(0, 256, (2, 72, 96, 3), dtype=np.uint8)
    labs = rng.integers(0, 8, (2, 72, 96), dtype=np.uint8)
    x, y = sample_batch(imgs, labs, 2, (64, 80), rng)
    assert x.shape == (2, 3, 64, 80) and y.shape == (2, 64, 80) and x.max() <= 1.0
    net = SuimNet("vgg", 0.125)
    opt = torch.optim.Adam(net.parameters(), 1e-2)
    xt, yt, ft = torch.from_numpy(x), torch.from_numpy(y), torch.from_numpy(five_class_target(y))
    losses = []
    for _ in range(4):
        loss, terms = suim_loss(net(xt), yt, ft)
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(float(loss))
    assert set(terms) == {"bce5", "ce8"}
    assert losses[-1] < losses[0]
