"""Configuration schemas of the robot, the simulation, the environment, the control law and the rewards.

Every default of these keys is written here once; ``conf/`` holds only what differs between the options of a
group (``control/T.yaml`` against the default P law, ``rewards/baseline.yaml`` against ``pbrs``, the observation
sets) and a robot's own task tunings (``conf/robot/<name>.yaml``: command ranges, payload range, lowest base
height, the joints its symmetry terms compare). The defaults here hold no robot's value: what a robot is (joints,
feet, motors, gains, default pose, base heights) comes from its description (``robot.yaml``), and a null here
means "the description's". Each field declares its admissible values (:mod:`legged_design.config.checks`),
checked at composition.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar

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
    """Which robot: chosen with ``robot=<name>`` (``conf/robot/<name>.yaml`` sets ``name`` and the robot's task
    tunings), or a description anywhere with ``robot.path``."""

    name: str = ""
    """Bundled robot name: ``resources/robots/<name>/robot.yaml``. The robot's facts (joints, motors, feet, mirror
    map, spring groups, gait, default pose, gains) come from that file alone."""
    path: str = ""
    """A robot folder or ``robot.yaml`` path outside ``resources/robots/``; wins over ``name`` when set."""


@dataclass
class ObsTermConfig:
    scale: float = number(1.0)
    """Multiplies the term (legged_gym's obs_scales)."""
    noise: float = nonneg(0.0)
    """Half-width of uniform noise added in physical units before scaling (× ``noise_level``)."""
    joints: list[str] = field(default_factory=list)
    """A per-joint term (``joint_pos``, ``joint_vel``, ``last_action``, ``motor_torque``) of only the joints whose
    names contain one of these (in the robot's joint order; empty: every actuated joint). The selection holds each
    selected joint's mirror image, so that the term still mirrors."""
    feet: list[str] = field(default_factory=list)
    """A per-foot term (``foot_contact``) of only these feet (names or substrings), mirror images included."""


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
    """Command ranges (legged_gym's defaults; a robot's own are in ``conf/robot/<name>.yaml``)."""

    lin_vel_x: list[float] = interval([-1.0, 1.0])
    """Forward velocity command range [m/s] at the start (the curriculum widens it)."""
    lin_vel_y: list[float] = interval([-1.0, 1.0])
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
    max_lin_vel_x: float = number(2.0)
    """Ceiling of the forward command curriculum [m/s]."""
    min_lin_vel_x: float = number(-1.0)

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


#: Termination terms of ``legged_design.envs.terminations``, in the order they are evaluated.
TERMINATION_TERM_NAMES: tuple[str, ...] = ("illegal_contact", "bad_orientation", "base_too_low")


@dataclass
class TerminationsConfig:
    """What ends an episode (``legged_design.envs.terminations``): the terms by name, their own parameters, and the
    shared settings their parameters default to."""

    terms: list[str] = choice(list(TERMINATION_TERM_NAMES), TERMINATION_TERM_NAMES)
    """Termination terms, evaluated in this order (a diverged simulation always terminates)."""
    params: dict[str, Any] = field(default_factory=dict)
    """Term → its own parameters, e.g. ``{base_too_low: {min_height: 0.1}}`` (over the settings below)."""
    contact: bool = True
    """End an episode when a body of the robot's ``termination_contacts`` (``robot.yaml``) touches the floor."""
    max_tilt: float = positive(1.0)
    """End when the base tilts more than this from upright [rad]."""
    min_base_height: float | None = number(None, lo=0.0, nullable=True)
    """End when the base falls below this height [m]; null: half the robot's ``nominal_base_height``."""


#: Modes of the added-mass curriculum.
MASS_CURRICULUM_MODES: tuple[str, ...] = ("global", "per_robot")


@dataclass
class DomainRandConfig:
    randomize_friction: bool = True
    friction_range: list[float] = interval([0.5, 1.25], lo=0.0)
    added_mass_range: list[float] = interval([0.0, 0.0], lo=0.0)
    """Added base mass [kg] drawn per episode from this range (the upper end follows the mass curriculum); none
    by default, a robot's payload range is in ``conf/robot/<name>.yaml``."""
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


#: Event terms of ``legged_design.envs.events``, in their default order.
EVENT_TERM_NAMES: tuple[str, ...] = ("spawn_state", "friction", "added_mass", "spring_design", "spawn_on_floor",
                                     "push")


@dataclass
class EventsConfig:
    """Resets, domain randomisation and pushes (``legged_design.envs.events``): the terms by name and their own
    parameters, which default to the ``env.init`` and ``env.domain_rand`` settings."""

    terms: list[str] = choice(list(EVENT_TERM_NAMES), EVENT_TERM_NAMES)
    """Event terms: the reset terms run in this order at every reset (the order of their random draws), the
    interval terms on their intervals. ``env.domain_rand.randomize_friction`` and ``push_robots`` switch their
    terms off."""
    params: dict[str, Any] = field(default_factory=dict)
    """Term → its own parameters, e.g. ``{push: {max_vel: 0.5}}`` (over the ``init`` / ``domain_rand`` settings)."""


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
    events: EventsConfig = field(default_factory=EventsConfig)
    domain_rand: DomainRandConfig = field(default_factory=DomainRandConfig)
    design_rand: DesignRandConfig = field(default_factory=DesignRandConfig)


@dataclass
class SpringConfig:
    theta_file: str = ""
    """A ``design/<mass>/theta.json`` to take the spring from (wins over the values below when set)."""
    stiffness: dict[str, float] = nonneg({})
    """Physical stiffness K ≥ 0 [N·m/rad] by joint-name substring; a joint no key matches has none (K = 0)."""
    rest_angle: dict[str, float] = number({})
    """Rest angle q0 [rad] by joint-name substring; a joint no key matches has q0 = 0."""


@dataclass
class ControlConfig:
    """Algorithm 1 of the paper (``legged_design.control``); the ``control`` group's options change the law."""

    type: str = choice("P", CONTROL_TYPES)
    """Control type: P (PD on joint angle), V (velocity), T (torque), S (spring + base law)."""
    spring_base: str = choice("T", SPRING_BASES)
    """For S: the motor's law under the spring, T (the paper) or P."""
    action_scale: dict[str, float] = positive({})
    """Overrides of the robot's action scale of the motor law (``control.<law>.action_scale`` of ``robot.yaml``)
    by joint-name substring (``{hip: 0.3}``); a joint no key matches keeps the robot's. The maps start empty: add
    entries with ``+control.action_scale.hip=0.3`` or ``++control.action_scale={hip: 0.3}``."""
    kp: dict[str, float] = nonneg({})
    """Overrides of the robot's proportional gains of the motor law (P, V), by joint-name substring."""
    kd: dict[str, float] = nonneg({})
    """Overrides of the robot's derivative gains of the motor law (P, V), by joint-name substring."""
    torque_limit: float | None = number(None, lo=0.0, lo_open=True, nullable=True)
    """Motor torque limit [N·m] of every joint; null: each joint's own motor (``actuators`` of ``robot.yaml``). A
    value sets the limit of all joints alike, whatever motor drives them: set it only to study another motor
    (``legged_design.config.schema.motor_torque_limits`` resolves it)."""
    motor_envelope: bool = True
    """Limit the motor torque, at every physics substep, by the drive's torque-speed envelope (bus voltage and
    back-EMF) and the joint velocity limit of ``robot.yaml``
    (:meth:`~legged_design.robots.description.ActuatorConstants.torque_bounds`); False: a constant limit."""
    clip_actions: float = positive(10.0)
    spring: SpringConfig = field(default_factory=SpringConfig)


@dataclass
class RewardsConfig:
    """Reward terms and shaping; the ``rewards`` group's options (``pbrs``, ``baseline``) give the terms, the robot's
    config (``conf/robot/<name>.yaml``) the joints its symmetry terms compare. The settings after ``params`` are
    shared defaults of the terms' parameters (``legged_design.rewards.terms.SHARED_PARAMS``)."""

    scales: dict[str, float] = number({})
    """Reward term name → weight (multiplied by the policy dt, as legged_gym does)."""
    potentials: dict[str, float] = number({})
    """PBRS: state term name → weight of its shaping γ_pb·Φ(s') − Φ(s) (not multiplied by dt)."""
    params: dict[str, Any] = field(default_factory=dict)
    """Term name → its own parameters (``legged_design.rewards.params``), for rewards and potentials alike, e.g.
    ``{symmetry: {mirror: [hip_roll], antiphase: [hip_pitch]}, feet_air_time: {target: 0.3, feet: [front]}}``:
    joints and feet by name or name substring, and values that win over the shared settings below (add entries
    with ``++rewards.params.<term>.<param>=...``)."""
    pbrs_gamma: float = fraction(1.0)
    only_positive_rewards: bool = False
    tracking_sigma: float = positive(0.1)
    """Width σ of the planar-velocity tracking kernel exp(−err²/σ) [(m/s)²]; the sharper kernel removes the
    undershoot of 0.25 (docs/RESULTS.md)."""
    tracking_ang_sigma: float = positive(0.25)
    """Width σ of the yaw-rate tracking kernel [(rad/s)²]: wide enough that a policy turning the wrong way still
    feels the gradient (exp(−1/σ) at an error of 1 rad/s)."""
    step_at_zero_command: bool = False
    """Ask for the stepping gait of the gait clock at every command, a zero command included (feet_air_time,
    single_stance and phase_contact; stand_still off): a robot that balances by stepping (a point-foot biped)
    needs it. Off: every foot down and the default pose at rest."""
    kernel_sigma: float = positive(0.5)
    """Width σ of the squared-exponential kernels exp(−x²/σ) used by potentials and the symmetry term."""
    base_height_target: float | None = number(None, lo=0.0, lo_open=True, nullable=True)
    """Target base height [m] of ``base_height`` and ``base_height_kernel``; null: the robot's
    ``base_height_target`` (``robot.yaml``)."""
    feet_air_time_target: float = nonneg(0.25)
    soft_dof_pos_limit: float = number(0.9, lo=0.0, hi=1.0, lo_open=True)
    soft_torque_limit: float = number(0.9, lo=0.0, hi=1.0, lo_open=True)
    max_contact_force: float = positive(50.0)
