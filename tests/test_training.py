"""The training stage on a tiny configuration: real rsl_rl PPO, checkpoints, resume, evaluation, export."""

from __future__ import annotations

import json

import pytest

from legged_design.rl import CheckpointError, checkpoints
from legged_design.stages.play import evaluate_walking
from legged_design.stages.train import run_training


def test_two_iterations_write_a_checkpoint_and_resume(make_cfg):
    cfg = make_cfg("train.max_iterations=2")
    summary = run_training(cfg)
    train_dir = cfg.run_dir + "/train"
    assert [p.name for p in checkpoints(train_dir)] == ["model_0.pt", "model_1.pt"]
    assert summary["env_steps"] == 2 * 8 * 16
    progress = [json.loads(line) for line in open(f"{train_dir}/progress.jsonl")]
    assert [r["iteration"] for r in progress] == [0, 1]
    # re-running with a larger budget continues at iteration 2 instead of starting over
    cfg.train.max_iterations = 3
    run_training(cfg)
    assert [p.name for p in checkpoints(train_dir)][-1] == "model_2.pt"
    progress = [json.loads(line) for line in open(f"{train_dir}/progress.jsonl")]
    assert [r["iteration"] for r in progress] == [0, 1, 2]
    # and a finished run does nothing
    assert run_training(cfg)["iterations"] == 3


def test_play_evaluates_and_exports_matching_onnx(make_cfg):
    cfg = make_cfg("train.max_iterations=1", "play.video=true")
    run_training(cfg)
    result = evaluate_walking(cfg)
    assert {"vx_cmd", "vx_mean", "vx_abs_error", "fall_rate"} <= set(result["commands"][0])
    assert len(result["commands"]) == 3
    assert result["export"]["onnx_max_abs_diff"] < 1e-5
    assert result["export"]["torchscript_max_abs_diff"] < 1e-6
    assert (cfg.run_dir + "/train/play.mp4") == result["video"]
    with open(result["video"], "rb") as f:
        assert len(f.read()) > 1000


def test_play_without_checkpoint_names_the_fix(make_cfg):
    with pytest.raises(CheckpointError, match=r"no checkpoint .* run `make train`"):
        evaluate_walking(make_cfg())


def test_resume_skips_a_checkpoint_cut_short_by_a_kill(make_cfg):
    cfg = make_cfg("train.max_iterations=2")
    run_training(cfg)
    train_dir = cfg.run_dir + "/train"
    last = checkpoints(train_dir)[-1]
    last.write_bytes(last.read_bytes()[:100])  # what a kill in the middle of torch.save leaves
    cfg.train.max_iterations = 3
    run_training(cfg)
    assert [p.name for p in checkpoints(train_dir)] == ["model_0.pt", "model_1.pt", "model_2.pt"]
    progress = [json.loads(line)["iteration"] for line in open(f"{train_dir}/progress.jsonl")]
    assert progress == [0, 1, 2]


def test_play_uses_the_control_type_the_policy_was_trained_with(make_cfg):
    run_training(make_cfg("train.max_iterations=1", "control=T"))
    result = evaluate_walking(make_cfg("play.video=false", "play.export=false"))  # the command line says P
    assert result["control_type"] == "T"
