"""Per-robot added-mass levels: promotion on good tracking without a fall, demotion on a fall, bands, resume."""

from __future__ import annotations

import pytest
import torch

from legged_design.envs.curriculum import MassLevels
from legged_design.envs.legged_env import LeggedEnv
from legged_design.errors import ConfigError


def test_levels_move_up_on_good_tracking_down_on_falls_and_stay_otherwise():
    levels = MassLevels(4, 0.0, 3.0, 0.25, promote_ratio=0.57, start_level=2)
    assert levels.max_level == 12
    ids = torch.arange(4)
    levels.update(ids, tracking_ratio=torch.tensor([0.9, 0.9, 0.3, 0.3]), fell=torch.tensor([False, True, False, True]))
    assert levels.levels.tolist() == [3, 1, 2, 1]  # promoted, demoted (a fall wins over tracking), kept, demoted
    levels.update(torch.tensor([1]), torch.tensor([0.0]), torch.tensor([True]))
    levels.update(torch.tensor([1]), torch.tensor([0.0]), torch.tensor([True]))
    assert levels.levels[1] == 0  # never below level 0
    top = MassLevels(1, 0.0, 1.0, 0.25, promote_ratio=0.5, start_level=4)
    top.update(torch.tensor([0]), torch.tensor([1.0]), torch.tensor([False]))
    assert top.levels[0] == top.max_level == 4  # never above the top


def test_masses_are_drawn_from_each_robots_band():
    gen = torch.Generator().manual_seed(0)
    levels = MassLevels(3, 0.5, 3.0, 0.5, promote_ratio=0.57, generator=gen)
    levels.levels = torch.tensor([0, 2, 5])
    lo, hi = levels.band(torch.arange(3))
    assert lo.tolist() == [0.5, 1.0, 2.5] and hi.tolist() == [0.5, 1.5, 3.0]
    draws = torch.stack([levels.sample(torch.arange(3)) for _ in range(200)])
    assert torch.all(draws >= lo) and torch.all(draws <= hi) and draws[:, 2].std() > 0.1


def test_robots_start_spread_over_the_levels_up_to_the_initial_mass():
    gen = torch.Generator().manual_seed(1)
    levels = MassLevels(3000, 0.0, 3.5, 0.5, promote_ratio=0.57, generator=gen, init_max_mass=1.0)
    counts = torch.bincount(levels.levels, minlength=levels.max_level + 1)
    assert counts[3:].sum() == 0  # nobody above the 1 kg level (level 2)
    assert torch.all((counts[:3] - 1000).abs() < 120)  # levels 0, 1, 2 about equally often
    assert torch.all(MassLevels(5, 0.0, 3.5, 0.5, 0.57, init_max_mass=0.0).levels == 0)


def test_bad_settings_and_a_resume_with_other_robot_counts_are_refused():
    with pytest.raises(ConfigError, match="added_mass_step"):
        MassLevels(2, 0.0, 3.0, 0.0, 0.5)
    levels = MassLevels(2, 0.0, 3.0, 0.25, 0.5)
    with pytest.raises(ConfigError, match="env.num_envs"):
        levels.load_state({"levels": [1, 2, 3]})


def test_the_env_judges_each_robot_on_its_own_episode(make_cfg):
    cfg = make_cfg("env.num_envs=4", "env.domain_rand.added_mass_curriculum=true",
                   "env.domain_rand.added_mass_curriculum_mode=per_robot", "env.domain_rand.added_mass_range=[0,2]",
                   "env.domain_rand.added_mass_step=0.25", "env.domain_rand.added_mass_init_max=0",
                   "env.domain_rand.push_robots=false")
    env = LeggedEnv(cfg)
    env.reset_all()
    assert env.mass_levels is not None and torch.all(env.added_mass == 0.0)  # level 0 carries the lower end
    env.mass_levels.levels[:] = 3
    manager = env.reward_manager
    scale = manager.scales["tracking_lin_vel"]
    env.episode_length_buf[:] = 10
    manager.episode_sums["tracking_lin_vel"][:] = torch.tensor([10 * scale, 10 * scale, 0.0, 0.0])
    manager.episode_sums["tracking_ang_vel"][:] = 10 * manager.scales["tracking_ang_vel"]
    env.terminated[:] = torch.tensor([False, True, False, True])
    env._judge_mass_levels(torch.arange(4))
    assert env.mass_levels.levels.tolist() == [4, 2, 3, 2]
    env.reset_idx(torch.arange(4))
    lo, hi = env.mass_levels.band(torch.arange(4))
    assert torch.all(env.added_mass >= lo) and torch.all(env.added_mass <= hi) and env.added_mass[0] > 0.75
    assert env.curriculum_state()["mass_levels"]["levels"] == [4, 2, 3, 2]


@pytest.mark.parametrize("terms, promoted", [(["tracking_lin_vel"], True),
                                             (["tracking_lin_vel", "tracking_ang_vel"], False)])
def test_a_robot_that_does_not_turn_as_asked_is_not_promoted_when_yaw_is_judged(make_cfg, terms, promoted):
    cfg = make_cfg("env.num_envs=2", "env.domain_rand.added_mass_curriculum=true",
                   "env.domain_rand.added_mass_curriculum_mode=per_robot", "env.domain_rand.added_mass_range=[0,2]",
                   "env.domain_rand.added_mass_init_max=0", "env.domain_rand.push_robots=false",
                   f"env.domain_rand.added_mass_promote_terms=[{','.join(terms)}]")
    env = LeggedEnv(cfg)
    env.reset_all()
    manager = env.reward_manager
    env.episode_length_buf[:] = 10
    manager.episode_sums["tracking_lin_vel"][:] = 10 * manager.scales["tracking_lin_vel"]  # perfect forward
    manager.episode_sums["tracking_ang_vel"][:] = 0.2 * 10 * manager.scales["tracking_ang_vel"]  # poor yaw
    env.terminated[:] = False
    env._judge_mass_levels(torch.arange(2))
    assert env.mass_levels.levels.tolist() == ([1, 1] if promoted else [0, 0])


def test_promotion_on_an_unweighted_reward_term_is_refused(make_cfg):
    cfg = make_cfg("env.num_envs=2", "env.domain_rand.added_mass_curriculum=true",
                   "env.domain_rand.added_mass_curriculum_mode=per_robot", "env.domain_rand.added_mass_range=[0,2]",
                   "env.domain_rand.added_mass_promote_terms=[tracking_lin_vel,feet_slip]")
    with pytest.raises(ConfigError, match="added_mass_promote_terms.*feet_slip"):
        LeggedEnv(cfg)


def test_a_share_of_episodes_draws_below_the_band_and_cannot_promote():
    gen = torch.Generator().manual_seed(2)
    levels = MassLevels(4000, 0.0, 3.5, 0.5, promote_ratio=0.5, generator=gen, start_level=6, below_fraction=0.3)
    ids = torch.arange(4000)
    mass = levels.sample(ids)
    below = mass < 2.5  # band of level 6: [2.5, 3.0]
    assert float(below.float().mean()) == pytest.approx(0.3 * 2.5 / 3.0, abs=0.03)  # U(0, 3) lands below 2.5
    assert torch.all(mass <= 3.0) and torch.all(mass >= 0.0)
    levels.update(ids, torch.ones(4000), torch.zeros(4000, dtype=torch.bool))
    promoted = levels.levels == 7
    assert not promoted[below].any()  # a light episode proves nothing about the level
    assert float(promoted.float().mean()) == pytest.approx(0.7, abs=0.03)
    with pytest.raises(ConfigError, match="added_mass_below_fraction = 1.5"):
        MassLevels(2, 0.0, 3.0, 0.5, 0.5, below_fraction=1.5)


def test_a_share_of_episodes_draws_above_the_band_and_judges_nothing():
    gen = torch.Generator().manual_seed(3)
    levels = MassLevels(4000, 0.0, 3.5, 0.5, promote_ratio=0.5, generator=gen, start_level=2, below_fraction=0.2,
                        above_fraction=0.3)
    ids = torch.arange(4000)
    mass = levels.sample(ids)
    above = mass > 1.0  # band of level 2: [0.5, 1.0]
    assert float(above.float().mean()) == pytest.approx(0.3, abs=0.03)
    assert torch.all(mass[above] <= 3.5) and float(mass[above].mean()) == pytest.approx(2.25, abs=0.05)
    fell = torch.rand(4000, generator=gen) < 0.5
    levels.update(ids, torch.ones(4000), fell)
    assert torch.all(levels.levels[above] == 2)  # neither promoted nor demoted
    assert torch.all(levels.levels[~above & fell] == 1)
    with pytest.raises(ConfigError, match="added_mass_above_fraction = 0.9 must lie in"):
        MassLevels(2, 0.0, 3.0, 0.5, 0.5, below_fraction=0.2, above_fraction=0.9)
