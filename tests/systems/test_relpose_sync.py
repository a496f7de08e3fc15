"""Timestamp buffer pairing of leader and follower frames."""

import pytest

from app.systems.relative_pose.sync import SyncBuffer


def test_pairs_nearest_within_window():
    b = SyncBuffer(window_s=0.05)
    out = []
    for t in (0.00, 0.10, 0.20, 0.30):
        out += b.push("leader", t, f"L{t}")
    for t in (0.02, 0.13, 0.26, 0.33, 0.50):
        out += b.push("follower", t, f"F{t}")
    # (L0.3, F0.33) is not final yet: a leader frame before 0.38 s could still be closer to F0.33
    assert [(a.item, f.item) for a, f in out] == [("L0.0", "F0.02"), ("L0.1", "F0.13")]
    out += b.flush()
    assert [(a.item, f.item) for a, f in out] == [("L0.0", "F0.02"), ("L0.1", "F0.13"), ("L0.3", "F0.33")]
    assert b.dropped >= 2  # L0.2 (no follower within 50 ms), F0.26 (its nearest leader was taken)


def test_waits_until_a_pair_is_final_and_flush():
    b = SyncBuffer(window_s=0.05)
    assert b.push("leader", 1.00, "a") == []
    assert b.push("follower", 1.03, "x") == []  # a later leader frame could still be closer
    assert b.push("leader", 1.04, "b") == []
    out = b.push("follower", 1.2, "y") + b.push("leader", 1.3, "c")
    assert [(p.item, q.item) for p, q in out] == [("b", "x")]
    b.push("follower", 1.31, "z")
    assert [(p.item, q.item) for p, q in b.flush()] == [("c", "z")]


def test_rejects_bad_input():
    b = SyncBuffer(0.1)
    b.push("leader", 2.0, None)
    with pytest.raises(ValueError):
        b.push("leader", 1.0, None)
    with pytest.raises(ValueError):
        b.push("camera", 1.0, None)
