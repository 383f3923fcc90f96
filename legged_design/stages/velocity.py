"""Stage ``velocity``: the maximum forward velocity of each retrained policy, PEA against each no-spring variant.

The protocol, the definition of the maximum and the table over seeds are in
:mod:`legged_design.analysis.velocity`; this stage sweeps every run of the run set
(:mod:`legged_design.analysis.run_set`: by default ``retrain.variants`` × ``retrain.seeds`` of ``run_dir``; with
``run_set.dirs``, every retraining run of those run directories, by design mass) with ``velocity`` (each sweep
kept beside its policy) and writes ``<run_dir>/eval/velocity.json`` and ``<run_dir>/eval/velocity.png`` (per
design mass in ``by_design_mass/mass_<m>/eval/`` when the set spans several). The headline no-spring variant is
the one chosen on the retraining runs' selection episodes
(:meth:`~legged_design.analysis.run_set.RunGroup.headline`). The policy the retraining fine-tuned from, when every
run shares one, is swept too as the ``base`` reference row
(:meth:`~legged_design.analysis.run_set.RunGroup.base_policy_dir`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from omegaconf import DictConfig

from legged_design.analysis.run_set import RunGroup, gather_run_set
from legged_design.analysis.velocity import (
    plot_velocity_curves,
    summary_lines,
    velocity_result,
    velocity_sweep,
)
from legged_design.config.schema import evaluation_protocol
from legged_design.stages.common import stage_main


def evaluate_velocity(cfg: DictConfig) -> dict[str, Any]:
    """Sweep every retrained policy of the run set, tabulate PEA against baseline per design mass, write the JSON
    and the figure; the result (``{"by_design_mass": ...}`` for a set of several design masses)."""
    run_set = gather_run_set(cfg)
    threads = int(cfg.train.torch_threads)

    def evaluate(group: RunGroup, out: Path) -> tuple[dict[str, Any], list[str]]:
        vc = evaluation_protocol(group.config(cfg), "velocity")  # at the group's design mass
        runs = group.sweep("velocity", lambda d: velocity_sweep(d, vc, threads))
        base = group.base_policy_dir()  # the unretrained policy, the reference row
        reference = {"base": velocity_sweep(base, vc, threads)} if base else None
        result = velocity_result(vc, runs, list(group.variants), list(group.seeds), group.headline(), cfg.stats,
                                 reference)
        result["figure"] = str(plot_velocity_curves(runs, out / "velocity.png", float(vc.max_fall_rate)))
        return result, summary_lines(result, list(group.variants))

    return run_set.evaluate("velocity", evaluate)


@stage_main
def main(cfg: DictConfig) -> None:
    """Maximum forward velocity, PEA vs baseline: ``python -m legged_design.stages.velocity``."""
    evaluate_velocity(cfg)


if __name__ == "__main__":
    main()
