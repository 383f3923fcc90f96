"""Resumable PPO (rsl_rl) training of a policy on the batched MuJoCo env, in one training directory.

:func:`run_training` writes ``<run_dir>/<stage>/``: ``model_<it>.pt`` checkpoints, TensorBoard events,
``config.yaml`` (resolved), ``progress.jsonl`` (one line per iteration: wall time, env steps, mean reward, tracking,
curricula), ``curriculum.json`` and ``summary.json``. Calling it again on the same directory resumes from the last
readable checkpoint (weights, optimiser, iteration and curricula) and finishes the remaining iterations.
``config.yaml`` records how the checkpoints were made: it is written when a run starts afresh, and a resume whose
training settings differ from it is refused (the budget, checkpoint spacing and thread counts may change: see
:data:`RESUME_MAY_DIFFER`). Every stage that trains (train, retrain, the per-mass and co-design fine-tunes) goes
through :func:`run_training`.
"""

from __future__ import annotations

import json
import pickle
import statistics
import time
from pathlib import Path
from typing import Any

import torch
from omegaconf import DictConfig, OmegaConf, open_dict
from rsl_rl.runners import OnPolicyRunner

from legged_design.config.saved import load_saved_config
from legged_design.envs.legged_env import LeggedEnv
from legged_design.errors import InputError
from legged_design.jsonio import write_json
from legged_design.paths import RunPaths
from legged_design.resume_state import attach, fits, load, restore
from legged_design.rl import (
    CheckpointError,
    checkpoints,
    last_checkpoint,
    load_initial_weights,
    runner_config,
    runner_device,
)
from legged_design.runtime import seed_everything, set_torch_threads

#: Sections of the configuration that shape the checkpoints: a resume must agree with ``config.yaml`` on them.
RESUME_SECTIONS = ("robot", "env", "control", "rewards", "train", "seed")
#: Keys of those sections a resume may change: the budget, checkpoint spacing, thread counts, the runner's
#: device (the simulation's, ``sim.*``, is not among the sections either) and the initial weights (a resume
#: starts from its own checkpoint, never from ``train.init_checkpoint``).
RESUME_MAY_DIFFER = frozenset({
    "train.max_iterations", "train.save_interval", "train.resume", "train.torch_threads", "env.num_threads",
    "train.init_checkpoint", "train.device",
})
_ABSENT = "(absent)"


class ResumeError(InputError, ValueError):
    """A run directory's checkpoints cannot be continued with this configuration."""


def save_config(cfg: DictConfig, path: Path) -> None:
    """``cfg`` resolved to YAML at ``path`` (the record of how a run's checkpoints were made)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    OmegaConf.save(cfg, path, resolve=True)


def trained_iterations(log_dir: Path) -> int:
    """Iterations the finished training in ``log_dir`` ran (its ``summary.json``); 0 when none finished there."""
    summary = Path(log_dir) / "summary.json"
    return int(json.loads(summary.read_text())["iterations"]) if summary.is_file() else 0


def trained_config(cfg: DictConfig, train_dir: Path) -> DictConfig:
    """The configuration the policy in ``train_dir`` was trained with (its ``config.yaml``: control type,
    observations, network), with this call's ``play`` settings, so a policy trained with ``control=T`` is
    evaluated with T whatever the command line says. Without ``config.yaml``: ``cfg``."""
    saved = train_dir / "config.yaml"
    if not saved.is_file():
        return cfg
    base = load_saved_config(saved)
    with open_dict(base):
        base.play = cfg.play
    return base


def run_training(cfg: DictConfig, stage: str = "train") -> dict[str, Any]:
    """Train (or resume) a policy into ``<run_dir>/<stage>/``; return the summary. With ``selection.enabled``
    the finished run's checkpoint for later stages is then chosen (:mod:`legged_design.analysis.selection`)."""
    from legged_design.analysis.selection import protocol, select_checkpoint

    if cfg.selection.enabled:
        protocol(cfg)  # a bad selection setting fails before the training, not after it
    summary = _train(cfg, stage)
    if cfg.selection.enabled:
        log_dir = RunPaths.of(cfg).stage_dir(stage)
        summary = {**summary, "selected_checkpoint": str(select_checkpoint(cfg, log_dir, stage))}
    return summary


def _train(cfg: DictConfig, stage: str) -> dict[str, Any]:
    log_dir = RunPaths.of(cfg).stage_dir(stage)
    log_dir.mkdir(parents=True, exist_ok=True)
    seed_everything(int(cfg.seed))
    set_torch_threads(int(cfg.train.torch_threads))
    saved_config = log_dir / "config.yaml"
    if cfg.train.resume and checkpoints(log_dir):
        check_resume_config(cfg, log_dir)
        finished = _finished_summary(log_dir, int(cfg.train.max_iterations))
        if finished is not None:
            # no environment is built for a run with nothing left to do (gathering stages call this per policy)
            print(f"[{stage}] already trained for {finished['iterations']} iterations; nothing to do")
            return finished

    env = LeggedEnv(cfg)
    runner = OnPolicyRunner(env, runner_config(cfg.train), log_dir=str(log_dir), device=runner_device(cfg.train, env))

    attach(runner, env, log_dir)  # each checkpoint's state for an exact resume (legged_design.resume_state)

    done_iterations = 0
    exact = False
    resume_from = load_last_good_checkpoint(runner, log_dir, stage) if cfg.train.resume else None
    if resume_from is None or not saved_config.is_file():
        save_config(cfg, saved_config)  # a fresh start, or a run from before config.yaml was kept
    if resume_from is not None:
        done_iterations = int(runner.current_learning_iteration) + 1
        exact = _restore_state(runner, env, resume_from, stage)
        curriculum = log_dir / "curriculum.json"
        if not exact and curriculum.is_file():
            env.load_curriculum_state(json.loads(curriculum.read_text()))
        truncate_progress(log_dir / "progress.jsonl", done_iterations)
        print(f"[{stage}] resuming from {resume_from} (iteration {done_iterations})")
    elif cfg.train.init_checkpoint:
        init = Path(str(cfg.train.init_checkpoint))
        if not init.is_file():
            raise CheckpointError(f"train.init_checkpoint={init} not found")
        load_initial_weights(runner, env, init, init.parent / "config.yaml")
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
        # a resumed run's episodes are where they were: drawing their lengths again would change its course
        runner.learn(remaining, init_at_random_ep_len=bool(cfg.train.init_at_random_ep_len) and not exact)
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


def _finished_summary(log_dir: Path, max_iterations: int) -> dict[str, Any] | None:
    """The kept ``summary.json`` of a run that trained ``max_iterations`` or more and whose final checkpoint is
    the newest one on disk; ``None`` when anything is left to train (or to check on resuming)."""
    summary_path = log_dir / "summary.json"
    if not summary_path.is_file():
        return None
    summary = json.loads(summary_path.read_text())
    final = log_dir / f"model_{max_iterations - 1}.pt"
    if int(summary.get("iterations", 0)) < max_iterations or checkpoints(log_dir)[-1] != final:
        return None
    return summary


def check_resume_config(cfg: DictConfig, log_dir: Path) -> None:
    """Refuse to resume ``log_dir`` when its ``config.yaml`` differs from ``cfg`` in a setting that shapes the
    checkpoints (:data:`RESUME_SECTIONS` less :data:`RESUME_MAY_DIFFER`). A run without ``config.yaml`` (made
    before it was kept) passes unchecked."""
    saved = log_dir / "config.yaml"
    if not saved.is_file():
        return
    differences = config_differences(OmegaConf.load(saved), cfg)
    if not differences:
        return
    shown = "; ".join(f"{key}: {old} -> {new}" for key, old, new in differences[:3])
    more = f" and {len(differences) - 3} more" if len(differences) > 3 else ""
    raise ResumeError(
        f"cannot resume {log_dir}: its checkpoints were trained with other settings ({shown}{more}); restore "
        f"them (see {saved}) to continue, or train afresh under another run name (name=... or run_dir=...) "
        f"or after deleting {log_dir}"
    )


def config_differences(saved: Any, cfg: Any) -> list[tuple[str, str, str]]:
    """``(dotted key, saved value, new value)`` for every leaf of :data:`RESUME_SECTIONS` that differs, keys in
    :data:`RESUME_MAY_DIFFER` aside. Both sides are compared as ``config.yaml`` stores them (resolved YAML), each
    first filled from the schema's defaults (:func:`~legged_design.config.saved.filled`): a key added to the schema
    since a run was saved differs only if the new configuration sets it to another value than its default."""
    from legged_design.config.saved import filled

    old, new = _as_saved(filled(saved)), _as_saved(filled(cfg))
    out: list[tuple[str, str, str]] = []
    for section in RESUME_SECTIONS:
        _diff(old.get(section, _ABSENT), new.get(section, _ABSENT), section, out)
    return [d for d in out if d[0] not in RESUME_MAY_DIFFER]


def _as_saved(cfg: Any) -> dict[str, Any]:
    return OmegaConf.to_container(OmegaConf.create(OmegaConf.to_yaml(cfg, resolve=True)))


def _diff(old: Any, new: Any, key: str, out: list[tuple[str, str, str]]) -> None:
    if isinstance(old, dict) and isinstance(new, dict):
        for k in list(old) + [k for k in new if k not in old]:
            _diff(old.get(k, _ABSENT), new.get(k, _ABSENT), f"{key}.{k}", out)
    elif old != new:
        out.append((key, _show(old), _show(new)))


def _show(value: Any, width: int = 60) -> str:
    text = value if value is _ABSENT else json.dumps(value)
    return text if len(text) <= width else text[:width - 3] + "..."


def _restore_state(runner: OnPolicyRunner, env: LeggedEnv, checkpoint: Path, stage: str) -> bool:
    """Put the training state saved with ``checkpoint`` (:mod:`legged_design.resume_state`) into ``runner`` and
    ``env``; True when it did (the run continues exactly as it would have), False when there is none for it or it
    does not fit this code (the run continues from weights, optimiser and ``curriculum.json``, and says so)."""
    state, why = load(checkpoint.parent, checkpoint)
    misfit = why or fits(runner, env, state)
    if misfit:
        print(f"[{stage}] {checkpoint.name}: {misfit}; resuming from its weights, optimiser and curricula, so the "
              "run continues, but not exactly as it would have")
        return False
    restore(runner, env, state)
    return True


def load_last_good_checkpoint(runner: OnPolicyRunner, log_dir: Path, stage: str) -> Path | None:
    """Load the newest readable checkpoint into ``runner``. A file torch cannot read (cut short by a kill during
    saving) is renamed ``*.pt.corrupt`` (kept for inspection) and the one before it is used. A readable one that
    does not fit the networks of this configuration is an error: nothing is renamed."""
    for path in reversed(checkpoints(log_dir)):
        try:
            loaded = torch.load(path, map_location="cpu", weights_only=False)
        except (RuntimeError, EOFError, OSError, pickle.UnpicklingError) as err:
            bad = path.with_suffix(".pt.corrupt")
            path.rename(bad)
            print(f"[{stage}] checkpoint {path.name} is unreadable ({type(err).__name__}); moved to {bad.name}")
            continue
        if isinstance(loaded, dict) and "optimizer_state_dict" not in loaded:
            raise ResumeError(
                f"checkpoint {path} holds the policy only, without the optimiser a training continues from (an "
                f"archive keeps it so unless asked for the full one); restore from an archive made with "
                f"--resumable, or train afresh under another run name (name=... or run_dir=...)"
            )
        try:
            runner.load(str(path), map_location=str(runner.device))
        except (RuntimeError, KeyError, ValueError, TypeError) as err:
            raise ResumeError(
                f"checkpoint {path} does not fit this configuration ({_first_line(err)}); restore the network and "
                f"observation settings it was trained with, or train afresh under another run name (name=... or "
                f"run_dir=...)"
            ) from err
        return path
    return None


def _first_line(err: BaseException) -> str:
    """The head of a torch error, one line: its first line, and the first detail when that line only
    introduces a list (``Error(s) in loading state_dict for MLPModel:``)."""
    lines = [line.strip() for line in str(err).splitlines() if line.strip()]
    if not lines:
        return type(err).__name__
    return f"{lines[0]} {lines[1]}" if lines[0].endswith(":") and len(lines) > 1 else lines[0]


def truncate_progress(path: Path, iterations: int) -> None:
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

