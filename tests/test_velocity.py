"""The maximum forward velocity: the task definition and the falls-only one on hand-built curves, the table over
seeds on hand-made per-seed maxima (PEA against each no-spring variant, the bootstrap and the probability of
improvement), the printed lines, the figure's fall bound and the per-policy cache."""

from __future__ import annotations

import math

import numpy as np
import pytest
from omegaconf import OmegaConf

from legged_design.analysis import velocity
from legged_design.analysis.velocity import (
    max_velocity,
    max_velocity_falls_only,
    summary_lines,
    velocity_commands,
    velocity_table,
)

T1 = 12.706204736174698  # Student t, 97.5 % quantile, 1 degree of freedom (two seeds)
BOUND = 0.1  # the fall bound of these tests (the configuration's comes from task.max_fall_rate)
TASK = {"max_fall_rate": BOUND, "walk_speed_tolerance": 0.5, "walk_min_speed": 0.1, "walk_max_lateral_speed": 0.15,
        "walk_max_yaw_rate": 0.3, "turn_min_fraction": 0.5, "stand_max_speed": 0.1, "stand_max_yaw_rate": 0.2}
nan = float("nan")


def row(cmd: float, vx: float | None, fall: float, binding: float | None = None) -> dict:
    return {"vx_cmd": cmd, "vx_mean": vx, "fall_rate": fall, "motor_envelope_binding_fraction": binding}


def test_falls_only_a_slow_command_that_fails_does_not_stop_a_faster_one_that_passes():
    curve = [row(0.2, 0.18, 0.5), row(0.4, 0.37, 0.0, 0.25), row(0.6, 0.52, 0.3)]
    assert max_velocity_falls_only(curve, BOUND) == {"max_velocity": 0.37, "censored_by_v_max": False,
                                          "envelope_binding_at_max": 0.25}
    # a failure between two passes: the faster pass counts, and it is the top command (censored)
    curve = [row(0.2, 0.19, 0.0), row(0.4, 0.38, 0.5), row(0.6, 0.55, 0.0, 0.5)]
    assert max_velocity_falls_only(curve, BOUND) == {"max_velocity": 0.55, "censored_by_v_max": True,
                                          "envelope_binding_at_max": 0.5}


def test_falls_only_the_maximum_is_the_highest_measured_mean_not_the_highest_command():
    # the top command walks (at the bound exactly: qualifies) but slower than the one below it
    curve = [row(0.4, 0.41, 0.0, 0.125), row(0.6, 0.35, BOUND, 0.75)]
    best = max_velocity_falls_only(curve, BOUND)
    assert best["max_velocity"] == 0.41 and best["envelope_binding_at_max"] == 0.125
    assert best["censored_by_v_max"] is True  # the top command qualifies: a faster sweep might find more


def test_falls_only_no_finite_mean_or_no_qualifying_command_gives_zero_and_no_binding():
    assert max_velocity_falls_only([row(0.2, nan, 0.0), row(0.4, None, 0.0)], BOUND) == {
        "max_velocity": 0.0, "censored_by_v_max": False, "envelope_binding_at_max": None}
    assert max_velocity_falls_only([row(0.2, 0.2, 0.5), row(0.4, 0.4, 1.0)], BOUND)["max_velocity"] == 0.0
    # the top command has no finite mean: not censored, the slower one is the maximum
    best = max_velocity_falls_only([row(0.2, 0.21, 0.0), row(0.4, nan, 0.0)], BOUND)
    assert best["max_velocity"] == 0.21 and best["censored_by_v_max"] is False


def test_falls_only_a_policy_that_only_drifts_backwards_standing_has_a_forward_maximum_of_zero():
    # only the zero command is survived, at a backward mean; the faster ones fall
    curve = [row(0.0, -0.08, 0.0, 0.0), row(0.2, 0.15, 0.5), row(0.4, 0.3, 1.0)]
    assert max_velocity_falls_only(curve, BOUND)["max_velocity"] == 0.0
    # a survived forward command still counts above a backward drift
    assert max_velocity_falls_only([row(0.0, -0.08, 0.0), row(0.2, 0.15, 0.0)], BOUND)["max_velocity"] == 0.15


def walked(cmd: float, vx: float | None, fall: float = 0.0, vy_abs: float = 0.0, yaw_abs: float = 0.0,
           binding: float | None = None) -> dict:
    """A velocity-curve row: a task cell at forward command ``cmd``."""
    return {"vx_cmd": cmd, "fall_rate": fall, "vx_mean": vx, "vy_mean": 0.0, "vy_abs_mean": vy_abs, "yaw_mean": 0.0,
            "yaw_abs_mean": yaw_abs, "speed_abs_mean": vx, "motor_envelope_binding_fraction": binding}


def test_the_maximum_is_the_speed_at_the_last_command_up_to_which_every_faster_one_is_walked():
    # the stand row (command 0) is not part of it; 0.6 m/s is walked too slowly (0.25 < 0.3): the run stops there,
    # although 0.8 m/s is walked again; the falls-only maximum takes the fastest row within the bound of falls
    curve = [walked(0.0, 0.3), walked(0.2, 0.19), walked(0.4, 0.37, binding=0.25), walked(0.6, 0.25),
             walked(0.8, 0.7)]
    best = max_velocity(curve, TASK, curriculum_top=1.0)
    assert best == {"max_velocity": 0.37, "max_velocity_command": 0.4, "censored_by_v_max": False,
                    "censored_by_curriculum": False, "envelope_binding_at_max": 0.25,
                    "first_failure": {"vx_cmd": 0.6, "why_fails": "forward speed 0.250 m/s outside 0.6 m/s ± 50 %"},
                    "max_velocity_falls_only": 0.7, "censored_by_v_max_falls_only": True}


def test_a_command_that_falls_or_drifts_ends_the_run_of_walked_commands():
    curve = [walked(0.2, 0.2), walked(0.4, 0.4, fall=0.2), walked(0.6, 0.6)]
    assert max_velocity(curve, TASK)["max_velocity"] == 0.2
    curve = [walked(0.2, 0.2), walked(0.4, 0.4, vy_abs=0.3), walked(0.6, 0.6)]
    assert max_velocity(curve, TASK)["first_failure"] == {"vx_cmd": 0.4,
                                                         "why_fails": "lateral speed 0.300 m/s above 0.15 m/s"}


def test_a_policy_that_does_not_walk_the_first_positive_command_has_zero_and_no_command():
    best = max_velocity([walked(0.0, 0.0), walked(0.2, 0.02), walked(0.4, 0.4)], TASK, curriculum_top=0.8)
    assert best["max_velocity"] == 0.0 and best["max_velocity_command"] is None
    assert best["censored_by_v_max"] is False and best["censored_by_curriculum"] is False
    assert best["first_failure"]["vx_cmd"] == 0.2 and best["max_velocity_falls_only"] == 0.4


def test_the_maximum_is_censored_by_the_sweep_top_and_by_the_curriculum_range():
    curve = [walked(0.2, 0.2), walked(0.4, 0.41)]
    best = max_velocity(curve, TASK, curriculum_top=0.3)
    assert best["max_velocity"] == 0.41 and best["censored_by_v_max"] is True and best["first_failure"] is None
    assert best["censored_by_curriculum"] is True  # 0.4 m/s lies above the 0.3 m/s the curriculum reached
    assert max_velocity(curve, TASK, curriculum_top=0.4)["censored_by_curriculum"] is False  # at its top: inside
    assert max_velocity(curve, TASK)["censored_by_curriculum"] is None  # no curriculum.json: unknown


def test_a_maximum_whose_first_failing_command_was_never_trained_for_is_censored_by_the_curriculum():
    # walked to 0.4 m/s, 0.6 m/s fails: with the curriculum at 0.5 m/s the failure lies beyond what it trained for
    curve = [walked(0.2, 0.2), walked(0.4, 0.4), walked(0.6, 0.2)]
    assert max_velocity(curve, TASK, curriculum_top=0.5)["censored_by_curriculum"] is True
    assert max_velocity(curve, TASK, curriculum_top=0.6)["censored_by_curriculum"] is False  # trained for it


def test_the_commands_run_from_v_min_to_v_max_inclusive():
    vc = OmegaConf.create({"v_min": 0.0, "v_max": 0.4, "v_step": 0.2})
    np.testing.assert_allclose(velocity_commands(vc), [0.0, 0.2, 0.4])


def _runs() -> dict:
    """Per-seed maxima by hand; every run also has an envelope-off sweep at 0 kg, pea_s1 lacks it at 2 kg."""
    def sweep(maxima: dict[str, float], off: dict[str, float], censored: str | None = None) -> dict:
        return {"masses": {k: {"max_velocity": v, "censored_by_v_max": k == censored} for k, v in maxima.items()},
                "envelope_off": {k: {"max_velocity": v} for k, v in off.items()}}

    return {
        "pea_s0": sweep({"0.0": 1.2, "1.0": 0.9, "2.0": 0.3}, {"0.0": 1.3, "2.0": 0.4}, censored="0.0"),
        "pea_s1": sweep({"0.0": 0.9, "1.0": 0.0, "2.0": 0.0}, {"0.0": 1.0}),
        "baseline_s0": sweep({"0.0": 1.0, "1.0": 0.5, "2.0": 0.0}, {"0.0": 1.1, "2.0": 0.1}),
        "baseline_s1": sweep({"0.0": 1.0, "1.0": 0.0, "2.0": 0.0}, {"0.0": 1.1, "2.0": 0.1}),
    }


def test_the_table_over_seeds_and_pea_against_baseline():
    table = velocity_table(_runs(), ["baseline", "pea"], [0, 1], [0.0, 1.0, 2.0])
    assert [r["added_mass"] for r in table] == [0.0, 1.0, 2.0]
    r0, r1, r2 = table

    # 0 kg: PEA 1.2 and 0.9 m/s, the baseline 1.0 and 1.0
    assert r0["pea"]["per_seed"] == [1.2, 0.9] and r0["pea"]["seeds"] == 2
    assert r0["pea"]["max_velocity_mean"] == pytest.approx(1.05)
    assert r0["pea"]["ci95"] == pytest.approx(T1 * 0.15)  # sd 0.3 / sqrt(2), over sqrt(2) seeds
    assert r0["baseline"]["ci95"] == pytest.approx(0.0)
    assert (r0["pea"]["censored_seeds"], r0["baseline"]["censored_seeds"]) == (1, 0)
    assert r0["gain_percent"] == pytest.approx(5.0)  # 1.05 against 1.0
    assert r0["gain_percent_paired"]["per_seed"] == pytest.approx([20.0, -10.0])
    assert r0["gain_percent_paired"]["mean"] == pytest.approx(5.0)
    assert r0["gain_percent_paired"]["ci95"] == pytest.approx(T1 * 15.0)  # sd 30 / sqrt(2), over sqrt(2)
    lr = r0["log_ratio_paired"]
    assert lr["pairs"] == 2 and lr["excluded"] == 0
    assert lr["ratio"] == pytest.approx(math.exp((math.log(1.2 / 1.0) + math.log(0.9 / 1.0)) / 2))
    half = T1 * abs(math.log(1.2) - math.log(0.9)) / 2  # sd |d1 - d2| / sqrt(2), over sqrt(2)
    assert lr["ratio_ci95"] == pytest.approx([math.sqrt(1.2 * 0.9) * math.exp(-half),
                                              math.sqrt(1.2 * 0.9) * math.exp(half)])
    # the motor envelope off: every run has that sweep at 0 kg
    assert r0["pea"]["envelope_off"] == {"max_velocity_mean": pytest.approx(1.15), "ci95": pytest.approx(T1 * 0.15),
                                         "per_seed": [1.3, 1.0]}
    assert r0["baseline"]["envelope_off"]["max_velocity_mean"] == pytest.approx(1.1)

    # 1 kg: a seed of each at 0 m/s; the gain of the means counts it, the ratio cannot
    assert r1["pea"]["max_velocity_mean"] == pytest.approx(0.45)
    assert r1["baseline"]["max_velocity_mean"] == pytest.approx(0.25)
    assert r1["gain_percent"] == pytest.approx(80.0)
    assert r1["gain_percent_paired"]["per_seed"][0] == pytest.approx(80.0)
    assert np.isnan(r1["gain_percent_paired"]["per_seed"][1])  # over a 0 m/s baseline: no gain
    assert r1["gain_percent_paired"]["mean"] == pytest.approx(80.0) and np.isnan(r1["gain_percent_paired"]["ci95"])
    assert r1["log_ratio_paired"]["pairs"] == 1 and r1["log_ratio_paired"]["excluded"] == 1
    assert r1["log_ratio_paired"]["ratio"] == pytest.approx(1.8)
    assert "envelope_off" not in r1["pea"]  # no run swept it there

    # 2 kg: the baseline never walks: no gain; pea_s1 lacks the envelope-off sweep: none for anyone
    assert np.isnan(r2["gain_percent"]) and np.isnan(r2["gain_percent_paired"]["mean"])
    assert "envelope_off" not in r2["pea"] and "envelope_off" not in r2["baseline"]


def test_a_table_without_both_variants_has_no_gain():
    (r,) = velocity_table(_runs(), ["pea"], [0, 1], [0.0])
    assert set(r) == {"added_mass", "pea"}


def test_the_summary_lines():
    table = velocity_table(_runs(), ["baseline", "pea"], [0, 1], [0.0, 1.0, 2.0])
    lines = summary_lines({"table": table}, ["baseline", "pea"])
    assert lines[0] == "[velocity] +0 kg: baseline: 1.000 ± 0.000 m/s, pea: 1.050 ± 1.906 m/s, gain +5.0 %"
    assert lines[1].startswith("[velocity] +0 kg, PEA / baseline paired over seeds: ratio 1.039, 95 % CI [")
    assert lines[1].endswith("(Student t on the log ratio, 2 pairs, 0 excluded)")
    assert lines[2] == "[velocity] +0 kg, baseline with the motor envelope off: 1.100 ± 0.000 m/s"
    assert lines[3] == "[velocity] +0 kg, pea with the motor envelope off: 1.150 ± 1.906 m/s"
    # differences 0.2 and -0.1: the resampled means are -0.1, 0.05 and 0.2 (a quarter, a half, a quarter)
    assert lines[4] == ("[velocity] +0 kg, PEA against baseline: P(PEA > baseline) 0.500; paired bootstrap (10000 "
                        "resamples of 2 seed pairs): mean difference +0.050 m/s, 95 % CI [-0.100, +0.200]; ratio 95 % "
                        "CI [0.900, 1.200]")
    # one pair only: no paired line; PEA 0.9 and 0 against 0.5 and 0: 0.9 above both, 0 below 0.5, a tie at 0
    assert lines[5] == "[velocity] +1 kg: baseline: 0.250 ± 3.177 m/s, pea: 0.450 ± 5.718 m/s, gain +80.0 %"
    assert lines[6] == ("[velocity] +1 kg, PEA against baseline: P(PEA > baseline) 0.625; paired bootstrap (10000 "
                        "resamples of 2 seed pairs): mean difference +0.200 m/s, 95 % CI [+0.000, +0.400]")
    assert lines[7] == "[velocity] +2 kg: baseline: 0.000 ± 0.000 m/s, pea: 0.150 ± 1.906 m/s"  # no gain
    assert lines[8].startswith("[velocity] +2 kg, PEA against baseline: P(PEA > baseline) 0.750;")
    assert len(lines) == 9


def _runs_three() -> dict:
    """PEA, baseline and baseline_levels at 0 kg, with the falls-only maxima and the curriculum flags."""
    def sweep(task: float, falls: float, beyond: bool = False) -> dict:
        return {"masses": {"0.0": {"max_velocity": task, "censored_by_v_max": False, "censored_by_curriculum": beyond,
                                   "max_velocity_falls_only": falls}}}

    return {"pea_s0": sweep(1.2, 1.4, beyond=True), "pea_s1": sweep(0.9, 1.0),
            "baseline_s0": sweep(1.0, 1.2), "baseline_s1": sweep(1.0, 1.0),
            "baseline_levels_s0": sweep(0.8, 0.8), "baseline_levels_s1": sweep(0.7, 1.2)}


def test_pea_is_compared_with_every_no_spring_variant_and_the_headline_one_fills_the_rows_own_keys():
    variants = ["pea", "baseline", "baseline_levels"]
    (row,) = velocity_table(_runs_three(), variants, [0, 1], [0.0])
    assert row["headline_baseline"] == "baseline" and set(row["versus"]) == {"baseline", "baseline_levels"}
    assert row["gain_percent"] == pytest.approx(5.0)  # 1.05 against the baseline's 1.0
    assert row["pea"]["falls_only"] == {"max_velocity_mean": pytest.approx(1.2), "ci95": pytest.approx(T1 * 0.2),
                                        "per_seed": [1.4, 1.0]}
    assert row["pea"]["censored_by_curriculum_seeds"] == 1 and row["baseline"]["censored_by_curriculum_seeds"] == 0
    levels = row["versus"]["baseline_levels"]
    assert levels["gain_percent"] == pytest.approx(40.0)  # 1.05 against 0.75
    assert levels["gain_percent_falls_only"] == pytest.approx(20.0)  # 1.2 against 1.0
    # every PEA seed above every baseline_levels seed: P = 1; differences 0.4 and 0.2: a bootstrap interval above 0
    assert levels["probability_of_improvement"] == 1.0
    b = levels["bootstrap_ci95"]
    assert b["pairs"] == 2 and b["resamples"] == 10000 and b["mean_difference"] == pytest.approx(0.3)
    assert b["difference_ci95"] == pytest.approx([0.2, 0.4])
    assert b["ratio_ci95"] == pytest.approx([0.9 / 0.7, 1.2 / 0.8])
    assert row["versus"]["baseline"]["probability_of_improvement"] == 0.5  # 1.2 above both, 0.9 below both
    # the headline chosen elsewhere (on the selection episodes) fills the row's own keys
    (chosen,) = velocity_table(_runs_three(), variants, [0, 1], [0.0], headline="baseline_levels")
    assert chosen["headline_baseline"] == "baseline_levels" and chosen["gain_percent"] == pytest.approx(40.0)
    assert chosen["bootstrap_ci95"] == levels["bootstrap_ci95"]
    # a headline not among the variants falls back to the baseline
    (other,) = velocity_table(_runs_three(), ["pea", "baseline"], [0, 1], [0.0], headline="baseline_levels")
    assert other["headline_baseline"] == "baseline" and set(other["versus"]) == {"baseline"}


def test_the_bootstrap_settings_come_from_the_stats_node():
    from legged_design.config.evaluation import StatsConfig

    (row,) = velocity_table(_runs_three(), ["pea", "baseline"], [0, 1], [0.0],
                            stats=StatsConfig(bootstrap_resamples=50, bootstrap_seed=7))
    assert row["bootstrap_ci95"]["resamples"] == 50 and row["bootstrap_ci95"]["seed"] == 7


def test_the_figure_leaves_out_commands_above_the_given_fall_bound(tmp_path, monkeypatch):
    from legged_design.analysis import plots

    figures = []
    monkeypatch.setattr(plots, "save_figure", lambda fig, path: figures.append(fig) or path)
    curve = [row(0.2, 0.2, 0.0), row(0.4, 0.38, 0.25), row(0.6, 0.5, 0.2)]
    runs = {"pea_s0": {"masses": {"0.0": {"curve": curve}}}}
    velocity.plot_velocity_curves(runs, tmp_path / "v.png", 0.2)
    ax = figures[0].axes[0]
    assert ax.get_title() == "+0 kg (points with ≤ 20 % falls)"
    y = ax.get_lines()[0].get_ydata()
    assert y[0] == 0.2 and np.isnan(y[1]) and y[2] == 0.5


def test_the_sweep_is_kept_beside_the_policy_and_reused(tmp_path, monkeypatch):
    (tmp_path / "model_3.pt").write_bytes(b"weights")
    calls = []
    monkeypatch.setattr(velocity, "measure_velocity", lambda d, ckpt, vc, threads: calls.append(ckpt) or {"n": 1})
    vc = OmegaConf.create({"v_max": 0.4})
    assert velocity.velocity_sweep(tmp_path, vc) == {"n": 1}
    assert velocity.velocity_sweep(tmp_path, vc) == {"n": 1}
    assert calls == [tmp_path / "model_3.pt"] and (tmp_path / "velocity_sweep.json").is_file()


def test_the_unretrained_policy_is_a_reference_entry_at_each_mass_with_pea_s_seeds_against_it():
    base = {"masses": {"0.0": {"max_velocity": 0.6, "max_velocity_command": 0.6, "censored_by_v_max": False,
                               "censored_by_curriculum": True, "max_velocity_falls_only": 0.8}}}
    (row,) = velocity_table(_runs_three(), ["pea", "baseline"], [0, 1], [0.0], reference={"base": base})
    ref = row["reference"]["base"]
    assert ref["max_velocity"] == 0.6 and ref["censored_by_curriculum"] is True
    assert ref["pea_minus_reference"]["mean"] == pytest.approx(0.45)  # PEA's seeds 1.2 and 0.9 against 0.6
    (plain,) = velocity_table(_runs_three(), ["pea", "baseline"], [0, 1], [0.0])
    assert "reference" not in plain
    # a mass the reference was not swept at has no entry
    (heavy,) = velocity_table({k: {"masses": {"3.0": v["masses"]["0.0"]}} for k, v in _runs_three().items()},
                              ["pea", "baseline"], [0, 1], [3.0], reference={"base": base})
    assert heavy["reference"] == {}
