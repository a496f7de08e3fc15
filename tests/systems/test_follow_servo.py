"""Visual-servo controller: sign conventions, saturation, lost-target logic, closed loop."""

import pytest

from app.systems.diver_following.servo import (
    PID,
    PIDGains,
    ServoConfig,
    ServoController,
    box_errors,
    controller_state,
    load_controller_state,
)

W, H = 640, 480


def _box(cx, cy, size=0.3):
    s = size * (W * H) ** 0.5
    return {"box": [cx - s / 2, cy - s / 2, s, s], "score": 0.9, "label": "diver"}


def test_sign_conventions():
    c = ServoController()
    right = c.step(_box(500, 240), W, H, t=0.0)
    assert right["yaw"] > 0 and abs(right["pitch"]) < 1e-9 and right["state"] == "tracking"
    c = ServoController()
    assert c.step(_box(100, 240), W, H, t=0.0)["yaw"] < 0
    c = ServoController()
    assert c.step(_box(320, 60), W, H, t=0.0)["pitch"] > 0  # above centre → nose up
    c = ServoController()
    assert c.step(_box(320, 420), W, H, t=0.0)["pitch"] < 0
    c = ServoController()
    assert c.step(_box(320, 240, size=0.1), W, H, t=0.0)["surge"] > 0  # small = far → forward
    c = ServoController()
    assert c.step(_box(320, 240, size=0.6), W, H, t=0.0)["surge"] < 0  # too close → back off
    e = box_errors([310, 230, 20, 20], W, H, 0.3)
    assert abs(e[0]) < 1e-9 and abs(e[1]) < 1e-9


def test_saturation_and_anti_windup():
    pid = PID(PIDGains(kp=10, ki=5, kd=0, limit=0.4, i_limit=0.2))
    outs = [pid.step(1.0, 0.1) for _ in range(100)]
    assert max(outs) == pytest.approx(0.4) and pid.integral == pytest.approx(0.2)
    cfg = ServoConfig.from_params({"yaw_kp": 50, "yaw_limit": 0.5, "surge_limits": [-0.1, 0.2]})
    c = ServoController(cfg)
    out = c.step(_box(639, 240, size=0.01), W, H, t=0.0)
    assert out["yaw"] == pytest.approx(0.5) and out["surge"] == pytest.approx(0.2)
    out = c.step(_box(320, 240, size=0.95), W, H, t=0.1)
    assert out["surge"] >= -0.1 - 1e-9


def test_lost_after_n_low_confidence_frames():
    c = ServoController(ServoConfig(lost_after=27))
    c.step(_box(500, 240), W, H, t=0.0)
    low = {**_box(500, 240), "score": 0.3}
    states = [c.step(low if k % 2 else None, W, H, t=0.1 * (k + 1))["state"] for k in range(27)]
    assert states[:26] == ["uncertain"] * 26 and states[26] == "lost"
    out = c.step(None, W, H, t=3.0)
    assert out["state"] == "lost" and out["surge"] == 0 and out["search"] == "yaw-right" and out["yaw"] > 0
    back = c.step(_box(320, 240), W, H, t=3.1)
    assert back["state"] == "tracking" and back["low_confidence_run"] == 0


def test_coasting_decays_and_idle_hovers():
    c = ServoController()
    assert c.step(None, W, H, t=0)["search"] == "hover"
    c.step(_box(600, 240), W, H, t=0.1)
    y0 = c.last_cmd["yaw"]
    y1 = c.step(None, W, H, t=0.2)["yaw"]
    assert 0 < y1 < y0


def test_state_roundtrip():
    c = ServoController()
    for k in range(5):
        c.step(_box(400 + k, 200), W, H, t=0.1 * k)
    st = controller_state(c)
    c2 = load_controller_state(ServoController(), st)
    a = c.step(_box(420, 210), W, H, t=0.6)
    b = c2.step(_box(420, 210), W, H, t=0.6)
    assert a == b
    with pytest.raises(ValueError):
        load_controller_state(ServoController(), {"state": "flying"})
    with pytest.raises(ValueError):
        ServoConfig.from_params({"warp_speed": 9})


def test_closed_loop_keeps_diver_centred():
    from app.systems.diver_following.bench import simulate_follow

    r = simulate_follow(seconds=40.0)
    assert r["mean_centre_error"] < 0.12 and r["max_centre_error"] < 0.3
    assert r["mean_size_error"] < 0.2 and r["visible_fraction"] == 1.0
    assert "lost" not in r["states"]
    r = simulate_follow(seconds=40.0, blackout=(15.0, 19.0))  # 40 frames without detections
    trace = r["trace"]
    assert "lost" in trace[150:195] and trace[-1] == "tracking"
