"""Checkpoint selection: which checkpoint of a finished training run the later stages use.

PPO on a fixed payload does not improve monotonically: the fall rate of a fine-tune at one mass can rise again
with more iterations. With ``selection.enabled`` a finished run is judged on held-out episodes (seed
``seed + selection.seed_offset``, so not the episodes any later evaluation draws): ``num_envs`` robots per command
of ``selection.commands`` walk for ``duration_s`` after ``settle_s`` at the run's added mass (its fixed mass when
the training range is one value, else ``selection.added_mass``), with no noise or pushes. The candidates are the
last ``max_candidates`` checkpoints (the one after the first update, ``model_0``, aside: it is the initial
weights). A fine-tune (``train.init_checkpoint``) also offers its initial weights, judged last, when they fit its
network (same robot, observation terms and network sizes): a fine-tune that never improves on its starting point
at the judged protocol keeps that starting point (copied beside the run as ``initial_weights.pt``).
**Rule**: the latest candidate at which no command's fall rate exceeds ``max_fall_rate``; when none meets it, the
one with the lowest worst-command fall rate (then the lowest mean, then the latest).

The choice is written to ``<run>/selected_checkpoint.json`` with every candidate's fall rates;
:func:`legged_design.rl.resolve_checkpoint` returns it while the run's newest checkpoint is the one it was
chosen against (training the run further makes it stale: the newest checkpoint is used until selected again).
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import DictConfig, OmegaConf

from legged_design.analysis.payload import COMMANDS
from legged_design.config.saved import load_saved_config
from legged_design.errors import ConfigError
from legged_design.jsonio import write_json
from legged_design.rl import SELECTION_FILE, checkpoint_iteration, checkpoints, last_checkpoint, load_policy


def choose(candidates: Sequence[dict[str, Any]], max_fall_rate: float) -> int:
    """Index of the chosen candidate (see the module docstring). Each candidate has ``iteration`` and
    ``fall_rate`` (command name -> fraction); candidates not evaluated (no ``fall_rate``) are skipped."""
    judged = [(i, c) for i, c in enumerate(candidates) if c.get("fall_rate")]
    if not judged:
        raise ValueError("no evaluated candidate to choose from")
    meets = [(c["iteration"], i) for i, c in judged if max(c["fall_rate"].values()) <= max_fall_rate]
    if meets:
        return max(meets)[1]
    return min(judged, key=lambda ic: (max(ic[1]["fall_rate"].values()),
                                       float(np.mean(list(ic[1]["fall_rate"].values()))),
                                       -ic[1]["iteration"]))[0]


def selection_mass(train_cfg: DictConfig) -> float:
    """The added mass a run is judged at: its fixed training mass, else ``selection.added_mass``."""
    lo, hi = (float(x) for x in train_cfg.env.domain_rand.added_mass_range)
    return lo if lo == hi else float(train_cfg.selection.added_mass)


def protocol(train_cfg: DictConfig) -> dict[str, Any]:
    s = train_cfg.selection
    unknown = [c for c in s.commands if c not in COMMANDS]
    if unknown or not s.commands:
        raise ConfigError(f"selection.commands {list(s.commands)}: give names among {sorted(COMMANDS)}")
    return {"commands": list(s.commands), "added_mass": selection_mass(train_cfg), "num_envs": int(s.num_envs),
            "duration_s": float(s.duration_s), "settle_s": float(s.settle_s),
            "max_fall_rate": float(train_cfg.task.max_fall_rate), "seed": int(train_cfg.seed) + int(s.seed_offset)}


def candidates_of(log_dir: Path, max_candidates: int) -> list[Path]:
    found = [p for p in checkpoints(log_dir) if checkpoint_iteration(p) > 0]
    return found[-max_candidates:] if max_candidates > 0 else found


#: The initial weights of a fine-tune, copied beside its checkpoints when selection keeps them.
INITIAL_WEIGHTS = "initial_weights.pt"
#: Sections of a configuration that fix a checkpoint's network: the initial weights are a candidate only if equal.
_NETWORK_KEYS = ("robot.name", "env.observations", "train.actor", "train.critic")


def initial_candidate(train_cfg: DictConfig) -> Path | None:
    """The fine-tune's initial weights (``train.init_checkpoint``) when they fit its network as they are (the
    ``config.yaml`` beside them agrees on :data:`_NETWORK_KEYS`), else None."""
    init = str(train_cfg.train.get("init_checkpoint") or "")
    if not init or not Path(init).is_file():
        return None
    own = Path(init).parent / "config.yaml"
    if not own.is_file():
        return None
    saved = load_saved_config(own, quiet=True)

    def plain(cfg: DictConfig, key: str) -> Any:
        value = OmegaConf.select(cfg, key)
        return OmegaConf.to_container(value, resolve=True) if OmegaConf.is_config(value) else value

    return Path(init) if all(plain(saved, k) == plain(train_cfg, k) for k in _NETWORK_KEYS) else None


def select_checkpoint(train_cfg: DictConfig, log_dir: Path, stage: str) -> Path:
    """Judge the candidates of ``log_dir`` (trained with ``train_cfg``) latest first, stopping at the first that
    meets the rule, and write :data:`SELECTION_FILE`. A selection already made for the same newest checkpoint and
    protocol is kept."""
    from legged_design.analysis.evaluation import eval_config, run_policy
    from legged_design.envs.legged_env import LeggedEnv

    log_dir = Path(log_dir)
    last = last_checkpoint(log_dir)
    if last is None:
        raise ValueError(f"no checkpoint in {log_dir} to select from")
    proto = protocol(train_cfg)
    path = log_dir / SELECTION_FILE
    if path.is_file():
        kept = json.loads(path.read_text())
        if kept.get("newest") == last.name and kept.get("protocol") == proto:
            return log_dir / kept["checkpoint"]
    cands = [{"checkpoint": p.name, "iteration": checkpoint_iteration(p)}
             for p in candidates_of(log_dir, int(train_cfg.selection.max_candidates))]
    if not cands:
        cands = [{"checkpoint": last.name, "iteration": checkpoint_iteration(last)}]
    init = initial_candidate(train_cfg)
    if init is not None:  # judged last (iteration -1): kept only when no trained checkpoint meets the rule
        cands.insert(0, {"checkpoint": INITIAL_WEIGHTS, "iteration": -1, "source": str(init.resolve())})
    names, n = proto["commands"], proto["num_envs"]
    judge_cfg = eval_config(train_cfg, n * len(names), proto["duration_s"] + proto["settle_s"])
    judge_cfg.seed = proto["seed"]
    env = LeggedEnv(judge_cfg)
    command = np.repeat(np.asarray([COMMANDS[c] for c in names], dtype=np.float64), n, axis=0)
    for cand in reversed(cands):
        env.gen.manual_seed(proto["seed"])  # every candidate meets the same held-out episodes
        _, policy = load_policy(env, train_cfg.train, cand.get("source") or log_dir / cand["checkpoint"])
        run = run_policy(env, policy, command, proto["added_mass"], proto["duration_s"], proto["settle_s"])
        cand["fall_rate"] = {c: float(run.fell[i * n:(i + 1) * n].mean()) for i, c in enumerate(names)}
        ok = max(cand["fall_rate"].values()) <= proto["max_fall_rate"]
        shown = " / ".join(f"{c} {100 * f:.0f} %" for c, f in cand["fall_rate"].items())
        print(f"[{stage}] selection at +{proto['added_mass']:g} kg: {cand['checkpoint']} falls {shown}"
              f"{' -> kept' if ok else ''}")
        if ok:
            break
    chosen = cands[choose(cands, proto["max_fall_rate"])]
    meets = max(chosen["fall_rate"].values()) <= proto["max_fall_rate"]
    if not meets:
        print(f"[{stage}] warning: no checkpoint meets {100 * proto['max_fall_rate']:g} % falls on every selection "
              f"command; keeping {chosen['checkpoint']}, the one that falls least")
    if "source" in chosen:
        shutil.copyfile(chosen["source"], log_dir / INITIAL_WEIGHTS)
        print(f"[{stage}] no trained checkpoint {'meets the bound' if meets else 'falls less'}; keeping the "
              f"initial weights ({chosen['source']}) as {INITIAL_WEIGHTS}")
    write_json(path, {"checkpoint": chosen["checkpoint"], "newest": last.name, "protocol": proto,
                      "meets_rule": meets, "candidates": cands})
    return log_dir / chosen["checkpoint"]

