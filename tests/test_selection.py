"""Checkpoint selection: the rule on hand-built judgements (one mass and two), the judged masses, the headline
no-spring variant from selection files, and a real tiny run judged and resolved."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from legged_design.analysis.selection import (
    INITIAL_WEIGHTS,
    SELECTION_FILE,
    choose,
    headline_no_spring,
    initial_candidate,
    judge,
    judged_masses,
    reached_mass,
    select_checkpoint,
    selection_mass,
    selection_score,
    strongest_no_spring,
)
from legged_design.errors import ConfigError
from legged_design.rl import resolve_checkpoint
from legged_design.stages.train import run_training
from legged_design.workflows.recipes import fixed_mass_fine_tune_config

BOUND = 0.05
TASK = {"max_fall_rate": BOUND, "walk_speed_tolerance": 0.5, "walk_min_speed": 0.1, "walk_max_lateral_speed": 0.15,
        "walk_max_yaw_rate": 0.3, "turn_min_fraction": 0.5, "stand_max_speed": 0.1, "stand_max_yaw_rate": 0.2}
#: A tiny policy judged on standing only, where every robot that stays up passes and no bound on falls applies:
#: the newest candidate meets the rule at once (judged at 0 kg alone: the design mass set to 0).
LENIENT = ("task.max_fall_rate=1.0", "selection.commands=[stand]", "task.stand_max_speed=100",
           "task.stand_max_yaw_rate=100", "retrain.design_mass=0.0")
#: A task no robot does: standing at exactly zero planar speed (a valid setting, so every candidate is judged).
UNMET = ("task.max_fall_rate=0.0", "task.stand_max_speed=0.0")


def cand(iteration: int, **falls: float) -> dict:
    """A candidate judged at one mass whose robots that stay up do every command: a command fails on its falls
    alone (above 5 %)."""
    return {"checkpoint": f"model_{iteration}.pt", "iteration": iteration, "fall_rate": falls,
            "failures": sum(f > BOUND for f in falls.values())}


def cell(fall: float = 0.0, vx: float = 0.0, yaw: float = 0.0) -> dict:
    return {"fall_rate": fall, "vx_mean": vx, "vy_mean": 0.0, "vy_abs_mean": 0.0, "yaw_mean": yaw,
            "yaw_abs_mean": abs(yaw), "speed_abs_mean": vx}


def judged(iteration: int, light: dict, heavy: dict) -> dict:
    """A candidate judged at 0 and 3 kg on walk_0.3 and stand (cells by command name)."""
    return {"checkpoint": f"model_{iteration}.pt", "iteration": iteration,
            **judge({"0.0": light, "3.0": heavy}, TASK)}


WALKS, STANDS = cell(vx=0.3), cell()


def test_the_latest_checkpoint_that_meets_the_rule_wins_over_an_earlier_one_that_falls_less():
    cands = [cand(25, walk=0.0, stand=0.0), cand(50, walk=0.04, stand=0.02), cand(75, walk=0.2, stand=0.0)]
    assert choose(cands) == 1


def test_without_a_checkpoint_that_meets_the_rule_the_fewest_failures_win_then_the_worst_fall_the_mean_the_latest():
    # one failing command against two: the fewest failures win though the worst fall rate is higher (the lowest
    # worst fall rate alone would take candidate 1)
    assert choose([cand(25, walk=0.3, stand=0.0), cand(50, walk=0.1, stand=0.2)]) == 0
    assert choose([cand(25, walk=0.3, stand=0.0), cand(50, walk=0.3, stand=0.1)]) == 0
    # as many failures: the lower worst fall rate, then the lower mean, then the latest
    assert choose([cand(25, walk=0.3, stand=0.1), cand(50, walk=0.2, stand=0.2)]) == 1
    assert choose([cand(25, walk=0.3, stand=0.2), cand(50, walk=0.3, stand=0.1)]) == 1
    assert choose([cand(25, walk=0.3, stand=0.1), cand(50, walk=0.1, stand=0.3)]) == 1


def test_candidates_left_unjudged_are_not_chosen():
    cands = [{"checkpoint": "model_25.pt", "iteration": 25}, cand(50, walk=0.5)]
    assert choose(cands) == 1


def test_a_fine_tunes_initial_weights_win_only_where_no_trained_checkpoint_meets_the_rule():
    initial = cand(-1, walk=0.0, stand=0.02)
    assert choose([initial, cand(50, walk=0.04, stand=0.0)]) == 1  # a trained one meets: it is kept
    assert choose([initial, cand(50, walk=0.1, stand=0.0)]) == 0  # none meets: the starting point
    assert choose([cand(-1, walk=0.2), cand(50, walk=0.2)]) == 1  # a tie goes to the trained one


def test_a_judgement_at_two_masses_counts_every_failing_cell_and_keeps_each_commands_worst_fall():
    # stands still at 3 kg under the walk command (no fall): a failure the fall rates do not show
    c = judged(10, {"walk_0.3": WALKS, "stand": STANDS}, {"walk_0.3": cell(), "stand": cell(fall=0.04)})
    assert c["failures"] == 1 and c["cells"] == 4 and c["fall_rate"] == {"walk_0.3": 0.0, "stand": 0.04}
    assert c["judged"]["3.0"]["walk_0.3"] == {**cell(), "passes": False,
                                              "why_fails": "forward speed 0.000 m/s outside 0.3 m/s ± 50 %"}
    assert c["judged"]["0.0"]["stand"]["passes"] and c["judged"]["0.0"]["stand"]["why_fails"] is None


def test_the_latest_candidate_passing_every_command_at_both_masses_wins():
    good = {"walk_0.3": WALKS, "stand": STANDS}
    cands = [judged(10, good, good),
             judged(20, good, {"walk_0.3": cell(vx=0.3, fall=0.1), "stand": STANDS}),  # falls at 3 kg
             judged(30, {"walk_0.3": cell(vx=0.05), "stand": STANDS}, good)]  # creeps at 0 kg
    assert choose(cands) == 0
    assert choose([*cands, judged(40, good, good)]) == 3


def test_without_a_full_pass_at_both_masses_the_fewest_failures_win_then_the_lowest_worst_fall_rate():
    good = {"walk_0.3": WALKS, "stand": STANDS}
    one_fall = judged(10, good, {"walk_0.3": cell(vx=0.3, fall=0.4), "stand": STANDS})  # 1 failure, worst 0.4
    two_still = judged(20, good, {"walk_0.3": cell(), "stand": cell(vx=0.5)})  # 2 failures, no fall at all
    one_drift = judged(30, good, {"walk_0.3": cell(vx=0.3, fall=0.2), "stand": STANDS})  # 1 failure, worst 0.2
    assert choose([one_fall, two_still]) == 0  # fewer failures beat fewer falls
    assert choose([one_fall, two_still, one_drift]) == 2  # as few failures, the lower worst fall rate
    assert choose([one_drift, one_fall]) == 0


def test_a_run_is_judged_at_zero_and_the_design_mass_within_the_range_it_trained_over(make_cfg):
    cfg = make_cfg("retrain.design_mass=3.0", "env.domain_rand.added_mass_range=[0.0,3.5]")
    assert judged_masses(cfg) == [0.0, 3.0]
    assert judged_masses(make_cfg("retrain.design_mass=3.0", "env.domain_rand.added_mass_range=[0.0,2.0]")) == [0.0,
                                                                                                                 2.0]
    assert judged_masses(make_cfg("retrain.design_mass=3.0", "env.domain_rand.added_mass_range=[0.0,0.0]")) == [0.0]
    assert judged_masses(make_cfg("env.domain_rand.added_mass_range=[1.5,1.5]")) == [1.5]  # a fixed mass
    assert judged_masses(make_cfg("retrain.design_mass=0.0")) == [0.0]


def test_a_design_mass_the_curriculum_never_reached_is_not_judged(make_cfg, tmp_path):
    cfg = make_cfg("retrain.design_mass=3.0", "env.domain_rand.added_mass_range=[0.0,3.5]",
                   "env.domain_rand.added_mass_curriculum=true")
    rows = [{"iteration": 0, "Curriculum/max_level_mass": 1.0}, {"iteration": 1, "Curriculum/max_level_mass": 2.5},
            {"iteration": 2, "Curriculum/max_level_mass": 1.5}]  # demoted at the end: the run did draw 2.5 kg
    (tmp_path / "progress.jsonl").write_text("\n".join(json.dumps(r) for r in rows) + "\n")
    assert reached_mass(cfg, tmp_path) == 2.5
    assert judged_masses(cfg, 2.5) == [0.0]  # the +3 kg cells would decide nothing
    assert judged_masses(cfg, 3.0) == judged_masses(cfg, 3.5) == judged_masses(cfg) == [0.0, 3.0]
    assert reached_mass(cfg, tmp_path / "elsewhere") is None  # no log: judged as configured
    plain = make_cfg("retrain.design_mass=3.0", "env.domain_rand.added_mass_range=[0.0,3.5]",
                     "env.domain_rand.added_mass_curriculum=false")
    assert reached_mass(plain, tmp_path) == 3.5  # every episode draws from the whole range


def _record(passes: int, cells: int, worst: float) -> dict:
    chosen = {"checkpoint": "model_5.pt", "iteration": 5, "fall_rate": {"walk_0.3": worst, "stand": 0.0},
              "failures": cells - passes, "cells": cells}
    return {"checkpoint": "model_5.pt", "candidates": [{"checkpoint": "model_2.pt", "iteration": 2}, chosen]}


def test_the_strongest_no_spring_variant_is_the_one_that_passes_most_on_its_selection_episodes():
    base = [selection_score(_record(4, 6, 0.1)), selection_score(_record(5, 6, 0.0))]
    levels = [selection_score(_record(6, 6, 0.0)), selection_score(_record(5, 6, 0.02))]
    assert base[0] == {"passes": 4, "cells": 6, "worst_fall_rate": 0.1}
    best = strongest_no_spring({"baseline": base, "baseline_levels": levels})
    assert best["variant"] == "baseline_levels" and best["scores"]["baseline_levels"]["passes"] == 11
    assert best["scores"]["baseline"]["pass_share"] == pytest.approx(0.75)
    # as many passes: the lower mean worst fall rate; then the first listed
    tied = [selection_score(_record(5, 6, 0.0)), selection_score(_record(6, 6, 0.1))]
    assert strongest_no_spring({"baseline": tied, "baseline_levels": levels})["variant"] == "baseline_levels"
    assert strongest_no_spring({"baseline_levels": levels, "baseline": levels})["variant"] == "baseline_levels"
    # a variant with a seed not judged cannot be chosen; with none judged on every seed, the first listed
    missing = strongest_no_spring({"baseline": base, "baseline_levels": [levels[0], None]})
    assert missing["variant"] == "baseline"
    none = strongest_no_spring({"baseline": [None], "baseline_levels": [None]})
    assert none["variant"] == "baseline" and none["basis"].startswith("no selection judgement")
    old = {"checkpoint": "model_1.pt", "candidates": [{"checkpoint": "model_1.pt", "iteration": 1,
                                                       "fall_rate": {"walk": 0.0}}]}
    assert selection_score(old) is None and selection_score(None) is None  # judged before cells were counted


def test_the_headline_no_spring_variant_is_read_from_the_runs_selection_files(tmp_path):
    runs = {}
    for name, rec in (("pea_s0", _record(6, 6, 0.0)), ("baseline_s0", _record(3, 6, 0.0)),
                      ("baseline_levels_s0", _record(4, 6, 0.3))):
        (tmp_path / name).mkdir()
        (tmp_path / name / SELECTION_FILE).write_text(json.dumps(rec))
        runs[name] = tmp_path / name
    head = headline_no_spring(runs, ["pea", "baseline", "baseline_levels"], [0])
    assert head["variant"] == "baseline_levels" and set(head["scores"]) == {"baseline", "baseline_levels"}
    assert headline_no_spring(runs, ["pea"], [0]) is None


def test_a_fine_tune_offers_its_initial_weights_judged_last_when_they_fit_its_network(make_cfg):
    judge = ("selection.enabled=true", "selection.num_envs=2", "selection.duration_s=0.2", "selection.settle_s=0.1")
    base = make_cfg(*judge, *LENIENT, "train.max_iterations=2")
    run_training(base)
    init = Path(base.run_dir) / "train" / "model_1.pt"
    other = make_cfg(*judge, "train.actor.hidden_dims=[8]")
    with_init = fixed_mass_fine_tune_config(other, 0.0, init, 2)
    assert initial_candidate(with_init) is None  # another network: the initial weights cannot be loaded as they are
    # no candidate stands at exactly zero speed: all are judged, the initial weights last
    c = fixed_mass_fine_tune_config(make_cfg(*judge, *UNMET), 0.0, init, 2)
    assert initial_candidate(c) == init.resolve()
    run_training(c, stage="ft")
    log_dir = Path(c.run_dir) / "ft"
    kept = json.loads((log_dir / SELECTION_FILE).read_text())
    first = kept["candidates"][0]
    assert first["checkpoint"] == INITIAL_WEIGHTS and first["iteration"] == -1
    assert first["source"] == str(init.resolve()) and "fall_rate" in first
    chosen = resolve_checkpoint("", log_dir, "ft")
    assert chosen.is_file() and chosen.name == kept["checkpoint"]
    assert (chosen.name == INITIAL_WEIGHTS) == (log_dir / INITIAL_WEIGHTS).is_file()  # copied only when kept


def test_a_fixed_mass_fine_tune_is_judged_at_its_mass_and_spaces_its_checkpoints_for_the_candidates(make_cfg,
                                                                                                     tmp_path):
    cfg = make_cfg("selection.enabled=true", "selection.max_candidates=4")
    assert selection_mass(cfg) == 0.0  # the base range is not one mass: selection.added_mass
    init = tmp_path / "model_1.pt"
    c = fixed_mass_fine_tune_config(cfg, 2.0, init, 100)
    assert selection_mass(c) == 2.0 and c.train.save_interval == 25
    assert list(c.selection.commands) == list(cfg.rollout.selection_commands)  # judged on walking


def test_a_finished_run_is_judged_latest_first_and_later_stages_load_the_chosen_checkpoint(make_cfg):
    # a lenient task: the newest candidate meets the rule at once; nothing older is evaluated
    cfg = make_cfg("selection.enabled=true", "selection.num_envs=2", "selection.duration_s=0.2",
                   "selection.settle_s=0.1", *LENIENT, "train.max_iterations=3")
    summary = run_training(cfg)
    log_dir = Path(cfg.run_dir) / "train"
    kept = json.loads((log_dir / SELECTION_FILE).read_text())
    assert kept["checkpoint"] == "model_2.pt" and kept["newest"] == "model_2.pt"
    judged = [c for c in kept["candidates"] if "fall_rate" in c]
    assert [c["iteration"] for c in judged] == [2]
    assert {c["iteration"] for c in kept["candidates"]} == {1, 2}  # model_0 is the initial weights
    assert set(judged[0]["fall_rate"]) == set(cfg.selection.commands)
    assert set(judged[0]["judged"]) == {"0.0"} and judged[0]["failures"] == 0 and kept["passes"] == kept["cells"] == 1
    assert kept["protocol"]["masses"] == [0.0] and kept["protocol"]["task"]["stand_max_speed"] == 100
    assert summary["selected_checkpoint"] == str(log_dir / "model_2.pt")


def test_the_selection_file_steers_resolve_checkpoint_until_the_run_is_trained_further(make_cfg):
    cfg = make_cfg("selection.enabled=true", "selection.num_envs=2", "selection.duration_s=0.2",
                   "selection.settle_s=0.1", *UNMET, "train.max_iterations=3")
    run_training(cfg)
    log_dir = Path(cfg.run_dir) / "train"
    kept = json.loads((log_dir / SELECTION_FILE).read_text())
    # no candidate meets the unmet task: every one is judged and the one failing least is kept
    assert all("fall_rate" in c for c in kept["candidates"]) and not kept["meets_rule"]
    chosen = log_dir / kept["checkpoint"]
    assert resolve_checkpoint("", log_dir, "train") == chosen
    # a judgement is kept while the newest checkpoint and the protocol are unchanged
    assert select_checkpoint(cfg, log_dir, "train") == chosen
    assert json.loads((log_dir / SELECTION_FILE).read_text()) == kept
    shutil.copy(log_dir / "model_2.pt", log_dir / "model_9.pt")  # trained further: the choice is stale
    assert resolve_checkpoint("", log_dir, "train") == log_dir / "model_9.pt"


def test_an_unknown_selection_command_names_the_valid_ones(make_cfg):
    cfg = make_cfg("selection.enabled=true", "selection.commands=[jump]")
    with pytest.raises(ConfigError, match="selection.commands.*walk_0.3"):
        run_training(cfg)
    assert not list((Path(cfg.run_dir) / "train").glob("model_*.pt"))  # refused before training, not after


def test_the_report_names_the_checkpoint_each_policy_uses(make_cfg):
    from legged_design.stages.report import build_report

    cfg = make_cfg("selection.enabled=true", "selection.num_envs=2", "selection.duration_s=0.2",
                   "selection.settle_s=0.1", *LENIENT)
    run_training(cfg)
    text = (build_report(cfg).parent / "report.md").read_text()
    row = next(line for line in text.splitlines() if line.startswith("| train |"))
    assert "model_1.pt" in row and "yes" in row and "| 1 / 1 |" in row
