"""Configuration schemas of training: the PPO runner, checkpoint selection, evaluation play, the retraining.

The defaults here are the project's method at the size of a 2-core CPU (``preset=quick``); ``preset=paper`` and
``preset=tiny`` change sizes only (robots, iterations, seeds, widths), never the method.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar

from omegaconf import MISSING

from legged_design.config.checks import (
    Check,
    Relation,
    _field,
    choice,
    count,
    fraction,
    nonneg,
    positive,
    relation,
)
from legged_design.config.commands import COMMAND_NAMES
from legged_design.config.evaluation import EpisodesConfig

#: Variants of the retraining: with the design's spring, and without it, drawing every payload uniformly
#: (``baseline``) or on per-robot payload levels (``baseline_levels``).
VARIANTS: tuple[str, ...] = ("pea", "baseline", "baseline_levels")
#: The variants without a spring: each is compared with ``pea``.
NO_SPRING_VARIANTS: tuple[str, ...] = ("baseline", "baseline_levels")
#: Torch devices the PPO runner may use (null: the simulation's).
TRAIN_DEVICES: tuple[str | None, ...] = (None, "cpu", "cuda", *(f"cuda:{i}" for i in range(8)))


def widths(default: list[int]) -> Any:
    """Hidden layer widths: a non-empty list of integers >= 1."""
    return _field(default, Check(lo=1, integer=True, min_length=1))


def seeds(default: list[int]) -> Any:
    """A non-empty list of seeds (integers >= 0)."""
    return _field(default, Check(lo=0, integer=True, min_length=1))


@dataclass
class AlgorithmConfig:
    class_name: str = "PPO"
    learning_rate: float = positive(1.0e-3)
    num_learning_epochs: int = count(5)
    num_mini_batches: int = count(4)
    clip_param: float = positive(0.2)
    gamma: float = fraction(0.99)
    lam: float = fraction(0.95)
    value_loss_coef: float = nonneg(1.0)
    entropy_coef: float = nonneg(0.01)
    max_grad_norm: float = positive(1.0)
    schedule: str = choice("adaptive", ("adaptive", "fixed"))
    desired_kl: float = positive(0.01)
    use_clipped_value_loss: bool = True
    symmetry_cfg: Any = None
    """rsl_rl's symmetry extension, e.g. {use_data_augmentation: true, data_augmentation_func:
    legged_design.envs.symmetry:mirror_augmentation}; null disables it."""


@dataclass
class ModelConfig:
    class_name: str = "MLPModel"
    hidden_dims: list[int] = widths([128, 128])
    activation: str = "elu"
    obs_normalization: bool = True
    distribution_cfg: Any = None


@dataclass
class TrainConfig:
    """rsl_rl OnPolicyRunner + PPO (rsl-rl-lib 6.x)."""

    max_iterations: int = count(450)
    num_steps_per_env: int = count(24)
    save_interval: int = count(50)
    init_at_random_ep_len: bool = True
    torch_threads: int = count(0, lo=0)
    """Threads for torch (0: all cores). The simulator waits while torch works, so they do not compete
    (docs/RESULTS.md, PPO threads)."""
    device: str | None = choice(None, TRAIN_DEVICES)
    """Torch device of the PPO runner (networks, rollout storage, updates); null: the simulation's device
    (``sim.device`` for ``sim.backend=warp``, ``cpu`` for mujoco_batch), so that the environment's tensors reach
    the runner without copies. Another device makes rsl_rl copy observations, rewards and actions every step."""
    algorithm: AlgorithmConfig = field(default_factory=AlgorithmConfig)
    actor: ModelConfig = field(
        default_factory=lambda: ModelConfig(
            distribution_cfg={"class_name": "GaussianDistribution", "init_std": 0.5, "std_type": "scalar"}
        )
    )
    critic: ModelConfig = field(default_factory=ModelConfig)
    resume: bool = True
    """Continue from the last checkpoint of the run directory when one exists."""
    init_checkpoint: str = ""
    """Start the weights from this checkpoint (fine-tuning), e.g. the baseline policy for retraining."""


@dataclass
class SelectionConfig(EpisodesConfig):
    """Which checkpoint of a finished training run later stages use (``legged_design.analysis.selection``)."""

    enabled: bool = True
    """Judge the last ``max_candidates`` checkpoints on held-out episodes and keep the latest that passes every
    command at every judged mass by the task definition (``task``); off: the newest checkpoint."""
    commands: list[str] = choice(MISSING, COMMAND_NAMES)
    """Commands judged (names of ``legged_design.config.commands.EVAL_COMMANDS``): the robot's
    (``conf/robot/<name>.yaml``), whose walking speed is its own."""
    added_mass: float = nonneg(0.0)
    """The light added base mass [kg] of the judgement, judged beside ``retrain.design_mass`` (both clipped to the
    top of the run's training range), unless the run trained at one fixed mass (then that one alone)."""
    settle_s: float = nonneg(1.0)
    max_candidates: int = count(4)
    """Trained checkpoints judged (the last ones); a fine-tune's initial weights are judged after them when
    they fit its network."""
    seed_offset: int = count(1000, lo=0)
    """The judging episodes use seed + this, so that no later evaluation meets the same ones."""


@dataclass
class PlayConfig(EpisodesConfig):
    stage: str = choice("train", ("train", "retrain"))
    """Which trained policy to evaluate: ``train`` or ``retrain``."""
    commands: list[list[float]] = _field([[0.3, 0.0, 0.0], [0.6, 0.0, 0.0], [0.0, 0.0, 0.5]],
                                         Check(row_length=3, min_length=1))
    """(vx, vy, yaw rate) commands evaluated one after the other."""
    added_mass: float = nonneg(0.0)
    video: bool = True
    video_seconds: float = positive(6.0)
    export: bool = True
    checkpoint: str = ""
    """Checkpoint to load; empty = the selected (or last) one of ``<run_dir>/<stage>/``."""


@dataclass
class RetrainConfig:
    design_mass: float = nonneg(MISSING)
    """The design mass [kg], the robot's (``conf/robot/<name>.yaml``): the spring of ``design/<mass>/theta.json`` is
    retrained with added mass up to this value, and the velocity, statics, payload and co-design stages judge the
    design there. The one key of it."""
    theta_file: str = ""
    """An explicit design file instead of ``design/<mass>/theta.json``."""
    base_run: str = ""
    """The run directory whose trained policy (``train/``) and designs (``design/``) the retraining starts from;
    empty: this run's own. Lets a retraining with another budget, or a sweep's jobs, live in run directories of
    their own beside the pipeline run that made the policy and the design."""
    variants: list[str] = choice(["pea", "baseline"], VARIANTS)
    """``pea`` (control type S with the design's spring), ``baseline`` (same recipe, no spring) and, selectable,
    ``baseline_levels`` (no spring, per-robot payload levels: each robot trains at the load it carries, whatever
    ``mass_curriculum`` says). The default leaves the third out for time; the comparisons take any set."""
    seeds: list[int] = seeds([0, 1, 2])
    max_iterations: int = count(200)
    max_lin_vel_x: float = positive(4.0)
    """Ceiling of the forward-velocity curriculum [m/s]."""
    fine_tune: bool = True
    """Start from the trained policy (``train/``), PEA and baseline alike, instead of from scratch."""
    mass_below_fraction: float = fraction(0.25)
    """With ``mass_curriculum`` on per-robot levels: share of the retraining episodes drawn below the robot's band
    (``env.domain_rand.added_mass_below_fraction``), so that policies pushed to heavy payloads keep the light
    ones (docs/RESULTS.md, payload training)."""
    mass_above_fraction: float = fraction(0.0)
    """With ``mass_curriculum`` on per-robot levels: share of the retraining episodes drawn above the robot's
    band, up to the range's top (``env.domain_rand.added_mass_above_fraction``)."""
    mass_curriculum: bool = False
    """``false``: every episode draws its mass uniformly from 0 to the top of the range (plain domain
    randomisation), so every payload is trained equally often from the first iteration; ``true``: grow it with
    the curriculum of ``env.domain_rand.added_mass_curriculum_mode`` (docs/RESULTS.md, payload capacity)."""

    RELATIONS: ClassVar[tuple[Relation, ...]] = (
        relation("mass_below_fraction mass_above_fraction", lambda a, b: a + b <= 1.0,
                 "mass_below_fraction + mass_above_fraction <= 1"),
    )


@dataclass
class PoolConfig:
    """Independent training runs side by side (:mod:`legged_design.run_pool`): the retraining's seeds × variants,
    and so ``make headline`` and ``make long``."""

    workers: int = count(1)
    """Runs trained at once, each in a process of its own; 1: one after the other in the stage's process."""
    threads: int = count(0, lo=0)
    """Torch and MuJoCo threads of each run (0: ``train.torch_threads`` and ``env.num_threads`` as they are). A
    run's numbers depend on its thread count, not on what runs beside it."""
