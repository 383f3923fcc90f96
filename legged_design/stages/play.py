"""Stage ``play`` (``make play`` / ``make eval-walk``): does the trained policy walk?

Loads the last checkpoint of ``<run_dir>/<play.stage>/`` (or ``play.checkpoint``), runs ``play.num_envs``
robots for ``play.duration_s`` per command after ``play.settle_s``, and writes into that directory:

- ``eval.json``: per command ``vx_cmd, vx_mean, vx_abs_error, fall_rate, …`` plus the training run's
  ``wall_time_s`` and ``env_steps``;
- ``figures/velocity_<i>.png`` and ``figures/torque_<i>.png`` (the paper's Fig. 2–5);
- ``play.mp4`` (offscreen render of one robot) and ``exported/policy.onnx`` + ``exported/policy.pt``
  (rsl_rl's exporters), checked against the torch policy with onnxruntime.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf, open_dict

from legged_design.analysis.evaluation import eval_config, run_policy, tracking_summary
from legged_design.analysis.plots import plot_torques, plot_velocities
from legged_design.envs.legged_env import LeggedEnv
from legged_design.paths import RunPaths
from legged_design.rl import load_policy, resolve_checkpoint
from legged_design.stages.common import set_torch_threads, stage_main, write_json


def evaluate_walking(cfg: DictConfig, stage: str | None = None) -> dict[str, Any]:
    stage = stage or str(cfg.play.stage)
    out_dir = RunPaths.of(cfg).stage_dir(stage)
    checkpoint = resolve_checkpoint(str(cfg.play.checkpoint), out_dir, stage)
    set_torch_threads(int(cfg.train.torch_threads))
    play = cfg.play
    cfg = trained_config(cfg, out_dir)
    env = LeggedEnv(eval_config(cfg, play.num_envs, play.duration_s + play.settle_s))
    runner, policy = load_policy(env, cfg.train, checkpoint)

    records, figures = [], []
    for i, command in enumerate(play.commands):
        run = run_policy(env, policy, list(command), float(play.added_mass), float(play.duration_s),
                         float(play.settle_s))
        summary = tracking_summary(run, env.torque_limit)
        records.append(summary)
        label = f"cmd (vx, vy, yaw) = ({command[0]:.2f}, {command[1]:.2f}, {command[2]:.2f}), " \
                f"+{play.added_mass:g} kg"
        figures.append(str(plot_velocities(run, out_dir / "figures" / f"velocity_{i}.png", f"{stage}: {label}")))
        figures.append(str(plot_torques(run, out_dir / "figures" / f"torque_{i}.png", f"{stage}: {label}",
                                        env.torque_limit)))
        print(f"[play] {label}: vx {summary['vx_mean']:.3f} (|err| {summary['vx_abs_error']:.3f}), "
              f"yaw {summary['yaw_mean']:.3f}, falls {100 * summary['fall_rate']:.0f} %")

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


def trained_config(cfg: DictConfig, train_dir: Path) -> DictConfig:
    """The configuration the policy in ``train_dir`` was trained with (its ``config.yaml``: control type,
    observations, network), with this call's ``play`` settings, so a policy trained with ``control=T`` is
    evaluated with T whatever the command line says."""
    saved = train_dir / "config.yaml"
    if not saved.is_file():
        return cfg
    base = OmegaConf.load(saved)
    with open_dict(base):
        base.play = cfg.play
    return base


def export_policy(runner: Any, env: LeggedEnv, directory: Path) -> dict[str, Any]:
    """ONNX and TorchScript exports; returns the largest deviation of each from the torch policy."""
    import onnxruntime as ort

    runner.export_policy_to_onnx(str(directory), "policy.onnx")
    runner.export_policy_to_jit(str(directory), "policy.pt")
    obs = env.get_observations()
    policy = runner.get_inference_policy("cpu")
    with torch.inference_mode():
        reference = policy(obs).numpy()
    flat = obs["policy"].numpy().astype(np.float32)
    session = ort.InferenceSession(str(directory / "policy.onnx"), providers=["CPUExecutionProvider"])
    onnx_actions = np.concatenate([session.run(None, {"obs": flat[i : i + 1]})[0] for i in range(len(flat))])
    jit = torch.jit.load(str(directory / "policy.pt"))
    with torch.inference_mode():
        jit_actions = jit(torch.from_numpy(flat)).numpy()
    return {
        "onnx": str(directory / "policy.onnx"),
        "torchscript": str(directory / "policy.pt"),
        "onnx_max_abs_diff": float(np.abs(onnx_actions - reference).max()),
        "torchscript_max_abs_diff": float(np.abs(jit_actions - reference).max()),
        "obs_layout": env.obs_policy.layout(),
    }


@stage_main
def main(cfg: DictConfig) -> None:
    """Evaluate a trained policy: ``python -m legged_design.stages.play [overrides]``."""
    evaluate_walking(cfg)


if __name__ == "__main__":
    main()
