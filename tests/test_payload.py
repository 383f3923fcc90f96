"""Payload capacity: the task definition and the falls-only one on hand-built grids, the summary over seeds on
hand-built sweeps (PEA against each no-spring variant, the bootstrap and the probability of improvement), and the
stage on a tiny configuration."""

from __future__ import annotations

import json

import numpy as np
import pytest
from omegaconf import OmegaConf

from legged_design.analysis import payload
from legged_design.analysis.payload import (
    capacity,
    capacity_summary,
    check_commands,
    mass_grid,
    overall_capacity,
    payload_result,
    summary_lines,
    task_capacity,
)
from legged_design.errors import ConfigError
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


T1 = 12.706204736174698  # Student t, 97.5 % quantile, 1 degree of freedom (two seeds)
TASK = {"max_fall_rate": 0.05, "walk_speed_tolerance": 0.5, "walk_min_speed": 0.1, "walk_max_lateral_speed": 0.15,
        "walk_max_yaw_rate": 0.3, "turn_min_fraction": 0.5, "stand_max_speed": 0.1, "stand_max_yaw_rate": 0.2}


def at(mass: float, fall: float = 0.0, vx: float = 0.0, yaw: float = 0.0, speed: float = 0.0) -> dict:
    """A payload row: the task cell at one added mass."""
    return {"added_mass": mass, "fall_rate": fall, "vx_mean": vx, "vy_mean": 0.0, "vy_abs_mean": 0.0,
            "yaw_mean": yaw, "yaw_abs_mean": abs(yaw), "speed_abs_mean": speed}


def test_the_task_capacity_stops_at_the_first_mass_where_the_command_is_not_done():
    # standing: at 1 kg the robots drift at 0.3 m/s without falling; the falls-only capacity does not see it
    stand = [at(0.0), at(0.5, speed=0.05), at(1.0, speed=0.3), at(1.5)]
    assert task_capacity(stand, (0.0, 0.0, 0.0), TASK) == 0.5
    assert capacity([r["added_mass"] for r in stand], [r["fall_rate"] for r in stand], 0.05) == 1.5
    # walking 0.3 m/s: creeping at 0.02 m/s unloaded carries nothing, whatever the falls say
    walk = [at(0.0, vx=0.02), at(0.5, vx=0.3)]
    assert task_capacity(walk, (0.3, 0.0, 0.0), TASK) is None
    assert task_capacity([at(0.0, vx=0.3), at(0.5, vx=0.2), at(1.0, vx=0.3, fall=0.1)], (0.3, 0.0, 0.0), TASK) == 0.5
    # turning the wrong way at 0.5 kg caps the turn there; the grid is read in increasing mass
    turn = [at(1.0, yaw=0.5), at(0.0, yaw=0.4), at(0.5, yaw=-0.3)]
    assert task_capacity(turn, (0.0, 0.0, 0.5), TASK) == 0.0


def test_a_grid_with_a_gap_is_capped_at_the_first_failure():
    masses = [0.0, 0.5, 1.0, 1.5, 2.0]
    # 1.0 kg fails, 1.5 and 2.0 kg pass again: the capacity stays at 0.5 kg
    assert capacity(masses, [0.0, 0.1, 0.5, 0.0, 0.0], 0.1) == 0.5
    # the grid is read in increasing mass whatever the order given
    assert capacity([1.0, 0.0, 0.5], [0.5, 0.0, 0.1], 0.1) == 0.5
    # at the bound passes
    assert capacity(masses, [0.1] * 5, 0.1) == 2.0
    # the overall capacity is the smallest over the required commands, not over all of them
    per_command = {"stand": 2.0, "walk_0.3": 1.5, "turn_0.5": 0.5, "walk_0.6": None}
    assert overall_capacity(per_command, ["stand", "walk_0.3"]) == 1.5
    assert overall_capacity(per_command, ["stand", "walk_0.3", "turn_0.5"]) == 0.5
    assert overall_capacity(per_command, ["stand", "walk_0.6"]) is None


def test_capacities_over_seeds_leave_out_a_seed_that_fails_unloaded_and_count_it_as_zero_beside():
    s = capacity_summary([0.5, None, 1.0])
    assert s["per_seed"] == [0.5, None, 1.0] and s["seeds"] == 2 and s["failed_at_0kg"] == 1
    assert s["mean"] == pytest.approx(0.75)
    assert s["ci95"] == pytest.approx(T1 * 0.25)  # sd 0.5 / sqrt(2), over sqrt(2) seeds
    assert s["mean_failed_as_0"] == pytest.approx(0.5)  # (0.5 + 0 + 1.0) / 3
    no_failure = capacity_summary([0.5, 0.5])
    assert no_failure["failed_at_0kg"] == 0 and no_failure["mean_failed_as_0"] == pytest.approx(0.5)


def _sweep(overall: float | None, stand: float | None, turn: float | None, fall_at_0: float) -> dict:
    def command(cap: float | None) -> dict:
        return {"curve": [{"added_mass": 0.0, "fall_rate": fall_at_0}], "capacity_kg": cap,
                "fall_rate_at_0kg": fall_at_0}

    return {"commands": {"stand": command(stand), "turn_0.5": command(turn)}, "capacity_kg": overall}


PC = {"commands": ["stand", "turn_0.5"], "required": ["stand", "turn_0.5"], "max_fall_rate": 0.1}


def _result() -> dict:
    runs = {"pea_s0": _sweep(1.0, 1.5, 1.0, 0.0), "pea_s1": _sweep(0.5, 0.5, 1.0, 0.0),
            "baseline_s0": _sweep(0.5, 0.5, 0.5, 0.0), "baseline_s1": _sweep(None, None, 0.5, 0.5)}
    return payload_result(OmegaConf.create(PC), runs, ["pea", "baseline"], [0, 1], 1.0)


def test_the_payload_result_pairs_pea_with_the_baseline_seed_by_seed():
    result = _result()
    assert list(result)[:4] == ["protocol", "design_mass", "variants", "runs"]
    assert result["protocol"] == PC and result["design_mass"] == 1.0
    pea, base = result["variants"]["pea"], result["variants"]["baseline"]
    assert pea["capacity_kg"]["per_seed"] == [1.0, 0.5] and pea["capacity_kg"]["mean"] == pytest.approx(0.75)
    assert base["capacity_kg"]["per_seed"] == [0.5, None] and base["capacity_kg"]["failed_at_0kg"] == 1
    assert base["capacity_kg"]["mean"] == pytest.approx(0.5) and base["capacity_kg"]["mean_failed_as_0"] == 0.25
    assert pea["per_command"]["stand"]["capacity_kg"]["mean"] == pytest.approx(1.0)
    assert base["per_command"]["turn_0.5"]["capacity_kg"]["per_seed"] == [0.5, 0.5]
    assert base["per_command"]["stand"]["fall_rate_at_0kg"]["per_seed"] == [0.0, 0.5]
    # the ratio pairs seed 0 only (seed 1 of the baseline carries nothing): 1.0 / 0.5
    ratio = result["pea_over_baseline"]
    assert ratio["pairs"] == 1 and ratio["excluded"] == 1 and ratio["ratio"] == pytest.approx(2.0)
    # the difference pairs both, the failure counted as 0 kg: 1.0 - 0.5 and 0.5 - 0
    diff = result["pea_minus_baseline_kg"]
    assert diff["per_seed"] == pytest.approx([0.5, 0.5]) and diff["mean"] == pytest.approx(0.5)
    assert (diff["wins"], diff["ties"], diff["losses"]) == (2, 0, 0)
    turn = result["pea_over_baseline_per_command"]["turn_0.5"]
    assert turn["pairs"] == 2 and turn["ratio"] == pytest.approx(2.0)  # 1.0 / 0.5 in both seeds
    stand = result["pea_over_baseline_per_command"]["stand"]
    assert stand["ratio"] == pytest.approx(1.5 / 0.5) and stand["pairs"] == 1


def test_the_payload_result_without_both_variants_has_no_comparison():
    runs = {"pea_s0": _sweep(1.0, 1.5, 1.0, 0.0)}
    result = payload_result(OmegaConf.create(PC), runs, ["pea"], [0], 1.0)
    assert "pea_over_baseline" not in result and summary_lines(result) == [
        "[payload] pea: capacity 1.00 ± nan kg (per seed [1.0])"]


def test_the_payload_summary_lines():
    lines = summary_lines(_result())
    assert lines[0] == "[payload] pea: capacity 0.75 ± 3.18 kg (per seed [1.0, 0.5])"
    assert lines[1] == "[payload] baseline: capacity 0.50 ± nan kg (per seed [0.5, None])"
    assert lines[2] == "[payload] PEA / baseline capacity: ratio 2.000, 95 % CI [nan, nan] (1 paired seeds, 1 excluded)"
    assert lines[3] == ("[payload] PEA - baseline capacity (a seed failing at 0 kg counted as 0 kg): +0.50 kg, "
                        "95 % CI [+0.50, +0.50], PEA ahead in 2 of 2 seeds, behind in 0")
    # PEA 1.0 and 0.5 against 0.5 and 0 (the failure): above in 3 of 4 pairs, a tie in the fourth
    assert lines[4] == ("[payload] PEA against baseline: P(PEA > baseline) 0.875; paired bootstrap (10000 resamples "
                        "of 2 seed pairs): mean difference +0.500 kg, 95 % CI [+0.500, +0.500]")
    assert len(lines) == 5


def _falls_sweep(task: float | None, falls: float | None) -> dict:
    """A sweep with the overall task and falls-only capacities (one command, stand)."""
    command = {"curve": [{"added_mass": 0.0, "fall_rate": 0.0}], "capacity_kg": task,
               "capacity_falls_only_kg": falls, "fall_rate_at_0kg": 0.0}
    return {"commands": {"stand": command}, "capacity_kg": task, "capacity_falls_only_kg": falls}


def test_the_result_compares_pea_with_each_no_spring_variant_beside_the_falls_only_capacities():
    runs = {"pea_s0": _falls_sweep(1.0, 2.0), "pea_s1": _falls_sweep(1.5, 2.0),
            "baseline_s0": _falls_sweep(0.5, 2.0), "baseline_s1": _falls_sweep(1.0, 1.5),
            "baseline_levels_s0": _falls_sweep(1.5, 1.5), "baseline_levels_s1": _falls_sweep(1.5, 2.0)}
    pc = OmegaConf.create({"commands": ["stand"], "required": ["stand"], "max_fall_rate": 0.05})
    variants = ["pea", "baseline", "baseline_levels"]
    result = payload_result(pc, runs, variants, [0, 1], 1.0, headline={"variant": "baseline_levels", "basis": "x"})
    assert result["headline_baseline"] == {"variant": "baseline_levels", "basis": "x"}
    assert set(result["versus"]) == {"baseline", "baseline_levels"}
    pea = result["variants"]["pea"]
    assert pea["capacity_falls_only_kg"]["per_seed"] == [2.0, 2.0]
    assert pea["per_command"]["stand"]["capacity_falls_only_kg"]["mean"] == pytest.approx(2.0)
    # against the headline (baseline_levels): PEA 1.0 and 1.5 against 1.5 and 1.5
    assert result["pea_minus_baseline_kg"]["per_seed"] == pytest.approx([-0.5, 0.0])
    assert result["probability_of_improvement"] == 0.25  # 1.0 below both, 1.5 ties both
    assert result["bootstrap_ci95"]["difference_ci95"] == pytest.approx([-0.5, 0.0])
    assert result["pea_minus_baseline_falls_only_kg"]["per_seed"] == pytest.approx([0.5, 0.0])
    base = result["versus"]["baseline"]
    assert base["probability_of_improvement"] == 0.875  # 1.0 ties 1.0; the rest above
    assert base["bootstrap_ci95"]["difference_ci95"] == pytest.approx([0.5, 0.5])
    assert base["pea_over_baseline"]["ratio"] == pytest.approx((2.0 * 1.5) ** 0.5)  # ratios 2 and 1.5
    lines = summary_lines(result)
    assert lines[0] == ("[payload] pea: capacity 1.25 ± 3.18 kg (per seed [1.0, 1.5]); falls only 2.00 ± 0.00 kg "
                        "(per seed [2.0, 2.0])")
    assert lines[3].startswith("[payload] PEA / baseline_levels capacity: ratio ")
    assert [line.split(":")[0] for line in lines[5:]] == ["[payload] PEA against baseline",
                                                         "[payload] PEA against baseline_levels"]


def test_unknown_or_unswept_required_commands_are_refused():
    check_commands(["stand", "turn_0.5"], ["stand"])
    with pytest.raises(ConfigError, match="commands must be among stand, walk_0.3"):
        check_commands(["stand", "jump"], ["stand"])
    with pytest.raises(ConfigError, match="required ones among the commands"):
        check_commands(["stand"], ["stand", "turn_0.5"])


def test_the_figure_draws_the_given_fall_bound(tmp_path, monkeypatch):
    from legged_design.analysis import plots

    figures = []
    monkeypatch.setattr(plots, "save_figure", lambda fig, path: figures.append(fig) or path)
    runs = {"pea_s0": _sweep(1.0, 1.5, 1.0, 0.0)}
    payload.plot_payload(runs, ["stand", "turn_0.5"], 0.2, tmp_path / "p.png")
    fig = figures[0]
    assert fig.texts[0].get_text() == "Payload: fall rate per command (pass: ≤ 20 % falls)"
    bound = fig.axes[0].get_lines()[-1]  # the horizontal line at the bound
    np.testing.assert_allclose(bound.get_ydata(), [0.2, 0.2])


def test_the_payload_sweep_is_kept_beside_the_policy_and_reused(tmp_path, monkeypatch):
    (tmp_path / "model_3.pt").write_bytes(b"weights")
    calls = []
    monkeypatch.setattr(payload, "measure_payload", lambda d, ckpt, pc, threads: calls.append(1) or {"capacity_kg": 1})
    pc = OmegaConf.create(PC)
    assert payload.policy_payload(tmp_path, pc) == payload.policy_payload(tmp_path, pc) == {"capacity_kg": 1}
    assert calls == [1] and (tmp_path / "payload_sweep.json").is_file()


@pytest.mark.slow  # retrains two policies
def test_payload_stage_reports_each_variant_with_seeds_and_commands(make_cfg, tmp_path):
    theta = tmp_path / "theta.json"
    theta.write_text(json.dumps(THETA))
    tiny = ("retrain.seeds=[0]", "retrain.fine_tune=false")
    cfg = make_cfg(f"retrain.theta_file={theta}", "retrain.design_mass=0.5", *tiny)
    run_retraining(cfg)
    result = evaluate_payload(cfg)
    saved = json.loads((tmp_path / "run" / "eval" / "payload.json").read_text())
    assert set(saved["variants"]) == {"pea", "baseline"} and saved["design_mass"] == 0.5
    # the definitions are pinned above on hand-built grids; here: every policy swept on the whole grid and its
    # results carried into the summary unchanged
    for variant, v in result["variants"].items():
        run = result["runs"][f"{variant}_s0"]
        assert v["capacity_kg"]["per_seed"] == [run["capacity_kg"]]
        assert run["capacity_kg"] is None or run["capacity_kg"] in (0.0, 0.25, 0.5)
        for command in ("stand", "walk_0.3", "walk_0.6", "turn_0.5"):
            curve = run["commands"][command]["curve"]
            assert [c["added_mass"] for c in curve] == pytest.approx([0.0, 0.25, 0.5])
            assert all(0.0 <= c["fall_rate"] <= 1.0 for c in curve)
            assert v["per_command"][command]["fall_rate_at_0kg"]["per_seed"] == [curve[0]["fall_rate"]]
    assert saved["pea_minus_baseline_kg"]["pairs"] == 1 and "pea_over_baseline" in saved
    assert (tmp_path / "run" / "eval" / "payload.png").stat().st_size > 1000
    # a rerun reuses each policy's sweep while checkpoint and protocol match, and sweeps again when not
    cache = tmp_path / "run" / "retrain" / "pea_s0" / "payload_sweep.json"
    stamp = cache.stat().st_mtime_ns
    assert evaluate_payload(cfg)["runs"]["pea_s0"] == result["runs"]["pea_s0"]
    assert cache.stat().st_mtime_ns == stamp
    evaluate_payload(make_cfg(f"retrain.theta_file={theta}", "retrain.design_mass=0.5", *tiny, "payload.num_envs=3"))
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


def test_the_unretrained_policy_is_a_reference_row_with_pea_s_seeds_against_it():
    runs = {"pea_s0": _sweep(1.0, 1.5, 1.0, 0.0), "pea_s1": _sweep(0.5, 0.5, 1.0, 0.0),
            "baseline_s0": _sweep(0.5, 0.5, 0.5, 0.0), "baseline_s1": _sweep(None, None, 0.5, 0.5)}
    base = _sweep(None, None, 0.5, 0.2)  # the policy the retraining starts from fails to stand at 0 kg
    result = payload_result(OmegaConf.create(PC), runs, ["pea", "baseline"], [0, 1], 1.0, reference={"base": base})
    ref = result["reference"]["base"]
    assert ref["capacity_kg"] is None and ref["per_command"]["turn_0.5"]["capacity_kg"] == 0.5
    assert ref["pea_minus_reference_kg"]["per_seed"] == [1.0, 0.5]  # its failure at 0 kg counted as 0 kg
    assert set(result["variants"]) == {"pea", "baseline"}  # a reference is no variant: no paired statistics
    assert any(line.startswith("[payload] reference base: capacity fails at 0 kg") for line in summary_lines(result))
    assert "reference" not in _result()
