"""Sum the configured reward terms and PBRS shaping, and keep per-term episode sums for logging.

Everything stays on the device of the environment's state: the step's total, the per-term values the curricula
read, the episode sums, the means of the episodes that end (0-d tensors, read on the host once per training
iteration), and the finiteness flag of the total, which the environment brings to the host with its other
per-step flags instead of waiting here.
"""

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
        device: torch device of the sums.
    """

    def __init__(self, scales: dict[str, float], potentials: dict[str, float], dt: float, num_envs: int,
                 pbrs_gamma: float = 1.0, only_positive: bool = False, device: torch.device | str = "cpu") -> None:
        for name in scales:
            if name not in REWARD_TERMS:
                raise RewardConfigError(
                    f"unknown reward term {name!r} in rewards.scales; valid: {', '.join(REWARD_TERMS)}"
                )
        self.scales = {n: float(w) * dt for n, w in scales.items() if w != 0.0}
        self.shaping = PotentialShaping(potentials, pbrs_gamma)
        self.only_positive = only_positive
        names = list(self.scales) + [f"pbrs_{n}" for n in self.shaping.names]
        self.device = torch.device(device)
        # one (terms, N) block, each term's sums a row of it: the episodes that end are read in one operation
        self._sums = torch.zeros(len(names), num_envs, device=self.device)
        self.episode_sums = dict(zip(names, self._sums.unbind(0), strict=True))
        """Per term, the episode's running sum of its weighted reward, ``(num_envs,)`` (views of one block)."""
        self.step_values: dict[str, torch.Tensor] = {}
        """Weighted value of each term on the last step, ``(num_envs,)`` (read by the curricula)."""
        self.finite = torch.ones((), dtype=torch.bool, device=self.device)
        """Whether the last total was finite everywhere (0-d, on the device)."""

    def before_step(self, env: Any) -> None:
        self.shaping.cache(env)

    def compute(self, env: Any, done: torch.Tensor, check: bool = True) -> torch.Tensor:
        """Total reward of the step that just happened; ``done`` masks the PBRS shaping. With ``check`` a
        non-finite total raises here (waiting for the device); without it :attr:`finite` holds the flag for
        :meth:`raise_non_finite`."""
        total = torch.zeros(env.num_envs, device=done.device)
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
        self.finite = torch.isfinite(total).all()
        if check and not self.finite:
            self.raise_non_finite(env)
        return total

    def raise_non_finite(self, env: Any) -> None:
        """Raise :class:`NonFiniteRewardError` naming the terms that are not finite at the current state."""
        bad = [n for n in self.scales if not torch.isfinite(REWARD_TERMS[n](env)).all()]
        raise NonFiniteRewardError(
            f"non-finite reward from term(s) {bad or ['pbrs']}; check the state for NaN (diverged simulation?)"
        )

    def pop_episode_sums(self, ids: torch.Tensor, episode_length_s: float) -> dict[str, torch.Tensor]:
        """Mean per-second reward of each term over the episodes ``ids`` (device ids) that just ended, as 0-d
        float64 tensors on the device; zero their sums."""
        means = (self._sums[:, ids].mean(dim=1).double() / episode_length_s).unbind(0)
        self._sums[:, ids] = 0.0
        return {f"rew_{name}": mean for name, mean in zip(self.episode_sums, means, strict=True)}
