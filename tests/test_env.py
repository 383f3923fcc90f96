"""LeggedEnv as an rsl_rl VecEnv: observation layouts, step contract, control types, per-joint motors, the mirror,
configured event and termination terms, bad inputs; generic behaviour on every robot of the tests."""

from __future__ import annotations

import re

import numpy as np
import pytest
import torch
from hydra.errors import ConfigCompositionException
from omegaconf import open_dict
from robot_cases import ROBOTS, robot_overrides

from legged_design.config.env import EVENT_TERM_NAMES, TERMINATION_TERM_NAMES
from legged_design.config.schema import ObsTermConfig
from legged_design.control import ControlError
from legged_design.envs.events import EVENT_TERMS
from legged_design.envs.legged_env import LeggedEnv
from legged_design.envs.observations import ObservationError
from legged_design.envs.springs import SpringFileError
from legged_design.envs.symmetry import mirror_augmentation
from legged_design.envs.terminations import MIN_BASE_HEIGHT_FRACTION, TERMINATION_TERMS
from legged_design.rewards.params import TermParamError
from legged_design.rewards.pbrs import RewardConfigError
from legged_design.sim.warp_sim import warp_available


def test_default_and_paper_observation_layouts(make_cfg):
    env = LeggedEnv(make_cfg("env.num_envs=4"))
    assert env.obs_policy.dim == 35
    assert [n for n, _ in env.obs_policy.layout()][0] == "base_height"
    paper = LeggedEnv(make_cfg("env.num_envs=4", "env/observations=paper"))
    assert paper.obs_policy.dim == 39  # the paper's 33 + the previous action
    assert dict(paper.obs_policy.layout()) == {
        "base_pos": 3, "base_quat": 4, "base_lin_vel": 3, "base_ang_vel": 3, "joint_pos": 6, "joint_vel": 6,
        "commands": 3, "foot_contact": 2, "projected_gravity": 3, "last_action": 6,
    }
    obs = paper.get_observations()
    assert obs["critic"].shape == (4, 39 + 1 + 1 + 12)  # + friction, added mass, spring (K, q0)


@pytest.mark.parametrize("robot", ROBOTS)
def test_observation_widths_follow_the_robots_joints_and_feet(make_cfg, robot):
    """15 + 3J + F values by default (J joints, F feet), the paper's 19 + 3J + F, and a per-foot clock of 2F."""
    env = LeggedEnv(make_cfg("env.num_envs=2", *robot_overrides(robot)))
    nj, nf = env.robot.num_joints, env.robot.num_feet
    assert env.num_actions == nj and env.num_feet == nf
    assert env.obs_policy.dim == 15 + 3 * nj + nf
    assert env.feet_air_time.shape == env.first_contact.shape == (2, nf)
    paper = LeggedEnv(make_cfg("env.num_envs=2", "env/observations=paper", *robot_overrides(robot)))
    assert paper.obs_policy.dim == 19 + 3 * nj + nf
    cfg = make_cfg("env.num_envs=2", *robot_overrides(robot))
    with open_dict(cfg):
        cfg.env.observations.policy["foot_phase"] = ObsTermConfig()
    assert dict(LeggedEnv(cfg).obs_policy.layout())["foot_phase"] == 2 * nf


@pytest.mark.parametrize("robot", ROBOTS)
def test_step_contract_fresh_tensors_dones_and_time_outs(make_cfg, robot):
    env = LeggedEnv(make_cfg("env.num_envs=6", "env.episode_length_s=0.1", *robot_overrides(robot)))
    first = env.get_observations()
    kept = first["policy"].clone()
    zeros = torch.zeros(6, env.num_actions)
    obs, reward, done, extras = env.step(zeros)
    assert obs["policy"].data_ptr() != first["policy"].data_ptr()
    torch.testing.assert_close(first["policy"], kept)  # the previous observation was not touched
    assert reward.shape == (6,) and done.shape == (6,)
    for _ in range(12):  # 0.1 s episodes end by time-out
        obs, reward, done, extras = env.step(zeros)
        if done.any():
            break
    assert done.any()
    assert (extras["time_outs"] <= done).all()
    assert extras["time_outs"].any()
    assert any(k.startswith("rew_") for k in extras["log"])


@pytest.mark.parametrize("backend", [
    "mujoco_batch",
    pytest.param("warp", marks=pytest.mark.skipif(warp_available() is not None, reason=f"warp: {warp_available()}")),
])
@pytest.mark.parametrize("control", ["P", "V", "T", "S"])
def test_every_control_type_steps_and_limits_motor_torque(make_cfg, control, backend):
    env = LeggedEnv(make_cfg(f"control={control}", "env.num_envs=8", f"sim.backend={backend}"))
    gen = torch.Generator().manual_seed(0)
    limit = torch.as_tensor(env.torque_limit, dtype=torch.float32)
    for _ in range(20):
        obs, reward, done, _ = env.step(3.0 * torch.randn(8, 6, generator=gen))
        assert torch.isfinite(obs["policy"]).all() and torch.isfinite(reward).all()
        assert (env.motor_torque.abs() <= limit + 1e-6).all()


@pytest.mark.parametrize("robot", ROBOTS)
def test_each_joint_saturates_at_its_own_motors_limit(make_cfg, robot):
    """Torque actions far beyond every limit from rest: each joint's motor gives its own peak torque (a Go1 knee
    35.55 N·m, a hip 23.7 N·m), and ``control.torque_limit`` sets one limit for all joints."""
    env = LeggedEnv(make_cfg("control=T", "env.num_envs=2", "env.decimation=1", "env.init.base_lin_vel=0",
                             "env.init.base_ang_vel=0", "env.domain_rand.push_robots=false", *robot_overrides(robot)))
    np.testing.assert_array_equal(env.torque_limit, env.robot.torque_limits)
    env.step(torch.full((2, env.num_actions), 10.0))
    np.testing.assert_allclose(env.sim.actuator_force, np.broadcast_to(env.robot.torque_limits, (2, env.num_actions)),
                               rtol=1e-9)
    if env.robot.name == "go1":
        by_name = dict(zip(env.robot.joint_names, env.sim.actuator_force[0], strict=True))
        assert by_name["FL_calf_joint"] == pytest.approx(35.55) and by_name["RR_hip_joint"] == pytest.approx(23.7)
        assert by_name["FR_thigh_joint"] == pytest.approx(23.7)
    one = LeggedEnv(make_cfg("control=T", "env.num_envs=2", "env.decimation=1", "control.torque_limit=1.5",
                             *robot_overrides(robot)))
    one.step(torch.full((2, one.num_actions), -10.0))
    np.testing.assert_allclose(one.sim.actuator_force, -1.5, rtol=1e-9)


def test_p_law_matches_the_formula(make_cfg):
    env = LeggedEnv(make_cfg("control=P", "env.num_envs=4"))
    env.substep_hook = hook = _Recorder()
    action = 0.3 * torch.ones(4, 6)
    env.step(action)
    q, qd, tau = hook.q[-1], hook.qd[-1], hook.tau[-1]
    law = env.law
    expected = law.kp * (0.3 * law.action_scale + law.default_joint_pos - q) - law.kd * qd
    np.testing.assert_allclose(tau, np.clip(expected, -law.torque_limit, law.torque_limit), rtol=1e-6,
                               atol=1e-7)  # float32 action


def test_gains_are_the_robots_and_a_configured_map_overrides_matched_joints(make_cfg):
    """Each law's gains and action scale come from robot.yaml (``control.P`` / ``T`` / ``V``); ``control.kp`` etc.
    override the joints their keys match and leave the others at the robot's."""
    for law in ("P", "T", "V"):
        env = LeggedEnv(make_cfg(f"control={law}", "env.num_envs=1"))
        gains = env.robot.gains[law]
        np.testing.assert_array_equal(env.law.action_scale, gains.action_scale)
        if law != "T":
            np.testing.assert_array_equal(env.law.kp, gains.kp)
            np.testing.assert_array_equal(env.law.kd, gains.kd)
    env = LeggedEnv(make_cfg("control=P", "env.num_envs=1", "++control.kp={HFE: 9.0}", "+control.action_scale.FL=0.1"))
    robot = env.robot.gains["P"]
    hfe = env.robot.select_joints("HFE")
    assert env.law.kp[hfe].tolist() == [9.0, 9.0]
    others = np.setdiff1d(np.arange(6), hfe)
    np.testing.assert_array_equal(env.law.kp[others], robot.kp[others])
    assert env.law.action_scale.tolist() == [0.1, 0.1, 0.1] + robot.action_scale[3:].tolist()


def test_spring_acts_on_the_measured_angle_and_not_on_the_motor(make_cfg):
    env = LeggedEnv(make_cfg("control=S", "env.num_envs=3",
                             "++control.spring.stiffness={HAA: 0.5, HFE: 1.0, KFE: 2.0}",
                             "++control.spring.rest_angle={FL_HAA: 0.1, FR_HAA: -0.1, HFE: 0.5, KFE: -1.0}"))
    env.substep_hook = hook = _Recorder()
    env.step(torch.zeros(3, 6))
    k = np.array([0.5, 1.0, 2.0, 0.5, 1.0, 2.0])
    q0 = np.array([0.1, 0.5, -1.0, -0.1, 0.5, -1.0])
    np.testing.assert_allclose(hook.spring[-1], -k * (hook.q[-1] - q0), atol=1e-9)
    np.testing.assert_allclose(hook.tau[-1], 0.0, atol=1e-12)  # T base law, zero action: no motor torque


def test_added_mass_is_applied_per_environment(make_cfg):
    env = LeggedEnv(make_cfg("env.num_envs=4"))
    env.set_fixed_added_mass(3.0)
    env.reset_all()
    base = env.base_id
    assert env.sim.batch.expanded("body_mass")[:, base] == pytest.approx(0.63446156 + 3.0)
    assert (env.added_mass == 3.0).all()


@pytest.mark.parametrize("robot", ROBOTS)
def test_mirror_is_an_involution_and_follows_the_description(make_cfg, robot):
    """Mirroring twice gives the observation back; once, the joint terms are the description's mirror_joints, the
    contacts its mirror_feet, the lateral components of the base velocity and gravity flip, and so do the roll
    and yaw rates and the lateral and yaw commands."""
    env = LeggedEnv(make_cfg("env.num_envs=5", *robot_overrides(robot)))
    gen = torch.Generator().manual_seed(0)
    for _ in range(5):
        obs, *_ = env.step(torch.randn(5, env.num_actions, generator=gen))
    for group in (env.obs_policy, env.obs_critic):
        x = group.compute(env)
        torch.testing.assert_close(group.mirror(env, group.mirror(env, x)), x)
        m = group.mirror(env, x)
        start, part = 0, {}
        for name, dim in group.layout():
            part[name] = slice(start, start + dim)
            start += dim
        lateral = env.robot.lateral_axis
        for name in ("joint_pos", "joint_vel", "last_action"):
            expected = env.robot.mirror_joints(x[:, part[name]].numpy())
            np.testing.assert_array_equal(m[:, part[name]].numpy(), expected.astype(np.float32))
        np.testing.assert_array_equal(m[:, part["foot_contact"]].numpy(),
                                      env.robot.mirror_feet(x[:, part["foot_contact"]].numpy()))
        for name in ("base_lin_vel", "projected_gravity"):
            sign = torch.ones(3)
            sign[lateral] = -1.0
            torch.testing.assert_close(m[:, part[name]], x[:, part[name]] * sign, rtol=0, atol=0)
        ang = -torch.ones(3)
        ang[lateral] = 1.0
        torch.testing.assert_close(m[:, part["base_ang_vel"]], x[:, part["base_ang_vel"]] * ang, rtol=0, atol=0)
        command = torch.tensor([-1.0 if lateral == 0 else 1.0, -1.0 if lateral == 1 else 1.0,
                                -1.0 if lateral != 2 else 1.0])  # planar velocity: polar; yaw rate: axial
        torch.testing.assert_close(m[:, part["commands"]], x[:, part["commands"]] * command, rtol=0, atol=0)


def test_a_term_of_selected_joints_or_feet_keeps_them_and_mirrors_within_them(make_cfg):
    """``joint_pos: {joints: [HFE, KFE]}`` keeps the four pitch joints in joint order (the hip rolls out), and the
    term still mirrors: its mirror is the full term's mirror restricted to them (the critic's copy of the policy
    terms, free of noise, compared)."""
    cfg = make_cfg("env.num_envs=3", "+env.observations.policy.joint_pos.joints=[HFE,KFE]",
                   "+env.observations.policy.foot_contact.feet=[FL,FR]")
    env = LeggedEnv(cfg)
    full = LeggedEnv(make_cfg("env.num_envs=3"))
    assert env.obs_policy.dim == full.obs_policy.dim - 2
    assert env.obs_critic.dim == full.obs_critic.dim - 2
    gen = torch.Generator().manual_seed(0)
    actions = torch.randn(3, env.num_actions, generator=gen)
    for e in (env, full):
        for _ in range(3):
            e.step(actions)
    keep = [env.robot.joint_names.index(n) for n in ("FL_HFE", "FL_KFE", "FR_HFE", "FR_KFE")]
    part = dict(env.obs_critic.layout())
    assert part["joint_pos"] == 4 and part["foot_contact"] == 2
    x, y = env.obs_critic.compute(env), full.obs_critic.compute(full)
    start = [n for n, _ in env.obs_critic.layout()].index("joint_pos")
    at = sum(d for _, d in env.obs_critic.layout()[:start])
    full_at = sum(d for _, d in full.obs_critic.layout()[:start])
    torch.testing.assert_close(x[:, at:at + 4], y[:, full_at:full_at + 6][:, keep])
    mx, my = env.obs_critic.mirror(env, x), full.obs_critic.mirror(full, y)
    torch.testing.assert_close(mx[:, at:at + 4], my[:, full_at:full_at + 6][:, keep])
    torch.testing.assert_close(env.obs_critic.mirror(env, mx), x)


@pytest.mark.parametrize(("override", "message"), [
    ("+env.observations.policy.joint_pos.joints=[FL_HFE]", "joint_pos.joints: the mirror image FR_HFE"),
    ("+env.observations.policy.joint_vel.joints=[elbow]", "joint_vel.joints: ['elbow'] match no joint of bolt"),
    ("+env.observations.policy.base_lin_vel.joints=[HFE]", "base_lin_vel.joints: base_lin_vel has no value per "
                                                           "joint; select joints on joint_pos"),
])
def test_a_bad_selection_of_an_observation_term_is_one_line(make_cfg, override, message):
    from legged_design.envs.observations import ObservationError

    with pytest.raises(ObservationError, match=re.escape(message)) as err:
        LeggedEnv(make_cfg("env.num_envs=2", override))
    assert "\n" not in str(err.value)


@pytest.mark.parametrize("robot", ROBOTS)
def test_the_mirrored_clock_is_the_clock_of_the_mirrored_feet(make_cfg, robot):
    """The mirrored robot's clock puts each foot where the original's mirror-image foot is: the per-foot phases of
    the mirrored gait clock are the original's, feet swapped (half a cycle on for a biped's alternation and a
    trot)."""
    cfg = make_cfg("env.num_envs=3", *robot_overrides(robot))
    with open_dict(cfg):
        cfg.env.observations.policy["foot_phase"] = ObsTermConfig()
    env = LeggedEnv(cfg)
    with torch.inference_mode():
        env.gait_phase[:] = torch.tensor([0.1, 0.35, 0.8])
    x = env.obs_policy.compute(env)
    m = env.obs_policy.mirror(env, x)
    start, part = 0, {}
    for name, dim in env.obs_policy.layout():
        part[name] = slice(start, start + dim)
        start += dim
    s, c = m[:, part["gait_phase"]].T.double()
    mirrored_phase = torch.remainder(torch.atan2(s, c) / (2 * torch.pi), 1.0)
    offsets = torch.tensor(env.robot.gait_offsets)
    mirrored_feet = torch.remainder(mirrored_phase[:, None] + offsets, 1.0)
    original_feet = torch.remainder(env.gait_phase.double()[:, None] + offsets, 1.0)
    torch.testing.assert_close(mirrored_feet, original_feet[:, env.robot.foot_mirror_index], atol=1e-6, rtol=0)
    nf = env.num_feet
    foot = x[:, part["foot_phase"]]
    torch.testing.assert_close(foot[:, :nf].double(), torch.sin(2 * torch.pi * original_feet), atol=1e-5, rtol=0)
    torch.testing.assert_close(m[:, part["foot_phase"]][:, :nf], foot[:, :nf][:, env.robot.foot_mirror_index])


def test_mirror_of_a_left_leg_pose_is_the_right_leg_pose_with_hip_roll_negated(make_cfg):
    """Joint order FL_HAA, FL_HFE, FL_KFE, FR_HAA, FR_HFE, FR_KFE; both hip-roll axes point forward, so the mirror
    swaps the legs and negates hip roll; observations mirror about the sagittal plane term by term."""
    left = [0.2, 0.5, -1.0, 0.0, 0.0, 0.0]
    right = [0.0, 0.0, 0.0, -0.2, 0.5, -1.0]
    default, paper = (LeggedEnv(make_cfg("env.num_envs=1", f"env/observations={o}")) for o in ("default", "paper"))
    np.testing.assert_array_equal(default.robot.mirror_joints(np.array(left)), right)
    _, mirrored_actions = mirror_augmentation(default, actions=torch.tensor([left]))
    torch.testing.assert_close(mirrored_actions[1], torch.tensor(right))
    half = np.sqrt(0.5)
    # term: (value, its mirror image, worked out by hand)
    by_hand = {
        "commands": ([0.6, 0.2, 0.8], [0.6, -0.2, -0.8]),  # lateral velocity and yaw rate change sign
        "base_lin_vel": ([0.5, 0.3, 0.1], [0.5, -0.3, 0.1]),
        "base_ang_vel": ([0.1, 0.2, 0.3], [-0.1, 0.2, -0.3]),  # roll and yaw rates flip, pitch rate stays
        "projected_gravity": ([0.1, 0.2, -0.97], [0.1, -0.2, -0.97]),  # leaning left becomes leaning right
        "base_pos": ([1.0, 0.5, 0.3], [1.0, -0.5, 0.3]),
        "base_quat": ([half, 0.0, 0.0, half], [half, 0.0, 0.0, -half]),  # yaw +90° becomes yaw -90°
        "base_height": ([0.3], [0.3]),
        "joint_pos": (left, right), "joint_vel": (left, right), "last_action": (left, right),
        "foot_contact": ([1.0, 0.0], [0.0, 1.0]),  # left foot down becomes right foot down
        "gait_phase": ([0.0, 1.0], [0.0, -1.0]),  # phase 0 becomes phase 1/2: the other leg leads
        "friction": ([0.8], [0.8]), "added_mass": ([2.0], [2.0]),
        "spring": ([0.5, 1.0, 2.0, 0.0, 0.0, 0.0, 0.1, 0.7, -1.4, 0.0, 0.0, 0.0],
                   [0.0, 0.0, 0.0, 0.5, 1.0, 2.0, 0.0, 0.0, 0.0, -0.1, 0.7, -1.4]),
    }
    for env in (default, paper):
        for group in (env.obs_policy, env.obs_critic):
            names = [n for n, _ in group.layout()]
            x = torch.tensor([sum((by_hand[n][0] for n in names), [])])
            expected = torch.tensor([sum((by_hand[n][1] for n in names), [])])
            torch.testing.assert_close(group.mirror(env, x), expected)


def _mirror_state(env, qpos: np.ndarray, qvel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The state mirrored about the world x-z plane: base y, roll and yaw negated, legs swapped by the mirror map."""
    b, v = env.base_qpos, env.base_qvel
    qa, va = env.qpos_adr.numpy(), env.qvel_adr.numpy()
    mq, mv = qpos.copy(), qvel.copy()
    mq[b + 1] *= -1  # y
    mq[[b + 4, b + 6]] *= -1  # quaternion (w, x, y, z): x and z flip, i.e. roll and yaw negated
    mq[qa] = env.robot.mirror_joints(qpos[qa])
    mv[v + 1] *= -1  # world-frame lateral velocity
    mv[[v + 3, v + 5]] *= -1  # body-frame roll and yaw rates
    mv[va] = env.robot.mirror_joints(qvel[va])
    return mq, mv


@pytest.mark.parametrize("robot", ROBOTS)
def test_mirrored_actions_from_a_mirrored_state_give_the_mirrored_trajectory(make_cfg, robot):
    """Robot 1 starts in the mirror image of robot 0's state and receives the mirrored actions: MuJoCo gives the
    mirrored trajectory, and robot 1's observation is the mirror of robot 0's (the Bolt model is symmetric up to
    its CAD inertias, so agreement is to a tolerance)."""
    env = LeggedEnv(make_cfg("env.num_envs=2", "control=P", "env.domain_rand.randomize_friction=false",
                             "env.domain_rand.push_robots=false", "env.observations.add_noise=false",
                             "env.domain_rand.added_mass_range=[0,0]", *robot_overrides(robot)))  # the same mass
    nj = env.num_actions
    gen = torch.Generator().manual_seed(3)
    for _ in range(5):  # a generic state for robot 0: spawn yaw, joint noise and velocities, then a few steps
        env.step(0.3 * torch.randn(2, nj, generator=gen))
    q, qd = env.sim.qpos[0].copy(), env.sim.qvel[0].copy()
    q[env.base_qpos + 1] = 0.1  # off the plane of symmetry (the floor is the same everywhere)
    assert abs(q[env.base_qpos + 6]) > 1e-2  # and yawed
    mq, mqd = _mirror_state(env, q, qd)
    env.sim.reset(np.array([0, 1]), np.stack([q, mq]), np.stack([qd, mqd]))
    env.commands_gen.set_fixed(torch.tensor([[0.4, 0.2, 0.5], [0.4, -0.2, -0.5]]))
    shift = env.gait.mirror_shift(env.robot.foot_mirror_index)  # 1/2: the other side leads
    with torch.inference_mode():  # the env's buffers are inference tensors
        env.gait_phase[1] = torch.remainder(env.gait_phase[0] + shift, 1.0)
    # the asymmetric inertias leave errors of about 2e-3 (q), 3e-2 (qd), 1e-2 (observations) after 20 steps; a
    # mirror without the hip-roll sign flip is off by 2e-2, 0.8 and 0.1 or more at every step
    for _ in range(20):
        a = 0.5 * torch.randn(1, nj, generator=gen)
        _, _, done, _ = env.step(torch.cat([a, a[:, env.mirror_index] * env.mirror_sign]))
        assert not done.any()
        mq, mqd = _mirror_state(env, env.sim.qpos[0], env.sim.qvel[0])
        np.testing.assert_allclose(env.sim.qpos[1], mq, atol=5e-3)
        np.testing.assert_allclose(env.sim.qvel[1], mqd, atol=0.1)
        for group in (env.obs_policy, env.obs_critic):
            obs = group.compute(env)
            torch.testing.assert_close(obs[1:], group.mirror(env, obs[:1]), atol=3e-2, rtol=0)
    assert np.abs(env.sim.qpos[0] - q).max() > 0.05  # the robots moved: a real trajectory, not a standstill


def test_bad_inputs_give_one_line_errors(make_cfg, tmp_path):
    env = LeggedEnv(make_cfg("env.num_envs=2"))
    with pytest.raises(ValueError, match=r"actions have shape \(2, 5\); expected .* \(2, 6\)"):
        env.step(torch.zeros(2, 5))
    with pytest.raises(ControlError, match="negative"):
        LeggedEnv(make_cfg("control=S", "env.num_envs=2", "++control.spring.stiffness={HAA: -1.0, HFE: 0, KFE: 0}"))
    with pytest.raises(ControlError, match="matches no joint"):
        LeggedEnv(make_cfg("env.num_envs=2", "++control.kp.HIP=1.0"))
    with pytest.raises(ControlError, match="control.type='X'"):
        LeggedEnv(make_cfg("env.num_envs=2", "control.type=X"))
    with pytest.raises(SpringFileError, match="not found; run the optimize stage"):
        LeggedEnv(make_cfg("control=S", "env.num_envs=2", f"control.spring.theta_file={tmp_path / 'no.json'}"))
    with pytest.raises(RewardConfigError, match="unknown reward term 'tracking'"):
        LeggedEnv(make_cfg("env.num_envs=2", "+rewards.scales.tracking=1.0"))
    with pytest.raises(RewardConfigError, match=r"rewards.params.symmetry.mirror: .*'hip'.*match no joint"):
        LeggedEnv(make_cfg("env.num_envs=2", "++rewards.params.symmetry.mirror=[hip]"))
    with pytest.raises(TermParamError, match="env.events: unknown event term 'shove'"):
        LeggedEnv(make_cfg("env.num_envs=2", "env.events.terms=[spawn_state,spawn_on_floor]",
                           "+env.events.params.shove={max_vel: 1.0}"))
    with pytest.raises(TermParamError, match=r"env.terminations.params.bad_orientation: unknown parameter 'tilt'"):
        LeggedEnv(make_cfg("env.num_envs=2", "+env.terminations.params.bad_orientation={tilt: 1.0}"))
    cfg = make_cfg("env.num_envs=2")
    with open_dict(cfg):
        cfg.env.observations.policy["height"] = ObsTermConfig()
    with pytest.raises(ObservationError, match="unknown observation term 'height'"):
        LeggedEnv(cfg)
    with pytest.raises(ConfigCompositionException):
        make_cfg("env.num_envs=many")


def test_the_event_and_termination_terms_are_the_configured_ones(make_cfg):
    """The managers build their terms from configuration: the listed terms in order, a switch drops its term, a
    term's own parameters win over the shared settings, and the lowest base height defaults to the robot's."""
    assert set(EVENT_TERM_NAMES) == set(EVENT_TERMS) and set(TERMINATION_TERM_NAMES) == set(TERMINATION_TERMS)
    env = LeggedEnv(make_cfg("env.num_envs=2"))
    assert list(env.events.terms) == list(EVENT_TERM_NAMES)
    assert list(env.terminations.terms) == list(TERMINATION_TERM_NAMES)
    assert env.events.terms["spawn_state"].params == {"joint_pos_noise": env.env_cfg.init.joint_pos_noise,
                                                      "base_lin_vel": env.env_cfg.init.base_lin_vel,
                                                      "base_ang_vel": env.env_cfg.init.base_ang_vel}
    assert env.terminations.terms["base_too_low"].params == {"min_height": 0.15}  # conf/robot/bolt.yaml
    env = LeggedEnv(make_cfg("env.num_envs=2", "env.domain_rand.push_robots=false", "env.terminations.contact=false",
                             "+env.events.params.spawn_state={joint_pos_noise: 0.0}",
                             "+env.terminations.params.bad_orientation={max_tilt: 0.5}",
                             "env.terminations.terms=[bad_orientation]"))
    assert "push" not in env.events.terms and list(env.terminations.terms) == ["bad_orientation"]
    assert env.terminations.terms["bad_orientation"].params == {"max_tilt": 0.5}
    np.testing.assert_allclose(env.joint_pos.numpy(), np.broadcast_to(env.host.default_joint_pos.numpy(), (2, 6)),
                               atol=1e-6)  # no joint noise at the spawn
    go1 = LeggedEnv(make_cfg("env.num_envs=2", *robot_overrides("go1")))
    height = go1.terminations.terms["base_too_low"].params["min_height"]
    assert height == pytest.approx(MIN_BASE_HEIGHT_FRACTION * go1.robot.nominal_base_height)


class _Recorder:
    def __init__(self) -> None:
        self.q, self.qd, self.tau, self.spring = [], [], [], []

    def __call__(self, q, qd, tau, spring) -> None:
        self.q.append(q)
        self.qd.append(qd)
        self.tau.append(tau)
        self.spring.append(spring)


def test_symmetry_augmentation_trains_with_rsl_rl(make_cfg, monkeypatch):
    """With rsl_rl's symmetry extension on (data augmentation), every PPO mini-batch of the update is doubled by
    the Bolt mirror: the stored samples first, unchanged, then their mirror images, in which the left leg's joints
    sit in the right leg's slots with robot.yaml's signs (hip roll negated), the feet swap and the lateral command
    and yaw rate change sign; mirroring the mirror gives the stored samples back exactly."""
    import json
    from pathlib import Path

    import yaml

    import legged_design.envs.symmetry as symmetry
    from legged_design.resources import ROBOTS_DIR
    from legged_design.stages.train import run_training

    spec = yaml.safe_load((ROBOTS_DIR / "bolt" / "robot.yaml").read_text())
    assert spec["joints"] == ["FL_HAA", "FL_HFE", "FL_KFE", "FR_HAA", "FR_HFE", "FR_KFE"]
    assert spec["mirror"]["joints"] == [["FL_HAA", "FR_HAA", -1], ["FL_HFE", "FR_HFE", 1], ["FL_KFE", "FR_KFE", 1]]
    # slot of the mirrored robot <- (sign, slot of the original): the legs swap, hip roll changes sign
    joint_map = {3: (-1.0, 0), 4: (1.0, 1), 5: (1.0, 2), 0: (-1.0, 3), 1: (1.0, 4), 2: (1.0, 5)}

    calls = []

    def recording(env, obs=None, actions=None):
        out = mirror_augmentation(env, obs=obs, actions=actions)
        calls.append((env, None if obs is None else obs.clone(), None if actions is None else actions.clone(), out))
        return out

    # rsl_rl resolves the configured name when it builds PPO: it gets the recording wrapper
    monkeypatch.setattr(symmetry, "mirror_augmentation", recording)
    cfg = make_cfg("train.max_iterations=1", "selection.enabled=false",
                   "++train.algorithm.symmetry_cfg.use_data_augmentation=true",
                   "++train.algorithm.symmetry_cfg.data_augmentation_func="
                   "legged_design.envs.symmetry:mirror_augmentation")
    summary = run_training(cfg)
    assert summary["iterations"] == 1
    alg = cfg.train.algorithm
    mini_batch = int(cfg.env.num_envs) * int(cfg.train.num_steps_per_env) // int(alg.num_mini_batches)
    augmented = [c for c in calls if c[1] is not None]
    # every mini-batch of every epoch was augmented (the other calls mirror the actor's means for the mirror loss)
    assert len(augmented) == int(alg.num_learning_epochs) * int(alg.num_mini_batches)
    for env, obs, actions, (obs2, actions2) in augmented:
        assert obs.batch_size[0] == actions.shape[0] == mini_batch
        assert obs2.batch_size[0] == actions2.shape[0] == 2 * mini_batch
        assert set(obs2.keys()) == {"policy", "critic"}
        torch.testing.assert_close(actions2[:mini_batch], actions, rtol=0, atol=0)
        mirrored = actions2[mini_batch:]
        for slot, (sign, source) in joint_map.items():
            torch.testing.assert_close(mirrored[:, slot], sign * actions[:, source], rtol=0, atol=0)
        for key, group in (("policy", env.obs_policy), ("critic", env.obs_critic)):
            x, m = obs[key], obs2[key][mini_batch:]
            torch.testing.assert_close(obs2[key][:mini_batch], x, rtol=0, atol=0)
            start, part = 0, {}
            for name, dim in group.layout():
                part[name] = slice(start, start + dim)
                start += dim
            for name in ("joint_pos", "joint_vel", "last_action"):
                if name in part:
                    xs, ms = x[:, part[name]], m[:, part[name]]
                    for slot, (sign, source) in joint_map.items():
                        torch.testing.assert_close(ms[:, slot], sign * xs[:, source], rtol=0, atol=0)
            c = part["commands"]
            torch.testing.assert_close(m[:, c], x[:, c] * torch.tensor([1.0, -1.0, -1.0]), rtol=0, atol=0)
            if "foot_contact" in part:
                torch.testing.assert_close(m[:, part["foot_contact"]], x[:, part["foot_contact"]].flip(-1),
                                           rtol=0, atol=0)
            assert not torch.equal(m, x)  # a real batch of a walking robot is not its own mirror image
        back, back_actions = mirror_augmentation(env, obs=obs2[mini_batch:], actions=mirrored)
        torch.testing.assert_close(back_actions[mini_batch:], actions, rtol=0, atol=0)
        for key in ("policy", "critic"):
            torch.testing.assert_close(back[key][mini_batch:], obs[key], rtol=0, atol=0)
    # the extension's mirror loss is logged for the iteration (rsl_rl logs it only with symmetry on)
    record = json.loads((Path(cfg.run_dir) / "train" / "progress.jsonl").read_text().splitlines()[-1])
    assert np.isfinite(record["symmetry"]) and record["symmetry"] >= 0.0


@pytest.mark.parametrize("robot", ROBOTS[1:])
def test_every_robot_trains_an_iteration_with_mirror_augmentation(make_cfg, monkeypatch, robot):
    """A PPO iteration with rsl_rl's symmetry extension on another robot than Bolt: every augmented mini-batch's
    mirror image is the robot's own mirror (its joints and signs, its feet), and mirroring it again gives the
    batch back."""
    import legged_design.envs.symmetry as symmetry
    from legged_design.stages.train import run_training

    seen = []

    def recording(env, obs=None, actions=None):
        out = mirror_augmentation(env, obs=obs, actions=actions)
        if obs is not None:
            seen.append((env, obs.clone(), actions.clone(), out))
        return out

    monkeypatch.setattr(symmetry, "mirror_augmentation", recording)  # rsl_rl resolves the name when it builds PPO
    cfg = make_cfg("train.max_iterations=1", "selection.enabled=false", "env.num_envs=8",
                   "++train.algorithm.symmetry_cfg.use_data_augmentation=true",
                   "++train.algorithm.symmetry_cfg.data_augmentation_func="
                   "legged_design.envs.symmetry:mirror_augmentation", *robot_overrides(robot))
    assert run_training(cfg)["iterations"] == 1
    assert seen
    env, obs, actions, (obs2, actions2) = seen[0]
    n = actions.shape[0]
    expected = env.robot.mirror_joints(actions.numpy())
    np.testing.assert_array_equal(actions2[n:].numpy(), expected.astype(np.float32))
    start, part = 0, {}
    for name, dim in env.obs_policy.layout():
        part[name] = slice(start, start + dim)
        start += dim
    contact = obs["policy"][:, part["foot_contact"]].numpy()
    np.testing.assert_array_equal(obs2["policy"][n:, part["foot_contact"]].numpy(), env.robot.mirror_feet(contact))
    back, back_actions = mirror_augmentation(env, obs=obs2[n:], actions=actions2[n:])
    torch.testing.assert_close(back_actions[n:], actions, rtol=0, atol=0)
    torch.testing.assert_close(back["policy"][n:], obs["policy"], rtol=0, atol=1e-6)


@pytest.mark.parametrize("command, widens", [(0.0, True), (1.0, False)])
def test_curricula_advance_on_the_running_interval_when_tracking_is_good(make_cfg, command, widens):
    """Every ``curriculum_interval`` steps the curricula judge all robots' tracking since the last update (no
    finished episode needed): a robot at rest tracks a zero command (widen) but not 1 m/s (hold)."""
    env = LeggedEnv(make_cfg(
        "env.num_envs=8", "env.curriculum_interval=5", "env.commands.curriculum=true",
        f"env.commands.ranges.lin_vel_x=[{command},{command}]", "env.commands.ranges.lin_vel_y=[0,0]",
        "env.commands.ranges.ang_vel_yaw=[0,0]", "env.commands.standing_fraction=0",
        "env.commands.small_command_threshold=0", "env.init.base_lin_vel=0", "env.init.base_ang_vel=0",
        "env.init.joint_pos_noise=0", "env.domain_rand.push_robots=false",
        "env.domain_rand.added_mass_range=[0,3]", "env.domain_rand.added_mass_curriculum=true",
        "env.domain_rand.added_mass_curriculum_mode=global", "env.commands.turning_fraction=0",
        "env.domain_rand.added_mass_start=0", "env.domain_rand.added_mass_step=0.25",
    ))
    hi0 = env.commands_gen.lin_vel_x[1]
    zeros = torch.zeros(env.num_envs, env.num_actions)
    for _ in range(4):
        env.step(zeros)
    stats = env.curriculum_statistics()
    assert stats["steps"] == 4 * env.num_envs and stats["fall_rate"] == 0.0
    max_tracking = env.reward_manager.scales["tracking_lin_vel"] / env.dt
    assert (stats["tracking"] > env.env_cfg.commands.curriculum_threshold * max_tracking) == widens
    env.step(zeros)  # the 5th step judges the interval and starts a new one
    assert env.curriculum_statistics()["steps"] == 0
    step = env.env_cfg.commands.curriculum_step
    assert env.commands_gen.lin_vel_x[1] == pytest.approx(hi0 + step if widens else hi0)
    assert env.added_mass_hi == pytest.approx(0.25 if widens else 0.0)


def test_the_forward_range_widens_on_the_robots_asked_for_its_top_not_on_the_mean(make_cfg):
    """Seven robots tracking a zero command keep the population mean high; the one asked for the top of the
    range cannot follow 1 m/s from rest, so the range holds (the population mean alone would widen it)."""
    env = LeggedEnv(make_cfg(
        "env.num_envs=8", "env.curriculum_interval=5", "env.commands.curriculum=true",
        "env.commands.ranges.lin_vel_x=[0,1]", "env.init.base_lin_vel=0", "env.init.base_ang_vel=0",
        "env.init.joint_pos_noise=0", "env.domain_rand.push_robots=false",
    ))
    command = torch.zeros(8, 3)
    command[7, 0] = 1.0
    env.set_fixed_command(command)
    env.reset_all()
    zeros = torch.zeros(env.num_envs, env.num_actions)
    for _ in range(4):
        env.step(zeros)
    stats = env.curriculum_statistics()
    max_tracking = env.reward_manager.scales["tracking_lin_vel"] / env.dt
    threshold = env.env_cfg.commands.curriculum_threshold * max_tracking
    assert stats["top_steps"] == 4 and stats["tracking"] > threshold > stats["top_tracking"]
    env.step(zeros)
    assert env.commands_gen.lin_vel_x[1] == pytest.approx(1.0)


@pytest.mark.parametrize("fraction", [0.0, 0.5])
def test_a_widened_forward_range_keeps_a_fraction_of_commands_in_the_initial_range(make_cfg, fraction):
    env = LeggedEnv(make_cfg("env.num_envs=4000", "env.commands.ranges.lin_vel_x=[0,1]",
                             f"env.commands.curriculum_base_fraction={fraction}", "env.commands.standing_fraction=0",
                             "env.commands.turning_fraction=0"))
    gen = env.commands_gen
    gen.lin_vel_x = [0.0, 4.0]  # as if the curriculum had widened it
    gen.resample(torch.arange(env.num_envs))
    in_initial = float((gen.commands[:, 0] <= 1.0).float().mean())
    assert in_initial == pytest.approx(0.25 + 0.75 * fraction, abs=0.03)  # uniform on [0, 4] puts 1/4 below 1
    with pytest.raises(ValueError, match="curriculum_base_fraction=1.5 must lie in"):
        LeggedEnv(make_cfg("env.num_envs=2", "env.commands.curriculum_base_fraction=1.5"))


def test_commands_stand_turn_in_place_or_walk_in_the_configured_shares(make_cfg):
    env = LeggedEnv(make_cfg("env.num_envs=4000", "env.commands.standing_fraction=0.2",
                             "env.commands.turning_fraction=0.3", "env.commands.turning_min_yaw_rate=0.4",
                             "env.commands.ranges.ang_vel_yaw=[-1,1]", "env.commands.small_command_threshold=0"))
    gen = env.commands_gen
    gen.resample(torch.arange(env.num_envs))
    cmd = gen.commands
    planar_zero = torch.all(cmd[:, :2] == 0, dim=1)
    stand = planar_zero & (cmd[:, 2] == 0)
    turn = planar_zero & (cmd[:, 2] != 0)
    assert float(stand.float().mean()) == pytest.approx(0.2, abs=0.03)
    assert float(turn.float().mean()) == pytest.approx(0.3, abs=0.03)
    rates = cmd[turn, 2]
    assert torch.all(rates.abs() >= 0.4) and torch.all(rates.abs() <= 1.0)
    assert 0.4 < float((rates > 0).float().mean()) < 0.6  # both directions
    with pytest.raises(ValueError, match="standing_fraction \\+ turning_fraction = 1.2"):
        LeggedEnv(make_cfg("env.num_envs=2", "env.commands.standing_fraction=0.5", "env.commands.turning_fraction=0.7"))
