"""Robot description: the MJCF plus the facts it cannot hold (joint order, mirror map, motor constants).

Every array in the project that has one entry per actuated joint uses :attr:`RobotDescription.joint_names`
order. For Bolt that is ``FL_HAA, FL_HFE, FL_KFE, FR_HAA, FR_HFE, FR_KFE``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import mujoco
import numpy as np
import yaml

from legged_design.errors import InputError
from legged_design.resources import ROBOTS_DIR

#: The robot the design vector maps to (``legged_design.design.params``) and the default of ``robot.name``.
DEFAULT_ROBOT = "bolt"


class RobotDescriptionError(InputError, ValueError):
    """A robot description (MJCF or its YAML) is missing or inconsistent."""


@dataclass(frozen=True)
class ActuatorConstants:
    """Motor and transmission constants, identical for all joints of the robot."""

    torque_limit: float
    """Peak joint torque the motor can produce [N·m]."""
    torque_constant: float
    """Motor torque constant K_t [N·m/A], motor side."""
    gear_ratio: float
    """Transmission ratio N (joint torque = N · K_t · i)."""
    phase_resistance: float
    """Phase resistance R [Ω] used for Joule losses."""
    velocity_limit: float
    """Joint speed limit [rad/s]: the drive stops motoring beyond it (the firmware's speed setting)."""
    armature: float
    """Rotor inertia reflected to the joint [kg·m²]."""
    bus_voltage: float = 0.0
    """Driver supply voltage [V]; 0 leaves the torque-speed envelope out."""
    speed_constant: float = 0.0
    """Motor speed constant kV [rpm/V]; the back-EMF constant is 60 / (2π kV) V·s/rad (motor side)."""

    def torque_bounds(self, qd: np.ndarray, torque_limit: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        r"""Lowest and highest joint torque the motor can produce at joint speed ``qd`` [N·m].

        A DC-equivalent model of the drive: the winding (line-to-line resistance :math:`2R`) sees the bus
        voltage :math:`V` minus the back-EMF :math:`k_e N \dot q`, so the current lies in
        :math:`[(-V - k_e N \dot q) / 2R,\ (V - k_e N \dot q) / 2R]`, and within the current limit
        :math:`\pm	au_{lim} / (N K_t)`; torque is :math:`N K_t i`. Driving along the motion therefore fades to
        zero at the no-load speed :math:`V / (k_e N)` while braking gains headroom. Beyond ``velocity_limit`` the
        drive stops pushing along the motion (the firmware's speed setting).
        """
        limit = self.torque_limit if torque_limit is None else float(torque_limit)
        qd = np.asarray(qd, dtype=np.float64)
        hi = np.full(qd.shape, limit)
        lo = -hi
        if self.bus_voltage > 0.0 and self.speed_constant > 0.0:
            k_e = 60.0 / (2.0 * np.pi * self.speed_constant)
            gain = self.gear_ratio * self.torque_constant / (2.0 * self.phase_resistance)
            emf = k_e * self.gear_ratio * qd
            hi = np.minimum(hi, gain * (self.bus_voltage - emf))
            lo = np.maximum(lo, gain * (-self.bus_voltage - emf))
        if self.velocity_limit > 0.0:
            hi = np.where(qd >= self.velocity_limit, np.minimum(hi, 0.0), hi)
            lo = np.where(qd <= -self.velocity_limit, np.maximum(lo, 0.0), lo)
        return lo, hi

    @property
    def joule_scale(self) -> float:
        """R / (N K_t)² [W/(N·m)²]: copper loss per squared joint torque."""
        return self.phase_resistance / (self.gear_ratio * self.torque_constant) ** 2

    def joule_power(self, tau: np.ndarray) -> np.ndarray:
        """Copper loss R · (τ / (N K_t))² [W] for joint torques ``tau`` (per-phase equivalent current)."""
        return self.joule_scale * tau**2


@dataclass(frozen=True)
class SpringGroup:
    """Two mirror-image joints that share one spring design (K, q0) (paper Eq. 8-10)."""

    name: str
    left: str
    """The joint whose rest angle is the group's q0."""
    right: str
    """Its mirror image: rest angle ``mirror_sign[right] * q0``."""


@dataclass(frozen=True)
class RobotDescription:
    """What the project needs to know about a legged robot, beyond its MJCF."""

    name: str
    mjcf_path: Path
    base_body: str
    joint_names: tuple[str, ...]
    mirror_index: np.ndarray
    mirror_sign: np.ndarray
    default_joint_pos: np.ndarray
    nominal_base_height: float
    foot_sensors: tuple[str, ...]
    foot_sites: tuple[str, ...]
    foot_velocity_sensors: tuple[str, ...]
    termination_sensors: tuple[str, ...]
    penalised_sensors: tuple[str, ...]
    actuator: ActuatorConstants
    spring_groups: tuple[SpringGroup, ...]

    @property
    def num_joints(self) -> int:
        return len(self.joint_names)

    def joint_index(self, name: str) -> int:
        """Index of joint ``name`` in the project's joint order."""
        try:
            return self.joint_names.index(name)
        except ValueError:
            raise RobotDescriptionError(
                f"unknown joint name {name!r} for robot {self.name}; valid names: {', '.join(self.joint_names)}"
            ) from None

    def joint_vector(self, values: dict[str, float], what: str = "value") -> np.ndarray:
        """Turn a ``{joint name: value}`` mapping into an array in joint order; every joint must be given."""
        unknown = sorted(set(values) - set(self.joint_names))
        if unknown:
            raise RobotDescriptionError(
                f"unknown joint name(s) {unknown} in {what}; valid names: {', '.join(self.joint_names)}"
            )
        missing = [n for n in self.joint_names if n not in values]
        if missing:
            raise RobotDescriptionError(f"{what} lacks joint(s) {missing}; give one entry per joint")
        return np.array([float(values[n]) for n in self.joint_names])

    @property
    def spring_group_names(self) -> tuple[str, ...]:
        return tuple(g.name for g in self.spring_groups)

    def match_joints(self, values: Mapping[str, float], what: str, fill: float | None = None) -> np.ndarray:
        """Per-joint values from a ``{joint-name substring: value}`` map: see :func:`match_joints`."""
        return match_joints(values, self.joint_names, what, fill)

    def mirror_joints(self, x: np.ndarray) -> np.ndarray:
        """Left/right mirror of a joint-space array (last axis in joint order)."""
        return x[..., self.mirror_index] * self.mirror_sign

    def load_model(self) -> mujoco.MjModel:
        """Compile the MJCF."""
        return mujoco.MjModel.from_xml_path(str(self.mjcf_path))


def match_joints(values: Mapping[str, float], joint_names: tuple[str, ...], what: str,
                 fill: float | None = None) -> np.ndarray:
    """Per-joint values from ``{joint-name substring: value}`` (legged_gym style: ``"HFE"`` matches both hip-pitch
    joints). A key that matches no joint, or a joint matched by two keys, is an error naming ``what``; a joint no
    key matches gets ``fill``, or is an error when ``fill`` is None."""
    out = np.full(len(joint_names), np.nan)
    for key, value in values.items():
        hits = [i for i, n in enumerate(joint_names) if key in n]
        if not hits:
            raise RobotDescriptionError(f"{what} key {key!r} matches no joint of {list(joint_names)}")
        for i in hits:
            if not np.isnan(out[i]):
                raise RobotDescriptionError(f"{what}: joint {joint_names[i]} is matched by two keys")
            out[i] = float(value)
    missing = [joint_names[i] for i in np.flatnonzero(np.isnan(out))]
    if missing and fill is None:
        raise RobotDescriptionError(f"{what} gives no value for joint(s) {missing}")
    out[np.isnan(out)] = 0.0 if fill is None else float(fill)
    return out


@lru_cache(maxsize=8)
def robot_spec(name: str = DEFAULT_ROBOT) -> RobotDescription:
    """A bundled robot's description read from its YAML alone (no MJCF compilation), cached: the joint order,
    mirror map, spring groups and motor constants that modules need at import time."""
    return load_robot(name, check_model=False)


def load_robot(name_or_path: str | Path = "bolt", check_model: bool = True) -> RobotDescription:
    """Load a robot by bundled name (``"bolt"``) or by the path of its ``robot.yaml``.

    With ``check_model`` the MJCF is compiled and every joint, sensor and site the YAML names must exist in it,
    so that a typo fails here with the name, not later as an index error.
    """
    path = Path(name_or_path)
    if path.suffix not in (".yaml", ".yml"):
        path = ROBOTS_DIR / str(name_or_path) / "robot.yaml"
    if not path.is_file():
        bundled = sorted(p.name for p in ROBOTS_DIR.iterdir() if (p / "robot.yaml").is_file())
        raise RobotDescriptionError(f"robot description {path} not found; bundled robots: {bundled}")
    spec = yaml.safe_load(path.read_text())
    mjcf = (path.parent / spec["mjcf"]).resolve()
    if not mjcf.is_file():
        raise RobotDescriptionError(f"MJCF file {mjcf} named by {path} is missing")
    joints = tuple(spec["joints"])
    default = spec["default_joint_pos"]
    groups = tuple(SpringGroup(str(g), str(pair[0]), str(pair[1])) for g, pair in spec["spring_groups"].items())
    desc = RobotDescription(
        name=spec["name"],
        mjcf_path=mjcf,
        base_body=spec["base_body"],
        joint_names=joints,
        mirror_index=np.asarray(spec["mirror_index"], dtype=np.int64),
        mirror_sign=np.asarray(spec["mirror_sign"], dtype=np.float64),
        default_joint_pos=np.array([float(default[n]) for n in joints]),
        nominal_base_height=float(spec["nominal_base_height"]),
        foot_sensors=tuple(spec["foot_sensors"]),
        foot_sites=tuple(spec["foot_sites"]),
        foot_velocity_sensors=tuple(spec.get("foot_velocity_sensors", ())),
        termination_sensors=tuple(spec["termination_sensors"]),
        penalised_sensors=tuple(spec.get("penalised_sensors", ())),
        actuator=ActuatorConstants(**{k: float(v) for k, v in spec["actuator"].items()}),
        spring_groups=groups,
    )
    _check_spec(desc, path)
    if check_model:
        _check_against_model(desc, desc.load_model())
    return desc


def _check_spec(desc: RobotDescription, path: Path) -> None:
    if len(desc.mirror_index) != desc.num_joints or sorted(desc.mirror_index) != list(range(desc.num_joints)):
        raise RobotDescriptionError(f"{path}: mirror_index must be a permutation of the joint indices")
    for g in desc.spring_groups:
        for joint in (g.left, g.right):
            if joint not in desc.joint_names:
                raise RobotDescriptionError(f"{path}: spring group {g.name} names unknown joint {joint!r}; "
                                            f"joints: {', '.join(desc.joint_names)}")
        if desc.mirror_index[desc.joint_names.index(g.right)] != desc.joint_names.index(g.left):
            raise RobotDescriptionError(f"{path}: spring group {g.name}: {g.right} is not the mirror image of "
                                        f"{g.left} in mirror_index")


def _check_against_model(desc: RobotDescription, model: mujoco.MjModel) -> None:
    def names(objtype: mujoco.mjtObj, count: int) -> set[str]:
        return {mujoco.mj_id2name(model, objtype, i) for i in range(count)}

    checks = [
        ("joint", desc.joint_names, names(mujoco.mjtObj.mjOBJ_JOINT, model.njnt)),
        ("actuator", desc.joint_names, names(mujoco.mjtObj.mjOBJ_ACTUATOR, model.nu)),
        ("sensor", desc.foot_sensors + desc.foot_velocity_sensors + desc.termination_sensors
         + desc.penalised_sensors,
         names(mujoco.mjtObj.mjOBJ_SENSOR, model.nsensor)),
        ("site", desc.foot_sites, names(mujoco.mjtObj.mjOBJ_SITE, model.nsite)),
        ("body", (desc.base_body,), names(mujoco.mjtObj.mjOBJ_BODY, model.nbody)),
    ]
    for kind, wanted, present in checks:
        missing = [n for n in wanted if n not in present]
        if missing:
            raise RobotDescriptionError(f"{desc.mjcf_path.name} has no {kind} named {missing}")
    # Actuator i must drive joint i: the control code writes ctrl in joint order.
    for i, name in enumerate(desc.joint_names):
        jid = model.actuator_trnid[i, 0]
        if mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, jid) != name:
            raise RobotDescriptionError(f"actuator {i} must drive joint {name} (joint order = actuator order)")
