"""Sum the configured reward terms and PBRS shaping, and keep per-term episode sums for logging."""

from __future__ import annotations

from typing import Any

import torch

from legged_design.errors import InputError
from legged_design.rewards.pbrs import PotentialShaping, RewardConfigError
from legged_design.rewards.terms import REWARD_TERMS


class NonFiniteRewardError(InputError, FloatingPointError):
    """A reward term produced NaN or Inf."""


class RewardManager:
    """Weighted sum of reward terms (× policy dt, as legged_gym) plus PBRS shaping (not × dt).

    Args:
        scales: term name → weight; zero weights are dropped.
        potentials: PBRS potential name → weight.
        dt: policy step [s].
        num_envs: batch size.
        pbrs_gamma: γ_pb of the shaping.
        only_positive: clip the total at zero before the termination term is added (legged_gym's option).
    """

    def __init__(self, scales: dict[str, float], potentials: dict[str, float], dt: float, num_envs: int,
                 pbrs_gamma: float = 1.0, only_positive: bool = False) -> None:
        for name in scales:
            if name not in REWARD_TERMS:
                raise RewardConfigError(
                    f"unknown reward term {name!r} in rewards.scales; valid: {', '.join(REWARD_TERMS)}"
                )
        self.scales = {n: float(w) * dt for n, w in scales.items() if w != 0.0}
        self.shaping = PotentialShaping(potentials, pbrs_gamma)
        self.only_positive = only_positive
        names = list(self.scales) + [f"pbrs_{n}" for n in self.shaping.names]
        self.episode_sums = {n: torch.zeros(num_envs) for n in names}
        self.step_values: dict[str, torch.Tensor] = {}
        """Weighted value of each term on the last step, ``(num_envs,)`` (read by the curricula)."""

    def before_step(self, env: Any) -> None:
        self.shaping.cache(env)

    def compute(self, env: Any, done: torch.Tensor) -> torch.Tensor:
        """Total reward of the step that just happened; ``done`` masks the PBRS shaping."""
        total = torch.zeros(env.num_envs)
        for name, weight in self.scales.items():
            if name == "termination":
                continue
            value = REWARD_TERMS[name](env) * weight
            total += value
            self.episode_sums[name] += value
            self.step_values[name] = value
        for name, value in self.shaping.shaping(env, done).items():
            total += value
            self.episode_sums[f"pbrs_{name}"] += value
        if self.only_positive:
            total.clamp_(min=0.0)
        if "termination" in self.scales:
            value = REWARD_TERMS["termination"](env) * self.scales["termination"]
            total += value
            self.episode_sums["termination"] += value
        if not torch.isfinite(total).all():
            bad = [n for n in self.scales if not torch.isfinite(REWARD_TERMS[n](env)).all()]
            raise NonFiniteRewardError(
                f"non-finite reward from term(s) {bad or ['pbrs']}; check the state for NaN (diverged simulation?)"
            )
        return total

    def pop_episode_sums(self, ids: torch.Tensor, episode_length_s: float) -> dict[str, float]:
        """Mean per-second reward of each term over the episodes ``ids`` that just ended; zero their sums."""
        out = {}
        for name, sums in self.episode_sums.items():
            out[f"rew_{name}"] = float(sums[ids].mean()) / episode_length_s
            sums[ids] = 0.0
        return out
