"""The paired bootstrap and the probability of improvement on hand-built per-seed values."""

from __future__ import annotations

import math

import pytest

from legged_design.analysis.stats import paired_bootstrap, pea_statistics, probability_of_improvement

R, SEED = 10000, 0


def test_when_every_pair_improves_p_is_one_and_the_interval_lies_above_zero():
    assert probability_of_improvement([2.0, 3.0, 4.0], [1.0, 1.0, 1.0]) == 1.0
    b = paired_bootstrap([2.0, 3.0, 4.0], [1.0, 1.0, 1.0], R, SEED)
    assert b["pairs"] == 3 and b["mean_difference"] == pytest.approx(2.0)
    lo, hi = b["difference_ci95"]
    assert 1.0 <= lo < 2.0 < hi <= 3.0  # resampled means of 1, 2, 3 lie in [1, 3]
    assert b["ratio_ci95"][0] > 1.0


def test_identical_variants_give_one_half_and_a_point_interval():
    assert probability_of_improvement([1.0, 2.0, 3.0], [1.0, 2.0, 3.0]) == 0.5  # 3 ties, 3 above, 3 below
    assert probability_of_improvement([1.5, 1.5], [1.5, 1.5]) == 0.5
    b = paired_bootstrap([1.0, 2.0, 3.0], [1.0, 2.0, 3.0], R, SEED)
    assert b["difference_ci95"] == [0.0, 0.0] and b["ratio_ci95"] == [1.0, 1.0]


def test_ties_count_half_and_a_missing_value_counts_as_the_floor():
    assert probability_of_improvement([1.0, 2.0], [1.0, 1.0]) == 0.75  # two ties, two wins over four pairs
    assert probability_of_improvement([None], [0.5]) == 0.0
    assert probability_of_improvement([None], [0.0]) == 0.5
    assert math.isnan(probability_of_improvement([], [1.0]))


def test_the_percentile_interval_of_two_pairs_spans_their_differences():
    # differences 0.2 and -0.1: resampled means -0.1, 0.05, 0.2 with chances 1/4, 1/2, 1/4
    b = paired_bootstrap([1.2, 0.9], [1.0, 1.0], R, SEED)
    assert b["difference_ci95"] == pytest.approx([-0.1, 0.2])
    assert b["log_ratio_ci95"] == pytest.approx([math.log(0.9), math.log(1.2)])


def test_strata_keep_their_pairs_apart():
    # differences 0, 0 in one stratum and 1, 1 in the other: within strata every resample has mean 0.5
    t, c = [1.0, 1.0, 2.0, 2.0], [1.0, 1.0, 1.0, 1.0]
    assert paired_bootstrap(t, c, R, SEED, strata=["a", "a", "b", "b"])["difference_ci95"] == pytest.approx([0.5, 0.5])
    # pooled, a resample of four draws all 0 (or all 1) has a chance of 1/16, above 2.5 %
    assert paired_bootstrap(t, c, R, SEED)["difference_ci95"] == pytest.approx([0.0, 1.0])


def test_the_same_seed_gives_the_same_interval():
    t, c = [0.3, 1.1, 0.7, 0.2, 0.9], [0.5, 0.4, 0.6, 0.1, 0.2]
    assert paired_bootstrap(t, c, R, SEED) == paired_bootstrap(t, c, R, SEED)
    assert paired_bootstrap(t, c, 200, 3)["resamples"] == 200


def test_pairs_that_cannot_enter_a_ratio_are_left_out_of_it_only():
    b = paired_bootstrap([2.0, 0.0, None], [1.0, 1.0, 1.0], R, SEED)
    assert b["pairs"] == 3 and b["log_ratio_pairs"] == 1 and b["log_ratio_excluded"] == 2
    assert b["mean_difference"] == pytest.approx(-1 / 3)  # 1, -1 and -1: the missing value counted as 0
    assert b["mean_log_ratio"] == pytest.approx(math.log(2.0))
    assert all(math.isnan(x) for x in b["log_ratio_ci95"])  # one pair: no interval
    one = paired_bootstrap([2.0], [1.0], R, SEED)
    assert all(math.isnan(x) for x in one["difference_ci95"])


def test_the_comparison_keys():
    assert set(pea_statistics([2.0, 3.0], [1.0, 1.0], R, SEED)) == {"bootstrap_ci95", "probability_of_improvement"}
