"""Stage ``payload``: payload capacity of every retrained policy, PEA against each no-spring variant.

The capacity definition, the per-policy sweep and the summary over seeds are in
:mod:`legged_design.analysis.payload`; this stage sweeps every run of the run set
(:mod:`legged_design.analysis.run_set`: by default ``retrain.variants`` × ``retrain.seeds`` of ``run_dir``; with
``run_set.dirs``, every retraining run of those run directories, by design mass) with ``payload`` (each sweep kept
beside its policy) and writes ``<run_dir>/eval/payload.json`` and ``payload.png`` (per design mass in
``by_design_mass/mass_<m>/eval/`` when the set spans several). The headline no-spring variant is the one chosen
on the retraining runs' selection episodes (:meth:`~legged_design.analysis.run_set.RunGroup.headline`). The
policy the retraining fine-tuned from, when every run shares one, is swept too as the ``base`` reference row
(:meth:`~legged_design.analysis.run_set.RunGroup.base_policy_dir`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from omegaconf import DictConfig

from legged_design.analysis.payload import (
    payload_result,
    plot_payload,
    policy_payload,
    summary_lines,
)
from legged_design.analysis.run_set import RunGroup, gather_run_set
from legged_design.config.schema import evaluation_protocol
from legged_design.stages.common import stage_main


def evaluate_payload(cfg: DictConfig) -> dict[str, Any]:
    """Sweep every retrained policy of the run set, summarise over seeds per design mass, write the JSON and the
    figure; the result (``{"by_design_mass": ...}`` for a set of several design masses)."""
    run_set = gather_run_set(cfg)
    threads = int(cfg.train.torch_threads)

    def evaluate(group: RunGroup, out: Path) -> tuple[dict[str, Any], list[str]]:
        pc = evaluation_protocol(group.config(cfg), "payload")  # at the group's design mass
        runs = group.sweep("payload", lambda d: policy_payload(d, pc, threads))
        base = group.base_policy_dir()  # the unretrained policy, the reference row
        reference = {"base": policy_payload(base, pc, threads)} if base else None
        result = payload_result(pc, runs, list(group.variants), list(group.seeds), group.design_mass,
                                group.headline(), cfg.stats, reference)
        result["figure"] = str(plot_payload(runs, list(pc.commands), float(pc.max_fall_rate), out / "payload.png"))
        return result, summary_lines(result)

    return run_set.evaluate("payload", evaluate)


@stage_main
def main(cfg: DictConfig) -> None:
    """Payload capacity, PEA vs baseline: ``python -m legged_design.stages.payload``."""
    evaluate_payload(cfg)


if __name__ == "__main__":
    main()
