"""`seascope bench pose` JSON: the contract keys, the per-stage timing breakdown, rank-1 per cue."""

import pytest


def test_bench_json_has_contract_keys_and_timing_breakdown():
    pytest.importorskip("synth.samples")
    from app.systems.relative_pose.bench import run_bench

    out = run_bench(scenes=1, followers=2, size=(320, 240), seed=3)
    assert out["data"]["scenes"] == 1
    r = out["results"][0]
    assert r["keypoints"].startswith("noisy-GT")
    assert r["estimates"] == 2 and 0.0 <= r["failure_rate"] <= 1.0
    for k in ("rotation_error_deg", "translation_error_pct"):
        assert {"median", "p90", "n"} <= set(r[k])
    stages = r["stage_ms_per_estimate"]
    assert {"reid", "association", "triangulate", "pnp", "joint_ba", "refine", "total"} <= set(stages)
    assert all(v["median"] >= 0 for v in stages.values())
    assert r["estimate_ms"]["cpu_median"] > 0
    cues = {c for b in r["reid_rank1_by_angle_deg"].values() for c in b}
    assert {"ssim", "geometry", "final_association"} <= cues
    assert set(r["acceptance"]) == {
        "median_rotation_le_1deg",
        "median_translation_le_2pct",
        "failures_le_10pct",
        "median_estimate_le_500ms",
        "rank1_ge_0.9_up_to_135deg",
    }
    assert "without_refinement" not in r


def test_bench_oracle_reid_uses_ground_truth_association():
    pytest.importorskip("synth.samples")
    from app.systems.relative_pose.bench import run_bench

    r = run_bench(scenes=1, followers=2, size=(320, 240), seed=3, oracle=True)["results"][0]
    assert r["association"] == "ground truth (oracle)"
    fin = [b["final_association"] for b in r["reid_rank1_by_angle_deg"].values() if "final_association" in b]
    assert fin and all(v["rank1"] == 1.0 for v in fin if v["queries"])
