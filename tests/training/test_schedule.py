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
