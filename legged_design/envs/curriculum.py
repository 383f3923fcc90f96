"""Per-robot added-mass levels: a payload curriculum judged on each robot's own episodes.

Like legged_gym's terrain levels (and mjlab's ``terrain_levels_vel``), every robot carries a level
:math:`\\ell \\in \\{0, \\dots, L\\}`; at the end of each of its episodes the robot moves

* **up** one level when it did not fall and tracked its forward command well (mean ``tracking_lin_vel`` reward
  at least ``promote_ratio`` of its maximum),
* **down** one level when it fell,
* nowhere otherwise,

and its next episode carries an added base mass drawn uniformly from its level's band
:math:`[(\\ell - 1)\\,\\Delta m, \\ell\\,\\Delta m] \\cap [m_{lo}, m_{hi}]` (level 0 carries :math:`m_{lo}`), or, in a
share ``below_fraction`` of the episodes, from :math:`[m_{lo}, \\ell\\,\\Delta m]` (such an episode can demote the
robot, not promote it), and in a share ``above_fraction`` from above the band, :math:`[\\ell\\,\\Delta m, m_{hi}]`
(training data at payloads the robot cannot carry yet; such an episode neither promotes nor demotes). Unlike a
shared upper bound, which stalls as soon as a few robots fall at the frontier, the population spreads over the
levels it can carry, and each robot is pushed exactly as far as it succeeds.
"""

from __future__ import annotations

import math
from typing import Any

import torch

from legged_design.errors import ConfigError


class MassLevels:
    """Added-mass levels of ``num_envs`` robots (state on the CPU, float32 masses)."""

    def __init__(self, num_envs: int, mass_lo: float, mass_hi: float, step: float, promote_ratio: float,
                 generator: torch.Generator | None = None, start_level: int = 0,
                 init_max_mass: float = 0.0, below_fraction: float = 0.0, above_fraction: float = 0.0) -> None:
        if step <= 0.0:
            raise ConfigError(f"env.domain_rand.added_mass_step = {step} must be > 0 for per-robot mass levels")
        if not 0.0 <= mass_lo <= mass_hi:
            raise ConfigError(f"env.domain_rand.added_mass_range = [{mass_lo}, {mass_hi}] must satisfy 0 <= lo <= hi")
        self.mass_lo, self.mass_hi, self.step = float(mass_lo), float(mass_hi), float(step)
        self.max_level = max(0, math.ceil((self.mass_hi - self.mass_lo) / self.step - 1e-9))
        self.promote_ratio = float(promote_ratio)
        if not 0.0 <= below_fraction <= 1.0:
            raise ConfigError(f"env.domain_rand.added_mass_below_fraction = {below_fraction} must lie in [0, 1]")
        if not 0.0 <= above_fraction <= 1.0 - below_fraction:
            raise ConfigError(f"env.domain_rand.added_mass_above_fraction = {above_fraction} must lie in [0, 1 - "
                              f"added_mass_below_fraction] = [0, {1.0 - below_fraction:g}]")
        self.below_fraction = float(below_fraction)
        self.above_fraction = float(above_fraction)
        self.below_episode = torch.zeros(num_envs, dtype=torch.bool)
        self.above_episode = torch.zeros(num_envs, dtype=torch.bool)
        self.gen = generator
        self.levels = torch.full((num_envs,), min(int(start_level), self.max_level), dtype=torch.long)
        init_top = min(self.max_level, math.floor(max(init_max_mass - self.mass_lo, 0.0) / self.step + 1e-9))
        if init_top > 0:
            # spread the population over the levels up to init_max_mass (legged_gym's max_init_terrain_level)
            self.levels = torch.randint(0, init_top + 1, (num_envs,), generator=self.gen)

    def update(self, ids: torch.Tensor, tracking_ratio: torch.Tensor, fell: torch.Tensor) -> None:
        """Promote or demote the robots ``ids`` whose episodes just ended."""
        # an episode drawn below the band proves nothing about the level: it can demote, not promote
        up = (~fell) & (tracking_ratio >= self.promote_ratio) & ~self.below_episode[ids]
        # an episode drawn above the band is practice: it judges nothing
        above = self.above_episode[ids]
        step = torch.where(above, 0, up.long() - fell.long())
        self.levels[ids] = (self.levels[ids] + step).clamp(0, self.max_level)

    def band(self, ids: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Lower and upper added mass [kg] of the robots' level bands."""
        lv = self.levels[ids].float()
        hi = (self.mass_lo + lv * self.step).clamp(max=self.mass_hi)
        lo = (self.mass_lo + (lv - 1.0) * self.step).clamp(min=self.mass_lo)
        return lo, hi

    def sample(self, ids: torch.Tensor) -> torch.Tensor:
        """Added masses for the next episodes of ``ids``: from each robot's band, or with probability
        ``below_fraction`` from anywhere below its band's top (lighter payloads are not free with a spring sized
        for a heavy one: its preload then lifts the robot)."""
        lo, hi = self.band(ids)
        if self.below_fraction > 0 or self.above_fraction > 0:
            u = torch.rand(len(ids), generator=self.gen)
            below = u < self.below_fraction
            above = (~below) & (u < self.below_fraction + self.above_fraction)
            lo = torch.where(below, torch.full_like(lo, self.mass_lo), lo)
            lo, hi = torch.where(above, hi, lo), torch.where(above, torch.full_like(hi, self.mass_hi), hi)
            self.below_episode[ids] = below
            self.above_episode[ids] = above
        return lo + (hi - lo) * torch.rand(len(ids), generator=self.gen)

    def statistics(self) -> dict[str, float]:
        """Mean and maximum level mass and the share of robots at the top level."""
        mass = (self.mass_lo + self.levels.float() * self.step).clamp(max=self.mass_hi)
        return {"mean_level_mass": float(mass.mean()), "max_level_mass": float(mass.max()),
                "share_at_top": float((self.levels == self.max_level).float().mean())}

    def state(self) -> dict[str, Any]:
        return {"levels": self.levels.tolist()}

    def load_state(self, state: dict[str, Any]) -> None:
        levels = torch.as_tensor(state["levels"], dtype=torch.long)
        if levels.shape != self.levels.shape:
            raise ConfigError(f"saved mass levels are for {levels.numel()} robots, this run has "
                              f"{self.levels.numel()}; resume with the same env.num_envs")
        self.levels = levels.clamp(0, self.max_level)
