"""Baselines: per-group cost maps, exact product-grid optimum, coordinate descent, random and dense search, plots."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from legged_design.design.baselines import (
    CostMaps,
    dense_reference_optimum,
    evaluations_to_reach,
    grid_cost_maps,
    grid_optimum,
    random_search,
    within_tolerance_target,
    zero_spring_theta,
)
from legged_design.design.objective import RolloutObjective
from legged_design.design.params import default_bounds
from legged_design.design.plots import plot_convergence, plot_cost_maps
from legged_design.design.rollout_file import synthetic_rollout

THETA_STAR = np.array([0.8, 1.2, 1.0, 0.2, 0.5, -0.8])

pytestmark = pytest.mark.usefixtures("one_thread")


@pytest.fixture(scope="module")
def objective() -> RolloutObjective:
    ro = synthetic_rollout(6, 2.0, 100.0, theta_star=THETA_STAR, residual=0.3, seed=8)
    return RolloutObjective(ro, default_bounds(), dtype="float64")


def test_cost_maps_keep_other_groups_at_zero_spring(objective):
    b = default_bounds()
    maps = grid_cost_maps(objective, b, resolution=5)
    assert maps.cost.shape == (3, 5, 5) and maps.K.shape == (3, 5)
    np.testing.assert_allclose(maps.base_theta[:3], 0.0)
    g, i, k = 2, 3, 1
    t = maps.theta(g, i, k)
    assert t[0] == t[1] == 0.0 and t[2] == maps.K[2, 3] and t[5] == maps.q0[2, 1]
    assert maps.cost[g, i, k] == pytest.approx(float(objective(t)))
    # at K = 0 the rest angle does not matter
    np.testing.assert_allclose(maps.cost[:, 0, :], maps.cost[:, :1, :1].repeat(5, axis=2)[:, 0, :], rtol=1e-12)


def test_separable_grid_optimum_equals_brute_force_product_grid(objective):
    b = default_bounds()
    res = 3
    maps = grid_cost_maps(objective, b, resolution=res)
    exact = grid_optimum(objective, b, maps=maps, method="separable-exact")
    per_group = [[(maps.K[g, i], maps.q0[g, k]) for i in range(res) for k in range(res)] for g in range(3)]
    combos = np.array([[a[0], bb[0], c[0], a[1], bb[1], c[1]] for a, bb, c in itertools.product(*per_group)])
    brute = objective(combos).numpy()
    assert exact.cost == pytest.approx(brute.min(), rel=1e-12)
    # coordinate descent is a black-box grid method: never better than the product-grid optimum
    cd = grid_optimum(objective, b, maps=maps, method="coordinate-descent")
    assert brute.min() - 1e-12 <= cd.cost <= float(objective(zero_spring_theta(b)))
    assert cd.n_evaluations == len(cd.costs) and cd.costs.min() == pytest.approx(cd.cost)
    assert exact.combined_map_cost >= exact.cost - 1e-12  # the per-map optima combined are no better


def test_auto_grid_method_falls_back_for_pooled_or_black_box(objective):
    b = default_bounds()
    pooled = RolloutObjective(objective.rollout, b, robust_mode="pooled", dtype="float64")
    assert grid_optimum(pooled, b, resolution=3).method == "coordinate-descent"
    assert grid_optimum(lambda t: objective(t), b, resolution=3).method == "coordinate-descent"
    assert grid_optimum(objective, b, resolution=3).method == "separable-exact"
    shuffled = grid_optimum(lambda t: objective(t), b, resolution=3, order_seed=1)
    assert shuffled.cost == pytest.approx(grid_optimum(lambda t: objective(t), b, resolution=3).cost)


def test_random_search_is_seeded_and_in_bounds(objective):
    b = default_bounds()
    r1, r2 = random_search(objective, b, 50, seed=3), random_search(objective, b, 50, seed=3)
    np.testing.assert_array_equal(r1.thetas, r2.thetas)
    assert b.contains(r1.thetas) and r1.cost == r1.costs.min()
    assert np.all(np.diff(r1.best_so_far) <= 0)


def test_dense_reference_finds_synthetic_optimum():
    ro = synthetic_rollout(6, 2.0, 100.0, theta_star=THETA_STAR, amplitude=[0.4] * 6, seed=8)
    obj = RolloutObjective(ro, default_bounds(), alpha=1.0, dtype="float64")
    d = dense_reference_optimum(obj, default_bounds(), n_points=2048, polish_starts=2, maxfev=600)
    assert d.cost <= d.sobol_cost
    assert d.cost <= float(obj(THETA_STAR)) + 0.01
    assert d.n_evaluations > 2048


def test_reach_helpers():
    assert evaluations_to_reach(np.array([5.0, 3.0, 4.0, 1.0]), 3.0) == 2
    assert evaluations_to_reach(np.array([5.0, 4.0]), 1.0) is None
    assert within_tolerance_target(2.0) == pytest.approx(2.02)


def test_plots_and_maps_round_trip(objective, tmp_path):
    b = default_bounds()
    maps = grid_cost_maps(objective, b, resolution=4)
    back = CostMaps.load(maps.save(tmp_path / "maps.npz"))
    np.testing.assert_array_equal(back.cost, maps.cost)
    bo = b.from_unit(np.random.default_rng(0).random((7, 6)))
    p1 = plot_cost_maps(maps, tmp_path / "maps.png", bo_theta=bo, bo_best=bo[0], title="test")
    runs = {"random": [random_search(objective, b, 20, seed=s).costs for s in range(3)]}
    p2 = plot_convergence(runs, tmp_path / "conv.png", reference=float(runs["random"][0].min()) * 0.9)
    assert p1.stat().st_size > 1000 and p2.stat().st_size > 1000
