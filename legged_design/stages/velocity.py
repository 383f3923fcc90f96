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

from typing import Any

from omegaconf import DictConfig

from legged_design.analysis.run_set import gather_run_set
from legged_design.analysis.velocity import (
    plot_velocity_curves,
    summary_lines,
    velocity_result,
    velocity_sweep,
)
from legged_design.config.schema import evaluation_protocol
from legged_design.stages.common import stage_main, write_json


def evaluate_velocity(cfg: DictConfig) -> dict[str, Any]:
    """Sweep every retrained policy of the run set, tabulate PEA against baseline per design mass, write the JSON
    and the figure; the result (``{"by_design_mass": ...}`` for a set of several design masses)."""
    run_set = gather_run_set(cfg)
    results = {}
    for group in run_set.groups:
        vc = evaluation_protocol(group.config(cfg), "velocity")  # at the group's design mass
        runs: dict[str, dict[str, Any]] = {}
        for name, d in group.runs.items():
            print(f"[velocity] {d}")
            runs[name] = velocity_sweep(d, vc, int(cfg.train.torch_threads))
        base = group.base_policy_dir()  # the unretrained policy, the reference row
        reference = {"base": velocity_sweep(base, vc, int(cfg.train.torch_threads))} if base else None
        result = velocity_result(vc, runs, list(group.variants), list(group.seeds), group.headline(), cfg.stats,
                                 reference)
        result["run_set"] = run_set.record(group)
        out = run_set.eval_dir(group)
        result["figure"] = str(plot_velocity_curves(runs, out / "velocity.png", float(vc.max_fall_rate)))
        write_json(out / "velocity.json", result)
        for line in summary_lines(result, list(group.variants)):
            print(line if len(run_set.groups) == 1 else f"{line} [design mass {group.design_mass:g} kg]")
        results[group.design_mass] = result
    run_set.write_index()
    return run_set.result(results)


@stage_main
def main(cfg: DictConfig) -> None:
    """Maximum forward velocity, PEA vs baseline: ``python -m legged_design.stages.velocity``."""
    evaluate_velocity(cfg)


if __name__ == "__main__":
    main()
