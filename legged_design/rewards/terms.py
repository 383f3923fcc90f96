"""Reward terms: plain functions of the environment state, each returning ``(num_envs,)``.

The legged_gym set (Rudin et al. 2021) plus the paper's symmetry and torque-sum terms and the state kernels
that serve as PBRS potentials. A function reads only attributes of its argument, so tests can hand it a
namespace with the fields it needs. Penalties return positive magnitudes; the configured weight carries the
sign (``rewards.scales`` in ``conf/rewards/``).

Parameters come from ``env.reward_cfg`` (:class:`legged_design.config.schema.RewardsConfig`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import torch

RewardFn = Callable[[Any], torch.Tensor]


def _kernel(x: torch.Tensor, sigma: float) -> torch.Tensor:
    """Squared-exponential kernel exp(−x²/σ), in (0, 1]."""
    return torch.exp(-torch.square(x) / sigma)


# ---------------------------------------------------------------- task
def _stepping(env: Any, planar_only: bool) -> torch.Tensor:
    """Robots asked to step: all with ``rewards.step_at_zero_command``, else those with a planar command (and,
    unless ``planar_only``, a yaw command) above 0.1."""
    if env.reward_cfg.step_at_zero_command:
        return torch.ones(env.num_envs, dtype=torch.bool, device=env.commands.device)
    moving = torch.norm(env.commands[:, :2], dim=1) > 0.1
    return moving if planar_only else moving | (env.commands[:, 2].abs() > 0.1)


def tracking_lin_vel(env: Any) -> torch.Tensor:
    """exp(−‖c_xy − v_xy‖² / σ_track), body-frame planar velocity."""
    err = torch.sum(torch.square(env.commands[:, :2] - env.base_lin_vel[:, :2]), dim=1)
    return torch.exp(-err / env.reward_cfg.tracking_sigma)


def tracking_ang_vel(env: Any) -> torch.Tensor:
    """exp(−(c_yaw − ω_z)² / σ_yaw)."""
    err = torch.square(env.commands[:, 2] - env.base_ang_vel[:, 2])
    return torch.exp(-err / env.reward_cfg.tracking_ang_sigma)


# ---------------------------------------------------------------- base motion
def lin_vel_z(env: Any) -> torch.Tensor:
    return torch.square(env.base_lin_vel[:, 2])


def ang_vel_xy(env: Any) -> torch.Tensor:
    return torch.sum(torch.square(env.base_ang_vel[:, :2]), dim=1)


def orientation(env: Any) -> torch.Tensor:
    """g_x² + g_y² of the projected gravity (0 when upright)."""
    return torch.sum(torch.square(env.projected_gravity[:, :2]), dim=1)


def base_height(env: Any) -> torch.Tensor:
    return torch.square(env.base_pos[:, 2] - env.reward_cfg.base_height_target)


# ---------------------------------------------------------------- effort and smoothness
def torques(env: Any) -> torch.Tensor:
    """Σ τ_m² of the motor torque."""
    return torch.sum(torch.square(env.motor_torque), dim=1)


def torque_sum(env: Any) -> torch.Tensor:
    """Σ |τ_m|: the paper's torque-sum penalty (realistic torque use for weak motors)."""
    return torch.sum(torch.abs(env.motor_torque), dim=1)


def power(env: Any) -> torch.Tensor:
    """Σ max(τ_m q̇, 0): positive mechanical motor power [W]."""
    return torch.sum(torch.clamp(env.motor_torque * env.joint_vel, min=0.0), dim=1)


def dof_vel(env: Any) -> torch.Tensor:
    return torch.sum(torch.square(env.joint_vel), dim=1)


def dof_acc(env: Any) -> torch.Tensor:
    return torch.sum(torch.square((env.last_joint_vel - env.joint_vel) / env.dt), dim=1)


def action_rate(env: Any) -> torch.Tensor:
    return torch.sum(torch.square(env.last_actions - env.actions), dim=1)


# ---------------------------------------------------------------- limits and contacts
def dof_pos_limits(env: Any) -> torch.Tensor:
    """Σ distance beyond the soft joint limits."""
    low = (env.soft_joint_limits[:, 0] - env.joint_pos).clamp(min=0.0)
    high = (env.joint_pos - env.soft_joint_limits[:, 1]).clamp(min=0.0)
    return torch.sum(low + high, dim=1)


def torque_limits(env: Any) -> torch.Tensor:
    """Σ motor torque beyond ``soft_torque_limit`` × the limit."""
    excess = env.motor_torque.abs() - env.torque_limit * env.reward_cfg.soft_torque_limit
    return torch.sum(excess.clamp(min=0.0), dim=1)


def collision(env: Any) -> torch.Tensor:
    """Number of penalised bodies (thighs) touching the floor."""
    return torch.sum(env.penalised_contact.float(), dim=1)


def termination(env: Any) -> torch.Tensor:
    """1 on a terminal step that is not a time-out."""
    return env.terminated.float()


def feet_air_time(env: Any) -> torch.Tensor:
    """Σ_feet (t_air − target) at touch-down, only while a planar command is given (legged_gym), or always with
    ``rewards.step_at_zero_command``.

    Reads ``env.first_contact`` and ``env.feet_air_time`` that the environment updates once per step.
    """
    reward = torch.sum((env.feet_air_time - env.reward_cfg.feet_air_time_target) * env.first_contact, dim=1)
    return reward * _stepping(env, planar_only=True)


def single_stance(env: Any) -> torch.Tensor:
    """1 when exactly one foot is on the ground (a walking biped; Cassie's ``no_fly``) while moving, 1 with both
    feet down at a planar command of zero; always one foot with ``rewards.step_at_zero_command``."""
    one = torch.sum(env.foot_contact.int(), dim=1) == 1
    moving = _stepping(env, planar_only=True)
    return (one & moving).float() + (~moving & env.foot_contact.all(dim=1)).float()


def phase_contact(env: Any) -> torch.Tensor:
    """Fraction of feet whose contact matches the gait clock: the left foot is in stance in the first half of
    the cycle, the right foot in the second; both feet while the command is zero (unless
    ``rewards.step_at_zero_command``)."""
    left_stance = torch.sin(2 * torch.pi * env.gait_phase) >= 0
    expected = torch.stack([left_stance, ~left_stance], dim=1)
    moving = _stepping(env, planar_only=False)
    expected = torch.where(moving[:, None], expected, torch.ones_like(expected))
    return (env.foot_contact == expected).float().mean(dim=1)


def feet_contact_forces(env: Any) -> torch.Tensor:
    """Σ_feet contact force above ``max_contact_force``."""
    force = torch.norm(env.foot_force, dim=-1)
    return torch.sum((force - env.reward_cfg.max_contact_force).clamp(min=0.0), dim=1)


def feet_slip(env: Any) -> torch.Tensor:
    """Σ_feet planar foot speed while in contact."""
    return torch.sum(torch.norm(env.foot_vel[:, :, :2], dim=-1) * env.foot_contact, dim=1)


def stand_still(env: Any) -> torch.Tensor:
    """Σ |q − q_default| while the command is zero (never with ``rewards.step_at_zero_command``)."""
    still = (torch.norm(env.commands[:, :2], dim=1) < 0.1) & (env.commands[:, 2].abs() < 0.1)
    if env.reward_cfg.step_at_zero_command:  # a robot stepping in place moves its joints by design
        still = torch.zeros_like(still)
    return torch.sum(torch.abs(env.joint_pos - env.default_joint_pos), dim=1) * still


# ---------------------------------------------------------------- paper: symmetry, and PBRS potentials
def mirror_pairs(robot: Any) -> dict[str, tuple[int, int, float]]:
    """Spring group name → (left joint index, right joint index, mirror sign of the left joint), from the robot's
    ``robot.yaml`` (``spring_groups``, ``joints``, ``mirror_sign``): the joint pairs the symmetry terms compare."""
    return {g.name: (robot.joint_index(g.left), robot.joint_index(g.right),
                     float(robot.mirror_sign[robot.joint_index(g.left)])) for g in robot.spring_groups}


def _pair_deviation(env: Any, group: str) -> tuple[torch.Tensor, torch.Tensor, float]:
    """(left, right) joint angles of ``group`` minus their default, and the pair's mirror sign."""
    left, right, sign = env.mirror_pairs[group]
    q, d = env.joint_pos, env.default_joint_pos
    return q[:, left] - d[left], q[:, right] - d[right], sign


def _mirror_error(env: Any, group: str) -> torch.Tensor:
    """How far a pair is from a mirror-image posture: left − sign·right (for a hip-roll pair whose axes both point
    forward, sign −1: q_L + q_R)."""
    left, right, sign = _pair_deviation(env, group)
    return left - sign * right


def _antiphase_error(env: Any, group: str) -> torch.Tensor:
    """How far a pair is from swinging in antiphase about its default: left + sign·right (hip pitch, sign +1:
    the sum of the two deviations)."""
    left, right, sign = _pair_deviation(env, group)
    return left + sign * right


def symmetry(env: Any) -> torch.Tensor:
    """Left/right symmetry of hip roll and hip pitch (paper Eq. 5, made sensible).

    The printed R = 1/(2·noise_scale) · exp((q1 − q4) + (q2 − q5)) is the exponential of a *signed* sum: it is
    unbounded and grows with one kind of asymmetry. What it intends, "penalise the difference in joint position
    of hip roll and hip pitch with a squared-exponential helper", reads as a bounded kernel of the mirrored
    differences. Bolt's hip-roll axes are both +x, so a mirror-symmetric posture has q_L,HAA = −q_R,HAA; hip
    pitch swings in antiphase about the default pose while walking, so its symmetric error is the sum of the
    deviations. Hence, in (0, 1] and maximal for a symmetric gait:

        R = ½ [exp(−(q_L,HAA + q_R,HAA)²/σ) + exp(−((q_L,HFE − d) + (q_R,HFE − d))²/σ)]

    The paper's 1/(2·noise_scale) prefactor becomes the ½ average; σ is ``rewards.kernel_sigma``.
    """
    sigma = env.reward_cfg.kernel_sigma
    return 0.5 * (_kernel(_mirror_error(env, "hip_roll"), sigma) + _kernel(_antiphase_error(env, "hip_pitch"), sigma))


def orientation_kernel(env: Any) -> torch.Tensor:
    """exp(−(g_x² + g_y²)/σ): uprightness, the PBRS orientation potential."""
    return torch.exp(-orientation(env) / env.reward_cfg.kernel_sigma)


def base_height_kernel(env: Any) -> torch.Tensor:
    """exp(−((z − z_target)/z_target)²/σ): the PBRS base-height potential (error relative to the target)."""
    target = env.reward_cfg.base_height_target
    return _kernel((env.base_pos[:, 2] - target) / target, env.reward_cfg.kernel_sigma)


def joint_regularization(env: Any) -> torch.Tensor:
    """The PBRS joint potential (pbrs-humanoid's Φ_joint, for Bolt's joints):

    ¼ [exp(−q_L,HAA²/σ) + exp(−q_R,HAA²/σ) + exp(−(q_L,HAA + q_R,HAA)²/σ)
       + exp(−((q_L,HFE − d) + (q_R,HFE − d))²/σ)]
    """
    sigma = env.reward_cfg.kernel_sigma
    left, right, _ = _pair_deviation(env, "hip_roll")
    return 0.25 * (_kernel(left, sigma) + _kernel(right, sigma) + _kernel(_mirror_error(env, "hip_roll"), sigma)
                   + _kernel(_antiphase_error(env, "hip_pitch"), sigma))


#: All reward terms by name. ``STATEFUL`` terms depend on the step history, so they cannot be potentials.
REWARD_TERMS: dict[str, RewardFn] = {
    f.__name__: f
    for f in (
        tracking_lin_vel, tracking_ang_vel, lin_vel_z, ang_vel_xy, orientation, base_height, torques,
        torque_sum, power, dof_vel, dof_acc, action_rate, dof_pos_limits, torque_limits, collision,
        termination, feet_air_time, single_stance, phase_contact, feet_contact_forces, feet_slip, stand_still, symmetry,
        orientation_kernel, base_height_kernel, joint_regularization,
    )
}
STATEFUL = frozenset({"dof_acc", "action_rate", "termination", "feet_air_time"})
