"""The PEA spring of control type S from configuration: a design file (``theta.json``) or per-joint values.

A design file holds the three symmetric joint groups (paper Eq. 8–10)::

    {"hip_roll": {"stiffness": K, "rest_angle": q0, "k_paper": k}, "hip_pitch": {...}, "knee": {...}, ...}

``stiffness`` is the physical K ≥ 0 of τ_spring = −K (q − q0); ``rest_angle`` is the left leg's q0. The right
hip roll gets −q0 (both hip-roll axes point forward, so the mirror image flips its sign); hip pitch and knee
are equal on both legs.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from legged_design.control import ControlError, check_spring
from legged_design.errors import InputError
from legged_design.robots.description import RobotDescription

#: Design group → (joint-name suffix, whether the right leg's rest angle is mirrored).
JOINT_GROUPS = {"hip_roll": ("HAA", True), "hip_pitch": ("HFE", False), "knee": ("KFE", False)}


class SpringFileError(InputError, ValueError):
    """A spring design file is missing or malformed."""


def spring_from_theta_file(path: str | Path, robot: RobotDescription) -> tuple[np.ndarray, np.ndarray]:
    """Per-joint (K, q0) in the robot's joint order from a design file."""
    path = Path(path)
    if not path.is_file():
        raise SpringFileError(f"spring design file {path} not found; run the optimize stage first "
                              "(make optimize) or set control.spring.theta_file")
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError as err:
        raise SpringFileError(f"spring design file {path} is not valid JSON: {err}") from None
    stiffness = np.zeros(robot.num_joints)
    rest = np.zeros(robot.num_joints)
    for group, (suffix, mirrored) in JOINT_GROUPS.items():
        entry = data.get(group)
        if not isinstance(entry, dict) or "stiffness" not in entry or "rest_angle" not in entry:
            raise SpringFileError(f"{path}: entry {group!r} with 'stiffness' and 'rest_angle' is missing")
        k, q0 = float(entry["stiffness"]), float(entry["rest_angle"])
        if k < 0:
            raise SpringFileError(f"{path}: {group}.stiffness={k} is negative; the file holds the physical K >= 0 "
                                  "(the paper's k is -K)")
        for i, name in enumerate(robot.joint_names):
            if name.endswith(suffix):
                stiffness[i] = k
                rest[i] = -q0 if (mirrored and name.startswith("FR")) else q0
    return stiffness, rest


def spring_from_config(spring_cfg: Any, robot: RobotDescription) -> tuple[np.ndarray, np.ndarray]:
    """(K, q0) per joint from ``control.spring``: its ``theta_file`` when set, else the substring maps."""
    if getattr(spring_cfg, "theta_file", ""):
        k, q0 = spring_from_theta_file(spring_cfg.theta_file, robot)
    else:
        k = _per_joint(dict(spring_cfg.stiffness), robot, "stiffness")
        q0 = _per_joint(dict(spring_cfg.rest_angle), robot, "rest_angle")
    check_spring(k, q0, robot.joint_names)
    return k, q0


def _per_joint(values: dict[str, float], robot: RobotDescription, what: str) -> np.ndarray:
    out = np.zeros(robot.num_joints)
    seen = np.zeros(robot.num_joints, dtype=bool)
    for key, value in values.items():
        hits = [i for i, n in enumerate(robot.joint_names) if key in n]
        if not hits:
            raise ControlError(f"control.spring.{what} key {key!r} matches no joint of {list(robot.joint_names)}")
        for i in hits:
            if seen[i]:
                raise ControlError(f"control.spring.{what}: joint {robot.joint_names[i]} is matched by two keys")
            out[i], seen[i] = float(value), True
    return out
