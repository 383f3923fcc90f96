"""Stage ``payload``: payload capacity of every retrained policy, PEA against each no-spring variant.

The capacity definition, the per-policy sweep and the summary over seeds are in
:mod:`legged_design.analysis.payload`; this stage sweeps every run of ``retrain.variants`` × ``retrain.seeds``
with ``payload`` (each sweep kept beside its policy) and writes ``<run_dir>/eval/payload.json`` and
``payload.png``. The headline no-spring variant is the one chosen on the retraining runs' selection episodes
(:func:`legged_design.stages.common.headline_of`).
"""

from __future__ import annotations

from typing import Any

from omegaconf import DictConfig

from legged_design.analysis.payload import (
    payload_result,
    plot_payload,
    policy_payload,
    summary_lines,
)
from legged_design.config.schema import evaluation_protocol
from legged_design.paths import RunPaths
from legged_design.stages.common import headline_of, stage_main, write_json


def evaluate_payload(cfg: DictConfig) -> dict[str, Any]:
    """Sweep every retrained policy, summarise over seeds, write the JSON and the figure."""
    paths = RunPaths.of(cfg)
    pc = evaluation_protocol(cfg, "payload")
    runs: dict[str, dict[str, Any]] = {}
    for name, d in paths.retrain_runs(cfg.retrain):
        print(f"[payload] {d}")
        runs[name] = policy_payload(d, pc, int(cfg.train.torch_threads))
    result = payload_result(pc, runs, list(cfg.retrain.variants), list(cfg.retrain.seeds),
                            float(cfg.retrain.design_mass), headline_of(cfg), cfg.stats)
    result["figure"] = str(plot_payload(runs, list(pc.commands), float(pc.max_fall_rate), paths.eval / "payload.png"))
    write_json(paths.eval / "payload.json", result)
    for line in summary_lines(result):
        print(line)
    return result


@stage_main
def main(cfg: DictConfig) -> None:
    """Payload capacity, PEA vs baseline: ``python -m legged_design.stages.payload``."""
    evaluate_payload(cfg)


if __name__ == "__main__":
    main()
