"""Glue to rsl_rl: the runner configuration, checkpoints, and loading a trained policy."""

from __future__ import annotations

import copy
import re
from pathlib import Path
from typing import Any

import torch
from omegaconf import DictConfig, OmegaConf
from rsl_rl.runners import OnPolicyRunner

from legged_design.envs.legged_env import LeggedEnv
from legged_design.errors import InputError

_CKPT = re.compile(r"model_(\d+)\.pt$")


class CheckpointError(InputError, FileNotFoundError):
    """No usable checkpoint where one was expected."""


def runner_config(train_cfg: Any) -> dict:
    """The flat rsl_rl runner dict (rsl-rl-lib 6.x) from ``cfg.train``, as plain Python containers."""
    train = OmegaConf.to_container(train_cfg, resolve=True) if isinstance(train_cfg, DictConfig) \
        else copy.deepcopy(train_cfg)
    algorithm = dict(train["algorithm"])
    if not algorithm.get("symmetry_cfg"):
        algorithm.pop("symmetry_cfg", None)
    critic = dict(train["critic"])
    if critic.get("distribution_cfg") is None:
        critic.pop("distribution_cfg", None)
    return {
        "num_steps_per_env": int(train["num_steps_per_env"]),
        "save_interval": int(train["save_interval"]),
        "obs_groups": {"actor": ["policy"], "critic": ["critic"]},
        "check_for_nan": True,
        "logger": "tensorboard",
        "algorithm": algorithm,
        "actor": dict(train["actor"]),
        "critic": critic,
    }


def checkpoints(directory: str | Path) -> list[Path]:
    """``model_<it>.pt`` files in ``directory``, by iteration."""
    directory = Path(directory)
    if not directory.is_dir():
        return []
    found = [(int(m.group(1)), p) for p in directory.iterdir() if (m := _CKPT.search(p.name))]
    return [p for _, p in sorted(found)]


def last_checkpoint(directory: str | Path) -> Path | None:
    ckpts = checkpoints(directory)
    return ckpts[-1] if ckpts else None


def resolve_checkpoint(explicit: str, directory: str | Path, stage: str) -> Path:
    """An explicit checkpoint path, else the last one in ``directory``; a clear error when there is none."""
    if explicit:
        path = Path(explicit)
        if not path.is_file():
            raise CheckpointError(f"checkpoint {path} not found; give an existing model_<it>.pt")
        return path
    path = last_checkpoint(directory)
    if path is None:
        raise CheckpointError(
            f"no checkpoint (model_<it>.pt) in {directory}; run `make {stage}` for this run name first, "
            "or pass a checkpoint path"
        )
    return path


def load_policy(env: LeggedEnv, train_cfg: Any, checkpoint: str | Path) -> tuple[OnPolicyRunner, torch.nn.Module]:
    """Build a runner for ``env`` (no logging), load ``checkpoint``, return it and its inference policy."""
    runner = OnPolicyRunner(env, runner_config(train_cfg), log_dir=None, device="cpu")
    try:
        runner.load(str(checkpoint), load_cfg={"actor": True, "critic": True, "optimizer": False,
                                               "iteration": True})
    except RuntimeError as err:
        raise CheckpointError(
            f"checkpoint {checkpoint} does not fit this configuration (observation terms or network sizes "
            f"differ): {str(err).splitlines()[0]}"
        ) from None
    return runner, runner.get_inference_policy("cpu")
