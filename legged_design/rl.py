"""Glue to rsl_rl: the runner configuration, checkpoints, and loading a trained policy."""

from __future__ import annotations

import copy
import json
import re
from pathlib import Path
from typing import Any

import torch
from omegaconf import DictConfig, OmegaConf
from rsl_rl.runners import OnPolicyRunner

from legged_design.config.saved import load_saved_config
from legged_design.envs.legged_env import LeggedEnv
from legged_design.errors import InputError

#: Written by checkpoint selection beside a run's checkpoints: the one later stages load.
SELECTION_FILE = "selected_checkpoint.json"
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


def runner_device(train_cfg: Any, env: LeggedEnv) -> str:
    """The PPO runner's torch device: ``train.device``, or the environment's (the simulation's) when null."""
    return str(train_cfg.device) if train_cfg.device is not None else str(env.device)


def checkpoints(directory: str | Path) -> list[Path]:
    """``model_<it>.pt`` files in ``directory``, by iteration."""
    directory = Path(directory)
    if not directory.is_dir():
        return []
    found = [(int(m.group(1)), p) for p in directory.iterdir() if (m := _CKPT.search(p.name))]
    return [p for _, p in sorted(found)]


def checkpoint_iteration(path: str | Path) -> int:
    """The iteration of a ``model_<it>.pt`` file."""
    match = _CKPT.search(Path(path).name)
    if match is None:
        raise CheckpointError(f"{path} is not a model_<it>.pt checkpoint")
    return int(match.group(1))


def last_checkpoint(directory: str | Path) -> Path | None:
    ckpts = checkpoints(directory)
    return ckpts[-1] if ckpts else None


def selected_checkpoint(directory: str | Path) -> Path | None:
    """The checkpoint that ``<directory>/selected_checkpoint.json`` names (:mod:`legged_design.analysis.selection`),
    if it was chosen against the run's newest checkpoint; None otherwise (training further makes it stale)."""
    path = Path(directory) / SELECTION_FILE
    if not path.is_file():
        return None
    kept = json.loads(path.read_text())
    last = last_checkpoint(directory)
    chosen = Path(directory) / str(kept.get("checkpoint", ""))
    if last is None or kept.get("newest") != last.name or not chosen.is_file():
        return None
    return chosen


def resolve_checkpoint(explicit: str, directory: str | Path, stage: str) -> Path:
    """An explicit checkpoint path, else the one selected in ``directory`` (:mod:`legged_design.analysis.selection`),
    else the last one there; a clear error when there is none."""
    if explicit:
        path = Path(explicit)
        if not path.is_file():
            raise CheckpointError(f"checkpoint {path} not found; give an existing model_<it>.pt")
        return path
    path = selected_checkpoint(Path(directory)) or last_checkpoint(directory)
    if path is None:
        raise CheckpointError(
            f"no checkpoint (model_<it>.pt) in {directory}; run `make {stage}` for this run name first, "
            "or pass a checkpoint path"
        )
    return path


CHECKPOINT_KEYS: tuple[str, ...] = ("actor_state_dict", "iter")
"""What an rsl_rl checkpoint holds at least: the policy (with its observation normaliser) and its iteration. A
training saves the critic and the optimiser too; an archive keeps some checkpoints without them
(:mod:`legged_design.run_archive`), which evaluate alike."""


def read_checkpoint(checkpoint: str | Path) -> dict[str, Any]:
    """The contents of an rsl_rl checkpoint file, or a :class:`CheckpointError` that says what is wrong with the
    file itself (missing, empty, truncated or corrupt, not a checkpoint), as opposed to one that does not fit."""
    path = Path(checkpoint)
    if not path.is_file():
        raise CheckpointError(f"checkpoint {path} does not exist; train first or name an existing file")
    size = path.stat().st_size
    fix = "delete it (a resumed run continues from the checkpoint before) or train again"
    if size == 0:
        raise CheckpointError(f"checkpoint {path} is empty (0 bytes); {fix}")
    try:
        loaded = torch.load(path, weights_only=False, map_location="cpu")
    except Exception as err:  # noqa: BLE001 - torch raises RuntimeError, UnpicklingError, EOFError, ... on damage
        first = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise CheckpointError(f"checkpoint {path} ({size} bytes) is truncated or corrupt: {first}; {fix}") from None
    if not isinstance(loaded, dict) or any(k not in loaded for k in CHECKPOINT_KEYS):
        have = sorted(loaded)[:6] if isinstance(loaded, dict) else type(loaded).__name__
        raise CheckpointError(f"checkpoint {path} ({size} bytes) is not an rsl_rl checkpoint (needs "
                              f"{', '.join(CHECKPOINT_KEYS)}; has {have}); {fix}")
    return loaded


def load_policy(env: LeggedEnv, train_cfg: Any, checkpoint: str | Path) -> tuple[OnPolicyRunner, torch.nn.Module]:
    """Build a runner for ``env`` (no logging, on :func:`runner_device`), load ``checkpoint``, return it and its
    inference policy, on the environment's device (it takes the environment's observations)."""
    runner = OnPolicyRunner(env, runner_config(train_cfg), log_dir=None, device=runner_device(train_cfg, env))
    loaded = read_checkpoint(checkpoint)
    critic = "critic_state_dict" in loaded  # the policy alone acts; a checkpoint kept without its critic evaluates
    try:
        if runner.alg.load(loaded, {"actor": True, "critic": critic, "optimizer": False, "iteration": True}, True):
            runner.current_learning_iteration = loaded["iter"]
    except RuntimeError as err:
        raise CheckpointError(
            f"checkpoint {checkpoint} does not fit this configuration (observation terms or network sizes "
            f"differ): {str(err).splitlines()[0]}"
        ) from None
    return runner, runner.get_inference_policy(str(env.device))


def _robot_choice(cfg: Any) -> str:
    """The robot a configuration selects, as it names it: ``robot.path`` when set, else ``robot.name``."""
    return str(getattr(cfg.robot, "path", "") or cfg.robot.name)


def _layouts(env: LeggedEnv, observations: Any) -> dict[str, list[tuple[str, int, float]]]:
    """(term, width, scale) of the actor's and the critic's input for an ``env.observations`` config (the critic
    sees the actor's terms, then its extra ones: :class:`~legged_design.envs.legged_env.LeggedEnv`)."""
    from legged_design.envs.observations import selection, term_width

    policy = dict(observations.policy)
    critic = policy | dict(observations.critic_extra)

    def label(name: str, cfg: Any) -> str:  # a term of some joints (feet) is another input than the whole term
        idx = selection(env, name, cfg)
        if idx is None:
            return name
        names = env.robot.joint_names if getattr(cfg, "joints", None) else env.robot.foot_names
        return f"{name}[{','.join(names[i] for i in idx)}]"

    def layout(terms: dict[str, Any]) -> list[tuple[str, int, float]]:
        return [(label(n, c), term_width(env, n, c), float(c.scale)) for n, c in terms.items()]

    return {"actor": layout(policy), "critic": layout(critic)}


def _widen_inputs(state: dict[str, torch.Tensor], old: list[tuple[str, int, float]],
                  new: list[tuple[str, int, float]], fresh: torch.Tensor, model: str) -> dict[str, torch.Tensor]:
    """Map an MLP's input layer and normaliser from one observation layout to another, by term name.

    A term both layouts have keeps its weights (its normaliser statistics follow a change of scale, so the
    normalised input is unchanged up to the normaliser's eps); a new term gets zero weights, so the network
    computes what it did before, and normaliser statistics from ``fresh`` (a batch of the new observation) so
    that it learns at once.
    """
    old_at, start = {}, 0
    for name, width, scale in old:
        old_at[name] = (start, width, scale)
        start += width
    gone = [n for n in old_at if n not in {t[0] for t in new}]
    if gone:
        raise CheckpointError(f"train.init_checkpoint: the {model}'s input term(s) {gone} of the checkpoint are not "
                              f"in this configuration's env.observations; add them back or train from scratch")
    weight = state["mlp.0.weight"]
    out = dict(state)
    cols, mean, var = [], [], []
    start = 0
    for name, width, scale in new:
        if name in old_at:
            s, w, old_scale = old_at[name]
            if w != width:
                raise CheckpointError(f"train.init_checkpoint: {model} input term {name!r} has {w} values in the "
                                      f"checkpoint and {width} here (another robot?)")
            ratio = scale / old_scale
            cols.append(weight[:, s : s + w])  # the normalised input is unchanged: so are its weights
            mean.append(state["obs_normalizer._mean"][:, s : s + w] * ratio)
            var.append(state["obs_normalizer._var"][:, s : s + w] * ratio**2)
        else:
            x = fresh[:, start : start + width]
            cols.append(torch.zeros(weight.shape[0], width, dtype=weight.dtype))
            mean.append(x.mean(0, keepdim=True))
            var.append(x.var(0, unbiased=False, keepdim=True))
        start += width
    out["mlp.0.weight"] = torch.cat(cols, dim=1)
    out["obs_normalizer._mean"] = torch.cat(mean, dim=1)
    out["obs_normalizer._var"] = torch.cat(var, dim=1)
    out["obs_normalizer._std"] = out["obs_normalizer._var"].sqrt()
    return out


def load_initial_weights(runner: OnPolicyRunner, env: LeggedEnv, checkpoint: Path, own_config: Path) -> None:
    """Start ``runner`` from the actor and critic of ``checkpoint`` (not its optimiser or iteration).

    When ``own_config`` (the ``config.yaml`` next to the checkpoint) has other observation terms than ``env``,
    the input layers are mapped term by term (:func:`_widen_inputs`): e.g. a design-conditioned policy can start
    from a policy trained without its design in the input, behaving exactly like it until it learns to use it.
    """
    load_cfg = {"actor": True, "critic": True, "optimizer": False, "iteration": False}
    loaded = read_checkpoint(checkpoint)
    if "critic_state_dict" not in loaded:
        raise CheckpointError(f"train.init_checkpoint={checkpoint} holds the policy only (an archive kept it so); a "
                              "fine-tune starts from its critic too: use a selected checkpoint of the archive, or one "
                              "of the run it was made from")
    if own_config.is_file():
        saved = load_saved_config(own_config, quiet=True)
        if _robot_choice(saved) != _robot_choice(env.cfg):
            raise CheckpointError(f"train.init_checkpoint={checkpoint} was trained on robot {_robot_choice(saved)!r}, "
                                  f"not {_robot_choice(env.cfg)!r}")
        old, new = _layouts(env, saved.env.observations), _layouts(env, env.cfg.env.observations)
        if old != new:
            obs = env.get_observations()
            # on the host, where the checkpoint's tensors are
            fresh = {"actor": obs["policy"].cpu().clone(), "critic": obs["critic"].cpu().clone()}
            for model in ("actor", "critic"):
                key = f"{model}_state_dict"
                loaded[key] = _widen_inputs(loaded[key], old[model], new[model], fresh[model], model)
            print(f"[train] input layers mapped from {own_config}: actor {[t[0] for t in old['actor']]} -> "
                  f"{[t[0] for t in new['actor']]}")
    try:
        runner.alg.load(loaded, load_cfg, strict=True)
    except RuntimeError as err:
        raise CheckpointError(f"train.init_checkpoint={checkpoint} does not fit this configuration (network sizes "
                              f"differ): {str(err).splitlines()[0]}") from None
