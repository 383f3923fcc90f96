"""Stage ``train``: PPO (rsl_rl) on the batched MuJoCo env; ``retrain`` reuses it with control type S.

Writes ``<run_dir>/<stage>/``: ``model_<it>.pt`` checkpoints, TensorBoard events, ``config.yaml`` (resolved),
``progress.jsonl`` (one line per iteration: wall time, env steps, mean reward, tracking, curricula),
``curriculum.json`` and ``summary.json``. Re-running in the same run directory resumes from the last
checkpoint (weights, optimiser, iteration and curricula) and finishes the remaining iterations.
"""

from __future__ import annotations

import json
import pickle
import statistics
import time
from pathlib import Path
from typing import Any

import torch
from omegaconf import DictConfig
from rsl_rl.runners import OnPolicyRunner

from legged_design.envs.legged_env import LeggedEnv
from legged_design.paths import RunPaths
from legged_design.rl import CheckpointError, checkpoints, last_checkpoint, runner_config
from legged_design.stages.common import (
    save_config,
    seed_everything,
    set_torch_threads,
    stage_main,
    write_json,
)


def run_training(cfg: DictConfig, stage: str = "train") -> dict[str, Any]:
    """Train (or resume) a policy into ``<run_dir>/<stage>/``; return the summary."""
    log_dir = RunPaths.of(cfg).stage_dir(stage)
    log_dir.mkdir(parents=True, exist_ok=True)
    seed_everything(int(cfg.seed))
    set_torch_threads(int(cfg.train.torch_threads))
    save_config(cfg, log_dir / "config.yaml")

    env = LeggedEnv(cfg)
    runner = OnPolicyRunner(env, runner_config(cfg.train), log_dir=str(log_dir), device="cpu")

    done_iterations = 0
    resume_from = _load_last_good_checkpoint(runner, log_dir, stage) if cfg.train.resume else None
    if resume_from is not None:
        done_iterations = int(runner.current_learning_iteration) + 1
        curriculum = log_dir / "curriculum.json"
        if curriculum.is_file():
            env.load_curriculum_state(json.loads(curriculum.read_text()))
        _truncate_progress(log_dir / "progress.jsonl", done_iterations)
        print(f"[{stage}] resuming from {resume_from} (iteration {done_iterations})")
    elif cfg.train.init_checkpoint:
        init = Path(str(cfg.train.init_checkpoint))
        if not init.is_file():
            raise CheckpointError(f"train.init_checkpoint={init} not found")
        runner.load(str(init), load_cfg={"actor": True, "critic": True, "optimizer": False, "iteration": False})
        print(f"[{stage}] weights initialised from {init}")

    remaining = int(cfg.train.max_iterations) - done_iterations
    summary_path = log_dir / "summary.json"
    if remaining <= 0:
        print(f"[{stage}] already trained for {done_iterations} iterations; nothing to do")
        return json.loads(summary_path.read_text()) if summary_path.is_file() else {}

    steps_per_iter = int(cfg.train.num_steps_per_env) * env.num_envs
    progress = (log_dir / "progress.jsonl").open("a")
    start = time.time()
    previous = _previous_wall_time(summary_path)

    def on_iteration(run: OnPolicyRunner, it: int, loss: dict, stats: dict) -> None:
        metrics = env.pop_metrics()
        rewards = run.logger.step_buffers.get("Training/mean_reward")
        record = {
            "iteration": it,
            "wall_time_s": previous + time.time() - start,
            "env_steps": (it + 1) * steps_per_iter,
            "mean_episode_reward": statistics.mean(rewards) if rewards else None,
            "mean_episode_length": statistics.mean(run.logger.length_buffer) if run.logger.length_buffer else None,
            **{k: float(v) for k, v in loss.items()},
            **metrics,
        }
        progress.write(json.dumps(record) + "\n")
        progress.flush()
        write_json(log_dir / "curriculum.json", env.curriculum_state())

    runner.iteration_callbacks.append(on_iteration)
    try:
        runner.learn(remaining, init_at_random_ep_len=bool(cfg.train.init_at_random_ep_len))
    finally:
        progress.close()
    wall = previous + time.time() - start
    summary = {
        "stage": stage,
        "iterations": int(cfg.train.max_iterations),
        "env_steps": int(cfg.train.max_iterations) * steps_per_iter,
        "wall_time_s": wall,
        "num_envs": env.num_envs,
        "control_type": str(cfg.control.type),
        "checkpoint": str(last_checkpoint(log_dir)),
        "diverged_simulations": env.num_diverged,
        "curriculum": env.curriculum_state(),
        "torch_threads": torch.get_num_threads(),
    }
    write_json(summary_path, summary)
    print(f"[{stage}] done: {summary['iterations']} iterations, {summary['env_steps']} env steps, "
          f"{wall:.0f} s")
    return summary


def _load_last_good_checkpoint(runner: OnPolicyRunner, log_dir: Path, stage: str) -> Path | None:
    """Load the newest readable checkpoint into ``runner``. A file cut short by a kill during saving is renamed
    ``*.pt.corrupt`` (kept for inspection) and the one before it is used."""
    for path in reversed(checkpoints(log_dir)):
        try:
            runner.load(str(path))
            return path
        except (RuntimeError, EOFError, OSError, pickle.UnpicklingError) as err:
            bad = path.with_suffix(".pt.corrupt")
            path.rename(bad)
            print(f"[{stage}] checkpoint {path.name} is unreadable ({type(err).__name__}); moved to {bad.name}")
    return None


def _truncate_progress(path: Path, iterations: int) -> None:
    """Drop the records of iterations after the checkpoint a run resumes from: they are trained again."""
    if not path.is_file():
        return
    keep = []
    for line in path.read_text().splitlines():
        try:
            if int(json.loads(line)["iteration"]) < iterations:
                keep.append(line)
        except (json.JSONDecodeError, KeyError, TypeError, ValueError):
            continue
    path.write_text("".join(f"{line}\n" for line in keep))


def _previous_wall_time(summary_path: Path) -> float:
    """Wall time already spent by earlier (interrupted) runs, from progress.jsonl."""
    progress = summary_path.parent / "progress.jsonl"
    if not progress.is_file():
        return 0.0
    last = None
    for line in progress.read_text().splitlines():
        if line.strip():
            last = line
    try:
        return float(json.loads(last)["wall_time_s"]) if last else 0.0
    except (json.JSONDecodeError, KeyError):
        return 0.0


@stage_main
def main(cfg: DictConfig) -> None:
    """Train a locomotion policy: ``python -m legged_design.stages.train [overrides]``."""
    run_training(cfg, stage="train")


if __name__ == "__main__":
    main()
