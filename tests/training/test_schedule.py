import pytest

from training.schedule import cosine, half_cosine, run_fraction


def test_run_fraction_follows_steps_or_the_time_budget():
    assert run_fraction(50, 100, 0.0, 0.0) == 0.5
    assert run_fraction(10, 100, 30.0, 1.0) == 0.5  # half of a 1-minute budget used
    assert run_fraction(10, 100, 61.0, 1.0) is None  # spent: stop
    assert run_fraction(90, 100, 6.0, 1.0) == 0.9


def test_schedules():
    assert half_cosine(1.0, 0.3) == 1.0 and half_cosine(1.0, 0.5) == pytest.approx(1.0)
    assert half_cosine(1.0, 0.999999) == pytest.approx(0.1)
    assert cosine(2.0, 0.0) == pytest.approx(2.0) and cosine(2.0, 1.0) == pytest.approx(0.02)
    assert cosine(2.0, 0.5) == pytest.approx(2.0 * (0.01 + 0.99 * 0.5))


def test_warmup_factor_set_lr_and_csv_rows(tmp_path):
    import torch

    from training.runlog import append_csv_row
    from training.schedule import set_lr, warmup_factor

    assert [warmup_factor(i, 4) for i in range(5)] == [0.25, 0.5, 0.75, 1.0, 1.0]
    assert warmup_factor(0, 0) == 1.0
    p = torch.nn.Parameter(torch.zeros(1))
    opts = [torch.optim.Adam([p], lr=1.0), None, torch.optim.SGD([p], lr=1.0)]
    set_lr(opts, 0.125)
    assert all(g["lr"] == 0.125 for o in opts if o is not None for g in o.param_groups)
    f = tmp_path / "val.csv"
    append_csv_row(f, {"step": 1, "psnr": 20.5})
    append_csv_row(f, {"step": 2, "psnr": 21.0})
    assert f.read_text().splitlines() == ["step,psnr", "1,20.5", "2,21.0"]
