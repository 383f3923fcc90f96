"""Configuration schemas: dataclasses that Hydra's ConfigStore validates the YAML groups in ``conf/`` against.

Each dataclass documents its fields; a YAML value of the wrong type or an unknown key fails at composition with
the key's name. Modules below ``stages/`` receive these objects (or plain copies) and never read Hydra globals.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from omegaconf import MISSING

from legged_design.config.design import DesignConfig


@dataclass
class RobotConfig:
    name: str = "bolt"
    """Bundled robot name (``resources/robots/<name>/robot.yaml``) or the path of a ``robot.yaml``."""


@dataclass
class ObsTermConfig:
    scale: float = 1.0
    """Multiplies the term (legged_gym's obs_scales)."""
    noise: float = 0.0
    """Half-width of uniform noise added in physical units before scaling (× ``noise_level``)."""


@dataclass
class ObservationsConfig:
    policy: dict[str, ObsTermConfig] = field(default_factory=dict)
    """Actor observation terms by name, concatenated in this order (see ``envs/observations.py``)."""
    critic_extra: dict[str, ObsTermConfig] = field(default_factory=dict)
    """Privileged terms the critic sees after the noise-free policy terms."""
    add_noise: bool = True
    noise_level: float = 1.0
    clip: float = 100.0


@dataclass
class CommandRangesConfig:
    lin_vel_x: list[float] = field(default_factory=lambda: [-0.5, 1.0])
    """Forward velocity command range [m/s] at the start (the curriculum widens it)."""
    lin_vel_y: list[float] = field(default_factory=lambda: [-0.3, 0.3])
    ang_vel_yaw: list[float] = field(default_factory=lambda: [-1.0, 1.0])
    heading: list[float] = field(default_factory=lambda: [-3.14159, 3.14159])


@dataclass
class CommandsConfig:
    resampling_time_s: float = 5.0
    heading_command: bool = False
    """Command a heading and derive the yaw rate from its error (legged_gym's heading mode)."""
    ranges: CommandRangesConfig = field(default_factory=CommandRangesConfig)
    standing_fraction: float = 0.05
    """Fraction of resampled commands that are exactly zero (learn to stand)."""
    turning_fraction: float = 0.0
    """Fraction of resampled commands that turn in place: zero planar velocity, a yaw rate of at least
    ``turning_min_yaw_rate`` in magnitude from ``ranges.ang_vel_yaw`` (learn to turn on the spot)."""
    turning_min_yaw_rate: float = 0.3
    """Least yaw-rate magnitude of an in-place turn command [rad/s]."""
    small_command_threshold: float = 0.1
    """Planar commands with a norm below this are set to zero [m/s]."""
    curriculum: bool = True
    """legged_gym's command curriculum: widen lin_vel_x when forward tracking is good."""
    curriculum_threshold: float = 0.57
    """Widen when the mean tracking_lin_vel reward exceeds this fraction of its maximum (legged_gym: 0.8 with
    σ = 0.25, a mean squared velocity error of 0.056 (m/s)²; the same tolerance with σ = 0.1 is 0.57)."""
    curriculum_step: float = 0.25
    curriculum_base_fraction: float = 0.25
    """Fraction of resampled forward commands drawn from the initial ``ranges.lin_vel_x`` however far the
    curriculum has widened it, so that policies pushed to high speed keep slow walking (docs/RESULTS.md)."""
    max_lin_vel_x: float = 1.5
    """Ceiling of the forward command curriculum [m/s]."""
    min_lin_vel_x: float = -1.0


@dataclass
class InitConfig:
    joint_pos_noise: float = 0.1
    """Initial joint angles = default + U(−noise, noise) [rad]."""
    base_lin_vel: float = 0.1
    base_ang_vel: float = 0.1
    spawn_clearance: float = 0.002
    """Gap between the lowest foot and the floor at spawn [m]."""
    random_gait_phase: bool = False
    """Start the gait clock at a random phase (True) or at phase 0 on every reset (False)."""


@dataclass
class DesignRandConfig:
    """A design-conditioned policy (``envs/design_sampling.py``): each robot draws its spring design at reset."""

    enabled: bool = False
    """Draw a PEA design per robot and episode from ``design.bounds`` (needs control.type=S)."""
    zero_fraction: float = 0.2
    """Share of episodes without a spring (K at the box's lower bound, normally 0)."""


@dataclass
class TerminationsConfig:
    contact: bool = True
    """End an episode when the body, hip modules or thighs touch the floor."""
    max_tilt: float = 1.0
    """End when the base tilts more than this from upright [rad]."""
    min_base_height: float = 0.15
    """End when the base falls below this height [m]."""


@dataclass
class DomainRandConfig:
    randomize_friction: bool = True
    friction_range: list[float] = field(default_factory=lambda: [0.5, 1.25])
    added_mass_range: list[float] = field(default_factory=lambda: [0.0, 0.0])
    """Added base mass drawn per episode from this range [kg] (the upper end follows the mass curriculum)."""
    added_mass_curriculum: bool = False
    """Grow the upper end of the added mass from ``added_mass_start`` to ``added_mass_range[1]``."""
    added_mass_curriculum_mode: str = "global"
    """``global``: one upper end for all robots, grown when the whole population tracks well and rarely falls;
    ``per_robot``: a level per robot, promoted and demoted on its own episodes (``envs/curriculum.py``)."""
    added_mass_start: float = 0.0
    added_mass_step: float = 0.25
    added_mass_promote_terms: list[str] = field(default_factory=lambda: ["tracking_lin_vel", "tracking_ang_vel"])
    """Per-robot levels: reward terms whose episode mean must each reach ``commands.curriculum_threshold`` of its
    maximum for a promotion. Judging the forward term alone let policies buy payload with their turning."""
    added_mass_below_fraction: float = 0.0
    """Per-robot levels: share of episodes whose mass is drawn from anywhere below the level's top instead of its
    band, so that a robot at a heavy level keeps training light payloads (where a spring's preload lifts it)."""
    added_mass_above_fraction: float = 0.0
    """Per-robot levels: share of episodes whose mass is drawn from above the level's band, up to the range's top:
    practice at payloads the robot does not carry yet, which neither promotes nor demotes it."""
    added_mass_init_max: float = 0.0
    """Per-robot levels: each robot starts at a random level whose mass is at most this [kg] (legged_gym's
    ``max_init_terrain_level``); robots that cannot carry it fall and are demoted within an episode or two."""
    push_robots: bool = True
    push_interval_s: float = 8.0
    max_push_vel_xy: float = 0.3


@dataclass
class SimConfig:
    backend: str = "mujoco_batch"
    """Physics backend: ``mujoco_batch`` (MuJoCo's CPU batch, float64) or ``warp`` (MuJoCo Warp, float32; needs
    the ``warp`` extra). ``legged_design.sim.BACKENDS`` lists them."""
    device: str = "cpu"
    """Warp device of the ``warp`` backend: ``cpu`` or ``cuda[:i]`` (mujoco_batch always runs on the CPU)."""
    nconmax: int = 0
    """Contacts per world of the ``warp`` backend (0: the most the model's geom pairs can make)."""
    njmax: int = 0
    """Constraint rows per world of the ``warp`` backend (0: derived from the contacts, limits and equalities)."""


@dataclass
class EnvConfig:
    num_envs: int = 1024
    num_threads: int = 0
    """Threads of the MuJoCo batch (0: all cores)."""
    sim_dt: float = 0.005
    decimation: int = 2
    """Physics substeps per policy step (0.005 s × 2 → 100 Hz policy, as in the paper)."""
    episode_length_s: float = 10.0
    curriculum_interval: int = 250
    """Policy steps between curriculum updates, each judged on the tracking reward and falls of every robot over
    the steps since the last one (0: once per episode length)."""
    gait_frequency: float = 1.5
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
    stiffness: dict[str, float] = field(default_factory=lambda: {"HAA": 0.0, "HFE": 0.0, "KFE": 0.0})
    """Physical stiffness K ≥ 0 [N·m/rad] by joint-name substring."""
    rest_angle: dict[str, float] = field(default_factory=lambda: {"FL_HAA": 0.0, "FR_HAA": 0.0, "HFE": 0.0,
                                                                  "KFE": 0.0})
    """Rest angle q0 [rad] by joint-name substring."""


@dataclass
class ControlConfig:
    type: str = "P"
    """Control type: P (PD on joint angle), V (velocity), T (torque), S (spring + base law)."""
    spring_base: str = "T"
    """For S: the motor's law under the spring, T (the paper) or P."""
    action_scale: dict[str, float] = field(default_factory=lambda: {"HAA": 0.5, "HFE": 0.5, "KFE": 0.5})
    kp: dict[str, float] = field(default_factory=lambda: {"HAA": 4.0, "HFE": 4.0, "KFE": 4.0})
    kd: dict[str, float] = field(default_factory=lambda: {"HAA": 0.2, "HFE": 0.2, "KFE": 0.2})
    torque_limit: float = 2.7
    """Motor torque limit [N·m] (Bolt: 2.7)."""
    motor_envelope: bool = True
    """Limit the motor torque, at every physics substep, by the drive's torque-speed envelope (bus voltage and
    back-EMF) and the joint velocity limit of ``robot.yaml``
    (:meth:`~legged_design.robots.description.ActuatorConstants.torque_bounds`); False: a constant limit."""
    clip_actions: float = 10.0
    spring: SpringConfig = field(default_factory=SpringConfig)


@dataclass
class RewardsConfig:
    scales: dict[str, float] = field(default_factory=dict)
    """Reward term name → weight (multiplied by the policy dt, as legged_gym does)."""
    potentials: dict[str, float] = field(default_factory=dict)
    """PBRS: state term name → weight of its shaping γ_pb·Φ(s') − Φ(s) (not multiplied by dt)."""
    pbrs_gamma: float = 1.0
    only_positive_rewards: bool = False
    tracking_sigma: float = 0.1
    """Width σ of the planar-velocity tracking kernel exp(−err²/σ) [(m/s)²]."""
    tracking_ang_sigma: float = 0.25
    """Width σ of the yaw-rate tracking kernel [(rad/s)²]: wide enough that a policy turning the wrong way still
    feels the gradient (exp(−1/σ) at an error of 1 rad/s)."""
    step_at_zero_command: bool = True
    """Ask for the stepping gait of the gait clock at every command, a zero command included (feet_air_time,
    single_stance and phase_contact; stand_still off): a point-foot biped balances by stepping. Off: both feet
    down and the default pose at rest."""
    kernel_sigma: float = 0.5
    """Width σ of the squared-exponential kernels exp(−x²/σ) used by potentials and the symmetry term."""
    base_height_target: float = 0.32
    feet_air_time_target: float = 0.25
    soft_dof_pos_limit: float = 0.9
    soft_torque_limit: float = 0.9
    max_contact_force: float = 50.0


@dataclass
class AlgorithmConfig:
    class_name: str = "PPO"
    learning_rate: float = 1.0e-3
    num_learning_epochs: int = 5
    num_mini_batches: int = 4
    clip_param: float = 0.2
    gamma: float = 0.99
    lam: float = 0.95
    value_loss_coef: float = 1.0
    entropy_coef: float = 0.01
    max_grad_norm: float = 1.0
    schedule: str = "adaptive"
    desired_kl: float = 0.01
    use_clipped_value_loss: bool = True
    symmetry_cfg: Any = None
    """rsl_rl's symmetry extension, e.g. {use_data_augmentation: true, data_augmentation_func:
    legged_design.envs.symmetry:mirror_augmentation}; null disables it."""


@dataclass
class ModelConfig:
    class_name: str = "MLPModel"
    hidden_dims: list[int] = field(default_factory=lambda: [128, 128])
    activation: str = "elu"
    obs_normalization: bool = True
    distribution_cfg: Any = None


@dataclass
class TrainConfig:
    max_iterations: int = 300
    num_steps_per_env: int = 24
    save_interval: int = 50
    init_at_random_ep_len: bool = True
    torch_threads: int = 0
    """Threads for torch (0: all cores). The simulator blocks while torch works, so they do not compete."""
    algorithm: AlgorithmConfig = field(default_factory=AlgorithmConfig)
    actor: ModelConfig = field(
        default_factory=lambda: ModelConfig(
            distribution_cfg={"class_name": "GaussianDistribution", "init_std": 1.0, "std_type": "scalar"}
        )
    )
    critic: ModelConfig = field(default_factory=ModelConfig)
    resume: bool = True
    """Continue from the last checkpoint of the run directory when one exists."""
    init_checkpoint: str = ""
    """Start the weights from this checkpoint (fine-tuning), e.g. the baseline policy for retraining."""


@dataclass
class PlayConfig:
    stage: str = "train"
    """Which trained policy to evaluate: ``train`` or ``retrain``."""
    num_envs: int = 50
    duration_s: float = 10.0
    settle_s: float = 2.0
    commands: list[list[float]] = field(default_factory=lambda: [[0.3, 0.0, 0.0], [0.6, 0.0, 0.0],
                                                                   [0.0, 0.0, 0.5]])
    """(vx, vy, yaw rate) commands evaluated one after the other."""
    added_mass: float = 0.0
    video: bool = True
    video_seconds: float = 6.0
    export: bool = True
    checkpoint: str = ""
    """Checkpoint to load; empty = the last one of ``<run_dir>/<stage>/``."""


@dataclass
class RolloutConfig:
    num_envs: int = 50
    duration_s: float = 10.0
    settle_s: float = 1.0
    masses: list[float] = field(default_factory=lambda: [0.0, 1.0, 2.0, 3.0])
    command: list[float] = field(default_factory=lambda: [0.5, 0.0, 0.0])
    record_every_substep: bool = True
    """Record at the physics rate (exact energy integrals) instead of the policy rate."""
    torque_limit: float | None = None
    """Motor limit while recording; None: the control's own limit, the one the policy was trained with. A
    relaxed limit (e.g. 10 N·m) records the torque the policy asks for, but moves the policy off its training
    distribution (docs/RESULTS.md, roll-out torque limit)."""
    checkpoint: str = ""
    fine_tune_iterations: int = 0
    """0: record the trained policy at every mass. N > 0: one policy per added mass, fine-tuned N iterations at
    that fixed mass, each from the next lighter mass's policy (``rollouts/policy_mass_<m>/``)."""
    fine_tune_rounds: int = 1
    """With ``selection.enabled``: a per-mass fine-tune whose selection finds no checkpoint within
    ``selection.max_fall_rate`` on ``selection_commands`` trains on for another ``fine_tune_iterations``, up to
    this many rounds in all (the selection then judges every round's checkpoints). A heavier mass starts from a
    policy that falls there at first; its recovery within one round varies with the seed."""
    spring_continuation: bool = False
    """With ``fine_tune_iterations`` > 0: every mass after the lightest positive one is fine-tuned and recorded
    with the spring designed (replay BO, run first) for the next lighter mass, its ``tau`` then the joint torque,
    motor plus spring. For masses the motors alone cannot carry in the learned gait (``make statics``)."""
    max_fall_rate: float = 0.05
    """A roll-out whose robots fall more often than this is refused: springs designed on the torques of a falling
    robot fit the falls, not the gait."""
    force: bool = False
    """Record and keep a roll-out above ``max_fall_rate`` anyway (the sidecar and summary mark it ``forced``)."""
    selection_commands: list[str] = field(default_factory=lambda: ["walk_0.3", "walk_0.5"])
    """With ``selection.enabled``: the commands a per-mass fine-tune is judged on (instead of
    ``selection.commands``). A roll-out policy is there to walk at its mass; standing in place is judged on the
    retrained policies."""


def recording_torque_limit(cfg: Any) -> float:
    """The motor limit of roll-outs and closed-loop checks: ``rollout.torque_limit`` or the control's limit."""
    limit = cfg.rollout.torque_limit
    return float(cfg.control.torque_limit if limit is None else limit)


@dataclass
class RetrainConfig:
    design_mass: float = 3.0
    """Take the spring of ``design/<mass>/theta.json`` and train with added mass up to this value [kg]."""
    theta_file: str = ""
    """An explicit design file instead of ``design/<mass>/theta.json``."""
    variants: list[str] = field(default_factory=lambda: ["pea", "baseline"])
    """``pea`` (control type S with the design's spring) and ``baseline`` (same recipe, no spring)."""
    seeds: list[int] = field(default_factory=lambda: [0])
    max_iterations: int = 300
    max_lin_vel_x: float = 4.0
    """Ceiling of the forward-velocity curriculum [m/s]."""
    fine_tune: bool = False
    """Start from the trained baseline policy (``train/``) instead of from scratch."""
    mass_below_fraction: float = 0.25
    """With ``mass_curriculum`` on per-robot levels: share of the retraining episodes drawn below the robot's band
    (``env.domain_rand.added_mass_below_fraction``), so that policies pushed to heavy payloads keep the light
    ones (docs/RESULTS.md, payload training)."""
    mass_above_fraction: float = 0.0
    """With ``mass_curriculum`` on per-robot levels: share of the retraining episodes drawn above the robot's
    band, up to the range's top (``env.domain_rand.added_mass_above_fraction``): practice at the payloads it does
    not carry yet."""
    mass_curriculum: bool = False
    """``false`` (default): every episode draws its mass uniformly from 0 to the top of the range (plain domain
    randomisation), so every payload is trained equally often from the first iteration; ``true``: grow it with
    the curriculum of ``env.domain_rand.added_mass_curriculum_mode`` (docs/RESULTS.md, payload capacity)."""


@dataclass
class VelocityConfig:
    num_envs: int = 50
    """Robots per command."""
    duration_s: float = 10.0
    settle_s: float = 2.0
    v_min: float = 0.0
    v_max: float = 4.0
    v_step: float = 0.1
    max_fall_rate: float = 0.05
    """A command counts only where at most this fraction of robots falls."""
    masses: list[float] = field(default_factory=lambda: [0.0, 3.0])
    envelope_off_masses: list[float] = field(default_factory=lambda: [0.0])
    """Masses swept a second time with the motor's torque-speed envelope off (``control.motor_envelope``): the
    maximum velocity it costs. Empty: no second sweep."""


@dataclass
class CotConfig:
    num_envs: int = 50
    duration_s: float = 10.0
    settle_s: float = 2.0
    velocities: list[float] = field(default_factory=lambda: [0.25, 0.5, 0.75, 1.0])
    masses: list[float] = field(default_factory=lambda: [0.5 * i for i in range(7)])
    """Added base masses [kg] (default 0, 0.5, ..., 3)."""
    max_fall_rate: float = 0.05
    """A seed walks at a (velocity, mass) pair when at most this fraction of its robots falls; a variant has a COT
    there when at least half of its seeds walk (mean and CI over those): a COT of the few robots that stay up
    describes a gait the policy does not have."""


@dataclass
class PayloadConfig:
    """Payload capacity of the retrained policies (``legged_design.analysis.payload``)."""

    num_envs: int = 50
    """Robots per (command, mass) pair."""
    duration_s: float = 10.0
    settle_s: float = 2.0
    max_mass: float = 4.0
    """Heaviest added base mass of the grid [kg]."""
    mass_step: float = 0.25
    max_fall_rate: float = 0.05
    """A (command, mass) pair passes when at most this fraction of its robots falls."""
    commands: list[str] = field(default_factory=lambda: ["stand", "walk_0.3", "walk_0.6", "turn_0.5"])
    """Commands evaluated (names of ``analysis.payload.COMMANDS``)."""
    required: list[str] = field(default_factory=lambda: ["stand", "walk_0.3", "turn_0.5"])
    """Commands the overall capacity needs: the smallest of their capacities."""


@dataclass
class CodesignConfig:
    """The co-design loop (``stages/codesign_loop.py``): replay BO, fine-tune with the design, roll out with the
    spring, replay BO again, until the design stops moving."""

    max_rounds: int = 3
    fine_tune_iterations: int = 100
    """PPO iterations of each round's fine-tune with the current design, at ``retrain.design_mass``; also the budget
    of every fine-tune of the method comparison (``stages/codesign.py``), the same for each method."""
    tolerance: float = 0.05
    """Stop when no parameter moved more than this fraction of its range in the design box."""
    methods: list[str] = field(default_factory=lambda: ["replay", "closed_loop", "codesign_loop"])
    """Methods the comparison stage (``stages/codesign.py``) fine-tunes and measures."""
    eval_seeds: list[int] = field(default_factory=lambda: [100, 101, 102])
    """Held-out seeds of the comparison's fine-tunes (no optimisation used them)."""
    prediction_designs: int = 8
    """Designs of the conditioned BO's history (at evenly spaced ranks of their J) fine-tuned to rate its
    predictions (Spearman); 0: none."""
    map_resolution: int = 5
    """Points per axis of the design-conditioned policy's map over each group's (K, q0) (``make conditioned-map``)."""
    map_robots: int = 8
    """Robots per design of that map."""
    map_masses: list[float] = field(default_factory=list)
    """Added masses [kg] of that map (empty: ``retrain.design_mass``)."""
    conditioned_fine_tune: bool = False
    """Start the design-conditioned policy from the trained policy (``train/``), its design input at zero weight,
    with the retraining's payload recipe up to ``retrain.design_mass`` (``stages/train_conditioned.py``)."""
    conditioned_iterations: int = 0
    """PPO iterations of that fine-tune (0: ``train.max_iterations``)."""


@dataclass
class StaticsConfig:
    """The physics ceiling of payload (``legged_design.analysis.statics``): the least peak motor torque that holds
    double and single support quasi-statically, over the admissible poses, per added base mass."""

    masses: list[float] = field(default_factory=lambda: [0.25 * i for i in range(17)])
    """Added base masses [kg] (default 0, 0.25, ..., 4)."""
    friction: float = 1.0
    """Friction coefficient μ of the (linearised) contact cone."""
    design_file: str = ""
    """Spring design (``theta.json``) to compare with no spring; empty: the run's ``design/mass_3/theta.json`` when
    it exists, else none."""
    swing_clearance: float = 0.02
    """Least height of the swing foot in single support [m]."""
    max_base_tilt: float = 1.0
    """Largest tilt of the base from upright in an admissible pose [rad] (the episode termination's)."""
    knee_flexion_min: float = 0.0
    """Least flexion of the stance knees [rad]; 0 admits the whole MJCF range, straight knees included."""
    foot_separation_min: float = 0.05
    """Least lateral distance between the feet in the base frame [m] (no crossed legs)."""
    random_starts: int = 2
    """Seeded random starts of the pose search at the first mass (beside the nominal, straighter, deeper and
    previous-mass starts)."""
    design_box_mass: float = 3.0
    """Added mass of the design-box check: can a design of ``design.bounds`` hold the stances under the limit?"""


@dataclass
class SelectionConfig:
    """Which checkpoint of a finished training run later stages use (``legged_design.analysis.selection``)."""

    enabled: bool = False
    """Judge the last ``max_candidates`` checkpoints on held-out episodes and keep the latest that meets
    ``max_fall_rate`` on every command; off: the newest checkpoint."""
    commands: list[str] = field(default_factory=lambda: ["walk_0.3", "stand", "turn_0.5"])
    """Commands judged (names of ``analysis.payload.COMMANDS``)."""
    added_mass: float = 0.0
    """Added base mass [kg] of the judgement, unless the run trained at one fixed mass (then that one)."""
    num_envs: int = 50
    """Robots per command."""
    duration_s: float = 10.0
    settle_s: float = 1.0
    max_fall_rate: float = 0.05
    max_candidates: int = 4
    """Trained checkpoints judged (the last ones); a fine-tune's initial weights are judged after them when
    they fit its network."""
    seed_offset: int = 1000
    """The judging episodes use seed + this, so that no later evaluation meets the same ones."""


@dataclass
class Config:
    """Root configuration shared by all stages."""

    name: str = "default"
    """Run name: every stage reads and writes ``runs/<name>/``."""
    run_dir: str = "runs/${name}"
    seed: int = 0
    device: str = "cpu"
    robot: RobotConfig = field(default_factory=RobotConfig)
    sim: SimConfig = field(default_factory=SimConfig)
    env: EnvConfig = field(default_factory=EnvConfig)
    control: ControlConfig = field(default_factory=ControlConfig)
    rewards: RewardsConfig = field(default_factory=RewardsConfig)
    train: TrainConfig = field(default_factory=TrainConfig)
    selection: SelectionConfig = field(default_factory=SelectionConfig)
    play: PlayConfig = field(default_factory=PlayConfig)
    rollout: RolloutConfig = field(default_factory=RolloutConfig)
    design: DesignConfig = field(default_factory=DesignConfig)
    retrain: RetrainConfig = field(default_factory=RetrainConfig)
    velocity: VelocityConfig = field(default_factory=VelocityConfig)
    cot: CotConfig = field(default_factory=CotConfig)
    statics: StaticsConfig = field(default_factory=StaticsConfig)
    payload: PayloadConfig = field(default_factory=PayloadConfig)
    codesign: CodesignConfig = field(default_factory=CodesignConfig)
    preset: str = MISSING
    """Name of the preset that sized this run (``conf/preset/``)."""


def check_known_keys(cfg: Any, schema: type = Config) -> None:
    """Refuse keys the schema does not define, naming the first one with its nearest valid spelling.

    Hydra adds a key given with ``+`` (``+design.bo.budgett=5``) even to a structured node; without this check
    the misspelt setting would be silently ignored. Mapping fields (``dict[str, ...]``) accept any key.
    """
    import dataclasses
    import difflib
    import typing

    from omegaconf import DictConfig

    from legged_design.errors import ConfigError

    def walk(node: Any, cls: Any, prefix: str) -> None:
        if not (isinstance(node, DictConfig) and dataclasses.is_dataclass(cls)):
            return
        hints = typing.get_type_hints(cls)
        fields = {f.name for f in dataclasses.fields(cls)}
        for key in node.keys():
            name = f"{prefix}{key}"
            if key not in fields:
                close = difflib.get_close_matches(str(key), sorted(fields), n=1)
                did = f"; did you mean {prefix}{close[0]}?" if close else f"; valid keys: {', '.join(sorted(fields))}"
                raise ConfigError(f"unknown configuration key {name} (not a field of {cls.__name__}){did}")
            walk(node._get_node(key), hints.get(key), f"{name}.")

    walk(cfg, schema, "")
