"""The evaluation stages ``make test`` runs end to end: payload, cost of transport, the closed-loop check and the
co-design comparison, each through its real entry function on one shared tiny run (trained, rolled out, optimised
and retrained by the pipeline on real MuJoCo, rsl_rl and BoTorch).

Each test pins what its stage writes: one entry per configured seed / variant / mass / command, values in the
ranges the physics and the definitions allow, a kept measurement reused on a second call, and a setting the test
controls (a lenient fall bound, a lower motor limit) changing the result as it must. The definitions themselves
are pinned on hand-built inputs in test_payload.py, test_cot.py and test_codesign_compare.py.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import math
import os
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
from conftest import compose_config
from omegaconf import DictConfig, OmegaConf

#: The smallest run that still exercises every step of the method: one roll-out without a spring (0 kg) and one
#: per-mass fine-tune (3 kg), one design mass, one retraining seed, one held-out seed and the cheapest co-design
#: method (replay: its BO is the optimize stage's, so only its fine-tune and measurement run here).
SIZES = (
    "rollout.masses=[0.0,3.0]", "design.masses=[3.0]", "retrain.design_mass=3.0", "retrain.seeds=[0]",
    "codesign.methods=[replay]", "codesign.eval_seeds=[100]", "codesign.prediction_designs=0",
    "design.closed_loop.robots=2", "design.closed_loop.duration_s=0.3", "design.closed_loop.settle_s=0.1",
)
BUILD_STAGES = ["train", "rollout", "optimize", "retrain"]
RUNS = {"pea_s0", "baseline_s0"}  # retrain.variants (default: pea, baseline) x retrain.seeds=[0]
DESIGN_MASS = 3.0


@contextlib.contextmanager
def _locked(path: Path) -> Iterator[None]:
    """Hold ``path`` exclusively: under pytest-xdist the workers that run this module build the run once."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory, one_thread) -> Callable[..., DictConfig]:
    """The configuration of the shared run (with extra overrides); the run trained, rolled out, optimised and
    retrained once per module (once per session under xdist: the workers share the session's base directory)."""
    from legged_design.stages.pipeline import run_pipeline

    if os.environ.get("PYTEST_XDIST_WORKER"):
        base = tmp_path_factory.getbasetemp().parent / "stages_tiny"
    else:
        base = tmp_path_factory.mktemp("stages_tiny")

    def cfg(*overrides: str) -> DictConfig:
        return compose_config([f"run_dir={base / 'run'}", *SIZES, *overrides])

    with _locked(base / "build.lock"):
        run_pipeline(cfg(), only=BUILD_STAGES)  # finished stages are skipped: a second worker builds nothing
    return cfg


def fall_bound_overrides(cfg: DictConfig, group: str, value: float) -> list[str]:
    """Overrides setting the bound on falls that judges ``group``'s protocol: ``task.max_fall_rate`` and, while the
    protocol still has its own (transitional) key, that one too."""
    keys = ["task.max_fall_rate"] if "task" in cfg and "max_fall_rate" in cfg.task else []
    if "max_fall_rate" in cfg[group]:
        keys.append(f"{group}.max_fall_rate")
    return [f"{k}={value}" for k in keys]


def fall_bound(cfg: DictConfig, group: str) -> float:
    return float(cfg[group].max_fall_rate if "max_fall_rate" in cfg[group] else cfg.task.max_fall_rate)


def _is_fraction_of(robots: int, rate: float) -> bool:
    """``rate`` is k / robots for some k in 0..robots: a fall rate over that many robots."""
    return 0.0 <= rate <= 1.0 and abs(rate * robots - round(rate * robots)) < 1e-9


def _finite(x: float | None) -> bool:
    return x is not None and math.isfinite(x)


def _rerun_reuses(capsys, call, cache: Path, runs: int) -> Any:
    """``call()`` again: it reuses every policy's kept sweep (one ``reusing`` line each) and leaves ``cache``
    untouched; its result."""
    stamp = cache.stat().st_mtime_ns
    capsys.readouterr()
    again = call()
    assert capsys.readouterr().out.count(f"reusing {cache.name}") == runs
    assert cache.stat().st_mtime_ns == stamp
    return again


def test_the_shared_run_has_what_the_evaluations_read(tiny_run):
    cfg = tiny_run()
    root = Path(cfg.run_dir)
    state = json.loads((root / "pipeline.json").read_text())["stages"]
    assert set(state) == set(BUILD_STAGES) and all(s["done"] for s in state.values())
    for name in RUNS:
        assert (root / "retrain" / name / "summary.json").is_file(), name
    # the 3 kg roll-out was recorded with its own fine-tuned policy (rollout.fine_tune_iterations=1 in tiny)
    rollouts = json.loads((root / "rollouts" / "summary.json").read_text())
    assert rollouts["policy_per_mass"] is True and set(rollouts["masses"]) == {"0.0", "3.0"}
    assert (root / "rollouts" / "policy_mass_3" / "summary.json").is_file()


def test_payload_capacities_lie_on_the_mass_grid_and_a_rerun_reuses_each_sweep(tiny_run, capsys):
    from legged_design.stages.payload import evaluate_payload

    cfg = tiny_run()
    root = Path(cfg.run_dir)
    grid = [0.0, 0.25, 0.5]  # payload.max_mass=0.5 in steps of 0.25 (tiny preset)
    robots, bound = int(cfg.payload.num_envs), fall_bound(cfg, "payload")
    result = evaluate_payload(cfg)
    saved = json.loads((root / "eval" / "payload.json").read_text())
    assert saved["design_mass"] == DESIGN_MASS
    assert set(saved["runs"]) == RUNS and set(saved["variants"]) == {"pea", "baseline"}
    # the policy both variants fine-tuned from, swept with the same protocol as a reference row
    from legged_design.rl import resolve_checkpoint

    base = saved["reference"]["base"]
    assert Path(base["checkpoint"]).resolve() == resolve_checkpoint("", root / "train", "train").resolve()
    assert base["capacity_kg"] in (None, *grid) and len(base["pea_minus_reference_kg"]["per_seed"]) == 1
    for variant, v in saved["variants"].items():
        run = saved["runs"][f"{variant}_s0"]
        assert v["capacity_kg"]["per_seed"] == [run["capacity_kg"]]  # one entry per configured seed
        assert set(run["commands"]) == set(cfg.payload.commands)
        for name, command in run["commands"].items():
            curve, cap = command["curve"], command["capacity_kg"]
            assert [r["added_mass"] for r in curve] == grid, name
            assert all(_is_fraction_of(robots, r["fall_rate"]) for r in curve), curve
            assert v["per_command"][name]["capacity_kg"]["per_seed"] == [cap]
            # None: the policy fails unloaded already; otherwise a grid mass below which every mass passes
            assert (cap is None) == (not curve[0]["passes"]), (name, curve)
            if cap is not None:
                assert cap in grid and all(r["passes"] and r["fall_rate"] <= bound
                                           for r in curve if r["added_mass"] <= cap)
            falls = command["capacity_falls_only_kg"]  # the bound of falls alone: never below the task's
            assert (falls is None) == (curve[0]["fall_rate"] > bound), (name, curve)
            assert cap is None or (falls is not None and cap <= falls)
        required = [run["commands"][c]["capacity_kg"] for c in cfg.payload.required]
        if run["capacity_kg"] is None:
            assert None in required
        else:  # a payload the robot cannot stand, walk or turn with is not carried
            assert run["capacity_kg"] in grid and None not in required
            assert all(run["capacity_kg"] <= c for c in required)
    assert (root / "eval" / "payload.png").stat().st_size > 1000

    # a second call reuses both policies' sweeps and the reference's (same checkpoint, same protocol)
    cache = root / "retrain" / "pea_s0" / "payload_sweep.json"
    stamp = cache.stat().st_mtime_ns
    again = _rerun_reuses(capsys, lambda: evaluate_payload(cfg), cache, len(RUNS) + 1)
    assert again["runs"] == result["runs"]

    # a fall bound every pair meets (1.0) on a grid up to +3 kg, where a policy without a spring falls (the robot
    # weighs 1.34 kg): every falls-only capacity is the grid's top, and the bound is what decided it; the task
    # capacity asks more of the robots that stay up, so it is no larger; measured again
    lenient = tiny_run(*fall_bound_overrides(cfg, "payload", 1.0), "payload.max_mass=3.0", "payload.mass_step=1.5")
    relaxed = evaluate_payload(lenient)
    assert cache.stat().st_mtime_ns != stamp
    rates = []
    for run in relaxed["runs"].values():
        assert run["capacity_falls_only_kg"] == 3.0
        assert run["capacity_kg"] is None or run["capacity_kg"] in (0.0, 1.5, 3.0)
        for command in run["commands"].values():
            assert [r["added_mass"] for r in command["curve"]] == [0.0, 1.5, 3.0]
            assert command["capacity_falls_only_kg"] == 3.0
            ok, cap = [r["passes"] for r in command["curve"]], command["capacity_kg"]
            if cap is None:  # fails unloaded
                assert not ok[0]
            else:  # every mass up to the capacity passes, the next heavier one (if any) does not
                k = [0.0, 1.5, 3.0].index(cap)
                assert all(ok[:k + 1]) and (k == 2 or not ok[k + 1])
            assert all(r["passes"] == (r["why_fails"] is None) for r in command["curve"])
            rates += [r["fall_rate"] for r in command["curve"]]
    assert max(rates) > bound  # at the default bound some capacity would have been lower
    assert relaxed["variants"]["baseline"]["capacity_falls_only_kg"]["per_seed"] == [3.0]


def test_cot_has_a_cell_per_velocity_and_mass_in_the_physical_range_and_a_rerun_reuses_each_sweep(tiny_run, capsys):
    from legged_design.stages.cot import evaluate_cot

    cfg = tiny_run()
    root = Path(cfg.run_dir)
    velocities, masses = [0.3, 0.6], [0.0, 3.0]  # the tiny preset's cot grid
    robots, bound = int(cfg.cot.num_envs), fall_bound(cfg, "cot")
    result = evaluate_cot(cfg)
    saved = json.loads((root / "eval" / "cot.json").read_text())
    assert set(saved["runs"]) == RUNS
    for name, run in saved["runs"].items():
        rows = run["rows"]
        assert sorted((r["velocity"], r["added_mass"]) for r in rows) == sorted(
            (v, m) for v in velocities for m in masses), name
        for r in rows:
            assert _is_fraction_of(robots, r["fall_rate"]), r
            counts = {r[k]["robots"] for k in ("cot", "positive_cot", "electrical_cot")}
            # the same robots carry every metric: those that did not fall (and moved forward)
            assert len(counts) == 1 and counts.pop() <= round(robots * (1 - r["fall_rate"])), r
            cot, positive, electrical = (r[k]["mean"] for k in ("cot", "positive_cot", "electrical_cot"))
            assert _finite(cot) == _finite(positive) == _finite(electrical), r
            if _finite(positive):
                # W+ >= 0, net W = W+ - W- <= W+, electrical adds the Joule loss >= 0
                assert 0.0 <= positive <= electrical + 1e-12 and cot <= positive + 1e-12, r
    for variant in ("pea", "baseline"):
        for metric in ("cot", "positive_cot", "electrical_cot"):
            grid = saved["summary"][variant][metric]
            assert set(grid) == {str(v) for v in velocities}
            for v, cells in grid.items():
                assert [c["mass"] for c in cells] == masses
                for c in cells:
                    assert c["seeds"] == 1 and c["seeds_walking"] in (0, 1)
                    row = next(r for r in saved["runs"][f"{variant}_s0"]["rows"]
                               if r["velocity"] == float(v) and r["added_mass"] == c["mass"])
                    if row["fall_rate"] > bound:  # a seed whose robots fell there has no COT there
                        assert c["seeds_walking"] == 0 and not _finite(c["mean"])
                    if metric != "cot" and _finite(c["mean"]):
                        assert c["mean"] >= 0.0
    for metric, per_velocity in saved["turning_points"].items():
        assert set(per_velocity) == {str(v) for v in velocities}, metric
        assert all(tp is None or tp in masses for tp in per_velocity.values()), per_velocity
    assert (root / "eval" / "cot.png").stat().st_size > 1000

    cache = root / "retrain" / "baseline_s0" / "cot_sweep.json"
    stamp = cache.stat().st_mtime_ns
    again = _rerun_reuses(capsys, lambda: evaluate_cot(cfg), cache, len(RUNS))
    assert json.dumps(again["runs"], sort_keys=True) == json.dumps(result["runs"], sort_keys=True)  # NaN as NaN
    # another velocity grid is a new protocol: swept again, one row per mass
    one = evaluate_cot(tiny_run("cot.velocities=[0.3]"))
    assert cache.stat().st_mtime_ns != stamp
    assert all(sorted(r["added_mass"] for r in run["rows"]) == masses for run in one["runs"].values())


def test_the_closed_loop_check_measures_every_policy_under_the_recording_motor_limit(tiny_run):
    from legged_design.stages.closed_loop import check_designs

    limit = 1.5  # below the robot's 2.7 N·m, which the unchanged policy reaches without a spring at +3 kg
    cfg = tiny_run(f"rollout.torque_limit={limit}")
    root = Path(cfg.run_dir)
    robots = int(cfg.velocity.num_envs)  # the stage sizes its check by the velocity protocol
    check_designs(cfg)
    saved = json.loads((root / "eval" / "closed_loop.json").read_text())
    theta_file = root / "design" / "mass_3" / "theta.json"
    design = json.loads(theta_file.read_text())
    assert Path(saved["design"]) == theta_file and saved["added_mass"] == DESIGN_MASS
    assert saved["theta"] == pytest.approx(design["theta"], abs=0, rel=1e-12)
    assert saved["replay_prediction"]["cost"] == design["cost"]
    # the design was optimised on the roll-out of the fine-tuned 3 kg policy: that policy is the unchanged one
    assert Path(saved["unchanged_policy_dir"]) == root / "rollouts" / "policy_mass_3"
    entries = [("unchanged", k, v) for k, v in saved["unchanged_policy"].items()]
    assert set(saved["unchanged_policy"]) == {"no_spring", "design"}
    assert set(saved["retrained_policies"]) == {"0.0", "3.0"}  # 0 kg and the design mass
    for mass, at_mass in saved["retrained_policies"].items():
        assert set(at_mass) == RUNS, mass
        assert set(saved["retrained_summary"][mass]) == {"pea", "baseline"}
        entries += [(mass, k, v) for k, v in at_mass.items()]
    for where, name, e in entries:
        assert e["robots"] == robots and _is_fraction_of(robots, e["fall_rate"]), (where, name, e)
        if _finite(e["robust_max"]):  # the motor torque the check records never exceeds the motor limit
            assert 0.0 <= e["robust_max"] <= limit + 1e-6 and e["energy"] >= 0.0, (where, name, e)
            assert e["cost"] >= e["cost_walking"] - 1e-12, (where, name, e)
        else:  # no robot reached the measured window
            assert e["fall_rate"] == 1.0, (where, name, e)


def test_the_codesign_comparison_fine_tunes_on_the_held_out_seed_and_a_rerun_reuses_its_measurement(
        tiny_run, capsys):
    from legged_design.stages.codesign import compare_methods

    cfg = tiny_run()
    root = Path(cfg.run_dir)
    compare_methods(cfg)
    saved = json.loads((root / "codesign" / "compare.json").read_text())
    assert saved["design_mass"] == DESIGN_MASS and saved["eval_seeds"] == [100]
    assert set(saved["methods"]) == {"replay"}
    replay = saved["methods"]["replay"]
    theta_file = root / "design" / "mass_3" / "theta.json"
    assert Path(replay["design_file"]) == theta_file
    history = (theta_file.parent / "history.jsonl").read_text().splitlines()
    assert replay["evaluations"] == len([line for line in history if line.strip()]) == int(cfg.design.bo.budget)
    assert set(replay["per_seed"]) == {"replay_s100"}  # the held-out seed, not the training seed
    # the fine-tune: the retraining recipe with the design's spring, the held-out seed, codesign's budget
    ft = root / "codesign" / "replay_s100"
    summary = json.loads((ft / "summary.json").read_text())
    assert summary["iterations"] == int(cfg.codesign.fine_tune_iterations)
    saved_cfg = OmegaConf.load(ft / "config.yaml")
    assert saved_cfg.seed == 100 and saved_cfg.control.type == "S"
    assert Path(saved_cfg.control.spring.theta_file) == theta_file
    m = replay["per_seed"]["replay_s100"]
    e = m["closed_loop"]
    assert e["robots"] == int(cfg.design.closed_loop.robots)
    assert _is_fraction_of(e["robots"], e["fall_rate"]) and replay["fall_rate"]["per_seed"] == [e["fall_rate"]]
    assert replay["closed_loop_J"]["per_seed"] == [e["cost"]] and e["cost"] > 0
    assert m["payload_capacity_kg"] is None or m["payload_capacity_kg"] in (0.0, 0.25, 0.5)
    assert set(m["max_velocity"]) == {"0.0", "3.0"}  # 0 kg and the design mass
    assert set(replay["max_velocity"]) == {"0.0", "3.0"}
    assert (root / "codesign" / "compare.png").stat().st_size > 1000

    kept = ft / "codesign_eval.json"
    stamp, checkpoint = kept.stat().st_mtime_ns, {p: p.stat().st_mtime_ns for p in ft.glob("model_*.pt")}
    capsys.readouterr()
    again = compare_methods(cfg)
    out = capsys.readouterr().out
    assert out.count("reusing codesign_eval.json") == 1  # one method x one held-out seed
    assert kept.stat().st_mtime_ns == stamp
    assert {p: p.stat().st_mtime_ns for p in ft.glob("model_*.pt")} == checkpoint  # no second fine-tune
    assert again["methods"]["replay"]["per_seed"] == replay["per_seed"]


def test_the_budget_curves_measure_each_kept_checkpoint_with_the_payload_and_velocity_protocols(tiny_run, capsys):
    from legged_design.stages.budget import evaluate_budget

    cfg = tiny_run("budget.every=1")
    root = Path(cfg.run_dir)
    result = evaluate_budget(cfg)
    saved = json.loads((root / "eval" / "budget.json").read_text())
    assert set(saved["runs"]) == RUNS and (root / "eval" / "budget.png").is_file()
    # retrain.max_iterations=1 in tiny: one checkpoint per run, model_0, after one update
    assert saved["budgets"] == [1]
    for name in RUNS:
        point = saved["runs"][name]["1"]
        kept = json.loads((root / "retrain" / name / "budget" / "model_0.json").read_text())["result"]
        assert point == kept and point["checkpoint"].endswith("model_0.pt")
        # the same definitions as the payload and velocity stages: a capacity on the grid, a velocity >= 0
        assert point["capacity_kg"] in (None, 0.0, 0.25, 0.5)
        assert set(point["max_velocity"]) == {"0.0", str(DESIGN_MASS)}
        assert all(v["max_velocity"] >= 0.0 for v in point["max_velocity"].values())
    row = saved["metrics"]["capacity_kg"]["rows"][0]
    assert row["pea"]["seeds"] == 1 and "baseline" in row["versus"]
    capsys.readouterr()
    again = evaluate_budget(cfg)["metrics"]  # NaN intervals with one seed: compare as JSON text
    assert json.dumps(again, sort_keys=True) == json.dumps(result["metrics"], sort_keys=True)
    assert capsys.readouterr().out.count("reusing") == len(RUNS)  # every checkpoint read back, none measured


def test_the_headline_table_reads_the_payload_and_velocity_results_and_the_report_shows_it(tiny_run):
    from legged_design.stages.headline_table import MissingResultError, tabulate_headline
    from legged_design.stages.payload import evaluate_payload
    from legged_design.stages.report import build_report
    from legged_design.stages.velocity import evaluate_velocity

    cfg = tiny_run()
    root = Path(cfg.run_dir)
    payload, velocity = evaluate_payload(cfg), evaluate_velocity(cfg)
    table = tabulate_headline(cfg)
    saved = json.loads((root / "eval" / "headline_table.json").read_text())
    assert saved["design_mass"] == DESIGN_MASS and saved["seeds"] == [0]
    assert saved["robots_per_cell"] == {"payload": int(cfg.payload.num_envs), "velocity": int(cfg.velocity.num_envs)}
    # one row per metric and comparator: the no-spring variant and the base policy the retraining started from
    metrics = {"capacity_kg", "capacity_falls_only_kg", "max_velocity@0", f"max_velocity@{DESIGN_MASS:g}"}
    pairs = {(r["metric"], r["versus"]) for r in table["rows"]}
    assert pairs == {(m, v) for m in metrics for v in ("baseline", "base")}
    cap = next(r for r in table["rows"] if r["metric"] == "capacity_kg" and r["versus"] == "baseline")
    pea_capacity = payload["variants"]["pea"]["capacity_kg"]["per_seed"][0]
    assert cap["pea"]["per_seed"] == [pea_capacity or 0.0]
    vel = next(r for r in table["rows"] if r["metric"] == "max_velocity@0" and r["versus"] == "base")
    assert vel["other"]["per_seed"] == [velocity["table"][0]["reference"]["base"]["max_velocity"]]
    assert table["design_mass_carried"]["of"] == 1
    assert (root / "eval" / "headline_table.md").read_text().count("\n| ") == 1 + len(table["rows"])
    assert "The headline comparison" in build_report(cfg).read_text()
    (root / "eval" / "velocity.json").rename(root / "eval" / "velocity.json.kept")
    try:
        with pytest.raises(MissingResultError, match=r"make velocity"):
            tabulate_headline(cfg)
    finally:
        (root / "eval" / "velocity.json.kept").rename(root / "eval" / "velocity.json")
