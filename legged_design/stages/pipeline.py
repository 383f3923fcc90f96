"""Stage ``pipeline`` (``make pipeline``): every stage in order into one run directory.

train → eval-walk → rollout → optimize → retrain → velocity → cot → payload → headline-table → statics →
closed-loop → report. A finished stage is recorded in ``<run_dir>/pipeline.json`` (with its wall time) and skipped
on the next run; an interrupted stage is re-entered and resumes from what it had saved (checkpoints, roll-out
files, BO histories). The ``PIPELINE_STAGES`` environment variable (comma-separated stage names) restricts a run
to some stages.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable
from typing import Any

from omegaconf import DictConfig, open_dict

from legged_design import stage_times
from legged_design.errors import ConfigError
from legged_design.paths import RunPaths
from legged_design.run_lock import hold
from legged_design.stages.closed_loop import check_designs
from legged_design.stages.common import stage_main, write_json
from legged_design.stages.cot import evaluate_cot
from legged_design.stages.headline_table import tabulate_headline
from legged_design.stages.optimize import run_optimize
from legged_design.stages.payload import evaluate_payload
from legged_design.stages.play import evaluate_walking
from legged_design.stages.report import build_report
from legged_design.stages.retrain import run_retraining
from legged_design.stages.rollout import record_rollouts
from legged_design.stages.statics import evaluate_statics
from legged_design.stages.train import run_training
from legged_design.stages.velocity import evaluate_velocity


def _eval_walk(cfg: DictConfig) -> Any:
    c = cfg.copy()
    with open_dict(c):
        c.play.export = True
        c.play.stage = "train"
    return evaluate_walking(c, stage="train")


STAGES: list[tuple[str, Callable[[DictConfig], Any]]] = [
    ("train", run_training),
    ("eval-walk", _eval_walk),
    ("rollout", record_rollouts),
    ("optimize", run_optimize),
    ("retrain", run_retraining),
    ("velocity", evaluate_velocity),
    ("cot", evaluate_cot),
    ("payload", evaluate_payload),
    ("headline-table", tabulate_headline),
    ("statics", evaluate_statics),
    ("closed-loop", check_designs),
    ("report", build_report),
]

#: The lock of a pipeline stage whose entry point has another name (:func:`legged_design.stages.common.stage_name`).
LOCKS = {"eval-walk": "play"}


def run_pipeline(cfg: DictConfig, only: list[str] | None = None) -> dict[str, Any]:
    paths = RunPaths.of(cfg)
    paths.root.mkdir(parents=True, exist_ok=True)
    state_path = paths.pipeline_state
    state = json.loads(state_path.read_text()) if state_path.is_file() else {"stages": {}}
    names = [n for n, _ in STAGES]
    unknown = sorted(set(only or []) - set(names))
    if unknown:
        raise ConfigError(f"PIPELINE_STAGES names unknown stage(s) {unknown}; stages: {', '.join(names)}")
    start = time.time()
    todo = [n for n in names if not (only and n not in only)
            and not (state["stages"].get(n, {}).get("done") and n != "report")]
    times, key = stage_times.history_path(paths.root), f"{cfg.robot.name}/{cfg.preset}"
    for name, func in STAGES:
        if only and name not in only:
            continue
        if name not in todo:
            print(f"[pipeline] {name}: done before ({state['stages'][name]['wall_time_s']:.0f} s), skipped")
            continue
        left = todo[todo.index(name):]
        eta = stage_times.describe(*stage_times.estimate_left(stage_times.load(times), key, left), key)
        print(f"[pipeline] {name} ({names.index(name) + 1} of {len(names)}; {eta}) ...")
        t0 = time.time()
        with hold(paths.root, LOCKS.get(name, name)):  # as its own entry point takes it: one writer per stage
            func(cfg)
        state["stages"][name] = {"done": True, "wall_time_s": time.time() - t0,
                                 "finished": time.strftime("%Y-%m-%d %H:%M:%S")}
        write_json(state_path, state)
        stage_times.record(times, key, name, state["stages"][name]["wall_time_s"], state["stages"][name]["finished"])
        print(f"[pipeline] {name}: {state['stages'][name]['wall_time_s']:.0f} s")
    state["total_wall_time_s"] = sum(s["wall_time_s"] for s in state["stages"].values())
    state["this_call_wall_time_s"] = time.time() - start
    state["preset"] = str(cfg.preset)
    write_json(state_path, state)
    return state


@stage_main
def main(cfg: DictConfig) -> None:
    """All stages into one run directory: ``python -m legged_design.stages.pipeline [overrides]``."""
    only = [s for s in os.environ.get("PIPELINE_STAGES", "").split(",") if s]
    run_pipeline(cfg, only or None)


if __name__ == "__main__":
    main()
