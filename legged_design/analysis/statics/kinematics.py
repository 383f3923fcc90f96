r"""Balanced poses: the robot's MuJoCo model with an added base mass, and the statics of a pose.

The base rows of the equations of motion can only balance with point feet when the total centre of mass c
(robot plus the added mass, which sits at the base body's CoM) lies above the support: above the stance foot in
single support, in the vertical plane through the two feet (and between them) in double support. A pose is
therefore given by its joint angles q alone and the base is *solved* for: with the CoM and the feet in the base
frame (they do not depend on the base pose), the base orientation is the least rotation that turns the
support-to-CoM direction (single: :math:`c - p_{foot}`; double: its component perpendicular to
:math:`p_L - p_R`) to the world vertical, yaw removed; the base position then puts the stance feet on the floor
(the foot sphere touching it). Single support stands on the left foot (the right is the mirror image).

A pose is admissible when its margins (:attr:`PoseStatics.admissible`) are all >= 0:

* the base tilt (angle of the base z axis from the vertical) is at most ``statics.max_base_tilt``;
* the left foot stays ``statics.foot_separation_min`` to the left of the right foot in the base frame (no
  crossed legs);
* the swing foot (single support) is at least ``statics.swing_clearance`` above the floor;
* no other geom of the robot reaches below the floor (exact lowest points of its boxes, capsules, spheres);
* optionally, the stance knees are flexed by at least ``statics.knee_flexion_min`` (in the direction of the
  default stance), to ask what a walking-like crouch costs; 0 leaves the whole range.

The joint ranges (``model.jnt_range``) bound the pose search (:mod:`.pose_search`) instead.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from legged_design.analysis.statics.model import STANCES, StaticsError, check_masses
from legged_design.config.schema import StaticsConfig
from legged_design.robots.description import RobotDescription


def _rotation_to_vertical(v: np.ndarray) -> np.ndarray:
    """The least rotation R with R v̂ = e_z, then turned about e_z so that the base x axis has no yaw."""
    v = v / math.sqrt(v @ v)
    k = np.array([v[1], -v[0], 0.0])  # v × e_z
    s, c = math.hypot(v[0], v[1]), float(v[2])
    if s < 1e-12:
        R = np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    else:
        kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
        R = np.eye(3) + kx + kx @ kx * ((1.0 - c) / s**2)
    yaw = math.atan2(R[1, 0], R[0, 0])
    cy, sy = math.cos(-yaw), math.sin(-yaw)
    return np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]]) @ R


@dataclass
class PoseStatics:
    """Everything the force LP needs about one balanced pose."""

    stance: str
    q: np.ndarray
    """Joint angles in the robot's joint order."""
    qpos: np.ndarray
    """Full MuJoCo qpos (base position, base quaternion w-x-y-z, joints)."""
    base_rotation: np.ndarray
    feet: np.ndarray
    """World positions of the stance foot sites, (n, 3)."""
    com: np.ndarray
    total_mass: float
    weight: float
    bias_base: np.ndarray
    bias_joint: np.ndarray
    jac_base: np.ndarray
    """Stance contact Jacobian, base columns, (3 n, 6)."""
    jac_joint: np.ndarray
    """Stance contact Jacobian, joint columns, (3 n, 6)."""
    admissible: np.ndarray
    """Admissibility margins (all >= 0 for an admissible pose)."""
    squeeze: np.ndarray | None
    """Double support: the internal force direction (u, -u) along the line between the feet, (3 n,)."""

    @property
    def tilt(self) -> float:
        return float(math.acos(min(1.0, max(-1.0, self.base_rotation[2, 2]))))

    def base_rpy(self) -> list[float]:
        R = self.base_rotation
        return [math.atan2(R[2, 1], R[2, 2]), math.asin(max(-1.0, min(1.0, -R[2, 0]))), math.atan2(R[1, 0], R[0, 0])]


class StaticsModel:
    """The robot's MuJoCo model with an added base mass; builds balanced poses and their statics.

    ``config`` is the ``statics`` configuration (a :class:`~legged_design.config.schema.StaticsConfig` or the
    composed node ``cfg.statics``, read by attribute); the configuration layer checks its ranges.
    """

    def __init__(self, robot: RobotDescription, config: StaticsConfig) -> None:
        self.robot = robot
        self.config = config
        # the settings as plain numbers, read once (a composed node is slow to read in the search's inner loop)
        self.friction = float(config.friction)
        self.random_starts = int(config.random_starts)
        self._cos_max_tilt = math.cos(float(config.max_base_tilt))
        self._foot_separation_min = float(config.foot_separation_min)
        self._swing_clearance = float(config.swing_clearance)
        self._knee_flexion_min = float(config.knee_flexion_min)
        m = robot.load_model()
        self.model, self.data = m, mujoco.MjData(m)
        obj = mujoco.mjtObj
        self.base_id = mujoco.mj_name2id(m, obj.mjOBJ_BODY, robot.base_body)
        self.base_mass = float(m.body_mass[self.base_id])
        jids = [mujoco.mj_name2id(m, obj.mjOBJ_JOINT, n) for n in robot.joint_names]
        self.qadr = np.array([m.jnt_qposadr[j] for j in jids])
        self.dadr = np.array([m.jnt_dofadr[j] for j in jids])
        self.joint_range = np.array([m.jnt_range[j] for j in jids])
        free = [j for j in range(m.njnt) if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE]
        if len(free) != 1 or m.jnt_bodyid[free[0]] != self.base_id:
            raise StaticsError(f"{robot.mjcf_path.name}: the statics need one free joint on {robot.base_body}")
        self.free_q, self.free_d = int(m.jnt_qposadr[free[0]]), int(m.jnt_dofadr[free[0]])
        self.sites = np.array([mujoco.mj_name2id(m, obj.mjOBJ_SITE, s) for s in robot.foot_sites])
        if len(self.sites) != 2:
            raise StaticsError(f"robot {robot.name}: the statics analysis is written for two feet, got "
                               f"{list(robot.foot_sites)}")
        groups = {g.name: g for g in robot.spring_groups}
        self.left = np.array([robot.joint_index(g.left) for g in robot.spring_groups])
        self.right = np.array([robot.joint_index(g.right) for g in robot.spring_groups])
        self.knees = (np.array([robot.joint_index(groups["knee"].left), robot.joint_index(groups["knee"].right)])
                      if "knee" in groups else np.zeros(0, dtype=int))
        self.knee_sign = np.sign(robot.default_joint_pos[self.knees]) if len(self.knees) else np.zeros(0)
        self.knee_sign[self.knee_sign == 0] = 1.0
        # feet: the sphere geoms centred on the foot sites; the floor touches their lowest point
        self._kinematics(robot.default_joint_pos, np.eye(3), np.zeros(3))
        robot_geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] != 0]
        self.foot_radius = 0.0
        self.body_geoms = []
        for g in robot_geoms:
            at_foot = np.min(np.linalg.norm(self.data.site_xpos[self.sites] - self.data.geom_xpos[g], axis=1))
            if at_foot < 1e-9 and m.geom_type[g] == mujoco.mjtGeom.mjGEOM_SPHERE:
                self.foot_radius = max(self.foot_radius, float(m.geom_size[g, 0]))
            else:
                self.body_geoms.append(g)
        self.body_geoms = np.array(self.body_geoms, dtype=int)
        types = m.geom_type[self.body_geoms]
        self._is_box = types == mujoco.mjtGeom.mjGEOM_BOX
        self._is_capsule = types == mujoco.mjtGeom.mjGEOM_CAPSULE  # other types: their bounding sphere
        self.gravity = float(-m.opt.gravity[2])
        self.robot_mass = float(m.body_mass[1:].sum())
        self.added_mass = 0.0

    # ---------------------------------------------------------------------------------------------- setup
    def set_added_mass(self, mass: float) -> None:
        self.added_mass = check_masses([mass])[0]
        self.model.body_mass[self.base_id] = self.base_mass + self.added_mass

    @property
    def total_mass(self) -> float:
        return float(self.model.body_mass[1:].sum())

    def symmetric_q(self, left: np.ndarray) -> np.ndarray:
        """Joint angles of the mirror-symmetric pose whose left leg is ``left`` (group order)."""
        q = np.zeros(self.robot.num_joints)
        q[self.left] = left
        q[self.right] = self.robot.mirror_sign[self.right] * np.asarray(left)
        return q

    def _kinematics(self, q: np.ndarray, R: np.ndarray, p: np.ndarray) -> None:
        d = self.data
        d.qpos[:] = self.model.qpos0
        d.qpos[self.free_q:self.free_q + 3] = p
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, R.reshape(-1))
        d.qpos[self.free_q + 3:self.free_q + 7] = quat
        d.qpos[self.qadr] = q
        d.qvel[:] = 0.0
        mujoco.mj_kinematics(self.model, d)

    # ---------------------------------------------------------------------------------------------- poses
    def pose(self, q: np.ndarray, stance: str) -> PoseStatics:
        """The balanced pose with joint angles ``q``: base turned so that the CoM is above the support, the
        stance feet on the floor; with its gravity forces, contact Jacobians and admissibility margins."""
        if stance not in STANCES:
            raise StaticsError(f"stance {stance!r} is unknown; valid: {', '.join(STANCES)}")
        m, d = self.model, self.data
        q = np.asarray(q, dtype=np.float64)
        self._kinematics(q, np.eye(3), np.zeros(3))  # base frame = world frame
        mass = m.body_mass[1:]
        com_b = (mass[:, None] * d.xipos[1:]).sum(axis=0) / mass.sum()
        feet_b = d.site_xpos[self.sites].copy()
        if stance == "single":
            anchor = feet_b[0]
            up = com_b - anchor
        else:
            anchor = 0.5 * (feet_b[0] + feet_b[1])
            u = feet_b[0] - feet_b[1]
            u = u / np.linalg.norm(u)
            rel = com_b - feet_b[1]
            up = rel - u * (u @ rel)
        R = _rotation_to_vertical(up)
        p = -R @ anchor + np.array([0.0, 0.0, self.foot_radius])
        self._kinematics(q, R, p)
        mujoco.mj_forward(m, d)
        stance_sites = self.sites[:1] if stance == "single" else self.sites
        jacs = []
        for s in stance_sites:
            jp = np.zeros((3, m.nv))
            mujoco.mj_jacSite(m, d, jp, None, int(s))
            jacs.append(jp)
        J = np.vstack(jacs)
        base_cols = np.arange(self.free_d, self.free_d + 6)
        feet = d.site_xpos[stance_sites].copy()
        squeeze = None
        if stance == "double":
            u = feet[0] - feet[1]
            u = u / np.linalg.norm(u)
            squeeze = np.concatenate([u, -u])
        total = float(mass.sum())
        return PoseStatics(
            stance=stance, q=q.copy(), qpos=d.qpos.copy(), base_rotation=R, feet=feet,
            com=(mass[:, None] * d.xipos[1:]).sum(axis=0) / total, total_mass=total, weight=total * self.gravity,
            bias_base=d.qfrc_bias[base_cols].copy(), bias_joint=d.qfrc_bias[self.dadr].copy(),
            jac_base=J[:, base_cols], jac_joint=J[:, self.dadr], admissible=self._margins(q, R, feet_b, stance),
            squeeze=squeeze,
        )

    def _margins(self, q: np.ndarray, R: np.ndarray, feet_b: np.ndarray, stance: str) -> np.ndarray:
        """Admissibility margins of the pose now in ``self.data`` (>= 0 where admissible)."""
        m, d = self.model, self.data
        out = [R[2, 2] - self._cos_max_tilt, (feet_b[0, 1] - feet_b[1, 1]) - self._foot_separation_min]
        if stance == "single":
            out.append(d.site_xpos[self.sites[1], 2] - self.foot_radius - self._swing_clearance)
        g = self.body_geoms
        rz = np.abs(d.geom_xmat[g].reshape(-1, 3, 3)[:, 2, :])  # |world z row| of each geom's rotation
        size = m.geom_size[g]
        reach = np.where(self._is_box, (rz * size).sum(axis=1),
                         np.where(self._is_capsule, rz[:, 2] * size[:, 1] + size[:, 0], m.geom_rbound[g]))
        low = d.geom_xpos[g, 2] - reach
        out.append(float(low.min()))
        stance_knees = self.knees[:1] if stance == "single" else self.knees
        if self._knee_flexion_min > 0 and len(stance_knees):
            out.extend(self.knee_sign[: len(stance_knees)] * q[stance_knees] - self._knee_flexion_min)
        return np.asarray(out, dtype=np.float64)
