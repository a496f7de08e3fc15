import pytest

torch = pytest.importorskip("torch")

from training.models.common import count_params  # noqa: E402
from training.models.discriminators import SrdrmDiscriminator  # noqa: E402
from training.models.srdrm import SRDRM, srdrm_gan_generator  # noqa: E402


@pytest.mark.parametrize("scale,n,n_gan", [(2, 830_851, 873_859), (4, 1_901_571, 1_944_579), (8, 2_972_291, 3_015_299)])
def test_parameter_counts(scale, n, n_gan):
    assert count_params(SRDRM(scale)) == n
    assert count_params(srdrm_gan_generator(scale)) == n_gan


@pytest.mark.parametrize("scale", [2, 4, 8])
def test_sr_output_exactly_scale_times_input(scale):
    m = SRDRM(scale, width=0.25, n_res=1).eval()
    with torch.no_grad():
        y = m(torch.zeros(1, 3, 11, 7))
    assert y.shape == (1, 3, 11 * scale, 7 * scale)


def test_discriminator():
    d = SrdrmDiscriminator()
    assert count_params(d) == 5_219_137
    assert SrdrmDiscriminator(width=0.25)(torch.zeros(1, 3, 480, 640)).shape == (1, 1, 30, 40)


def test_interpolation_init_starts_as_bicubic_and_keeps_its_path_frozen():
    import numpy as np
    from PIL import Image

    from training.models.srdrm import freeze_interpolation_path, interpolation_init

    rng = np.random.default_rng(0)
    small = rng.uniform(0, 1, (6, 8, 3))
    lr = np.asarray(Image.fromarray((small * 255).astype(np.uint8)).resize((32, 24), Image.BICUBIC))
    x = torch.from_numpy(lr.astype(np.float32).transpose(2, 0, 1)[None] / 127.5 - 1)
    m = interpolation_init(SRDRM(2, width=0.25)).eval()
    with torch.no_grad():
        y = m(x)[0].numpy().transpose(1, 2, 0)
    ref = np.asarray(Image.fromarray(lr).resize((64, 48), Image.BICUBIC)).astype(np.float32) / 127.5 - 1
    inner = np.abs(y - ref)[4:-4, 4:-4]
    assert inner.mean() < 0.02  # interior matches bicubic closely (borders see zero padding)
    freeze_interpolation_path(m)
    m.train()
    m(x).mean().backward()
    assert float(m.out.weight.grad[:, :48].abs().max()) == 0.0
    assert float(m.blocks[0].head[0][1].weight.grad[:6].abs().max()) == 0.0
