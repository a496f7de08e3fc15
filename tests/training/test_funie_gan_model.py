from pathlib import Path

import pytest

torch = pytest.importorskip("torch")

from training.models.common import count_params, keras_same_pad  # noqa: E402
from training.models.discriminators import FunieDiscriminator  # noqa: E402
from training.models.funie_gan import FunieGanUP, FunieGenerator  # noqa: E402

D_STATE = (
    Path(__file__).resolve().parents[3]
    / "shared"
    / "reference"
    / "architectures"
    / "funie_gan_discriminator.pytorch_state_dict.pth"
)


def test_keras_same_padding_table():
    assert keras_same_pad(256, 5, 2) == (1, 2)
    assert keras_same_pad(128, 4, 2) == (1, 1)
    assert keras_same_pad(32, 3, 2) == (0, 1)
    assert keras_same_pad(99, 4, 1) == (1, 2)


def test_generator_parameter_count_matches_released_graph():
    assert count_params(FunieGenerator()) == 4_215_843


def test_generator_layers_follow_the_keras_graph():
    g = FunieGenerator()
    bns = [m for m in g.modules() if isinstance(m, torch.nn.BatchNorm2d)]
    assert len(bns) == 8 and all(b.eps == 1e-3 and b.momentum == pytest.approx(0.2) for b in bns)
    pads = [m.padding for m in g.modules() if isinstance(m, torch.nn.ZeroPad2d)]
    assert pads[:5] == [(1, 2, 1, 2), (1, 1, 1, 1), (1, 1, 1, 1), (0, 1, 0, 1), (0, 1, 0, 1)]
    assert pads[-1] == (1, 2, 1, 2)  # 4×4 stride-1 output conv


def test_generator_output_shape_and_range():
    g = FunieGenerator(width=0.25).eval()
    with torch.no_grad():
        y = g(torch.rand(2, 3, 256, 256) * 2 - 1)
    assert y.shape == (2, 3, 256, 256)
    assert float(y.abs().max()) <= 1.0


def test_discriminator_layout_and_count():
    d = FunieDiscriminator()
    assert count_params(d, buffers=False) == 696_672
    assert len(d.state_dict()) == 24
    out = d(torch.zeros(1, 3, 256, 256), torch.zeros(1, 3, 256, 256))
    assert out.shape == (1, 1, 16, 16)


@pytest.mark.skipif(not D_STATE.exists(), reason="shared reference state dict not present")
def test_discriminator_loads_authors_state_dict_strictly():
    d = FunieDiscriminator()
    sd = torch.load(D_STATE, map_location="cpu")
    d.load_state_dict(sd, strict=True)
    assert int(d.model[3].num_batches_tracked) == 951102


def test_unpaired_container():
    m = FunieGanUP(width=0.25, d_width=0.25)
    x = torch.zeros(1, 3, 64, 64)
    assert m(x).shape == x.shape
    assert m.d_x(x).shape == (1, 1, 4, 4)
