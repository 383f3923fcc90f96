"""The root configuration schema: every stage's configuration is one :class:`Config`.

The schemas are split by stage family (:mod:`~legged_design.config.env`: robot, simulation, environment, control,
rewards; :mod:`~legged_design.config.train`: PPO, selection, play, retraining;
:mod:`~legged_design.config.evaluation`: roll-outs and the evaluation protocols; :mod:`~legged_design.config.design`:
the spring design). They are the one home of every default: the YAML groups of ``conf/`` hold only what differs
between the options of a group, and the presets only sizes. A YAML value of the wrong type or an unknown key
fails at composition with the key's name, and every value out of its declared range
(:mod:`~legged_design.config.checks`) fails there too. Modules below ``stages/`` receive these objects (or
OmegaConf views of them) and never read Hydra globals.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from omegaconf import MISSING

from legged_design.config.checks import check_values, integer
from legged_design.config.design import DesignConfig
from legged_design.config.env import (
    CommandRangesConfig,
    CommandsConfig,
    ControlConfig,
    DesignRandConfig,
    DomainRandConfig,
    EnvConfig,
    EventsConfig,
    InitConfig,
    ObservationsConfig,
    ObsTermConfig,
    RewardsConfig,
    RobotConfig,
    SimConfig,
    SpringConfig,
    TerminationsConfig,
)
from legged_design.config.evaluation import (
    BudgetConfig,
    CodesignConfig,
    CotConfig,
    PayloadConfig,
    RolloutConfig,
    StaticsConfig,
    StatsConfig,
    TaskConfig,
    VelocityConfig,
)
from legged_design.config.run_set import RunSetConfig, check_run_set
from legged_design.config.train import (
    AlgorithmConfig,
    ModelConfig,
    PlayConfig,
    PoolConfig,
    RetrainConfig,
    SelectionConfig,
    TrainConfig,
)
from legged_design.errors import ConfigError

__all__ = [
    "AlgorithmConfig", "BudgetConfig", "CodesignConfig", "CommandRangesConfig", "CommandsConfig", "Config",
    "ControlConfig",
    "CotConfig", "DesignConfig", "DesignRandConfig", "DomainRandConfig", "EnvConfig", "EventsConfig", "InitConfig",
    "ModelConfig",
    "ObsTermConfig", "ObservationsConfig", "PayloadConfig", "PlayConfig", "RetrainConfig", "RewardsConfig",
    "RobotConfig", "RolloutConfig", "SelectionConfig", "SimConfig", "SpringConfig", "StaticsConfig", "StatsConfig",
    "TaskConfig", "TerminationsConfig", "TrainConfig", "VelocityConfig", "check_config", "check_known_keys",
    "evaluation_protocol", "motor_torque_limit", "motor_torque_limits", "recording_torque_limit",
    "recording_torque_limits",
]


def motor_torque_limits(cfg: Any) -> np.ndarray:
    """The motor torque limit [N·m] of every joint (joint order) of a configuration: each joint's own motor
    (``actuators`` of the robot's ``robot.yaml``), or ``control.torque_limit`` for all joints alike when set."""
    from legged_design.robots.description import robot_of

    robot = robot_of(cfg)
    limit = cfg.control.torque_limit
    if limit is not None:
        return np.full(robot.num_joints, float(limit))
    return robot.torque_limits.copy()


def _one_limit(limits: np.ndarray, what: str) -> float:
    if not np.all(limits == limits[0]):
        raise ConfigError(f"{what}: the robot's joints have different motor limits {sorted(set(limits.tolist()))}; "
                          "this computation takes one limit: use the per-joint limits (motor_torque_limits) or set "
                          "control.torque_limit")
    return float(limits[0])


def motor_torque_limit(cfg: Any) -> float:
    """The one motor torque limit [N·m] of a configuration whose joints share it (:func:`motor_torque_limits`:
    every motor of the robot alike, or ``control.torque_limit``); an error for a robot with several limits."""
    return _one_limit(motor_torque_limits(cfg), "motor_torque_limit")


def recording_torque_limits(cfg: Any) -> np.ndarray:
    """The per-joint motor limits of roll-outs and closed-loop checks: ``rollout.torque_limit`` for every joint, or
    the control's limits."""
    limit = cfg.rollout.torque_limit
    return motor_torque_limits(cfg) if limit is None else np.full(len(motor_torque_limits(cfg)), float(limit))


def recording_torque_limit(cfg: Any) -> float:
    """The one motor limit of roll-outs and closed-loop checks (:func:`recording_torque_limits`, whose joints must
    share it)."""
    return _one_limit(recording_torque_limits(cfg), "recording_torque_limit")


@dataclass
class Config:
    """Root configuration shared by all stages."""

    name: str = "default"
    """Run name: every stage reads and writes ``runs/<name>/``."""
    run_dir: str = "runs/${name}"
    run_set: RunSetConfig = field(default_factory=RunSetConfig)
    """The run directories the evaluation and report stages gather (default: ``run_dir`` alone)."""
    seed: int = integer(0, lo=0)
    robot: RobotConfig = field(default_factory=RobotConfig)
    sim: SimConfig = field(default_factory=SimConfig)
    env: EnvConfig = field(default_factory=EnvConfig)
    control: ControlConfig = field(default_factory=ControlConfig)
    rewards: RewardsConfig = field(default_factory=RewardsConfig)
    train: TrainConfig = field(default_factory=TrainConfig)
    task: TaskConfig = field(default_factory=TaskConfig)
    stats: StatsConfig = field(default_factory=StatsConfig)
    selection: SelectionConfig = field(default_factory=SelectionConfig)
    play: PlayConfig = field(default_factory=PlayConfig)
    rollout: RolloutConfig = field(default_factory=RolloutConfig)
    design: DesignConfig = field(default_factory=DesignConfig)
    retrain: RetrainConfig = field(default_factory=RetrainConfig)
    pool: PoolConfig = field(default_factory=PoolConfig)
    velocity: VelocityConfig = field(default_factory=VelocityConfig)
    cot: CotConfig = field(default_factory=CotConfig)
    statics: StaticsConfig = field(default_factory=StaticsConfig)
    payload: PayloadConfig = field(default_factory=PayloadConfig)
    budget: BudgetConfig = field(default_factory=BudgetConfig)
    codesign: CodesignConfig = field(default_factory=CodesignConfig)
    preset: str = MISSING
    """Name of the preset that sized this run (``conf/preset/``)."""


def evaluation_protocol(cfg: Any, section: str) -> Any:
    """The protocol of an evaluation (``cfg.<section>``: velocity, cot, payload, selection) with the task
    definition it judges by: the whole ``task`` node as ``task`` and its bound on falls (``task.max_fall_rate``)
    as ``max_fall_rate``. What a sweep of a policy depends on, in one node (the sweep caches key on it)."""
    from omegaconf import OmegaConf

    node = OmegaConf.create(OmegaConf.to_container(cfg[section], resolve=True))
    node.max_fall_rate = float(cfg.task.max_fall_rate)
    node.task = OmegaConf.to_container(cfg.task, resolve=True)
    return node


def check_config(cfg: Any) -> None:
    """Every check of a composed configuration, before any stage reads an input: no key the schema does not
    define (:func:`check_known_keys`), every value within its declared range and every relation between values
    (:func:`~legged_design.config.checks.check_values`), and the run set's directories and globs
    (:func:`~legged_design.config.run_set.check_run_set`). Raises :class:`~legged_design.errors.ConfigError`."""
    check_known_keys(cfg)
    check_set(cfg)
    check_values(cfg, Config)
    if "run_set" in cfg:
        check_run_set(cfg)  # the run directories of a run set exist, each glob matches one
    if "robot" in cfg and "design" in cfg and cfg.design.get("bounds"):
        from legged_design.config.design import check_bounds_keys
        from legged_design.robots.description import robot_of

        check_bounds_keys(cfg.design.bounds, robot_of(cfg).spring_group_names)  # bounds name the robot's groups


#: Values the schema leaves unset (``???``) because they are the robot's: its design mass, its payload grid and the
#: commands its policies are judged on. Each robot's ``conf/robot/<name>.yaml`` sets them.
ROBOT_SIZED_HINT = "a robot's task conf sets it (conf/robot/<name>.yaml, as conf/robot/bolt.yaml does; " \
    "docs/bring_your_own_robot.md)"


def check_set(cfg: Any) -> None:
    """Refuse a composed configuration that leaves a value unset (``???``), naming the first such key."""
    from omegaconf import DictConfig, ListConfig, OmegaConf

    def walk(node: Any, prefix: str) -> list[str]:  # no interpolation resolved: one may point at an unset value
        keys = node.keys() if isinstance(node, DictConfig) else range(len(node))
        out = []
        for key in keys:
            name = f"{prefix}.{key}" if prefix else str(key)
            if OmegaConf.is_missing(node, key):
                out.append(name)
                continue
            child = node._get_node(key)
            if isinstance(child, DictConfig | ListConfig) and not child._is_none() and not child._is_interpolation():
                out += walk(child, name)
        return out

    if not isinstance(cfg, DictConfig):
        return
    unset = sorted(k for k in walk(cfg, "") if not k.startswith("hydra"))
    if unset:
        more = f" (and {', '.join(unset[1:4])}{' …' if len(unset) > 4 else ''})" if len(unset) > 1 else ""
        raise ConfigError(f"{unset[0]} is not set{more}: {ROBOT_SIZED_HINT}")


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
