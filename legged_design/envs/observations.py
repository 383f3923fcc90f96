"""Observation terms by name, and how each one mirrors left/right.

A term is a function of the environment returning ``(num_envs, dim)`` in physical units; the configuration
chooses terms, their order, scale and noise by name (never by index slices). Noise is uniform,
``U(−1, 1) · noise · noise_level``, added in physical units before scaling. Widths follow the robot: J values for
a per-joint term (J actuated joints), F for a per-foot term (F feet); Bolt has J = 6, F = 2. A per-joint or per-foot
term takes its own parameters too: ``joints`` / ``feet`` keep only the joints or feet whose names contain one of the
given patterns (:func:`selection`; mirror images selected together), e.g. ``joint_vel: {joints: [HFE, KFE]}``.

Every term knows its left/right mirror image from the robot description (``robot.yaml``'s ``mirror``): per-joint
terms take the mirrored joints with their signs, per-foot terms the mirrored feet, base-frame vectors reflect
through the plane normal to ``lateral_axis``, and the gait clock shifts by the gait's mirror shift
(:mod:`legged_design.rewards.gait`).

Two compositions are shipped (``conf/env/observations/``):

- ``default`` (translation and heading invariant, 15 + 3J + F values: 35 for Bolt): base height 1, base linear
  velocity 3 (body frame), base angular velocity 3 (body frame), projected gravity 3, commands 3 (vx, vy, yaw
  rate), joint positions J (relative to the default pose), joint velocities J, foot contacts F, gait clock 2
  (sin, cos of the phase; each foot's phase is the clock's plus its fixed offset), previous action J. The clock
  gives a point-foot biped a stepping rhythm that does not depend on exploration noise: without it, the
  deterministic (mean) policy tended to stand still and tip over. ``foot_phase`` (2F: each foot's sine, then
  each foot's cosine) is the per-foot form of the same clock.
- ``paper`` (the paper's 33 + previous action = 39 for Bolt): base position 3 (world), base quaternion 4 (w, x, y,
  z), base linear velocity 3, base angular velocity 3, joint positions J, joint velocities J, commands 3, foot
  contacts F, projected gravity 3, previous action J. The world x-y position makes the policy depend on where
  the robot is, which is why it is not the default.

The critic sees the policy terms without noise plus privileged terms (true base velocity, friction, added
mass, spring parameters).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import torch

from legged_design.errors import InputError
from legged_design.rewards.gait import unit_circle

if TYPE_CHECKING:
    from legged_design.envs.legged_env import LeggedEnv


@dataclass(frozen=True)
class ObsTerm:
    """An observation term: how to compute it, its width, and how it transforms under the left/right mirror."""

    func: Callable[[LeggedEnv], torch.Tensor]
    dim: Callable[[LeggedEnv], int]
    mirror: Callable[[LeggedEnv, torch.Tensor], torch.Tensor]
    per: str = ""
    """``joint`` or ``foot`` for a term with one value per actuated joint or per foot (its configuration may
    select some: ``joints`` / ``feet``), else empty."""


_SIGNS: dict[tuple[str, int, torch.device, torch.dtype], torch.Tensor] = {}  # made once per kind, axis, device


def _signs(kind: str, axis: int) -> tuple[float, ...]:
    """Signs of a 3-vector (or quaternion, or command) under the reflection through the plane normal to base
    axis ``axis``: a polar vector flips its ``axis`` component; an axial vector (angular velocity) the two others;
    a quaternion (w, x, y, z) keeps w and flips the vector part like an axial vector; a command (v_x, v_y, yaw
    rate) flips the planar velocity's ``axis`` component (when it is x or y) and the yaw rate (about z, axial)
    unless the plane is normal to z."""
    polar = tuple(-1.0 if k == axis else 1.0 for k in range(3))
    axial = tuple(1.0 if k == axis else -1.0 for k in range(3))
    if kind == "polar":
        return polar
    if kind == "axial":
        return axial
    if kind == "quat":
        return (1.0, *axial)
    return (polar[0], polar[1], axial[2])  # command


def _reflect(kind: str) -> Callable[[LeggedEnv, torch.Tensor], torch.Tensor]:
    """The mirror of a base-frame quantity of ``kind`` (see :func:`_signs`) about the robot's mirror plane."""

    def apply(env: LeggedEnv, x: torch.Tensor) -> torch.Tensor:
        key = (kind, env.robot.lateral_axis, x.device, x.dtype)
        s = _SIGNS.get(key)
        if s is None:
            s = _SIGNS[key] = torch.tensor(_signs(kind, env.robot.lateral_axis), dtype=x.dtype, device=x.device)
        return x * s

    return apply


def _joints(env: LeggedEnv, x: torch.Tensor) -> torch.Tensor:
    return x[..., env.mirror_index.to(x.device)] * env.mirror_sign.to(x.device, x.dtype)


def _feet(env: LeggedEnv, x: torch.Tensor) -> torch.Tensor:
    return x[..., env.foot_mirror_index.to(x.device)]


def _same(env: LeggedEnv, x: torch.Tensor) -> torch.Tensor:
    return x


def _spring_mirror(env: LeggedEnv, x: torch.Tensor) -> torch.Tensor:
    nj = env.num_actions
    k, q0 = x[..., :nj], x[..., nj:]
    return torch.cat([_joints(env, k).abs(), _joints(env, q0)], dim=-1)


def _clock(env: LeggedEnv) -> torch.Tensor:
    s, c = env.gait.clock(env.gait_phase)
    return torch.stack([s, c], dim=1)


def _clock_mirror(env: LeggedEnv, x: torch.Tensor) -> torch.Tensor:
    """The clock of the mirrored robot: shifted by the gait's mirror shift Δ (half a cycle for a biped's alternation
    or a trot: the other side leads), a rotation of (sin, cos) with Δ's exact sine and cosine."""
    cos_d, sin_d = unit_circle(env.gait.mirror_shift(env.robot.foot_mirror_index))
    s, c = x[..., :1], x[..., 1:]
    return torch.cat([s * cos_d + c * sin_d, c * cos_d - s * sin_d], dim=-1)


def _foot_clock(env: LeggedEnv) -> torch.Tensor:
    s, c = env.gait.foot_clock(env.gait_phase)
    return torch.cat([s, c], dim=1)


def _foot_clock_mirror(env: LeggedEnv, x: torch.Tensor) -> torch.Tensor:
    nf = env.num_feet
    return torch.cat([_feet(env, x[..., :nf]), _feet(env, x[..., nf:])], dim=-1)


def _const(n: int) -> Callable[[LeggedEnv], int]:
    return lambda env: n


def _nj(env: LeggedEnv) -> int:
    return env.num_actions


def _nf(env: LeggedEnv) -> int:
    return env.num_feet


# Mirror about the robot's mirror plane (normal to ``robot.lateral_axis``, y for a robot facing x): polar vectors
# flip their lateral component; axial vectors (angular velocity) the two others; a quaternion (w, x, y, z) keeps
# w and flips its vector part like an axial vector; commands flip the lateral velocity and the yaw rate.
OBS_TERMS: dict[str, ObsTerm] = {
    "base_pos": ObsTerm(lambda e: e.base_pos, _const(3), _reflect("polar")),
    "base_height": ObsTerm(lambda e: e.base_pos[:, 2:3], _const(1), _same),
    "base_quat": ObsTerm(lambda e: e.base_quat, _const(4), _reflect("quat")),
    "base_lin_vel": ObsTerm(lambda e: e.base_lin_vel, _const(3), _reflect("polar")),
    "base_ang_vel": ObsTerm(lambda e: e.base_ang_vel, _const(3), _reflect("axial")),
    "projected_gravity": ObsTerm(lambda e: e.projected_gravity, _const(3), _reflect("polar")),
    "commands": ObsTerm(lambda e: e.commands, _const(3), _reflect("command")),
    "joint_pos": ObsTerm(lambda e: e.joint_pos - e.default_joint_pos, _nj, _joints, per="joint"),
    "joint_vel": ObsTerm(lambda e: e.joint_vel, _nj, _joints, per="joint"),
    "foot_contact": ObsTerm(lambda e: e.foot_contact.float(), _nf, _feet, per="foot"),
    "last_action": ObsTerm(lambda e: e.actions, _nj, _joints, per="joint"),
    # the gait clock (sin, cos of 2πφ); the mirror shifts its phase (rewards/gait.py)
    "gait_phase": ObsTerm(_clock, _const(2), _clock_mirror),
    # each foot's clock: sin 2πφ_f of every foot, then cos 2πφ_f; the mirror swaps mirrored feet
    "foot_phase": ObsTerm(_foot_clock, lambda e: 2 * e.num_feet, _foot_clock_mirror),
    # privileged
    "friction": ObsTerm(lambda e: e.friction[:, None], _const(1), _same),
    "added_mass": ObsTerm(lambda e: e.added_mass[:, None], _const(1), _same),
    "spring": ObsTerm(lambda e: torch.cat([e.spring_stiffness, e.spring_rest_angle], dim=1),
                      lambda e: 2 * e.num_actions, _spring_mirror),
    "motor_torque": ObsTerm(lambda e: e.motor_torque, _nj, _joints, per="joint"),
}


class ObservationError(InputError, KeyError):
    def __str__(self) -> str:  # KeyError quotes its message; this one is a sentence
        return str(self.args[0])


def selection(env: LeggedEnv, name: str, cfg: Any, where: str = "env.observations") -> np.ndarray | None:
    """The joints (or feet) a per-joint (per-foot) term ``name`` keeps by its configuration's ``joints`` (``feet``),
    as indices in the robot's order; None: all of them. A selection on a term without such values, one matching
    nothing, or one that leaves out a selected joint's (foot's) mirror image is an :class:`ObservationError`."""
    term = OBS_TERMS[name]
    joints, feet = list(getattr(cfg, "joints", None) or []), list(getattr(cfg, "feet", None) or [])
    for key, given, kind in (("joints", joints, "joint"), ("feet", feet, "foot")):
        if given and term.per != kind:
            raise ObservationError(f"{where}.{name}.{key}: {name} has no value per {kind}; select {key} on "
                                   f"{', '.join(n for n, t in OBS_TERMS.items() if t.per == kind)}")
    if not (joints or feet):
        return None
    robot = env.robot
    if joints:
        hits = [i for i, n in enumerate(robot.joint_names) if any(p in n for p in joints)]
        mirror, names = np.asarray(robot.mirror_index), robot.joint_names
    else:
        hits = [i for i, n in enumerate(robot.foot_names) if any(p in n for p in feet)]
        mirror, names = np.asarray(robot.foot_mirror_index), robot.foot_names
    key = "joints" if joints else "feet"
    unmatched = [p for p in (joints or feet) if not any(p in n for n in names)]
    if unmatched:
        raise ObservationError(f"{where}.{name}.{key}: {unmatched} match no {key[:-1] if joints else 'foot'} "
                               f"of {robot.name}: {', '.join(names)}")
    lost = [names[int(mirror[i])] for i in hits if int(mirror[i]) not in hits]
    if lost:
        raise ObservationError(f"{where}.{name}.{key}: the mirror image {lost[0]} of a selected one is left out; "
                               f"select mirror pairs together")
    return np.asarray(hits, dtype=np.int64)


def term_width(env: LeggedEnv, name: str, cfg: Any) -> int:
    """The width of term ``name`` under its configuration (its selection of joints or feet)."""
    idx = selection(env, name, cfg)
    return OBS_TERMS[name].dim(env) if idx is None else len(idx)


class ObservationGroup:
    """A list of configured terms concatenated into one ``(num_envs, dim)`` tensor."""

    def __init__(self, env: LeggedEnv, terms: dict[str, Any], noise: bool, noise_level: float,
                 clip: float) -> None:
        self.names: list[str] = []
        self.scales: list[float] = []
        self.noises: list[float] = []
        self.keep: list[torch.Tensor | None] = []
        """Per term, the indices of the joints (feet) it keeps, or None for all."""
        self._mirror: list[tuple[torch.Tensor, torch.Tensor | None] | None] = []
        """Per selecting term, its mirror within the selection: (positions of the mirror images, signs)."""
        for name, cfg in terms.items():
            if name not in OBS_TERMS:
                raise ObservationError(f"unknown observation term {name!r}; valid: {', '.join(OBS_TERMS)}")
            self.names.append(name)
            self.scales.append(float(cfg.scale))
            self.noises.append(float(cfg.noise) * noise_level if noise else 0.0)
            idx = selection(env, name, cfg)
            self.keep.append(None if idx is None else torch.as_tensor(idx, device=env.device))
            self._mirror.append(None if idx is None else self._sub_mirror(env, OBS_TERMS[name].per, idx))
        if not self.names:
            raise ObservationError("an observation group needs at least one term")
        self.dims = [OBS_TERMS[n].dim(env) if k is None else len(k) for n, k in zip(self.names, self.keep,
                                                                                 strict=True)]
        self.clip = clip

    @staticmethod
    def _sub_mirror(env: LeggedEnv, per: str, idx: np.ndarray) -> tuple[torch.Tensor, torch.Tensor | None]:
        full = np.asarray(env.robot.mirror_index if per == "joint" else env.robot.foot_mirror_index)
        where = {int(j): p for p, j in enumerate(idx)}
        position = torch.as_tensor([where[int(full[j])] for j in idx], device=env.device)
        sign = (torch.as_tensor(np.asarray(env.robot.mirror_sign)[idx], dtype=torch.float32, device=env.device)
                if per == "joint" else None)
        return position, sign

    @property
    def dim(self) -> int:
        return sum(self.dims)

    def compute(self, env: LeggedEnv, cache: dict[str, torch.Tensor] | None = None) -> torch.Tensor:
        """The group's observation; ``cache`` shares raw term values between groups within one step."""
        parts = []
        for name, scale, noise, keep in zip(self.names, self.scales, self.noises, self.keep, strict=True):
            if cache is None:
                x = OBS_TERMS[name].func(env)
            elif name in cache:
                x = cache[name]
            else:
                x = cache[name] = OBS_TERMS[name].func(env)
            if keep is not None:
                x = x[:, keep]
            if noise > 0.0:
                x = x + (2.0 * torch.rand_like(x) - 1.0) * noise
            parts.append(x * scale)
        return torch.cat(parts, dim=1).clamp_(-self.clip, self.clip)

    def mirror(self, env: LeggedEnv, obs: torch.Tensor) -> torch.Tensor:
        """Left/right mirror of a batch of this group's observations (scales are mirror-invariant)."""
        parts = torch.split(obs, self.dims, dim=-1)
        out = []
        for name, part, sub in zip(self.names, parts, self._mirror, strict=True):
            if sub is None:
                out.append(OBS_TERMS[name].mirror(env, part))
                continue
            position, sign = sub
            moved = part[..., position.to(part.device)]
            out.append(moved if sign is None else moved * sign.to(part.device, part.dtype))
        return torch.cat(out, dim=-1)

    def layout(self) -> list[tuple[str, int]]:
        return list(zip(self.names, self.dims, strict=True))
