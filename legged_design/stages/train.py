"""Stage ``train``: PPO (rsl_rl) on the batched MuJoCo env (:func:`legged_design.training.run_training`).

Writes ``<run_dir>/train/``: ``model_<it>.pt`` checkpoints, TensorBoard events, ``config.yaml`` (resolved),
``progress.jsonl`` (one line per iteration), ``curriculum.json`` and ``summary.json``. Re-running in the same run
directory resumes from the last checkpoint and finishes the remaining iterations; a resume whose training settings
differ from ``config.yaml`` is refused (:data:`legged_design.training.RESUME_MAY_DIFFER` lists what may change).
"""

from __future__ import annotations

from omegaconf import DictConfig

from legged_design.stages.common import stage_main
from legged_design.training import run_training


@stage_main
def main(cfg: DictConfig) -> None:
    """Train a locomotion policy: ``python -m legged_design.stages.train [overrides]``."""
    run_training(cfg, stage="train")


if __name__ == "__main__":
    main()
