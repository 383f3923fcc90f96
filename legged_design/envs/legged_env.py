"""LeggedEnv: legged_gym's ``LeggedRobot`` step logic on batched MuJoCo, as an rsl_rl ``VecEnv``.

All buffer updates run under ``torch.inference_mode`` (as rsl_rl's collection loop does), so the env can be
stepped both inside and outside it.

One policy step (``step``):

1. clip the actions, cache the PBRS potentials Φ(s);
2. apply the control law for ``decimation`` physics substeps (P/T/S run inside MuJoCo; V between substeps);
3. refresh the state views; update foot air time; resample commands on their timer; push robots;
4. terminations (floor contact of body, hips or thighs; tilt; base height; diverged simulations) and time-outs;
5. rewards (terms × dt, plus PBRS shaping masked on episode ends), per-term episode sums;
6. reset the finished environments (randomised pose, velocity, friction, added mass), update the curricula;
7. observations, built fresh every step (rsl_rl keeps a reference to the previous ones).

Every simulation is its own world, so there are no environment origins: each robot spawns at the origin.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import mujoco
import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf
from rsl_rl.env import VecEnv
from tensordict import TensorDict

from legged_design.config.saved import missing_keys
from legged_design.config.schema import EnvConfig, RewardsConfig, motor_torque_limit
from legged_design.control import ControlError, ControlLaw, check_spring, make_control_law
from legged_design.design.params import NUM_PARAMS, DesignBounds, theta_to_joint
from legged_design.envs.commands import CommandGenerator
from legged_design.envs.curriculum import MassLevels
from legged_design.envs.design_sampling import DesignSampler
from legged_design.envs.observations import ObservationGroup
from legged_design.envs.quaternion import from_yaw, rotate_inverse
from legged_design.errors import ConfigError
from legged_design.rewards.manager import RewardManager
from legged_design.rewards.terms import mirror_pairs
from legged_design.robots.description import RobotDescription, load_robot
from legged_design.sim import make_sim


def _plain(node: Any, schema: type, where: str) -> Any:
    """An OmegaConf node as an instance of its schema dataclass (an untyped node is validated against ``schema``
    on the way); anything else unchanged. A node that lacks a key of the schema is refused, never completed with
    a default it was not run with: a saved ``config.yaml`` is loaded with
    :func:`legged_design.config.saved.load_saved_config`, which fills and names missing keys."""
    if isinstance(node, DictConfig):
        missing = missing_keys(node, schema)
        if missing:
            raise ConfigError(f"{where} lacks the key{'s' if len(missing) > 1 else ''} "
                              f"{', '.join(where + '.' + k for k in missing[:5])}; load saved configurations with "
                              "legged_design.config.saved.load_saved_config (it fills them from the schema, "
                              "and says so)")
        return OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(schema), node))
    return node


#: Called after every physics substep when set: (q_start, qd_start, motor_torque, spring_torque), each (N, nj)
#: numpy arrays; q/qd at the start of the substep, the torques applied during it.
SubstepHook = Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray], None]


class LeggedEnv(VecEnv):
    """Batched legged-robot environment.

    Args:
        cfg: the root configuration (:class:`legged_design.config.schema.Config` or an equivalent DictConfig);
            reads ``robot``, ``env``, ``control``, ``rewards`` and ``seed``.
        num_envs: overrides ``cfg.env.num_envs`` when given.
        device: torch device of the returned tensors (the simulator's host arrays are on the CPU whatever
            ``cfg.sim`` selects).
    """

    def __init__(self, cfg: Any, num_envs: int | None = None, device: str = "cpu") -> None:
        self.cfg = cfg
        # plain dataclass copies for the per-step reads (an OmegaConf attribute read costs microseconds)
        env_cfg = _plain(cfg.env, EnvConfig, "env")
        self.env_cfg = env_cfg
        self.device = torch.device(device)
        self.num_envs = int(num_envs if num_envs is not None else env_cfg.num_envs)
        self.robot: RobotDescription = load_robot(cfg.robot.name)
        nj = self.robot.num_joints
        self.num_actions = nj
        self.gen = torch.Generator().manual_seed(int(cfg.seed))
        self.np_rng = np.random.default_rng(int(cfg.seed))

        # ---------------------------------------------------------------- control law and model
        c = cfg.control
        self.law: ControlLaw = make_control_law(
            c.type, c.spring_base, self.robot.joint_names, self.robot.default_joint_pos,
            dict(c.action_scale), dict(c.kp), dict(c.kd), motor_torque_limit(cfg),
        )
        model = self.robot.load_model()
        model.opt.timestep = float(env_cfg.sim_dt)
        self.law.configure_model(model)
        self.sim = make_sim(model, self.num_envs, cfg.sim, int(env_cfg.num_threads))
        self.decimation = int(env_cfg.decimation)
        if self.decimation < 1:
            raise ValueError(f"env.decimation={self.decimation} must be at least 1")
        self.sim_dt = float(env_cfg.sim_dt)
        self.dt = self.sim_dt * self.decimation
        self.max_episode_length = int(np.ceil(env_cfg.episode_length_s / self.dt))
        self.episode_length_s = float(env_cfg.episode_length_s)
        self._index_model(model)

        # ---------------------------------------------------------------- constant tensors
        self.default_joint_pos = torch.tensor(self.robot.default_joint_pos, dtype=torch.float32)
        self.mirror_index = torch.as_tensor(self.robot.mirror_index)
        self.mirror_sign = torch.tensor(self.robot.mirror_sign, dtype=torch.float32)
        self.mirror_pairs = mirror_pairs(self.robot)
        self.torque_limit = motor_torque_limit(cfg)
        # the drive's torque-speed envelope, applied per substep through each simulation's actuator force range
        self.motor_envelope = bool(c.motor_envelope)
        self._forcerange = self.sim.expand("actuator_forcerange") if self.motor_envelope else None
        self._envelope_bound = np.zeros(self.num_envs)  # per robot: joint-substeps the envelope bound the torque
        self._envelope_substeps = 0
        self._action_scale = torch.tensor(self.law.action_scale, dtype=torch.float64)
        self._ctrl_offset = torch.tensor(
            self.law.default_joint_pos if self.law.base_law == "P" else np.zeros(nj), dtype=torch.float64
        )
        self.clip_actions = float(c.clip_actions)
        rng = model.jnt_range[self.joint_ids]
        mid, half = rng.mean(axis=1), 0.5 * (rng[:, 1] - rng[:, 0]) * cfg.rewards.soft_dof_pos_limit
        self.soft_joint_limits = torch.tensor(np.stack([mid - half, mid + half], axis=1), dtype=torch.float32)
        self.joint_range = torch.tensor(rng, dtype=torch.float32)
        self._gravity = torch.tensor([[0.0, 0.0, -1.0]]).expand(self.num_envs, 3)

        # ---------------------------------------------------------------- per-environment model fields
        self._body_mass = self.sim.expand("body_mass")
        self._base_mass = float(model.body_mass[self.base_id])
        self._geom_friction = self.sim.expand("geom_friction")
        self.friction = torch.ones(self.num_envs)
        self.added_mass = torch.zeros(self.num_envs)
        self.spring_stiffness = torch.zeros(self.num_envs, nj)
        self.spring_rest_angle = torch.zeros(self.num_envs, nj)
        dr = env_cfg.domain_rand
        lo, hi = dr.added_mass_range
        if lo > hi or lo < 0:
            raise ValueError(f"env.domain_rand.added_mass_range=[{lo}, {hi}] must satisfy 0 <= low <= high")
        self.added_mass_hi = float(dr.added_mass_start if dr.added_mass_curriculum else hi)
        self.added_mass_lo = float(lo)
        mode = str(dr.added_mass_curriculum_mode)
        self.mass_levels: MassLevels | None = None
        if dr.added_mass_curriculum and mode == "per_robot":
            self.mass_levels = MassLevels(self.num_envs, lo, hi, float(dr.added_mass_step),
                                          float(env_cfg.commands.curriculum_threshold), self.gen,
                                          init_max_mass=float(dr.added_mass_init_max),
                                          below_fraction=float(dr.added_mass_below_fraction),
                                          above_fraction=float(dr.added_mass_above_fraction))
        self.fixed_added_mass: torch.Tensor | None = None

        # ---------------------------------------------------------------- buffers
        n = self.num_envs
        self.commands_gen = CommandGenerator(env_cfg.commands, n, self.dt, self.gen)
        self.actions = torch.zeros(n, nj)
        self.last_actions = torch.zeros(n, nj)
        self.last_joint_vel = torch.zeros(n, nj)
        self.feet_air_time = torch.zeros(n, 2)
        self.last_contacts = torch.zeros(n, 2, dtype=torch.bool)
        self.first_contact = torch.zeros(n, 2, dtype=torch.bool)
        self.episode_length_buf = torch.zeros(n, dtype=torch.long)
        self.terminated = torch.zeros(n, dtype=torch.bool)
        self.time_outs = torch.zeros(n, dtype=torch.bool)
        self.common_step_counter = 0
        self.push_interval = max(1, round(dr.push_interval_s / self.dt))
        self.substep_hook: SubstepHook | None = None
        self.gait_frequency = float(env_cfg.gait_frequency)
        self.gait_phase = torch.zeros(n)
        """Phase φ ∈ [0, 1) of a gait clock at ``env.gait_frequency``, random at reset (an observation term)."""
        self.num_diverged = 0
        self._metric_logs: list[tuple[dict[str, float], int]] = []
        # curricula judge the running interval: tracking reward summed over all robots and steps, and falls
        self._cur_tracking = 0.0
        self._cur_falls = 0
        self._cur_steps = 0
        self._top_tracking = 0.0
        self._top_steps = 0

        self.reward_cfg = _plain(cfg.rewards, RewardsConfig, "rewards")
        self.reward_manager = RewardManager(
            dict(cfg.rewards.scales), dict(cfg.rewards.potentials), self.dt, n,
            float(cfg.rewards.pbrs_gamma), bool(cfg.rewards.only_positive_rewards),
        )
        self._promote_terms = [str(t) for t in dr.added_mass_promote_terms]
        if self.mass_levels is not None:
            missing = [t for t in self._promote_terms if t not in self.reward_manager.scales]
            if missing or not self._promote_terms:
                raise ConfigError(f"env.domain_rand.added_mass_promote_terms={self._promote_terms}: "
                                  f"{missing or 'none'} not among the weighted reward terms "
                                  f"({', '.join(self.reward_manager.scales)}); name tracking terms with a non-zero "
                                  "weight in rewards.scales")
        obs = env_cfg.observations
        self.obs_policy = ObservationGroup(self, dict(obs.policy), obs.add_noise, obs.noise_level, obs.clip)
        critic_terms = dict(obs.policy) | dict(obs.critic_extra)
        self.obs_critic = ObservationGroup(self, critic_terms, False, 0.0, obs.clip)

        if self.law.uses_spring:
            self.set_spring_from_config(c.spring)
        self.design_sampler: DesignSampler | None = None
        self.fixed_design: np.ndarray | None = None
        if env_cfg.design_rand.enabled:
            if not self.law.uses_spring:
                raise ConfigError(f"env.design_rand.enabled=true draws spring designs, control.type="
                                  f"{self.law.control_type} has no spring; use control=S")
            self.design_sampler = DesignSampler(DesignBounds.from_config(cfg.design.bounds),
                                                float(env_cfg.design_rand.zero_fraction), self.gen)
        self.design_theta = np.zeros((n, NUM_PARAMS))
        """Per robot, the group design θ = (K, q0) it runs with (design-conditioned runs and fixed designs)."""

        self._refresh_state()
        self.reset_idx(torch.arange(n))
        self._obs = self._compute_observations()

    # ================================================================== model indexing
    def _index_model(self, model: mujoco.MjModel) -> None:
        r = self.robot

        def obj_id(kind: mujoco.mjtObj, name: str) -> int:
            return mujoco.mj_name2id(model, kind, name)

        self.joint_ids = np.array([obj_id(mujoco.mjtObj.mjOBJ_JOINT, n) for n in r.joint_names])
        self.qpos_adr = torch.as_tensor(model.jnt_qposadr[self.joint_ids])
        self.qvel_adr = torch.as_tensor(model.jnt_dofadr[self.joint_ids])
        self._qpos_adr_np, self._qvel_adr_np = self.qpos_adr.numpy(), self.qvel_adr.numpy()
        self.base_id = obj_id(mujoco.mjtObj.mjOBJ_BODY, r.base_body)
        if model.jnt_type[model.body_jntadr[self.base_id]] != mujoco.mjtJoint.mjJNT_FREE:
            raise ValueError(f"base body {r.base_body} must have a free joint")
        self.base_qpos = int(model.jnt_qposadr[model.body_jntadr[self.base_id]])
        self.base_qvel = int(model.jnt_dofadr[model.body_jntadr[self.base_id]])

        def sensor_slice(name: str) -> list[int]:
            sid = obj_id(mujoco.mjtObj.mjOBJ_SENSOR, name)
            adr, dim = int(model.sensor_adr[sid]), int(model.sensor_dim[sid])
            return list(range(adr, adr + dim))

        # foot contact sensors are [found, fx, fy, fz]: keep the force
        self.foot_force_idx = torch.tensor([sensor_slice(s)[1:4] for s in r.foot_sensors]).flatten()
        self.foot_vel_idx = torch.tensor([sensor_slice(s) for s in r.foot_velocity_sensors]).flatten()
        self.term_idx = torch.tensor([sensor_slice(s)[0] for s in r.termination_sensors])
        self.pen_idx = torch.tensor([sensor_slice(s)[0] for s in r.penalised_sensors])
        self.foot_site_ids = np.array([obj_id(mujoco.mjtObj.mjOBJ_SITE, s) for s in r.foot_sites])
        foot_geoms = [g for g in range(model.ngeom) if model.geom_bodyid[g] in model.site_bodyid[self.foot_site_ids]
                      and model.geom_type[g] == mujoco.mjtGeom.mjGEOM_SPHERE]
        self.foot_radius = float(model.geom_size[foot_geoms[0], 0]) if foot_geoms else 0.0

    # ================================================================== VecEnv
    def get_observations(self) -> TensorDict:
        return self._obs

    @torch.inference_mode()
    def step(self, actions: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict]:
        if actions.shape != (self.num_envs, self.num_actions):
            raise ValueError(
                f"actions have shape {tuple(actions.shape)}; expected (num_envs, num_actions) = "
                f"({self.num_envs}, {self.num_actions})"
            )
        actions = actions.to("cpu", torch.float32).clamp(-self.clip_actions, self.clip_actions)
        self.actions = actions
        self.reward_manager.before_step(self)

        diverged = self._simulate(actions)

        self.episode_length_buf += 1
        self.common_step_counter += 1
        self.gait_phase = torch.remainder(self.gait_phase + self.gait_frequency * self.dt, 1.0)
        self._refresh_state()
        self._update_feet()
        self.commands_gen.step(self.episode_length_buf, self.base_quat)
        if self.env_cfg.domain_rand.push_robots and self.common_step_counter % self.push_interval == 0:
            self._push()

        self._check_terminations(diverged)
        done = self.terminated | self.time_outs
        reward = self.reward_manager.compute(self, done)
        if len(diverged):
            reward[torch.as_tensor(diverged)] = 0.0
        self.feet_air_time *= ~(self.foot_contact | self.last_contacts)
        self.last_contacts = self.foot_contact.clone()

        extras: dict[str, Any] = {"time_outs": self.time_outs.clone(), "log": {}}
        reset_ids = torch.nonzero(done).flatten()
        if len(reset_ids):
            if self.mass_levels is not None:
                self._judge_mass_levels(reset_ids)
            extras["log"] = self._episode_log(reset_ids)
            self.reset_idx(reset_ids)
        if len(diverged):
            extras["log"]["Sim/diverged"] = float(len(diverged))
        self._accumulate_curricula(diverged)
        interval = int(self.env_cfg.curriculum_interval) or self.max_episode_length
        if self.common_step_counter % interval == 0 and self._cur_steps:
            self._update_curricula()
        self.last_actions = actions
        self.last_joint_vel = self.joint_vel.clone()
        self._obs = self._compute_observations()
        return self._obs, reward, done, extras

    # ================================================================== physics
    def _simulate(self, actions: torch.Tensor) -> np.ndarray:
        """Run ``decimation`` substeps; return the ids of diverged simulations."""
        sim, law = self.sim, self.law
        if law.base_law != "V" and self.substep_hook is None and self._forcerange is None:
            sim.t_ctrl.copy_(actions.double() * self._action_scale + self._ctrl_offset)
            return sim.step(self.decimation)
        a = actions.double().numpy()
        diverged: list[np.ndarray] = []
        qadr, vadr = self._qpos_adr_np, self._qvel_adr_np
        hook = self.substep_hook
        # P and T: the control is the scaled action, the same at every substep (V: recomputed from q̇)
        ctrl = law.ctrl_from_action(a) if law.base_law != "V" else None
        qd_prev = sim.qvel[:, vadr]  # fancy indexing: a copy
        for _ in range(self.decimation):
            qd0 = sim.qvel[:, vadr]
            q0 = sim.qpos[:, qadr] if hook is not None else None
            if self._forcerange is not None:
                lo, hi = self._apply_envelope(qd0)
            sim.ctrl[:] = ctrl if ctrl is not None else law.velocity_torque(a, qd0, qd_prev, self.sim_dt)
            diverged.append(sim.step(1))
            if self._forcerange is not None:
                self._count_envelope(sim.actuator_force, lo, hi)
            qd_prev = qd0
            if hook is not None:
                hook(q0, qd0, sim.actuator_force.copy(), sim.qfrc_spring[:, vadr])
        return np.unique(np.concatenate(diverged))

    def _apply_envelope(self, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Set every simulation's actuator force range to the motor's torque bounds at joint speeds ``qd``."""
        lo, hi = self.robot.actuator.torque_bounds(qd, self.torque_limit)
        self._forcerange[..., 0] = lo
        self._forcerange[..., 1] = hi
        return lo, hi

    def _count_envelope(self, force: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> None:
        """Count joint-substeps whose motor torque sat on a bound the envelope made tighter than the limit."""
        eps = 1e-9
        tight_hi = (hi < self.torque_limit - eps) & (force >= hi - eps)
        tight_lo = (lo > -self.torque_limit + eps) & (force <= lo + eps)
        self._envelope_bound += np.count_nonzero(tight_hi | tight_lo, axis=1)
        self._envelope_substeps += 1

    def envelope_binding_fraction(self, reset: bool = True) -> np.ndarray | None:
        """Per robot, the share of joint-substeps since the last call at which the torque-speed envelope bound the
        motor torque (None without the envelope or before any step)."""
        n, bound = self._envelope_substeps * self.num_actions, self._envelope_bound
        if reset:
            self._envelope_bound, self._envelope_substeps = np.zeros(self.num_envs), 0
        return None if not self.motor_envelope or n == 0 else bound / n

    def _refresh_state(self, ids: torch.Tensor | None = None) -> None:
        """Read the state views into float32 tensors; with ``ids``, only those rows (in place)."""
        qpos, qvel, sd = self.sim.t_qpos, self.sim.t_qvel, self.sim.t_sensordata
        force, spring = self.sim.t_actuator_force, self.sim.t_qfrc_spring
        if ids is not None:
            qpos, qvel, sd, force, spring = qpos[ids], qvel[ids], sd[ids], force[ids], spring[ids]
        # one float32 copy per source array; everything below slices those copies
        qpos, qvel, sdf = qpos.float(), qvel.float(), sd.float()
        n = qpos.shape[0]
        b, v = self.base_qpos, self.base_qvel
        base_quat = qpos[:, b + 3 : b + 7]
        foot_force = sdf[:, self.foot_force_idx].view(n, -1, 3)
        state = {
            "base_pos": qpos[:, b : b + 3],
            "base_quat": base_quat,
            "base_lin_vel": rotate_inverse(base_quat, qvel[:, v : v + 3]),
            "base_ang_vel": qvel[:, v + 3 : v + 6],  # MuJoCo: body frame already
            "projected_gravity": rotate_inverse(base_quat, self._gravity[:n]),
            "joint_pos": qpos[:, self.qpos_adr],
            "joint_vel": qvel[:, self.qvel_adr],
            "motor_torque": force.float(),
            "spring_torque": spring[:, self.qvel_adr].float(),
            "foot_force": foot_force,
            "foot_vel": sdf[:, self.foot_vel_idx].view(n, -1, 3),
            "foot_contact": foot_force[:, :, 2].abs() > 1.0,
            "termination_contact": (sdf[:, self.term_idx] > 0).any(dim=1),
            "penalised_contact": sdf[:, self.pen_idx] > 0,
        }
        if ids is None:
            self.__dict__.update(state)
        else:
            for name, value in state.items():
                getattr(self, name)[ids] = value

    def _update_feet(self) -> None:
        contact_filt = self.foot_contact | self.last_contacts
        self.first_contact = (self.feet_air_time > 0) & contact_filt
        self.feet_air_time += self.dt

    def _push(self) -> None:
        v = self.env_cfg.domain_rand.max_push_vel_xy
        push = (2.0 * torch.rand(self.num_envs, 2, generator=self.gen) - 1.0) * v
        self.sim.qvel[:, self.base_qvel : self.base_qvel + 2] = push.double().numpy()

    def _check_terminations(self, diverged: np.ndarray) -> None:
        t = self.env_cfg.terminations
        term = torch.zeros(self.num_envs, dtype=torch.bool)
        if t.contact:
            term |= self.termination_contact
        term |= self.projected_gravity[:, 2] > -float(np.cos(t.max_tilt))
        term |= self.base_pos[:, 2] < t.min_base_height
        if len(diverged):
            term[torch.as_tensor(diverged)] = True
            self.num_diverged += len(diverged)
        self.time_outs = (self.episode_length_buf > self.max_episode_length) & ~term
        self.terminated = term

    # ================================================================== resets
    @torch.inference_mode()
    def reset_idx(self, ids: torch.Tensor) -> None:
        """Reset environments ``ids``: pose, velocity, friction, added mass, command, buffers."""
        if len(ids) == 0:
            return
        n, init, dr = len(ids), self.env_cfg.init, self.env_cfg.domain_rand
        np_ids = ids.numpy()
        model = self.sim.model
        joint_pos = self.default_joint_pos + (2 * torch.rand(n, self.num_actions, generator=self.gen) - 1) \
            * init.joint_pos_noise
        joint_pos = torch.max(torch.min(joint_pos, self.joint_range[:, 1]), self.joint_range[:, 0])
        qpos = np.tile(model.qpos0, (n, 1))
        b = self.base_qpos
        qpos[:, b + 2] = self.robot.nominal_base_height
        qpos[:, b + 3 : b + 7] = from_yaw(2 * torch.pi * torch.rand(n, generator=self.gen) - torch.pi).numpy()
        qpos[:, self.qpos_adr.numpy()] = joint_pos.numpy()
        qvel = np.zeros((n, model.nv))
        v = self.base_qvel
        qvel[:, v : v + 3] = ((2 * torch.rand(n, 3, generator=self.gen) - 1) * init.base_lin_vel).numpy()
        qvel[:, v + 3 : v + 6] = ((2 * torch.rand(n, 3, generator=self.gen) - 1) * init.base_ang_vel).numpy()

        self._randomize_model(ids, dr)
        if self.fixed_design is not None or self.design_sampler is not None:
            theta = self.fixed_design[np_ids] if self.fixed_design is not None else self.design_sampler.sample(n)
            self._set_design(np_ids, theta)
        # place the lowest foot just above the floor: forward kinematics at the nominal height, then shift
        self.sim.reset(np_ids, qpos, qvel, stage=mujoco.mjtStage.mjSTAGE_POS)
        foot_z = self.sim.site_xpos[np_ids][:, self.foot_site_ids, 2].min(axis=1)
        qpos[:, b + 2] -= foot_z - self.foot_radius - init.spawn_clearance
        self.sim.qpos[np_ids, b + 2] = qpos[:, b + 2]
        self.sim.forward(np_ids)

        self.actions[ids] = 0.0
        self.last_actions[ids] = 0.0
        self.feet_air_time[ids] = 0.0
        self.last_contacts[ids] = False
        self.gait_phase[ids] = torch.rand(n, generator=self.gen) if init.random_gait_phase else 0.0
        self.episode_length_buf[ids] = 0
        self.commands_gen.resample(ids)
        if hasattr(self, "joint_pos"):
            self._refresh_state(ids)
        else:
            self._refresh_state()
        self.last_joint_vel[ids] = self.joint_vel[ids]

    def _randomize_model(self, ids: torch.Tensor, dr: Any) -> None:
        n, np_ids = len(ids), ids.numpy()
        if dr.randomize_friction:
            lo, hi = dr.friction_range
            mu = lo + (hi - lo) * torch.rand(n, generator=self.gen)
            self.friction[ids] = mu
            self._geom_friction[np_ids, :, 0] = mu.double().numpy()[:, None]
        if self.fixed_added_mass is not None:
            mass = self.fixed_added_mass[ids]
        elif self.mass_levels is not None:
            mass = self.mass_levels.sample(ids)
        else:
            mass = self.added_mass_lo + (self.added_mass_hi - self.added_mass_lo) * torch.rand(n, generator=self.gen)
        if (mass != self.added_mass[ids]).any():
            self.added_mass[ids] = mass
            # a point mass at the base CoM: the base inertia about its CoM is unchanged
            self._body_mass[np_ids, self.base_id] = self._base_mass + mass.double().numpy()
            self.sim.set_const(np_ids)

    def _judge_mass_levels(self, ids: torch.Tensor) -> None:
        """Move the robots whose episodes end up or down a mass level on their own tracking and falls: the
        tracking ratio is the worst, over ``domain_rand.added_mass_promote_terms``, of the episode mean reward
        over its maximum."""
        steps = self.episode_length_buf[ids].clamp(min=1).float()
        ratio = torch.ones(len(ids))
        for term in self._promote_terms:
            scale = self.reward_manager.scales[term]
            ratio = torch.minimum(ratio, self.reward_manager.episode_sums[term][ids] / (steps * scale))
        self.mass_levels.update(ids, ratio, self.terminated[ids].clone())

    def _episode_log(self, ids: torch.Tensor) -> dict[str, float]:
        log = self.reward_manager.pop_episode_sums(ids, self.episode_length_s)
        log["Episode_Termination/fall"] = float(self.terminated[ids].float().mean())
        log["Episode_Termination/time_out"] = float(self.time_outs[ids].float().mean())
        log["Curriculum/max_lin_vel_x"] = self.commands_gen.lin_vel_x[1]
        if self.mass_levels is None:
            log["Curriculum/max_added_mass"] = self.added_mass_hi
        else:
            for k, v in self.mass_levels.statistics().items():
                log[f"Curriculum/{k}"] = v
        self._metric_logs.append((log, len(ids)))
        return log

    def pop_metrics(self) -> dict[str, float]:
        """Episode-weighted means of the episode logs since the last call (for progress files)."""
        logs, self._metric_logs = self._metric_logs, []
        total = sum(n for _, n in logs)
        keys = {k for log, _ in logs for k in log}
        out = {k: sum(log.get(k, 0.0) * n for log, n in logs) / total for k in sorted(keys)} if total else {}
        binding = self.envelope_binding_fraction()
        if binding is not None:
            out["Motor/envelope_binding_fraction"] = float(binding.mean())
        return out

    def curriculum_state(self) -> dict[str, Any]:
        """What a resumed run needs to continue the curricula where they were."""
        state = {"lin_vel_x": list(self.commands_gen.lin_vel_x), "added_mass_hi": self.added_mass_hi,
                 "common_step_counter": self.common_step_counter}
        if self.mass_levels is not None:
            state["mass_levels"] = self.mass_levels.state()
        return state

    def load_curriculum_state(self, state: dict[str, Any]) -> None:
        self.commands_gen.lin_vel_x = [float(v) for v in state["lin_vel_x"]]
        self.added_mass_hi = float(state["added_mass_hi"])
        self.common_step_counter = int(state["common_step_counter"])
        if self.mass_levels is not None and "mass_levels" in state:
            self.mass_levels.load_state(state["mass_levels"])

    def _accumulate_curricula(self, diverged: np.ndarray) -> None:
        value = self.reward_manager.step_values.get("tracking_lin_vel")
        if value is None or not (self.env_cfg.commands.curriculum or self.env_cfg.domain_rand.added_mass_curriculum):
            return
        ok = torch.ones(self.num_envs, dtype=torch.bool)
        if len(diverged):
            ok[torch.as_tensor(diverged)] = False
        self._cur_tracking += float(value[ok].sum())
        self._cur_falls += int((self.terminated & ok).sum())
        self._cur_steps += int(ok.sum())
        # the robots asked for the top of the forward range: the ones the speed curriculum is about
        top = ok & (self.commands[:, 0] >= self.commands_gen.lin_vel_x[1] - self.env_cfg.commands.curriculum_step)
        self._top_tracking += float(value[top].sum())
        self._top_steps += int(top.sum())

    def curriculum_statistics(self) -> dict[str, float]:
        """Statistics of the running curriculum interval, as :meth:`_update_curricula` judges them.

        ``tracking``: mean ``tracking_lin_vel`` reward per second over every robot and step of the interval
        (its maximum is the term's scale); ``fall_rate``: falls per robot-episode-length of time, i.e. the
        fraction of episodes that would end in a fall at this rate; ``top_tracking``: the same mean over the
        robots whose forward command lies in the top ``commands.curriculum_step`` of the range (NaN if none).
        """
        steps = max(self._cur_steps, 1)
        return {
            "tracking": self._cur_tracking / (steps * self.dt),
            "fall_rate": self._cur_falls * self.max_episode_length / steps,
            "steps": float(self._cur_steps),
            "top_tracking": self._top_tracking / (self._top_steps * self.dt) if self._top_steps else float("nan"),
            "top_steps": float(self._top_steps),
        }

    def _update_curricula(self) -> None:
        """Widen the forward command range and the added mass when the last interval tracked well.

        The forward range widens when the robots commanded in its top step tracked well (legged_gym judges the
        mean over every robot, which standing, turning and slow commands keep high: its range then grows far
        beyond what the policy can walk, and training fills with commands it cannot follow). Judging the
        running interval rather than the episodes that ended makes the pace set by ``curriculum_interval``
        alone (with synchronised 10 s resets legged_gym judges once per 1000 policy steps).
        """
        stats = self.curriculum_statistics()
        self._cur_tracking, self._cur_falls, self._cur_steps = 0.0, 0, 0
        self._top_tracking, self._top_steps = 0.0, 0
        tracking, falls = stats["tracking"], stats["fall_rate"]
        max_tracking = self.reward_manager.scales["tracking_lin_vel"] / self.dt  # per second
        if stats["top_steps"] > 0:
            self.commands_gen.update_curriculum(stats["top_tracking"], max_tracking)
        dr = self.env_cfg.domain_rand
        good = tracking > self.env_cfg.commands.curriculum_threshold * max_tracking and falls < 0.1
        if dr.added_mass_curriculum and self.mass_levels is None and good:
            self.added_mass_hi = min(self.added_mass_hi + dr.added_mass_step, float(dr.added_mass_range[1]))

    # ================================================================== observations
    def _compute_observations(self) -> TensorDict:
        cache: dict[str, torch.Tensor] = {}
        policy = self.obs_policy.compute(self, cache)
        critic = self.obs_critic.compute(self, cache)
        return TensorDict({"policy": policy, "critic": critic}, batch_size=[self.num_envs], device=self.device)

    # ================================================================== design and evaluation controls
    @torch.inference_mode()
    def set_spring(self, stiffness: np.ndarray, rest_angle: np.ndarray, ids: np.ndarray | None = None) -> None:
        """Set the PEA spring (physical K ≥ 0, q0) per joint, for all or some environments.

        ``stiffness`` and ``rest_angle`` are (nj,) or (len(ids), nj) in joint order.
        """
        if not self.law.uses_spring:
            raise ControlError(f"control.type={self.law.control_type} has no spring; use control.type=S")
        stiffness = np.broadcast_to(np.asarray(stiffness, dtype=np.float64), (self.num_envs if ids is None
                                    else len(ids), self.num_actions))
        rest_angle = np.broadcast_to(np.asarray(rest_angle, dtype=np.float64), stiffness.shape)
        for row_k, row_q in zip(stiffness, rest_angle, strict=True):
            check_spring(row_k, row_q, self.robot.joint_names)
        self._write_spring(stiffness, rest_angle, ids)

    def _write_spring(self, stiffness: np.ndarray, rest_angle: np.ndarray, ids: np.ndarray | None) -> None:
        """The simulation's joint springs and the observed copies, unchecked."""
        sel = slice(None) if ids is None else ids
        self.sim.set_joint_springs(self.joint_ids, stiffness, rest_angle, ids)
        self.spring_stiffness[sel] = torch.as_tensor(stiffness, dtype=torch.float32)
        self.spring_rest_angle[sel] = torch.as_tensor(rest_angle, dtype=torch.float32)

    def _set_design(self, ids: np.ndarray, theta: np.ndarray) -> None:
        # designs come from the box (sampler) or were checked by set_fixed_design: no per-row check on resets
        k, q0 = theta_to_joint(np.asarray(theta, dtype=np.float64))
        self.design_theta[ids] = theta
        self._write_spring(k, q0, ids)

    def set_fixed_design(self, theta: np.ndarray | None) -> None:
        """Run every robot with a given group design from its next reset on: one ``(6,)`` for all, or one row per
        robot ``(N, 6)`` (candidates side by side); None goes back to drawing (or to the configured spring)."""
        if theta is None:
            self.fixed_design = None
            return
        if not self.law.uses_spring:
            raise ControlError(f"control.type={self.law.control_type} has no spring; use control.type=S")
        t = np.asarray(theta, dtype=np.float64)
        t = np.broadcast_to(t.reshape(1, -1), (self.num_envs, t.size)) if t.ndim == 1 else t
        if t.shape != (self.num_envs, NUM_PARAMS):
            raise ValueError(f"fixed designs must be ({NUM_PARAMS},) or ({self.num_envs}, {NUM_PARAMS}), "
                             f"got {np.shape(theta)}")
        for row_k, row_q in zip(*theta_to_joint(t), strict=True):
            check_spring(row_k, row_q, self.robot.joint_names)
        self.fixed_design = t.copy()

    def set_spring_from_config(self, spring_cfg: Any) -> None:
        from legged_design.envs.springs import spring_from_config

        k, q0 = spring_from_config(spring_cfg, self.robot)
        self.set_spring(k, q0)

    def set_fixed_command(self, command: Any) -> None:
        """Fixed (vx, vy, yaw rate) commands for evaluation: (3,) for all or (N, 3); None to sample again."""
        self.commands_gen.set_fixed(command)

    def set_fixed_added_mass(self, mass: Any) -> None:
        """Added base mass for every future reset: a number or one per environment (N,); None samples."""
        if mass is None:
            self.fixed_added_mass = None
            return
        m = torch.as_tensor(mass, dtype=torch.float32).reshape(-1).expand(self.num_envs).clone()
        if (m < 0).any():
            raise ValueError(f"added mass {float(m.min())} kg must be non-negative")
        self.fixed_added_mass = m

    @torch.inference_mode()
    def reset_all(self) -> TensorDict:
        self.reset_idx(torch.arange(self.num_envs))
        self._obs = self._compute_observations()
        return self._obs

    @property
    def commands(self) -> torch.Tensor:
        """Current (vx, vy, yaw rate) commands, (N, 3)."""
        return self.commands_gen.commands

    @property
    def step_dt(self) -> float:
        return self.dt
