"""Stage ``velocity``: the maximum forward velocity of each retrained policy, PEA against each no-spring variant.

The protocol, the definition of the maximum and the table over seeds are in
:mod:`legged_design.analysis.velocity`; this stage sweeps every run of ``retrain.variants`` × ``retrain.seeds``
with ``velocity`` (each sweep kept beside its policy) and writes ``<run_dir>/eval/velocity.json`` and
``<run_dir>/eval/velocity.png``. The headline no-spring variant is the one chosen on the retraining runs'
selection episodes (:func:`legged_design.stages.common.headline_of`).
"""

from __future__ import annotations

from typing import Any

from omegaconf import DictConfig

from legged_design.analysis.velocity import (
    plot_velocity_curves,
    summary_lines,
    velocity_result,
    velocity_sweep,
)
from legged_design.config.schema import evaluation_protocol
from legged_design.paths import RunPaths
from legged_design.stages.common import headline_of, stage_main, write_json


def evaluate_velocity(cfg: DictConfig) -> dict[str, Any]:
    """Sweep every retrained policy, tabulate PEA against baseline, write the JSON and the figure."""
    paths = RunPaths.of(cfg)
    vc = evaluation_protocol(cfg, "velocity")
    runs: dict[str, dict[str, Any]] = {}
    for name, d in paths.retrain_runs(cfg.retrain):
        print(f"[velocity] {d}")
        runs[name] = velocity_sweep(d, vc, int(cfg.train.torch_threads))
    result = velocity_result(vc, runs, list(cfg.retrain.variants), list(cfg.retrain.seeds), headline_of(cfg),
                             cfg.stats)
    result["figure"] = str(plot_velocity_curves(runs, paths.eval / "velocity.png", float(vc.max_fall_rate)))
    write_json(paths.eval / "velocity.json", result)
    for line in summary_lines(result, list(cfg.retrain.variants)):
        print(line)
    return result


@stage_main
def main(cfg: DictConfig) -> None:
    """Maximum forward velocity, PEA vs baseline: ``python -m legged_design.stages.velocity``."""
    evaluate_velocity(cfg)


if __name__ == "__main__":
    main()
