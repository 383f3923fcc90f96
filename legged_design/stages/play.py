"""Stage ``play`` (``make play`` / ``make eval-walk``): does the trained policy walk?

Loads the last checkpoint of ``<run_dir>/<play.stage>/`` (or ``play.checkpoint``), runs ``play.num_envs``
robots for ``play.duration_s`` per command after ``play.settle_s``, and writes into that directory:

- ``eval.json``: per command ``vx_cmd, vx_mean, vx_abs_error, fall_rate, …`` plus the training run's
  ``wall_time_s`` and ``env_steps``;
- ``figures/velocity_<i>.png`` and ``figures/torque_<i>.png`` (the paper's Fig. 2–5);
- ``play.mp4`` (offscreen render of one robot) and ``exported/policy.onnx`` + ``exported/policy.pt``
  (rsl_rl's exporters), checked against the torch policy with onnxruntime.

The runs, figures and exports are :mod:`legged_design.analysis.walking`; the policy is evaluated with the
configuration it was trained with (:func:`legged_design.training.trained_config`).
"""

from __future__ import annotations

import json
from typing import Any

from omegaconf import DictConfig

from legged_design.analysis.evaluation import eval_config
from legged_design.analysis.walking import export_policy, walk_commands
from legged_design.envs.legged_env import LeggedEnv
from legged_design.paths import RunPaths
from legged_design.rl import load_policy, resolve_checkpoint
from legged_design.stages.common import set_torch_threads, stage_main, write_json
from legged_design.training import trained_config


def evaluate_walking(cfg: DictConfig, stage: str | None = None) -> dict[str, Any]:
    """Evaluate the policy of ``<run_dir>/<stage>/`` (default ``play.stage``); what ``eval.json`` holds."""
    stage = stage or str(cfg.play.stage)
    out_dir = RunPaths.of(cfg).stage_dir(stage)
    checkpoint = resolve_checkpoint(str(cfg.play.checkpoint), out_dir, stage)
    set_torch_threads(int(cfg.train.torch_threads))
    play = cfg.play
    cfg = trained_config(cfg, out_dir)
    env = LeggedEnv(eval_config(cfg, play.num_envs, play.duration_s + play.settle_s))
    runner, policy = load_policy(env, cfg.train, checkpoint)
    records, figures = walk_commands(env, policy, play, out_dir, stage)
    train_summary = out_dir / "summary.json"
    info = json.loads(train_summary.read_text()) if train_summary.is_file() else {}
    result = {
        "checkpoint": str(checkpoint),
        "control_type": str(cfg.control.type),
        "commands": records,
        "wall_time_s": info.get("wall_time_s"),
        "env_steps": info.get("env_steps"),
        "figures": figures,
    }
    if play.video:
        video = out_dir / "play.mp4"
        from legged_design.analysis.video import record_video

        record_video(env, policy, video, float(play.video_seconds), list(play.commands[0]))
        result["video"] = str(video)
        print(f"[play] video: {video}")
    if play.export:
        result["export"] = export_policy(runner, env, out_dir / "exported")
    write_json(out_dir / "eval.json", result)
    print(f"[play] wrote {out_dir / 'eval.json'}")
    return result


@stage_main
def main(cfg: DictConfig) -> None:
    """Evaluate a trained policy: ``python -m legged_design.stages.play [overrides]``."""
    evaluate_walking(cfg)


if __name__ == "__main__":
    main()
