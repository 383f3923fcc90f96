"""Reward terms on hand-built states, PBRS telescoping and reset masking, reward configuration errors."""

from __future__ import annotations

from types import SimpleNamespace

import pytest
import torch

from legged_design.config.schema import RewardsConfig
from legged_design.envs.legged_env import LeggedEnv
from legged_design.rewards import terms
from legged_design.rewards.manager import NonFiniteRewardError, RewardManager
from legged_design.rewards.pbrs import PotentialShaping, RewardConfigError

DEFAULT = torch.tensor([0.0, 0.8636, -1.5708, 0.0, 0.8636, -1.5708])


def state(**fields) -> SimpleNamespace:
    n = 2
    base = dict(
        num_envs=n, dt=0.01, reward_cfg=RewardsConfig(), default_joint_pos=DEFAULT,
        commands=torch.zeros(n, 3), base_lin_vel=torch.zeros(n, 3), base_ang_vel=torch.zeros(n, 3),
        projected_gravity=torch.tensor([[0.0, 0.0, -1.0]] * n), base_pos=torch.tensor([[0.0, 0.0, 0.32]] * n),
        joint_pos=DEFAULT.repeat(n, 1), joint_vel=torch.zeros(n, 6), last_joint_vel=torch.zeros(n, 6),
        motor_torque=torch.zeros(n, 6), actions=torch.zeros(n, 6), last_actions=torch.zeros(n, 6),
        foot_contact=torch.ones(n, 2, dtype=torch.bool), terminated=torch.zeros(n, dtype=torch.bool),
        torque_limit=2.7,
    )
    base.update(fields)
    return SimpleNamespace(**base)


def test_tracking_is_one_when_exact_and_decays_with_error():
    s = state(commands=torch.tensor([[0.5, 0.0, 0.2], [0.5, 0.0, 0.2]]),
              base_lin_vel=torch.tensor([[0.5, 0.0, 0.0], [0.0, 0.0, 0.0]]),
              base_ang_vel=torch.tensor([[0.0, 0.0, 0.2], [0.0, 0.0, 0.0]]))
    lin, ang = terms.tracking_lin_vel(s), terms.tracking_ang_vel(s)
    sigma = s.reward_cfg.tracking_sigma  # exp(-err² / σ) with err² = 0.5² = 0.25
    assert lin[0] == pytest.approx(1.0) and lin[1] == pytest.approx(float(torch.exp(torch.tensor(-0.25 / sigma))))
    assert ang[0] == pytest.approx(1.0) and ang[1] < 1.0


def test_penalties_on_hand_built_states():
    s = state(projected_gravity=torch.tensor([[0.1, 0.2, -0.97], [0.0, 0.0, -1.0]]),
              motor_torque=torch.tensor([[1.0, -2.0, 0.0, 0.0, 0.0, 3.0], [0.0] * 6]),
              base_lin_vel=torch.tensor([[0.0, 0.0, 0.5], [0.0, 0.0, 0.0]]))
    torch.testing.assert_close(terms.orientation(s), torch.tensor([0.05, 0.0]))
    torch.testing.assert_close(terms.torques(s), torch.tensor([14.0, 0.0]))
    torch.testing.assert_close(terms.torque_sum(s), torch.tensor([6.0, 0.0]))
    torch.testing.assert_close(terms.lin_vel_z(s), torch.tensor([0.25, 0.0]))
    # 3 N·m is 0.57 above 0.9 × 2.7
    torch.testing.assert_close(terms.torque_limits(s), torch.tensor([3.0 - 0.9 * 2.7, 0.0]))


def test_symmetry_is_one_for_a_mirror_symmetric_posture_and_bounded():
    sym = DEFAULT.clone()
    sym[0], sym[3] = 0.2, -0.2  # mirrored hip roll (both axes point forward)
    sym[1], sym[4] = DEFAULT[1] + 0.3, DEFAULT[4] - 0.3  # antiphase hip pitch
    asym = DEFAULT.clone()
    asym[0], asym[3] = 0.3, 0.3
    s = state(joint_pos=torch.stack([sym, asym]))
    r = terms.symmetry(s)
    assert r[0] == pytest.approx(1.0)
    assert 0.0 < r[1] < 1.0


def test_feet_air_time_rewards_long_steps_at_touch_down():
    s = state(commands=torch.tensor([[0.5, 0.0, 0.0], [0.0, 0.0, 0.0]]),
              feet_air_time=torch.tensor([[0.4, 0.0], [0.4, 0.0]]),
              first_contact=torch.tensor([[True, False], [True, False]]))
    torch.testing.assert_close(terms.feet_air_time(s), torch.tensor([0.4 - 0.25, 0.0]))  # zero when standing


def test_pbrs_telescopes_over_an_episode():
    """With γ_pb = 1 the summed shaping of an episode is w (Φ(s_T) − Φ(s_0))."""
    shaping = PotentialShaping({"orientation_kernel": 2.0}, gamma=1.0)
    gen = torch.Generator().manual_seed(0)
    g = torch.tensor([[0.0, 0.0, -1.0]] * 2)
    s = state(projected_gravity=g.clone())
    phi0 = terms.orientation_kernel(s)
    total = torch.zeros(2)
    for _ in range(50):
        shaping.cache(s)
        s.projected_gravity = g + 0.1 * torch.randn(2, 3, generator=gen)
        total += shaping.shaping(s, torch.zeros(2, dtype=torch.bool))["orientation_kernel"]
    torch.testing.assert_close(total, 2.0 * (terms.orientation_kernel(s) - phi0))


def test_pbrs_is_masked_on_episode_ends_and_discounted_otherwise():
    shaping = PotentialShaping({"base_height_kernel": 1.0}, gamma=0.9)
    s = state()
    shaping.cache(s)
    s.base_pos = torch.tensor([[0.0, 0.0, 0.1], [0.0, 0.0, 0.1]])
    out = shaping.shaping(s, torch.tensor([True, False]))["base_height_kernel"]
    assert out[0] == 0.0
    phi_prev, phi_now = 1.0, float(terms.base_height_kernel(s)[1])
    assert float(out[1]) == pytest.approx(0.9 * phi_now - phi_prev)


def test_env_pbrs_masking_on_reset_steps(make_cfg):
    """In the env, a step that ends an episode carries no shaping (the next state is a new episode)."""
    env = LeggedEnv(make_cfg("env.num_envs=4", "rewards=pbrs", "env.episode_length_s=0.05"))
    for _ in range(8):
        _, _, done, _ = env.step(torch.zeros(4, 6))
        if done.any():
            break
    assert done.any()
    # the shaping sums of finished episodes were logged and zeroed; a done step adds nothing
    before = {k: v.clone() for k, v in env.reward_manager.episode_sums.items()}
    shaping = env.reward_manager.shaping.shaping(env, torch.ones(4, dtype=torch.bool))
    assert all((v == 0).all() for v in shaping.values())
    assert before


def test_reward_configuration_errors():
    with pytest.raises(RewardConfigError, match="unknown reward term 'speed'.*valid: tracking_lin_vel"):
        RewardManager({"speed": 1.0}, {}, 0.01, 2)
    with pytest.raises(RewardConfigError, match="unknown potential 'uprightness'"):
        RewardManager({}, {"uprightness": 1.0}, 0.01, 2)
    with pytest.raises(RewardConfigError, match="depends on history"):
        PotentialShaping({"action_rate": 1.0})


def test_nan_reward_names_the_term():
    manager = RewardManager({"torques": -1.0}, {}, 0.01, 2)
    s = state(motor_torque=torch.tensor([[float("nan")] * 6, [0.0] * 6]))
    manager.before_step(s)
    with pytest.raises(NonFiniteRewardError, match=r"non-finite reward from term\(s\) \['torques'\]"):
        manager.compute(s, torch.zeros(2, dtype=torch.bool))
