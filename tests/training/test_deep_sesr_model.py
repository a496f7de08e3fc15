import pytest

torch = pytest.importorskip("torch")

from training.models.common import count_params  # noqa: E402
from training.models.deep_sesr import RDB, DeepSESR  # noqa: E402


def test_rdb_parameter_count():
    assert count_params(RDB(64)) == 238_592


def test_fenet1d_2x_parameter_count_matches_released_graph():
    assert count_params(DeepSESR(2)) == 2_457_479


@pytest.mark.parametrize("scale", [2, 3, 4])
def test_outputs_are_exactly_scale_times_input(scale):
    m = DeepSESR(scale, width=0.25, n_rdb=2).eval()
    with torch.no_grad():
        enh, sr, sal = m(torch.zeros(1, 3, 13, 17))
    assert enh.shape == (1, 3, 13, 17)
    assert sr.shape == (1, 3, 13 * scale, 17 * scale)
    assert sal.shape == (1, 1, 13, 17)
    assert 0.0 <= float(sal.min()) and float(sal.max()) <= 1.0


def test_fenet2d_runs():
    m = DeepSESR(2, width=0.25, fenet="2d").eval()
    with torch.no_grad():
        enh, sr, sal = m(torch.zeros(1, 3, 16, 16))
    assert sr.shape == (1, 3, 32, 32) and sal.shape == (1, 1, 16, 16)
