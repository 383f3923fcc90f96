"""What every sweep of a trained policy shares: its saved configuration and checkpoint, and one batched
evaluation environment with the policy loaded (the velocity, COT and payload sweeps build on these)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from omegaconf import DictConfig

from legged_design.analysis.evaluation import eval_config
from legged_design.envs.legged_env import LeggedEnv
from legged_design.rl import load_policy, resolve_checkpoint
from legged_design.runtime import set_torch_threads  # noqa: F401 - re-exported for the sweeps


def policy_checkpoint(train_dir: Path) -> Path:
    """The checkpoint a sweep measures: the selected one of ``train_dir``, else its last."""
    return resolve_checkpoint("", train_dir, "retrain")


def batched_policy(train_cfg: DictConfig, checkpoint: Path, num_envs: int, seconds: float,
                   control_overrides: dict[str, Any] | None = None) -> tuple[LeggedEnv, Any]:
    """An evaluation environment of ``num_envs`` robots for runs of ``seconds`` (settling included) and the
    policy of ``checkpoint`` loaded on it."""
    env = LeggedEnv(eval_config(train_cfg, int(num_envs), float(seconds), control_overrides=control_overrides))
    _, policy = load_policy(env, train_cfg.train, checkpoint)
    return env, policy

