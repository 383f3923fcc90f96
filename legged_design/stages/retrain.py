"""Stage ``retrain``: train with the optimal springs (control type S) and, as the fair baselines, the same recipe
without springs.

For each seed of ``retrain.seeds`` and each variant of ``retrain.variants``
(:func:`legged_design.workflows.recipes.variant_config`):

- ``pea``: control type S — the motor runs the training stage's law (T as in the paper, or P) and the design's
  spring τ_spring = −K (q − q0) acts on the measured joint angle; the motor limit applies to the motor alone;
- ``baseline``: the same law, no spring;
- ``baseline_levels`` (selectable, not in the default list): no spring, on per-robot payload levels, so that
  each robot trains at the load it carries.

All use the same seeds and budget, added base mass randomised up to ``retrain.design_mass`` or the trained range's
top, whichever is heavier (with its curriculum; per-robot levels start spread over the whole range when fine-tuning),
and the command curriculum pushing the forward range up to ``retrain.max_lin_vel_x``. Runs go to
``<run_dir>/retrain/<variant>_s<seed>/`` (each resumable like ``train``), each with its ``provenance.json``
(:func:`legged_design.analysis.run_set.record_provenance`: commit, configuration) for the evaluation stages'
run sets.
"""

from __future__ import annotations

from typing import Any

from omegaconf import DictConfig

from legged_design.analysis.run_set import record_provenance, source_state
from legged_design.paths import RunPaths
from legged_design.run_pool import Job, run_jobs
from legged_design.stages.common import stage_main
from legged_design.training import run_training
from legged_design.workflows.recipes import variant_config


def train_run(cfg: DictConfig, name: str) -> dict[str, Any]:
    """One retraining run (a pool job: :mod:`legged_design.run_pool`)."""
    print(f"[retrain] {name}")
    return run_training(cfg, stage=name)


def run_retraining(cfg: DictConfig) -> dict[str, Any]:
    """Every retraining run of ``retrain.seeds`` x ``retrain.variants``, ``pool.workers`` at a time; their
    summaries by run name."""
    source = source_state()  # the code this job started with
    paths = RunPaths.of(cfg)
    runs = {RunPaths.retrain_name(v, int(s)): (v, int(s)) for s in cfg.retrain.seeds for v in cfg.retrain.variants}
    jobs = [Job(name, train_run, variant_config(cfg, v, s), paths.stage_dir(name), int(cfg.retrain.max_iterations))
            for name, (v, s) in runs.items()]

    def recorded(job: Job, _: Any) -> None:  # each run as it finishes, with the code this job started with
        record_provenance(cfg, *runs[job.name], job.log_dir, source)

    return run_jobs(jobs, int(cfg.pool.workers), int(cfg.pool.threads), "retrain", on_done=recorded)


@stage_main
def main(cfg: DictConfig) -> None:
    """Retrain with the designed springs and the no-spring variants: ``python -m legged_design.stages.retrain``."""
    run_retraining(cfg)


if __name__ == "__main__":
    main()
