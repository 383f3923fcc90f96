"""The headline table on hand-built payload and velocity results: which values it pairs, how a failure at 0 kg
counts, the comparator order, the base policy as one value per PEA seed, and the statement."""

from __future__ import annotations

import math

import pytest

from legged_design.analysis.headline_table import headline_table, markdown


def _payload(pea, pea_falls, baseline, levels, base=None, strongest="baseline_levels", design_mass=3.0):
    result = {"design_mass": design_mass, "protocol": {"num_envs": 50}, "run_set": {"seeds": [0, 1, 2]},
              "headline_baseline": {"variant": strongest},
              "variants": {"pea": {"capacity_kg": {"per_seed": pea}, "capacity_falls_only_kg": {"per_seed": pea_falls}},
                           "baseline": {"capacity_kg": {"per_seed": baseline},
                                        "capacity_falls_only_kg": {"per_seed": baseline}},
                           "baseline_levels": {"capacity_kg": {"per_seed": levels},
                                               "capacity_falls_only_kg": {"per_seed": levels}}}}
    if base is not None:
        result["reference"] = {"base": {"capacity_kg": base[0], "capacity_falls_only_kg": base[1]}}
    return result


def _velocity(rows):
    """``rows``: (added mass, {variant: per-seed maxima}, base maximum or None)."""
    table = []
    for mass, per_variant, base in rows:
        row = {"added_mass": mass, **{v: {"per_seed": s, "max_velocity_mean": sum(s) / len(s)}
                                      for v, s in per_variant.items()},
               # a comparison key with per-seed values of its own: not a variant
               "gain_percent_paired": {"per_seed": [1.0, 2.0, 3.0]}}
        if base is not None:
            row["reference"] = {"base": {"max_velocity": base}}
        table.append(row)
    return {"protocol": {"num_envs": 50}, "table": table}


VELOCITY = _velocity([(0.0, {"pea": [1.2, 1.3, 1.4], "baseline": [1.0, 1.3, 1.5],
                              "baseline_levels": [1.1, 1.1, 1.1]}, 1.2),
                      (3.0, {"pea": [0.4, 0.0, 0.5], "baseline": [0.0, 0.0, 0.0],
                             "baseline_levels": [0.2, 0.0, 0.0]}, None)])


def _row(table, metric, versus):
    return next(r for r in table["rows"] if r["metric"] == metric and r["versus"] == versus)


def test_a_capacity_that_fails_at_0_kg_counts_as_0_kg_in_both_variants():
    payload = _payload(pea=[3.0, 2.5, None], pea_falls=[3.5, 3.0, 0.5], baseline=[1.0, None, None],
                       levels=[1.0, 0.5, 0.5])
    table = headline_table(payload, VELOCITY, resamples=500, seed=0)
    row = _row(table, "capacity_kg", "baseline")
    # seed by seed: 3 - 1, 2.5 - 0, 0 - 0
    assert row["pea"]["per_seed"] == [3.0, 2.5, 0.0] and row["other"]["per_seed"] == [1.0, 0.0, 0.0]
    assert row["difference"] == pytest.approx(1.5)
    assert (row["wins"], row["ties"], row["losses"]) == (2, 1, 0)
    assert row["pairs"] == 3


def test_the_strongest_no_spring_variant_comes_first_and_the_velocity_masses_are_metrics():
    payload = _payload(pea=[3.0, 2.5, 3.0], pea_falls=[3.5, 3.0, 3.0], baseline=[1.0, 0.0, 0.0],
                       levels=[1.0, 0.5, 0.5], strongest="baseline_levels")
    table = headline_table(payload, VELOCITY, resamples=500, seed=0)
    metrics = list(dict.fromkeys(r["metric"] for r in table["rows"]))
    assert metrics == ["capacity_kg", "capacity_falls_only_kg", "max_velocity@0", "max_velocity@3"]
    for metric in metrics:
        rows = [r for r in table["rows"] if r["metric"] == metric and r["kind"] == "variant"]
        assert [r["versus"] for r in rows] == ["baseline_levels", "baseline"]
        assert [r["strongest"] for r in rows] == [True, False]
    # the base policy's row (velocity at 0 kg only in these results) follows the variants
    assert [r["versus"] for r in table["rows"] if r["metric"] == "max_velocity@0"][-1] == "base"
    assert _row(table, "max_velocity@3", "baseline")["other"]["per_seed"] == [0.0, 0.0, 0.0]
    assert table["strongest_no_spring"] == "baseline_levels"


def test_the_base_policy_is_one_value_against_every_pea_seed():
    payload = _payload(pea=[3.0, 0.5, None], pea_falls=[3.5, 1.0, 0.5], baseline=[0.0, 0.0, 0.0],
                       levels=[0.0, 0.0, 0.0], base=(None, 0.5))
    table = headline_table(payload, VELOCITY, resamples=500, seed=0)
    cap = _row(table, "capacity_kg", "base")
    assert cap["kind"] == "reference" and cap["other"]["per_seed"] == [0.0]
    assert (cap["wins"], cap["ties"], cap["losses"]) == (2, 1, 0)
    # P(PEA > base): two seeds above, one tied (counted half)
    assert cap["probability_of_improvement"] == pytest.approx(2.5 / 3)
    falls = _row(table, "capacity_falls_only_kg", "base")
    assert (falls["wins"], falls["ties"], falls["losses"]) == (2, 1, 0)
    vel = _row(table, "max_velocity@0", "base")
    assert (vel["wins"], vel["ties"], vel["losses"]) == (2, 1, 0)  # 1.2 ties, 1.3 and 1.4 above
    # at 3 kg the velocity result has no reference row: no base row there
    assert not [r for r in table["rows"] if r["metric"] == "max_velocity@3" and r["versus"] == "base"]


def test_the_statement_counts_the_seeds_that_carry_the_design_mass_and_reads_the_bootstrap_interval():
    ahead = _payload(pea=[3.0, 3.5, 2.5], pea_falls=[3.5, 3.5, 3.0], baseline=[0.0, 0.0, 0.0],
                     levels=[0.5, 1.0, 0.5])
    table = headline_table(ahead, VELOCITY, resamples=2000, seed=0)
    assert table["design_mass_carried"] == {"seeds": 2, "of": 3}
    assert "in 2 of 3 seeds" in table["statement"] and "baseline_levels" in table["statement"]
    assert "(above zero)" in table["statement"]
    mixed = _payload(pea=[3.0, 0.0, 0.5], pea_falls=[3.5, 0.5, 1.0], baseline=[0.0, 0.0, 0.0],
                     levels=[0.5, 1.0, 0.5])
    table = headline_table(mixed, VELOCITY, resamples=2000, seed=0)
    lo, hi = _row(table, "capacity_kg", "baseline_levels")["bootstrap_ci95"]
    assert lo < 0 < hi and "(includes zero)" in table["statement"]
    assert "in 1 of 3 seeds" in table["statement"]


def test_the_markdown_has_one_line_per_row_and_the_statement():
    payload = _payload(pea=[3.0, 2.5, None], pea_falls=[3.5, 3.0, 0.5], baseline=[1.0, None, None],
                       levels=[1.0, 0.5, 0.5], base=(0.0, 0.5))
    table = headline_table(payload, VELOCITY, resamples=500, seed=0)
    text = markdown(table)
    body = [line for line in text.splitlines() if line.startswith("| ") and not line.startswith("| metric")]
    assert len(body) == len(table["rows"]) == 4 * 2 + 3  # 4 metrics × 2 variants, base at 3 of them
    assert text.rstrip().endswith(table["statement"])
    assert "(strongest)" in text and "(reference)" in text
    assert all(math.isfinite(r["probability_of_improvement"]) for r in table["rows"])
