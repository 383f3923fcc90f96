"""Stage ``budget`` (``make budget``): payload capacity and maximum forward velocity of every kept checkpoint of
the retraining runs, against training iterations, PEA against each no-spring variant at every budget.

The measurement, the table and the figure are in :mod:`legged_design.analysis.budget_curves`; this stage measures
every run of ``retrain.variants`` x ``retrain.seeds`` at the checkpoints of ``budget.every`` with the ``payload``
and ``velocity`` protocols (each kept beside its run in ``budget/``) and writes ``<run_dir>/eval/budget.json`` and
``<run_dir>/eval/budget.png``. The headline no-spring variant is the one chosen on the retraining runs' selection
episodes (:func:`legged_design.stages.common.headline_of`).
"""

from __future__ import annotations

from typing import Any

from omegaconf import DictConfig

from legged_design.analysis.budget_curves import budget_table, gap_sentence, plot_budget_curves, run_budget_curve
from legged_design.config.schema import evaluation_protocol
from legged_design.paths import RunPaths
from legged_design.stages.common import headline_of, stage_main, write_json


def evaluate_budget(cfg: DictConfig) -> dict[str, Any]:
    """Measure every run's kept checkpoints, tabulate them per budget, write the JSON and the figure."""
    paths = RunPaths.of(cfg)
    pc = evaluation_protocol(cfg, "payload")
    vc = evaluation_protocol(cfg, "velocity")
    if not cfg.budget.velocity_envelope_off:
        vc.envelope_off_masses = []
    curves = {name: run_budget_curve(d, int(cfg.budget.every), pc, vc, int(cfg.train.torch_threads))
              for name, d in paths.retrain_runs(cfg.retrain)}
    head = headline_of(cfg)
    table = budget_table(curves, list(cfg.retrain.variants), list(cfg.retrain.seeds),
                         head["variant"] if head else None, cfg.stats)
    sentences = [s for m in ("capacity_kg", *(f"max_velocity@{x}" for x in table["velocity_masses"]))
                 if (s := gap_sentence(table, m))]
    result = {"every": int(cfg.budget.every), "robots_per_cell": {"payload": int(pc.num_envs),
                                                                  "velocity": int(vc.num_envs)},
              "seeds": list(cfg.retrain.seeds), "variants": list(cfg.retrain.variants), **table,
              "headline_choice": head, "statements": sentences, "runs": curves,
              "figure": str(plot_budget_curves(curves, table, paths.eval / "budget.png"))}
    write_json(paths.eval / "budget.json", result)
    for line in sentences:
        print(f"[budget] {line}")
    return result


@stage_main
def main(cfg: DictConfig) -> None:
    """Capacity and maximum velocity against training iterations: ``python -m legged_design.stages.budget``."""
    evaluate_budget(cfg)


if __name__ == "__main__":
    main()
