"""Stage ``retrain``: train with the optimal springs (control type S) and, as the fair baseline, the same recipe
without springs.

For each seed of ``retrain.seeds`` and each variant of ``retrain.variants``:

- ``pea``: control type S — the motor runs the training stage's law (T as in the paper, or P) and the design's
  spring τ_spring = −K (q − q0) acts on the measured joint angle; the motor limit applies to the motor alone;
- ``baseline``: the same law, no spring.

Both use the same seeds and budget, added base mass randomised up to ``retrain.design_mass`` or the trained range's
top, whichever is heavier (with its curriculum; per-robot levels start spread over the whole range when fine-tuning),
and the command curriculum pushing the forward range up to ``retrain.max_lin_vel_x``. Runs go to
``<run_dir>/retrain/<variant>_s<seed>/`` (each resumable like ``train``).
"""

from __future__ import annotations

import copy
from typing import Any

from omegaconf import DictConfig, open_dict

from legged_design.control import spring_motor_law
from legged_design.envs.springs import spring_from_theta_file
from legged_design.errors import ConfigError
from legged_design.paths import RunPaths, retrain_theta_file
from legged_design.rl import CheckpointError, last_checkpoint, resolve_checkpoint
from legged_design.robots.description import load_robot
from legged_design.stages.common import stage_main
from legged_design.stages.train import run_training


def variant_config(cfg: DictConfig, variant: str, seed: int) -> DictConfig:
    """The training configuration of one retraining run."""
    if variant not in ("pea", "baseline"):
        raise ConfigError(f"retrain.variants entry {variant!r} must be 'pea' or 'baseline'")
    base_law = spring_motor_law(cfg.control, "retraining")
    c = copy.deepcopy(cfg)
    r = cfg.retrain
    with open_dict(c):
        c.seed = int(seed)
        c.control.type = "S" if variant == "pea" else base_law
        c.control.spring_base = base_law
        if variant == "pea":
            path = retrain_theta_file(cfg)
            spring_from_theta_file(path, load_robot(cfg.robot.name))  # fail early, naming the file
            c.control.spring.theta_file = str(path.resolve())  # the saved config works from any directory
        c.env.commands.curriculum = True
        c.env.commands.max_lin_vel_x = float(r.max_lin_vel_x)
        c.train.max_iterations = int(r.max_iterations)
    payload_recipe(c, cfg, bool(r.fine_tune), "retrain.fine_tune")
    return c


def payload_recipe(c: DictConfig, cfg: DictConfig, fine_tune: bool, switch: str) -> None:
    """Added base mass up to ``retrain.design_mass`` (or the trained range's top, if heavier) with its
    curriculum, in place on the training configuration ``c``; with ``fine_tune``, start from the trained policy
    (``train/``) with the per-robot levels spread over the whole range. ``switch`` names the option for errors."""
    r = cfg.retrain
    with open_dict(c):
        dr = c.env.domain_rand
        # up to the design mass at least, and as far as the trained policy's own range (payload beyond it)
        top = max(float(r.design_mass), float(dr.added_mass_range[1]))
        dr.added_mass_range = [0.0, top]
        dr.added_mass_curriculum = top > 0 and bool(r.mass_curriculum)
        if dr.added_mass_curriculum and dr.added_mass_curriculum_mode == "per_robot":
            dr.added_mass_below_fraction = float(r.mass_below_fraction)
            dr.added_mass_above_fraction = float(r.mass_above_fraction)
            if fine_tune:
                # a policy that already walks sorts its robots over the levels within an episode or two
                dr.added_mass_init_max = top
        if fine_tune:
            train_dir = RunPaths.of(cfg).train
            if last_checkpoint(train_dir) is None:
                raise CheckpointError(f"{switch}=true needs a trained policy in {train_dir}; run make train "
                                      f"first, or set {switch}=false")
            c.train.init_checkpoint = str(resolve_checkpoint("", train_dir, "train").resolve())


def run_retraining(cfg: DictConfig) -> dict[str, Any]:
    summaries = {}
    for seed in cfg.retrain.seeds:
        for variant in cfg.retrain.variants:
            name = RunPaths.retrain_name(variant, int(seed))
            print(f"[retrain] {name}")
            summaries[name] = run_training(variant_config(cfg, variant, int(seed)), stage=name)
    return summaries


@stage_main
def main(cfg: DictConfig) -> None:
    """Retrain with the designed springs and the no-spring baseline: ``python -m legged_design.stages.retrain``."""
    run_retraining(cfg)


if __name__ == "__main__":
    main()
