"""The run-directory layout in one place: every stage reads and writes ``runs/<name>/`` through :class:`RunPaths`.

::

    runs/<name>/
      pipeline.json                    stages finished, with wall times
      train/                           the trained policy (checkpoints, TensorBoard, config.yaml, summary.json)
      rollouts/mass_<m>.npz + .json    roll-outs and their provenance sidecars
      rollouts/policy_mass_<m>/        the policy fine-tuned at one added mass (when the roll-outs fine-tune)
      design/mass_<m>[_seed<s>][_closed_loop]/   one BO run: history.jsonl, theta.json, cost maps
      design/table1.{csv,md}           the Table I equivalent
      retrain/<variant>_s<seed>/       retraining runs (pea, baseline, baseline_levels), each laid out like train/
      eval/                            velocity.json, cot.json, closed_loop.json and their figures
      report/                          index.html, report.md, figures

Masses appear in names as ``3`` for 3.0 kg and ``1.5`` for 1.5 kg (:func:`mass_tag`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from legged_design.errors import InputError


class RunPathError(InputError, ValueError):
    """A name or number cannot become part of a run-directory path."""


def mass_tag(mass: float) -> str:
    """``mass_<m>``: 3.0 -> ``mass_3``, 1.5 -> ``mass_1.5``; negative or non-finite masses are refused."""
    try:
        m = float(mass)
    except (TypeError, ValueError):
        raise RunPathError(f"added mass {mass!r} is not a number of kg") from None
    if not math.isfinite(m) or m < 0.0:
        raise RunPathError(f"added mass {mass!r} must be a finite number >= 0 kg")
    return f"mass_{int(m)}" if m == int(m) else f"mass_{m:.6g}"


def rollout_filename(mass: float) -> str:
    """File name of a roll-out for an added base mass: 3.0 -> ``mass_3.npz``, 1.5 -> ``mass_1.5.npz``."""
    return f"{mass_tag(mass)}.npz"


@dataclass(frozen=True)
class RunPaths:
    """Paths inside one run directory (nothing is created until a stage writes)."""

    root: Path

    @classmethod
    def of(cls, cfg_or_root: Any) -> RunPaths:
        """From a configuration (its ``run_dir``) or a path."""
        root = getattr(cfg_or_root, "run_dir", cfg_or_root)
        return cls(Path(str(root)))

    # -------------------------------------------------------------------------------------------- pipeline
    @property
    def pipeline_state(self) -> Path:
        return self.root / "pipeline.json"

    # -------------------------------------------------------------------------------------------- training
    def stage_dir(self, stage: str) -> Path:
        """A training directory by its stage name relative to the run (``train``, ``retrain/pea_s0``, ...)."""
        return self.root / stage

    @property
    def train(self) -> Path:
        return self.root / "train"

    #: Stage name (and directory) of the design-conditioned policy.
    CONDITIONED = "conditioned"

    @property
    def conditioned(self) -> Path:
        """``conditioned/``: the design-conditioned policy (``stages/train_conditioned.py``)."""
        return self.root / self.CONDITIONED

    # -------------------------------------------------------------------------------------------- roll-outs
    @property
    def rollouts(self) -> Path:
        return self.root / "rollouts"

    def rollout(self, mass: float) -> Path:
        """``rollouts/mass_<m>.npz``."""
        return self.rollouts / rollout_filename(mass)

    def mass_policy(self, mass: float) -> Path:
        """``rollouts/policy_mass_<m>/``: the policy fine-tuned at one added mass."""
        return self.rollouts / f"policy_{mass_tag(mass)}"

    def recorded_policy(self, mass: float) -> Path:
        """The training directory of the policy recorded at ``mass``: its per-mass policy when the roll-outs
        fine-tuned one, else ``train/``."""
        d = self.mass_policy(mass)
        return d if (d / "summary.json").is_file() else self.train

    # -------------------------------------------------------------------------------------------- design
    @property
    def design(self) -> Path:
        return self.root / "design"

    def design_run(self, mass: float, seed: int = 0, closed_loop: bool = False, policy: str = "recorded") -> Path:
        """``design/mass_<m>[_seed<s>][_closed_loop[_conditioned]]/``: one BO run (seed 0 has no suffix; a
        closed-loop run on the design-conditioned policy ends in ``_conditioned``)."""
        name = mass_tag(mass) + ("" if int(seed) == 0 else f"_seed{int(seed)}")
        if closed_loop:
            name += "_closed_loop" + ("" if policy == "recorded" else f"_{policy}")
        return self.design / name

    def theta(self, mass: float, seed: int = 0, closed_loop: bool = False, policy: str = "recorded") -> Path:
        """The design file of one BO run."""
        return self.design_run(mass, seed, closed_loop, policy) / "theta.json"

    def table1_stem(self, seed: int = 0) -> str:
        return "table1" if int(seed) == 0 else f"table1_seed{int(seed)}"

    # -------------------------------------------------------------------------------------------- retraining
    @staticmethod
    def retrain_name(variant: str, seed: int) -> str:
        """Stage name of one retraining run, ``retrain/<variant>_s<seed>``."""
        return f"retrain/{variant}_s{int(seed)}"

    def retrain(self, variant: str, seed: int) -> Path:
        return self.root / self.retrain_name(variant, seed)

    def retrain_runs(self, retrain_cfg: Any) -> list[tuple[str, Path]]:
        """``(<variant>_s<seed>, directory)`` of every retraining run of ``retrain.variants`` (any of ``pea``,
        ``baseline``, ``baseline_levels``) x ``retrain.seeds``, the runs the evaluation stages compare."""
        return [(f"{v}_s{int(s)}", self.retrain(v, int(s))) for v in retrain_cfg.variants for s in retrain_cfg.seeds]

    # -------------------------------------------------------------------------------------------- co-design
    @property
    def codesign_loop(self) -> Path:
        """``codesign_loop/``: the rounds of the co-design loop (``stages/codesign_loop.py``)."""
        return self.root / "codesign_loop"

    # -------------------------------------------------------------------------------------------- evaluation
    @property
    def eval(self) -> Path:
        return self.root / "eval"

    @property
    def report(self) -> Path:
        return self.root / "report"


def retrain_theta_file(cfg: Any) -> Path:
    """The design file that retraining and the closed-loop checks use: ``retrain.theta_file`` when set, else the
    replay design at ``retrain.design_mass``."""
    if cfg.retrain.theta_file:
        return Path(str(cfg.retrain.theta_file))
    return RunPaths.of(cfg).theta(float(cfg.retrain.design_mass))
