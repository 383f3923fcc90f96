"""Stage ``cot``: cost of transport over forward velocities and added masses, PEA against each no-spring variant.

The metrics, the per-policy sweep, the aggregation over seeds (:func:`~legged_design.analysis.cot.seed_cell`) and
the turning points are in :mod:`legged_design.analysis.cot`; this stage sweeps every run of ``retrain.variants`` ×
``retrain.seeds`` with ``cot`` (each sweep kept beside its policy in ``cot_sweep.json``, so a rerun with more
seeds sweeps only the new ones) and writes ``<run_dir>/eval/cot.json`` and ``cot.png`` (Fig. 7–8 style). The
headline no-spring variant is the one chosen on the retraining runs' selection episodes
(:func:`legged_design.stages.common.headline_of`).
"""

from __future__ import annotations

from typing import Any

from omegaconf import DictConfig

from legged_design.analysis.cot import cot_result, cot_sweep, plot_cot, summary_lines
from legged_design.config.schema import evaluation_protocol
from legged_design.paths import RunPaths
from legged_design.stages.common import headline_of, stage_main, write_json


def evaluate_cot(cfg: DictConfig) -> dict[str, Any]:
    """Sweep every retrained policy, aggregate over seeds, write the JSON and the figure."""
    paths = RunPaths.of(cfg)
    cc = evaluation_protocol(cfg, "cot")
    runs: dict[str, dict[str, Any]] = {}
    for name, d in paths.retrain_runs(cfg.retrain):
        print(f"[cot] {d}")
        runs[name] = cot_sweep(d, cc, int(cfg.train.torch_threads))
    result = cot_result(cc, runs, list(cfg.retrain.variants), headline_of(cfg))
    result["figure"] = str(plot_cot(result["summary"], paths.eval / "cot.png", float(cc.max_fall_rate)))
    write_json(paths.eval / "cot.json", result)
    for line in summary_lines(result):
        print(line)
    return result


@stage_main
def main(cfg: DictConfig) -> None:
    """Cost of transport over velocities and masses: ``python -m legged_design.stages.cot``."""
    evaluate_cot(cfg)


if __name__ == "__main__":
    main()
