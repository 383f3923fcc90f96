"""The budget curves (legged_design.analysis.budget_curves) on hand-built runs: which checkpoints are measured, the
speed curriculum's top at a checkpoint, the per-budget table with PEA against each no-spring variant, and the
one-sentence reading of a curve."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from legged_design.analysis.budget_curves import (
    budget_checkpoints,
    budget_table,
    checkpoint_metrics,
    gap_sentence,
    iterations_trained,
    metric_values,
    plot_budget_curves,
)
from legged_design.analysis.velocity import curriculum_top, curriculum_top_at
from legged_design.config.evaluation import StatsConfig
from legged_design.errors import ConfigError

STATS = StatsConfig(bootstrap_resamples=2000, bootstrap_seed=0)


def kept(tmp_path: Path, iterations: list[int]) -> Path:
    run = tmp_path / "run"
    run.mkdir()
    for it in iterations:
        (run / f"model_{it}.pt").write_bytes(b"x")
    return run


def test_the_measured_checkpoints_are_the_multiples_of_every_and_the_last(tmp_path):
    run = kept(tmp_path, [0, 50, 100, 150, 199])
    assert [p.name for p in budget_checkpoints(run, 100)] == ["model_0.pt", "model_100.pt", "model_199.pt"]
    assert [iterations_trained(p) for p in budget_checkpoints(run, 50)] == [1, 51, 101, 151, 200]


def test_a_stride_no_checkpoint_matches_and_an_empty_run_are_refused_by_name(tmp_path):
    run = kept(tmp_path, [5, 10, 15])
    with pytest.raises(ConfigError, match="budget.every=4 matches no checkpoint"):
        budget_checkpoints(run, 4)
    with pytest.raises(ConfigError, match="holds no model_<it>.pt"):
        budget_checkpoints(tmp_path / "empty", 50)


def write_progress(run: Path, records: list[dict]) -> None:
    (run / "progress.jsonl").write_text("".join(json.dumps(r) + "\n" for r in records) + '{"iteration": 9, "Curr')


def test_the_curriculum_top_at_a_checkpoint_is_the_last_record_at_or_before_it(tmp_path):
    run = kept(tmp_path, [0, 2])
    write_progress(run, [{"iteration": 0, "Curriculum/max_lin_vel_x": 1.0}, {"iteration": 1},
                         {"iteration": 2, "Curriculum/max_lin_vel_x": 1.2},
                         {"iteration": 3, "Curriculum/max_lin_vel_x": 1.6}])
    (run / "curriculum.json").write_text(json.dumps({"lin_vel_x": [-1.0, 2.0]}))
    assert curriculum_top_at(run, 1) == 1.0  # iteration 1 logged no episode: the value before it holds
    assert curriculum_top_at(run, 2) == 1.2
    assert curriculum_top(run, run / "model_2.pt") == 1.2  # the checkpoint's, not the run's last (2.0)
    assert curriculum_top(run, run / "initial_weights.pt") == 2.0  # no iteration: the run's last
    assert curriculum_top(run) == 2.0


def test_without_progress_the_curriculum_top_comes_from_the_run_s_last_state(tmp_path):
    run = kept(tmp_path, [0])
    assert curriculum_top_at(run, 0) is None
    (run / "curriculum.json").write_text(json.dumps({"lin_vel_x": [-1.0, 0.8]}))
    assert curriculum_top(run, run / "model_0.pt") == 0.8


def test_a_checkpoint_s_metrics_come_from_its_payload_and_velocity_sweeps():
    payload = {"capacity_kg": 1.5, "capacity_falls_only_kg": 3.0,
               "commands": {"stand": {"capacity_kg": 3.0}, "walk_0.3": {"capacity_kg": 1.5}}}
    velocity = {"curriculum_max_lin_vel_x": 1.3,
                "masses": {"0.0": {"max_velocity": 1.1, "max_velocity_falls_only": 1.4, "max_velocity_command": 1.2,
                                   "censored_by_v_max": False, "censored_by_curriculum": True, "curve": []}}}
    m = checkpoint_metrics(payload, velocity)
    assert m["capacity_kg"] == 1.5 and m["per_command_capacity_kg"] == {"stand": 3.0, "walk_0.3": 1.5}
    assert m["max_velocity"]["0.0"] == {"max_velocity": 1.1, "max_velocity_falls_only": 1.4,
                                        "max_velocity_command": 1.2, "censored_by_v_max": False,
                                        "censored_by_curriculum": True}
    assert m["curriculum_top"] == 1.3


def point(capacity: float | None, v0: float, top: float = 2.0) -> dict:
    vel = {"max_velocity": v0, "max_velocity_falls_only": v0, "max_velocity_command": v0,
           "censored_by_v_max": False, "censored_by_curriculum": False}
    return {"capacity_kg": capacity, "capacity_falls_only_kg": capacity, "max_velocity": {"0.0": vel},
            "curriculum_top": top}


def curves() -> dict:
    """PEA's capacity lead grows from 0 to 1.5 kg over three seeds; the baseline fails at 0 kg on seed 1 late."""
    return {
        "pea_s0": {1: point(0.5, 1.0), 101: point(2.0, 1.2), 201: point(3.0, 1.3)},
        "pea_s1": {1: point(0.5, 1.0), 101: point(2.5, 1.1), 201: point(3.0, 1.2)},
        "pea_s2": {1: point(0.5, 0.9), 101: point(2.0, 1.2), 201: point(2.5, 1.4)},
        "baseline_s0": {1: point(0.5, 1.0), 101: point(1.0, 1.2), 201: point(1.5, 1.3)},
        "baseline_s1": {1: point(0.5, 1.0), 101: point(1.0, 1.3), 201: point(None, 1.1)},
        # a run with one checkpoint more: budgets not in every run are left out
        "baseline_s2": {1: point(0.5, 0.9), 51: point(0.5, 1.0), 101: point(1.0, 1.1), 201: point(1.5, 1.3)},
    }


def test_the_table_pairs_seeds_at_every_budget_all_runs_have_counting_a_failure_at_0kg_as_0():
    table = budget_table(curves(), ["pea", "baseline"], [0, 1, 2], "baseline", STATS)
    assert table["budgets"] == [1, 101, 201] and table["velocity_masses"] == ["0.0"]
    last = table["metrics"]["capacity_kg"]["rows"][-1]
    assert last["iterations"] == 201 and last["baseline"]["per_seed"] == [1.5, 0.0, 1.5]
    d = last["versus"]["baseline"]["difference"]
    assert d["per_seed"] == [1.5, 3.0, 1.0] and d["wins"] == 3
    assert last["versus"]["baseline"]["probability_of_improvement"] == 1.0
    first = table["metrics"]["capacity_kg"]["rows"][0]["versus"]["baseline"]
    assert first["difference"]["ties"] == 3 and first["probability_of_improvement"] == 0.5
    assert table["curriculum_top"]["pea_s0"] == {1: 2.0, 101: 2.0, 201: 2.0}
    assert set(table["metrics"]) == {"capacity_kg", "capacity_falls_only_kg", "max_velocity@0.0",
                                     "max_velocity_falls_only@0.0"}


def test_json_keys_read_back_as_text_give_the_same_table():
    text = {n: {str(k): v for k, v in c.items()} for n, c in curves().items()}
    a = budget_table(curves(), ["pea", "baseline"], [0, 1, 2], None, STATS)
    b = budget_table(json.loads(json.dumps(text)), ["pea", "baseline"], [0, 1, 2], None, STATS)
    assert a["metrics"] == b["metrics"]


def test_a_missing_run_is_named():
    c = curves()
    del c["pea_s2"]
    with pytest.raises(ValueError, match="pea_s2"):
        budget_table(c, ["pea", "baseline"], [0, 1, 2], None, STATS)


def test_the_sentence_says_the_capacity_gap_opened_and_the_velocity_gap_held():
    table = budget_table(curves(), ["pea", "baseline"], [0, 1, 2], "baseline", STATS)
    capacity = gap_sentence(table, "capacity_kg")
    assert capacity.startswith("capacity_kg: PEA minus baseline +0.00 kg") and "after 201" in capacity
    assert "the gap opened" in capacity
    assert "held (the intervals overlap)" in gap_sentence(table, "max_velocity@0.0")


def test_without_a_no_spring_variant_there_is_no_comparison_and_no_sentence():
    c = {k: v for k, v in curves().items() if k.startswith("pea")}
    table = budget_table(c, ["pea"], [0, 1, 2], None, STATS)
    assert "versus" not in table["metrics"]["capacity_kg"]["rows"][0]
    assert gap_sentence(table, "capacity_kg") is None


def test_metric_values_read_a_velocity_at_its_mass():
    assert metric_values(curves()["pea_s0"], "max_velocity@0.0") == {1: 1.0, 101: 1.2, 201: 1.3}


def test_the_figure_is_written(tmp_path):
    table = budget_table(curves(), ["pea", "baseline"], [0, 1, 2], "baseline", STATS)
    path = plot_budget_curves(curves(), table, tmp_path / "budget.png")
    assert path.is_file() and path.stat().st_size > 10_000
