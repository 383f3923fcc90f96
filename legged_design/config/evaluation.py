"""Configuration schemas of the roll-outs and of every evaluation protocol: the task judged, velocity, COT,
payload, statics and the co-design comparison.

A protocol's sizes (robots, durations, grids) are per protocol; what decides whether a policy does a command is
one node, ``task`` (the bound on falls ``task.max_fall_rate`` and the thresholds of walking, turning and standing),
for every evaluation of a trained policy (selection, velocity, COT, payload and the co-design comparison through
them). The roll-out recording has its own bound (``rollout.max_fall_rate``): it refuses a recording, it does not
judge a policy.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from omegaconf import MISSING

from legged_design.config.checks import (
    Check,
    Relation,
    _field,
    choice,
    count,
    fraction,
    integer,
    mass_list,
    nonneg,
    number,
    positive,
    relation,
)
from legged_design.config.commands import COMMAND_NAMES

#: Methods of the co-design comparison (``stages/codesign.py``).
CODESIGN_METHODS: tuple[str, ...] = ("replay", "closed_loop", "codesign_loop")


@dataclass
class TaskConfig:
    """What it means for a policy to do a command, for every evaluation of a trained policy
    (``legged_design.analysis.task``): few enough falls, and the robots that stay up do what was asked. Speeds
    and yaw rates are the robots' means over the measured window (so a gait's sway averages out), then averaged
    over the robots."""

    max_fall_rate: float = fraction(0.05)
    """A command passes only where at most this share of the robots fall (selection, velocity, COT, payload)."""
    walk_speed_tolerance: float = fraction(0.5)
    """Walking at v > 0: the mean forward speed lies within this share of v (0.5: 50 %, 0.15–0.45 m/s at
    0.3 m/s)."""
    walk_min_speed: float = nonneg(0.1)
    """Walking: and the mean forward speed is at least this [m/s] (a slow command is not passed by creeping)."""
    walk_max_lateral_speed: float = nonneg(0.15)
    """Walking: the mean |lateral speed| is at most this [m/s]: half the slowest walking command judged
    (0.3 m/s), a fixed bound as a sideways drift does not scale with the command."""
    walk_max_yaw_rate: float = nonneg(0.3)
    """Walking: the mean |yaw rate| is at most this [rad/s], the slowest turn the policies train for (turning
    commands of 0.3–1 rad/s): a robot yawing faster turns instead of walking ahead."""
    turn_min_fraction: float = fraction(0.5)
    """Turning in place at ω: the mean yaw rate has the sign of ω and at least this share of |ω|."""
    stand_max_speed: float = nonneg(0.1)
    """Standing: the mean planar speed |(v_x, v_y)| is at most this [m/s]."""
    stand_max_yaw_rate: float = nonneg(0.2)
    """Standing: the mean |yaw rate| is at most this [rad/s]."""


@dataclass
class StatsConfig:
    """The intervals over seeds beside the Student-t ones (``legged_design.analysis.stats``), in the velocity,
    payload and COT comparisons."""

    bootstrap_resamples: int = count(10000)
    """Resamples of the seed pairs in the paired bootstrap."""
    bootstrap_seed: int = integer(0, lo=0)
    """Seed of the bootstrap's generator: the same draws, so the same interval, on every run."""


@dataclass
class EpisodesConfig:
    """How a protocol runs a policy: how many robots per judged cell, how long it settles, how long it is measured.
    Every evaluation protocol derives from it and states only the sizes in which it differs."""

    num_envs: int = count(50)
    """Robots per judged cell (a command, or a command at one mass)."""
    duration_s: float = positive(10.0)
    """Measured window [s]."""
    settle_s: float = nonneg(2.0)
    """Settling before the window [s]; a robot that falls while settling counts as fallen."""


@dataclass
class RolloutConfig(EpisodesConfig):
    settle_s: float = nonneg(1.0)
    masses: list[float] = mass_list([0.0, "${retrain.design_mass}"])  # type: ignore[list-item]
    """Added base masses [kg] recorded, each with its own fine-tuned policy (default: none and the design mass). A
    robot's conf sets the steps its policies can bridge (Bolt: +0.5 kg first, docs/RESULTS.md)."""
    command: list[float] = _field([0.5, 0.0, 0.0], Check(length=3))
    record_every_substep: bool = True
    """Record at the physics rate (exact energy integrals) instead of the policy rate."""
    torque_limit: float | None = number(None, lo=0.0, lo_open=True, nullable=True)
    """Motor limit while recording; None: the control's own limit, the one the policy was trained with. A
    relaxed limit (e.g. 10 N·m) records the torque the policy asks for, but moves the policy off its training
    distribution (docs/RESULTS.md, roll-out torque limit)."""
    checkpoint: str = ""
    fine_tune_iterations: int = count(100, lo=0)
    """N > 0: one policy per added mass, fine-tuned N iterations at that fixed mass, each from the next lighter
    mass's policy (``rollouts/policy_mass_<m>/``); 0: record the trained policy at every mass."""
    fine_tune_rounds: int = count(2)
    """With ``selection.enabled``: a per-mass fine-tune whose selection finds no checkpoint passing
    ``selection_commands`` (by the task definition, ``task``) trains on for another ``fine_tune_iterations``, up to this
    many rounds in all (the selection then judges every round's checkpoints). A heavier mass starts from a
    policy that falls there at first; its recovery within one round varies with the seed."""
    spring_continuation: bool = True
    """With ``fine_tune_iterations`` > 0: every mass after the lightest positive one is fine-tuned and recorded
    with the spring designed (replay BO, run first) for the next lighter mass, its ``tau`` then the joint torque,
    motor plus spring. For masses the motors alone cannot carry in the learned gait (``make statics``)."""
    max_fall_rate: float = fraction(0.05)
    """A roll-out whose robots fall more often than this is refused: springs designed on the torques of a falling
    robot fit the falls, not the gait."""
    force: bool = True
    """Record and keep a roll-out above ``max_fall_rate`` anyway (the sidecar and summary mark it ``forced``, and
    the report shows it); false refuses it."""
    selection_commands: list[str] = choice("${selection.commands}", COMMAND_NAMES)
    """With ``selection.enabled``: the commands a per-mass fine-tune is judged on (instead of
    ``selection.commands``). A roll-out policy is there to walk at its mass; standing in place is judged on the
    retrained policies."""


@dataclass
class VelocityConfig(EpisodesConfig):
    num_envs: int = count(20)
    """Robots per command."""
    v_min: float = number(0.0)
    v_max: float = number(4.0)
    """The retraining curriculum's ceiling; a maximum at the top command is flagged as censored."""
    v_step: float = positive(0.2)
    masses: list[float] = mass_list([0.0, "${retrain.design_mass}"])  # type: ignore[list-item]
    """Added base masses [kg] swept: none and the design mass."""
    envelope_off_masses: list[float] = mass_list([0.0], min_length=0)
    """Masses swept a second time with the motor's torque-speed envelope off (``control.motor_envelope``): the
    maximum velocity it costs. Empty: no second sweep."""

    RELATIONS: ClassVar[tuple[Relation, ...]] = (relation("v_min v_max", lambda a, b: a < b, "v_min < v_max"),)


@dataclass
class CotConfig(EpisodesConfig):
    velocities: list[float] = _field([0.25, 0.5, 0.75, 1.0], Check(lo=0.0, lo_open=True, min_length=1))
    masses: list[float] = mass_list([0.0, "${retrain.design_mass}"])  # type: ignore[list-item]
    """Added base masses [kg] (default: none and the design mass). A seed walks at a (velocity, mass) pair when it
    does the walking task there (``task``: at most ``task.max_fall_rate`` of its robots fall, the others walk at the
    commanded speed, straight); a variant has a COT there when at least half of its seeds walk (mean and CI over
    those): a COT of the few robots that stay up describes a gait the policy does not have."""


@dataclass
class PayloadConfig(EpisodesConfig):
    """Payload capacity of the retrained policies (``legged_design.analysis.payload``)."""

    num_envs: int = count(20)
    """Robots per (command, mass) pair."""
    max_mass: float = nonneg(MISSING)
    """Heaviest added base mass of the grid [kg]: the robot's (``conf/robot/<name>.yaml``)."""
    mass_step: float = positive(MISSING)
    """Step of the mass grid [kg]: the robot's."""
    commands: list[str] = choice(MISSING, COMMAND_NAMES)
    """Commands evaluated (names of ``legged_design.config.commands.EVAL_COMMANDS``): the robot's, whose walking
    speeds are its own."""
    required: list[str] = choice("${payload.commands}", COMMAND_NAMES)
    """Commands the overall capacity needs: the smallest of their capacities (default: all of ``commands``)."""

    RELATIONS: ClassVar[tuple[Relation, ...]] = (
        relation("required commands", lambda r, c: set(r) <= set(c), "every command of required is in commands"),
    )


@dataclass
class BudgetConfig:
    """The headline metrics against the training budget (``legged_design.analysis.budget_curves``): every kept
    checkpoint of the retraining runs measured with the ``payload`` and ``velocity`` protocols."""

    every: int = count(50)
    """Iterations between the checkpoints measured (a multiple of the runs' ``train.save_interval``); the last
    checkpoint is always measured."""
    velocity_envelope_off: bool = False
    """Also sweep the velocity with the motor envelope off at ``velocity.envelope_off_masses`` (doubles the cost
    at those masses; the curves do not need it)."""


@dataclass
class StaticsConfig:
    """The physics ceiling of payload (``legged_design.analysis.statics``): the least peak motor torque that holds
    double and single support quasi-statically, over the admissible poses, per added base mass. The design-box
    check is made at ``retrain.design_mass``."""

    masses: list[float] = mass_list([0.0, "${retrain.design_mass}"])  # type: ignore[list-item]
    """Added base masses [kg] (default: none and the design mass; a robot's conf sweeps past where its motors
    bind)."""
    friction: float = positive(1.0)
    """Friction coefficient μ of the (linearised) contact cone."""
    design_file: str = ""
    """Spring design (``theta.json``) to compare with no spring; empty: the run's design at
    ``retrain.design_mass`` when it exists, else none."""
    swing_clearance: float = nonneg(0.02)
    """Least height of the swing foot in single support [m]."""
    max_base_tilt: float = positive(1.0)
    """Largest tilt of the base from upright in an admissible pose [rad] (the episode termination's)."""
    knee_flexion_min: float = nonneg(0.0)
    """Least flexion of the stance knees [rad]; 0 admits the whole MJCF range, straight knees included."""
    foot_separation_min: float = nonneg(0.05)
    """Least lateral distance between the feet in the base frame [m] (no crossed legs)."""
    random_starts: int = count(2, lo=0)
    """Seeded random starts of the pose search at the first mass (beside the nominal, straighter, deeper and
    previous-mass starts)."""


@dataclass
class CodesignConfig:
    """The co-design loop (``stages/codesign_loop.py``): replay BO, fine-tune with the design, roll out with the
    spring, replay BO again, until the design stops moving."""

    max_rounds: int = count(3)
    fine_tune_iterations: int = count(100)
    """PPO iterations of each round's fine-tune with the current design, at ``retrain.design_mass``; also the budget
    of every fine-tune of the method comparison (``stages/codesign.py``), the same for each method."""
    tolerance: float = fraction(0.05)
    """Stop when no parameter moved more than this fraction of its range in the design box."""
    methods: list[str] = choice(["replay", "closed_loop", "codesign_loop"], CODESIGN_METHODS)
    """Methods the comparison stage (``stages/codesign.py``) fine-tunes and measures."""
    eval_seeds: list[int] = _field([100, 101, 102], Check(lo=0, integer=True, min_length=1))
    """Held-out seeds of the comparison's fine-tunes (no optimisation used them)."""
    prediction_designs: int = count(8, lo=0)
    """Designs of the conditioned BO's history (at evenly spaced ranks of their J) fine-tuned to rate its
    predictions (Spearman); 0: none."""
    map_resolution: int = count(5, lo=2)
    """Points per axis of the design-conditioned policy's map over each group's (K, q0) (``make conditioned-map``)."""
    map_robots: int = count(8)
    """Robots per design of that map."""
    map_masses: list[float] = mass_list([], min_length=0)
    """Added masses [kg] of that map (empty: ``retrain.design_mass``)."""
    conditioned_fine_tune: bool = True
    """Start the design-conditioned policy from the trained policy (``train/``), its design input at zero weight,
    with the retraining's payload recipe up to ``retrain.design_mass`` (``stages/train_conditioned.py``);
    ``false``: train it from scratch, with no added mass beyond the training stage's. From scratch it learns to
    walk under random springs far less often and carries no load (docs/RESULTS.md, the design-conditioned
    policy), so a closed-loop BO at the design mass on it measures falls only."""
    conditioned_iterations: int = count(0, lo=0)
    """PPO iterations of that fine-tune (0: ``train.max_iterations``)."""

