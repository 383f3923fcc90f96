"""The device-resident step path: the environment and the PPO runner on the simulation's device.

On this machine the warp rows run on warp's CPU device, through the same code as on a GPU (zero-copy torch views
of the warp arrays, the substep program and the checks inside captured graphs, one host synchronisation per
policy step); the CUDA rows skip where torch sees no GPU. The equivalence of a training iteration on warp and on
``mujoco.batch`` uses the tolerances of the backend equivalence test (``tests/test_warp_sim.py``).
"""

from __future__ import annotations

from contextlib import contextmanager

import pytest
import torch
from rsl_rl.runners import OnPolicyRunner
from tensordict import TensorDict
from test_warp_sim import QPOS_TOL, QVEL_TOL

import legged_design.envs.legged_env as legged_env
from legged_design.envs.legged_env import LeggedEnv
from legged_design.rl import runner_config, runner_device
from legged_design.runtime import seed_everything
from legged_design.sim.warp_sim import warp_available

needs_warp = pytest.mark.skipif(warp_available() is not None, reason=f"warp backend: {warp_available()}")
needs_cuda = pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device (torch sees none)")

#: (sim overrides) of the rows: mujoco_batch, warp on the CPU, warp on a GPU.
BACKENDS = {
    "mujoco_batch": ["sim.backend=mujoco_batch"],
    "warp_cpu": ["sim.backend=warp", "sim.device=cpu"],
    "warp_cuda": ["sim.backend=warp", "sim.device=cuda:0"],
}
ROWS = [pytest.param("mujoco_batch"), pytest.param("warp_cpu", marks=needs_warp),
        pytest.param("warp_cuda", marks=[needs_warp, needs_cuda])]

#: A configuration that meets every event within a few steps: short episodes (resets), frequent pushes,
#: per-robot mass levels (the schema's mass curriculum), the command curriculum judged every few steps.
BUSY = ["env.num_envs=6", "env.episode_length_s=0.06", "env.domain_rand.push_interval_s=0.03",
        "env.commands.curriculum=true", "env.curriculum_interval=3", "env.commands.resampling_time_s=0.04"]


def _tensors(node, path: str = ""):
    """(path, tensor) of every tensor below ``node`` (tensors, TensorDicts, dicts, lists, tuples)."""
    if isinstance(node, torch.Tensor):
        yield path, node
    elif isinstance(node, TensorDict):
        for key, value in node.items():
            yield from _tensors(value, f"{path}.{key}")
    elif isinstance(node, dict):
        for key, value in node.items():
            yield from _tensors(value, f"{path}.{key}")
    elif isinstance(node, list | tuple):
        for i, value in enumerate(node):
            yield from _tensors(value, f"{path}[{i}]")


def _off_device(node, device: torch.device, path: str) -> list[str]:
    return [f"{p} on {t.device}" for p, t in _tensors(node, path) if t.device != device]


STATE = ("base_pos", "base_quat", "base_lin_vel", "base_ang_vel", "projected_gravity", "joint_pos", "joint_vel",
         "motor_torque", "foot_contact", "commands", "friction", "added_mass", "spring_stiffness", "actions",
         "terminated", "time_outs", "episode_length_buf", "gait_phase", "feet_air_time")


@pytest.mark.parametrize("backend", ROWS)
def test_every_tensor_the_env_returns_is_on_its_device(make_cfg, backend):
    env = LeggedEnv(make_cfg(*BACKENDS[backend], *BUSY))
    expected = torch.device("cpu") if backend != "warp_cuda" else torch.device("cuda:0")
    assert env.device == expected and env.sim.torch_device == expected
    gen = torch.Generator().manual_seed(0)
    resets = 0
    for _ in range(12):
        actions = (0.5 * torch.randn(env.num_envs, env.num_actions, generator=gen)).to(env.device)
        obs, reward, done, extras = env.step(actions)
        resets += int(done.sum())
        bad = (_off_device(obs, env.device, "obs") + _off_device(reward, env.device, "reward")
               + _off_device(done, env.device, "done") + _off_device(extras, env.device, "extras"))
        assert not bad, bad
        assert obs.device == env.device and reward.dtype == torch.float32 and done.dtype == torch.bool
        assert set(obs.keys()) == {"policy", "critic"}
    assert resets > 0  # the reset path ran too
    for name in STATE:
        assert getattr(env, name).device == env.device, name
    for name in ("t_qpos", "t_qvel", "t_ctrl", "t_sensordata", "t_actuator_force", "t_qfrc_spring", "t_site_xpos"):
        assert getattr(env.sim, name).device == env.device, name


@pytest.mark.parametrize("backend", [p for p in ROWS if p.values[0] != "mujoco_batch"])
def test_the_runner_and_its_storage_follow_the_env_device(make_cfg, backend):
    cfg = make_cfg(*BACKENDS[backend], "env.num_envs=4", "train.num_steps_per_env=4", "env.episode_length_s=0.05")
    env = LeggedEnv(cfg)
    assert cfg.train.device is None and runner_device(cfg.train, env) == str(env.device)
    runner = OnPolicyRunner(env, runner_config(cfg.train), log_dir=None, device=runner_device(cfg.train, env))
    runner.learn(1)
    storage = runner.alg.storage
    held = {name: value for name, value in vars(storage).items() if list(_tensors(value))}
    assert {"observations", "actions", "rewards", "dones"} <= set(held)
    bad = [m for name, value in held.items() for m in _off_device(value, env.device, name)]
    bad += [f"actor.{n} on {p.device}" for n, p in runner.alg.actor.named_parameters() if p.device != env.device]
    assert not bad, bad
    # another runner device is taken as configured (rsl_rl then moves the env's tensors itself)
    cfg.train.device = "cpu"
    assert runner_device(cfg.train, env) == "cpu"


def _one_iteration(make_cfg, backend: str):
    """One seeded PPO iteration of 8 robots × 12 steps with resets; the env, the runner's storage, the losses and
    the actor's weights after the update."""
    cfg = make_cfg(*BACKENDS[backend], "env.num_envs=8", "train.num_steps_per_env=12", "env.episode_length_s=0.1")
    seed_everything(int(cfg.seed))
    env = LeggedEnv(cfg)
    runner = OnPolicyRunner(env, runner_config(cfg.train), log_dir=None, device=runner_device(cfg.train, env))
    losses = []
    runner.iteration_callbacks.append(lambda run, it, loss, stats: losses.append(loss))
    runner.learn(1, init_at_random_ep_len=True)
    weights = {k: v.detach().clone() for k, v in runner.alg.actor.state_dict().items()}
    return env, runner.alg.storage, losses[0], weights


#: Observation terms that are functions of velocities (the equivalence test's velocity tolerance); the others
#: are positions, orientations, commands or actions (its position tolerance).
VELOCITY_TERMS = {"base_lin_vel", "base_ang_vel", "joint_vel"}


@needs_warp
def test_a_training_iteration_on_warp_cpu_matches_mujoco_batch(make_cfg):
    """The same seed, one PPO iteration on each backend: the same episode ends, the stored observations, actions
    and rewards within the backend equivalence tolerances, the same losses and, after the update, the same actor
    to those tolerances. The env and the runner on warp run the device-resident path (on the CPU device)."""
    env_b, st_b, loss_b, w_b = _one_iteration(make_cfg, "mujoco_batch")
    env_w, st_w, loss_w, w_w = _one_iteration(make_cfg, "warp_cpu")
    assert env_w.sim.backend == "warp" and env_b.sim.backend == "mujoco_batch"
    torch.testing.assert_close(st_w.dones, st_b.dones, rtol=0, atol=0)
    assert st_b.dones.any()  # episodes ended and restarted within the iteration
    for key, group in (("policy", env_b.obs_policy), ("critic", env_b.obs_critic)):
        start = 0
        for name, dim in group.layout():
            tol = QVEL_TOL if name in VELOCITY_TERMS else QPOS_TOL
            torch.testing.assert_close(st_w.observations[key][..., start : start + dim],
                                       st_b.observations[key][..., start : start + dim], rtol=0, atol=tol,
                                       msg=lambda m, key=key, name=name: f"{key}.{name}: {m}")
            start += dim
    torch.testing.assert_close(st_w.actions, st_b.actions, rtol=0, atol=QPOS_TOL)
    torch.testing.assert_close(st_w.rewards, st_b.rewards, rtol=0, atol=QPOS_TOL)
    assert st_b.rewards.abs().max() > 100 * QPOS_TOL  # rewards that could differ by more
    assert loss_w.keys() == loss_b.keys()
    for key in loss_b:
        assert loss_w[key] == pytest.approx(loss_b[key], rel=QPOS_TOL, abs=QPOS_TOL), key
    moved = max(float((w_b[k] - w_w[k]).abs().max()) for k in w_b)
    assert moved < QPOS_TOL


@contextmanager
def _counting_host_syncs(monkeypatch):
    """Count the calls of the step path's host synchronisation (``host_sync.to_host``, as the env calls it)."""
    calls = []
    real = legged_env.to_host

    def counted(packed: torch.Tensor) -> torch.Tensor:
        calls.append(packed.numel())
        return real(packed)

    monkeypatch.setattr(legged_env, "to_host", counted)
    yield calls


@needs_warp
def test_a_policy_step_synchronises_with_the_host_once(make_cfg, monkeypatch):
    """Every step waits for the device exactly once, whatever it meets: resets with mass levels and designs,
    pushes, command resampling, curriculum judgements (the flags, the tracking reward and the mass-level ratio
    travel in that one transfer)."""
    env = LeggedEnv(make_cfg("sim.backend=warp", *BUSY, "control=S", "env.design_rand.enabled=true"))
    assert env.mass_levels is not None and env.curriculum.tracks
    with _counting_host_syncs(monkeypatch) as calls:
        resets = 0
        for _ in range(10):
            _, _, done, _ = env.step(torch.zeros(env.num_envs, env.num_actions))
            resets += int(done.sum())
    assert resets > 0
    assert env.curriculum_statistics()["steps"] == env.num_envs  # judged at step 9, one step since
    assert len(calls) == 10
    # terminated, time-out and diverged masks, reward finiteness, two overflow flags, tracking, mass ratio
    n = env.num_envs
    assert set(calls) == {3 * n + 1 + 2 + n + n}


@needs_warp
def test_the_step_names_the_device_of_every_tensor_it_makes(make_cfg):
    """With torch's default device made unusable ("meta"), the warp env still steps, resets and draws: every
    tensor of the step path is made on the env's device or, for the host's draws and bookkeeping, explicitly on
    the host; nothing depends on the default device (which on a GPU would put it on the wrong side)."""
    env = LeggedEnv(make_cfg("sim.backend=warp", *BUSY, "control=S", "env.design_rand.enabled=true",
                             "env.commands.heading_command=true"))
    actions = torch.zeros(env.num_envs, env.num_actions)
    torch.set_default_device("meta")
    try:
        dones = 0
        for _ in range(10):
            obs, reward, done, _ = env.step(actions)
            dones += int(done.sum())
    finally:
        torch.set_default_device(None)
    assert dones > 0 and torch.isfinite(obs["policy"]).all() and reward.device.type == "cpu"


@needs_warp
@needs_cuda
def test_on_a_gpu_nothing_but_the_one_transfer_waits_for_the_device(make_cfg, monkeypatch):
    """torch's synchronisation checks raise on any synchronising torch call in the step, except in the one transfer
    (warp's own waits are not seen by them: the graph replay issues none)."""
    env = LeggedEnv(make_cfg(*BACKENDS["warp_cuda"], *BUSY))
    actions = torch.zeros(env.num_envs, env.num_actions, device=env.device)
    # the first run of each warp program is direct, the second captures it: warm up past both, resets included
    # (BUSY's short episodes reset every robot within a few steps)
    for _ in range(6):
        env.step(actions)
    real = legged_env.to_host

    def allowed(packed: torch.Tensor) -> torch.Tensor:
        torch.cuda.set_sync_debug_mode(0)
        try:
            return real(packed)
        finally:
            torch.cuda.set_sync_debug_mode("error")

    monkeypatch.setattr(legged_env, "to_host", allowed)
    torch.cuda.set_sync_debug_mode("error")
    try:
        for _ in range(10):
            env.step(actions)
    finally:
        torch.cuda.set_sync_debug_mode(0)
    assert env.sim.num_diverged == 0


def test_the_runner_device_is_a_declared_choice(make_cfg):
    from legged_design.config.schema import check_config
    from legged_design.errors import ConfigError

    assert make_cfg().train.device is None  # the simulation's device
    check_config(make_cfg("train.device=cuda:0"))
    with pytest.raises(ConfigError, match=r"train\.device = 'tpu' is out of range: must be one of None, 'cpu'"):
        check_config(make_cfg("train.device=tpu"))


@pytest.mark.parametrize("backend", ROWS)
def test_the_state_the_env_keeps_is_its_own_copy_not_the_simulation_s_buffers(make_cfg, backend):
    # a reset runs a forward pass over the simulation's buffers: the other robots' state must stay as stepped
    env = LeggedEnv(make_cfg(*BACKENDS[backend], "env.num_envs=4"))
    for _ in range(3):
        env.step(torch.zeros(env.num_envs, env.num_actions, device=env.device))
    kept = {name: getattr(env, name).clone() for name in ("motor_torque", "base_pos", "base_ang_vel", "joint_pos")}
    env.reset_idx(torch.tensor([0]))
    for name, before in kept.items():
        assert torch.equal(getattr(env, name)[1:], before[1:]), name


@pytest.mark.parametrize("backend", ROWS)
def test_episode_lengths_written_into_the_buffer_reach_the_terminations(make_cfg, backend):
    env = LeggedEnv(make_cfg(*BACKENDS[backend], "env.num_envs=4"))
    env.episode_length_buf[2:] = env.max_episode_length  # in place, as a test or a script would
    env.step(torch.zeros(env.num_envs, env.num_actions, device=env.device))
    assert env.time_outs.tolist() == [False, False, True, True]
    assert env.episode_length_buf.tolist() == [1, 1, 0, 0]  # the two timed out and were reset
