"""Stage ``train_conditioned`` (``make train-conditioned``): one policy over the whole spring design box.

The training stage's recipe with control type S on the same motor law, every robot drawing its own symmetric
spring design at each reset (``env.design_rand``, :mod:`legged_design.envs.design_sampling`) and seeing it in
its observation (term ``spring`` in the actor's input: the design is known hardware, like the gait clock). A
closed-loop BO can then ask this one policy how any design of the box performs
(``design.closed_loop.policy=conditioned``), without a fine-tune per candidate. Writes
``<run_dir>/conditioned/`` (resumable like ``train``).
"""

from __future__ import annotations

from typing import Any

from omegaconf import DictConfig, OmegaConf, open_dict

from legged_design.analysis.closed_loop import spring_config
from legged_design.config.schema import ObsTermConfig
from legged_design.paths import RunPaths
from legged_design.stages.common import stage_main
from legged_design.stages.retrain import payload_recipe
from legged_design.stages.train import run_training

#: The actor's design term (physical K [N·m/rad] and q0 [rad] per joint, both of order one).
DESIGN_TERM = ObsTermConfig(scale=1.0, noise=0.0)


def conditioned_config(cfg: DictConfig) -> DictConfig:
    """The training configuration of the design-conditioned policy.

    With ``codesign.conditioned_fine_tune`` it starts from the trained policy (its input layer widened by the
    design term at zero weight: :func:`legged_design.rl.load_initial_weights`) and carries the retraining's
    payload recipe (:func:`legged_design.stages.retrain.payload_recipe`): added mass up to
    ``retrain.design_mass``, on per-robot levels spread from the start or, with ``retrain.mass_curriculum=false``,
    drawn uniformly for every episode.
    """
    c = spring_config(cfg, "a design-conditioned policy")  # no spring file: the design comes from the draws
    cd = cfg.codesign
    with open_dict(c):
        c.env.design_rand.enabled = True
        obs = c.env.observations
        if "spring" not in obs.policy:
            obs.policy["spring"] = OmegaConf.structured(DESIGN_TERM)
        if "spring" in obs.critic_extra:  # the critic sees the actor's terms already
            del obs.critic_extra["spring"]
        if int(cd.conditioned_iterations) > 0:
            c.train.max_iterations = int(cd.conditioned_iterations)
    if cd.conditioned_fine_tune:
        payload_recipe(c, cfg, True, "codesign.conditioned_fine_tune")
    return c


def run_conditioned_training(cfg: DictConfig) -> dict[str, Any]:
    return run_training(conditioned_config(cfg), stage=RunPaths.CONDITIONED)


@stage_main
def main(cfg: DictConfig) -> None:
    """Train the design-conditioned policy: ``python -m legged_design.stages.train_conditioned``."""
    run_conditioned_training(cfg)


if __name__ == "__main__":
    main()
