"""The PEA spring of control type S from configuration: a design file (``theta.json``) or per-joint values.

A design file holds the symmetric joint groups (paper Eq. 8-10), parsed by
:func:`legged_design.design.params.dict_to_theta` (the one parser of design files) and expanded to the joints by
:func:`~legged_design.design.params.theta_to_joint` (the one place of the mirror rule)::

    {"hip_roll": {"stiffness": K, "rest_angle": q0, "k_paper": k}, "hip_pitch": {...}, "knee": {...}, ...}
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from legged_design.control import check_spring
from legged_design.design.params import JOINT_NAMES, DesignParamError, dict_to_theta, theta_to_joint
from legged_design.errors import InputError
from legged_design.robots.description import RobotDescription


class SpringFileError(InputError, ValueError):
    """A spring design file is missing or malformed."""


def read_theta_file(path: str | Path) -> np.ndarray:
    """The design vector theta of a design file; errors name the file and the fix."""
    path = Path(path)
    if not path.is_file():
        raise SpringFileError(f"spring design file {path} not found; run the optimize stage first "
                              "(make optimize) or set control.spring.theta_file")
    try:
        data = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise SpringFileError(f"spring design file {path} is not valid JSON: {err}") from None
    try:
        return dict_to_theta(data)
    except DesignParamError as err:
        raise SpringFileError(f"{path}: {err}") from None


def spring_from_theta_file(path: str | Path, robot: RobotDescription) -> tuple[np.ndarray, np.ndarray]:
    """Per-joint (K, q0) in the robot's joint order from a design file."""
    if tuple(robot.joint_names) != JOINT_NAMES:
        raise SpringFileError(f"design files map to the joints {list(JOINT_NAMES)}; robot {robot.name} has "
                              f"{list(robot.joint_names)}")
    K, q0 = theta_to_joint(read_theta_file(path))
    return K, q0


def spring_from_config(spring_cfg: Any, robot: RobotDescription) -> tuple[np.ndarray, np.ndarray]:
    """(K, q0) per joint from ``control.spring``: its ``theta_file`` when set, else the substring maps."""
    if spring_cfg.theta_file:
        k, q0 = spring_from_theta_file(spring_cfg.theta_file, robot)
    else:
        k = robot.match_joints(dict(spring_cfg.stiffness), "control.spring.stiffness", fill=0.0)
        q0 = robot.match_joints(dict(spring_cfg.rest_angle), "control.spring.rest_angle", fill=0.0)
    check_spring(k, q0, robot.joint_names)
    return k, q0
