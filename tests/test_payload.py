"""Payload capacity: the definition on hand-built fall rates, and the stage on a tiny configuration."""

from __future__ import annotations

import json

import pytest

from legged_design.analysis.payload import capacity, mass_grid, overall_capacity
from legged_design.stages.payload import evaluate_payload
from legged_design.stages.retrain import run_retraining

THETA = {"hip_roll": {"stiffness": 0.3, "rest_angle": 0.1}, "hip_pitch": {"stiffness": 1.2, "rest_angle": 0.7},
         "knee": {"stiffness": 1.8, "rest_angle": -1.4}}


def test_capacity_is_the_mass_up_to_which_every_lighter_mass_passes():
    masses = mass_grid(1.0, 0.25)
    assert masses == [0.0, 0.25, 0.5, 0.75, 1.0]
    assert capacity(masses, [0.0, 0.02, 0.05, 0.3, 0.0], 0.05) == 0.5  # a pass above a failure does not count
    assert capacity(masses, [0.0] * 5, 0.05) == 1.0
    assert capacity(masses, [0.1, 0.0, 0.0, 0.0, 0.0], 0.05) is None  # fails unloaded: carries nothing
    assert capacity(masses, [0.0, float("nan"), 0.0, 0.0, 0.0], 0.05) == 0.0  # no measurement is no pass
    per_command = {"stand": 1.0, "walk_0.3": 0.5, "walk_0.6": 0.0, "turn_0.5": 0.75}
    assert overall_capacity(per_command, ["stand", "walk_0.3", "turn_0.5"]) == 0.5  # walk_0.6 not required
    assert overall_capacity({**per_command, "turn_0.5": None}, ["stand", "turn_0.5"]) is None


@pytest.mark.slow  # retrains two policies
def test_payload_stage_reports_each_variant_with_seeds_and_commands(make_cfg, tmp_path):
    theta = tmp_path / "theta.json"
    theta.write_text(json.dumps(THETA))
    cfg = make_cfg(f"retrain.theta_file={theta}", "retrain.design_mass=0.5")
    run_retraining(cfg)
    result = evaluate_payload(cfg)
    saved = json.loads((tmp_path / "run" / "eval" / "payload.json").read_text())
    assert set(saved["variants"]) == {"pea", "baseline"} and saved["design_mass"] == 0.5
    for variant, v in result["variants"].items():
        run = result["runs"][f"{variant}_s0"]
        assert v["capacity_kg"]["per_seed"] == [run["capacity_kg"]]
        assert v["capacity_kg"]["mean_failed_as_0"] == (run["capacity_kg"] or 0.0)
        assert v["capacity_kg"]["failed_at_0kg"] == int(run["capacity_kg"] is None)
        for command in ("stand", "walk_0.3", "walk_0.6", "turn_0.5"):
            curve = run["commands"][command]["curve"]
            assert [c["added_mass"] for c in curve] == pytest.approx([0.0, 0.25, 0.5])
            expected = capacity([c["added_mass"] for c in curve], [c["fall_rate"] for c in curve], 0.05)
            assert run["commands"][command]["capacity_kg"] == expected
            assert v["per_command"][command]["fall_rate_at_0kg"]["per_seed"] == [curve[0]["fall_rate"]]
    d = saved["pea_minus_baseline_kg"]
    caps = [result["runs"][f"{v}_s0"]["capacity_kg"] or 0.0 for v in ("pea", "baseline")]
    assert d["pairs"] == 1 and d["per_seed"] == [pytest.approx(caps[0] - caps[1])]
    assert (tmp_path / "run" / "eval" / "payload.png").stat().st_size > 1000
    # a rerun reuses each policy's sweep while checkpoint and protocol match, and sweeps again when not
    cache = tmp_path / "run" / "retrain" / "pea_s0" / "payload_sweep.json"
    stamp = cache.stat().st_mtime_ns
    assert evaluate_payload(cfg)["runs"]["pea_s0"] == result["runs"]["pea_s0"]
    assert cache.stat().st_mtime_ns == stamp
    evaluate_payload(make_cfg(f"retrain.theta_file={theta}", "retrain.design_mass=0.5", "payload.num_envs=3"))
    assert cache.stat().st_mtime_ns != stamp


def test_paired_log_ratio_pairs_seeds_and_leaves_out_zeros():
    from legged_design.analysis.stats import paired_log_ratio

    r = paired_log_ratio([2.0, 4.0, 3.0, None], [1.0, 2.0, 1.5, 1.0])
    assert r["pairs"] == 3 and r["excluded"] == 1
    assert r["ratio"] == pytest.approx(2.0) and r["ratio_ci95"] == pytest.approx([2.0, 2.0])  # no spread
    mixed = paired_log_ratio([2.0, 0.5, 1.0], [1.0, 1.0, 0.0])
    assert mixed["pairs"] == 2 and mixed["ratio"] == pytest.approx(1.0)  # a doubling and a halving cancel
    low, high = mixed["ratio_ci95"]
    assert low < 1.0 < high and low * high == pytest.approx(1.0)  # symmetric on the log scale


def test_paired_difference_pairs_every_seed_and_counts_a_failure_as_the_floor():
    from legged_design.analysis.stats import paired_difference

    r = paired_difference([2.0, None, 3.0, None], [None, 1.0, 1.0, None])
    assert r["pairs"] == 4 and r["per_seed"] == [2.0, -1.0, 2.0, 0.0]
    assert (r["wins"], r["ties"], r["losses"]) == (2, 1, 1)
    assert r["mean"] == pytest.approx(0.75) and r["ci95"][0] < 0.75 < r["ci95"][1]
    # a constant difference has no spread
    assert paired_difference([2.0, 3.0], [1.0, 2.0])["ci95"] == pytest.approx([1.0, 1.0])
