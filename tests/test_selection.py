"""Checkpoint selection: the rule on hand-built fall rates, and a real tiny run judged and resolved."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from legged_design.analysis.selection import (
    INITIAL_WEIGHTS,
    SELECTION_FILE,
    choose,
    initial_candidate,
    select_checkpoint,
    selection_mass,
)
from legged_design.errors import ConfigError
from legged_design.recipes import fixed_mass_fine_tune_config
from legged_design.rl import resolve_checkpoint
from legged_design.stages.train import run_training


def cand(iteration: int, **falls: float) -> dict:
    return {"checkpoint": f"model_{iteration}.pt", "iteration": iteration, "fall_rate": falls}


def test_the_latest_checkpoint_that_meets_the_rule_wins_over_an_earlier_one_that_falls_less():
    cands = [cand(25, walk=0.0, stand=0.0), cand(50, walk=0.04, stand=0.02), cand(75, walk=0.2, stand=0.0)]
    assert choose(cands, 0.05) == 1


def test_without_a_checkpoint_that_meets_the_rule_the_lowest_worst_command_wins_then_the_mean_then_the_latest():
    assert choose([cand(25, walk=0.3, stand=0.0), cand(50, walk=0.1, stand=0.2)], 0.05) == 1
    assert choose([cand(25, walk=0.3, stand=0.0), cand(50, walk=0.3, stand=0.1)], 0.05) == 0
    assert choose([cand(25, walk=0.3, stand=0.1), cand(50, walk=0.1, stand=0.3)], 0.05) == 1


def test_candidates_left_unjudged_are_not_chosen():
    cands = [{"checkpoint": "model_25.pt", "iteration": 25}, cand(50, walk=0.5)]
    assert choose(cands, 0.05) == 1


def test_a_fine_tunes_initial_weights_win_only_where_no_trained_checkpoint_meets_the_rule():
    initial = cand(-1, walk=0.0, stand=0.02)
    assert choose([initial, cand(50, walk=0.04, stand=0.0)], 0.05) == 1  # a trained one meets: it is kept
    assert choose([initial, cand(50, walk=0.1, stand=0.0)], 0.05) == 0  # none meets: the starting point
    assert choose([cand(-1, walk=0.2), cand(50, walk=0.2)], 0.05) == 1  # a tie goes to the trained one


def test_a_fine_tune_offers_its_initial_weights_judged_last_when_they_fit_its_network(make_cfg):
    judge = ("selection.enabled=true", "selection.num_envs=2", "selection.duration_s=0.2", "selection.settle_s=0.1")
    base = make_cfg(*judge, "task.max_fall_rate=1.0", "train.max_iterations=2")
    run_training(base)
    init = Path(base.run_dir) / "train" / "model_1.pt"
    other = make_cfg(*judge, "train.actor.hidden_dims=[8]")
    with_init = fixed_mass_fine_tune_config(other, 0.0, init, 2)
    assert initial_candidate(with_init) is None  # another network: the initial weights cannot be loaded as they are
    # no candidate meets a negative bound: all are judged, the initial weights last
    c = fixed_mass_fine_tune_config(make_cfg(*judge, "task.max_fall_rate=-1.0"), 0.0, init, 2)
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
    # max_fall_rate 1: the newest candidate meets the rule at once; nothing older is evaluated
    cfg = make_cfg("selection.enabled=true", "selection.num_envs=2", "selection.duration_s=0.2",
                   "selection.settle_s=0.1", "task.max_fall_rate=1.0", "train.max_iterations=3")
    summary = run_training(cfg)
    log_dir = Path(cfg.run_dir) / "train"
    kept = json.loads((log_dir / SELECTION_FILE).read_text())
    assert kept["checkpoint"] == "model_2.pt" and kept["newest"] == "model_2.pt"
    judged = [c for c in kept["candidates"] if "fall_rate" in c]
    assert [c["iteration"] for c in judged] == [2]
    assert {c["iteration"] for c in kept["candidates"]} == {1, 2}  # model_0 is the initial weights
    assert set(judged[0]["fall_rate"]) == set(cfg.selection.commands)
    assert summary["selected_checkpoint"] == str(log_dir / "model_2.pt")


def test_the_selection_file_steers_resolve_checkpoint_until_the_run_is_trained_further(make_cfg):
    cfg = make_cfg("selection.enabled=true", "selection.num_envs=2", "selection.duration_s=0.2",
                   "selection.settle_s=0.1", "task.max_fall_rate=-1.0", "train.max_iterations=3")
    run_training(cfg)
    log_dir = Path(cfg.run_dir) / "train"
    kept = json.loads((log_dir / SELECTION_FILE).read_text())
    # no candidate meets a negative bound: every one is judged and the least falling is kept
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
                   "selection.settle_s=0.1", "task.max_fall_rate=1.0")
    run_training(cfg)
    text = (build_report(cfg).parent / "report.md").read_text()
    row = next(line for line in text.splitlines() if line.startswith("| train |"))
    assert "model_1.pt" in row and "yes" in row
