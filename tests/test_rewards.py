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
from legged_design.robots.description import robot_spec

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
        torque_limit=robot_spec().actuator.torque_limit, mirror_pairs=terms.mirror_pairs(robot_spec()),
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
    # Bolt's 2.7 N·m motors (robot.yaml): 3 N·m is 0.57 above 0.9 × 2.7
    torch.testing.assert_close(terms.torque_limits(s), torch.tensor([0.57, 0.0]))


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
              first_contact=torch.tensor([[True, False], [True, False]]),
              reward_cfg=RewardsConfig(step_at_zero_command=False))
    torch.testing.assert_close(terms.feet_air_time(s), torch.tensor([0.4 - 0.25, 0.0]))  # zero when standing


@pytest.mark.parametrize("step", [False, True])
def test_at_a_zero_command_the_gait_terms_ask_for_stance_or_for_stepping_in_place(step):
    """Robot 0 stands on both feet, robot 1 stands on its left foot at the clock's left-stance phase; both are
    told to stand still. By default standing on both feet wins; with step_at_zero_command the stepping robot does."""
    s = state(reward_cfg=RewardsConfig(step_at_zero_command=step), gait_phase=torch.tensor([0.25, 0.25]),
              foot_contact=torch.tensor([[True, True], [True, False]]),
              feet_air_time=torch.tensor([[0.0, 0.0], [0.0, 0.4]]),
              first_contact=torch.tensor([[False, False], [False, True]]),
              joint_pos=torch.stack([DEFAULT, DEFAULT + 0.2]))
    phase, stance, air = terms.phase_contact(s), terms.single_stance(s), terms.feet_air_time(s)
    still = terms.stand_still(s)
    if step:
        assert phase[1] > phase[0] and stance[1] > stance[0] and air[1] > 0.0
        assert torch.all(still == 0.0)
    else:
        assert phase[0] > phase[1] and stance[0] > stance[1] and torch.all(air == 0.0)
        assert still[1] > still[0] == 0.0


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


def test_env_pbrs_shapes_running_steps_and_masks_reset_steps(make_cfg):
    """In the env, a step that continues an episode carries w (γΦ(s') − Φ(s)) per potential, Φ computed here by
    hand from the state; a step that ends an episode carries none (its successor is a new episode). One batch
    holds both kinds of step."""
    weights = {"orientation_kernel": 0.5, "base_height_kernel": 2.0, "joint_regularization": 1.0}
    gamma = 0.9
    env = LeggedEnv(make_cfg("env.num_envs=4", "rewards=pbrs", f"rewards.pbrs_gamma={gamma}",
                             "rewards.potentials={" + ", ".join(f"{k}: {w}" for k, w in weights.items()) + "}"))
    sigma, target, d = env.reward_cfg.kernel_sigma, env.reward_cfg.base_height_target, env.default_joint_pos

    def phi(e) -> dict[str, torch.Tensor]:
        g, z, q = e.projected_gravity, e.base_pos[:, 2], e.joint_pos

        def k(x):
            return torch.exp(-x ** 2 / sigma)

        return {"orientation_kernel": torch.exp(-(g[:, 0] ** 2 + g[:, 1] ** 2) / sigma),
                "base_height_kernel": k((z - target) / target),
                "joint_regularization": 0.25 * (k(q[:, 0]) + k(q[:, 3]) + k(q[:, 0] + q[:, 3])
                                                + k(q[:, 1] - d[1] + q[:, 4] - d[4]))}

    gen = torch.Generator().manual_seed(0)
    for _ in range(3):  # leave the spawn pose
        env.step(0.5 * torch.randn(4, 6, generator=gen))
    env.episode_length_buf[[0, 2]] = env.max_episode_length  # envs 0 and 2 time out on the next step
    seen = {}
    real = env.reward_manager.shaping.shaping

    def spy(e, done):
        seen.update(done=done.clone(), phi_next=phi(e), out=real(e, done))  # s' before the resets
        return seen["out"]

    env.reward_manager.shaping.shaping = spy
    phi_prev = phi(env)
    sums = {k: v.clone() for k, v in env.reward_manager.episode_sums.items()}
    _, _, done, _ = env.step(0.5 * torch.randn(4, 6, generator=gen))
    assert done.tolist() == [True, False, True, False] and torch.equal(seen["done"], done)
    running = ~done
    assert set(seen["out"]) == set(weights)
    for name, w in weights.items():
        unmasked = w * (gamma * seen["phi_next"][name] - phi_prev[name])
        out = seen["out"][name]
        torch.testing.assert_close(out[running], unmasked[running])
        assert (out[done] == 0).all()
        assert (unmasked[done].abs() > 1e-3).all()  # the mask, not the states, makes it zero
        # the running episodes accumulated the shaping (the finished ones were logged and zeroed)
        delta = env.reward_manager.episode_sums[f"pbrs_{name}"] - sums[f"pbrs_{name}"]
        torch.testing.assert_close(delta[running], out[running])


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
