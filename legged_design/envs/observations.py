"""Observation terms by name, and how each one mirrors left/right.

A term is a function of the environment returning ``(num_envs, dim)`` in physical units; the configuration
chooses terms, their order, scale and noise by name (never by index slices). Noise is uniform,
``U(−1, 1) · noise · noise_level``, added in physical units before scaling.

Two compositions are shipped (``conf/env/observations/``):

- ``default`` (translation and heading invariant, 35 values): base height 1, base linear velocity 3 (body
  frame), base angular velocity 3 (body frame), projected gravity 3, commands 3 (vx, vy, yaw rate), joint
  positions 6 (relative to the default pose), joint velocities 6, foot contacts 2, gait clock 2 (sin, cos of
  the phase), previous action 6. The clock gives a point-foot biped a stepping rhythm that does not depend on
  exploration noise: without it, the deterministic (mean) policy tended to stand still and tip over.
- ``paper`` (the paper's 33 + previous action = 39): base position 3 (world), base quaternion 4 (w, x, y, z),
  base linear velocity 3, base angular velocity 3, joint positions 6, joint velocities 6, commands 3, foot
  contacts 2, projected gravity 3, previous action 6. The world x-y position makes the policy depend on where
  the robot is, which is why it is not the default.

The critic sees the policy terms without noise plus privileged terms (true base velocity, friction, added
mass, spring parameters).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import torch

from legged_design.errors import InputError

if TYPE_CHECKING:
    from legged_design.envs.legged_env import LeggedEnv


@dataclass(frozen=True)
class ObsTerm:
    """An observation term: how to compute it and how it transforms under the left/right mirror."""

    func: Callable[[LeggedEnv], torch.Tensor]
    dim: Callable[[LeggedEnv], int]
    mirror: Callable[[LeggedEnv, torch.Tensor], torch.Tensor]


def _sign(*signs: float) -> Callable[[LeggedEnv, torch.Tensor], torch.Tensor]:
    copies: dict[tuple[torch.device, torch.dtype], torch.Tensor] = {}  # one per device and dtype, made once

    def apply(env: LeggedEnv, x: torch.Tensor) -> torch.Tensor:
        s = copies.get((x.device, x.dtype))
        if s is None:
            s = copies[(x.device, x.dtype)] = torch.tensor(signs, dtype=x.dtype, device=x.device)
        return x * s

    return apply


def _joints(env: LeggedEnv, x: torch.Tensor) -> torch.Tensor:
    return x[..., env.mirror_index.to(x.device)] * env.mirror_sign.to(x.device, x.dtype)


def _swap_feet(env: LeggedEnv, x: torch.Tensor) -> torch.Tensor:
    return x.flip(-1)


def _same(env: LeggedEnv, x: torch.Tensor) -> torch.Tensor:
    return x


def _spring_mirror(env: LeggedEnv, x: torch.Tensor) -> torch.Tensor:
    k, q0 = x[..., :6], x[..., 6:]
    return torch.cat([_joints(env, k).abs(), _joints(env, q0)], dim=-1)


def _const(n: int) -> Callable[[LeggedEnv], int]:
    return lambda env: n


def _nj(env: LeggedEnv) -> int:
    return env.num_actions


# Mirror about the sagittal (x-z) plane: polar vectors flip y; axial vectors (angular velocity) flip x and z;
# a quaternion (w, x, y, z) keeps w and y; commands flip vy and the yaw rate.
OBS_TERMS: dict[str, ObsTerm] = {
    "base_pos": ObsTerm(lambda e: e.base_pos, _const(3), _sign(1, -1, 1)),
    "base_height": ObsTerm(lambda e: e.base_pos[:, 2:3], _const(1), _same),
    "base_quat": ObsTerm(lambda e: e.base_quat, _const(4), _sign(1, -1, 1, -1)),
    "base_lin_vel": ObsTerm(lambda e: e.base_lin_vel, _const(3), _sign(1, -1, 1)),
    "base_ang_vel": ObsTerm(lambda e: e.base_ang_vel, _const(3), _sign(-1, 1, -1)),
    "projected_gravity": ObsTerm(lambda e: e.projected_gravity, _const(3), _sign(1, -1, 1)),
    "commands": ObsTerm(lambda e: e.commands, _const(3), _sign(1, -1, -1)),
    "joint_pos": ObsTerm(lambda e: e.joint_pos - e.default_joint_pos, _nj, _joints),
    "joint_vel": ObsTerm(lambda e: e.joint_vel, _nj, _joints),
    "foot_contact": ObsTerm(lambda e: e.foot_contact.float(), _const(2), _swap_feet),
    "last_action": ObsTerm(lambda e: e.actions, _nj, _joints),
    # gait clock (sin, cos of 2πφ); the mirror shifts the phase by half a cycle (the other leg leads)
    "gait_phase": ObsTerm(lambda e: torch.stack([torch.sin(2 * torch.pi * e.gait_phase),
                                                 torch.cos(2 * torch.pi * e.gait_phase)], dim=1),
                          _const(2), lambda e, x: -x),
    # privileged
    "friction": ObsTerm(lambda e: e.friction[:, None], _const(1), _same),
    "added_mass": ObsTerm(lambda e: e.added_mass[:, None], _const(1), _same),
    "spring": ObsTerm(lambda e: torch.cat([e.spring_stiffness, e.spring_rest_angle], dim=1),
                      lambda e: 2 * e.num_actions, _spring_mirror),
    "motor_torque": ObsTerm(lambda e: e.motor_torque, _nj, _joints),
}


class ObservationError(InputError, KeyError):
    def __str__(self) -> str:  # KeyError quotes its message; this one is a sentence
        return str(self.args[0])


class ObservationGroup:
    """A list of configured terms concatenated into one ``(num_envs, dim)`` tensor."""

    def __init__(self, env: LeggedEnv, terms: dict[str, object], noise: bool, noise_level: float,
                 clip: float) -> None:
        self.names: list[str] = []
        self.scales: list[float] = []
        self.noises: list[float] = []
        for name, cfg in terms.items():
            if name not in OBS_TERMS:
                raise ObservationError(f"unknown observation term {name!r}; valid: {', '.join(OBS_TERMS)}")
            self.names.append(name)
            self.scales.append(float(cfg.scale))
            self.noises.append(float(cfg.noise) * noise_level if noise else 0.0)
        if not self.names:
            raise ObservationError("an observation group needs at least one term")
        self.dims = [OBS_TERMS[n].dim(env) for n in self.names]
        self.clip = clip

    @property
    def dim(self) -> int:
        return sum(self.dims)

    def compute(self, env: LeggedEnv, cache: dict[str, torch.Tensor] | None = None) -> torch.Tensor:
        """The group's observation; ``cache`` shares raw term values between groups within one step."""
        parts = []
        for name, scale, noise in zip(self.names, self.scales, self.noises, strict=True):
            if cache is None:
                x = OBS_TERMS[name].func(env)
            elif name in cache:
                x = cache[name]
            else:
                x = cache[name] = OBS_TERMS[name].func(env)
            if noise > 0.0:
                x = x + (2.0 * torch.rand_like(x) - 1.0) * noise
            parts.append(x * scale)
        return torch.cat(parts, dim=1).clamp_(-self.clip, self.clip)

    def mirror(self, env: LeggedEnv, obs: torch.Tensor) -> torch.Tensor:
        """Left/right mirror of a batch of this group's observations (scales are mirror-invariant)."""
        parts = torch.split(obs, self.dims, dim=-1)
        return torch.cat([OBS_TERMS[n].mirror(env, p) for n, p in zip(self.names, parts, strict=True)], dim=-1)

    def layout(self) -> list[tuple[str, int]]:
        return list(zip(self.names, self.dims, strict=True))
