"""Stage ``cot``: cost of transport over forward velocities and added masses, PEA against each no-spring variant.

The metrics, the per-policy sweep, the aggregation over seeds (:func:`~legged_design.analysis.cot.seed_cell`) and
the turning points are in :mod:`legged_design.analysis.cot`; this stage sweeps every run of the run set
(:mod:`legged_design.analysis.run_set`: by default ``retrain.variants`` × ``retrain.seeds`` of ``run_dir``; with
``run_set.dirs``, every retraining run of those run directories, by design mass) with ``cot`` (each sweep kept
beside its policy in ``cot_sweep.json``, so a rerun with more seeds sweeps only the new ones) and writes
``<run_dir>/eval/cot.json`` and ``cot.png`` (Fig. 7–8 style; per design mass in ``by_design_mass/mass_<m>/eval/``
when the set spans several). The headline no-spring variant is the one chosen on the retraining runs' selection
episodes (:meth:`~legged_design.analysis.run_set.RunGroup.headline`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from omegaconf import DictConfig

from legged_design.analysis.cot import cot_result, cot_sweep, plot_cot, summary_lines
from legged_design.analysis.run_set import RunGroup, gather_run_set
from legged_design.config.schema import evaluation_protocol
from legged_design.stages.common import stage_main


def evaluate_cot(cfg: DictConfig) -> dict[str, Any]:
    """Sweep every retrained policy of the run set, aggregate over seeds per design mass, write the JSON and the
    figure; the result (``{"by_design_mass": ...}`` for a set of several design masses)."""
    run_set = gather_run_set(cfg)
    threads = int(cfg.train.torch_threads)

    def evaluate(group: RunGroup, out: Path) -> tuple[dict[str, Any], list[str]]:
        cc = evaluation_protocol(group.config(cfg), "cot")  # at the group's design mass
        runs = group.sweep("cot", lambda d: cot_sweep(d, cc, threads))
        result = cot_result(cc, runs, list(group.variants), group.headline())
        result["figure"] = str(plot_cot(result["summary"], out / "cot.png", float(cc.max_fall_rate)))
        return result, summary_lines(result)

    return run_set.evaluate("cot", evaluate)


@stage_main
def main(cfg: DictConfig) -> None:
    """Cost of transport over velocities and masses: ``python -m legged_design.stages.cot``."""
    evaluate_cot(cfg)


if __name__ == "__main__":
    main()
