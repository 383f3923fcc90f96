"""Stage ``budget`` (``make budget``): payload capacity and maximum forward velocity of every kept checkpoint of
the retraining runs, against training iterations, PEA against each no-spring variant at every budget.

The measurement, the table and the figure are in :mod:`legged_design.analysis.budget_curves`; this stage measures
every run of the run set (:mod:`legged_design.analysis.run_set`: by default ``retrain.variants`` ×
``retrain.seeds`` of ``run_dir``; with ``run_set.dirs``, every retraining run of those run directories, by design
mass) at the checkpoints of ``budget.every`` with the ``payload`` and ``velocity`` protocols (each measurement
kept beside its run in ``budget/``) and writes ``<run_dir>/eval/budget.json`` and ``budget.png`` (per design mass in
``by_design_mass/mass_<m>/eval/`` when the set spans several). The headline no-spring variant is the one chosen on
the retraining runs' selection episodes (:meth:`~legged_design.analysis.run_set.RunGroup.headline`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from omegaconf import DictConfig

from legged_design.analysis.budget_curves import budget_table, gap_sentence, plot_budget_curves, run_budget_curve
from legged_design.analysis.run_set import RunGroup, gather_run_set
from legged_design.config.schema import evaluation_protocol
from legged_design.stages.common import stage_main


def evaluate_budget(cfg: DictConfig) -> dict[str, Any]:
    """Measure every run's kept checkpoints, tabulate them per budget and design mass, write the JSON and the
    figure; the result (``{"by_design_mass": ...}`` for a set of several design masses)."""
    run_set = gather_run_set(cfg)
    threads, every = int(cfg.train.torch_threads), int(cfg.budget.every)

    def evaluate(group: RunGroup, out: Path) -> tuple[dict[str, Any], list[str]]:
        at = group.config(cfg)  # the protocols at the group's design mass
        pc, vc = evaluation_protocol(at, "payload"), evaluation_protocol(at, "velocity")
        if not cfg.budget.velocity_envelope_off:
            vc.envelope_off_masses = []
        curves = {name: run_budget_curve(d, every, pc, vc, threads) for name, d in group.runs.items()}
        head = group.headline()
        table = budget_table(curves, list(group.variants), list(group.seeds), head["variant"] if head else None,
                             cfg.stats)
        sentences = [s for m in ("capacity_kg", *(f"max_velocity@{x}" for x in table["velocity_masses"]))
                     if (s := gap_sentence(table, m))]
        result = {"every": every, "design_mass": group.design_mass,
                  "robots_per_cell": {"payload": int(pc.num_envs), "velocity": int(vc.num_envs)},
                  "seeds": list(group.seeds), "variants": list(group.variants), **table, "headline_choice": head,
                  "statements": sentences, "runs": curves,
                  "figure": str(plot_budget_curves(curves, table, out / "budget.png"))}
        return result, [f"[budget] {line}" for line in sentences]

    return run_set.evaluate("budget", evaluate)


@stage_main
def main(cfg: DictConfig) -> None:
    """Capacity and maximum velocity against training iterations: ``python -m legged_design.stages.budget``."""
    evaluate_budget(cfg)


if __name__ == "__main__":
    main()
