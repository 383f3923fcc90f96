"""Termination terms: plain functions of the environment state, each returning ``(num_envs,)`` bools on its
device, with per-term parameters, and the manager that combines them.

An episode *terminates* (a fall: the robot's last step is terminal) when any term fires or its simulation
diverged; it *times out* (truncated, not terminal: rsl_rl bootstraps the value there) when it reaches the episode
length without terminating.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import torch

TerminationFn = Callable[..., torch.Tensor]


def illegal_contact(env: Any) -> torch.Tensor:
    """The body, a hip module or a thigh touches the floor (the robot's termination sensors)."""
    return env.termination_contact


def bad_orientation(env: Any, max_tilt: float) -> torch.Tensor:
    """The base tilts more than ``max_tilt`` [rad] from upright: the projected gravity's z component is above
    −cos(max_tilt)."""
    return env.projected_gravity[:, 2] > -math.cos(max_tilt)


def base_too_low(env: Any, min_height: float) -> torch.Tensor:
    """The base is below ``min_height`` [m]."""
    return env.base_pos[:, 2] < min_height


def time_out(env: Any) -> torch.Tensor:
    """The episode ran past its length."""
    return env.episode_length_device > env.max_episode_length


@dataclass(frozen=True)
class TerminationTerm:
    func: TerminationFn
    params: dict[str, Any] = field(default_factory=dict)


class TerminationManager:
    """ORs the configured terms (``env.terminations``) and a diverged-simulation mask into ``terminated``, and
    derives ``time_outs``."""

    def __init__(self, terms: dict[str, TerminationTerm]) -> None:
        self.terms = terms

    @classmethod
    def from_config(cls, cfg: Any) -> TerminationManager:
        """The terms of ``env.terminations``: floor contact (optional), tilt and base height."""
        terms: dict[str, TerminationTerm] = {}
        if cfg.contact:
            terms["illegal_contact"] = TerminationTerm(illegal_contact)
        terms["bad_orientation"] = TerminationTerm(bad_orientation, {"max_tilt": float(cfg.max_tilt)})
        terms["base_too_low"] = TerminationTerm(base_too_low, {"min_height": float(cfg.min_base_height)})
        return cls(terms)

    def compute(self, env: Any, diverged: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``(terminated, time_outs)`` of the step that just happened (``diverged``: the simulation's mask)."""
        terminated = diverged.clone()
        for term in self.terms.values():
            terminated |= term.func(env, **term.params)
        return terminated, time_out(env) & ~terminated
