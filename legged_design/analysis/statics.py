r"""The physics ceiling of payload: the least peak motor torque with which the robot can *hold* a stance.

For an added base mass m the robot stands still (q̇ = 0, q̈ = 0) under gravity alone. The equations of motion of
the floating-base model, :math:`M \ddot q + b(q, \dot q) = S^T \tau + J_c^T f`, reduce to

.. math::

    g(q) = S^T \tau + J_c(q)^T f, \qquad g = b(q, 0) \text{ (MuJoCo's ``qfrc_bias`` at zero velocity)},

with :math:`J_c` the stacked point-contact Jacobians of the stance feet (``mj_jacSite`` on ``robot.foot_sites``)
and f the ground reaction forces in the world frame, one 3-vector per stance foot. The 6 base rows hold no
actuator,

.. math::

    g_{base} = J_{c,base}^T f \qquad \text{(force and moment balance of the whole robot)},

and the joint rows give the joint torque :math:`\tau = g_{joint} - J_{c,joint}^T f`. With the parallel spring
:math:`\tau_{spring} = -K (q - q_0)` the motor supplies

.. math::

    \tau_{motor} = \tau - \tau_{spring} = \tau + K (q - q_0).

Each f must lie in the friction cone, linearised as the pyramid :math:`f_z \ge 0,\ |f_x|, |f_y| \le \mu f_z`.

**Force distribution (an LP).** For a pose, the least peak motor torque is the linear programme

.. math::

    \min_{f, t}\ t \quad \text{s.t.} \quad g_{base} = J_{c,base}^T f,\ \ -t \le \tau_{motor,j}(f) \le t\ (j = 1..6),
    \ \ f \in \text{pyramid}

(:func:`support_lp`, ``scipy.optimize.linprog``). In single support f is unique (the total weight, vertical);
in double support the base rows have rank 5 and the LP chooses the internal squeeze force along the line
between the feet. The spring design can join the LP: with the preload :math:`c = K q_0`, the motor torque
:math:`\tau + K q - c` is linear in (f, K, c), and the box :math:`K_{min} \le K \le K_{max}`,
:math:`q_{0,min} \le q_0 \le q_{0,max}` becomes :math:`K q_{0,min} \le c \le K q_{0,max}`, so the best design of
the box for a fixed pose is an exact LP too (design groups as in :mod:`legged_design.design.params`: one (K, q0)
per left/right pair, the right hip roll rest angle mirrored).

**Poses.** The base rows can only balance with point feet when the total centre of mass c (robot plus the added
mass, which sits at the base body's CoM) lies above the support: above the stance foot in single support, in the
vertical plane through the two feet (and between them) in double support. The pose search therefore takes the
joint angles q as its variables and *solves* for the base: with the CoM and the feet in the base frame (they do
not depend on the base pose), the base orientation is the least rotation that turns the support-to-CoM
direction (single: :math:`c - p_{foot}`; double: its component perpendicular to :math:`p_L - p_R`) to the world
vertical, yaw removed; the base position then puts the stance feet on the floor (the foot sphere touching it).
Double support is searched over mirror-symmetric legs (3 angles: the right leg is the left's mirror image),
single support (stance on the left foot; the right is the mirror image) over all 6 angles. A pose is admissible
when

* every joint angle lies in its MJCF range (``model.jnt_range``);
* the base tilt (angle of the base z axis from the vertical) is at most ``max_base_tilt``;
* the swing foot (single support) is at least ``swing_clearance`` above the floor;
* no other geom of the robot reaches below the floor (exact lowest points of its boxes, capsules, spheres);
* the left foot stays ``foot_separation_min`` to the left of the right foot in the base frame (no crossed legs);
* optionally, the stance knees are flexed by at least ``knee_flexion_min`` (in the direction of the default
  stance), to ask what a walking-like crouch costs; 0 leaves the whole range.

The pose search is an epigraph NLP, :math:`\min t` over (q, squeeze force, design) with the torque bounds,
friction and admissibility as smooth inequality constraints, solved by SLSQP from a few starts (the nominal
stance ``robot.default_joint_pos``, a straighter and a deeper crouch, seeded random poses and the optimum of the
previous mass; the random starts only at the first mass of a sweep); the pose it returns is then scored by
the exact LP. The nominal stance itself is scored too
(rebalanced: the whole robot rotated about its support until the CoM is above it), as a check and as the pose
a walking policy actually stands in.

**Assumptions.** Quasi-static holding of a stance is a *necessary* condition for walking, not a sufficient one:
walking adds inertial torques, swing dynamics and impacts, and a gait needs more than its best pose. Point feet,
rigid links, a flat floor, no self-collision check beyond the foot separation, the contact at the foot site, and
a local search (the minimum found is an upper bound of the true minimum; SLSQP from several starts). A straight
knee is admissible by default, and with point feet it carries the load on the skeleton: the ceiling over *all*
poses is far below the ceiling of the crouched stance a policy walks in, which is why both are reported.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
from scipy.optimize import linprog, minimize

from legged_design.design.params import (
    GROUP_NAMES,
    JOINT_GROUP,
    JOINT_NAMES,
    Q0_SIGN,
    DesignBounds,
    theta_to_dict,
    theta_to_joint,
)
from legged_design.errors import InputError
from legged_design.robots.description import RobotDescription

STANCES: tuple[str, ...] = ("double", "single")
CASES: tuple[str, ...] = ("no_spring", "design")


class StaticsError(InputError, ValueError):
    """Bad input of the statics analysis (a mass, an option or a design file)."""


@dataclass(frozen=True)
class StaticsOptions:
    """Admissible poses and search settings (see the module docstring)."""

    friction: float = 1.0
    """Friction coefficient μ of the linearised cone."""
    swing_clearance: float = 0.02
    """Least height of the swing foot above the floor in single support [m]."""
    max_base_tilt: float = 1.0
    """Largest angle of the base z axis from the vertical [rad] (the environment ends an episode beyond 1.0)."""
    knee_flexion_min: float = 0.0
    """Least flexion of the stance knees [rad], in the direction of the default stance; 0: the MJCF range."""
    foot_separation_min: float = 0.05
    """Least lateral distance of the left foot from the right in the base frame [m]."""
    random_starts: int = 2
    """Seeded random starts of the pose search, beside the nominal, a straighter and a deeper crouch."""
    seed: int = 0

    def check(self) -> None:
        if not (math.isfinite(self.friction) and self.friction > 0.0):
            raise StaticsError(f"statics.friction = {self.friction} must be a finite number > 0")
        if not 0.0 < self.max_base_tilt <= math.pi / 2:
            raise StaticsError(f"statics.max_base_tilt = {self.max_base_tilt} must lie in (0, pi/2] rad")
        for name in ("swing_clearance", "knee_flexion_min", "foot_separation_min"):
            v = float(getattr(self, name))
            if not (math.isfinite(v) and v >= 0.0):
                raise StaticsError(f"statics.{name} = {v} must be a finite number >= 0")
        if int(self.random_starts) < 0:
            raise StaticsError(f"statics.random_starts = {self.random_starts} must be >= 0")


def check_masses(masses: Sequence[float]) -> list[float]:
    """Added masses as floats; each must be a finite number >= 0 kg."""
    out = []
    for m in masses:
        try:
            v = float(m)
        except (TypeError, ValueError):
            raise StaticsError(f"added mass {m!r} in statics.masses is not a number of kg") from None
        if not math.isfinite(v) or v < 0.0:
            raise StaticsError(f"added mass {m!r} kg in statics.masses must be a finite number >= 0; "
                               "remove it or give a mass >= 0")
        out.append(v)
    if not out:
        raise StaticsError("statics.masses is empty; give at least one added mass >= 0 kg")
    return out


def read_design_file(path: str | Path) -> np.ndarray:
    """The design vector theta of a ``theta.json``; a missing or malformed file raises :class:`StaticsError`."""
    from legged_design.envs.springs import SpringFileError, read_theta_file

    path = Path(path)
    if not path.is_file():
        raise StaticsError(f"design file {path} (statics.design_file) not found; give the path of a theta.json "
                           "or leave statics.design_file empty to use design/mass_3/theta.json when it exists")
    try:
        return read_theta_file(path)
    except SpringFileError as err:
        raise StaticsError(f"design file {path} (statics.design_file) is malformed: {err}; fix it or point "
                           "statics.design_file at a valid theta.json") from None


# ------------------------------------------------------------------------------------------------ model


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
    """The robot's MuJoCo model with an added base mass; builds balanced poses and their statics."""

    def __init__(self, robot: RobotDescription, options: StaticsOptions | None = None) -> None:
        self.robot = robot
        self.options = options or StaticsOptions()
        self.options.check()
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
        o, m, d = self.options, self.model, self.data
        out = [R[2, 2] - math.cos(o.max_base_tilt), (feet_b[0, 1] - feet_b[1, 1]) - o.foot_separation_min]
        if stance == "single":
            out.append(d.site_xpos[self.sites[1], 2] - self.foot_radius - o.swing_clearance)
        g = self.body_geoms
        rz = np.abs(d.geom_xmat[g].reshape(-1, 3, 3)[:, 2, :])  # |world z row| of each geom's rotation
        size = m.geom_size[g]
        reach = np.where(self._is_box, (rz * size).sum(axis=1),
                         np.where(self._is_capsule, rz[:, 2] * size[:, 1] + size[:, 0], m.geom_rbound[g]))
        low = d.geom_xpos[g, 2] - reach
        out.append(float(low.min()))
        stance_knees = self.knees[:1] if stance == "single" else self.knees
        if o.knee_flexion_min > 0 and len(stance_knees):
            out.extend(self.knee_sign[: len(stance_knees)] * q[stance_knees] - o.knee_flexion_min)
        return np.asarray(out, dtype=np.float64)


# ------------------------------------------------------------------------------------------------ force LP


@dataclass
class SupportResult:
    """The least peak motor torque of one pose and the forces (and design) that reach it."""

    feasible: bool
    peak: float
    """min over f (and design) of max_j |τ_motor,j| [N·m]; inf where the pose cannot be held."""
    forces: np.ndarray | None = None
    """Ground reaction forces per stance foot, world frame, (n, 3) [N]."""
    joint_torque: np.ndarray | None = None
    """τ = g_joint − J_joint^T f: the torque the joint needs, motor plus spring [N·m]."""
    motor_torque: np.ndarray | None = None
    spring_torque: np.ndarray | None = None
    theta: np.ndarray | None = None
    """The design of the box chosen by the LP (only when a box was given)."""
    balance_residual: float = 0.0
    """|g_base − J_base^T f| left by the pose [N, N·m]: the CoM is off its support where this is large."""
    message: str = ""


def _balance_rows(ps: PoseStatics, rtol: float = 1e-9) -> tuple[np.ndarray, np.ndarray, float]:
    """Base rows reduced to their independent combinations, and the residual no force can remove."""
    A = ps.jac_base.T  # (6, 3n): f -> base generalised force
    U, S, _ = np.linalg.svd(A)
    r = int(np.sum(S > rtol * S[0]))
    Ur = U[:, :r]
    return Ur.T @ A, Ur.T @ ps.bias_base, float(np.linalg.norm(U[:, r:].T @ ps.bias_base))


def _friction_rows(n: int, mu: float) -> np.ndarray:
    """G f <= 0 for the friction pyramid of n feet (f_z >= 0 included)."""
    rows = []
    for i in range(n):
        for axis in (0, 1):
            for sgn in (1.0, -1.0):
                r = np.zeros(3 * n)
                r[3 * i + axis] = sgn
                r[3 * i + 2] = -mu
                rows.append(r)
        r = np.zeros(3 * n)
        r[3 * i + 2] = -1.0
        rows.append(r)
    return np.asarray(rows)


def _design_maps(n_joints: int) -> tuple[np.ndarray, np.ndarray]:
    """Joint <- group incidence E (τ_K = E K) and the signed preload map P (K_j q0_j = (P c)_j)."""
    E = np.zeros((n_joints, len(GROUP_NAMES)))
    P = np.zeros((n_joints, len(GROUP_NAMES)))
    for j, g in enumerate(JOINT_GROUP):
        E[j, g] = 1.0
        P[j, g] = Q0_SIGN[j]
    return E, P


def support_lp(ps: PoseStatics, friction: float = 1.0, spring: tuple[np.ndarray, np.ndarray] | None = None,
               box: DesignBounds | None = None, balance_tol: float = 1e-6) -> SupportResult:
    """The least peak motor torque of one pose (module docstring: the force distribution LP).

    ``spring`` = per-joint (K, q0) fixes the spring; ``box`` lets the LP choose the design in that box instead
    (one (K, q0) per group, :mod:`legged_design.design.params`). A pose whose CoM is off its support (base rows
    left with a residual above ``balance_tol`` times the weight) is infeasible.
    """
    if spring is not None and box is not None:
        raise ValueError("give a fixed spring or a design box, not both")
    A_eq, b_eq, residual = _balance_rows(ps)
    if residual > balance_tol * max(ps.weight, 1.0):
        return SupportResult(False, math.inf, balance_residual=residual, message="CoM off the support")
    nf = ps.jac_base.shape[0]
    nj = len(ps.q)
    Jt = ps.jac_joint.T  # (6, nf)
    offset = ps.bias_joint.copy()  # τ_motor = offset − Jt f (+ design terms)
    if spring is not None:
        K, q0 = (np.asarray(x, dtype=np.float64) for x in spring)
        offset = offset + K * (ps.q - q0)
    nd = 2 * len(GROUP_NAMES) if box is not None else 0
    nx = nf + nd + 1
    # τ_motor = offset + T y over y = (f, [K_g, c_g]); -t <= τ_motor <= t with x = (y, t)
    T = np.zeros((nj, nf + nd))
    T[:, :nf] = -Jt
    if box is not None:
        E, P = _design_maps(nj)
        T[:, nf:nf + 3] = E * ps.q[:, None]
        T[:, nf + 3:nf + 6] = -P
    minus_t = -np.ones((nj, 1))
    A_ub = [np.hstack([T, minus_t]), np.hstack([-T, minus_t])]
    b_ub = [-offset, offset]
    G = _friction_rows(nf // 3, friction)
    A_ub.append(np.hstack([G, np.zeros((len(G), nd + 1))]))
    b_ub.append(np.zeros(len(G)))
    bounds: list[tuple[float | None, float | None]] = [(None, None)] * nf
    if box is not None:
        for g in range(3):  # c - K q0_max <= 0, K q0_min - c <= 0
            for sgn, q0b in ((1.0, box.upper[3 + g]), (-1.0, box.lower[3 + g])):
                row = np.zeros(nx)
                row[nf + 3 + g] = sgn
                row[nf + g] = -sgn * q0b
                A_ub.append(row[None, :])
                b_ub.append(np.zeros(1))
        bounds += [(float(box.lower[g]), float(box.upper[g])) for g in range(3)] + [(None, None)] * 3
    bounds.append((0.0, None))
    c = np.zeros(nx)
    c[-1] = 1.0
    res = linprog(c, A_ub=np.vstack(A_ub), b_ub=np.concatenate(b_ub),
                  A_eq=np.hstack([A_eq, np.zeros((len(A_eq), nd + 1))]), b_eq=b_eq, bounds=bounds,
                  method="highs")
    if res.status != 0:
        return SupportResult(False, math.inf, balance_residual=residual, message=res.message)
    x = res.x
    f = x[:nf]
    tau = ps.bias_joint - Jt @ f
    theta = None
    if box is not None:
        Kg, cg = x[nf:nf + 3], x[nf + 3:nf + 6]
        q0g = np.where(Kg > 1e-9, cg / np.maximum(Kg, 1e-300), 0.0)
        q0g = np.clip(q0g, box.lower[3:], box.upper[3:])
        theta = np.concatenate([Kg, q0g])
        spring = theta_to_joint(theta)
    if spring is not None:
        K, q0 = spring
        tau_spring = -np.asarray(K) * (ps.q - np.asarray(q0))
    else:
        tau_spring = np.zeros(nj)
    motor = tau - tau_spring
    return SupportResult(True, float(np.max(np.abs(motor))), forces=f.reshape(-1, 3), joint_torque=tau,
                         motor_torque=motor, spring_torque=tau_spring, theta=theta, balance_residual=residual)


# ------------------------------------------------------------------------------------------------ pose search


@dataclass
class StanceOptimum:
    """The best admissible pose found for one stance, and its LP result."""

    pose: PoseStatics
    result: SupportResult
    start: str
    """Which start led to it (``nominal``, ``straight``, ``crouch``, ``random<i>``, ``previous``)."""


class _StanceNLP:
    """SLSQP epigraph problem min t over x = (a, [squeeze], [K_g, c_g], t) for one stance."""

    def __init__(self, sm: StaticsModel, stance: str, spring: tuple[np.ndarray, np.ndarray] | None,
                 box: DesignBounds | None) -> None:
        self.sm, self.stance, self.spring, self.box = sm, stance, spring, box
        rng_left = sm.joint_range[sm.left]
        if stance == "double":
            right = sm.joint_range[sm.right] * sm.robot.mirror_sign[sm.right][:, None]
            lo = np.maximum(rng_left[:, 0], np.minimum(right[:, 0], right[:, 1]))
            hi = np.minimum(rng_left[:, 1], np.maximum(right[:, 0], right[:, 1]))
            self.a_bounds = np.stack([lo, hi], axis=1)
        else:
            self.a_bounds = sm.joint_range.copy()
        self.na = len(self.a_bounds)
        self.ns = 1 if stance == "double" else 0
        self.nd = 6 if box is not None else 0
        self._key: bytes | None = None
        self._cache: tuple[PoseStatics, np.ndarray, np.ndarray | None] | None = None
        self.E, self.P = _design_maps(sm.robot.num_joints)

    def q_of(self, a: np.ndarray) -> np.ndarray:
        return self.sm.symmetric_q(a) if self.stance == "double" else np.asarray(a, dtype=np.float64)

    def a_of(self, q: np.ndarray) -> np.ndarray:
        return np.asarray(q)[self.sm.left] if self.stance == "double" else np.asarray(q, dtype=np.float64)

    def _pose(self, a: np.ndarray) -> tuple[PoseStatics, np.ndarray, np.ndarray | None]:
        key = a.tobytes()
        if key != self._key:
            ps = self.sm.pose(self.q_of(a), self.stance)
            A = ps.jac_base.T
            f0 = np.linalg.pinv(A, rcond=1e-9) @ ps.bias_base
            self._key, self._cache = key, (ps, f0, ps.squeeze)
        assert self._cache is not None
        return self._cache

    def split(self, x: np.ndarray) -> tuple[np.ndarray, float, np.ndarray | None, np.ndarray | None, float]:
        a = x[:self.na]
        s = float(x[self.na]) if self.ns else 0.0
        K = c = None
        if self.nd:
            K = x[self.na + self.ns:self.na + self.ns + 3]
            c = x[self.na + self.ns + 3:self.na + self.ns + 6]
        return a, s, K, c, float(x[-1])

    def forces_torque(self, x: np.ndarray) -> tuple[PoseStatics, np.ndarray, np.ndarray]:
        a, s, K, c, _ = self.split(x)
        ps, f0, sq = self._pose(np.ascontiguousarray(a))
        f = f0 + (s * sq if sq is not None else 0.0)
        motor = ps.bias_joint - ps.jac_joint.T @ f
        if self.spring is not None:
            Kj, q0j = self.spring
            motor = motor + Kj * (ps.q - q0j)
        if K is not None:
            motor = motor + self.E @ K * ps.q - self.P @ c
        return ps, f, motor

    def constraints(self, x: np.ndarray) -> np.ndarray:
        ps, f, motor = self.forces_torque(x)
        t = x[-1]
        mu = self.sm.options.friction
        fr = f.reshape(-1, 3)
        fric = np.concatenate([fr[:, 2], mu * fr[:, 2] - fr[:, 0], mu * fr[:, 2] + fr[:, 0],
                               mu * fr[:, 2] - fr[:, 1], mu * fr[:, 2] + fr[:, 1]])
        parts = [t - motor, t + motor, fric, ps.admissible]
        if self.nd:
            _, _, K, c, _ = self.split(x)
            parts += [c - K * self.box.lower[3:], K * self.box.upper[3:] - c]
        return np.concatenate(parts)

    def bounds(self) -> list[tuple[float | None, float | None]]:
        b: list[tuple[float | None, float | None]] = [tuple(r) for r in self.a_bounds]
        if self.ns:
            b.append((None, None))
        if self.nd:
            b += [(float(self.box.lower[g]), float(self.box.upper[g])) for g in range(3)]
            q0_abs = np.maximum(np.abs(self.box.lower[3:]), np.abs(self.box.upper[3:]))
            b += [(-float(self.box.upper[g] * q0_abs[g]), float(self.box.upper[g] * q0_abs[g])) for g in range(3)]
        b.append((0.0, None))
        return b

    def x0(self, a: np.ndarray) -> np.ndarray:
        a = np.clip(a, self.a_bounds[:, 0], self.a_bounds[:, 1])
        parts = [a]
        if self.ns:
            parts.append(np.zeros(1))
        if self.nd:
            parts.append(np.zeros(6))
        x = np.concatenate(parts + [np.zeros(1)])
        _, _, motor = self.forces_torque(x)
        x[-1] = float(np.max(np.abs(motor)))
        return x

    def solve(self, a0: np.ndarray, maxiter: int = 200) -> np.ndarray:
        x0 = self.x0(a0)
        res = minimize(lambda x: x[-1], x0, jac=lambda x: np.eye(len(x))[-1], method="SLSQP",
                       bounds=self.bounds(), constraints=[{"type": "ineq", "fun": self.constraints}],
                       options={"maxiter": maxiter, "ftol": 1e-9})
        return np.clip(res.x[:self.na], self.a_bounds[:, 0], self.a_bounds[:, 1])


def nominal_pose(sm: StaticsModel, stance: str) -> PoseStatics:
    """The nominal stance (``robot.default_joint_pos``), rebalanced about its support."""
    return sm.pose(sm.robot.default_joint_pos, stance)


def optimise_stance(sm: StaticsModel, stance: str, spring: tuple[np.ndarray, np.ndarray] | None = None,
                    box: DesignBounds | None = None, extra_starts: Sequence[np.ndarray] = (),
                    rng: np.random.Generator | None = None, random_starts: int | None = None) -> StanceOptimum:
    """The admissible pose of least peak motor torque found from several starts (module docstring): the nominal
    stance, a straighter and a deeper crouch, ``random_starts`` (default ``options.random_starts``) seeded random
    poses and ``extra_starts`` (joint angles, e.g. the optimum of the previous mass)."""
    nlp = _StanceNLP(sm, stance, spring, box)
    rng = rng if rng is not None else np.random.default_rng(sm.options.seed)
    q_nom = sm.robot.default_joint_pos
    starts: list[tuple[str, np.ndarray]] = [("nominal", nlp.a_of(q_nom))]
    knee_mask = np.zeros(len(q_nom), dtype=bool)
    knee_mask[sm.knees] = True
    for name, scale in (("straight", 0.35), ("crouch", 1.4)):
        q = q_nom.copy()
        q[knee_mask] = q_nom[knee_mask] * scale
        # keep the foot under the hip: the hip pitch takes half of the knee change
        hips = [sm.robot.joint_index(g.left) for g in sm.robot.spring_groups if g.name == "hip_pitch"]
        hips += [sm.robot.joint_index(g.right) for g in sm.robot.spring_groups if g.name == "hip_pitch"]
        q[hips] = q_nom[hips] - 0.5 * (q[sm.knees] - q_nom[sm.knees])
        starts.append((name, nlp.a_of(q)))
    for i in range(int(sm.options.random_starts if random_starts is None else random_starts)):
        lo, hi = nlp.a_bounds[:, 0], nlp.a_bounds[:, 1]
        a = nlp.a_of(q_nom) + rng.uniform(-0.5, 0.5, size=nlp.na) * np.minimum(hi - lo, 1.5)
        starts.append((f"random{i}", a))
    starts += [("previous", nlp.a_of(q)) for q in extra_starts]
    best: StanceOptimum | None = None
    for name, a0 in starts:
        for a in (a0, nlp.solve(a0)):
            ps = sm.pose(nlp.q_of(a), stance)
            if np.min(ps.admissible) < -1e-6:
                continue
            res = support_lp(ps, sm.options.friction, spring=spring, box=box)
            if res.feasible and (best is None or res.peak < best.result.peak):
                best = StanceOptimum(ps, res, name if a is a0 else f"{name}+slsqp")
    if best is None:  # no start reached an admissible, balanced pose: report the nominal stance as infeasible
        ps = nominal_pose(sm, stance)
        best = StanceOptimum(ps, SupportResult(False, math.inf, message="no admissible pose found"), "none")
    return best


# ------------------------------------------------------------------------------------------------ sweep


def impossible_from(masses: Sequence[float], peaks: Sequence[float], limit: float) -> float | None:
    """The lowest mass whose least peak torque exceeds ``limit`` (None: held at every mass)."""
    for m, p in sorted(zip(masses, peaks, strict=True)):
        if not (p <= limit):  # inf and NaN count as impossible
            return float(m)
    return None


def _named(robot: RobotDescription, x: np.ndarray | None) -> dict[str, float] | None:
    return None if x is None else {n: float(v) for n, v in zip(robot.joint_names, x, strict=True)}


def _case_json(robot: RobotDescription, sm: StaticsModel, opt: StanceOptimum, nominal: SupportResult,
               nominal_admissible: bool) -> dict[str, Any]:
    ps, r = opt.pose, opt.result
    stance_sites = robot.foot_sites[:1] if ps.stance == "single" else robot.foot_sites
    out: dict[str, Any] = {
        "min_peak_torque": r.peak if r.feasible else None,
        "feasible": r.feasible,
        "start": opt.start,
        "pose": {"joint_pos": _named(robot, ps.q), "base_pos": ps.qpos[sm.free_q:sm.free_q + 3].tolist(),
                 "base_quat": ps.qpos[sm.free_q + 3:sm.free_q + 7].tolist(), "base_rpy": ps.base_rpy(),
                 "base_tilt": ps.tilt, "com": ps.com.tolist()},
        "motor_torque": _named(robot, r.motor_torque),
        "joint_torque": _named(robot, r.joint_torque),
        "spring_torque": _named(robot, r.spring_torque),
        "contact_forces": (None if r.forces is None
                           else {s: f.tolist() for s, f in zip(stance_sites, r.forces, strict=True)}),
        "nominal_peak_torque": nominal.peak if nominal.feasible else None,
        "nominal_motor_torque": _named(robot, nominal.motor_torque),
        "nominal_admissible": nominal_admissible,
    }
    if r.theta is not None:
        out["theta"] = theta_to_dict(r.theta)
    return out


def design_box_check(sm: StaticsModel, mass: float, box: DesignBounds, limit: float,
                     rng: np.random.Generator | None = None) -> dict[str, Any]:
    """Can a design of ``box`` hold the stances at ``mass`` under ``limit``? The best design for the nominal
    stance (an exact LP) and the best over design and pose together, per stance."""
    sm.set_added_mass(mass)
    out: dict[str, Any] = {"added_mass": float(mass), "box": box.to_dict(), "torque_limit": float(limit)}
    for stance in STANCES:
        ps = nominal_pose(sm, stance)
        plain = support_lp(ps, sm.options.friction)
        nom = support_lp(ps, sm.options.friction, box=box)
        joint = optimise_stance(sm, stance, box=box, rng=rng)
        out[stance] = {
            "nominal_pose": {
                "no_spring_peak_torque": plain.peak if plain.feasible else None,
                "best_design_peak_torque": nom.peak if nom.feasible else None,
                "best_design": None if nom.theta is None else theta_to_dict(nom.theta),
                "under_limit": bool(nom.feasible and nom.peak <= limit),
            },
            "optimal_pose": {
                "best_design_peak_torque": joint.result.peak if joint.result.feasible else None,
                "best_design": None if joint.result.theta is None else theta_to_dict(joint.result.theta),
                "joint_pos": _named(sm.robot, joint.pose.q),
                "under_limit": bool(joint.result.feasible and joint.result.peak <= limit),
            },
        }
    out["under_limit"] = bool(all(out[s]["nominal_pose"]["under_limit"] or out[s]["optimal_pose"]["under_limit"]
                                  for s in STANCES))
    return out


def statics_sweep(robot: RobotDescription, masses: Sequence[float], theta: np.ndarray | None = None, *,
                  torque_limit: float | None = None, options: StaticsOptions | None = None,
                  box: DesignBounds | None = None, box_mass: float = 3.0,
                  progress: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Least peak motor torque to hold double and single support at every added mass, without springs and with
    the design ``theta`` (skipped when None); the masses from which holding is impossible; and, with ``box``,
    the :func:`design_box_check` at ``box_mass``. Returns a JSON-ready dictionary."""
    masses = check_masses(masses)
    options = options or StaticsOptions()
    sm = StaticsModel(robot, options)
    limit = float(robot.actuator.torque_limit if torque_limit is None else torque_limit)
    if tuple(robot.joint_names) != JOINT_NAMES and (theta is not None or box is not None):
        raise StaticsError(f"designs map to the joints {list(JOINT_NAMES)}; robot {robot.name} has "
                           f"{list(robot.joint_names)}")
    spring = None if theta is None else theta_to_joint(np.asarray(theta, dtype=np.float64))
    cases = {"no_spring": None} | ({"design": spring} if spring is not None else {})
    rng = np.random.default_rng(options.seed)
    previous: dict[tuple[str, str], np.ndarray] = {}
    rows = []
    for m in sorted(masses):
        sm.set_added_mass(m)
        row: dict[str, Any] = {"added_mass": m, "total_mass": sm.total_mass}
        for stance in STANCES:
            row[stance] = {}
            nominal = nominal_pose(sm, stance)
            for case, spr in cases.items():
                prev = previous.get((stance, case))
                # random starts at the first mass; later masses continue from the previous optimum
                opt = optimise_stance(sm, stance, spring=spr, extra_starts=[] if prev is None else [prev], rng=rng,
                                      random_starts=None if prev is None else 0)
                if opt.result.feasible:
                    previous[(stance, case)] = opt.pose.q
                nom = support_lp(nominal, options.friction, spring=spr)
                row[stance][case] = _case_json(robot, sm, opt, nom, bool(np.min(nominal.admissible) >= -1e-9))
        rows.append(row)
        if progress is not None:
            progress(format_row(row))

    def peaks(stance: str, case: str, key: str = "min_peak_torque") -> list[float]:
        return [math.inf if r[stance][case][key] is None else r[stance][case][key] for r in rows]

    ms = [r["added_mass"] for r in rows]
    result: dict[str, Any] = {
        "robot": robot.name,
        "robot_mass_kg": sm.robot_mass,
        "torque_limit": limit,
        "options": {k: getattr(options, k) for k in StaticsOptions.__dataclass_fields__},
        "design_theta": None if theta is None else theta_to_dict(theta),
        "masses": ms,
        "rows": rows,
        "no_spring_impossible_from_kg": {s: impossible_from(ms, peaks(s, "no_spring"), limit) for s in STANCES},
        "design_impossible_from_kg": (None if spring is None else
                                      {s: impossible_from(ms, peaks(s, "design"), limit) for s in STANCES}),
        "nominal_stance_impossible_from_kg": {
            c: {s: impossible_from(ms, peaks(s, c, "nominal_peak_torque"), limit) for s in STANCES} for c in cases},
    }
    if box is not None:
        result["design_box_check"] = design_box_check(sm, box_mass, box, limit, rng=rng)
    return result


def _fmt(x: float | None) -> str:
    return "  inf" if x is None else f"{x:5.2f}"


def format_row(row: dict[str, Any]) -> str:
    """One line per mass: optimal (nominal) peak torque per stance and case."""
    parts = [f"+{row['added_mass']:4.2f} kg"]
    for stance in STANCES:
        for case, r in row[stance].items():
            parts.append(f"{stance[0].upper()}S {case}: {_fmt(r['min_peak_torque'])} "
                         f"(nominal {_fmt(r['nominal_peak_torque'])})")
    return " | ".join(parts)
