"""Configuration schemas of the robot, the simulation, the environment, the control law and the rewards.

Every default of these keys is written here once; ``conf/`` holds only what differs between the options of a
group (``control/T.yaml`` against the default P law, ``rewards/baseline.yaml`` against ``pbrs``, the observation
sets). Each field declares its admissible values (:mod:`legged_design.config.checks`), checked at composition.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

from legged_design.config.checks import (
    Relation,
    choice,
    count,
    fraction,
    interval,
    nonneg,
    number,
    positive,
    relation,
)

#: Control types of Algorithm 1 (``legged_design.control``).
CONTROL_TYPES: tuple[str, ...] = ("P", "V", "T", "S")
#: Motor laws under a spring (control type S).
SPRING_BASES: tuple[str, ...] = ("T", "P")
#: Simulation backends (``legged_design.sim.BACKENDS``).
SIM_BACKENDS: tuple[str, ...] = ("mujoco_batch", "warp")


@dataclass
class RobotConfig:
    name: str = "bolt"
    """Bundled robot name (``resources/robots/<name>/robot.yaml``) or the path of a ``robot.yaml``. The robot's
    facts (joint order, mirror map, default pose, motor limit and constants) come from that file alone."""


@dataclass
class ObsTermConfig:
    scale: float = number(1.0)
    """Multiplies the term (legged_gym's obs_scales)."""
    noise: float = nonneg(0.0)
    """Half-width of uniform noise added in physical units before scaling (× ``noise_level``)."""


@dataclass
class ObservationsConfig:
    policy: dict[str, ObsTermConfig] = field(default_factory=dict)
    """Actor observation terms by name, concatenated in this order (see ``envs/observations.py``); the
    ``env/observations`` group's options give the sets."""
    critic_extra: dict[str, ObsTermConfig] = field(default_factory=dict)
    """Privileged terms the critic sees after the noise-free policy terms."""
    add_noise: bool = True
    noise_level: float = nonneg(1.0)
    clip: float = positive(100.0)


@dataclass
class CommandRangesConfig:
    lin_vel_x: list[float] = interval([-0.3, 0.8])
    """Forward velocity command range [m/s] at the start (the curriculum widens it)."""
    lin_vel_y: list[float] = interval([-0.3, 0.3])
    ang_vel_yaw: list[float] = interval([-1.0, 1.0])
    heading: list[float] = interval([-3.14159, 3.14159])


@dataclass
class CommandsConfig:
    resampling_time_s: float = positive(5.0)
    heading_command: bool = False
    """Command a heading and derive the yaw rate from its error (legged_gym's heading mode)."""
    ranges: CommandRangesConfig = field(default_factory=CommandRangesConfig)
    standing_fraction: float = fraction(0.1)
    """Fraction of resampled commands that are exactly zero (learn to stand)."""
    turning_fraction: float = fraction(0.1)
    """Fraction of resampled commands that turn in place: zero planar velocity, a yaw rate of at least
    ``turning_min_yaw_rate`` in magnitude from ``ranges.ang_vel_yaw`` (learn to turn on the spot), at every mass."""
    turning_min_yaw_rate: float = nonneg(0.3)
    """Least yaw-rate magnitude of an in-place turn command [rad/s]."""
    small_command_threshold: float = nonneg(0.1)
    """Planar commands with a norm below this are set to zero [m/s]."""
    curriculum: bool = False
    """legged_gym's command curriculum: widen lin_vel_x when forward tracking is good. The base policy learns a
    fixed range; the retraining turns it on to push v_x up (``retrain.max_lin_vel_x``)."""
    curriculum_threshold: float = fraction(0.57)
    """Widen when the mean tracking_lin_vel reward exceeds this fraction of its maximum (legged_gym: 0.8 with
    σ = 0.25, a mean squared velocity error of 0.056 (m/s)²; the same tolerance with σ = 0.1 is
    exp(−0.056 / 0.1) = 0.57)."""
    curriculum_step: float = positive(0.25)
    curriculum_base_fraction: float = fraction(0.25)
    """Fraction of resampled forward commands drawn from the initial ``ranges.lin_vel_x`` however far the
    curriculum has widened it, so that policies pushed to high speed keep slow walking (docs/RESULTS.md)."""
    max_lin_vel_x: float = number(1.5)
    """Ceiling of the forward command curriculum [m/s]."""
    min_lin_vel_x: float = number(-0.5)

    RELATIONS: ClassVar[tuple[Relation, ...]] = (
        relation("standing_fraction turning_fraction", lambda a, b: a + b <= 1.0,
                 "standing_fraction + turning_fraction <= 1"),
        relation("min_lin_vel_x max_lin_vel_x", lambda a, b: a <= b, "min_lin_vel_x <= max_lin_vel_x"),
    )


@dataclass
class InitConfig:
    joint_pos_noise: float = nonneg(0.1)
    """Initial joint angles = default + U(−noise, noise) [rad]."""
    base_lin_vel: float = nonneg(0.1)
    base_ang_vel: float = nonneg(0.1)
    spawn_clearance: float = nonneg(0.002)
    """Gap between the lowest foot and the floor at spawn [m]."""
    random_gait_phase: bool = False
    """Start the gait clock at a random phase (True) or at phase 0 on every reset (False: one start-up motion
    to learn)."""


@dataclass
class DesignRandConfig:
    """A design-conditioned policy (``envs/design_sampling.py``): each robot draws its spring design at reset."""

    enabled: bool = False
    """Draw a PEA design per robot and episode from ``design.bounds`` (needs control.type=S)."""
    zero_fraction: float = fraction(0.2)
    """Share of episodes without a spring (K at the box's lower bound, normally 0)."""


@dataclass
class TerminationsConfig:
    contact: bool = True
    """End an episode when the body, hip modules or thighs touch the floor."""
    max_tilt: float = positive(1.0)
    """End when the base tilts more than this from upright [rad]."""
    min_base_height: float = nonneg(0.15)
    """End when the base falls below this height [m]."""


#: Modes of the added-mass curriculum.
MASS_CURRICULUM_MODES: tuple[str, ...] = ("global", "per_robot")


@dataclass
class DomainRandConfig:
    randomize_friction: bool = True
    friction_range: list[float] = interval([0.5, 1.25], lo=0.0)
    added_mass_range: list[float] = interval([0.0, 3.5], lo=0.0)
    """Added base mass [kg] drawn per episode from this range (the upper end follows the mass curriculum)."""
    added_mass_curriculum: bool = True
    """Grow the upper end of the added mass from ``added_mass_start`` to ``added_mass_range[1]``."""
    added_mass_curriculum_mode: str = choice("per_robot", MASS_CURRICULUM_MODES)
    """``global``: one upper end for all robots, grown when the whole population tracks well and rarely falls;
    ``per_robot``: a level per robot, promoted after an episode it tracked (forward and yaw) without falling and
    demoted after a fall (``envs/curriculum.py``), so every robot trains at the payload it can carry."""
    added_mass_start: float = nonneg(0.0)
    added_mass_step: float = positive(0.5)
    added_mass_promote_terms: list[str] = field(default_factory=lambda: ["tracking_lin_vel", "tracking_ang_vel"])
    """Per-robot levels: reward terms whose episode mean must each reach ``commands.curriculum_threshold`` of its
    maximum for a promotion. Judging the forward term alone let policies buy payload with their turning."""
    added_mass_below_fraction: float = fraction(0.25)
    """Per-robot levels: share of episodes whose mass is drawn from anywhere below the level's top instead of its
    band: without it the robots promoted to heavy levels leave the light payloads untrained, and the policy falls
    at 0 kg."""
    added_mass_above_fraction: float = fraction(0.0)
    """Per-robot levels: share of episodes whose mass is drawn from above the level's band, up to the range's top:
    practice at payloads the robot does not carry yet, which neither promotes nor demotes it."""
    added_mass_init_max: float = nonneg(1.0)
    """Per-robot levels: each robot starts at a random level whose mass is at most this [kg] (legged_gym's
    ``max_init_terrain_level``); robots that cannot carry it fall and are demoted within an episode or two."""
    push_robots: bool = True
    push_interval_s: float = positive(8.0)
    max_push_vel_xy: float = nonneg(0.3)

    RELATIONS: ClassVar[tuple[Relation, ...]] = (
        relation("added_mass_start added_mass_range", lambda s, r: s <= r[1],
                 "added_mass_start <= added_mass_range[1]"),
        relation("added_mass_below_fraction added_mass_above_fraction", lambda a, b: a + b <= 1.0,
                 "added_mass_below_fraction + added_mass_above_fraction <= 1"),
    )


@dataclass
class SimConfig:
    backend: str = choice("mujoco_batch", SIM_BACKENDS)
    """Physics backend: ``mujoco_batch`` (MuJoCo's CPU batch, float64) or ``warp`` (MuJoCo Warp, float32; needs
    the ``warp`` extra). ``legged_design.sim.BACKENDS`` lists them."""
    device: str = "cpu"
    """Warp device of the ``warp`` backend: ``cpu`` or ``cuda[:i]`` (mujoco_batch always runs on the CPU). The
    environment's tensors live there, and the PPO runner too unless ``train.device`` says otherwise."""
    nconmax: int = count(0, lo=0)
    """Contacts per world of the ``warp`` backend (0: the most the model's geom pairs can make)."""
    njmax: int = count(0, lo=0)
    """Constraint rows per world of the ``warp`` backend (0: derived from the contacts, limits and equalities)."""


@dataclass
class EnvConfig:
    """Flat ground, velocity commands, 100 Hz policy on 200 Hz physics (the paper's rates)."""

    num_envs: int = count(1024)
    num_threads: int = count(0, lo=0)
    """Threads of the MuJoCo batch (0: all cores)."""
    sim_dt: float = positive(0.005)
    decimation: int = count(2)
    """Physics substeps per policy step (0.005 s × 2 → 100 Hz policy, as in the paper)."""
    episode_length_s: float = positive(10.0)
    """Short episodes: more start-ups, where robots fell (docs/RESULTS.md, training)."""
    curriculum_interval: int = count(250, lo=0)
    """Policy steps between curriculum updates, each judged on the tracking reward and falls of every robot over
    the steps since the last one (0: once per episode length)."""
    gait_frequency: float = positive(1.5)
    """Frequency of the gait clock [Hz] behind the ``gait_phase`` observation and ``phase_contact`` reward."""
    observations: ObservationsConfig = field(default_factory=ObservationsConfig)
    commands: CommandsConfig = field(default_factory=CommandsConfig)
    init: InitConfig = field(default_factory=InitConfig)
    terminations: TerminationsConfig = field(default_factory=TerminationsConfig)
    domain_rand: DomainRandConfig = field(default_factory=DomainRandConfig)
    design_rand: DesignRandConfig = field(default_factory=DesignRandConfig)


@dataclass
class SpringConfig:
    theta_file: str = ""
    """A ``design/<mass>/theta.json`` to take the spring from (wins over the values below when set)."""
    stiffness: dict[str, float] = nonneg({"HAA": 0.0, "HFE": 0.0, "KFE": 0.0})
    """Physical stiffness K ≥ 0 [N·m/rad] by joint-name substring."""
    rest_angle: dict[str, float] = number({"FL_HAA": 0.0, "FR_HAA": 0.0, "HFE": 0.0, "KFE": 0.0})
    """Rest angle q0 [rad] by joint-name substring."""


@dataclass
class ControlConfig:
    """Algorithm 1 of the paper (``legged_design.control``); the ``control`` group's options change the law."""

    type: str = choice("P", CONTROL_TYPES)
    """Control type: P (PD on joint angle), V (velocity), T (torque), S (spring + base law)."""
    spring_base: str = choice("T", SPRING_BASES)
    """For S: the motor's law under the spring, T (the paper) or P."""
    action_scale: dict[str, float] = positive({"HAA": 0.5, "HFE": 0.5, "KFE": 0.5})
    kp: dict[str, float] = nonneg({"HAA": 4.0, "HFE": 4.0, "KFE": 4.0})
    kd: dict[str, float] = nonneg({"HAA": 0.2, "HFE": 0.2, "KFE": 0.2})
    torque_limit: float | None = number(None, lo=0.0, lo_open=True, nullable=True)
    """Motor torque limit [N·m]; null: the robot's own (``actuator.torque_limit`` of ``robot.yaml``). Set it only
    to study another motor (``motor_torque_limit`` resolves it)."""
    motor_envelope: bool = True
    """Limit the motor torque, at every physics substep, by the drive's torque-speed envelope (bus voltage and
    back-EMF) and the joint velocity limit of ``robot.yaml``
    (:meth:`~legged_design.robots.description.ActuatorConstants.torque_bounds`); False: a constant limit."""
    clip_actions: float = positive(10.0)
    spring: SpringConfig = field(default_factory=SpringConfig)


@dataclass
class RewardsConfig:
    """Reward terms and shaping; the ``rewards`` group's options (``pbrs``, ``baseline``) give the terms."""

    scales: dict[str, float] = number({})
    """Reward term name → weight (multiplied by the policy dt, as legged_gym does)."""
    potentials: dict[str, float] = number({})
    """PBRS: state term name → weight of its shaping γ_pb·Φ(s') − Φ(s) (not multiplied by dt)."""
    pbrs_gamma: float = fraction(1.0)
    only_positive_rewards: bool = False
    tracking_sigma: float = positive(0.1)
    """Width σ of the planar-velocity tracking kernel exp(−err²/σ) [(m/s)²]; the sharper kernel removes the
    undershoot of 0.25 (docs/RESULTS.md)."""
    tracking_ang_sigma: float = positive(0.25)
    """Width σ of the yaw-rate tracking kernel [(rad/s)²]: wide enough that a policy turning the wrong way still
    feels the gradient (exp(−1/σ) at an error of 1 rad/s)."""
    step_at_zero_command: bool = True
    """Ask for the stepping gait of the gait clock at every command, a zero command included (feet_air_time,
    single_stance and phase_contact; stand_still off): a point-foot biped balances by stepping. Off: both feet
    down and the default pose at rest."""
    kernel_sigma: float = positive(0.5)
    """Width σ of the squared-exponential kernels exp(−x²/σ) used by potentials and the symmetry term."""
    base_height_target: float = positive(0.32)
    feet_air_time_target: float = nonneg(0.25)
    soft_dof_pos_limit: float = number(0.9, lo=0.0, hi=1.0, lo_open=True)
    soft_torque_limit: float = number(0.9, lo=0.0, hi=1.0, lo_open=True)
    max_contact_force: float = positive(50.0)
