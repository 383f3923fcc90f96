"""Run a trained policy under fixed conditions and measure what it does.

Evaluation environments are the training environment with observation noise, pushes, friction randomisation
and curricula off, a fixed command and a fixed added base mass, and episodes long enough never to time out.
A robot that falls is marked and its later samples are excluded (the environment resets it automatically).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf, open_dict

from legged_design.envs.legged_env import LeggedEnv


def eval_config(cfg: DictConfig, num_envs: int, duration_s: float, control_overrides: dict | None = None,
                torque_limit: float | None = None) -> DictConfig:
    """A copy of ``cfg`` for evaluation (see the module docstring)."""
    cfg = copy.deepcopy(cfg)
    with open_dict(cfg):
        cfg.env.num_envs = int(num_envs)
        cfg.env.episode_length_s = float(duration_s) + 5.0
        cfg.env.observations.add_noise = False
        cfg.env.domain_rand.push_robots = False
        cfg.env.domain_rand.randomize_friction = False
        cfg.env.domain_rand.added_mass_curriculum = False
        cfg.env.commands.curriculum = False
        if torque_limit is not None:
            cfg.control.torque_limit = float(torque_limit)
        for key, value in (control_overrides or {}).items():
            OmegaConf.update(cfg, f"control.{key}", value, merge=False)
    return cfg


@dataclass
class PolicyRun:
    """Per-step records of an evaluation run: arrays (T, N, ...) at the policy rate, plus substep records."""

    dt: float
    command: np.ndarray
    """(N, 3) command of each robot."""
    added_mass: np.ndarray
    """(N,) added base mass of each robot [kg]."""
    base_lin_vel: np.ndarray
    base_ang_vel: np.ndarray
    base_height: np.ndarray
    motor_torque: np.ndarray
    joint_vel: np.ndarray
    alive: np.ndarray
    """(T, N) bool: the robot had not fallen yet at this sample."""
    fell: np.ndarray
    """(N,) bool: the robot fell after its reset, while settling or in the measured window (a robot that fell
    while settling is not alive at any sample)."""
    substeps: dict[str, np.ndarray] = field(default_factory=dict)
    """With substep recording: q, qd, tau, tau_spring (T·decimation, N, nj) and dt_substep."""
    envelope_binding: np.ndarray | None = None
    """(N,) share of each robot's joint-substeps (settling included) at which the motor's torque-speed envelope
    bound the torque; None without the envelope."""

    @property
    def num_robots(self) -> int:
        return self.alive.shape[1]

    def subset(self, robots: np.ndarray) -> PolicyRun:
        """The records of some robots (e.g. one command group of a sweep)."""
        idx = np.asarray(robots)
        return PolicyRun(
            dt=self.dt, command=self.command[idx], added_mass=self.added_mass[idx],
            base_lin_vel=self.base_lin_vel[:, idx], base_ang_vel=self.base_ang_vel[:, idx],
            base_height=self.base_height[:, idx], motor_torque=self.motor_torque[:, idx],
            joint_vel=self.joint_vel[:, idx], alive=self.alive[:, idx], fell=self.fell[idx],
            substeps={k: (v[:, idx] if np.ndim(v) >= 2 else v) for k, v in self.substeps.items()},
            envelope_binding=None if self.envelope_binding is None else self.envelope_binding[idx],
        )


class _SubstepRecorder:
    def __init__(self) -> None:
        self.q: list[np.ndarray] = []
        self.qd: list[np.ndarray] = []
        self.tau: list[np.ndarray] = []
        self.spring: list[np.ndarray] = []
        self.active = False

    def __call__(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray, spring: np.ndarray) -> None:
        if self.active:
            self.q.append(q)
            self.qd.append(qd)
            self.tau.append(tau)
            self.spring.append(spring)


def run_policy(env: LeggedEnv, policy: Any, command: Any, added_mass: Any, duration_s: float,
               settle_s: float, record_substeps: bool = False, meter: Any = None) -> PolicyRun:
    """Reset all robots with ``command`` ((3,) or (N, 3)) and ``added_mass`` (a number or (N,)), let them
    settle for ``settle_s``, then record ``duration_s``. Per-robot commands and masses let one batched run
    cover a whole sweep (e.g. velocities × masses). ``meter`` is an extra substep hook with an ``active``
    flag (switched on after settling) and a ``finish(q_end)`` method, e.g. an energy meter."""
    env.set_fixed_command(command)
    env.set_fixed_added_mass(added_mass)
    obs = env.reset_all()
    env.envelope_binding_fraction()  # count this run's substeps only
    recorder = _SubstepRecorder() if record_substeps else None
    hooks = [h for h in (recorder, meter) if h is not None]

    def hook(q: np.ndarray, qd: np.ndarray, tau: np.ndarray, spring: np.ndarray) -> None:
        for h in hooks:
            h(q, qd, tau, spring)

    env.substep_hook = hook if hooks else None
    settle, steps = round(settle_s / env.dt), max(1, round(duration_s / env.dt))
    n = env.num_envs
    fell = np.zeros(n, dtype=bool)
    rec: dict[str, list[np.ndarray]] = {k: [] for k in ("lin", "ang", "z", "tau", "qd", "alive")}
    with torch.inference_mode():
        for t in range(settle + steps):
            for h in hooks:
                h.active = t >= settle
            obs, _, _, _ = env.step(policy(obs))
            terminated = env.terminated.cpu().numpy()
            alive = ~fell & ~terminated
            # a robot that falls while settling is respawned by the env: it counts as fallen, not measured afresh
            fell |= terminated
            if t < settle:
                continue
            rec["lin"].append(env.base_lin_vel.cpu().numpy().copy())
            rec["ang"].append(env.base_ang_vel.cpu().numpy().copy())
            rec["z"].append(env.base_pos[:, 2].cpu().numpy().copy())
            rec["tau"].append(env.motor_torque.cpu().numpy().copy())
            rec["qd"].append(env.joint_vel.cpu().numpy().copy())
            rec["alive"].append(alive)
    env.substep_hook = None
    envelope_binding = env.envelope_binding_fraction()
    if meter is not None:
        meter.finish(env.sim.qpos[:, env.qpos_adr.numpy()].copy())
    run = PolicyRun(
        dt=env.dt, command=env.commands_gen.fixed.numpy().copy(), added_mass=env.fixed_added_mass.numpy().copy(),
        base_lin_vel=np.stack(rec["lin"]), base_ang_vel=np.stack(rec["ang"]), base_height=np.stack(rec["z"]),
        motor_torque=np.stack(rec["tau"]), joint_vel=np.stack(rec["qd"]), alive=np.stack(rec["alive"]), fell=fell,
        envelope_binding=envelope_binding,
    )
    if recorder is not None and recorder.q:
        run.substeps = {
            "q": np.stack(recorder.q), "qd": np.stack(recorder.qd), "tau": np.stack(recorder.tau),
            "tau_spring": np.stack(recorder.spring), "dt_substep": np.array(env.sim_dt),
        }
    return run


def _masked_mean(x: np.ndarray, mask: np.ndarray) -> float:
    return float(x[mask].mean()) if mask.any() else float("nan")


def _robot_means(x: np.ndarray, ok: np.ndarray) -> np.ndarray:
    """(N,) each robot's mean of ``x`` (T, N) over its samples in ``ok`` (NaN for a robot without one)."""
    return np.where(ok.any(0), (x * ok).sum(0) / np.maximum(ok.sum(0), 1), np.nan)


def _mean_or_nan(x: np.ndarray) -> float:
    return float(np.mean(x)) if x.size else float("nan")


def tracking_summary(run: PolicyRun, torque_limit: float) -> dict[str, float]:
    """Tracking statistics over robots that did not fall (falls are counted separately). ``vy_abs_mean``,
    ``yaw_abs_mean`` and ``speed_abs_mean`` are means over those robots of the magnitude of each robot's own mean
    over the window (|v_y|, |ω|, |(v_x, v_y)|): drift and turning, not the sway of a gait, which the task
    definition (:mod:`legged_design.analysis.task`) judges."""
    ok = run.alive & ~run.fell[None, :]
    per_robot_vx = _robot_means(run.base_lin_vel[:, :, 0], ok)
    per_robot_vy = _robot_means(run.base_lin_vel[:, :, 1], ok)
    per_robot_yaw = _robot_means(run.base_ang_vel[:, :, 2], ok)
    keep = ~np.isnan(per_robot_vx)
    fall_times = (~run.alive).argmax(0)[run.fell] * run.dt  # seconds after settling (0: fell while settling)
    cmd = run.command[0]
    tau = np.abs(run.motor_torque[ok]) if ok.any() else np.zeros((1, 1))
    return {
        "vx_cmd": float(cmd[0]), "vy_cmd": float(cmd[1]), "yaw_cmd": float(cmd[2]),
        "added_mass": float(run.added_mass[0]),
        "vx_mean": float(np.mean(per_robot_vx[keep])) if keep.any() else float("nan"),
        "vx_abs_error": float(np.mean(np.abs(per_robot_vx[keep] - cmd[0]))) if keep.any() else float("nan"),
        "vx_rms_error_samples": float(np.sqrt(np.mean((run.base_lin_vel[:, :, 0][ok] - cmd[0]) ** 2)))
        if ok.any() else float("nan"),
        "vy_mean": _masked_mean(run.base_lin_vel[:, :, 1], ok),
        "vy_abs_mean": _mean_or_nan(np.abs(per_robot_vy[keep])),
        "yaw_mean": float(np.mean(per_robot_yaw[keep])) if keep.any() else float("nan"),
        "yaw_abs_mean": _mean_or_nan(np.abs(per_robot_yaw[keep])),
        "speed_abs_mean": _mean_or_nan(np.hypot(per_robot_vx[keep], per_robot_vy[keep])),
        "yaw_abs_error": float(np.mean(np.abs(per_robot_yaw[keep] - cmd[2]))) if keep.any() else float("nan"),
        "fall_rate": float(run.fell.mean()),
        # when the falls happen: early ones are failed start-ups, late ones failures of the gait itself
        "fall_time_s_median": float(np.median(fall_times)) if fall_times.size else float("nan"),
        "falls_in_first_2s": int(np.sum(fall_times < 2.0)),
        "base_height_mean": _masked_mean(run.base_height, ok),
        "torque_abs_p99": float(np.quantile(tau, 0.99)),
        "torque_saturation_fraction": float(np.mean(tau >= torque_limit - 1e-6)),
        "joint_speed_abs_p99": float(np.quantile(np.abs(run.joint_vel[ok]), 0.99)) if ok.any() else float("nan"),
        "motor_envelope_binding_fraction": None if run.envelope_binding is None
        else float(np.mean(run.envelope_binding)),
        "robots": run.num_robots,
        "duration_s": run.alive.shape[0] * run.dt,
    }
