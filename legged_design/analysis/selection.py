"""Checkpoint selection: which checkpoint of a finished training run the later stages use.

PPO on a fixed payload does not improve monotonically: the fall rate of a fine-tune at one mass can rise again
with more iterations. With ``selection.enabled`` a finished run is judged on held-out episodes (seed
``seed + selection.seed_offset``, so not the episodes any later evaluation draws): ``num_envs`` robots per command
of ``selection.commands`` and judged mass walk for ``duration_s`` after ``settle_s``, with no noise or pushes.
**Judged masses** (:func:`judged_masses`, from the run's own configuration): a run trained at one fixed mass is
judged there; a run trained over a range ``[lo, hi]`` at ``selection.added_mass`` (0 kg) and at
``retrain.design_mass``, both clipped to ``hi`` (a range with top 0 gives 0 kg alone), the design mass only if the
run's mass curriculum reached it (:func:`reached_mass`: a base policy whose levels stopped at +1.5 kg is judged at
0 kg alone). The candidates are the last
``max_candidates`` checkpoints (the one after the first update, ``model_0``, aside: it is the initial weights). A
fine-tune (``train.init_checkpoint``) also offers its initial weights, judged last, when they fit its network (same
robot, observation terms and network sizes): a fine-tune that never improves on its starting point at the judged
protocol keeps that starting point (copied beside the run as ``initial_weights.pt``).

Each (mass, command) cell is judged by the task definition (:mod:`legged_design.analysis.task`): few enough falls
and the command done. **Rule** (:func:`choose`), the same for every run, PEA and the no-spring variants alike: the
latest candidate passing every command at every judged mass; when none does, the one with the fewest failing cells,
then the lowest worst fall rate, then the lowest mean, then the latest.

The choice is written to ``<run>/selected_checkpoint.json`` with every candidate's judgement;
:func:`legged_design.rl.resolve_checkpoint` returns it while the run's newest checkpoint is the one it was
chosen against (training the run further makes it stale: the newest checkpoint is used until selected again).
:func:`strongest_no_spring` reads these files to name the headline no-spring variant: the comparisons choose it on
the selection episodes, never on the test sweeps they report.
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import DictConfig, OmegaConf

from legged_design.analysis.task import task_cell, why_fails
from legged_design.config.commands import EVAL_COMMANDS
from legged_design.config.saved import load_saved_config
from legged_design.errors import ConfigError
from legged_design.jsonio import write_json
from legged_design.rl import SELECTION_FILE, checkpoint_iteration, checkpoints, last_checkpoint, load_policy


def judge(cells: Mapping[str, Mapping[str, Mapping[str, Any]]], task: Any) -> dict[str, Any]:
    """The judgement of one candidate from its cells (``{str(mass): {command name: cell}}``, cells of
    :func:`~legged_design.analysis.task.task_cell`) under ``task``: ``judged`` (every cell with ``passes`` and
    ``why_fails``), ``failures`` (failing cells), ``cells``, and ``fall_rate`` (per command, its worst over the
    masses)."""
    judged: dict[str, dict[str, Any]] = {}
    worst: dict[str, float] = {}
    failures = 0
    for mass, per_command in cells.items():
        judged[mass] = {}
        for name, cell in per_command.items():
            why = why_fails(cell, EVAL_COMMANDS[name], task)
            judged[mass][name] = {**cell, "passes": why is None, "why_fails": why}
            failures += why is not None
            fall = cell.get("fall_rate")
            worst[name] = max(worst.get(name, 0.0), 1.0 if fall is None else float(fall))
    return {"fall_rate": worst, "failures": failures, "cells": sum(len(v) for v in judged.values()),
            "judged": judged}


def choose(candidates: Sequence[dict[str, Any]]) -> int:
    """Index of the chosen candidate (the rule of the module docstring). Each candidate has ``iteration`` and, once
    judged (:func:`judge`), ``failures`` and ``fall_rate`` (command name -> its worst fraction over the masses);
    candidates not judged are skipped."""
    judged = [(i, c) for i, c in enumerate(candidates) if c.get("fall_rate") and "failures" in c]
    if not judged:
        raise ValueError("no evaluated candidate to choose from")
    meets = [(c["iteration"], i) for i, c in judged if c["failures"] == 0]
    if meets:
        return max(meets)[1]
    return min(judged, key=lambda ic: (ic[1]["failures"], max(ic[1]["fall_rate"].values()),
                                       float(np.mean(list(ic[1]["fall_rate"].values()))),
                                       -ic[1]["iteration"]))[0]


def judged_masses(train_cfg: DictConfig, reached: float | None = None) -> list[float]:
    """The added masses a run is judged at (the module docstring): its fixed training mass, else
    ``selection.added_mass`` and ``retrain.design_mass``, each clipped to the top of its training range; with
    ``reached`` (the heaviest mass its curriculum drew, :func:`reached_mass`), a mass above it is not judged (every
    candidate falls there: those episodes decide nothing)."""
    lo, hi = (float(x) for x in train_cfg.env.domain_rand.added_mass_range)
    if lo == hi:
        return [lo]
    light = min(float(train_cfg.selection.added_mass), hi)
    heavy = min(float(train_cfg.retrain.design_mass), hi)
    if reached is not None and heavy > reached + 1e-9:
        return [light]
    return sorted({light, heavy})


def reached_mass(train_cfg: DictConfig, log_dir: Path) -> float | None:
    """The heaviest added mass the run's training drew from: the top of its range without a mass curriculum, else
    the highest level (or global upper end) its curriculum reached over the run (``progress.jsonl``'s
    ``Curriculum/max_level_mass`` or ``Curriculum/added_mass_hi``); None when the run logged neither."""
    dr = train_cfg.env.domain_rand
    if not bool(dr.added_mass_curriculum):
        return float(dr.added_mass_range[1])
    progress = Path(log_dir) / "progress.jsonl"
    if not progress.is_file():
        return None
    top = None
    for line in progress.read_text().splitlines():
        try:
            row = json.loads(line)
        except ValueError:
            continue
        for key in ("Curriculum/max_level_mass", "Curriculum/added_mass_hi"):
            if isinstance(row.get(key), int | float):
                top = max(float(row[key]), top if top is not None else float("-inf"))
    return top


def selection_mass(train_cfg: DictConfig) -> float:
    """The lightest mass a run is judged at (:func:`judged_masses`)."""
    return judged_masses(train_cfg)[0]


def protocol(train_cfg: DictConfig, reached: float | None = None) -> dict[str, Any]:
    """The held-out episodes a run's candidates are judged on; ``reached``: :func:`judged_masses`."""
    s = train_cfg.selection
    unknown = [c for c in s.commands if c not in EVAL_COMMANDS]
    if unknown or not s.commands:
        raise ConfigError(f"selection.commands {list(s.commands)}: give names among {sorted(EVAL_COMMANDS)}")
    masses = judged_masses(train_cfg, reached)
    return {"commands": list(s.commands), "added_mass": masses[0], "masses": masses, "num_envs": int(s.num_envs),
            "duration_s": float(s.duration_s), "settle_s": float(s.settle_s),
            "max_fall_rate": float(train_cfg.task.max_fall_rate),
            "task": OmegaConf.to_container(train_cfg.task, resolve=True),
            "seed": int(train_cfg.seed) + int(s.seed_offset)}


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


class HeldOutEpisodes:
    """The selection's held-out episodes of one protocol (:func:`protocol`): one batch of ``num_envs`` robots per
    (judged mass, command) cell, built once; calling it with a checkpoint judges that checkpoint on them
    (:func:`judge`), every checkpoint on the same episodes (the generator is reseeded each call)."""

    def __init__(self, train_cfg: DictConfig, proto: Mapping[str, Any]) -> None:
        from legged_design.analysis.evaluation import eval_config
        from legged_design.envs.legged_env import LeggedEnv

        self.train_cfg, self.proto = train_cfg, proto
        n = int(proto["num_envs"])
        self.pairs = [(m, c) for m in proto["masses"] for c in proto["commands"]]
        judge_cfg = eval_config(train_cfg, n * len(self.pairs), proto["duration_s"] + proto["settle_s"])
        judge_cfg.seed = proto["seed"]
        self.env = LeggedEnv(judge_cfg)
        self.command = np.repeat(np.asarray([EVAL_COMMANDS[c] for _, c in self.pairs], dtype=np.float64), n, axis=0)
        self.mass = np.repeat([m for m, _ in self.pairs], n)

    def __call__(self, checkpoint: str | Path) -> dict[str, Any]:
        """The judgement (:func:`judge`) of ``checkpoint`` on the held-out episodes."""
        from legged_design.analysis.evaluation import run_policy, tracking_summary

        env, proto, n = self.env, self.proto, int(self.proto["num_envs"])
        env.gen.manual_seed(int(proto["seed"]))  # every candidate meets the same held-out episodes
        _, policy = load_policy(env, self.train_cfg.train, checkpoint)
        run = run_policy(env, policy, self.command, self.mass, proto["duration_s"], proto["settle_s"])
        cells: dict[str, dict[str, Any]] = {}
        for i, (m, c) in enumerate(self.pairs):
            summary = tracking_summary(run.subset(np.arange(i * n, (i + 1) * n)), env.torque_limit)
            cells.setdefault(str(float(m)), {})[c] = task_cell(summary)
        return judge(cells, proto["task"])


def select_checkpoint(train_cfg: DictConfig, log_dir: Path, stage: str) -> Path:
    """Judge the candidates of ``log_dir`` (trained with ``train_cfg``) latest first, stopping at the first that
    meets the rule, and write :data:`SELECTION_FILE`. A selection already made for the same newest checkpoint and
    protocol is kept."""
    log_dir = Path(log_dir)
    last = last_checkpoint(log_dir)
    if last is None:
        raise ValueError(f"no checkpoint in {log_dir} to select from")
    proto = protocol(train_cfg, reached_mass(train_cfg, log_dir))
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
    judge_episodes = HeldOutEpisodes(train_cfg, proto)
    at = "/".join(f"+{m:g}" for m in proto["masses"])
    for cand in reversed(cands):
        cand.update(judge_episodes(cand.get("source") or log_dir / cand["checkpoint"]))
        ok = cand["failures"] == 0
        shown = " / ".join(f"{c} {100 * f:.0f} %" for c, f in cand["fall_rate"].items())
        fails = "; ".join(f"{c} at +{float(m):g} kg: {j['why_fails']}" for m, per in cand["judged"].items()
                          for c, j in per.items() if not j["passes"])
        print(f"[{stage}] selection at {at} kg: {cand['checkpoint']} falls (worst) {shown}"
              + (" -> kept" if ok else f"; {cand['failures']} of {cand['cells']} fail ({fails})"))
        if ok:
            break
    chosen = cands[choose(cands)]
    meets = chosen["failures"] == 0
    if not meets:
        print(f"[{stage}] warning: no checkpoint passes every selection command at every judged mass; keeping "
              f"{chosen['checkpoint']}, the one with the fewest failures ({chosen['failures']} of "
              f"{chosen['cells']}), then the lowest worst fall rate")
    if "source" in chosen:
        shutil.copyfile(chosen["source"], log_dir / INITIAL_WEIGHTS)
        print(f"[{stage}] no trained checkpoint {'passes' if meets else 'does better'}; keeping the "
              f"initial weights ({chosen['source']}) as {INITIAL_WEIGHTS}")
    write_json(path, {"checkpoint": chosen["checkpoint"], "newest": last.name, "protocol": proto,
                      "meets_rule": meets, "passes": chosen["cells"] - chosen["failures"], "cells": chosen["cells"],
                      "candidates": cands})
    return log_dir / chosen["checkpoint"]



def selection_score(record: Mapping[str, Any] | None) -> dict[str, Any] | None:
    """How the checkpoint a run uses did on its selection episodes (a ``selected_checkpoint.json``): passing cells,
    cells judged and the worst fall rate; None without a record, or for one judged before cells were counted."""
    if not record:
        return None
    chosen = next((c for c in record.get("candidates", []) if c["checkpoint"] == record["checkpoint"]), None)
    if chosen is None or "failures" not in chosen:
        return None
    return {"passes": int(chosen["cells"] - chosen["failures"]), "cells": int(chosen["cells"]),
            "worst_fall_rate": float(max(chosen["fall_rate"].values()))}


def strongest_no_spring(scores: Mapping[str, Sequence[dict[str, Any] | None]]) -> dict[str, Any]:
    """The headline no-spring variant from its seeds' selection scores (:func:`selection_score`, variant -> one per
    seed, variants in order of preference).

    Among the variants with every seed judged: the highest share of passing (mass, command) cells over its seeds,
    then the lowest mean worst fall rate, then the first listed. Chosen on the selection episodes only, so the test
    sweeps that compare it with PEA do not choose their own opponent. Without a variant judged on every seed: the
    first listed (``basis`` says so)."""
    if not scores:
        raise ValueError("no no-spring variant to choose from")
    summary: dict[str, dict[str, Any]] = {}
    for variant, per_seed in scores.items():
        known = [x for x in per_seed if x is not None]
        passes, cells = sum(x["passes"] for x in known), sum(x["cells"] for x in known)
        summary[variant] = {"passes": passes, "cells": cells, "pass_share": passes / cells if cells else float("nan"),
                            "worst_fall_rate_mean": float(np.mean([x["worst_fall_rate"] for x in known]))
                            if known else float("nan"),
                            "seeds_judged": len(known), "seeds": len(per_seed)}
    order = list(scores)
    complete = [v for v in order if summary[v]["seeds"] and summary[v]["seeds_judged"] == summary[v]["seeds"]
                and summary[v]["cells"]]
    if not complete:
        return {"variant": order[0], "basis": "no selection judgement on every seed: the first listed",
                "scores": summary}
    best = min(complete, key=lambda v: (-summary[v]["pass_share"], summary[v]["worst_fall_rate_mean"], order.index(v)))
    return {"variant": best, "basis": "selection episodes: highest share of passing cells, then lowest worst fall "
                                      "rate", "scores": summary}


def headline_no_spring(runs: Mapping[str, Path], variants: Sequence[str],
                       seeds: Sequence[int]) -> dict[str, Any] | None:
    """:func:`strongest_no_spring` of the no-spring ``variants`` among the retraining runs ``runs`` (name
    ``<variant>_s<seed>`` -> directory), read from their ``selected_checkpoint.json``; None without a no-spring
    variant."""
    from legged_design.config.train import NO_SPRING_VARIANTS

    def record(d: Path) -> dict[str, Any] | None:
        path = Path(d) / SELECTION_FILE
        return json.loads(path.read_text()) if path.is_file() else None

    scores = {v: [selection_score(record(runs[f"{v}_s{int(s)}"])) for s in seeds]
              for v in variants if v in NO_SPRING_VARIANTS}
    return strongest_no_spring(scores) if scores else None
